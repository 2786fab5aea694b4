"""``tooluse eval --workers N``: trials in processes give what a serial run gives for the same seed."""

from __future__ import annotations

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from tooluse.core import cli_eval, se3
from tooluse.core.cli.eval import eval_robot
from tooluse.core.evaluation import evaluate_task
from tooluse.core.evaluation.parallel import (Chunk, guided_pieces, merge_runs, open_pool, plan_chunks, run_chunks, split_trials,
                                               without_clocks)
from tooluse.core.interfaces import GraspEstimate, PoseEstimate
from tooluse.core.tristar import learn_skill
from tooluse.plugins.tasks.push import TASK as PUSH


def _record(run):
    """A run's results.json without the clocks."""
    return without_clocks(run.to_json())


class NoisyPerception:
    """Poses off the truth by a draw from its own generator (like a camera's noise); ``reseed``able."""

    name = "noisy"

    def __init__(self) -> None:
        self.rng = np.random.default_rng(0)

    def reseed(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def estimate_object_pose(self, world, name, model_mesh=None):
        return PoseEstimate(se3.transform_from(p=[*self.rng.normal(0, 0.003, 2), 0]) @ world.pose(name), 0.9, "noisy")

    def estimate_tool_in_gripper(self, world, robot, tool_name, tool_mesh=None):
        F, T = robot.flange_pose(), world.pose(tool_name)
        return GraspEstimate(se3.inv(F) @ T, T, F, 0.95, "noisy")


@pytest.fixture(scope="module")
def learned():
    demos = PUSH.demonstrate(20, 0)
    return demos, demos, learn_skill(demos)


@pytest.fixture(scope="module")
def serial(learned):
    demos, _, skill = learned
    return evaluate_task(PUSH, eval_robot("ur5e"), skill, 2, 0, "method", None, demos)


def test_split_trials_covers_every_index_once_in_order():
    for n, w in [(1, 1), (2, 2), (7, 2), (10, 3), (30, 4)]:
        parts = split_trials(n, w)
        assert [i for p in parts for i in p] == list(range(n))
        assert len(parts) <= 2 * w
    with pytest.raises(ValueError, match="at least 1"):
        split_trials(0, 2)


def test_trials_run_alone_or_in_pieces_equal_the_whole_run(learned, serial):
    demos, _, skill = learned
    robot = eval_robot("ur5e")
    late = evaluate_task(PUSH, robot, skill, 2, 0, "method", None, demos, indices=[1])
    early = evaluate_task(PUSH, robot, skill, 2, 0, "method", None, demos, indices=[0])
    assert [t.index for t in late.trials] == [1]
    merged = merge_runs([late, early])  # out of order, as the pool returns them
    assert [t.index for t in merged.trials] == [0, 1]
    assert _record(merged) == _record(serial)
    assert merged.time_s == pytest.approx(late.time_s + early.time_s)


def test_a_trials_perception_does_not_depend_on_the_trials_before_it(learned):
    demos, _, skill = learned
    robot = eval_robot("ur5e")
    whole = evaluate_task(PUSH, robot, skill, 2, 0, "method", None, demos, perception=NoisyPerception())
    alone = evaluate_task(PUSH, robot, skill, 2, 0, "method", None, demos, perception=NoisyPerception(), indices=[1])
    err = [t.result.details["manipulandum_error_mm"] for t in whole.trials]
    assert err[0] != err[1]  # the noise differs between trials ...
    assert alone.trials[0].result.details["manipulandum_error_mm"] == err[1]  # ... and not with the history


def test_two_worker_processes_give_the_serial_results(learned, serial):
    chunks = [Chunk(0, "push", "ur5e", ("method",), (i,), 2, (None,)) for i in (0, 1)]
    got = run_chunks(chunks, {(0, "push"): learned}, 2, eval_robot)
    assert list(got) == [(0, "push", "ur5e", "method")]
    assert _record(got[(0, "push", "ur5e", "method")]) == _record(serial)


def test_workers_out_of_range_exits_2():
    app = typer.Typer()
    cli_eval.register(app)
    app.command("noop")(lambda: None)
    r = CliRunner().invoke(app, ["eval", "--task", "push", "--workers", "0", "--trials", "1"])
    assert r.exit_code == 2 and "--workers: expected 1 to 256, got 0" in r.stderr


def test_guided_pieces_shrink_to_single_trials():
    for n, w in [(1, 1), (2, 2), (7, 2), (16, 2), (30, 4), (100, 3)]:
        parts = guided_pieces(n, w)
        assert [i for p in parts for i in p] == list(range(n))
        sizes = [len(p) for p in parts]
        assert sizes == sorted(sizes, reverse=True) and sizes[-1] == 1
        assert sizes[0] == -(-n // (2 * w))  # the first a 1 / (2 w) share
    assert [len(p) for p in guided_pieces(16, 2)] == [4, 3, 3, 2, 1, 1, 1, 1]  # a quarter of what is left
    with pytest.raises(ValueError, match="at least 1"):
        guided_pieces(0, 2)


def test_chunks_are_planned_dearest_first_and_cover_every_trial_once():
    cheap = Chunk(0, "push", "ur5e", ("method",), tuple(range(8)), 8, (None,))
    dear = Chunk(0, "stir", "ur5e", ("method", "baseline"), tuple(range(8)), 8, (None, None))
    plan = plan_chunks([(cheap, 1.0), (dear, 2.0)], 2)
    cost = [len(c.indices) * len(c.conditions) * (2.0 if c.task == "stir" else 1.0) for c in plan]
    assert cost == sorted(cost, reverse=True)
    assert plan[0].task == "stir" and plan[-1].task == "push" and len(plan[-1].indices) == 1
    for task in ("push", "stir"):
        assert sorted(i for c in plan if c.task == task for i in c.indices) == list(range(8))
        assert all(c.conditions == (cheap if task == "push" else dear).conditions for c in plan if c.task == task)


def _warmed() -> bool:
    from tooluse.core.evaluation import parallel

    return "plugins" in parallel._STATE and "push" in parallel._STATE["plugins"].objects("tasks")


def test_the_pools_workers_start_with_the_plugins_loaded():
    with open_pool(1) as pool:  # forked from here, or from the fork server where this process has threads
        assert pool.submit(_warmed).result()


def test_workers_from_the_fork_server_load_the_plugins_themselves():
    import threading

    stop = threading.Event()
    t = threading.Thread(target=stop.wait, daemon=True)  # a thread here: open_pool must not fork this process
    t.start()
    try:
        with open_pool(1) as pool:
            assert pool.submit(_warmed).result()
    finally:
        stop.set()
