"""``tooluse substitutes generate --task T --n N --seed S -o DIR``: substitutes made from parameters.

Heavy libraries (numpy, trimesh) are imported when the command runs, not when ``tooluse --help``
lists it.
"""

from __future__ import annotations

from pathlib import Path

import typer

substitutes_app = typer.Typer(help="Substitute tools and manipulanda made from parameters (Star 2).", no_args_is_help=True)


@substitutes_app.command("generate")
def generate_cmd(
    task: str = typer.Option(..., "--task", help="knock, stir, push, scoop or cut"),
    n: int = typer.Option(20, "--n", help="how many (tool, manipulandum) pairs"),
    seed: int = typer.Option(0, "--seed", help="random seed (the same seed gives the same objects)"),
    out: Path = typer.Option(..., "-o", "--out", file_okay=False, help="folder for the meshes, their convex parts and manifest.json"),
) -> None:
    """Write N generated substitute pairs of a task: meshes (random frames), convex parts and a manifest."""
    from .generate import FAMILIES, write_set

    if task not in FAMILIES:
        typer.echo(f"error: no substitute families for task {task!r} (have: {', '.join(FAMILIES)})", err=True)
        raise typer.Exit(2)
    if not 1 <= n <= 10000:
        typer.echo(f"error: --n must be 1..10000, got {n}", err=True)
        raise typer.Exit(2)
    doc = write_set(task, n, seed, out)
    fams = sorted({p.tool.family for p in doc.pairs})
    typer.echo(f"wrote {n} {task} pairs (tool families: {', '.join(fams)}) -> {out / 'manifest.json'}")


__all__ = ["generate_cmd", "substitutes_app"]
