"""The records of an evaluation: one trial (:class:`Trial`) and one run of trials (:class:`RunResult`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..documents import TaskConfig
from ..interfaces import TrialResult


@dataclass
class Trial:
    """One trial's record: its index, grasp index, outcome and what it took."""

    index: int
    grasp: int
    result: TrialResult
    time_s: float
    candidate: int | None = None
    reason: str | None = None
    image: str | None = None
    config: dict[str, Any] = field(default_factory=dict)
    #: what perception saw (see :func:`perceive_trial`), None when the trial used the true poses
    perception: dict[str, Any] | None = None
    #: the trial's recording file (``tooluse eval --record``), None when not recorded
    recording: str | None = None

    @property
    def not_perceived(self) -> bool:
        """True when perception failed on this trial: it was not planned nor run (not "unreachable")."""
        return bool(self.perception) and "error" in self.perception

    def to_json(self) -> dict[str, Any]:
        """The trial as results.json holds it."""
        r = self.result
        out = {"index": self.index, "value": _num(r.value), "success": bool(r.success), "reachable": bool(r.reachable),
               "grasp": self.grasp, "time_s": round(self.time_s, 3), "perceived": not self.not_perceived,
               "details": {k: _num(v) for k, v in r.details.items()}, "config": self.config}
        for k in ("candidate", "reason", "image", "recording"):
            if getattr(self, k) is not None:
                out[k] = getattr(self, k)
        if self.perception is not None:
            out["perception"] = self.perception
        return out


@dataclass
class RunResult:
    """All trials of one task on one robot in one condition, with the summary of results.json."""

    task: str
    robot: str
    condition: str
    metric: str
    unit: str
    higher_is_better: bool
    seed: int
    trials: list[Trial]
    time_s: float = 0.0
    #: the perception back-end the method planned with; None: the configuration's true poses
    perception: str | None = None

    def summary(self) -> dict[str, Any]:
        """``mean`` and ``sd`` of the value over reachable trials (None when there is none),
        ``success_rate`` over all trials (an unreachable or unperceived trial counts as a failure),
        counts: ``unreachable`` (planned, but the robot cannot follow it) and ``not_perceived``
        (perception failed, so nothing was planned) apart, and ``moved_in``: trials that did not start at
        the plan's first pose (skipped or not clear: :mod:`.start`) but moved in to it in physics."""
        vals = np.array([t.result.value for t in self.trials if t.result.reachable], dtype=float)
        n = len(self.trials)
        ok = sum(t.result.success for t in self.trials)
        out = {"mean": _num(vals.mean()) if vals.size else None,
               "sd": _num(vals.std(ddof=1)) if vals.size > 1 else (0.0 if vals.size else None),
               "success_rate": ok / n if n else 0.0, "successes": ok, "trials": n,
               "unreachable": sum(not t.result.reachable and not t.not_perceived for t in self.trials),
               "not_perceived": sum(t.not_perceived for t in self.trials),
               "moved_in": sum(bool(t.result.details.get("moved_in")) for t in self.trials)}
        if self.perception is not None:
            out["perception"] = perception_summary(self.trials)
        return out

    def to_json(self) -> dict[str, Any]:
        """The ``results.json`` document."""
        return {"format": "tooluse.results/1", "task": self.task, "robot": self.robot, "condition": self.condition,
                "metric": self.metric, "unit": self.unit, "higher_is_better": self.higher_is_better,
                "seed": self.seed, "time_s": round(self.time_s, 2), "summary": self.summary(),
                **({"perception": self.perception} if self.perception is not None else {}),
                "trials": [t.to_json() for t in self.trials]}


def _num(x: Any) -> float | None:
    x = float(x)
    return round(x, 6) if np.isfinite(x) else None


def config_json(cfg: TaskConfig) -> dict[str, Any]:
    """A task configuration as a trial record holds it (no format field, no empty fields)."""
    return cfg.model_dump(mode="json", exclude_none=True, exclude={"format"})


def perception_summary(trials: list[Trial]) -> dict[str, Any]:
    """Median and largest perceived-vs-true errors over the trials perception succeeded on, and how
    many it failed on."""
    recs = [t.perception for t in trials if t.perception and "manipulandum_error_mm" in t.perception]
    out: dict[str, Any] = {"estimated": len(recs), "failed": sum(1 for t in trials if t.perception and "error" in t.perception)}
    for k in ("manipulandum_error_mm", "manipulandum_error_deg", "grasp_error_mm", "grasp_error_deg",
              "grasp_vote_error_mm", "grasp_vote_error_deg"):
        v = np.array([r[k] for r in recs if k in r], dtype=float)
        out[k] = {"median": _num(np.median(v)), "max": _num(v.max())} if v.size else None
    return out


__all__ = ["RunResult", "Trial", "config_json", "perception_summary"]
