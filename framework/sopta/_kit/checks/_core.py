"""Running checks: fresh components, one result per check, every violation reported.

A check is a function of no arguments that raises ``AssertionError`` for a broken contract
(the message says which call broke what and what it gave), :class:`Skip` when the contract does
not apply to the component, and anything else when the component itself crashed (reported as
a violation too, with the exception). :func:`run_checks` runs every check whatever the others
did, so one report lists every violation.
"""

from __future__ import annotations

import traceback
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ..._base.errors import SoptaError
from ..._config.records import ComponentConfig, ComponentSpec
from ..._runtime.interfaces import BuildContext

__all__ = [
    "CheckResult",
    "bad_state_files",
    "ConformanceError",
    "ContractWarning",
    "Maker",
    "Skip",
    "expect",
    "expect_built",
    "expect_soptaerror",
    "maker_for",
    "run_checks",
]

Status = Literal["passed", "failed", "skipped", "xfail"]
#: builds a fresh component from a build context
Maker = Callable[[BuildContext], Any]


class Skip(Exception):
    """Raised by a check whose contract does not apply (e.g. a world that cannot render)."""


class ContractWarning(UserWarning):
    """Doubtful behaviour that no contract forbids (warned, not failed)."""


@dataclass(frozen=True, slots=True)
class CheckResult:
    """The outcome of one check on one component.

    Attributes:
        check: the check's name, e.g. ``check_world_peek_changes_nothing``.
        component: what was checked (its name, or the factory's).
        status: ``passed``, ``failed``, ``skipped`` (does not apply) or ``xfail`` (failed as
            ``expected_failures`` said it would).
        message: why it failed, was skipped or was expected to fail.
    """

    check: str
    component: str
    status: Status
    message: str = ""


class ConformanceError(AssertionError):
    """A component broke one or more contracts; the message lists every violation."""

    def __init__(self, component: str, interface: str, failures: list[CheckResult]) -> None:
        self.component = component
        self.failures = failures
        lines = [
            f"{component} breaks {len(failures)} contract(s) of sopta.{interface}:",
            *(f"- {f.check}: {f.message}" for f in failures),
        ]
        super().__init__("\n".join(lines))


def expect(condition: object, message: str) -> None:
    """Fail the current check with ``message`` unless ``condition`` holds."""
    if not condition:
        raise AssertionError(message)


def expect_built(component: object, interface: type) -> None:
    """Fail unless the factory built an instance of ``interface``."""
    expect(
        isinstance(component, interface),
        f"the factory built a {type(component).__name__}, not a sopta.{interface.__name__}",
    )


def expect_soptaerror(call: Callable[[], object], what: str) -> str | None:
    """``None`` when ``call()`` raises SoptaError; else the violation, as text."""
    try:
        call()
    except SoptaError:
        return None
    except Exception as exc:
        return f"{what} raised {type(exc).__name__}: {exc} (expected sopta.SoptaError)"
    return f"{what} was accepted (expected sopta.SoptaError)"


def bad_state_files(root: Path, good: Path, *, foreign_kind: str) -> list[tuple[str, Path]]:
    """Files a ``load`` must refuse, made in ``root`` from a good state file ``good``: half of
    it, bytes that are no state file, a valid state of ``foreign_kind``, and a missing file."""
    from ..._base.state_io import save_state

    truncated = root / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[: max(1, good.stat().st_size // 2)])
    garbage = root / "garbage.npz"
    garbage.write_bytes(b"not a sopta state file" * 10)
    foreign = root / "foreign.npz"
    save_state(foreign, kind=foreign_kind, name="fake", arrays={"values": np.zeros((2, 2))})
    return [
        ("a truncated file", truncated),
        ("a file that is not a sopta state", garbage),
        (f"a {foreign_kind}'s state", foreign),
        ("a missing file", root / "missing.npz"),
    ]


def maker_for(
    kind: str, component: Any, config: ComponentConfig | Mapping[str, Any] | None
) -> tuple[Maker, str, ComponentSpec | None]:
    """A fresh-instance factory for what a plugin registers.

    ``component`` is a :class:`sopta.ComponentSpec` (built with ``config``, default: the
    config model's defaults), a registered name of ``kind`` (looked up in
    ``sopta.get_registry()``), a registered component, or a plain
    ``callable(context) -> component`` (test doubles).
    """
    spec: ComponentSpec | None = None
    if isinstance(component, str):
        from ..._config.registry import get_registry

        spec = get_registry().get(kind, component).spec
    elif isinstance(component, ComponentSpec):
        spec = component
    elif isinstance(getattr(component, "spec", None), ComponentSpec):
        spec = component.spec
    if spec is None:
        if not callable(component):
            raise TypeError(
                f"expected a ComponentSpec, a registered {kind} name or a callable(context), "
                f"got {component!r}"
            )
        name = getattr(component, "__qualname__", None) or repr(component)
        return component, name, None
    if config is None:
        section = spec.config_model()
    elif isinstance(config, ComponentConfig):
        section = config
    else:
        section = spec.config_model.model_validate({"type": spec.name, **dict(config)})
    chosen = spec

    def make(context: BuildContext) -> Any:
        return chosen.factory(section, context)

    return make, spec.name, spec


def run_checks(
    component: str,
    interface: str,
    checks: Iterable[tuple[str, Callable[[], None]]],
    *,
    expected_failures: Mapping[str, str] | None,
    on_fail: Literal["raise", "return"],
) -> list[CheckResult]:
    """Run every check, whatever the others did; raise :class:`ConformanceError` listing every
    violation when ``on_fail="raise"``, else return the results.

    ``expected_failures`` maps check names to the reason they are known to fail: such a check
    is ``xfail`` when it fails and a violation ("now passes") when it passes.
    """
    expected = dict(expected_failures or {})
    results: list[CheckResult] = []
    names = set()
    for name, check in checks:
        names.add(name)
        status: Status
        try:
            check()
        except Skip as skip:
            status, message = "skipped", str(skip)
        except AssertionError as exc:
            status, message = "failed", str(exc) or "assertion failed"
        except Exception as exc:
            where = traceback.extract_tb(exc.__traceback__)[-1]
            status = "failed"
            message = (
                f"raised {type(exc).__name__}: {exc} (at {Path(where.filename).name}:"
                f"{where.lineno})"
            )
        else:
            status, message = "passed", ""
        if name in expected:
            if status == "failed":
                status, message = "xfail", f"{expected[name]} ({message})"
            elif status == "passed":
                status = "failed"
                message = f"passes now, though expected_failures says: {expected[name]}"
        results.append(CheckResult(name, component, status, message))
    unknown = sorted(set(expected) - names)
    if unknown:
        raise ValueError(f"expected_failures names no check of sopta.{interface}: {unknown}")
    failures = [r for r in results if r.status == "failed"]
    if failures and on_fail == "raise":
        raise ConformanceError(component, interface, failures)
    return results
