"""Safe persistence for component state: ``.npz`` without pickle, metadata as JSON inside.

Every file carries a format tag, the component kind and name, the sopta version and the
component's config, so a foreign or corrupted file is refused with a clear error instead of
being half-loaded. Writes are atomic (temporary file + rename): a crash never leaves a torn file.
"""

from __future__ import annotations

import json
import math
import os
import secrets
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SoptaError
from .version import __version__

__all__ = [
    "MAX_STATE_BYTES",
    "arrays_like",
    "atomic_write_bytes",
    "load_state",
    "save_state",
    "state_component",
    "state_int",
]

_FORMAT = "sopta-state-1"
_META_KEY = "__sopta_meta__"

#: what a state file may hold unless its loader says otherwise (arrays, in bytes)
MAX_STATE_BYTES = 1 << 30
_MAX_META_BYTES = 1 << 20
_MAX_META_DEPTH = 32


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the new one, never a part."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _new_temporary(path)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _new_temporary(path: Path) -> tuple[int, str]:
    """A new, exclusively created temporary file beside ``path``, with the mode any new file
    gets (0o666 less the umask, applied by the OS). Not mkstemp, which makes owner-only files
    (results are meant to be shared like any file), and not reading the umask with
    ``os.umask``, which sets it process-wide for a moment and races with other threads."""
    for _ in range(100):
        tmp = str(path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp")
        try:
            flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise SoptaError(f"{path.parent}: cannot create a temporary file beside {path.name}")


def save_state(
    path: str | Path,
    *,
    kind: str,
    name: str,
    arrays: Mapping[str, np.ndarray],
    meta: Mapping[str, Any] | None = None,
) -> None:
    """Save named arrays plus JSON-serialisable ``meta`` (config, counters) atomically."""
    import io

    header = {
        "format": _FORMAT,
        "kind": kind,
        "name": name,
        "sopta_version": __version__,
        "meta": dict(meta or {}),
    }
    encoded = np.frombuffer(json.dumps(header, sort_keys=True).encode(), dtype=np.uint8)
    if _META_KEY in arrays:
        raise SoptaError(f"array name {_META_KEY!r} is reserved")
    buffer = io.BytesIO()
    payload: dict[str, Any] = {_META_KEY: encoded}
    payload.update({key: np.asarray(value) for key, value in arrays.items()})
    np.savez(buffer, **payload)
    atomic_write_bytes(path, buffer.getvalue())


def load_state(
    path: str | Path,
    *,
    kind: str,
    name: str | None = None,
    max_bytes: int = MAX_STATE_BYTES,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Load a file written by :func:`save_state`; returns (arrays, meta).

    Nothing the file claims is believed before it is checked: the metadata must be a JSON
    object of at most 1 MiB nested at most 32 deep, every array must be a plain (non-object)
    array whose declared shape matches the bytes actually stored, and together the arrays may
    not exceed ``max_bytes`` (pass the size the component's own config implies, so that a
    file never decides how much memory is allocated).

    Raises SoptaError naming the file and the field when the file is missing, not a sopta
    state file, of another kind or name, corrupted, or asks for more than it may.
    """
    path = Path(path)
    header = _checked_header(path, kind)
    try:
        with zipfile.ZipFile(path) as archive:
            _check_members(path, archive, max_bytes)
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files if key != _META_KEY}
    except SoptaError:
        raise
    except _UNREADABLE as exc:
        raise SoptaError(f"{path}: corrupted or not a sopta state file ({exc})") from None
    if name is not None and header.get("name") != name:
        raise SoptaError(f"{path}: holds a {header.get('name')!r} {kind}, expected {name!r}")
    meta = header.get("meta", {})
    if not isinstance(meta, dict):
        raise SoptaError(
            f"{path}: metadata field 'meta' is a {type(meta).__name__}, expected an object"
        )
    meta["sopta_version"] = header.get("sopta_version")
    meta["sopta_component"] = header.get("name")
    return arrays, meta


def state_component(path: str | Path, *, kind: str) -> str:
    """The component name a state file of ``kind`` was written by, from its metadata alone
    (the arrays are not read: the component's own loader reads them once)."""
    header = _checked_header(Path(path), kind)
    name = header.get("name")
    if not isinstance(name, str):
        raise SoptaError(f"{path}: metadata field 'name' is {name!r}, expected a component name")
    return name


def state_int(
    meta: Mapping[str, Any], key: str, path: str | Path, *, minimum: int | None = 0
) -> int:
    """The integer field ``key`` of a state file's metadata (not a bool, at least ``minimum``);
    anything else raises SoptaError naming the file and the field."""
    value = meta.get(key)
    if isinstance(value, bool) or not isinstance(value, int):
        shown = repr(value)
        shown = shown if len(shown) <= 40 else shown[:37] + "..."
        raise SoptaError(f"{path}: field {key!r} must be an integer, got {shown}")
    if minimum is not None and value < minimum:
        raise SoptaError(f"{path}: field {key!r} must be >= {minimum}, got {value}")
    return value


def arrays_like(
    path: str | Path,
    arrays: Mapping[str, np.ndarray],
    expected: Mapping[str, np.ndarray],
    *,
    who: str = "the state file",
) -> dict[str, np.ndarray]:
    """The arrays of a loaded state file (``load_state``'s ``arrays``) shaped like these:
    for each name of ``expected``, that array of ``arrays`` with the expected array's shape
    and dtype and only finite values, copied (the loaded component owns it).

    A missing array, another shape or dtype, or a NaN or infinite value raises SoptaError
    naming the file, the array and what was expected; what values mean (probabilities,
    counts that are never negative) is left to the loader."""
    checked: dict[str, np.ndarray] = {}
    for name, like in expected.items():
        array = arrays.get(name)
        if array is None:
            raise SoptaError(f"{path}: {who} has no {name!r} array")
        if array.shape != like.shape or array.dtype != like.dtype:
            raise SoptaError(
                f"{path}: {name!r} has shape {array.shape} and dtype {array.dtype}, "
                f"expected {like.shape} {like.dtype}"
            )
        if array.dtype.kind in "fc" and not np.all(np.isfinite(array)):
            raise SoptaError(f"{path}: {name!r} holds non-finite values")
        checked[name] = np.array(array)
    return checked


#: what reading a file that is not a sound zip of .npy members may raise
_UNREADABLE = (
    OSError,
    ValueError,
    zipfile.BadZipFile,
    zipfile.LargeZipFile,
    EOFError,
    KeyError,
    UnicodeDecodeError,
    NotImplementedError,
)


def _checked_header(path: Path, kind: str) -> dict[str, Any]:
    """The header of the state file ``path``, checked to be a sopta state file of ``kind``:
    what ``load_state`` and ``state_component`` both read first, refusing the same files with
    the same errors."""
    if not path.is_file():
        raise SoptaError(f"{path}: no such file")
    try:
        with zipfile.ZipFile(path) as archive:
            header = _read_header(path, archive)
    except SoptaError:
        raise
    except _UNREADABLE as exc:
        raise SoptaError(f"{path}: corrupted or not a sopta state file ({exc})") from None
    if header.get("format") != _FORMAT:
        raise SoptaError(f"{path}: not a sopta state file (format {header.get('format')!r})")
    if header.get("kind") != kind:
        raise SoptaError(f"{path}: holds a {header.get('kind')} state, expected a {kind}")
    return header


def _read_header(path: Path, archive: zipfile.ZipFile) -> dict[str, Any]:
    member = f"{_META_KEY}.npy"
    try:
        info = archive.getinfo(member)
    except KeyError:
        raise SoptaError(f"{path}: not a sopta state file (no metadata)") from None
    if info.file_size > _MAX_META_BYTES:
        raise SoptaError(
            f"{path}: metadata claims {info.file_size} bytes, more than the "
            f"{_MAX_META_BYTES} a state file's metadata may hold"
        )
    with archive.open(info) as handle:
        raw = np.lib.format.read_array(handle, allow_pickle=False)
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise SoptaError(f"{path}: metadata is not a byte string ({raw.dtype}, {raw.shape})")
    try:
        header = json.loads(bytes(raw).decode())
    except RecursionError:
        raise SoptaError(f"{path}: metadata is nested too deeply") from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise SoptaError(f"{path}: metadata is not valid JSON ({exc})") from None
    if not isinstance(header, dict):
        raise SoptaError(f"{path}: metadata is a JSON {type(header).__name__}, expected an object")
    if _depth(header) > _MAX_META_DEPTH:
        raise SoptaError(f"{path}: metadata is nested deeper than {_MAX_META_DEPTH} levels")
    return header


def _depth(value: Any) -> int:
    """Nesting depth of JSON data, without recursion."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, depth = stack.pop()
        deepest = max(deepest, depth)
        if depth > _MAX_META_DEPTH:
            break
        children = (
            item.values() if isinstance(item, dict) else item if isinstance(item, list) else ()
        )
        stack.extend((child, depth + 1) for child in children)
    return deepest


def _check_members(path: Path, archive: zipfile.ZipFile, max_bytes: int) -> None:
    """Every array's declared shape and dtype against the bytes stored and the budget."""
    total = 0
    seen: set[str] = set()
    for info in archive.infolist():
        if info.filename in seen:
            raise SoptaError(f"{path}: array {info.filename!r} is stored twice")
        seen.add(info.filename)
        key = info.filename.removesuffix(".npy")
        if info.filename == f"{_META_KEY}.npy":
            continue
        if info.file_size > max_bytes:
            raise SoptaError(
                f"{path}: array {key!r} claims {info.file_size} bytes, more than the "
                f"{max_bytes} this file may hold"
            )
        with archive.open(info) as handle:
            version = np.lib.format.read_magic(handle)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(handle)
            elif version in ((2, 0), (3, 0)):
                shape, _, dtype = np.lib.format.read_array_header_2_0(handle)
            else:
                raise SoptaError(f"{path}: array {key!r} has an unknown .npy version {version}")
            offset = handle.tell()
        if dtype.hasobject:
            raise SoptaError(f"{path}: array {key!r} holds Python objects (refused)")
        nbytes = math.prod(int(n) for n in shape) * dtype.itemsize
        total += nbytes
        if nbytes > max_bytes or total > max_bytes:
            raise SoptaError(
                f"{path}: array {key!r} claims shape {tuple(shape)} of {dtype} ({nbytes} "
                f"bytes): more than the {max_bytes} bytes this file may hold"
            )
        if offset + nbytes != info.file_size:
            raise SoptaError(
                f"{path}: array {key!r} declares shape {tuple(shape)} of {dtype} ({nbytes} "
                f"bytes) but stores {info.file_size - offset} bytes (truncated or crafted)"
            )
