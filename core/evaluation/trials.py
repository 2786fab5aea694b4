"""The trial runner: :func:`evaluate_task` runs the trials of one task on one robot in one condition
(the package's docstring describes a trial)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..documents import Skill
from ..errors import DocumentError, TaskFailed
from ..interfaces import Task, TrialResult
from ..robot import Robot
from ..sim import ROBOTIQ_2F85
from ..tristar import learn_skill
from .baselines import plan_baseline, plan_method, retarget_keys
from .perception import PERCEPTION_DETAILS, perceive_trial
from .physics import run_trajectory
from .records import RunResult, Trial, config_json

#: the start of the reason of a trial whose perception failed (it was never planned nor run)
NOT_PERCEIVED = "not perceived: "
#: the method, the paper's baseline (section 3.3.1) and the retargeted baseline (:func:`.baselines.retarget_keys`)
CONDITIONS = ("method", "baseline", "retargeted")

def trial_rng(seed: int, task: str, index: int) -> np.random.Generator:
    """The generator of one trial's configuration: the same for both conditions and every run."""
    return np.random.default_rng([seed, index, sum(task.encode())])


def trial_seed(seed: int, task: str, index: int) -> int:
    """One integer for one trial (a 63-bit draw of :func:`trial_rng`'s entropy): what the robot's and
    the perception back-end's generators are reseeded with before it."""
    return int(np.random.SeedSequence([seed, index, sum(task.encode()), 19]).generate_state(2, np.uint64)[0] >> 1)


def _reseed(obj: Any, seed: int) -> None:
    """``obj.reseed(seed)`` where ``obj`` has one (a robot's IK restarts, a camera's noise)."""
    fn = getattr(obj, "reseed", None)
    if callable(fn):
        fn(seed)


def evaluate_task(task: Task, robot: Robot, skill: Skill | None = None, trials: int = 10, seed: int = 0,
                  condition: str = "method", image_dir: str | Path | None = None, demos: Any = None,
                  on_trial: Callable[[Trial], None] | None = None, perception: Any = None,
                  taught: Any = None, perceived: dict[Any, Any] | None = None, strips: bool = False,
                  gripper: Any = ROBOTIQ_2F85, record: Callable[[int], str | Path] | None = None,
                  record_rate_hz: float | None = 30.0, indices: Any = None) -> RunResult:
    """Run ``trials`` trials of ``task`` on ``robot`` in one condition (:data:`CONDITIONS`).

    ``skill`` is learned from ``taught`` (default ``demos``, default ``task.demonstrate(20, seed)``)
    when not given (method). The baselines draw their demonstration per trial from ``demos`` (the
    end-effector path, which the robot's encoders record exactly); ``retargeted`` moves it from the
    start the demonstration recorded (``taught``'s, as perceived while teaching) to the trial's
    start (the perceived one when ``perception`` is given). Configurations, grasps and the drawn
    demonstration depend only on ``seed``, the task and the trial index, so every condition sees
    the same ones. ``on_trial`` is called after every trial (a progress bar).

    ``perception`` (a ``Perception`` back-end, or None for the configuration's true poses): method
    and retargeted trials plan with the manipulandum pose (method: and the grasp) it perceives
    (:func:`perceive_trial`) while physics runs the true ones; each trial records what it saw
    (``Trial.perception``, and the errors in its details). ``perceived`` (a dict kept by the caller
    across conditions, keyed by trial index) shares one perception per trial between conditions.
    The paper's baseline does not look at the manipulandum. ``strips``: each trial's picture is a
    strip of four frames (:mod:`.media`) instead of the last frame. ``gripper``: what holds the tool
    (:func:`.physics.run_trajectory`; None welds it to the flange, as before the gripper existed).
    ``record``: trial index -> file; each trial's physics is recorded there
    (:mod:`tooluse.core.recording`, poses at ``record_rate_hz``, None: every physics step) with its
    figures (value, success, reason), and ``Trial.recording`` names the file.

    ``indices``: run only these trial indices (of ``range(trials)``; :mod:`.parallel` gives each
    worker some). A trial depends only on ``seed``, the task, its index and the condition: the
    robot's and the perception back-end's generators, where they have ``reseed(seed)``, are
    reseeded from :func:`trial_seed` before it, so a trial gives the same result alone, in a
    longer run or in another process.
    """
    if condition not in CONDITIONS:
        raise DocumentError(f"condition: expected one of {', '.join(CONDITIONS)}, got {condition!r}")
    t_run = time.perf_counter()
    if demos is None:
        demos = task.demonstrate(20, seed)
    taught = demos if taught is None else taught
    if skill is None and condition == "method":
        skill = learn_skill(taught)
    grasps = task.grasps()
    out = RunResult(task.name, robot.name, condition, task.metric, task.unit, task.higher_is_better, seed, [])
    use_perception = perception is not None and condition in ("method", "retargeted")
    if use_perception:
        out.perception = getattr(perception, "name", type(perception).__name__)
    perceived = {} if perceived is None else perceived
    img_dir = Path(image_dir) if image_dir is not None else None
    if img_dir is not None:
        img_dir.mkdir(parents=True, exist_ok=True)
    for i in (range(trials) if indices is None else indices):
        t0 = time.perf_counter()
        _reseed(robot, trial_seed(seed, task.name, i))
        rng = trial_rng(seed, task.name, i)
        cfg = task.sample_config(rng, robot.workspace)
        k_demo = int(rng.integers(len(demos.demonstrations)))
        g = i % len(grasps)
        grasp = grasps[g]
        image = str(img_dir / f"trial_{i:02d}.png") if img_dir is not None else None
        trial = Trial(i, g, TrialResult(float("nan"), False, False), 0.0, config=config_json(cfg))
        rec = trial_recorder(record, f"{task.name} on {robot.name} ({condition}), seed {seed}, trial {i}", record_rate_hz)
        try:
            plan_cfg, plan_grasp = cfg, grasp
            if use_perception:
                got, captures = _perceived(perceived, i, task, robot, cfg, grasp, perception, seed, rec is not None)
                if rec is not None:
                    _record_captures(rec, captures)
                if isinstance(got, dict):  # perception failed: the trial fails with the reason, never planned
                    trial.perception = got
                    raise TaskFailed(f"{NOT_PERCEIVED}{got['error']}")
                plan_cfg, plan_grasp, trial.perception = got
                if rec is not None:  # where perception put the object (the physics runs the true pose)
                    rec.marker("perceived manipulandum", "perceived", plan_cfg.manipulandum_start.matrix(), 0.04)
                trial.result.details.update({k: trial.perception[k] for k in PERCEPTION_DETAILS})
            if condition == "method":
                joints, labels, commanded, rep, cand = plan_method(skill, robot, plan_cfg, plan_grasp)
            else:
                keys = [k.matrix() for k in demos.demonstrations[k_demo].tool_keyframes]
                if condition == "retargeted":
                    keys = retarget_keys(keys, taught.demonstrations[k_demo].manipulandum_start.matrix(),
                                         plan_cfg.manipulandum_start.matrix())
                joints, labels, commanded, rep, cand = plan_baseline(task, robot, keys, grasp)
            trial.candidate = cand
            trial.result = run_trajectory(task, robot, cfg, grasp, joints, labels, commanded, rep, condition, image,
                                          gripper=gripper, strip=strips, recorder=rec)
            if trial.perception is not None:
                trial.result.details.update({k: trial.perception[k] for k in PERCEPTION_DETAILS})
            trial.image = Path(image).name if image else None
        except TaskFailed as exc:
            trial.reason = str(exc)
        if rec is not None:
            trial.recording = str(save_trial_recording(rec, record(i), task, trial, condition))
        trial.time_s = time.perf_counter() - t0
        out.trials.append(trial)
        if on_trial is not None:
            on_trial(trial)
    out.time_s = time.perf_counter() - t_run
    return out


def trial_recorder(record: Any, title: str, rate_hz: float | None) -> Any:
    """A trial's :class:`~tooluse.core.recording.Recorder` when ``record`` (trial index -> file) is
    given, else None."""
    if record is None:
        return None
    from ..recording import Recorder

    return Recorder("trial", title, rate_hz)


def save_trial_recording(rec: Any, path: str | Path, task: Task, trial: Trial, condition: str) -> Path:
    """Write a trial's recording with its figures: metric and value, success, reachable, reason, details."""
    r = trial.result
    rec.figures.update({"task": task.name, "condition": condition, "trial": trial.index, "grasp": trial.grasp,
                        "metric": f"{task.metric} ({task.unit})", "value": float(r.value),
                        "success": bool(r.success), "reachable": bool(r.reachable),
                        "reason": trial.reason or ("" if r.success else "criterion not met")})
    rec.figures.update({k: v for k, v in r.details.items() if isinstance(v, (int, float))})
    return rec.save(path)


def _perceived(cache: dict[Any, Any], i: int, task: Task, robot: Robot, cfg: Any, grasp: np.ndarray,
               perception: Any, seed: int = 0, captures: bool = False) -> tuple[Any, list[dict[str, Any]]]:
    """Trial ``i``'s :func:`perceive_trial` (``(config, grasp, record)``, or the record of its failure),
    once per trial, robot and configuration however many conditions ask (``cache``); the back-end
    reseeded for the trial (:func:`trial_seed` of ``seed``) first. With ``captures`` (recording), a
    back-end that can keep its cameras' captures (``keep_captures``, ``take_captures()``: the rgbd
    one) is asked to, and they are returned beside the result (else an empty list)."""
    key = (i, robot.name, json.dumps(config_json(cfg), sort_keys=True))
    keeps = captures and hasattr(perception, "take_captures")
    if key not in cache or (keeps and ("captures",) + key not in cache):
        name = getattr(perception, "name", type(perception).__name__)
        _reseed(perception, trial_seed(seed, task.name, i))
        if keeps:
            perception.keep_captures = True
            perception.take_captures()
        try:
            cache[key] = perceive_trial(task, robot, cfg, grasp, perception)
        except TaskFailed as exc:
            cache[key] = {"backend": name, "error": str(exc)}
        finally:
            if keeps:
                cache[("captures",) + key] = perception.take_captures()
                perception.keep_captures = False
    got = cache[key]
    shots = cache.get(("captures",) + key, []) if captures else []
    return (dict(got) if isinstance(got, dict) else (got[0], got[1], dict(got[2]))), shots


def _record_captures(rec: Any, captures: list[dict[str, Any]]) -> None:
    """The perception cameras' captures in a trial's recording (before its physics, at time 0): per
    capture the camera's pose, its cloud and its depth image (near light, far dark)."""
    for k, c in enumerate(captures):
        name = f"perception/{c['camera']}/{k:02d}"
        rec.marker(f"{name}/camera", "camera", c["T_world_cam"], 0.05)
        rec.cloud(name, 0.0, c["points"], max_points=8000)
        d = np.asarray(c["depth"], dtype=float)
        ok = np.isfinite(d)
        g = np.zeros(d.shape, dtype=np.uint8)
        if ok.any():
            lo, hi = np.percentile(d[ok], [1, 99])
            g[ok] = (255 * (1.0 - np.clip((d[ok] - lo) / max(hi - lo, 1e-6), 0.0, 1.0))).astype(np.uint8)
        rec.image(f"{name}/depth", 0.0, np.repeat(g[..., None], 3, axis=2))

__all__ = ["CONDITIONS", "NOT_PERCEIVED", "evaluate_task", "save_trial_recording", "trial_recorder", "trial_rng",
           "trial_seed"]
