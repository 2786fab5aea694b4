"""ros1:youbot counts the joints as the youBot's driver does: each zero at its mechanical stop, joints 1
and 5 turning about -z (youbot_description's arm.urdf.xacro, which the driver's joint states follow).
The description's kinematics are written out here from that file's joint origins and axes, not taken
from the project's model or profile, and compared link by link with the model at the mapped joints."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from tooluse.core import kinematics as kin
from tooluse.core.errors import DocumentError
from tooluse.plugins.robots import youbot
from tooluse.plugins.robots.ros.backend import DriverConfig
from tooluse.plugins.robots.ros.profiles import resolve

_D = np.deg2rad
#: youbot_description arm.urdf.xacro, arm_joint_1..5: (origin xyz, origin rpy, axis)
DESCRIPTION = [((0.024, 0.0, 0.096), (0.0, 0.0, _D(170.0)), (0, 0, -1)),
               ((0.033, 0.0, 0.019), (0.0, _D(-65.0), 0.0), (0, 1, 0)),
               ((0.0, 0.0, 0.155), (0.0, _D(146.0), 0.0), (0, 1, 0)),
               ((0.0, 0.0, 0.135), (0.0, _D(-102.5), 0.0), (0, 1, 0)),
               ((-0.002, 0.0, 0.130), (0.0, 0.0, _D(167.5)), (0, 0, -1))]
#: its limits (limits.urdf.xacro): every joint from its stop, [0, 338], [0, 155], [-297, 0], [0, 205], [0, 335] deg
DESC_LOWER, DESC_UPPER = _D([0.0, 0.0, -297.0, 0.0, 0.0]), _D([338.0, 155.0, 0.0, 205.0, 335.0])
#: the description's arm_link_0 seen from the model's base frame (the model measures from the mounting plate)
A = np.eye(4)
A[:3, 3] = (0.024, 0.0, -0.032)


def _T(xyz, rpy=(0.0, 0.0, 0.0), axis=None, angle=0.0) -> np.ndarray:
    M = np.eye(4)
    M[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    if axis is not None:
        M[:3, :3] = M[:3, :3] @ Rotation.from_rotvec(np.asarray(axis, float) * angle).as_matrix()
    M[:3, 3] = xyz
    return M


def description_fk(q_driver: np.ndarray, links: int) -> np.ndarray:
    """``arm_link_0 -> arm_link_<links>`` of the description at the driver's joints."""
    M = np.eye(4)
    for (xyz, rpy, axis), q in list(zip(DESCRIPTION, q_driver))[:links]:
        M = M @ _T(xyz, rpy, axis, q)
    return M


ROBOT = youbot.create()
CONFIG = resolve("ros1:youbot").config
LINK4 = kin.Chain.from_urdf(ROBOT.urdf_path, tip_link="arm_link_4")


def _model_joints():
    return st.tuples(*[st.floats(float(lo), float(hi)) for lo, hi in zip(ROBOT.lower, ROBOT.upper)]).map(np.array)


@settings(max_examples=100, deadline=None)
@given(_model_joints())
def test_the_drivers_joints_move_the_description_as_the_models_move_the_model(q):
    qd = CONFIG.to_driver(q)
    # links 1-4 coincide (frame for frame), the last link turns the same way
    assert np.abs(description_fk(qd, 4) - A @ kin.fk(LINK4, q[:4])).max() < 1e-12
    d5, m5 = description_fk(qd, 5), A @ ROBOT.fk(q)
    assert np.abs(d5[:3, :3] - m5[:3, :3]).max() < 1e-12
    # the description's joint 5 sits 2 mm off the wrist's axis; the model has it on the axis
    on_axis = m5[:3, 3] + (0.130 - 0.1136) * m5[:3, 2]
    assert np.linalg.norm(d5[:3, 3] - on_axis) == pytest.approx(0.002, abs=1e-9)
    np.testing.assert_allclose(CONFIG.to_model(qd), q, atol=1e-12)


def test_a_plain_offset_would_not_do():
    """Broken on purpose: the same zeros without joints 1 and 5 turned round put the wrist elsewhere."""
    wrong = DriverConfig("/joint_states", "/a", ROBOT.joint_names, CONFIG.joint_offsets, "", None)
    q = np.array([0.6, 0.3, -0.4, 0.5, 1.0])
    err = np.abs(description_fk(wrong.to_driver(q), 4) - A @ kin.fk(LINK4, q[:4])).max()
    assert err > 0.05


def test_the_models_limits_are_the_drivers_within_a_degree():
    lo, hi = CONFIG.to_model(DESC_LOWER), CONFIG.to_model(DESC_UPPER)
    lower, upper = np.minimum(lo, hi), np.maximum(lo, hi)
    # joint 1: the description's 170 deg origin against the model's +-169 deg (the commonly quoted
    # candle pose of the youBot, 2.9496 rad, is 169 deg)
    np.testing.assert_allclose(np.rad2deg(lower), np.rad2deg(ROBOT.lower), atol=1.0 + 1e-6)
    np.testing.assert_allclose(np.rad2deg(upper), np.rad2deg(ROBOT.upper), atol=1.0 + 1e-6)
    np.testing.assert_allclose(np.rad2deg(lower[1:]), np.rad2deg(ROBOT.lower[1:]), atol=1e-5)
    np.testing.assert_allclose(np.rad2deg(upper[1:]), np.rad2deg(ROBOT.upper[1:]), atol=1e-5)


def test_velocities_take_the_signs_only():
    qd = np.arange(1.0, 6.0)
    np.testing.assert_allclose(CONFIG.to_driver(qd, velocity=True), [-1, 2, 3, 4, -5])
    np.testing.assert_allclose(CONFIG.to_model(CONFIG.to_driver(qd, velocity=True), velocity=True), qd)


def test_signs_and_offsets_can_be_given_and_bad_signs_are_refused():
    cfg = resolve("ros1:youbot", joint_signs="1,1,1,1,1", joint_offsets="0,0,0,0,0").config
    np.testing.assert_allclose(cfg.to_driver([0.1, 0.2, 0.3, 0.4, 0.5]), [0.1, 0.2, 0.3, 0.4, 0.5])
    assert resolve("ros1:baxter").config.joint_signs is None  # Baxter's driver counts as its description
    with pytest.raises(DocumentError, match="joint_signs"):
        resolve("ros1:youbot", joint_signs="1,2,1,1,1")
