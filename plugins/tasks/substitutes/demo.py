"""The demo's Star 2 step: a stir learned with the spatula and bowl, done with a ladle in a bigger
bowl (both never seen in the demonstrations), with the alignment picture and a trial's last frame.

Registered by the entry point ``substitutes`` (group ``tooluse``); about 15 s.
"""

from __future__ import annotations

import time
from typing import Any

from tooluse.core.hookspecs import hookimpl

#: the demo's task and pair (index into ``substitutes(task)``), and its trials per condition
TASK, PAIR, TRIALS = "stir", 2, 3


class SubstituteDemoStep:
    """One task with a substitute tool and manipulandum: method vs random-contact baseline."""

    name = "Star 2: a substitute tool and manipulandum"
    order = 30

    def run(self, ctx: Any) -> dict[str, str]:
        """Learn the task from its plugin, align the substitutes, run trials, write the pictures."""
        from tooluse.core.substitution.evaluate import baseline_skill, evaluate_substitute
        from tooluse.core.substitution.plot import plot_alignment
        from tooluse.core.substitution.skill import substitute_skill
        from tooluse.core.tristar import learn_skill
        from tooluse.plugins.robots import ur5e

        from .adapters import held_points, make_task, source_meshes
        from .catalog import substitutes

        t0 = time.perf_counter()
        trials = 1 if getattr(ctx, "quick", False) else TRIALS  # --quick: one trial per condition
        tool, man = substitutes(TASK)[PAIR]
        task = make_task(TASK, tool, man)
        skill = learn_skill(task.demonstrate(20, ctx.seed))
        src_tool, src_man = source_meshes(TASK)
        # the grasp cue: the robot holds the substitute at its first grasp, as it holds the source at its own
        res = substitute_skill(skill, src_tool, tool.mesh(), src_man, man.mesh(), tool.name, man.name, seed=ctx.seed,
                               held=held_points(TASK, tool))
        out = ctx.out_dir / "star2"
        out.mkdir(parents=True, exist_ok=True)
        plot_alignment(res, out / "alignment.png", f"{TASK}: {tool.name} + {man.name} for {skill.tool.name} + {skill.manipulandum.name}")
        robot = ur5e.create()
        runs = {c: evaluate_substitute(task, robot, res.skill, trials, ctx.seed, c, lambda rng: baseline_skill(res, rng),
                                       image_dir=out / c) for c in ("method", "baseline")}
        ctx.results["star2"] = runs

        def cell(run: Any) -> str:
            s = run.summary()
            return "unreachable" if s["mean"] is None else f"{s['mean']:.1f} ± {s['sd']:.1f} ({s['successes']}/{s['trials']})"

        sub = res.skill.substitution
        img = runs["method"].trials[-1].image
        md = [f"## {self.name}", "",
              f"The {TASK} skill learned from 20 demonstrations with the {skill.tool.name} and the "
              f"{skill.manipulandum.name} is applied to a **{tool.name}** ({tool.source}) in a **{man.name}** "
              f"({man.source}), neither seen in the demonstrations. The tool aligns by its {sub.tool.step} step "
              f"(score {sub.tool.score_m * 1000:.1f} mm), the bowl by its {sub.manipulandum.step} step; the stir is "
              f"scaled by {sub.functional_scale:.2f}, the ratio of the bowls' inner radii, about the bowl's own axis "
              f"(docs/star2.md, section 3). "
              f"{trials} trial(s) per condition on the UR5e in pybullet ({time.perf_counter() - t0:.0f} s; the "
              f"full figures: `python benchmarks/bench_star2.py`).", "",
              f"| condition | {runs['method'].metric} ({runs['method'].unit}) |", "|---|---|",
              f"| method (alignment) | {cell(runs['method'])} |",
              f"| baseline (random contact area and pose) | {cell(runs['baseline'])} |", "",
              "![alignment: source green, substitute blue, contact areas dark green and red](star2/alignment.png)"]
        if img:
            md.append(f"![last frame of a trial](star2/method/{img})")
        return {"markdown": "\n".join(md) + "\n"}


@hookimpl
def tooluse_demo_steps() -> list[Any]:
    """The Star 2 demo step."""
    return [SubstituteDemoStep()]


@hookimpl
def tooluse_cli() -> list[tuple[str, Any]]:
    """The ``substitutes`` command group (``tooluse substitutes generate``)."""
    from .cli import substitutes_app

    return [("substitutes", substitutes_app)]


__all__ = ["SubstituteDemoStep", "tooluse_cli", "tooluse_demo_steps"]
