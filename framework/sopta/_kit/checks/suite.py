"""The kit inside pytest: one component's checks as a :class:`Suite`, each check a test of its own.

scikit-learn's ``parametrize_with_checks`` turns every check of every estimator into one pytest
test; :func:`parametrize_with_checks` does the same for sopta's components. A :class:`Suite` is
what a ``check_*`` function runs (the component's name, its interface, its named checks, the
known failures); :meth:`Suite.run` runs them all and reports every violation at once (the
``check_*`` functions), :meth:`Suite.cases` gives one :class:`Check` per check (the decorator).
pytest is imported only when the decorator or a :class:`Check` runs, so the kit works without
it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from ..._base.errors import SoptaError
from ._core import CheckResult, ConformanceError, Skip, run_checks

__all__ = ["Check", "Suite", "parametrize_with_checks"]

NamedCheck = tuple[str, Callable[[], None]]


@dataclass(frozen=True)
class Check:
    """One check of one component, as one pytest test runs it: calling it runs the check;
    a broken contract raises :class:`ConformanceError` with that check's message alone, a
    contract that does not apply skips the test, and a component that crashes fails it with
    its own traceback.

    Attributes:
        component: what is checked (its registered name, or the factory's).
        interface: the sopta interface whose contract it is (``World``, ...).
        name: the check's name, e.g. ``check_world_peek_changes_nothing``.
        expected_failure: why it is known to fail (``expected_failures``), or None.
    """

    component: str
    interface: str
    name: str
    run_check: Callable[[], None] = field(repr=False)
    expected_failure: str | None = None
    cleanup: Callable[[], None] | None = field(default=None, repr=False)

    @property
    def id(self) -> str:
        """The pytest id: ``component-check_name``."""
        return f"{self.component}-{self.name}"

    def __call__(self) -> None:
        try:
            self.run_check()
        except Skip as skip:
            import pytest

            pytest.skip(f"{self.id}: {skip}")
        except AssertionError as exc:
            result = CheckResult(self.name, self.component, "failed", str(exc) or "assert")
            raise ConformanceError(self.component, self.interface, [result]) from None
        finally:
            if self.cleanup is not None:
                self.cleanup()


@dataclass(frozen=True)
class Suite:
    """Every check of one component against one interface's contract.

    Build one with :func:`sopta.testing.conformance_checks`; the ``check_*`` functions build
    and run one.
    """

    component: str
    interface: str
    checks: tuple[NamedCheck, ...]
    expected_failures: Mapping[str, str] = field(default_factory=dict)
    #: runs after the suite (and after each check as a test): closes what the checks share
    cleanup: Callable[[], None] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        names = {name for name, _ in self.checks}
        unknown = sorted(set(self.expected_failures) - names)
        if unknown:
            raise ValueError(
                f"expected_failures names no check of sopta.{self.interface}: {unknown}"
            )

    def run(self, on_fail: Literal["raise", "return"] = "raise") -> list[CheckResult]:
        """Run every check whatever the others did (see :func:`run_checks`)."""
        try:
            return run_checks(
                self.component,
                self.interface,
                self.checks,
                expected_failures=self.expected_failures,
                on_fail=on_fail,
            )
        finally:
            if self.cleanup is not None:
                self.cleanup()

    def cases(self) -> list[Check]:
        """One :class:`Check` per check, in order."""
        return [
            Check(
                self.component,
                self.interface,
                name,
                check,
                self.expected_failures.get(name),
                self.cleanup,
            )
            for name, check in self.checks
        ]


def parametrize_with_checks(
    suites: Iterable[Suite], *, argname: str = "check"
) -> Callable[[Callable[..., Any]], Any]:
    """A pytest decorator: one test per check of every suite, with the id
    ``component-check_name``; a check named in ``expected_failures`` is a strict ``xfail``
    (the test fails once the check passes). The decorated test receives the :class:`Check`
    as ``argname`` and calls it::

        @parametrize_with_checks([conformance_checks("world", spec)])
        def test_conforms(check):
            check()
    """
    try:
        import pytest
    except ImportError:  # pragma: no cover - exercised in a subprocess without pytest
        raise SoptaError(
            "sopta.testing.parametrize_with_checks needs pytest (pip install pytest); the "
            "check_* functions work without it"
        ) from None
    suites = list(suites)
    bad = [s for s in suites if not isinstance(s, Suite)]
    if bad:
        raise TypeError(
            "parametrize_with_checks takes suites from sopta.testing.conformance_checks(kind, "
            f"component, ...); got {bad[0]!r}"
        )
    params = []
    for suite in suites:
        for case in suite.cases():
            marks = []
            if case.expected_failure is not None:
                marks.append(pytest.mark.xfail(reason=case.expected_failure, strict=True))
            params.append(pytest.param(case, id=case.id, marks=marks))
    if not params:
        raise ValueError("parametrize_with_checks got no checks (an empty list of suites)")
    return pytest.mark.parametrize(argname, params)
