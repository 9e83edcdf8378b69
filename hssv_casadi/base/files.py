"""Atomic result files: written to a temporary file in the same folder, then renamed.

A reader never sees a half-written file, and an interrupted run leaves the previous file.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Callable

import numpy as np


def repository_root() -> Path:
    """The repository's top folder (the parent of the package folder): where ``generated/``,
    ``scenarios/``, ``sweeps/`` and the Makefile live in a development install."""
    return Path(__file__).resolve().parents[2]


def _atomic(path: Path, write: Callable[[object], None], binary: bool) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        # mkstemp creates 0600; a result file gets the mode any new file gets (0666 - umask)
        os.fchmod(fd, 0o666 & ~_UMASK)
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"newline": ""})) as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: The process umask, read once at import (reading it means setting it, which is not
#: thread-safe: a sweep writes chunk files from threads).
_UMASK = _umask()


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    return _atomic(Path(path), lambda fh: fh.write(text), binary=False)


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return _atomic(Path(path), lambda fh: fh.write(data), binary=True)


def atomic_write_json(path, obj) -> Path:
    """Write ``obj`` as indented JSON (NaN written as null)."""
    return atomic_write_text(path, json.dumps(jsonable(obj), indent=2) + "\n")


def atomic_write_npz(path, **arrays) -> Path:
    """Write arrays to an ``.npz`` atomically."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return atomic_write_bytes(path, buf.getvalue())


def atomic_write_csv(path, header: list[str], columns: list[np.ndarray]) -> Path:
    """Write equally long columns as CSV with a header row."""
    rows = np.column_stack(columns)

    def write(fh):
        w = csv.writer(fh)
        w.writerow(header)
        for row in rows:
            w.writerow([repr(float(v)) for v in row])

    return _atomic(Path(path), write, binary=False)


def atomic_savefig(fig, path, **kwargs) -> Path:
    """Save a matplotlib figure atomically (format from the suffix)."""
    path = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".") or "png", **kwargs)
    return atomic_write_bytes(path, buf.getvalue())


def jsonable(obj):
    """``obj`` with numpy scalars and arrays as Python numbers and lists, and non-finite floats
    as ``None``, ready for :func:`json.dumps`.

    >>> jsonable({"a": np.array([1.0, np.inf]), 2: np.int64(3)})
    {'a': [1.0, None], '2': 3}
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if np.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj
