"""Atomic, NaN-safe result files (JSON, text, compressed NumPy archives)."""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np


def _clean(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def write_json_atomic(path: str | Path, data: Any) -> Path:
    """Write ``data`` as JSON to ``path`` atomically (temp file + rename); NaN/inf become ``null``."""
    return write_text_atomic(path, json.dumps(_clean(data), indent=1))


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write text to ``path`` atomically (temp file in the same folder, then ``os.replace``)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        chmod_default(tmp)
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return p


def current_umask() -> int:
    """The process's file-creation mask (read without changing it)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def chmod_default(path: str | Path, mode: int = 0o666) -> None:
    """Give a file the permissions a plain ``open(…, "w")`` would (``0o666`` less the umask; ``0o777`` for a
    folder): ``mkstemp``/``mkdtemp`` create owner-only entries, and an atomic write would otherwise leave results
    unreadable to others."""
    os.chmod(path, mode & ~current_umask())


@contextmanager
def atomic_path(dest: str | Path) -> Iterator[Path]:
    """Yield a temporary file path in ``dest``'s folder for a writer that needs a path (HDF5, parquet); on
    success it is moved onto ``dest`` with ``os.replace``, on failure removed."""
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        chmod_default(tmp)
        yield tmp
        os.replace(tmp, dest)
    finally:
        if tmp.exists():
            tmp.unlink()


def save_npz_atomic(path: str | Path, arrays: Mapping[str, Any]) -> Path:
    """Write ``arrays`` (name → array) to the compressed NumPy archive ``path`` atomically (temporary file in the
    same folder, then ``os.replace``; the folder is created if needed), so that a reader never sees a torn file."""
    p = Path(path)
    with atomic_path(p) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    return p


def load_npz(path: str | Path) -> dict[str, np.ndarray] | None:
    """Every array of the NumPy archive ``path`` (name → array, read into memory), or ``None`` when there is no
    such file."""
    p = Path(path)
    if not p.is_file():
        return None
    with np.load(p) as f:
        return {k: f[k] for k in f.files}


def machine_info() -> dict[str, Any]:
    """What a results file records about the machine it was measured on."""
    import platform

    return {"python": platform.python_version(), "platform": platform.platform(), "cpu_count": os.cpu_count(),
            "numpy": np.__version__}
