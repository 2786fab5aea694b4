"""Shared helpers of the built-in robot plugins: where their URDFs live, and which body a robot uses."""

from __future__ import annotations

from pathlib import Path

from tooluse.core.errors import DocumentError

DATA = Path(__file__).resolve().parent / "data"
MODELS = ("auto", "maker", "figure")


def urdf(name: str) -> Path:
    """Path of a URDF shipped in ``plugins/robots/data`` (the figure-built bodies)."""
    return DATA / f"{name}.urdf"


def body(robot: str, model: str = "auto", arm: str | None = None) -> tuple[Path, str]:
    """The URDF a built-in robot loads and what it is (``maker`` or ``figure``).

    ``model="auto"``: the maker's description where its package is installed (and not switched off by
    ``TOOLUSE_ROBOT_MODELS=figure``), else the figure-built file; ``"maker"`` insists (DocumentError
    naming the package when it is missing); ``"figure"``: the figure-built file."""
    from tooluse.plugins.manifest import robot_model

    from . import makers

    if model not in MODELS:
        raise DocumentError(f"{robot}: model must be one of {', '.join(MODELS)}, got {model!r}")
    name = f"{robot}_{arm}" if arm else robot
    if model == "figure" or (model == "auto" and robot_model(robot)[0] != "maker"):
        return urdf(name), "figure"
    try:
        return makers.build(makers.spec(robot, arm), out_name=name), "maker"
    except KeyError:
        raise DocumentError(f"{robot}: no maker's description is installable (model=auto or figure)") from None
    except makers.ModelUnavailable as exc:
        if model == "maker":
            raise DocumentError(str(exc)) from None
        return urdf(name), "figure"


def source(robot: str, kind: str) -> str:
    """What a robot built with body ``kind`` (``maker`` or ``figure``) says it is (``Robot.source``):
    the line ``tooluse robots`` shows when that is the default body, else a line naming the choice."""
    from tooluse.plugins.manifest import FIGURES, MAKERS, robot_model

    default, line = robot_model(robot)
    if kind == default:
        return line
    if kind == "figure":
        return f"figure-built: {FIGURES[robot]}, one cylinder per link (model=figure)"
    return f"maker's description: {MAKERS[robot][2]}, meshes (model=maker)"
