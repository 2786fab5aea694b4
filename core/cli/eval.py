"""``tooluse eval``: task plugins measured in physics, the method against the baseline.

``tooluse eval --task T|all --robot R|all --trials N --seed S [--seeds K] [--baseline paper|retargeted|all]
[--realism ideal|paper] [--out DIR] [--skill SKILL.json] [--perception ground_truth|rgbd]``

Learns each task once per seed from its plugin's demonstrations (or takes ``--skill``), runs N trials
per robot (the same skill on every robot, no retraining), and with ``--baseline`` the baselines too,
on every robot: ``paper`` (section 3.3.1's: a training demonstration's end-effector path repeated),
``retargeted`` (that path moved rigidly to the trial object's start), ``all`` both. ``--seeds K``
repeats everything on seeds S .. S+K-1; the table then gives the mean over seeds with its 95 %
interval. ``--realism paper`` perceives with the rgbd cameras and teaches with their noise
(:mod:`tooluse.core.evaluation.realism`). Writes under DIR (default ``tooluse-eval``):

* ``<task>/<robot>/<condition>[/seed_S]/results.json`` and ``trial_NN.png`` (a strip of four frames
  of each trial: approach, contact, middle, end, with the goal drawn);
* ``<task>/bars.png`` (method vs baseline per robot) and ``bars.png`` (every task, like the
  dissertation's figure 3.7; with several robots, grouped per robot like figure 3.11);
* ``summary.json`` and ``table.md`` (the printed table);
* ``report.html``: the table, the charts and per trial its strip and, with ``--record FILE``, a link to
  its recording (``tooluse view FILE``; ``--player`` adds a self-contained 3-D player page beside each).

``--record FILE`` records every trial's physics (every body's mesh once and its pose ``--record-rate``
times a second, the commanded and reached tool paths, the goal, contact points with their forces, the
strip's camera images, the figures); one trial goes to FILE, several to FILE-task-robot-condition-NN.

``--perception NAME`` (a perception plugin): method trials plan with the manipulandum pose and the
grasp that back-end perceives in a copy of the scene, physics runs the true ones; each trial's
``details`` hold the perceived-vs-true errors (``manipulandum_error_mm`` ...), its ``perception``
record the rest (a perception failure is a failed trial with the reason). Without the option the
method plans with the configuration's true poses, as before.

Exit 0 when every method run had at least one success, 1 when a task failed (a method run on a
robot with no successful trial), 2 on bad input (one line on stderr, nothing written).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Optional

import typer

from ..errors import DocumentError, PluginError, ToolUseError

if TYPE_CHECKING:  # the document models (numpy, pydantic) load where a skill is read: not for --help
    from ..documents import Skill

ROBOTS = ("ur5e", "baxter", "youbot")


def _fmt(run: Any) -> str:
    from .outcomes import cell

    return cell(run)


#: how the table and charts name the conditions
CONDITION_NAMES = {"method": "method", "baseline": "paper baseline", "retargeted": "retargeted baseline"}
#: ``--baseline`` choices and the conditions they add
BASELINES = {"paper": ("baseline",), "retargeted": ("retargeted",), "all": ("baseline", "retargeted")}


def _fmt_seeds(runs: list[Any]) -> str:
    """Several seeds' runs of one cell: mean [95 % interval over seeds] (successes/trials)."""
    from ..evaluation.spread import aggregate

    from .outcomes import not_run

    a = aggregate(runs)
    if a["mean"] is None:
        if a["not_perceived"] == a["trials"]:
            reasons = [t.reason for r in runs for t in r.trials if t.reason]
            why = max(set(reasons), key=reasons.count).removeprefix("not perceived: ") if reasons else ""
            return f"not perceived ({a['trials']}/{a['trials']})" + (f": {why[:60]}" if why else "")
        extra = f", not perceived {a['not_perceived']}" if a["not_perceived"] else ""
        return f"unreachable ({a['unreachable']}/{a['trials']}){extra}"
    ci = f" [{a['ci95'][0]:.3g}, {a['ci95'][1]:.3g}]" if a["ci95"] else ""
    un = not_run(a)
    return f"{a['mean']:.3g}{ci} ({a['successes']}/{a['trials']}{un})"


def table_rows(runs: list[Any]) -> tuple[list[str], list[list[str]]]:
    """Header and rows: one row per task and condition, one column per robot (figure 3.11's layout).
    A cell with one seed's run is mean ± SD (successes/trials); with several seeds' runs, the mean
    over seeds with its 95 % interval (:func:`tooluse.core.evaluation.spread.aggregate`)."""
    robots = list(dict.fromkeys(r.robot for r in runs))
    header = ["task", "metric", "condition"] + robots
    rows = []
    keys = list(dict.fromkeys((r.task, r.condition) for r in runs))
    for task, cond in keys:
        first = next(r for r in runs if r.task == task and r.condition == cond)
        better = "higher" if first.higher_is_better else "lower"
        row = [task, f"{first.metric} ({first.unit}, {better} is better)", CONDITION_NAMES.get(cond, cond)]
        for rb in robots:
            cell = [r for r in runs if r.task == task and r.condition == cond and r.robot == rb]
            row.append("-" if not cell else _fmt(cell[0]) if len(cell) == 1 else _fmt_seeds(cell))
        rows.append(row)
    return header, rows


def markdown_table(runs: list[Any]) -> str:
    """The table as Markdown: mean ± SD (successes/trials)."""
    header, rows = table_rows(runs)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def bar_chart(runs: list[Any], path: Path, title: str = "") -> Path:
    """Bars per task (one panel each), grouped by robot, one colour per condition: mean with error bars
    (SD over trials for one seed, the 95 % interval over seeds for several), successes/trials above.
    The value axis says whether lower or higher is better and is logarithmic where the bars differ by
    more than a factor of 100."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..evaluation.spread import aggregate

    tasks = list(dict.fromkeys(r.task for r in runs))
    robots = list(dict.fromkeys(r.robot for r in runs))
    colors = {"method": "tab:green", "baseline": "0.6", "retargeted": "tab:orange"}
    fig, axes = plt.subplots(1, len(tasks), figsize=(3.4 * len(tasks), 3.4), squeeze=False)
    for ax, task in zip(axes[0], tasks):
        sub = [r for r in runs if r.task == task]
        conds = [c for c in colors if any(r.condition == c for r in sub)]
        w = 0.8 / len(conds)
        heights = []
        for j, cond in enumerate(conds):
            xs, ms, errs, labels = [], [], [[], []], []
            for i, rb in enumerate(robots):
                cell = [r for r in sub if r.robot == rb and r.condition == cond]
                if not cell:
                    continue
                a = aggregate(cell)
                m = a["mean"] if a["mean"] is not None else 0.0
                if len(cell) > 1 and a["ci95"]:
                    lo, hi = m - a["ci95"][0], a["ci95"][1] - m
                else:
                    sd = cell[0].summary()["sd"] or 0.0
                    lo = hi = sd
                xs.append(i + (j - (len(conds) - 1) / 2) * w)
                ms.append(m)
                errs[0].append(min(lo, m) if m > 0 else lo)  # a log axis cannot show a bar below zero
                errs[1].append(hi)
                labels.append(f"{a['successes']}/{a['trials']}")
            heights += ms
            bars = ax.bar(xs, ms, w * 0.95, yerr=errs, color=colors[cond], label=CONDITION_NAMES[cond], capsize=3)
            for b, lb in zip(bars, labels):
                ax.annotate(lb, (b.get_x() + b.get_width() / 2, b.get_height()), ha="center", va="bottom", fontsize=7)
        pos = [h for h in heights if h > 0]
        if len(pos) >= 2 and max(pos) / min(pos) > 100:
            ax.set_yscale("log")
        ax.set_xticks(range(len(robots)), robots)
        ax.set_title(task)
        better = "higher" if sub[0].higher_is_better else "lower"
        ax.set_ylabel(f"{sub[0].metric} ({sub[0].unit})\n{better} is better", fontsize=8)
        ax.legend(fontsize=6)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def write_outputs(runs: list[Any], out: Path, total_s: float) -> dict[str, Any]:
    """results.json per run, charts, table.md and summary.json under ``out``; returns the summary."""
    from .outcomes import with_reasons

    several = len({r.seed for r in runs}) > 1
    for r in runs:
        d = out / r.task / r.robot / r.condition / (f"seed_{r.seed}" if several else "")
        d.mkdir(parents=True, exist_ok=True)
        (d / "results.json").write_text(json.dumps(with_reasons(r.to_json()), indent=1) + "\n")
    for task in dict.fromkeys(r.task for r in runs):
        bar_chart([r for r in runs if r.task == task], out / task / "bars.png", task)
    spread = "95 % interval over seeds" if several else "± SD"
    bar_chart(runs, out / "bars.png", f"method (green), paper baseline (grey), retargeted baseline (orange): mean, {spread}")
    (out / "table.md").write_text(markdown_table(runs) + "\n")
    from ..evaluation.spread import aggregate

    cells = list(dict.fromkeys((r.task, r.robot, r.condition) for r in runs))
    summary = {"format": "tooluse.eval-summary/1", "time_s": round(total_s, 1),
               "runs": [{"task": r.task, "robot": r.robot, "condition": r.condition, "metric": r.metric,
                         "unit": r.unit, "seed": r.seed, "time_s": round(r.time_s, 1), **r.summary()} for r in runs],
               "aggregates": [{"task": t, "robot": rb, "condition": c,
                               **aggregate([r for r in runs if (r.task, r.robot, r.condition) == (t, rb, c)])}
                              for t, rb, c in cells]}
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    from .report import write_html_report

    write_html_report(runs, out, table_rows(runs), names=CONDITION_NAMES)
    return summary


def resolve_perception(name: Optional[str]) -> Any:
    """The perception back-end called ``name`` (None: no perception step); :class:`PluginError` otherwise."""
    if name is None:
        return None
    from ..plugins import get_plugin_manager

    return get_plugin_manager().get("perception", name)


def resolve(task: str, robot: str, trials: int, skill_path: Optional[Path],
            force: bool = False) -> tuple[dict, list[str], Skill | None]:
    """Check the command's input: task plugins, robot names, trials, skill (learned on the task
    plugin's task, tool and manipulandum, unless ``force``); :class:`DocumentError` or
    :class:`PluginError` with a one-line reason otherwise."""
    from ..plugins import get_plugin_manager

    pm = get_plugin_manager()
    tasks = pm.objects("tasks")
    if task == "all":
        chosen = dict(sorted(tasks.items()))
        if not chosen:
            raise PluginError("no task plugins found")
    else:
        missing = [t for t in task.split(",") if t not in tasks]
        if missing:
            raise PluginError(f"no task plugin named {missing[0]!r} (found: {', '.join(sorted(tasks)) or 'none'})")
        chosen = {t: tasks[t] for t in task.split(",")}
    robots = pm.objects("robots")
    names = list(ROBOTS) if robot == "all" else [robot]
    for n in names:
        if n not in robots:
            raise PluginError(f"no robot plugin named {n!r} (found: {', '.join(sorted(robots)) or 'none'})")
    if not 1 <= trials <= 1000:
        raise DocumentError(f"--trials: expected 1 to 1000, got {trials}")
    skill = None
    if skill_path is not None:
        if len(chosen) != 1:
            raise DocumentError("--skill needs a single --task")
        from ..documents import Skill, load_document

        skill = load_document(skill_path, Skill)
        if skill.content_hash is not None and not skill.verify_hash():
            raise DocumentError("content hash does not match the skill's content", file=str(skill_path))
        from .outcomes import check_skill_matches

        check_skill_matches(skill, next(iter(chosen.values())), force, warn=lambda m: typer.echo(m, err=True))
    return chosen, names, skill


def resolve_baseline(baseline: Any) -> tuple[str, ...]:
    """The baseline conditions ``--baseline`` asks for (True: the paper's, for older callers; None or
    False: none); :class:`DocumentError` for anything else."""
    if baseline is None or baseline is False:
        return ()
    if baseline is True:
        return BASELINES["paper"]
    if baseline not in BASELINES:
        raise DocumentError(f"--baseline: expected one of {', '.join(BASELINES)}, got {baseline!r}")
    return BASELINES[baseline]


def run_eval(task: str = "all", robot: str = "ur5e", trials: int = 10, seed: int = 0, baseline: Any = None,
             out: Path = Path("tooluse-eval"), skill_path: Optional[Path] = None, console: Any = None,
             perception: Optional[str] = None, seeds: int = 1, realism: str = "ideal",
             strips: bool = True, force: bool = False, record: Optional[Path] = None,
             record_rate_hz: Optional[float] = 30.0, players: Any = False, workers: int = 1,
             ray: Optional[str] = None, phases: Optional[dict] = None) -> tuple[list, dict]:
    """The command's work (also used by the demo and the benchmark): returns the runs and the summary.
    ``baseline``: ``paper``, ``retargeted`` or ``all`` (True: ``paper``), run on every robot.
    ``seeds``: the run repeated on seeds ``seed .. seed + seeds - 1``. ``realism``: a profile of
    :mod:`tooluse.core.evaluation.realism` (``paper``: rgbd perception and teaching noise);
    ``perception``: a perception plugin's name overriding the profile's (None: the profile's).
    ``record``: every trial's physics is recorded (:mod:`tooluse.core.recording`, poses at
    ``record_rate_hz``, None: every physics step) to ``record`` itself when there is one trial, else to
    ``record`` with ``-task-robot-condition[-sS]-NN`` before its suffix; ``players``: a self-contained
    HTML player of each recording beside it (for the report; ``"first"``: of the first trial of each
    method run only). ``workers``: trials in that many processes
    (:mod:`tooluse.core.evaluation.parallel`; the same results as one; not with ``record``). ``ray``: the
    trials on the Ray cluster at that address instead (one task per chunk; the same results again).
    ``phases``: a dict given here gets this process's wall and CPU seconds (``time.perf_counter``,
    ``time.process_time``) at the start, when the trials start (serially: learning is among them;
    with workers: after it), when they end and at the end, as ``{"start": (wall, cpu), ...}``
    (``benchmarks/bench_eval.py`` splits the run's time with it)."""
    from ..evaluation.realism import realism_profile

    phases = {} if phases is None else phases
    mark = lambda name: phases.__setitem__(name, (time.perf_counter(), time.process_time()))  # noqa: E731
    mark("start")

    tasks, robot_names, given = resolve(task, robot, trials, skill_path, force)
    conds = ("method",) + resolve_baseline(baseline)
    if not 1 <= seeds <= 100:
        raise DocumentError(f"--seeds: expected 1 to 100, got {seeds}")
    if not 1 <= workers <= 256:
        raise DocumentError(f"--workers: expected 1 to 256, got {workers}")
    if workers > 1 and record is not None:
        raise DocumentError("--record runs the trials in one process: leave out --workers (or use --workers 1)")
    if ray is not None and record is not None:
        raise DocumentError("--record runs the trials in one process: leave out --ray")
    if ray is not None and workers != 1:
        raise DocumentError("--ray and --workers: choose one (a Ray cluster runs as many trials at once as it has CPUs)")
    prof = realism_profile(realism)
    per_name = perception if perception is not None else prof.perception
    per = resolve_perception(per_name)
    from ..evaluation.parallel import open_pool

    # the workers are made now, while this process has its modules but no threads, robots or cameras yet
    pool = open_pool(workers) if workers > 1 else None
    try:
        runs = _run(tasks, robot_names, given, conds, prof, (per_name, per), console, trials, seed, seeds, out,
                    strips, record, record_rate_hz, workers, ray, pool, mark)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    mark("trials_end")
    if players:
        write_players(runs, first_method_only=players == "first")
    summary = write_outputs(runs, out, time.perf_counter() - phases["start"][0])
    summary["realism"] = prof.name
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    mark("end")
    return runs, summary


def _run(tasks: dict, robot_names: list[str], given: Any, conds: tuple[str, ...], prof: Any, perception: tuple,
         console: Any, trials: int, seed: int, seeds: int, out: Path, strips: bool, record: Optional[Path],
         record_rate_hz: Optional[float], workers: int, ray: Optional[str], pool: Any, mark: Any) -> list:
    """:func:`run_eval`'s robots, learning and trials (serially, on the ``pool`` of ``workers`` or on
    the Ray cluster at ``ray``): the runs in the serial order. ``perception``: the back-end's name
    and the back-end (or twice None)."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from ..evaluation import evaluate_task
    from ..evaluation.realism import teach
    from ..plugins import get_plugin_manager
    from ..tristar import learn_skill

    per_name, per = perception
    console = console or Console(stderr=True)
    factories = get_plugin_manager().objects("robots")
    robots = {n: factories[n].create() for n in robot_names}
    from .outcomes import ensure_home

    for rb in robots.values():
        note = ensure_home(rb)
        if note:
            console.print(note, highlight=False, markup=False)
    jobs = [(s, t, n, c) for s in range(seed, seed + seeds) for t in tasks for n in robot_names for c in conds]
    if record is not None and Path(record).is_dir():
        raise DocumentError(f"--record: expected a file name, got the folder {record}")
    runs = []
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=console, transient=False) as progress:
        bar = progress.add_task("trials", total=len(jobs) * trials)
        learned: dict[tuple[int, str], tuple[Any, Any, Any]] = {}
        seen: dict[tuple[int, str, str], dict] = {}
        if workers > 1 or ray is not None:
            jobs = []  # the trials run in the workers instead
            runs = _run_workers(tasks, robot_names, conds, seed, seeds, trials, given, prof, per_name,
                                out, strips, workers, progress, bar, ray, mark, pool)
        else:
            mark("trials")
        for sd, tname, rname, cond in jobs:
            tk = tasks[tname]
            if (sd, tname) not in learned:
                progress.update(bar, description=f"{tname}: learning (seed {sd})")
                demos = tk.demonstrate(20, sd)
                taught = teach(demos, prof, sd)
                learned[(sd, tname)] = (demos, taught, given if given is not None else learn_skill(taught))
            demos, taught, skill = learned[(sd, tname)]
            progress.update(bar, description=f"{tname} on {rname} ({cond}, seed {sd})")
            img = out / tname / rname / cond / (f"seed_{sd}" if seeds > 1 else "")
            runs.append(evaluate_task(tk, robots[rname], skill, trials, sd, cond, img, demos,
                                      on_trial=lambda _t: progress.advance(bar), perception=per, taught=taught,
                                      perceived=seen.setdefault((sd, tname, rname), {}), strips=strips,
                                      record=_record_to(record, len(jobs) * trials == 1, tname, rname, cond,
                                                        sd if seeds > 1 else None),
                                      record_rate_hz=record_rate_hz))
    return runs


def _record_to(record: Optional[Path], single: bool, task: str, robot: str, cond: str, seed: Optional[int]) -> Any:
    """Trial index -> recording file for ``--record`` (None: not recording; see :func:`run_eval`)."""
    if record is None:
        return None
    from ..recording import recording_path

    def path(i: int) -> Path:
        parts = [task, robot, cond] + ([f"s{seed}"] if seed is not None else []) + [f"{i:02d}"]
        return Path(record) if single else Path(recording_path(str(record), *parts))

    return path


def write_players(runs: list[Any], first_method_only: bool = False) -> int:
    """A self-contained HTML player (:func:`tooluse.core.recording.viewer.export_html`, about 0.9 MB)
    beside every recorded trial's recording (``first_method_only``: the first trial of each method
    run only); returns how many were written."""
    from ..recording import load_recording
    from ..recording.viewer import export_html
    from .report import player_path

    n = 0
    for r in runs:
        if first_method_only and r.condition != "method":
            continue
        for t in r.trials[:1] if first_method_only else r.trials:
            if t.recording:
                export_html(load_recording(t.recording), player_path(t.recording))
                n += 1
    return n
def eval_robot(name: str) -> Any:
    """The robot plugin ``name``'s robot with a usable home (:func:`.outcomes.ensure_home`), as
    :func:`run_eval` makes it: what each worker process builds."""
    from ..plugins import get_plugin_manager
    from .outcomes import ensure_home

    rb = get_plugin_manager().objects("robots")[name].create()
    ensure_home(rb)
    return rb


def _cost(demos: Any) -> float:
    """A trial's estimated cost, to hand out the dearest chunks first: its demonstrations' mean number
    of tool keyframes (the physics runs longer along a longer path; stir's 15 against push's 7)."""
    ds = getattr(demos, "demonstrations", None) or []
    return max(1.0, sum(len(d.tool_keyframes) for d in ds) / max(1, len(ds)))


def _run_workers(tasks: dict, robot_names: list[str], conds: tuple[str, ...], seed: int, seeds: int, trials: int,
                 given: Any, prof: Any, per: Optional[str], out: Path, strips: bool, workers: int,
                 progress: Any, bar: Any, ray: Optional[str] = None, mark: Any = lambda _name: None,
                 pool: Any = None) -> list:
    """:func:`run_eval`'s trials on ``workers`` processes, or on the Ray cluster at ``ray``: learning
    here, once per seed and task; the runs in the serial order."""
    from ..evaluation.parallel import Chunk, connect_ray, plan_chunks, run_chunks, run_chunks_ray

    if ray is not None:
        progress.update(bar, description=f"connecting to the Ray cluster at {ray}")
        workers = max(1, int(connect_ray(ray).cluster_resources().get("CPU", 1)))
    from ..evaluation.realism import teach
    from ..tristar import learn_skill

    learned = {}
    for sd in range(seed, seed + seeds):
        for tname, tk in tasks.items():
            progress.update(bar, description=f"{tname}: learning (seed {sd})")
            demos = tk.demonstrate(20, sd)
            taught = teach(demos, prof, sd)
            learned[(sd, tname)] = (demos, taught, given if given is not None else learn_skill(taught))
    # a chunk's conditions share its trials' perception: with none, each condition is a stream of its own
    groups = [conds] if per is not None else [(c,) for c in conds]
    folder = lambda sd, tname, rname, c: out / tname / rname / c / (f"seed_{sd}" if seeds > 1 else "")  # noqa: E731
    streams = [(Chunk(sd, tname, rname, g, tuple(range(trials)), trials,
                      tuple(folder(sd, tname, rname, c) for c in g), per, strips), _cost(learned[(sd, tname)][0]))
               for sd in range(seed, seed + seeds) for tname in tasks for rname in robot_names for g in groups]
    chunks = plan_chunks(streams, workers)
    mark("trials")
    advance = lambda c: progress.advance(bar, len(c.indices) * len(c.conditions))  # noqa: E731
    if ray is not None:
        progress.update(bar, description=f"trials on the Ray cluster ({workers} CPUs)")
        got = run_chunks_ray(chunks, learned, ray, eval_robot, on_chunk=advance)
    else:
        progress.update(bar, description=f"trials on {workers} workers")
        got = run_chunks(chunks, learned, workers, eval_robot, on_chunk=advance, pool=pool)
    return [got[(sd, t, n, c)] for sd in range(seed, seed + seeds) for t in tasks for n in robot_names for c in conds]


def register(app: typer.Typer) -> None:
    """Add the ``eval`` command to ``app``."""

    @app.command("eval")
    def eval_(
        task: str = typer.Option("all", "--task", help="task plugin name, names separated by commas, or all"),
        robot: str = typer.Option("ur5e", "--robot", help="robot plugin name (ur5e, baxter, youbot), or all"),
        trials: int = typer.Option(10, "--trials", help="trials per task, robot and condition"),
        seed: int = typer.Option(0, "--seed", help="random seed (configurations, grasps, demonstrations)"),
        baseline: Optional[str] = typer.Option(
            None, "--baseline", help="also run baselines on every robot: paper, retargeted or all"),
        seeds: int = typer.Option(1, "--seeds", help="repeat on this many seeds (seed, seed+1, ...): mean with 95 % interval"),
        realism: str = typer.Option("ideal", "--realism", help="ideal (true poses) or paper (rgbd cameras, teaching noise)"),
        out: Path = typer.Option(Path("tooluse-eval"), "--out", help="folder for results, charts and images"),
        skill: Optional[Path] = typer.Option(None, "--skill", help="use this skill (tooluse.skill/1) instead of learning"),
        tool: Optional[Path] = typer.Option(None, "--tool", help="substitute tool mesh (Star 2; one task and robot)"),
        manipulandum: Optional[Path] = typer.Option(None, "--manipulandum", help="substitute manipulandum mesh (Star 2)"),
        manipulandum_frame: str = typer.Option(
            "own", "--manipulandum-frame",
            help="own: the --manipulandum mesh is in any frame (a scan): set down resting, its frame estimated; "
                 "convention: already in the task's frame"),
        perception: Optional[str] = typer.Option(
            None, "--perception", help="perception plugin the method plans with (ground_truth, rgbd); default: true poses"),
        force: bool = typer.Option(False, "--force", help="run a --skill learned with another tool or manipulandum"),
        record: Optional[Path] = typer.Option(
            None, "--record", help="record each trial for tooluse view (FILE; several trials: FILE-task-robot-condition-NN)"),
        record_rate: float = typer.Option(30.0, "--record-rate", min=0.0, help="poses per second in recordings (0: every physics step)"),
        player: bool = typer.Option(False, "--player", help="with --record: a self-contained HTML player beside each recording"),
        workers: int = typer.Option(1, "--workers", help="run the trials in this many processes (same results as one)"),
        ray: Optional[str] = typer.Option(
            None, "--ray", help="run the trials on the Ray cluster at ADDRESS (host:port of ray start --head; same results)"),
    ) -> None:
        """Measure task plugins in physics: the method against the baseline, on one robot or all."""
        from rich.console import Console
        from rich.table import Table

        try:
            if tool is not None or manipulandum is not None:
                if workers != 1 or ray is not None:
                    raise DocumentError("--workers and --ray are not supported with --tool/--manipulandum yet")
                if resolve_baseline(baseline) not in ((), BASELINES["paper"]) or seeds != 1:
                    raise DocumentError("--tool/--manipulandum support --baseline paper only and one seed")
                runs, summary = run_substitute_eval(task, robot, trials, seed, baseline is not None, out, skill, tool,
                                                    manipulandum, record, record_rate or None, realism, perception,
                                                    manipulandum_frame)
            else:
                runs, summary = run_eval(task, robot, trials, seed, baseline, out, skill, perception=perception,
                                         seeds=seeds, realism=realism, force=force, record=record,
                                         record_rate_hz=record_rate or None, players=player, workers=workers,
                                         ray=ray)
        except ToolUseError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(exc.exit_code)
        header, rows = table_rows(runs)
        seen = f", perception {perception}" if perception else ""
        spread = (f"seeds {seed}-{seed + seeds - 1}: mean [95 % interval over seeds]" if seeds > 1
                  else f"seed {seed}: mean ± SD")
        table = Table(*header, title=f"tooluse eval: {trials} trials, {spread} (successes/trials), realism {realism}{seen}")
        for r in rows:
            table.add_row(*r)
        Console().print(table)  # the terminal's width: rich wraps cells between words
        for r in runs:
            ps = r.summary().get("perception")
            if ps and ps["manipulandum_error_mm"] is not None:
                typer.echo(f"{r.task} on {r.robot} ({r.condition}, seed {r.seed}): perceived ({r.perception}) manipulandum error median "
                           f"{ps['manipulandum_error_mm']['median']:.2f} mm / {ps['manipulandum_error_deg']['median']:.2f} deg, "
                           f"grasp {ps['grasp_error_mm']['median']:.2f} mm / {ps['grasp_error_deg']['median']:.2f} deg "
                           f"({ps['estimated']} estimated, {ps['failed']} not found)")
        for a in summary.get("aggregates", []):
            if a.get("grasp_slip_mm_max"):
                typer.echo(f"{a['task']} on {a['robot']} ({a['condition']}): tool slip in the gripper median "
                           f"{a['grasp_slip_mm_median']:.2f} mm, max {a['grasp_slip_mm_max']:.2f} mm")
            if a.get("moved_in"):  # the plan's first pose skipped or not clear: moved in (evaluation.start)
                typer.echo(f"{a['task']} on {a['robot']} ({a['condition']}): {a['moved_in']} of {a['trials']} trials "
                           "moved in to the plan's first pose in physics (its start out of reach or not clear)")
        typer.echo(f"total {summary['time_s']:.1f} s; results -> {out}")
        failed = list(dict.fromkeys(f"{r.task} on {r.robot}" for r in runs
                                    if r.condition == "method" and r.summary()["successes"] == 0))
        if failed:
            typer.echo(f"error: no successful trial: {', '.join(failed)}", err=True)
            raise typer.Exit(1)


__all__ = ["BASELINES", "CONDITION_NAMES", "ROBOTS", "bar_chart", "eval_robot", "markdown_table", "register", "resolve", "resolve_baseline", "resolve_perception", "run_eval", "table_rows", "write_players",
           "write_outputs"]



# the substitute path of ``tooluse eval --tool MESH [--manipulandum MESH]`` (Star 2): the substitute
# logic is in substitute_eval.py (the substitute's own body, mass and features)
from .substitute_eval import convex_parts  # noqa: E402


def run_substitute_eval(task: str, robot: str, trials: int, seed: int, baseline: bool, out: Path,
                        skill_path: Optional[Path], tool: Optional[Path], manipulandum: Optional[Path],
                        record: Optional[Path] = None, record_rate_hz: Optional[float] = 30.0,
                        realism: str = "ideal", perception: Optional[str] = None,
                        manipulandum_frame: str = "own") -> tuple[list, dict]:
    """``tooluse eval --task T --tool MESH [--manipulandum MESH] [--baseline]``: trials of the task with
    the substitutes in its scene (:func:`.substitute_eval.substitute_runs`), written like ``run_eval``'s
    (``record``: as :func:`run_eval`'s, FILE for a single trial, else FILE-task-robot-condition-NN).
    ``realism`` / ``perception`` as :func:`run_eval`'s: at ``paper`` the skill is taught with the
    rgbd cameras' noise and every trial plans with the substitutes' poses they perceive.
    ``manipulandum_frame``: ``own`` (a mesh in any frame, set down resting and its frame estimated) or
    ``convention`` (:func:`.substitute_eval.substitute_runs`'s ``man_frame``); the summary's
    ``manipulandum_frame`` records the estimate."""
    from ..evaluation.realism import realism_profile
    from ..documents import dump_document
    from ..substitution.plot import plot_alignment
    from .substitute_eval import substitute_runs

    if task == "all" or robot == "all":
        raise DocumentError("--tool/--manipulandum need a single --task and a single --robot")
    if tool is None:
        raise DocumentError("--manipulandum needs --tool (the substitute tool)")
    tasks, robots, given = resolve(task, robot, trials, skill_path)
    t0 = time.perf_counter()
    if record is not None and Path(record).is_dir():
        raise DocumentError(f"--record: expected a file name, got the folder {record}")
    single = trials == 1 and not baseline
    to = None if record is None else (lambda cond: _record_to(record, single, task, robots[0], cond, None))
    prof = realism_profile(realism)
    per_name = perception if perception is not None else prof.perception
    runs, res, skill = substitute_runs(tasks[task], robots[0], trials, seed, baseline, out, given, tool, manipulandum,
                                       to, record_rate_hz, prof, resolve_perception(per_name), manipulandum_frame)
    summary = write_outputs(runs, out, time.perf_counter() - t0)
    summary["realism"] = prof.name
    if manipulandum is not None:
        summary["manipulandum_frame"] = {"given": manipulandum_frame, "estimate": res.manipulandum_frame}
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    plot_alignment(res, out / task / "alignment.png", f"{task}: {res.skill.tool.name} for {skill.tool.name}")
    dump_document(res.skill, out / task / "substitute-skill.json")
    return runs, summary

__all__ += ["convex_parts", "run_substitute_eval"]
