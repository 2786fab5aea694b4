"""``tooluse view FILE``: watch a recording (``--record FILE`` of eval, plan, scan, handover, substitute,
run) in the browser.

``tooluse view FILE [--host 127.0.0.1] [--port 8080] [--time S] [--html OUT.html] [--for S]``

Serves the recording's 3-D scene on ``http://HOST:PORT/`` (viser; its client ships in the viser wheel,
so nothing is fetched from the network) with a timeline to scrub, the trial's components marked on
it, a play switch, the camera images and the figures (metric, success, reason) beside it, until
interrupted (or for ``--for`` seconds). ``--html OUT.html`` instead writes one self-contained page that
plays the recording without a server. Exit 2 on a missing or invalid recording (one line on stderr).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from .tools import guarded


def register(app: typer.Typer) -> None:
    """Add the ``view`` command to ``app``."""

    @app.command("view")
    @guarded
    def view(
        recording: Path = typer.Argument(..., metavar="FILE", help="a recording (tooluse.recording/1), from --record"),
        host: str = typer.Option("127.0.0.1", "--host", help="address to serve on (127.0.0.1: this machine only)"),
        port: int = typer.Option(8080, "--port", min=1, max=65535, help="port to serve on"),
        at: float = typer.Option(0.0, "--time", help="time to open at (s)"),
        html: Optional[Path] = typer.Option(None, "--html", help="write a self-contained page that plays it, and exit"),
        seconds: Optional[float] = typer.Option(None, "--for", min=0.0, help="serve this long (s), then exit"),
    ) -> None:
        """Watch a recording of a run in the browser: 3-D scene, timeline with components, figures."""
        from ..recording import load_recording

        rec = load_recording(recording)
        if html is not None:
            from ..recording.viewer import export_html

            out = export_html(rec, html)
            typer.echo(f"{rec.kind} recording ({rec.duration_s():.2f} s, {len(rec.bodies)} links) -> {out}")
            return
        from ..recording.viewer import serve

        viewer = serve(rec, host=host, port=port, t=at)
        typer.echo(f"{rec.title or rec.kind}: {rec.duration_s():.2f} s; open {viewer.url} (Ctrl-C to stop)")
        try:
            end = None if seconds is None else time.monotonic() + seconds
            while end is None or time.monotonic() < end:
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass
        finally:
            viewer.close()
