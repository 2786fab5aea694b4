"""Seeds and spread: a run repeated on K seeds, summarised as the mean with a 95 % interval.

The interval is Student's t over the K per-seed means (each seed draws its own demonstrations, skill,
configurations and grasps, so seeds are the independent repeats); with one seed it is over that
seed's reachable trials, and says so (``over``).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def mean_ci95(values: Any) -> tuple[float | None, float | None, float | None]:
    """``(mean, low, high)`` of the finite ``values``: the mean with Student's t 95 % interval
    (``mean -+ t(0.975, n-1) * sd / sqrt(n)``); ``(mean, None, None)`` for one value, all None for none."""
    v = np.asarray([x for x in np.asarray(values, dtype=float).ravel() if np.isfinite(x)], dtype=float)
    if v.size == 0:
        return None, None, None
    m = float(v.mean())
    if v.size == 1:
        return m, None, None
    from scipy.stats import t

    h = float(t.ppf(0.975, v.size - 1) * v.std(ddof=1) / np.sqrt(v.size))
    return m, m - h, m + h


def aggregate(runs: list[Any]) -> dict[str, Any]:
    """The summary of one task, robot and condition over the runs of several seeds
    (:class:`~tooluse.core.evaluation.RunResult` each): the mean value and success rate with their
    95 % intervals, the per-seed means, and the pooled counts."""
    sums = [r.summary() for r in runs]
    seeds = [r.seed for r in runs]
    if len(runs) > 1:
        over = "seeds"
        mean, lo, hi = mean_ci95([s["mean"] if s["mean"] is not None else np.nan for s in sums])
        rate, rlo, rhi = mean_ci95([s["success_rate"] for s in sums])
    else:
        over = "trials"
        r = runs[0]
        mean, lo, hi = mean_ci95([t.result.value for t in r.trials if t.result.reachable])
        rate, rlo, rhi = mean_ci95([float(t.result.success) for t in r.trials])
    slips = [t.result.details.get("grasp_slip_mm") for r in runs for t in r.trials if t.result.reachable]
    slips = [s for s in slips if s is not None]
    return {"seeds": seeds, "over": over, "mean": mean, "ci95": [lo, hi] if lo is not None else None,
            "success_rate": rate, "success_ci95": [rlo, rhi] if rlo is not None else None,
            "per_seed_mean": [s["mean"] for s in sums], "per_seed_success_rate": [s["success_rate"] for s in sums],
            "successes": sum(s["successes"] for s in sums), "trials": sum(s["trials"] for s in sums),
            "unreachable": sum(s["unreachable"] for s in sums),
            "not_perceived": sum(s.get("not_perceived", 0) for s in sums),
            "moved_in": sum(s.get("moved_in", 0) for s in sums),
            "grasp_slip_mm_median": float(np.median(slips)) if slips else None,
            "grasp_slip_mm_max": float(np.max(slips)) if slips else None}


__all__ = ["aggregate", "mean_ci95"]
