"""The plugin manager: loads every entry point of group ``hexplan`` in isolation and keeps the registry.

Built-in plugins (``hexplan_plugins.*``) are entry points of this package, found exactly as a
third-party package's are. ``HEXPLAN_LOAD_PLUGINS`` (comma-separated entry-point names; empty for
none) restricts which load; ``HEXPLAN_DISABLE_PLUGINS`` excludes some.

Commands come from a second group, ``hexplan.commands``: modules that only add typer commands
(``register_commands``) and import what they run when they run it. The command line loads that group
at start-up and the components (group ``hexplan``, whose modules import numpy and their kernels) on
first use, so ``hexplan --help`` costs no numpy. A package of another distribution in group ``hexplan``
may still add commands from its component module, as before: then the registry loads at start-up.
"""

from __future__ import annotations

import os
import traceback
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any, Callable, Iterable

import pluggy

from hexplan import hookspecs
from hexplan.errors import HexplanError, PluginError, UnknownComponent

GROUP = "hexplan"
COMMANDS_GROUP = "hexplan.commands"
OWN_DISTRIBUTION = "hexplan"
KINDS = ("planner", "predator", "filter", "transport", "executor")


@dataclass(frozen=True)
class Component:
    """A registered component: ``factory`` builds it from ``params`` (an instance of ``params_type``)."""

    kind: str
    name: str
    factory: Callable[..., Any]
    params_type: type | None
    help: str
    plugin: str
    rules: tuple[str, ...] | None = None  # predators: the arena's predator.* keys the model honours (None: undeclared)


@dataclass(frozen=True)
class PluginInfo:
    """An entry point: its name, the distribution that ships it, and whether it loaded."""

    name: str
    distribution: str
    version: str
    module: str
    error: str | None = None
    components: tuple[tuple[str, str], ...] = ()
    commands: tuple[str, ...] = ()  # the commands it adds (register_commands), e.g. "import cellworld"


class ComponentConflict(HexplanError):
    """Two plugins register a component of the same kind and name (exit status 2: the user chooses one)."""

    exit_code = 2


@dataclass
class Registry:
    """All loaded plugins and their components."""

    manager: pluggy.PluginManager
    plugins: list[PluginInfo] = field(default_factory=list)
    components: dict[str, dict[str, Component]] = field(default_factory=lambda: {k: {} for k in KINDS})
    excluded: list[str] = field(default_factory=list)  # entry points not loaded (HEXPLAN_LOAD/DISABLE_PLUGINS)
    #: (kind, name) -> every component registered under it, when two plugins chose the same name
    conflicts: dict[tuple[str, str], list[Component]] = field(default_factory=dict)

    def get(self, kind: str, name: str) -> Component:
        """The component ``name`` of ``kind``; :class:`UnknownComponent` lists the available ones and says
        which plugins failed to load or were left out, since the name may be one of theirs;
        :class:`ComponentConflict` when two plugins provide the name (neither is chosen silently)."""
        if (kind, name) in self.conflicts:
            raise ComponentConflict(self.conflict_message(kind, name))
        try:
            return self.components[kind][name]
        except KeyError:
            raise UnknownComponent(kind, name, self.components[kind], self.missing_hint(name)) from None

    def origin(self, plugin: str) -> str:
        """``plugin 'tlppo' (package hexplan 0.1.0)``: where a plugin's code comes from, for messages."""
        info = next((p for p in self.plugins if p.name == plugin), None)
        return f"plugin {plugin!r}" + (f" (package {info.distribution} {info.version})" if info else "")

    def describe(self, kind: str, name: str) -> str:
        """``planner 'greedy' of plugin 'greedy' (package hexplan-greedy 0.1)``; the name alone if unknown."""
        component = self.components.get(kind, {}).get(name)
        return f"{kind} {name!r}" + (f" of {self.origin(component.plugin)}" if component is not None else "")

    def conflict_message(self, kind: str, name: str) -> str:
        both = self.conflicts[(kind, name)]
        return (f"{kind} {name!r} is provided by {' and by '.join(self.origin(c.plugin) for c in both)}: "
                f"choose one by not loading the other (--disable-plugins {both[-1].plugin}, or "
                f"HEXPLAN_DISABLE_PLUGINS; see docs/plugins.md, \"Names\")")

    def missing_hint(self, name: str) -> str:
        """Why a component called ``name`` may be missing: plugins that failed to load or were not loaded."""
        parts = []
        same = [p for p in self.failures if p.name == name]
        if same:
            parts.append(f"plugin {name!r} from {same[0].distribution} failed to load: {same[0].error}")
        elif self.failures:
            parts.append(f"plugins that failed to load: {', '.join(p.name for p in self.failures)} (see `hexplan plugins`)")
        if name in self.excluded:
            parts.append(f"plugin {name!r} is installed but not loaded (--plugins/--disable-plugins, "
                         "HEXPLAN_LOAD_PLUGINS/HEXPLAN_DISABLE_PLUGINS)")
        elif self.excluded:
            parts.append(f"installed but not loaded: {', '.join(self.excluded)} (--plugins/--disable-plugins)")
        return "".join(f"; {p}" for p in parts)

    def names(self, kind: str) -> list[str]:
        return sorted(self.components[kind])

    @property
    def failures(self) -> list[PluginInfo]:
        return [p for p in self.plugins if p.error]


def _selected(names: list[str]) -> set[str]:
    only = os.environ.get("HEXPLAN_LOAD_PLUGINS")
    chosen = set(names) if only is None else {n.strip() for n in only.split(",") if n.strip()}
    disabled = {n.strip() for n in os.environ.get("HEXPLAN_DISABLE_PLUGINS", "").split(",") if n.strip()}
    return chosen - disabled


def load_registry() -> Registry:
    """Load the entry points of group ``hexplan`` (each in isolation) and collect their components."""
    pm = pluggy.PluginManager(GROUP)
    pm.add_hookspecs(hookspecs)
    registry = Registry(pm)
    eps = sorted(metadata.entry_points(group=GROUP), key=lambda e: e.name)
    seen: dict[str, str] = {}  # entry-point name -> the distribution it was loaded from
    selected = _selected([e.name for e in eps])
    for ep in eps:
        if ep.name in seen:
            dist = ep.dist.name if ep.dist else "?"
            if dist != seen[ep.name]:  # the same distribution may be listed twice (an editable install)
                registry.plugins.append(PluginInfo(
                    ep.name, dist, ep.dist.version if ep.dist else "?", ep.value,
                    f"its entry-point name {ep.name!r} is already taken by the package {seen[ep.name]}: not loaded "
                    "(an entry point of group 'hexplan' needs a name of its own)"))
            continue
        if ep.name not in selected:
            if ep.name not in registry.excluded:
                registry.excluded.append(ep.name)
            continue
        dist = ep.dist.name if ep.dist else "?"
        seen[ep.name] = dist
        version = ep.dist.version if ep.dist else "?"
        try:
            module = ep.load()
            pm.register(module, name=ep.name)
            provided = _collect(registry, pm, module, ep.name)
        except Exception as exc:  # a broken plugin must not break the others
            if pm.get_plugin(ep.name) is not None:
                pm.unregister(name=ep.name)
            registry.plugins.append(_failure(ep, exc))
            continue
        registry.plugins.append(PluginInfo(ep.name, dist, version, ep.value, None, tuple(provided)))
    return registry


#: plugin name -> the commands it added (filled at start-up, before the registry may have loaded)
_added_commands: dict[str, tuple[str, ...]] = {}
#: entry points of group ``hexplan.commands`` that failed, kept for the registry's plugin list
_command_failures: list[PluginInfo] = []


def load_commands(cli: Any) -> list[PluginInfo]:
    """Add every plugin's commands to ``cli``: the modules of group ``hexplan.commands`` (selected by
    the same names as the components), then, when a package other than hexplan has entry points in
    group ``hexplan``, whatever their modules add (which loads the registry). Returns the plugins that
    failed (each also listed by ``hexplan plugins``); a failing one is not fatal."""
    failures: list[PluginInfo] = []
    pm = pluggy.PluginManager(GROUP)
    pm.add_hookspecs(hookspecs)
    eps = sorted(metadata.entry_points(group=COMMANDS_GROUP), key=lambda e: e.name)
    selected = _selected([e.name for e in eps])
    for ep in eps:
        if ep.name not in selected or pm.has_plugin(ep.name):
            continue
        try:
            pm.register(ep.load(), name=ep.name)
        except Exception as exc:
            failures.append(_failure(ep, exc))
    failures += _add_commands(pm, cli)
    _command_failures[:] = failures  # before registry(): its listeners skip what start-up reported
    components = list(metadata.entry_points(group=GROUP))
    selected = _selected([e.name for e in components])
    if any(e.name in selected and e.dist is not None and e.dist.name != OWN_DISTRIBUTION for e in components):
        reg = registry()
        failures += _add_commands(reg.manager, cli)
        _command_failures[:] = failures
        reg.plugins = _with_commands(reg.plugins) + [f for f in failures if f not in reg.plugins]
    return failures


def _with_commands(plugins: list[PluginInfo]) -> list[PluginInfo]:
    import dataclasses

    return [dataclasses.replace(p, commands=_added_commands.get(p.name, ())) if not p.error else p for p in plugins]


def _add_commands(pm: pluggy.PluginManager, cli: Any) -> list[PluginInfo]:
    failures = []
    for impl in pm.hook.register_commands.get_hookimpls():
        before = _command_names(cli)
        try:
            impl.function(cli)
        except Exception as exc:
            failures.append(PluginInfo(impl.plugin_name, "?", "?", "?", f"register_commands: {type(exc).__name__}: {exc}"))
            continue
        added = tuple(n for n in _command_names(cli) if n not in before)
        _added_commands[impl.plugin_name] = _added_commands.get(impl.plugin_name, ()) + added
    return failures


def _failure(ep: Any, exc: Exception) -> PluginInfo:
    last = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    where = f" ({last.filename}:{last.lineno})" if last else ""
    dist = ep.dist.name if ep.dist else "?"
    return PluginInfo(ep.name, dist, ep.dist.version if ep.dist else "?", ep.value, f"{type(exc).__name__}: {exc}{where}")


def _command_names(cli: Any) -> list[str]:
    """``["run", "import cellworld", ...]``: the commands and groups of ``cli``'s typer apps, by their names."""
    names = []
    for prefix, app in (("", getattr(cli, "root", None)), ("import ", getattr(cli, "importers", None)),
                        ("export ", getattr(cli, "exporters", None))):
        if app is None:
            continue
        for c in app.registered_commands:
            names.append(prefix + (c.name or getattr(c.callback, "__name__", "?")))
        for g in app.registered_groups:
            names.append(prefix + (g.name or "?"))
    return names


#: The methods a component of each kind must have (the protocols of :mod:`hexplan.components`).
REQUIRED_METHODS = {"planner": ("reset", "decide"), "filter": ("reset", "update", "sample", "probabilities"),
                    "transport": ("start_episode", "act", "close")}


def check_registration(kind: str, name: Any, factory: Any, params: Any, help: Any, rules: Any) -> None:
    """What ``register(name, factory, params=..., help=..., rules=...)`` was handed, checked where it was
    handed over: :class:`PluginError` (which :func:`load_registry` records against the plugin) otherwise."""
    import dataclasses

    def bad(message: str) -> PluginError:
        return PluginError(f"register_{kind}s: register({name!r}, ...): {message}")

    if not isinstance(name, str) or not name.strip() or name != name.strip():
        raise bad("the name must be a non-empty string without surrounding spaces")
    if not callable(factory):
        raise bad(f"the factory must be callable, not {type(factory).__name__}")
    if params is not None and not (isinstance(params, type) and dataclasses.is_dataclass(params)):
        what = params.__name__ if isinstance(params, type) else type(params).__name__ + " instance"
        raise bad(f"params must be a dataclass (the class itself, built from plugins.{name}), not {what}")
    if not isinstance(help, str):
        raise bad(f"help must be a string, not {type(help).__name__}")
    if rules is not None and (isinstance(rules, str) or not all(isinstance(r, str) for r in rules)):
        raise bad("rules must be a list of predator.* key names")


def _collect(registry: Registry, pm: pluggy.PluginManager, module: Any, plugin: str) -> list[tuple[str, str]]:
    provided: list[tuple[str, str]] = []
    staged: list[Component] = []

    def registrar(kind: str):
        def register(name: str, factory: Callable[..., Any], params: type | None = None, help: str = "",
                     rules: Iterable[str] | None = None) -> None:
            check_registration(kind, name, factory, params, help, rules)
            staged.append(Component(kind, name, factory, params, help or (factory.__doc__ or "").strip().split("\n")[0], plugin,
                                    None if rules is None else tuple(rules)))
        return register

    for kind in KINDS:
        for impl in getattr(pm.hook, f"register_{kind}s").get_hookimpls():
            if impl.plugin_name == plugin:
                impl.function(registrar(kind))
    # all or nothing: a plugin whose registration fails half way contributes no component
    for c in staged:
        taken = registry.components[c.kind].get(c.name)
        if taken is not None and taken.plugin != c.plugin:
            # neither wins silently: asking for the name is an error naming both (Registry.get)
            registry.conflicts.setdefault((c.kind, c.name), [taken]).append(c)
        else:
            registry.components[c.kind][c.name] = c
        provided.append((c.kind, c.name))
    return provided


_registry: Registry | None = None


#: called with the registry once it has loaded (the command line reports failed plugins from here)
load_listeners: list[Callable[[Registry], None]] = []


def registry() -> Registry:
    """The process-wide registry (loaded on first use), with the commands each plugin added."""
    global _registry
    if _registry is None:
        loaded = load_registry()
        loaded.plugins = _with_commands(loaded.plugins) + [f for f in _command_failures if f not in loaded.plugins]
        _registry = loaded
        for listener in load_listeners:
            listener(loaded)
    return _registry


def reset_registry() -> None:
    """Forget the loaded plugins (tests change ``HEXPLAN_LOAD_PLUGINS`` between calls)."""
    global _registry
    _registry = None
