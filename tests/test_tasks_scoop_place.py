"""Scoop: the toy's place in the tray decides whether the taught scoop gets under it (issue 13, item 4).

The scoop's floor rides up over the single layer of filler spheres to the toy's bottom, so its front
edge shoves the toy (on the spheres) until the toy meets the tray's front wall; the scoop gets under it
only where its front edge, at the end of the slide, reaches past the pinned toy. The trials' toy 3.5 cm
ahead of the tray's centre is too far from the wall (benchmarks/bench_scoop_place.py sweeps the place
and the yaw; docs/status/i13f.md, session 13, has the figures).
"""

from __future__ import annotations

import pytest

from tooluse.core.cli.eval import eval_robot
from tooluse.core.evaluation import trial_rng
from tooluse.core.evaluation.trials import trial_seed
from tooluse.core.tristar import learn_skill
from tooluse.plugins.tasks import scoop as S

from _benchmarks import load_benchmark

SEED, INDEX = 2, 0  # the eval configuration whose toy (3.8 cm ahead) the method fails at ideal realism


def _bench():
    return load_benchmark("bench_scoop_place")


@pytest.fixture(scope="module")
def trial():
    """The benchmark, the task, the UR5e, the skill of seed 2 and the eval's configuration 2:0."""
    task, robot = S.Scoop(), eval_robot("ur5e")
    base = task.sample_config(trial_rng(SEED, task.name, INDEX), robot.workspace)
    return _bench(), task, robot, learn_skill(task.demonstrate(20, SEED)), base


def _run(trial, ahead_m: float, yaw_deg: float, tray_m: float | None = None) -> dict:
    B, task, robot, skill, base = trial
    cfg = B.placed(base, ahead_m, 0.0, yaw_deg, tray_m)
    return B.run(task, robot, skill, cfg, task.grasps()[INDEX], trial_seed(SEED, task.name, INDEX))


def test_a_toy_near_the_tray_centre_is_shoved_against_the_front_wall_and_not_scooped(trial):
    """3.5 cm ahead (the trials' nearest): the floor rides up to the toy's bottom (planned 8 mm under it),
    the toy is shoved 4-5 cm to the front wall (its front face on the wall: centre 8 cm ahead, tray
    frame), past the scoop's front edge (14.5 cm along the scoop), and drops back: rating 0."""
    r = _run(trial, 0.035, 0.0)
    assert r["rating"] == 0.0, r
    assert r["floor_cm"] > 2 * S.FILLER_R_M * 100 - S.UNDER_M * 100 + 0.5, r  # rode up over the spheres
    assert r["push_cm"] > 4.0 and r["x_cm"] > 100 * (S.BOWL_X_M + S.BOWL[0] / 2), r
    assert r["toy_tray_cm"] > 100 * (S.TRAY_IN[0] / 2 - S.TOY_BODY[0] / 2) - 0.5, r  # at the front wall
    assert r["edge_tray_cm"] < r["toy_tray_cm"], r  # the front edge ends short of the toy's centre


def test_the_same_toy_is_scooped_with_the_walls_2_cm_nearer(trial):
    """The counterfactual that names the cause: the same toy place in a tray 4 cm shorter (the front wall
    4.5 cm from the toy's centre, not 6.5; the back wall 11.5 cm behind it, still behind the scoop's
    entry) stops the shove 2 cm earlier and the toy is scooped. (Only the front wall nearer, a tray 2 cm
    shorter with the toy 1 cm further ahead: 12/12 yaws too, benchmarks/bench_scoop_place.py.)"""
    r = _run(trial, 0.035, 0.0, tray_m=S.TRAY_IN[0] - 0.04)
    assert r["rating"] == 1.0, r
    assert r["push_cm"] < 3.5 and r["x_cm"] < 100 * (S.BOWL_X_M + S.BOWL[0] / 2), r


def test_a_toy_near_the_front_wall_is_scooped_across_and_along(trial):
    """6 cm ahead (the trials' farthest), the toy along and across the scoop: pushed ~2 cm, on the floor."""
    for yaw in (0.0, 90.0):
        r = _run(trial, 0.06, yaw)
        assert r["rating"] == 1.0 and r["push_cm"] < 3.0, (yaw, r)
