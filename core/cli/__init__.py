"""The ``tooluse`` command line (typer), one module per command group:

* :mod:`.root` the ``tooluse`` app, its top-level commands (learn, apply, plugins, demo, schemas)
  and :func:`main`, the console script;
* :mod:`.robots` (``robots``, ``robot NAME fk|ik``), :mod:`.eval` (``eval``), :mod:`.substitute`
  (``substitute``, ``show-alignment``), :mod:`.demo` (the demo's work);
* :mod:`.tools` the helpers every command line shares, the core's and the plugins' alike
  (:func:`guarded`, :func:`fail`, :func:`quiet_fd`).

Names are loaded on first use, so ``from tooluse.core.cli import guarded`` does not build the app;
:func:`main` answers the light commands (:mod:`.light`: the root help, ``robots``, ``skills list``,
an unknown command) without loading typer at all.
"""

from __future__ import annotations

from typing import Any

_NAMES = {"app": "root", "_mount_subcommands": "root",
          "guarded": "tools", "fail": "tools", "quiet_fd": "tools", "quiet_imports": "tools"}

__all__ = ["app", "fail", "guarded", "main", "quiet_fd", "quiet_imports"]


def __getattr__(name: str) -> Any:
    if name in _NAMES:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_NAMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``tooluse`` script: a light command is answered by :mod:`.light`, any
    other runs the typer app (:func:`.root.main`). Exits with the command's code."""
    import sys

    from .light import answer

    code = answer(list(sys.argv[1:] if argv is None else argv))
    if code is not None:
        sys.exit(code)
    from .root import main as run_app

    run_app(argv)
