"""``tooluse demo``: the main job end to end on embedded defaults, with a report.

Writes 20 noisy synthetic demonstrations of a push, a screw-drive, a stir and a letter, learns
each, applies the skills to configurations never demonstrated (push elsewhere, drive deeper,
stir three circles, write a bigger tilted R), scores the generated trajectories against the true
ones, and writes ``report.md`` with a picture. Then it learns push and knock from their task
plugins, runs them in physics on the UR5e, Baxter and youBot (and the baseline on the UR5e), and
adds their table, chart and last frames to the report. Plugins add steps through
``tooluse_demo_steps``.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from ..documents import Skill, dump_document
from ..plugins import get_plugin_manager
from ..synthetic import make_config, make_task, score_candidate
from ..tristar import apply_skill, learn_skill


@dataclass
class DemoContext:
    """What demo steps get: where to write, the skills learned so far, a console and the seed."""

    out_dir: Path
    seed: int
    console: Console
    skills: dict[str, Skill] = field(default_factory=dict)
    results: dict[str, Any] = field(default_factory=dict)
    #: ``tooluse demo --quick``: steps should do the least that still shows their point
    quick: bool = False


#: the new goals of the demo: (task, params, what is new about it)
CASES = [
    ("push", {}, "a goal never demonstrated"),
    ("screw", {"turns": 6.0}, "6 turns, deeper than any demonstration (2-4)"),
    ("stir", {"circles": 3}, "3 circles (demonstrated: 1)"),
    ("write", {"scale": 1.5, "rotation_deg": 30.0}, "an R 1.5x bigger, tilted 30 degrees"),
]


def _fmt(score: dict[str, float]) -> str:
    parts = []
    for k, v in score.items():
        if k.endswith("_m"):
            parts.append(f"{k[:-2]} {v * 1000:.2f} mm")
        elif k.endswith("_rad"):
            parts.append(f"{k[:-4]} {np.rad2deg(v):.2f} deg")
        else:
            parts.append(f"{k} {v:.2f}")
    return ", ".join(parts)


def _plot(out_dir: Path, runs: dict[str, Any]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(runs), figsize=(4 * len(runs), 4))
    for ax, (task, run) in zip(np.atleast_1d(axes), runs.items()):
        for d in run["demos"].demonstrations[:5]:
            P = np.array([k.position for k in d.tool_keyframes])
            ax.plot(P[:, 0], P[:, 1], "o-", color="0.7", ms=2, lw=0.8)
        c = run["result"].candidates[0]
        P = c.poses[:, :3, 3]
        for comp, col in (("preparation", "tab:blue"), ("contact", "tab:orange"), ("functional", "tab:red"), ("finishing", "tab:green")):
            m = np.array([x == comp for x in c.components])
            if m.any():
                ax.plot(P[m, 0], P[m, 1], ".", color=col, ms=3, label=comp)
        ax.set_title(f"{task}: {run['note']}", fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    np.atleast_1d(axes)[0].legend(fontsize=7)
    fig.suptitle("tool paths seen from above: grey, 5 demonstrations; colours, the generated trajectory")
    fig.tight_layout()
    path = out_dir / "trajectories.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


#: task plugins the demo runs in physics on the three robots (Stars 1 and 3)
PHYSICS_TASKS = ("push", "knock")


def _tasks_at_paper_realism(ctx: DemoContext, trials: int) -> list[str]:
    """The report's first physics section: the :data:`PHYSICS_TASKS` on the UR5e at ``--realism paper``
    (object and grasp perceived by the rgbd cameras, teaching noise), method and both baselines."""
    from .eval import markdown_table, run_eval

    have = [t for t in PHYSICS_TASKS if t in get_plugin_manager().objects("tasks")]
    if not have or "rgbd" not in get_plugin_manager().objects("perception"):
        return []
    ctx.console.rule("tasks at the paper's realism (rgbd perception, teaching noise) on the UR5e")
    t0 = time.perf_counter()
    runs, _ = run_eval(",".join(have), "ur5e", trials, ctx.seed, "all", ctx.out_dir / "eval-paper", console=ctx.console,
                       realism="paper", record=ctx.out_dir / "eval-paper" / "recordings" / "trial.rec", players="first")
    ctx.results["eval_paper"] = runs
    ctx.console.print(markdown_table(runs))
    return ["## Tasks in physics at the paper's realism (UR5e)", "",
            f"`tooluse eval --realism paper`: the object and the grasp perceived by two simulated depth cameras "
            f"with a consumer RGB-D camera's noise, demonstrations taught with that camera's noise, the tool held "
            f"by a Robotiq 2F-85's friction; method, paper baseline and retargeted baseline, {trials} trials, seed "
            f"{ctx.seed} ({time.perf_counter() - t0:.0f} s; details in `eval-paper/`; one seed only, for speed: "
            f"docs/tasks.md quotes several).", "", markdown_table(runs), "",
            "![method vs baselines at paper realism](eval-paper/bars.png)", "",
            "Every trial's four-frame strip and its 3-D recording (`tooluse view FILE`; a self-contained player page "
            "for the first method trial of each cell): [eval-paper/report.html](eval-paper/report.html).", ""]


def _tasks_in_physics(ctx: DemoContext, trials: int) -> list[str]:
    """Learn the :data:`PHYSICS_TASKS` from their plugins' demonstrations, run them in pybullet on the
    UR5e, Baxter and youBot (the paper baseline on every robot; the UR5e only with --quick), and return the
    report's section."""
    from .eval import markdown_table, run_eval, write_outputs

    out = ctx.out_dir / "eval"
    have = get_plugin_manager().objects("tasks")
    runs: list[Any] = []
    t0 = time.perf_counter()
    for task in PHYSICS_TASKS:
        if task not in have:
            continue
        ctx.console.rule(f"{task}: physics trials on {'the UR5e (--quick)' if ctx.quick else 'three robots'}")
        got, _ = run_eval(task, "ur5e" if ctx.quick else "all", trials, ctx.seed, "paper", out, console=ctx.console,
                          record=out / "recordings" / "trial.rec", players="first")
        runs += got
    lines = [f"## Tasks in physics on {'the UR5e (--quick)' if ctx.quick else 'three robots (Stars 1 and 3)'}", ""]
    if not runs:
        return lines + [f"skipped: none of the task plugins {', '.join(PHYSICS_TASKS)} is installed", ""]
    write_outputs(runs, out, time.perf_counter() - t0)
    ctx.results["eval"] = runs
    ctx.console.print(markdown_table(runs))
    lines += [f"Each skill is learned once from its plugin's 20 demonstrations and run, without retraining, on "
              f"{'the UR5e' if ctx.quick else 'every robot'}: {trials} trial(s) each in pybullet, new manipulandum poses, "
              f"a different grasp per trial, true poses (`--realism ideal`); the paper baseline repeats a demonstrated "
              f"end-effector path, on every robot (the retargeted baseline is in the section above) "
              f"({time.perf_counter() - t0:.0f} s; details in `eval/`, the command is `tooluse eval`).", "",
              markdown_table(runs), "", "![method vs baseline](eval/bars.png)", "",
              "Every trial's four-frame strip and its 3-D recording (`tooluse view FILE`; a self-contained player "
              "page for the first method trial of each cell): [eval/report.html](eval/report.html).", ""]
    for r in runs:
        if r.condition == "method" and r.trials and r.trials[0].image:
            lines.append(f"![{r.task} on {r.robot}](eval/{r.task}/{r.robot}/method/{r.trials[0].image})")
    return lines + [""]


def run_demo(out_dir: Path, seed: int = 0, quick: bool = False, console: Console | None = None) -> Path:
    """Run the demo into ``out_dir``; returns the report's path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    console = console or Console()
    ctx = DemoContext(out_dir=out_dir, seed=seed, console=console, quick=quick)
    n = 10 if quick else 20
    table = Table(title=f"Star 1: learned from {n} noisy demonstrations (1 mm, 0.5 deg), applied to new goals")
    for col in ("task", "learned type (truth)", "contact class", "ms learn/apply", "new goal", "error vs the true trajectory"):
        table.add_column(col)  # rich wraps between words; "fold" cut words at 80 columns
    runs: dict[str, Any] = {}
    with Progress(console=console, transient=True) as progress:
        bar = progress.add_task("learning and applying", total=len(CASES))
        for task, params, note in CASES:
            demos, truth = make_task(task, n=n, seed=seed)
            dump_document(demos, out_dir / f"{task}-demonstrations.json")
            t0 = time.perf_counter()
            skill = learn_skill(demos)
            t1 = time.perf_counter()
            cfg = make_config(task, seed=seed + 1, **params)
            result = apply_skill(skill, cfg)
            t2 = time.perf_counter()
            dump_document(skill, out_dir / f"{task}-skill.json")
            dump_document(result.trajectory(0), out_dir / f"{task}-trajectory.json")
            c = result.candidates[0]
            score = score_candidate(task, cfg, c.poses, c.components)
            ctx.skills[task] = skill
            runs[task] = {"demos": demos, "result": result, "note": note, "score": score, "truth": truth}
            ok = "=" if skill.task_type == truth.task_type else f"!= {truth.task_type}"
            table.add_row(
                task, f"{skill.task_type} ({ok})",
                f"{skill.contact.kind}, {len(result.candidates)} candidate(s)",
                f"{(t1 - t0) * 1000:.0f}/{(t2 - t1) * 1000:.0f}", note, _fmt(score),
            )
            progress.advance(bar)
    console.print(table)
    ctx.results["star1"] = runs
    picture = _plot(out_dir, runs)
    lines = [
        "# tooluse demo report",
        "",
        f"Seed {seed}. Every file named here is in this folder.",
        "",
        "## Star 1: learn from demonstrations, apply to new goals",
        "",
        "| task | learned type | true type | contact class | candidates | new goal | error against the true trajectory |",
        "|---|---|---|---|---|---|---|",
    ]
    for task, run in runs.items():
        sk = ctx.skills[task]
        lines.append(
            f"| {task} | {sk.task_type} | {run['truth'].task_type} | {sk.contact.kind} "
            f"| {len(run['result'].candidates)} | {run['note']} | {_fmt(run['score'])} |"
        )
    lines += ["", f"![tool paths]({picture.name})", ""]
    lines += _tasks_at_paper_realism(ctx, trials=1 if quick else 2)
    lines += _tasks_in_physics(ctx, trials=1 if quick else 3)  # --quick: one trial, on the UR5e only
    steps = sorted(get_plugin_manager().objects("demo_steps").values(), key=lambda st: getattr(st, "order", 100))
    for step in steps:
        console.rule(f"demo step: {step.name}")
        try:
            res = step.run(ctx) or {}
        except Exception as exc:  # a broken step is reported, the demo goes on
            res = {"markdown": f"## {step.name}\n\nfailed: {type(exc).__name__}: {exc}\n"}
            console.print(f"[red]{step.name} failed:[/red] {exc}")
        if res.get("markdown"):
            lines += [res["markdown"], ""]
    report = out_dir / "report.md"
    report.write_text(re.sub(r"\n{3,}", "\n\n", "\n".join(lines)).rstrip("\n") + "\n")  # no runs of blank lines
    _html_report(ctx, out_dir)
    return report


def _html_report(ctx: DemoContext, out_dir: Path) -> Path:
    """``report.html``: the physics trials of the demo (table, chart, strips, recordings) on one page,
    linking ``report.md`` for the rest."""
    from .eval import CONDITION_NAMES, table_rows
    from .report import write_html_report

    runs = list(ctx.results.get("eval", []))
    intro = ('<p>The whole report, with Star 1 and the plugins\' steps: <a href="../report.md">report.md</a>. '
             'Below: the tasks the demo ran in physics; at the paper\'s realism: '
             '<a href="../eval-paper/report.html">eval-paper/report.html</a>.</p>'
             '<p><img src="../trajectories.png" alt="tool paths" width="900"></p>')
    charts = ["bars.png"] if (out_dir / "eval" / "bars.png").exists() else []
    page = write_html_report(runs, out_dir / "eval", table_rows(runs), "tooluse demo: tasks in physics", intro, charts,
                             CONDITION_NAMES)
    top = out_dir / "report.html"
    top.write_text(f'<!doctype html><meta charset="utf-8"><meta http-equiv="refresh" content="0; url=eval/report.html">'
                   f'<title>tooluse demo</title><p><a href="eval/report.html">tooluse demo report</a> '
                   f'(<a href="report.md">report.md</a>)</p>\n')
    return page
