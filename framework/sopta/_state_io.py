"""Safe persistence for component state: ``.npz`` without pickle, metadata as JSON inside.

Every file carries a format tag, the component kind and name, the sopta version and the
component's config, so a foreign or corrupted file is refused with a clear error instead of
being half-loaded. Writes are atomic (temporary file + rename): a crash never leaves a torn file.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ._errors import SoptaError
from ._version import __version__

__all__ = ["atomic_write_bytes", "load_state", "save_state"]

_FORMAT = "sopta-state-1"
_META_KEY = "__sopta_meta__"


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the new one, never a part."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        # mkstemp creates owner-only files; results are meant to be shared like any file
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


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
    path: str | Path, *, kind: str, name: str | None = None
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Load a file written by :func:`save_state`; returns (arrays, meta).

    Raises SoptaError when the file is missing, not a sopta state file, of another kind or
    name, or corrupted.
    """
    path = Path(path)
    if not path.is_file():
        raise SoptaError(f"{path}: no such file")
    try:
        with np.load(path, allow_pickle=False) as data:
            if _META_KEY not in data.files:
                raise SoptaError(f"{path}: not a sopta state file (no metadata)")
            header = json.loads(bytes(data[_META_KEY]).decode())
            arrays = {key: data[key] for key in data.files if key != _META_KEY}
    except SoptaError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError, UnicodeDecodeError) as exc:
        raise SoptaError(f"{path}: corrupted or not a sopta state file ({exc})") from None
    if not isinstance(header, dict) or header.get("format") != _FORMAT:
        raise SoptaError(f"{path}: not a sopta state file (format {header.get('format')!r})")
    if header.get("kind") != kind:
        raise SoptaError(f"{path}: holds a {header.get('kind')} state, expected a {kind}")
    if name is not None and header.get("name") != name:
        raise SoptaError(f"{path}: holds a {header.get('name')!r} {kind}, expected {name!r}")
    meta = header.get("meta", {})
    meta["sopta_version"] = header.get("sopta_version")
    meta["sopta_component"] = header.get("name")
    return arrays, meta
