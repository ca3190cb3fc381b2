"""The ``features`` benchmark runs and returns sane records (timings are never asserted)."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

import sopta
import sopta.bench
from sopta_plugins.feature_bench import collect_tmaze_scans, measure_feature_learners


def has_tmaze() -> bool:
    return "laser_maze" in sopta.get_registry().components("world")


def check_records(
    records: list[sopta.bench.BenchRecord], dim: int
) -> dict[str, sopta.bench.BenchRecord]:
    by_name = {r.name: r for r in records}
    assert len(by_name) == len(records) == 7
    for record in records:
        assert math.isfinite(record.value) and record.value >= 0, record
        if record.baseline_value is not None and record.baseline_value > 0:
            assert record.ratio == pytest.approx(record.value / record.baseline_value)
    speeds = [r for r in records if r.unit in ("samples/s", "lookups/s")]
    assert len(speeds) == 4 and all(r.value > 0 for r in speeds)
    # every speed has a baseline measured in the same run (MiniSom's winner only if installed)
    assert all(r.baseline for r in speeds if _has_minisom() or "som winner" not in r.name)
    assert f"gng partial_fit (100 units, {dim}-d)" in by_name
    assert f"som partial_fit (10x10, {dim}-d)" in by_name
    assert "gng winner(x) (100 units)" in by_name and "som winner(x) (100 units)" in by_name
    return by_name


def test_measures_every_record_on_given_scans() -> None:
    rng = np.random.default_rng(0)
    centres = rng.uniform(0.0, 8.0, (12, 24))
    scans = centres[rng.integers(0, 12, 1500)] + rng.normal(0.0, 0.1, (1500, 24))
    by_name = check_records(measure_feature_learners(scans, quick=True), 24)
    som_speed = by_name["som partial_fit (10x10, 24-d)"]
    if _has_minisom():
        assert som_speed.baseline == "minisom 2.3.6 train"
        # same start, same schedule, same data: MiniSom's map is ours up to rounding
        quality = by_name["som quantization error"]
        assert quality.ratio == pytest.approx(1.0, abs=1e-6)
    else:
        assert som_speed.baseline is not None and "numpy reference" in som_speed.baseline


def _has_minisom() -> bool:
    try:
        import minisom  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.mark.skipif(not has_tmaze(), reason="the laser_maze world plugin is not available yet")
def test_the_registered_benchmark_runs_quickly_on_tmaze_scans() -> None:
    bench = sopta.get_registry().benchmarks()["features"]
    check_records(bench.spec.run(True), 180)


@pytest.mark.skipif(not has_tmaze(), reason="the laser_maze world plugin is not available yet")
def test_scans_come_from_a_covering_walk_in_the_tmaze() -> None:
    scans = collect_tmaze_scans(1200, seed=1)
    assert scans.shape == (1200, 180)
    assert np.all(scans >= 0.0) and np.all(scans <= 8.0)
    np.testing.assert_array_equal(scans, collect_tmaze_scans(1200, seed=1))


def test_without_minisom_the_som_baseline_is_its_numpy_reference(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(sys.modules, "minisom", None)  # makes `import minisom` fail
    assert not _has_minisom()
    rng = np.random.default_rng(1)
    scans = rng.uniform(0.0, 8.0, (600, 16))
    by_name = check_records(measure_feature_learners(scans, quick=True), 16)
    assert "numpy reference" in str(by_name["som partial_fit (10x10, 16-d)"].baseline)
    assert by_name["som winner(x) (100 units)"].baseline is None
    assert by_name["som quantization error"].baseline is None


def test_no_built_in_plugin_imports_the_test_kit() -> None:
    """sopta.testing (fakes and conformance checks) is for tests: a plugin that runs in
    experiments and benchmarks does not depend on it."""
    import ast
    from pathlib import Path

    plugins = Path(__file__).resolve().parents[1] / "plugins" / "sopta_plugins"
    found = []
    for path in sorted(plugins.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = (
                [alias.name for alias in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            if any(name == "sopta.testing" or name.startswith("sopta.testing.") for name in names):
                found.append(f"{path.relative_to(plugins)}:{node.lineno}")
    assert not found, found
