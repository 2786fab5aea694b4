"""The HTML report of an evaluation (``tooluse eval --out DIR`` and ``tooluse demo``): the table, the
charts, and per trial its four-frame strip, its figures and a link to its recording (and to the
recording's self-contained player when one was written)."""

from __future__ import annotations

import html
import os
from pathlib import Path
from typing import Any


def player_path(recording: str | Path) -> Path:
    """Where the self-contained HTML player of a recording file goes: beside it, ``.html`` added."""
    return Path(str(recording) + ".html")


def _rel(path: str | Path, base: Path) -> str:
    return Path(os.path.relpath(Path(path).resolve(), base.resolve())).as_posix()


def _trial_rows(r: Any, base: Path, img_dir: Path) -> list[str]:
    rows = []
    for t in r.trials:
        res = t.result
        value = "-" if res.value != res.value else f"{res.value:.3g}"
        ok = "yes" if res.success else ("unreachable" if not res.reachable else "no")
        why = html.escape(t.reason or "")
        strip = (f'<img src="{html.escape(_rel(img_dir / t.image, base))}" alt="trial {t.index}" loading="lazy" width="640">'
                 if t.image and (img_dir / t.image).exists() else "")
        rec = ""
        if t.recording:
            rec = f'<a href="{html.escape(_rel(t.recording, base))}">recording</a>'
            if player_path(t.recording).exists():
                rec += f' &middot; <a href="{html.escape(_rel(player_path(t.recording), base))}">3-D player</a>'
            rec += f"<br><code>tooluse view {html.escape(str(t.recording))}</code>"
        rows.append(f"<tr><td>{t.index}</td><td>{t.grasp}</td><td>{value}</td><td>{ok}</td><td>{why}</td>"
                    f"<td>{t.time_s:.1f}</td><td>{strip}</td><td>{rec}</td></tr>")
    return rows


def write_html_report(runs: list[Any], out: Path, table: tuple[list[str], list[list[str]]], title: str = "tooluse eval",
                      intro: str = "", charts: list[str] | None = None, names: dict[str, str] | None = None) -> Path:
    """``out/report.html``: ``intro`` (HTML), the ``table`` (header and rows, :func:`.eval.table_rows`),
    the ``charts`` (image paths relative to ``out``; default ``bars.png`` when it exists) and one section
    per run with its trials (strip, figures, recording); ``names`` say how to name the conditions.
    Returns the page's path."""
    out = Path(out)
    several = len({r.seed for r in runs}) > 1
    header, rows = table
    names = names or {}
    parts = ["<!doctype html>", '<html lang="en"><head><meta charset="utf-8">', f"<title>{html.escape(title)}</title>",
             "<style>body{font-family:sans-serif;margin:1.5em;max-width:1400px}table{border-collapse:collapse;margin:.5em 0}"
             "td,th{border:1px solid #bbb;padding:3px 6px;vertical-align:top;font-size:13px}th{background:#eee}"
             "code{font-size:11px}</style></head><body>", f"<h1>{html.escape(title)}</h1>", intro]
    parts.append("<h2>Table</h2><table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>")
    parts += ["<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows]
    parts.append("</table>")
    charts = charts if charts is not None else (["bars.png"] if (out / "bars.png").exists() else [])
    if charts:
        parts.append("<h2>Charts</h2>" + "".join(f'<img src="{html.escape(c)}" alt="chart">' for c in charts))
    parts.append("<h2>Trials</h2><p>Each trial: its strip of four frames (approach, contact, middle, end; the goal "
                 "drawn) and, when it was recorded (<code>--record</code>), its recording: watch it with "
                 "<code>tooluse view FILE</code> (timeline with the components, figures beside) or open its "
                 "3-D player page.</p>")
    for r in runs:
        img_dir = out / r.task / r.robot / r.condition / (f"seed_{r.seed}" if several else "")
        s = r.summary()
        parts.append(f"<h3>{html.escape(r.task)} on {html.escape(r.robot)}, {html.escape(names.get(r.condition, r.condition))}, "
                     f"seed {r.seed}</h3><p>{html.escape(r.metric)} ({html.escape(r.unit)}): {s['successes']}/{s['trials']} "
                     "successes</p>")
        parts.append("<table><tr><th>trial</th><th>grasp</th><th>value</th><th>success</th><th>reason</th><th>s</th>"
                     "<th>strip</th><th>recording</th></tr>")
        parts += _trial_rows(r, out, img_dir)
        parts.append("</table>")
    parts.append("</body></html>")
    page = out / "report.html"
    out.mkdir(parents=True, exist_ok=True)
    page.write_text("\n".join(parts) + "\n")
    return page


__all__ = ["player_path", "write_html_report"]
