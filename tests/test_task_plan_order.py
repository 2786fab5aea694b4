"""The task planner's answer does not depend on the process's string hashes: pyperplan grounds
through sets, and A* breaks its ties by the operators' order, so without a fixed order two processes
with the same seed could search other plans (the search's samples and times then differ)."""

import os
import subprocess
import sys

PROBE = r"""
from pyperplan.planner import _ground, _parse
from pathlib import Path
import tempfile
from tooluse.plugins.planners import task as T
things, regions = ["celery", "radish", "cup"], ["table", "sink", "stove"]
init = ({("at", t, "table") for t in things} | {("handempty",)} | {("movable", t) for t in things}
        | {("reachable", r) for r in regions} | {("free", "sink"), ("free", "stove")}
        | {(k, t, r) for k in ("can-pick", "can-place") for t in things for r in regions})
goal = {("at", "celery", "sink"), ("at", "radish", "stove")}
captured = []
real = T.astar_search
T.astar_search = lambda task, h: captured.append([op.name for op in task.operators]) or real(task, h)
plan = T.solve(things, regions, init, goal)
print(repr((plan, captured[0])))
"""


def _run(hash_seed: str) -> str:
    env = dict(os.environ, PYTHONHASHSEED=hash_seed)
    return subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True,
                          check=True, timeout=120).stdout


def test_the_plan_and_the_operators_order_are_the_same_under_other_string_hashes():
    a, b, c = _run("1"), _run("2"), _run("3")
    assert a and a == b == c
    plan, ops = eval(a)
    assert plan and len(ops) >= 18  # a real search: a plan, and the operators grounded
