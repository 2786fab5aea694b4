"""Helpers every command line of the project shares, the core's and the plugins' alike.

* :func:`check_params` gives every option of a command the checks of the command-line contract
  (finite numbers, seeds and counts in range, paths that are files or folders as declared), so bad
  input stops before the command runs: exit 2, one line naming the option, nothing written;
* :func:`guarded` turns errors into the command-line contract: a :class:`ToolUseError` becomes one
  line on stderr and its exit code (2 bad input, 1 failed task), an unreadable file one line and 2,
  anything else (a bug) one line and 1; never a traceback.
* :func:`quiet_fd` silences C-level writes to a file descriptor (pybullet prints its connection
  banner on stdout and its build time on stderr), so ``--json`` output and one-line errors stay clean;
  :func:`quiet_imports` does it for the import of a module, whenever that happens.
"""

from __future__ import annotations

import functools
import importlib.abc
import sys
from typing import Any, Callable, TypeVar

import typer

from ..errors import ToolUseError
from ..quiet import quiet_fd

__all__ = ["check_params", "fail", "guarded", "one_line", "quiet_fd", "quiet_imports"]

F = TypeVar("F", bound=Callable[..., Any])


def fail(message: str, code: int = 2) -> typer.Exit:
    """Print ``error: <message>`` as one line on stderr; returns the :class:`typer.Exit` to raise."""
    typer.echo(f"error: {' '.join(str(message).split())}", err=True)
    return typer.Exit(code)


def missing(exc: ImportError) -> str:
    """One line for a library that is not installed: which extra brings it, when one does."""
    from ..optional import extra_for

    extra = extra_for(exc)
    if extra:
        return f"this needs {exc.name}, which is not installed: pip install 'tooluse[{extra}]'"
    return f"a library is missing: {type(exc).__name__}: {exc}"


def guarded(fn: F) -> F:
    """Decorate a command so it keeps the exit-code contract and never prints a traceback."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except typer.Exit:
            raise
        except ToolUseError as exc:
            raise fail(str(exc), exc.exit_code) from None
        except KeyboardInterrupt:
            raise fail("interrupted", 130) from None
        except ImportError as exc:
            raise fail(missing(exc), 2) from None
        except OSError as exc:
            where = getattr(exc, "filename", None)
            raise fail(f"{exc.strerror or exc}" + (f" ({where})" if where else ""), 2) from None
        except Exception as exc:  # a bug, but the user still gets one line, not a traceback
            raise fail(f"internal error: {type(exc).__name__}: {exc}", 1) from None

    return wrapper  # type: ignore[return-value]


class _QuietLoader(importlib.abc.Loader):
    """Wraps a module's loader: creating and running the module happen with stderr silenced."""

    def __init__(self, loader: Any) -> None:
        self.loader = loader

    def create_module(self, spec: Any) -> Any:  # noqa: D102
        with quiet_fd(2):
            return self.loader.create_module(spec)

    def exec_module(self, module: Any) -> None:  # noqa: D102
        with quiet_fd(2):
            self.loader.exec_module(module)


class _QuietImports(importlib.abc.MetaPathFinder):
    def __init__(self, names: set[str]) -> None:
        self.names = names

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> Any:  # noqa: D102
        if fullname not in self.names:
            return None
        for finder in sys.meta_path:
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(fullname, path, target)
            if spec is not None and spec.loader is not None:
                spec.loader = _QuietLoader(spec.loader)
                return spec
        return None


def quiet_imports(*names: str) -> None:
    """Import the modules ``names`` with C-level stderr silenced whenever they are first imported
    (pybullet prints its build time there), without importing them now."""
    for finder in sys.meta_path:
        if isinstance(finder, _QuietImports):
            finder.names.update(names)
            return
    sys.meta_path.insert(0, _QuietImports(set(names)))


#: seeds are what numpy's generators take
SEED_MAX = 2**32 - 1
#: integers without a declared range stay within this (a value beyond it is a typo, not a wish)
INT_LIMIT = 2**31 - 1
#: options that count or measure something must be positive, whoever declares them
POSITIVE = frozenset({"trials", "steps", "runs", "timeout", "turns", "circles", "demos", "n"})


def one_line(text: Any) -> str:
    """``text`` with every run of whitespace (newlines too) made one space."""
    return " ".join(str(text).split())


def _base(annotation: Any) -> Any:
    """``int`` for ``Optional[int]`` and the like."""
    import typing

    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    return args[0] if typing.get_origin(annotation) is typing.Union and len(args) == 1 else annotation


def _check(param: Any, value: Any) -> None:
    """Raise :class:`typer.BadParameter` when ``value`` (converted) breaks the contract for ``param``."""
    import math
    from pathlib import Path

    if value is None or isinstance(value, bool):
        return
    if isinstance(value, (list, tuple)):
        for v in value:
            _check(param, v)
        return
    name = (param.name or "").lower()
    if isinstance(value, float):
        if not math.isfinite(value):
            raise typer.BadParameter(f"expected a finite number, got {value}")
        if name in POSITIVE and value <= 0:
            raise typer.BadParameter(f"expected a number above 0, got {value}")
    elif isinstance(value, int):
        lo, hi = param.min, param.max
        if name == "seed":
            lo, hi = max(0, lo if lo is not None else 0), min(SEED_MAX, hi if hi is not None else SEED_MAX)
        elif name in POSITIVE:
            lo = max(1, lo if lo is not None else 1)
        lo = -INT_LIMIT if lo is None else lo
        hi = INT_LIMIT if hi is None else hi
        if not lo <= value <= hi:
            raise typer.BadParameter(f"expected an integer from {lo} to {hi}, got {value}")
    elif isinstance(value, Path):
        info = param.type_descriptor.parameter_info
        if value.is_dir() and (not getattr(info, "dir_okay", True) or _wants_file(param)):
            raise typer.BadParameter(f"expected a file, got the folder {str(value)!r}")
        if value.exists() and not value.is_dir() and (not getattr(info, "file_okay", True) or _wants_folder(param)):
            raise typer.BadParameter(f"expected a folder, got the file {str(value)!r}")


def _is_text(param: Any) -> bool:
    """A ``str`` (or list of ``str``) parameter: names, locators, lists the command parses itself."""
    import typing

    ann = _base(param.type_descriptor.annotation)
    if typing.get_origin(ann) in (list, tuple):
        ann = _base((typing.get_args(ann) or (None,))[0])
    return ann is str and not param.type_descriptor.is_path


def _typed_empty(ctx: Any, param: Any, value: Any) -> bool:
    """Whether an empty (or blank) text was typed on the command line for ``param`` (a default of
    ``""`` is the command's own business)."""
    source = ctx.get_parameter_source(param.name)  # (typer 0.29 has its own copy of click's enum)
    if getattr(source, "name", None) != "COMMANDLINE":
        return False
    values = value if isinstance(value, (list, tuple)) else [value]
    return any(isinstance(v, str) and v.strip() == "" for v in values)


def _wants_file(param: Any) -> bool:
    """An undeclared path option that names a file by convention (``-o/--output``, ``FILE`` arguments)."""
    info = param.type_descriptor.parameter_info
    declared = getattr(info, "dir_okay", True) is False or getattr(info, "file_okay", True) is False
    if declared:
        return getattr(info, "dir_okay", True) is False
    name = (param.name or "").lower()
    return name in ("output", "file", "keyfile", "skill_file", "skill_path", "config", "grasp", "pose") or \
        "-o" in (getattr(param, "opts", None) or [])


def _wants_folder(param: Any) -> bool:
    """An undeclared path option that names a folder by convention: ``--out`` with a folder as default."""
    from pathlib import Path

    default = getattr(param, "default", None)
    return (param.name or "").lower() in ("out", "out_dir", "folder") and isinstance(default, Path) and not default.suffix


def plain_help(command: Any) -> Any:
    """``command``'s ``--help`` flag, when not given (None), skips typer 0.29's value coercion, which
    imports pydantic (about 0.2 s) for a flag whose unset value stays None anyway; ``tooluse CMD
    --help`` went through it at the root group. Its callback still sees the value. Returns ``command``."""
    if getattr(command, "_tooluse_plain_help", False) or not hasattr(command, "get_help_option"):
        return command
    original = command.get_help_option

    def get_help_option(ctx: Any, _orig: Any = original) -> Any:
        opt = _orig(ctx)
        if opt is not None and not getattr(opt, "_tooluse_plain", False):
            process = opt.process_value

            def process_value(ctx: Any, value: Any, _process: Any = process, _opt: Any = opt) -> Any:
                if value is not None:
                    return _process(ctx, value)
                return _opt.callback(ctx, _opt, None) if _opt.callback is not None else None

            opt.process_value, opt._tooluse_plain = process_value, True
        return opt

    command.get_help_option, command._tooluse_plain_help = get_help_option, True
    return command


def check_params(command: Any) -> Any:
    """Give ``command`` (a click command or group, recursively) the contract's checks; returns it."""
    plain_help(command)
    for param in getattr(command, "params", []):
        if getattr(param, "_tooluse_checked", False) or not hasattr(param, "type_descriptor"):
            continue
        base = _base(param.type_descriptor.annotation)
        if base not in (int, float) and not param.type_descriptor.is_path and not _is_text(param):
            continue
        original = param.process_value

        def process_value(ctx: Any, value: Any, _orig: Any = original, _param: Any = param) -> Any:
            if isinstance(value, str) and value.strip() == "" and _param.type_descriptor.is_path:
                raise typer.BadParameter("expected a path, got an empty string", ctx=ctx, param=_param)
            if _is_text(_param) and _typed_empty(ctx, _param, value):
                raise typer.BadParameter("expected a value, got an empty string", ctx=ctx, param=_param)
            out = _orig(ctx, value)
            try:
                _check(_param, out)
            except typer.BadParameter as exc:
                exc.ctx, exc.param = ctx, _param
                raise
            return out

        param.process_value = process_value
        param._tooluse_checked = True
    for sub in (getattr(command, "commands", None) or {}).values():
        check_params(sub)
    return command
