"""push plugin: demonstrations valid, the evaluator fails on a wrong trajectory, one trial on UR5e."""

import numpy as np
import pytest

from tooluse.core.documents import Demonstrations, Pose, TaskConfig, loads_document
from tooluse.core.evaluation import evaluate_task, plan_method, run_trajectory, trial_rng
from tooluse.core.interfaces import Task
from tooluse.core.tristar import learn_skill
from tooluse.plugins.robots import ur5e
from tooluse.plugins.tasks.push import TASK


@pytest.fixture(scope="module")
def learned():
    demos = TASK.demonstrate(20, seed=0)
    return demos, learn_skill(demos)


def test_plugin_satisfies_the_task_protocol_with_three_grasps():
    assert isinstance(TASK, Task)
    gs = TASK.grasps()
    assert len(gs) >= 3 and all(not np.allclose(a, b) for i, a in enumerate(gs) for b in gs[i + 1:])
    assert np.allclose(TASK.training_grasp(), gs[0])


def test_demonstrations_validate_against_the_schema(learned):
    demos, skill = learned
    again = loads_document(demos.model_dump_json(), Demonstrations)
    assert again.task == "push" and len(again.demonstrations) == 20
    assert skill.task_type == "infinite_effects" and skill.contact.kind == "unique"
    # varied starts and goals
    starts = np.array([d.manipulandum_start.position for d in demos.demonstrations])
    assert starts[:, :2].std(axis=0).min() > 0.03


def test_configurations_lie_in_the_workspace():
    robot = ur5e.create()
    for i in range(10):
        cfg = TASK.sample_config(trial_rng(0, "push", i), robot.workspace)
        for p in (cfg.manipulandum_start.position, cfg.manipulandum_goal.position):
            assert robot.workspace.contains([p[0], p[1], 0.1])


def _footprint(T: np.ndarray) -> np.ndarray:
    corners = np.array([[a, b, 0.0] for a in (-0.02, 0.02) for b in (-0.02, 0.02)])
    return (T[:3, :3] @ corners.T).T[:, :2] + T[:2, 3]


@pytest.mark.parametrize("robot_name", ["ur5e", "baxter", "youbot"])
def test_the_block_starts_and_ends_wholly_on_the_table(robot_name):
    """Every sampled start and goal keeps the whole 4 cm block on the table's top. Before, a goal
    could lie up to 1.75 cm past the rake's box, and the UR5e's box begins at the table's edge: seed
    2's trial 7 asked for a goal at x = 0.244 m, off the table (x >= 0.25), and the block pushed
    there fell (a 626 cm "error")."""
    from tooluse.core.taskkit import TABLE_XY, on_table
    import importlib

    robot = importlib.import_module(f"tooluse.plugins.robots.{robot_name}").create()
    assert not on_table(_footprint(Pose(position=[0.244, -0.077, 0.02], quaternion=[0, 0, 0, 1]).matrix()))
    for seed in range(3):
        for i in range(100):
            cfg = TASK.sample_config(trial_rng(seed, "push", i), robot.workspace)
            for pose in (cfg.manipulandum_start, cfg.manipulandum_goal):
                feet = _footprint(pose.matrix())
                assert on_table(feet), (robot_name, seed, i, feet, TABLE_XY)


def test_the_table_constant_is_the_default_tables_top():
    from tooluse.core.sim import World
    from tooluse.core.taskkit import TABLE_XY

    world = World()
    lo, hi = world.client.getAABB(world.add_table())
    assert np.allclose([lo[0], lo[1]], TABLE_XY[0], atol=1e-3) and np.allclose([hi[0], hi[1]], TABLE_XY[1], atol=1e-3)
    assert abs(hi[2]) < 1e-3


def test_evaluator_fails_on_a_trajectory_for_the_wrong_goal(learned):
    _, skill = learned
    robot = ur5e.create()
    cfg = TASK.sample_config(trial_rng(0, "push", 0), robot.workspace)
    goal = cfg.manipulandum_goal.matrix()
    wrong_goal = goal.copy()
    wrong_goal[:3, 3] += (goal[:3, 3] - cfg.manipulandum_start.matrix()[:3, 3]) * -0.5  # half-way only
    wrong = TaskConfig(manipulandum_start=cfg.manipulandum_start, manipulandum_goal=Pose.from_matrix(wrong_goal))
    g = TASK.grasps()[0]
    good = run_trajectory(TASK, robot, cfg, g, *plan_method(skill, robot, cfg, g)[:4])
    bad = run_trajectory(TASK, robot, cfg, g, *plan_method(skill, robot, wrong, g)[:4])
    assert good.success and good.value < 0.5
    assert not bad.success and bad.value > 3.0


def test_one_trial_end_to_end_on_ur5e(learned, tmp_path):
    demos, skill = learned
    run = evaluate_task(TASK, ur5e.create(), skill, trials=1, seed=3, image_dir=tmp_path, demos=demos)
    t = run.trials[0]
    assert t.result.reachable and t.result.success, t.reason
    assert t.result.value < 0.5
    assert (tmp_path / "trial_00.png").stat().st_size > 1000
