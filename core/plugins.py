"""The plugin manager: finds plugins through the ``tooluse`` entry-point group.

Built-in plugins are registered by the same entry points in our own ``pyproject.toml`` and loaded
exactly as a third-party plugin is; the core never imports them. A plugin that fails to import
or to register is recorded in :attr:`PluginManager.failures` and skipped.

Discovery is lazy where a distribution says what its plugins provide. A distribution may declare a
*manifest* under the entry-point group ``tooluse.manifest``: an object reference to a dict (in a
module that imports nothing heavy) mapping each of its ``tooluse`` entry points to what that plugin
provides, by kind, e.g. ``{"push": {"tasks": ["push"]}, "taamp": {"planners": ["taamp"],
"commands": {"plan": "one line of help"}}}`` (kinds as in :data:`KINDS`, plus ``commands``:
command name -> its help line). Such a plugin is imported only when something of a kind it
declares is asked for (``objects("robots")`` imports the robot plugins and no task plugin; the
command line lists commands from the manifest and imports a command's plugin when it runs;
``light``: command words -> ``module:function`` answering them before typer loads, see
:mod:`tooluse.core.cli.light`). A
plugin without a manifest entry is imported at discovery, as before. What a plugin's hooks return
is checked against its manifest when it is loaded (:meth:`PluginManager.check_manifests`).
"""

from __future__ import annotations

import importlib.metadata as md
import traceback
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import pluggy

from . import hookspecs
from .errors import PluginError

GROUP = "tooluse"
MANIFEST_GROUP = "tooluse.manifest"
KINDS = ("tasks", "robots", "planners", "perception", "learners", "demo_steps")


@dataclass
class PluginInfo:
    """Where a loaded plugin came from."""

    name: str
    module: str
    distribution: str
    version: str


@dataclass
class PluginFailure:
    """A plugin that could not be loaded: its entry point and the one-line reason."""

    name: str
    value: str
    distribution: str
    error: str
    detail: str = field(repr=False, default="")


@dataclass
class _Pending:
    """An entry point found but not imported yet, with what its distribution's manifest declares."""

    ep: Any
    distribution: str
    version: str
    provides: dict[str, Any]


_NAME_VERSION: dict[Any, tuple[str, str]] = {}


def _name_version(dist: Any) -> tuple[str, str]:
    """A distribution's name and version, its METADATA parsed once per process (importlib.metadata
    parses the whole file again at every ``.metadata`` or ``.version``: 45 parses, 0.1 s, per start)."""
    if dist is None:
        return "?", "?"
    key = getattr(dist, "_path", None) or id(dist)
    if key not in _NAME_VERSION:
        meta = dist.metadata
        _NAME_VERSION[key] = (meta["Name"], meta["Version"])
    return _NAME_VERSION[key]


class _Pluggy(pluggy.PluginManager):
    """pluggy's manager whose ``get_plugin(name)`` imports a plugin still waiting for first use."""

    owner: "PluginManager | None" = None

    def get_plugin(self, name: str) -> Any:  # noqa: D102
        if self.owner is not None and name in self.owner._pending:
            self.owner._import(self.owner._pending.pop(name))
        return super().get_plugin(name)


class PluginManager:
    """pluggy's manager with entry-point loading that reports broken plugins instead of dying."""

    def __init__(self, load_entry_points: bool = True) -> None:
        self.pm = _Pluggy(hookspecs.PROJECT)
        self.pm.owner = self
        self.pm.add_hookspecs(hookspecs)
        self.loaded: list[PluginInfo] = []
        self.failures: list[PluginFailure] = []
        self._hook_failures: set[tuple[str, str]] = set()
        self._pending: dict[str, _Pending] = {}
        self._manifests: dict[str, dict[str, Any]] = {}
        if load_entry_points:
            self.load_entry_points()

    # discovery --------------------------------------------------------------------------------

    def load_entry_points(self) -> None:
        """Find every entry point of the ``tooluse`` group; import those without a manifest entry
        now and the others when needed; record failures, never raise."""
        manifests = self._read_manifests()
        seen: set[str] = set(self._pending) | {i.name for i in self.loaded}
        for ep in md.entry_points(group=GROUP):
            if ep.name in seen:
                continue
            seen.add(ep.name)
            dname, dver = _name_version(getattr(ep, "dist", None))
            declared = manifests.get(dname, {}).get(ep.name)
            if isinstance(declared, dict):
                self._pending[ep.name] = _Pending(ep, dname, dver, declared)
                self._manifests[ep.name] = declared
            else:
                self._import(_Pending(ep, dname, dver, {}))

    def _read_manifests(self) -> dict[str, dict[str, Any]]:
        """Distribution name -> its manifest (entry-point name -> provides); a broken manifest is a
        failure and its distribution's plugins are imported eagerly instead."""
        out: dict[str, dict[str, Any]] = {}
        # every distribution on the path, not the first of each name as entry_points() does: a stale
        # <name>.egg-info in the current folder (left by an old build) would hide the installed manifest
        found = [(d, ep) for d in md.distributions() for ep in d.entry_points if ep.group == MANIFEST_GROUP]
        for dist, ep in found:
            dname = _name_version(dist)[0]
            try:
                manifest = ep.load()
                if not isinstance(manifest, dict):
                    raise TypeError(f"expected a dict, got {type(manifest).__name__}")
            except Exception as exc:
                self.failures.append(PluginFailure(f"{ep.name} (manifest)", ep.value, dname,
                                                   f"{type(exc).__name__}: {exc}", traceback.format_exc()))
                continue
            out.setdefault(dname, {}).update(manifest)
        return out

    def _import(self, entry: _Pending) -> None:
        ep = entry.ep
        try:
            plugin = ep.load()
            self.register(plugin, name=ep.name)
        except Exception as exc:  # a broken third-party plugin must not take the rest down
            self.failures.append(
                PluginFailure(ep.name, ep.value, entry.distribution, _why(exc), traceback.format_exc())
            )
            return
        self.loaded.append(PluginInfo(ep.name, ep.value, entry.distribution, entry.version))

    def _load(self, kind: str | None = None, command: str | None = None) -> None:
        """Import the pending plugins that declare ``kind`` (or the command ``command``); all with neither."""
        for name, entry in list(self._pending.items()):
            if kind is None and command is None:
                wanted = True
            elif command is not None:
                wanted = command in (entry.provides.get("commands") or {})
            else:
                wanted = bool(entry.provides.get(kind))
            if wanted:
                del self._pending[name]
                self._import(entry)

    def load_all(self) -> None:
        """Import every plugin found (``tooluse plugins`` does, to report what fails)."""
        self._load()

    def register(self, plugin: Any, name: str | None = None) -> None:
        """Register a plugin object or module; a misspelt hook is an error (``check_pending``)."""
        self.pm.register(plugin, name=name)
        try:
            self.pm.check_pending()
        except pluggy.PluginValidationError:
            self.pm.unregister(plugin)
            raise

    # what plugins provide ---------------------------------------------------------------------

    def objects(self, kind: str) -> dict[str, Any]:
        """All objects of one kind (``tasks``, ``robots``, ...), keyed by their ``name``."""
        if kind not in KINDS:
            raise PluginError(f"unknown plugin kind {kind!r}; expected one of {', '.join(KINDS)}")
        self._load(kind=kind)
        found: dict[str, Any] = {}
        for result in self._call(f"tooluse_{kind}"):
            for obj in result or []:
                found.setdefault(getattr(obj, "name"), obj)
        return found

    def command_help(self) -> dict[str, str]:
        """Command name -> one line of help, for every plugin command, importing only plugins
        without a manifest (whose commands' help comes from their typer apps)."""
        out: dict[str, str] = {}
        for provides in self._manifests.values():
            for n, text in (provides.get("commands") or {}).items():
                out.setdefault(n, str(text))
        for _, items in self._call_by_plugin("tooluse_cli", only_loaded_without_manifest=True):
            for n, sub in items or []:
                info = getattr(sub, "info", None)
                out.setdefault(n, (getattr(info, "help", None) or "").strip().split("\n")[0])
        return out

    def light_commands(self) -> dict[tuple[str, ...], str]:
        """Command words -> ``module:function`` of a handler that answers them before typer loads
        (``"light": {"skills list": "pkg.listing:answer"}`` in a manifest; the function takes the
        remaining arguments and returns the exit code, or None to let the typer command run)."""
        out: dict[tuple[str, ...], str] = {}
        for provides in self._manifests.values():
            for words, ref in (provides.get("light") or {}).items():
                out.setdefault(tuple(str(words).split()), str(ref))
        return out

    def planner_robots(self) -> dict[str, tuple[int, str, str]]:
        """Robots the planners accept (``plan(robot=...)``): name -> (DoF, source, planner entry
        point), from the manifests' ``planner_robots`` and the ``robots`` attribute of planners
        imported without a manifest; imports no plugin."""
        out: dict[str, tuple[int, str, str]] = {}
        for ep_name, provides in self._manifests.items():
            for n, (dof, source) in (provides.get("planner_robots") or {}).items():
                out.setdefault(n, (int(dof), str(source), ep_name))
        for ep_name, items in self._call_by_plugin("tooluse_planners", only_loaded_without_manifest=True):
            for planner in items or []:
                for n, (dof, source) in (getattr(planner, "robots", None) or {}).items():
                    out.setdefault(n, (int(dof), str(source), ep_name))
        return out

    def robot_rows(self) -> dict[str, tuple[int | None, str]]:
        """Robot plugin name -> (DoF or None, source), what ``tooluse robots`` lists: from the
        manifests' ``robot_info`` for plugins that declare it, importing only the robot plugins
        that do not (a manifest that declares ``robots`` but no ``robot_info`` is imported)."""
        out: dict[str, tuple[int | None, str]] = {}
        described: set[str] = set()
        for ep_name, provides in self._manifests.items():
            info = provides.get("robot_info")
            if provides.get("robots") and isinstance(info, dict):
                described.add(ep_name)
                for n, (dof, source) in info.items():
                    out.setdefault(n, (int(dof) if dof else None, str(source)))
        for name, entry in list(self._pending.items()):
            if entry.provides.get("robots") and name not in described:
                del self._pending[name]
                self._import(entry)
        for ep_name, items in self._call_by_plugin("tooluse_robots"):
            if ep_name in described:
                continue
            for obj in items or []:
                out.setdefault(getattr(obj, "name"), (getattr(obj, "dof", None) or None, str(getattr(obj, "source", ""))))
        return out

    def cli_apps(self, name: str | None = None) -> list[tuple[str, Any]]:
        """The ``(name, typer.Typer)`` sub-command groups plugins contribute (only ``name``'s when given)."""
        if name is None:
            self._load(kind="commands")
        else:
            self._load(command=name)
        apps: list[tuple[str, Any]] = []
        for result in self._call("tooluse_cli"):
            apps.extend((n, a) for n, a in (result or []) if name is None or n == name)
        return apps

    def check_manifests(self) -> list[str]:
        """Imports every plugin and compares what its hooks return with what its manifest declares;
        each difference is recorded as a failure and returned as a line."""
        self.load_all()
        problems = []
        for ep_name, provides in self._manifests.items():
            plugin = self.pm.get_plugin(ep_name)
            if plugin is None:
                continue  # failed to import: already a failure
            for kind in (*KINDS, "commands"):
                hook = getattr(plugin, "tooluse_cli" if kind == "commands" else f"tooluse_{kind}", None)
                try:
                    items = (hook() or []) if hook is not None else []
                except Exception:
                    continue  # reported by _call
                have = sorted(n for n, _ in items) if kind == "commands" else sorted(getattr(o, "name", "?") for o in items)
                want = sorted(provides.get(kind) or [])
                if have != want:
                    problems.append(f"{ep_name}: manifest declares {kind} {want}, the plugin provides {have}")
                if kind == "robots" and "robot_info" in provides:
                    have_i = {getattr(o, "name", "?"): [getattr(o, "dof", None) or None, str(getattr(o, "source", ""))] for o in items}
                    want_i = {n: [int(d) if d else None, str(s)] for n, (d, s) in (provides.get("robot_info") or {}).items()}
                    if have_i != want_i:
                        problems.append(f"{ep_name}: manifest declares robot_info {want_i}, the robots are {have_i}")
                if kind == "planners":
                    have_r = {n: [int(d), s] for o in items for n, (d, s) in (getattr(o, "robots", None) or {}).items()}
                    want_r = {n: [int(d), s] for n, (d, s) in (provides.get("planner_robots") or {}).items()}
                    if have_r != want_r:
                        problems.append(f"{ep_name}: manifest declares planner_robots {want_r}, the planners accept {have_r}")
            for words, ref in (provides.get("light") or {}).items():
                problems.extend(f"{ep_name}: {p}" for p in _check_light(str(words), str(ref), provides))
        for line in problems:
            name, msg = line.split(": ", 1)
            self.failures.append(PluginFailure(name, "manifest", self._dist_of(name), msg))
        return problems

    def _call(self, hook_name: str) -> list[Any]:
        """Call one hook on every plugin separately: a plugin whose hook raises is recorded in
        :attr:`failures` (once) and skipped, so one broken plugin never takes the rest down."""
        return [r for _, r in self._call_by_plugin(hook_name)]

    def _call_by_plugin(self, hook_name: str, only_loaded_without_manifest: bool = False) -> list[tuple[str, Any]]:
        results = []
        for impl in getattr(self.pm.hook, hook_name).get_hookimpls():
            if only_loaded_without_manifest and impl.plugin_name in self._manifests:
                continue
            try:
                results.append((impl.plugin_name, impl.function()))
            except Exception as exc:
                key = (impl.plugin_name, hook_name)
                if key not in self._hook_failures:
                    self._hook_failures.add(key)
                    self.failures.append(PluginFailure(
                        impl.plugin_name, f"{hook_name}()", self._dist_of(impl.plugin_name),
                        f"{type(exc).__name__}: {exc}", traceback.format_exc()))
        return results

    def _dist_of(self, plugin_name: str) -> str:
        return next((i.distribution for i in self.loaded if i.name == plugin_name), "?")

    def get(self, kind: str, name: str) -> Any:
        """One object by kind and name; :class:`PluginError` listing what exists if absent."""
        objs = self.objects(kind)
        if name not in objs:
            have = ", ".join(sorted(objs)) or "none"
            missing = sorted({f.error for f in self.failures if "pip install" in f.error})
            hint = f"; some plugins could not load: {'; '.join(missing)}" if missing else ""
            raise PluginError(f"no {kind[:-1] if kind.endswith('s') else kind} plugin named {name!r} (found: {have}){hint}")
        return objs[name]


def _check_light(words: str, ref: str, provides: dict[str, Any]) -> list[str]:
    """What is wrong with a manifest's light handler ``words -> ref`` (empty when nothing)."""
    if not words.split() or words.split()[0] not in (provides.get("commands") or {}):
        return [f"manifest declares a light handler for {words!r}, not one of its commands"]
    try:
        if not callable(load_object(ref)):
            return [f"manifest's light handler {ref!r} for {words!r} is not callable"]
    except Exception as exc:
        return [f"manifest's light handler {ref!r} for {words!r} cannot be loaded: {type(exc).__name__}: {exc}"]
    return []


def load_object(ref: str) -> Any:
    """The object a ``module:attribute`` reference names (the form of an entry point's value)."""
    import importlib

    module, _, attr = ref.partition(":")
    obj = importlib.import_module(module)
    for part in attr.split(".") if attr else ():
        obj = getattr(obj, part)
    return obj


def _why(exc: BaseException) -> str:
    """One line for a plugin that failed to import; names the extra to install when a library is missing."""
    from .optional import extra_for

    extra = extra_for(exc)
    return f"{type(exc).__name__}: {exc}" + (f" (pip install 'tooluse[{extra}]')" if extra else "")


@lru_cache(maxsize=1)
def get_plugin_manager() -> PluginManager:
    """The process-wide plugin manager, loaded once from entry points."""
    return PluginManager()
