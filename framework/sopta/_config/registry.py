"""The component registry: pluggy hooks, loaded from the ``sopta.plugins`` entry points.

Built-in plugins and third-party plugins take the same path: an entry point in the group
``sopta.plugins`` names a module with ``@sopta.hookimpl`` functions (the core's own benchmarks
too: the entry point ``sopta``). Names are validated; a function that looks like a hook but is
not one (``sopta_feature_learner``, or a hook without ``@sopta.hookimpl``) is refused; a name
provided twice is a conflict that names both providers and makes only that name unusable; and a
plugin that fails to import is reported as a warning while the rest keep working.
"""

from __future__ import annotations

import difflib
import importlib
import os
import re
import typing
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from importlib import metadata
from types import ModuleType
from typing import Any

import pluggy

from .._base.errors import PluginError
from .._runtime.interfaces import BuildContext
from . import hookspecs as _hookspecs
from .records import BenchmarkSpec, ComponentConfig, ComponentSpec

__all__ = ["ENTRY_POINT_GROUP", "Conflict", "RegisteredComponent", "Registry", "get_registry"]

ENTRY_POINT_GROUP = "sopta.plugins"
AUTOLOAD_ENV = "SOPTA_DISABLE_PLUGIN_AUTOLOAD"
_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")


#: what a plugin's own code (its import, its hooks) may raise without stopping sopta: any
#: error, and sys.exit() -- a plugin that exits at import must not end ``sopta validate`` or
#: ``sopta run`` with status 0 and no output (a CI would count that as a pass)
_PLUGIN_FAILURES = (Exception, SystemExit)


@dataclass(frozen=True, slots=True)
class Provider:
    """Where a plugin comes from: its registration name and distribution."""

    plugin: str
    distribution: str
    version: str

    def __str__(self) -> str:
        return f"plugin {self.plugin!r} ({self.distribution} {self.version})"


@dataclass(frozen=True, slots=True)
class RegisteredComponent:
    kind: str
    spec: ComponentSpec
    provider: Provider

    @property
    def name(self) -> str:
        return self.spec.name


@dataclass(frozen=True, slots=True)
class Conflict:
    """A name of one kind that several plugins provide: none of them is used."""

    kind: str
    name: str
    components: tuple[RegisteredComponent, ...]

    @property
    def message(self) -> str:
        providers = " and by ".join(str(c.provider) for c in self.components)
        return (
            f"{self.kind} {self.name!r} is provided twice: by {providers}; uninstall one of "
            "them, or list only one in the config's plugins: [...]"
        )


@dataclass(frozen=True, slots=True)
class RegisteredBenchmark:
    spec: BenchmarkSpec
    provider: Provider


class Registry:
    """All components known to this process, by kind and name."""

    def __init__(self) -> None:
        self._pm = pluggy.PluginManager(_hookspecs.PROJECT)
        self._pm.add_hookspecs(_hookspecs)
        self._providers: dict[str, Provider] = {}
        self.failures: dict[str, str] = {}
        #: the plugin names this registry was restricted to (``plugins: [...]``), else None
        self.selected: list[str] | None = None
        #: where that restriction was written (``file:line``), for error messages
        self.selected_by: str | None = None
        self._components: dict[str, dict[str, RegisteredComponent]] | None = None
        self._conflicts: dict[tuple[str, str], Conflict] = {}
        self._benchmarks: dict[str, RegisteredBenchmark] | None = None

    # -- loading ---------------------------------------------------------------------------
    @classmethod
    def load(
        cls,
        plugins: Sequence[str] | None = None,
        *,
        autoload: bool | None = None,
        selected_by: str | None = None,
    ) -> Registry:
        """Load plugins from entry points.

        Args:
            plugins: entry-point names (or importable module paths) to load. When given, only
                these are loaded (built-in plugins too must be listed); a name that cannot be
                found or imported is an error.
            autoload: load every installed entry point; defaults to True unless the environment
                sets ``SOPTA_DISABLE_PLUGIN_AUTOLOAD=1``. Ignored when ``plugins`` is given.
            selected_by: where ``plugins`` was written (``file:line``), named by the message
                for a component that the list leaves out.
        """
        registry = cls()
        entry_points = {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}
        if plugins is not None:
            registry.selected = list(plugins)
            registry.selected_by = selected_by
            for name in plugins:
                if name in entry_points:
                    registry._load_entry_point(entry_points[name], strict=True)
                else:
                    try:
                        module = importlib.import_module(name)
                    except _PLUGIN_FAILURES as exc:
                        known = ", ".join(sorted(entry_points)) or "none"
                        raise PluginError(
                            f"plugin {name!r} is neither an installed sopta plugin "
                            f"{did_you_mean(name, entry_points)}(known: {known}) nor an "
                            f"importable module: {type(exc).__name__}: {exc}"
                        ) from None
                    registry.register(module, name=name)
            return registry
        if autoload is None:
            autoload = os.environ.get(AUTOLOAD_ENV, "") not in ("1", "true", "yes")
        if autoload:
            for ep in entry_points.values():
                registry._load_entry_point(ep, strict=False)
        return registry

    def _load_entry_point(self, ep: metadata.EntryPoint, *, strict: bool) -> None:
        dist = ep.dist
        provider = Provider(
            ep.name,
            dist.metadata["Name"] if dist is not None else "?",
            dist.version if dist is not None else "?",
        )
        try:
            module = ep.load()
        except _PLUGIN_FAILURES as exc:
            message = f"{provider} failed to import: {type(exc).__name__}: {exc}"
            if strict:
                raise PluginError(message) from None
            self.failures[ep.name] = message
            warnings.warn(f"sopta: {message}", RuntimeWarning, stacklevel=3)
            return
        try:
            self.register(module, name=ep.name, provider=provider)
        except PluginError as exc:
            if strict:
                raise
            self.failures[ep.name] = str(exc)
            warnings.warn(f"sopta: {exc}", RuntimeWarning, stacklevel=3)

    def register(
        self, plugin: ModuleType | object, *, name: str, provider: Provider | None = None
    ) -> None:
        """Register a plugin object (a module or any object with hookimpls) under ``name``."""
        if name in self._providers:
            raise PluginError(
                f"two plugins are registered as {name!r}: {self._providers[name]} and "
                f"{provider or name}"
            )
        if provider is None:
            provider = Provider(name, _distribution_of(plugin), "?")
        _check_hook_names(plugin, provider)
        try:
            self._pm.register(plugin, name=name)
        except Exception as exc:  # pluggy validates hook names and signatures
            raise PluginError(f"{provider} is not a valid sopta plugin: {exc}") from None
        self._providers[name] = provider
        self._components = None
        self._benchmarks = None

    @property
    def plugin_names(self) -> list[str]:
        return list(self._providers)

    def provider(self, plugin: str) -> Provider:
        return self._providers[plugin]

    # -- collecting ------------------------------------------------------------------------
    def _collect(self, hook_name: str) -> Iterable[tuple[Provider, Any]]:
        hook = getattr(self._pm.hook, hook_name)
        for impl in reversed(hook.get_hookimpls()):  # registration order
            provider = self._providers[impl.plugin_name]
            try:
                records = impl.function()
            except _PLUGIN_FAILURES as exc:
                message = f"{provider}: hook {hook_name} raised {type(exc).__name__}: {exc}"
                self.failures[f"{impl.plugin_name}.{hook_name}"] = message
                warnings.warn(f"sopta: {message}", RuntimeWarning, stacklevel=2)
                continue
            if records is None:
                continue
            if not isinstance(records, (list, tuple)):
                raise PluginError(f"{provider}: hook {hook_name} must return a list of records")
            for record in records:
                yield provider, record

    def _components_by_kind(self) -> dict[str, dict[str, RegisteredComponent]]:
        if self._components is None:
            table: dict[str, dict[str, RegisteredComponent]] = {}
            offered: dict[tuple[str, str], list[RegisteredComponent]] = {}
            for kind, hook_name in _hookspecs.KIND_HOOKS.items():
                table[kind] = {}
                for provider, spec in self._collect(hook_name):
                    _validate_spec(kind, spec, provider)
                    component = RegisteredComponent(kind, spec, provider)
                    offered.setdefault((kind, spec.name), []).append(component)
                    table[kind].setdefault(spec.name, component)
            self._conflicts = {
                key: Conflict(key[0], key[1], tuple(found))
                for key, found in offered.items()
                if len(found) > 1
            }
            for (kind, name), conflict in self._conflicts.items():
                del table[kind][name]
                warnings.warn(f"sopta: {conflict.message}", RuntimeWarning, stacklevel=3)
            self._components = table
        return self._components

    def kinds(self) -> list[str]:
        return list(_hookspecs.KIND_HOOKS)

    def components(self, kind: str) -> dict[str, RegisteredComponent]:
        """Every usable component of ``kind`` by name (registration order); a name that two
        plugins provide is left out (see :meth:`conflicts`)."""
        table = self._components_by_kind()
        if kind not in table:
            raise PluginError(f"unknown component kind {kind!r}; kinds: {', '.join(table)}")
        return table[kind]

    def conflicts(self) -> list[Conflict]:
        """Names provided by more than one plugin (unusable until one of them goes)."""
        self._components_by_kind()
        return list(self._conflicts.values())

    def get(self, kind: str, name: str) -> RegisteredComponent:
        components = self.components(kind)
        if name not in components:
            conflict = self._conflicts.get((kind, name))
            if conflict is not None:
                raise PluginError(conflict.message)
            raise PluginError(self.unknown_message(kind, name))
        return components[name]

    def unusable_reason(self, kind: str, name: str) -> str | None:
        """Why a registered component cannot serve in an experiment, or None: a feature learner
        needs ``load=`` on its spec (features are saved after exploration and loaded by every
        task run)."""
        spec = self.get(kind, name).spec
        if kind == "feature_learner" and spec.load is None:
            return (
                f"feature learner {name!r} cannot be used in an experiment: its ComponentSpec "
                "has no load= (experiments save the features after exploration and load them "
                "for every task run); the plugin must pass load=<its load function>"
            )
        return None

    def unknown_message(self, kind: str, name: str) -> str:
        """Why ``name`` is not a usable ``kind``: the known names, a conflict, the plugins that
        failed to load, and which left-out plugin provides it when ``plugins:`` restricts."""
        conflict = self._conflicts.get((kind, name))
        if conflict is not None:
            return conflict.message
        known = ", ".join(self.components(kind)) or "none"
        guess = did_you_mean(name, self.components(kind))
        message = f"unknown {kind} type {name!r}; {guess}known: {known}"
        if self.selected is not None:
            message += self._selection_hint(kind, name)
        if self.failures:
            message += "; plugins that failed to load: " + "; ".join(self.failures.values())
        return message

    def _selection_hint(self, kind: str, name: str) -> str:
        where = f"{self.selected_by}: " if self.selected_by else ""
        listed = ", ".join(self.selected or []) or "nothing"
        hint = (
            f" ({where}plugins: [{listed}] loads only the listed plugins, and the built-in "
            "ones (laser_maze, gng, sarsa_lambda, local_runner, ...) must be listed too"
        )
        provider = _installed_provider(kind, name)
        if provider is not None:
            hint += (
                f"; {kind} {name!r} comes from the plugin {provider!r}: add it, "
                f"plugins: [{', '.join([*(self.selected or []), provider])}]"
            )
        return hint + "; or remove plugins: to load every installed plugin)"

    def missing_plugins(self, needs: Sequence[tuple[str, str, str]]) -> str | None:
        """With ``plugins:``, the plugins left out of the list that the config needs, all at
        once: ``needs`` is (kind, name, where) for every component the config names. None
        when the list has them all (or names that no installed plugin provides, which the
        unknown-type message reports)."""
        if self.selected is None:
            return None
        wanted: dict[str, list[str]] = {}
        for kind, name, where in needs:
            if name in self.components(kind):
                continue
            provider = _installed_provider(kind, name)
            if provider is not None and provider not in self.selected:
                wanted.setdefault(provider, []).append(f"{kind} {name!r} ({where})")
        if not wanted:
            return None
        listed = ", ".join(self.selected) or "nothing"
        needed = "; ".join(f"{plugin}: {', '.join(uses)}" for plugin, uses in wanted.items())
        return (
            f"plugins: [{listed}] leaves out {len(wanted)} plugin(s) this config needs: "
            f"{needed}; list them all, plugins: [{', '.join([*self.selected, *wanted])}] (or "
            "remove plugins: to load every installed plugin)"
        )

    def build(self, kind: str, config: ComponentConfig, context: BuildContext | None = None) -> Any:
        """Construct the component named by ``config.type``."""
        name = getattr(config, "type", None)
        if not isinstance(name, str):
            raise PluginError(f"{kind} config has no 'type'")
        component = self.get(kind, name)
        try:
            return component.spec.factory(config, context or BuildContext())
        except SystemExit as exc:
            raise PluginError(
                f"{component.provider}: the {kind} factory of {name!r} called sys.exit"
                f"({exc.code!r}) instead of raising an error"
            ) from None

    def benchmarks(self) -> dict[str, RegisteredBenchmark]:
        if self._benchmarks is None:
            table: dict[str, RegisteredBenchmark] = {}
            for provider, spec in self._collect("sopta_benchmarks"):
                if not isinstance(spec, BenchmarkSpec):
                    raise PluginError(
                        f"{provider}: sopta_benchmarks must return BenchmarkSpec records"
                    )
                if spec.name in table:
                    raise PluginError(
                        f"benchmark {spec.name!r} is provided twice: by "
                        f"{table[spec.name].provider} and by {provider}"
                    )
                table[spec.name] = RegisteredBenchmark(spec, provider)
            self._benchmarks = table
        return self._benchmarks

    def describe(self) -> list[dict[str, str | None]]:
        """One record per component: kind, name, provider, version, plugin, description and
        conflict (None, or why the name is unusable: every provider of it is listed)."""
        self._components_by_kind()
        rows: list[dict[str, str | None]] = []
        for kind in self.kinds():
            found = list(self.components(kind).values())
            for clash in self._conflicts.values():
                if clash.kind == kind:
                    found.extend(clash.components)
            for component in found:
                conflict = self._conflicts.get((kind, component.name))
                rows.append(
                    {
                        "kind": kind,
                        "name": component.name,
                        "provider": component.provider.distribution,
                        "version": component.provider.version,
                        "plugin": component.provider.plugin,
                        "description": component.spec.description,
                        "conflict": conflict.message if conflict else None,
                    }
                )
        for name, bench in self.benchmarks().items():
            rows.append(
                {
                    "kind": "benchmark",
                    "name": name,
                    "provider": bench.provider.distribution,
                    "version": bench.provider.version,
                    "plugin": bench.provider.plugin,
                    "description": bench.spec.description,
                    "conflict": None,
                }
            )
        return rows


def _check_hook_names(plugin: object, provider: Provider) -> None:
    """Refuse what pluggy would silently ignore: a ``sopta_*`` function that is not one of the
    hooks but is marked ``@sopta.hookimpl`` or is a near miss of a hook name (a typo such as
    ``sopta_feature_learner``), and a hook function without ``@sopta.hookimpl``."""
    hooks = _hookspecs.HOOK_NAMES
    for attribute in dir(plugin):
        if not attribute.startswith("sopta_"):
            continue
        value = getattr(plugin, attribute, None)
        if not callable(value) or isinstance(value, type):
            continue
        marked = hasattr(value, f"{_hookspecs.PROJECT}_impl")
        if attribute in hooks:
            if not marked:
                raise PluginError(
                    f"{provider}: {attribute} is not decorated with @sopta.hookimpl, so sopta "
                    "would never call it"
                )
            continue
        guess = difflib.get_close_matches(attribute, hooks, n=1, cutoff=0.8)
        if marked or guess:
            suggestion = f"did you mean {guess[0]}? " if guess else ""
            raise PluginError(
                f"{provider}: {attribute} is not a sopta hook, so sopta would never call it; "
                f"{suggestion}the hooks are {', '.join(hooks)}"
            )


def did_you_mean(name: str, choices: Iterable[str]) -> str:
    """``"did you mean 'units'? "`` for the nearest of ``choices`` to a misspelt ``name`` (an
    empty string when none is near)."""
    guess = difflib.get_close_matches(str(name), list(choices), n=1, cutoff=0.6)
    return f"did you mean {guess[0]!r}? " if guess else ""


def _installed_provider(kind: str, name: str) -> str | None:
    """The installed plugin (entry-point name) that provides ``kind`` ``name``, if any."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            components = Registry.load(autoload=True).components(kind)
    except PluginError:
        return None
    component = components.get(name)
    return component.provider.plugin if component is not None else None


def _validate_spec(kind: str, spec: object, provider: Provider) -> None:
    if not isinstance(spec, ComponentSpec):
        raise PluginError(
            f"{provider}: {kind} hooks must return ComponentSpec records, got {spec!r}"
        )
    if not _NAME_RE.match(spec.name):
        raise PluginError(f"{provider}: {kind} name {spec.name!r} must match [a-z][a-z0-9_]*")
    if not callable(spec.factory):
        raise PluginError(f"{provider}: {kind} {spec.name!r} has a factory that is not callable")
    for law_field in ("default_order", "short_name"):
        if getattr(spec, law_field) is not None and kind != "control_law":
            raise PluginError(
                f"{provider}: {kind} {spec.name!r} sets {law_field}, a control-law field"
            )
    order = spec.default_order
    if order is not None and (type(order) is not int or order < 0):
        raise PluginError(
            f"{provider}: control_law {spec.name!r} default_order must be an int >= 0, got "
            f"{order!r}"
        )
    if spec.short_name is not None and not (
        isinstance(spec.short_name, str) and _NAME_RE.match(spec.short_name)
    ):
        raise PluginError(
            f"{provider}: control_law {spec.name!r} short_name must match [a-z][a-z0-9_]*, got "
            f"{spec.short_name!r}"
        )
    model = spec.config_model
    if not (isinstance(model, type) and issubclass(model, ComponentConfig)):
        raise PluginError(
            f"{provider}: {kind} {spec.name!r} config_model must subclass sopta.ComponentConfig"
        )
    field = model.model_fields.get("type")
    if field is None or typing.get_args(field.annotation) != (spec.name,):
        raise PluginError(
            f"{provider}: {kind} {spec.name!r} config_model needs a field "
            f"type: Literal[{spec.name!r}] = {spec.name!r}"
        )


def _distribution_of(plugin: object) -> str:
    module = getattr(plugin, "__name__", type(plugin).__module__)
    top = str(module).split(".")[0]
    for dist_name in metadata.packages_distributions().get(top, []):
        return dist_name
    return top


_default: Registry | None = None


def get_registry(
    plugins: Sequence[str] | None = None, *, selected_by: str | None = None
) -> Registry:
    """The registry for this process (cached when ``plugins`` is None); ``selected_by`` says
    where ``plugins`` was written (see :meth:`Registry.load`)."""
    global _default
    if plugins is not None:
        return Registry.load(plugins, selected_by=selected_by)
    if _default is None:
        _default = Registry.load()
    return _default
