"""Drawn (visual-only) parts of a recording: a parallel gripper at the flange, closed on the held tool.

The physics holds a tool by a friction constraint at the flange (``tooluse.core.sim.GripHold``, the
Robotiq 2F-85's force and torque limits), with no finger bodies; the robot plugins' URDFs end at the
flange. So that a replay does not show the tool floating at the flange, :func:`parallel_gripper`
draws a palm and two fingers around the tool where it meets the flange. The sizes are of the order of
a 2F-85's fingers, not its shape, and nothing here touches the physics: the recording marks the track
``visual_only``.
"""

from __future__ import annotations

import numpy as np

from ._document import Blob, MeshPart

#: how far the drawn fingers reach along the flange's z axis, their width, thickness and the palm's
#: thickness (m)
FINGER_LENGTH_M = 0.045
FINGER_WIDTH_M = 0.022
FINGER_THICK_M = 0.008
PALM_THICK_M = 0.012
#: the drawn gripper's colour (dark grey)
GRIPPER_RGBA = (0.22, 0.22, 0.25, 1.0)


def _box(centre: np.ndarray, size: np.ndarray) -> MeshPart:
    import trimesh

    m = trimesh.creation.box(size)
    return MeshPart(vertices=Blob.of(np.asarray(m.vertices) + centre), faces=Blob.of(m.faces, "int32"), rgba=GRIPPER_RGBA)


def parallel_gripper(tool_vertices: np.ndarray) -> list[MeshPart]:
    """A palm on the flange and two fingers (boxes, the flange frame, metres) closed on the tool:
    ``tool_vertices`` (N, 3) are the tool's points in the flange frame. The fingers close along
    whichever of the flange's x and y axes the tool is thinner across in the first
    :data:`FINGER_LENGTH_M` below the flange, touching its outermost points there; with no tool
    points there they close on the flange's axis, 2 cm apart."""
    V = np.asarray(tool_vertices, dtype=float).reshape(-1, 3)
    grip = V[(V[:, 2] >= -1e-3) & (V[:, 2] <= FINGER_LENGTH_M)]
    if len(grip) < 3:
        lo, hi = np.array([-0.01, -0.01]), np.array([0.01, 0.01])
    else:
        lo, hi = grip[:, :2].min(axis=0), grip[:, :2].max(axis=0)
    across = int(np.argmin(hi - lo))  # 0: the fingers close along x, 1: along y
    along = 1 - across
    mid = (lo + hi) / 2
    parts = []
    for side, edge in ((-1.0, lo[across]), (1.0, hi[across])):
        c = np.zeros(3)
        c[across] = edge + side * FINGER_THICK_M / 2
        c[along] = mid[along]
        c[2] = FINGER_LENGTH_M / 2
        size = np.zeros(3)
        size[across], size[along], size[2] = FINGER_THICK_M, FINGER_WIDTH_M, FINGER_LENGTH_M
        parts.append(_box(c, size))
    palm = np.zeros(3)
    palm[across] = hi[across] - lo[across] + 2 * FINGER_THICK_M + 0.01
    palm[along], palm[2] = FINGER_WIDTH_M + 0.02, PALM_THICK_M
    centre = np.zeros(3)
    centre[across], centre[along], centre[2] = mid[across], mid[along], -PALM_THICK_M / 2
    parts.append(_box(centre, palm))
    return parts


__all__ = ["FINGER_LENGTH_M", "FINGER_THICK_M", "FINGER_WIDTH_M", "GRIPPER_RGBA", "PALM_THICK_M", "parallel_gripper"]
