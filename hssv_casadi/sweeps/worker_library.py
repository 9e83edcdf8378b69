"""The batch library a sweep worker runs: loaded, or built with ``make build`` under a file
lock when missing or stale, and refused when it is not the planner's build."""

from __future__ import annotations

import fcntl
import os
import subprocess
from pathlib import Path

from ..base.errors import LibraryError
from ..base.files import repository_root
from ..runtime.batch import load_batch

ROOT = repository_root()


def ensure_batch_library(build_id: str, source_root: str | os.PathLike = ROOT,
                         library_dir: str | os.PathLike | None = None):
    """The batch library of this build, loaded in this process; built with ``make build`` in
    ``source_root`` if missing or stale (under a file lock), and refused if its build id is
    not ``build_id`` (the worker's sources differ from the planner's)."""
    try:
        model = load_batch(library_dir)
    except LibraryError:
        root = Path(source_root)
        with open(root / "generated" / ".build.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                model = load_batch(library_dir)
            except LibraryError:
                subprocess.run(["make", "-C", str(root), "build"], check=True,
                               stdout=subprocess.DEVNULL)
                model = load_batch(library_dir)
    if model.manifest["batch_build_id"] != build_id:
        raise LibraryError(f"worker library {model.manifest['batch_build_id'][:16]} is not the "
                           f"sweep's {build_id[:16]}: the worker runs other sources")
    return model
