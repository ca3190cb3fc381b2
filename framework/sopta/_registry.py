"""The component registry: pluggy hooks, loaded from the ``sopta.plugins`` entry points.

Built-in plugins and third-party plugins take the same path: an entry point in the group
``sopta.plugins`` names a module with ``@sopta.hookimpl`` functions. Names are validated, a
duplicate name is refused naming both providers, and a plugin that fails to import is reported
as a warning while the rest keep working.
"""

from __future__ import annotations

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

from . import _hookspecs
from ._errors import PluginError
from ._interfaces import BuildContext
from ._records import BenchmarkSpec, ComponentConfig, ComponentSpec

__all__ = ["ENTRY_POINT_GROUP", "RegisteredComponent", "Registry", "get_registry"]

ENTRY_POINT_GROUP = "sopta.plugins"
AUTOLOAD_ENV = "SOPTA_DISABLE_PLUGIN_AUTOLOAD"
_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")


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
        self._components: dict[str, dict[str, RegisteredComponent]] | None = None
        self._benchmarks: dict[str, RegisteredBenchmark] | None = None

    # -- loading ---------------------------------------------------------------------------
    @classmethod
    def load(
        cls, plugins: Sequence[str] | None = None, *, autoload: bool | None = None
    ) -> Registry:
        """Load plugins from entry points.

        Args:
            plugins: entry-point names (or importable module paths) to load. When given, only
                these are loaded; a name that cannot be found or imported is an error.
            autoload: load every installed entry point; defaults to True unless the environment
                sets ``SOPTA_DISABLE_PLUGIN_AUTOLOAD=1``. Ignored when ``plugins`` is given.
        """
        registry = cls()
        registry._register_core()
        entry_points = {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}
        if plugins is not None:
            for name in plugins:
                if name in entry_points:
                    registry._load_entry_point(entry_points[name], strict=True)
                else:
                    try:
                        module = importlib.import_module(name)
                    except Exception as exc:
                        known = ", ".join(sorted(entry_points)) or "none"
                        raise PluginError(
                            f"plugin {name!r} is neither an installed sopta plugin "
                            f"(known: {known}) nor an importable module: "
                            f"{type(exc).__name__}: {exc}"
                        ) from None
                    registry.register(module, name=name)
            return registry
        if autoload is None:
            autoload = os.environ.get(AUTOLOAD_ENV, "") not in ("1", "true", "yes")
        if autoload:
            for ep in entry_points.values():
                registry._load_entry_point(ep, strict=False)
        return registry

    def _register_core(self) -> None:
        from . import _builtin_benchmarks

        self.register(
            _builtin_benchmarks,
            name="sopta",
            provider=Provider("sopta", "sopta", _version()),
        )

    def _load_entry_point(self, ep: metadata.EntryPoint, *, strict: bool) -> None:
        dist = ep.dist
        provider = Provider(
            ep.name,
            dist.metadata["Name"] if dist is not None else "?",
            dist.version if dist is not None else "?",
        )
        try:
            module = ep.load()
        except Exception as exc:
            message = f"{provider} failed to import: {type(exc).__name__}: {exc}"
            if strict:
                raise PluginError(message) from None
            self.failures[ep.name] = message
            warnings.warn(f"sopta: {message}", RuntimeWarning, stacklevel=2)
            return
        self.register(module, name=ep.name, provider=provider)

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
            except Exception as exc:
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
            for kind, hook_name in _hookspecs.KIND_HOOKS.items():
                table[kind] = {}
                for provider, spec in self._collect(hook_name):
                    _validate_spec(kind, spec, provider)
                    if spec.name in table[kind]:
                        other = table[kind][spec.name].provider
                        raise PluginError(
                            f"{kind} {spec.name!r} is provided twice: by {other} and by {provider}"
                        )
                    table[kind][spec.name] = RegisteredComponent(kind, spec, provider)
            self._components = table
        return self._components

    def kinds(self) -> list[str]:
        return list(_hookspecs.KIND_HOOKS)

    def components(self, kind: str) -> dict[str, RegisteredComponent]:
        """Every component of ``kind`` by name (registration order)."""
        table = self._components_by_kind()
        if kind not in table:
            raise PluginError(f"unknown component kind {kind!r}; kinds: {', '.join(table)}")
        return table[kind]

    def get(self, kind: str, name: str) -> RegisteredComponent:
        components = self.components(kind)
        if name not in components:
            raise PluginError(self.unknown_message(kind, name))
        return components[name]

    def unknown_message(self, kind: str, name: str) -> str:
        known = ", ".join(self.components(kind)) or "none"
        message = f"unknown {kind} type {name!r}; known: {known}"
        if self.failures:
            message += "; plugins that failed to load: " + "; ".join(self.failures.values())
        return message

    def build(self, kind: str, config: ComponentConfig, context: BuildContext | None = None) -> Any:
        """Construct the component named by ``config.type``."""
        name = getattr(config, "type", None)
        if not isinstance(name, str):
            raise PluginError(f"{kind} config has no 'type'")
        component = self.get(kind, name)
        return component.spec.factory(config, context or BuildContext())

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

    def describe(self) -> list[dict[str, str]]:
        """One record per component: kind, name, provider, version, plugin, description."""
        rows = []
        for kind in self.kinds():
            for component in self.components(kind).values():
                rows.append(
                    {
                        "kind": kind,
                        "name": component.name,
                        "provider": component.provider.distribution,
                        "version": component.provider.version,
                        "plugin": component.provider.plugin,
                        "description": component.spec.description,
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
                }
            )
        return rows


def _validate_spec(kind: str, spec: object, provider: Provider) -> None:
    if not isinstance(spec, ComponentSpec):
        raise PluginError(
            f"{provider}: {kind} hooks must return ComponentSpec records, got {spec!r}"
        )
    if not _NAME_RE.match(spec.name):
        raise PluginError(f"{provider}: {kind} name {spec.name!r} must match [a-z][a-z0-9_]*")
    if not callable(spec.factory):
        raise PluginError(f"{provider}: {kind} {spec.name!r} has a factory that is not callable")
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


def _version() -> str:
    from ._version import __version__

    return __version__


_default: Registry | None = None


def get_registry(plugins: Sequence[str] | None = None) -> Registry:
    """The registry for this process (cached when ``plugins`` is None)."""
    global _default
    if plugins is not None:
        return Registry.load(plugins)
    if _default is None:
        _default = Registry.load()
    return _default
