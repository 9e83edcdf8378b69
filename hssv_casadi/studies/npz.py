"""Chunk files: deterministic .npz bytes and where each chunk of a sweep folder lives."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """An .npz whose bytes depend only on the arrays (fixed zip timestamps, sorted names)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as z:
        for name in sorted(arrays):
            a = io.BytesIO()
            np.lib.format.write_array(a, np.asarray(arrays[name]), allow_pickle=False)
            z.writestr(zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0)),
                       a.getvalue())
    return buf.getvalue()


def chunk_path(out: Path, c: int) -> Path:
    return Path(out) / "chunks" / f"chunk_{c:05d}.npz"
