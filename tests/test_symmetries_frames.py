"""A mesh's symmetries whatever frame it is written in (issue 14, stop 18), and the perceived start of a
random-frame manipulandum taken among them in the frame the method plans in."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from tooluse.core import se3
from tooluse.core.documents import Pose, TaskConfig
from tooluse.core.evaluation import perception as E
from tooluse.core.substitution.evaluate import plan_config
from tooluse.plugins.tasks.substitutes.generate import make


def _random_frame(seed: int) -> np.ndarray:
    rng = np.random.default_rng([23, seed])
    T = trimesh.transformations.random_rotation_matrix(rng.random(3))
    T[:3, 3] = rng.uniform(-0.05, 0.05, 3)
    return T


def _same_group(A: list[np.ndarray], B: list[np.ndarray], atol: float = 1e-6) -> bool:
    return len(A) == len(B) and all(min(np.abs(a - b).max() for b in B) < atol for a in A)


BELL = trimesh.creation.revolve(np.array([(0, 0), (0.03, 0), (0.02, 0.05), (0, 0.06)]), sections=32)


@pytest.mark.parametrize(("shape", "order"), [
    ("block", 4), ("hex prism", 12), ("octagonal prism", 16), ("square block", 8), ("cube", 24), ("bell", 32),
    ("triangular prism", 6), ("mug", 1)])
def test_a_mesh_in_two_random_frames_has_its_convention_frames_symmetries_conjugated(shape, order):
    meshes = {"block": make("knock", "manipulandum", "block", 0), "hex prism": make("push", "manipulandum", "hex prism", 0),
              "octagonal prism": make("push", "manipulandum", "octagonal prism", 0), "mug": make("stir", "manipulandum", "mug", 0)}
    if shape in meshes:
        obj = meshes[shape]
        conv = obj.mesh().copy().apply_transform(obj.T_conv_obj)
    else:
        conv = {"square block": trimesh.creation.box((0.04, 0.04, 0.08)), "cube": trimesh.creation.box((0.04,) * 3),
                "bell": BELL, "triangular prism": trimesh.creation.cylinder(0.02, 0.05, sections=3)}[shape]
    S_conv = E.symmetries(conv)
    assert len(S_conv) == order
    for seed in (0, 1):
        T = _random_frame(seed)  # T_obj_conv: the convention frame in the mesh's new frame
        S_obj = E.symmetries(conv.copy().apply_transform(T))
        # the same maps, written in the new frame; the axis test in the mesh's frame alone finds only I there
        assert _same_group([se3.inv(T) @ S @ T for S in S_obj], S_conv), (shape, seed, len(S_obj))


def test_a_32_gon_has_its_64_symmetries_not_a_33_fold_turn():
    # one turn by 2 pi / 33 lands 0.06 mm from the next vertex at 1 cm: the axis test took it (264 maps)
    S = E.symmetries(trimesh.creation.cylinder(0.01, 0.05, sections=32))
    assert len(S) == 64
    key = np.array([M[:3, :].ravel() for M in S])
    for A in S[:8]:  # closed: every product is one of them
        P = np.array([(A @ B)[:3, :].ravel() for B in S])
        assert np.abs(P[:, None] - key[None]).max(axis=2).min(axis=1).max() < 1e-6


def test_a_random_frame_block_seen_upside_down_is_planned_upright():
    obj = make("knock", "manipulandum", "block", 0)  # written in a random frame
    mesh = obj.mesh()
    T_conv_obj = obj.T_conv_obj  # the method's estimate, exact here
    start = se3.transform_from(se3.so3_exp([0, 0, 0.4]), [0.5, 0.0, 0.0])
    cfg = TaskConfig(manipulandum_start=Pose.from_matrix(start), manipulandum_goal=Pose.from_matrix(start))
    T_body = start @ T_conv_obj
    S = E.symmetries(mesh)
    assert len(S) == 4
    flips = [A for A in S if (T_body @ A @ se3.inv(T_conv_obj))[2, 2] < -0.99]  # the block upside down
    assert flips
    seen = T_body @ flips[0]  # what a sensor may report: the same block, its frame turned over
    up = plan_config(cfg, seen, T_conv_obj, S).manipulandum_start.matrix()
    assert up[2, 2] > 0.999
    assert np.allclose(up[:3, 3], start[:3, 3], atol=1e-6)
    # the same block taken as seen (no symmetries): planned upside down
    assert plan_config(cfg, seen, T_conv_obj).manipulandum_start.matrix()[2, 2] < -0.99


def test_a_flat_mesh_keeps_the_axis_test_of_its_own_frame():
    sheet = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], [[0, 1, 2], [1, 3, 2]])
    assert E.geometry_frames(sheet) == []
    assert len(E.symmetries(sheet)) == 8  # a square's quarter turns, each also turned over
