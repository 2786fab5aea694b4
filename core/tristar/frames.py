"""Reference frames the taxonomy needs: the goal-directed frame of infinite-effects tasks."""

from __future__ import annotations

import numpy as np

from .. import se3

#: world direction of standard gravity
GRAVITY = np.array([0.0, 0.0, -1.0])
#: used for x when the motion is parallel to gravity (chosen ahead of time, not parallel to it)
FALLBACK_X = np.array([1.0, 0.0, 0.0])


def goal_directed_frame(T_world_start: np.ndarray, T_world_goal: np.ndarray) -> np.ndarray:
    """``T_world_gd``: the manipulandum's goal-directed frame at its start position.

    x along the motion (the start-to-goal displacement of the manipulandum's origin, which for a
    translation is the normalised v part of its screw), z along gravity, y = z cross x, then z
    recomputed as x cross y; the origin stays at the start position.
    """
    d = np.asarray(T_world_goal, dtype=float)[:3, 3] - np.asarray(T_world_start, dtype=float)[:3, 3]
    n = float(np.linalg.norm(d))
    x = d / n if n > 1e-9 else FALLBACK_X
    if abs(float(x @ GRAVITY)) > 0.999:
        x = FALLBACK_X
    y = np.cross(GRAVITY, x)
    y /= np.linalg.norm(y)
    z = np.cross(x, y)
    return se3.transform_from(np.column_stack([x, y, z]), T_world_start[:3, 3])


def goal_directed_frames(T_world_start: np.ndarray, T_world_goal: np.ndarray) -> np.ndarray:
    """:func:`goal_directed_frame` for stacks (N, 4, 4): (N, 4, 4)."""
    d = T_world_goal[:, :3, 3] - T_world_start[:, :3, 3]
    n = se3.norms(d)
    x = np.where((n > 1e-9)[:, None], d / np.where(n > 1e-9, n, 1.0)[:, None], FALLBACK_X)
    x = np.where((np.abs(x @ GRAVITY) > 0.999)[:, None], FALLBACK_X, x)
    y = se3.cross(GRAVITY, x)
    y /= se3.norms(y, keepdims=True)
    z = se3.cross(x, y)
    out = np.tile(np.eye(4), (len(d), 1, 1))
    out[:, :3, 0], out[:, :3, 1], out[:, :3, 2] = x, y, z
    out[:, :3, 3] = T_world_start[:, :3, 3]
    return out
