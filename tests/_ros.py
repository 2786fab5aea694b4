"""The middleware for the ROS tests that need one, skipping with the reason when it is absent."""

from __future__ import annotations

import pytest


def ros1_core():
    """The process's shared roscore (rospy: one node per process), or skip."""
    from tooluse.plugins.robots.ros._ros1_env import available

    why = available()
    if why is not None:
        pytest.skip(f"ROS 1 middleware absent: {why}")
    from tooluse.plugins.robots.ros.testing import shared_roscore

    return shared_roscore()


def ros2_env():
    """An environment confining Cyclone DDS to loopback, or skip."""
    import os

    from tooluse.plugins.robots.ros import _ros2

    why = _ros2.available()
    if why is not None:
        pytest.skip(f"Cyclone DDS absent: {why}")
    return _ros2.loopback_env(dict(os.environ))
