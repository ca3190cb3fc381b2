"""Safe state files: ``load_state`` and ``state_component`` refuse the same files with the same
errors, and ``arrays_like`` checks a loaded file's arrays against the ones a component expects."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

import sopta
from sopta._base.state_io import state_component


def _saved(tmp_path: Path) -> Path:
    path = tmp_path / "state.npz"
    sopta.save_state(path, kind="causal_map", name="demo", arrays={"q": np.zeros((2, 3))})
    return path


def _unsupported_compression(path: Path) -> None:
    """Mark every member as compressed with a method zipfile cannot read (99): reading the
    metadata raises NotImplementedError inside zipfile."""
    data = bytearray(path.read_bytes())
    for signature, offset in ((b"PK\x03\x04", 8), (b"PK\x01\x02", 10)):
        start = 0
        while (found := data.find(signature, start)) >= 0:
            data[found + offset : found + offset + 2] = struct.pack("<H", 99)
            start = found + 4
    path.write_bytes(bytes(data))


@pytest.mark.parametrize(
    "spoil",
    [
        _unsupported_compression,
        lambda p: p.write_bytes(b"not a zip"),
        lambda p: p.write_bytes(p.read_bytes()[:40]),
    ],
    ids=["unsupported-compression", "not-a-zip", "truncated"],
)
def test_load_state_and_state_component_refuse_a_file_alike(tmp_path: Path, spoil) -> None:  # type: ignore[no-untyped-def]
    path = _saved(tmp_path)
    spoil(path)
    with pytest.raises(sopta.SoptaError) as loading:
        sopta.load_state(path, kind="causal_map")
    with pytest.raises(sopta.SoptaError) as naming:
        state_component(path, kind="causal_map")
    assert str(loading.value) == str(naming.value)
    assert str(path) in str(naming.value)


def test_both_refuse_another_kind_alike(tmp_path: Path) -> None:
    path = _saved(tmp_path)
    with pytest.raises(sopta.SoptaError, match="holds a causal_map state, expected a learner"):
        sopta.load_state(path, kind="learner")
    with pytest.raises(sopta.SoptaError, match="holds a causal_map state, expected a learner"):
        state_component(path, kind="learner")
    assert state_component(path, kind="causal_map") == "demo"


def test_arrays_like_hands_back_copies_of_arrays_shaped_like_these(tmp_path: Path) -> None:
    path = _saved(tmp_path)
    arrays, _ = sopta.load_state(path, kind="causal_map", name="demo")
    checked = sopta.arrays_like(path, arrays, {"q": np.ones((2, 3))})
    assert set(checked) == {"q"} and checked["q"].shape == (2, 3)
    assert checked["q"] is not arrays["q"]


@pytest.mark.parametrize(
    ("stored", "expected", "message"),
    [
        ({}, {"q": np.zeros(2)}, "demo has no 'q' array"),
        ({"q": np.zeros(3)}, {"q": np.zeros(2)}, r"'q' has shape \(3,\) and dtype float64, "),
        ({"q": np.zeros(2, np.int64)}, {"q": np.zeros(2)}, "dtype int64, expected"),
        ({"q": np.array([0.0, np.nan])}, {"q": np.zeros(2)}, "'q' holds non-finite values"),
    ],
)
def test_arrays_like_refuses_naming_the_file_and_the_array(
    tmp_path: Path, stored: dict, expected: dict, message: str
) -> None:
    path = tmp_path / "x.npz"
    with pytest.raises(sopta.SoptaError, match=message) as refused:
        sopta.arrays_like(path, stored, expected, who="demo")
    assert str(refused.value).startswith(f"{path}: ")
