"""sopta._analysis.figures: PNGs are written, have a sensible size, and bad input is refused
clearly."""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import sopta
from sopta._analysis.figures import plot_learning_curves, plot_prototypes

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_size(path: Path) -> tuple[int, int]:
    """Width and height from the IHDR chunk, after checking the signature."""
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, f"{path} is not a PNG"
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    assert data.rstrip(b"\x00").endswith(b"IEND\xaeB`\x82"), "truncated PNG"
    return width, height


def curves(rng: np.random.Generator, runs: int = 5, episodes: int = 60) -> dict[str, np.ndarray]:
    episode = np.arange(episodes)
    return {
        "primitive": 100 * (1 - np.exp(-episode / 40)) + rng.normal(0, 20, (runs, episodes)),
        "options": 400 * (1 - np.exp(-episode / 10)) + rng.normal(0, 20, (runs, episodes)),
    }


def scan_prototypes(units: int, readings: int = 90) -> tuple[np.ndarray, np.ndarray]:
    """Scans of a wall at distance d and angle phi: r = d / cos(a - phi), capped at 8 m."""
    angles = np.linspace(-np.pi / 2, np.pi / 2, readings)
    d = np.linspace(0.5, 4.0, units)[:, None]
    phi = np.linspace(-1.2, 1.2, units)[:, None]
    ranges = np.minimum(8.0, d / np.maximum(np.cos(angles[None, :] - phi), 1e-3))
    return ranges, angles


def test_learning_curves_png(tmp_path: Path) -> None:
    path = plot_learning_curves(
        curves(np.random.default_rng(0)), tmp_path / "figures" / "fig4.png", title="T-maze"
    )
    assert path == tmp_path / "figures" / "fig4.png"
    width, height = png_size(path)
    assert 1000 <= width <= 2000 and 400 <= height <= 1000  # two panels side by side
    assert not list(path.parent.glob(".*.tmp")), "temporary file left behind"


def test_learning_curves_smoothing_and_a_single_run(tmp_path: Path) -> None:
    data = curves(np.random.default_rng(1), runs=1, episodes=30)
    path = plot_learning_curves(data, tmp_path / "smooth.png", smooth=5, reps=50)
    png_size(path)


def test_learning_curves_are_reproducible(tmp_path: Path) -> None:
    data = curves(np.random.default_rng(2))
    a = plot_learning_curves(data, tmp_path / "a.png", reps=100, seed=1).read_bytes()
    b = plot_learning_curves(data, tmp_path / "b.png", reps=100, seed=1).read_bytes()
    assert a == b


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({}, "no conditions"),
        ({"a": np.zeros(10)}, r"'a' must be a \(runs, episodes\) array"),
        ({"a": np.zeros((0, 10))}, "'a' is empty"),
        ({"a": np.zeros((3, 0))}, "'a' is empty"),
        ({"a": np.zeros((3, 10)), "b": np.zeros((3, 8))}, "different numbers of episodes"),
        ({"a": np.full((2, 4), np.nan)}, "NaN"),
        ({"": np.zeros((2, 4))}, "non-empty strings"),
    ],
)
def test_learning_curves_refuse_bad_input(tmp_path: Path, data: dict, message: str) -> None:
    with pytest.raises(sopta.SoptaError, match=message):
        plot_learning_curves(data, tmp_path / "bad.png")
    assert not (tmp_path / "bad.png").exists()


def test_learning_curves_refuse_a_bad_window(tmp_path: Path) -> None:
    with pytest.raises(sopta.SoptaError, match="smooth"):
        plot_learning_curves(curves(np.random.default_rng(0)), tmp_path / "x.png", smooth=0)


def test_prototypes_png(tmp_path: Path) -> None:
    prototypes, angles = scan_prototypes(40)
    path = plot_prototypes(prototypes, angles, 8.0, tmp_path / "fig3.png", title="40 units")
    width, height = png_size(path)
    # 40 half-disc panels: a grid about as wide as tall, wider than it is high per panel
    assert 600 <= width <= 2000 and 400 <= height <= 2000
    assert 0.5 <= height / width <= 2.0


def test_prototypes_grid_follows_columns(tmp_path: Path) -> None:
    prototypes, angles = scan_prototypes(6)
    wide = png_size(plot_prototypes(prototypes, angles, 8.0, tmp_path / "w.png", columns=6))
    tall = png_size(plot_prototypes(prototypes, angles, 8.0, tmp_path / "t.png", columns=1))
    assert wide[0] > wide[1] and tall[1] > tall[0]
    single = png_size(plot_prototypes(prototypes[:1], angles, 8.0, tmp_path / "one.png"))
    assert min(single) > 50


@pytest.mark.parametrize(
    ("prototypes", "angles", "max_range", "message"),
    [
        (np.zeros((0, 5)), np.zeros(5), 8.0, "non-empty"),
        (np.zeros(5), np.zeros(5), 8.0, "non-empty"),
        (np.ones((3, 5)), np.zeros(4), 8.0, r"angles must have shape \(5,\)"),
        (np.full((3, 5), np.inf), np.zeros(5), 8.0, "finite"),
        (np.ones((3, 5)), np.zeros(5), 0.0, "max_range"),
    ],
)
def test_prototypes_refuse_bad_input(
    tmp_path: Path, prototypes: np.ndarray, angles: np.ndarray, max_range: float, message: str
) -> None:
    with pytest.raises(sopta.SoptaError, match=message):
        plot_prototypes(prototypes, angles, max_range, tmp_path / "bad.png")
    assert not (tmp_path / "bad.png").exists()


def test_figures_leave_pyplot_alone(tmp_path: Path) -> None:
    """Drawing goes through Figure + FigureCanvasAgg: pyplot is never imported, so no global
    backend or figure state changes for the user's own plots."""
    code = (
        "import sys\n"
        "import numpy as np\n"
        "from sopta._analysis.figures import plot_learning_curves, plot_prototypes\n"
        f"plot_prototypes(np.ones((2, 3)), np.zeros(3), 8.0, {str(tmp_path / 'a.png')!r})\n"
        f"plot_learning_curves({{'a': np.ones((2, 3))}}, {str(tmp_path / 'b.png')!r}, reps=10)\n"
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot was imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
    png_size(tmp_path / "a.png")
    png_size(tmp_path / "b.png")
