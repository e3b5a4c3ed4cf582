"""The plugin manager: loads every entry point of group ``hexplan`` in isolation and keeps the registry.

Built-in plugins (``hexplan_plugins.*``) are entry points of this package, found exactly as a
third-party package's are. ``HEXPLAN_LOAD_PLUGINS`` (comma-separated entry-point names; empty for
none) restricts which load; ``HEXPLAN_DISABLE_PLUGINS`` excludes some.
"""

from __future__ import annotations

import os
import traceback
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any, Callable, Iterable

import pluggy

from hexplan import hookspecs
from hexplan.errors import UnknownComponent

GROUP = "hexplan"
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


@dataclass
class Registry:
    """All loaded plugins and their components."""

    manager: pluggy.PluginManager
    plugins: list[PluginInfo] = field(default_factory=list)
    components: dict[str, dict[str, Component]] = field(default_factory=lambda: {k: {} for k in KINDS})
    excluded: list[str] = field(default_factory=list)  # entry points not loaded (HEXPLAN_LOAD/DISABLE_PLUGINS)

    def get(self, kind: str, name: str) -> Component:
        """The component ``name`` of ``kind``; :class:`UnknownComponent` lists the available ones and says
        which plugins failed to load or were left out, since the name may be one of theirs."""
        try:
            return self.components[kind][name]
        except KeyError:
            raise UnknownComponent(kind, name, self.components[kind], self.missing_hint(name)) from None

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
    seen: set[str] = set()
    selected = _selected([e.name for e in eps])
    for ep in eps:
        if ep.name in seen:
            continue
        if ep.name not in selected:
            if ep.name not in registry.excluded:
                registry.excluded.append(ep.name)
            continue
        seen.add(ep.name)
        dist = ep.dist.name if ep.dist else "?"
        version = ep.dist.version if ep.dist else "?"
        try:
            module = ep.load()
            pm.register(module, name=ep.name)
            provided = _collect(registry, pm, module, ep.name)
        except Exception as exc:  # a broken plugin must not break the others
            if pm.get_plugin(ep.name) is not None:
                pm.unregister(name=ep.name)
            last = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
            where = f" ({last.filename}:{last.lineno})" if last else ""
            registry.plugins.append(PluginInfo(ep.name, dist, version, ep.value, f"{type(exc).__name__}: {exc}{where}"))
            continue
        registry.plugins.append(PluginInfo(ep.name, dist, version, ep.value, None, tuple(provided)))
    return registry


def add_commands(registry: Registry, cli: Any) -> None:
    """Let every loaded plugin add its commands to ``cli``; a failing one is recorded, not fatal."""
    for impl in registry.manager.hook.register_commands.get_hookimpls():
        try:
            impl.function(cli)
        except Exception as exc:
            registry.plugins.append(PluginInfo(impl.plugin_name, "?", "?", "?", f"register_commands: {type(exc).__name__}: {exc}"))


def _collect(registry: Registry, pm: pluggy.PluginManager, module: Any, plugin: str) -> list[tuple[str, str]]:
    provided: list[tuple[str, str]] = []
    staged: list[Component] = []

    def registrar(kind: str):
        def register(name: str, factory: Callable[..., Any], params: type | None = None, help: str = "",
                     rules: Iterable[str] | None = None) -> None:
            staged.append(Component(kind, name, factory, params, help or (factory.__doc__ or "").strip().split("\n")[0], plugin,
                                    None if rules is None else tuple(rules)))
        return register

    for kind in KINDS:
        for impl in getattr(pm.hook, f"register_{kind}s").get_hookimpls():
            if impl.plugin_name == plugin:
                impl.function(registrar(kind))
    # all or nothing: a plugin whose registration fails half way contributes no component
    for c in staged:
        registry.components[c.kind][c.name] = c
        provided.append((c.kind, c.name))
    return provided


_registry: Registry | None = None


def registry() -> Registry:
    """The process-wide registry (loaded on first use)."""
    global _registry
    if _registry is None:
        _registry = load_registry()
    return _registry


def reset_registry() -> None:
    """Forget the loaded plugins (tests change ``HEXPLAN_LOAD_PLUGINS`` between calls)."""
    global _registry
    _registry = None
