"""A finished sweep folder read back into one result, in sample order."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import layout
from ..errors import ParameterError
from .npz import chunk_path


@dataclass(frozen=True)
class SweepResult:
    """All chunks of a sweep, in sample order."""

    names: tuple[str, ...]
    values: np.ndarray          # (n, n_names)
    x0: np.ndarray              # (n, nx)
    x_final: np.ndarray         # (n, nx)
    raw: np.ndarray             # (n, n_metrics), see hssv_casadi.runtime.batch.METRIC_FIELDS
    columns: dict               # name -> (n,) (see BatchResult.columns)
    out: Path | None = None

    def __len__(self) -> int:
        return self.values.shape[0]

    def value(self, name: str) -> np.ndarray:
        return self.values[:, layout.index(self.names, name)]


def collect(out: str | os.PathLike, names=None, n_chunks: int | None = None) -> SweepResult:
    """Read every chunk file of a finished sweep folder into one :class:`SweepResult`."""
    out = Path(out)
    plan = json.loads((out / "sweep.json").read_text())["plan"]
    n_chunks = plan["n_chunks"] if n_chunks is None else n_chunks
    if names is None:
        spec = plan["sample_spec"]
        names = tuple(spec.get("axes") or spec.get("ranges"))
    parts = []
    for c in range(n_chunks):
        path = chunk_path(out, c)
        if not path.is_file():
            raise ParameterError("out", str(out), f"a finished sweep (chunk {c} missing: run "
                                                  f"the sweep again to resume it)")
        with np.load(path) as z:
            parts.append({k: z[k] for k in z.files})
    cols = sorted(k for k in parts[0] if k.startswith("col_"))
    return SweepResult(
        names=tuple(names), values=np.vstack([p["values"] for p in parts]),
        x0=np.vstack([p["x0"] for p in parts]), x_final=np.vstack([p["x_final"] for p in parts]),
        raw=np.vstack([p["raw"] for p in parts]),
        columns={k[4:]: np.concatenate([p[k] for p in parts]) for k in cols}, out=out)
