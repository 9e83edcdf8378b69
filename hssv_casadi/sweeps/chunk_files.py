"""Chunk files: deterministic .npz bytes and where each chunk of a sweep folder lives."""

from __future__ import annotations

import hashlib
import io
import zipfile
from pathlib import Path

import numpy as np

from ..base.files import atomic_write_bytes, atomic_write_text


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
    """The file of chunk ``c`` in the sweep folder ``out``: ``chunks/chunk_NNNNN.npz``."""
    return Path(out) / "chunks" / f"chunk_{c:05d}.npz"


def checksum_path(out: Path, c: int) -> Path:
    """The SHA-256 of chunk c's file, written after the chunk (``chunk_NNNNN.npz.sha256``)."""
    p = chunk_path(out, c)
    return p.with_name(p.name + ".sha256")


def write_chunk(out: Path, c: int, data: bytes) -> None:
    """Chunk c's bytes, then their SHA-256 (both atomically): a chunk counts as finished only
    with a checksum that matches it, so a truncated or corrupted file is recomputed."""
    atomic_write_bytes(chunk_path(out, c), data)
    atomic_write_text(checksum_path(out, c), hashlib.sha256(data).hexdigest() + "\n")


def chunk_is_valid(out: Path, c: int) -> bool:
    """Chunk c's file exists and has the checksum written with it."""
    try:
        data = chunk_path(out, c).read_bytes()
        want = checksum_path(out, c).read_text().strip()
    except (OSError, UnicodeDecodeError):
        return False
    return hashlib.sha256(data).hexdigest() == want
