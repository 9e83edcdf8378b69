"""A finished sweep folder read back into one result, in sample order."""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import layout, schema
from ..errors import FileFormatError, ParameterError
from .npz import chunk_is_valid, chunk_path


def read_plan(out: Path) -> dict:
    """``out/sweep.json`` checked: a JSON object whose plan has the hash it records; a
    ParameterError naming the file otherwise."""
    pfile = Path(out) / "sweep.json"
    why = None
    try:   # the schema layer's reading: size, UTF-8, depth (a deep file was a RecursionError)
        data = schema.load_json(pfile, "sweep plan (sweep.json)")
    except FileFormatError as exc:
        why = f"unreadable ({exc.allowed}: {exc.value})"
    else:
        if not isinstance(data, dict) or not isinstance(data.get("plan"), dict):
            why = "not a sweep plan"
        elif plan_hash(data["plan"]) != data.get("plan_sha256"):
            why = "its plan does not match its checksum (edited or corrupted)"
    if why:
        raise ParameterError("plan file", str(pfile), f"the sweep.json a sweep wrote ({why}): "
                             f"delete the folder, or the file and its chunks/, to start again")
    return data


def plan_hash(plan: dict) -> str:
    """The SHA-256 that identifies a sweep plan (and checks sweep.json)."""
    return hashlib.sha256(json.dumps(plan, sort_keys=True).encode()).hexdigest()

#: The base run of a sweep (base Params, base x0), written by run_sweep beside sweep.json.
REFERENCE_FILE = "reference.json"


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
    #: final closed-loop state of the base run (base Params from the sweep's base x0): the
    #: steady state an ROA map asks its runs to reach; NaN if that run diverged, None if
    #: unknown (a folder written before it was recorded)
    x_ref: np.ndarray | None = None

    def __len__(self) -> int:
        return self.values.shape[0]

    def value(self, name: str) -> np.ndarray:
        return self.values[:, layout.index(self.names, name)]


def collect(out: str | os.PathLike, names=None, n_chunks: int | None = None) -> SweepResult:
    """Read every chunk file of a finished sweep folder into one :class:`SweepResult`."""
    out = Path(out)
    plan = read_plan(out)["plan"]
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
        if not chunk_is_valid(out, c):
            raise ParameterError("chunk file", str(path), "a chunk with the checksum written "
                                 "with it (this one is corrupted or truncated: run the sweep "
                                 "again, it recomputes it)")
        with np.load(path) as z:
            parts.append({k: z[k] for k in z.files})
    cols = sorted(k for k in parts[0] if k.startswith("col_"))
    x_ref = None
    ref = out / REFERENCE_FILE
    if ref.is_file():
        x_ref = np.array([math.nan if v is None else v
                          for v in json.loads(ref.read_text())["x_final"]], dtype=float)
    return SweepResult(
        names=tuple(names), values=np.vstack([p["values"] for p in parts]),
        x0=np.vstack([p["x0"] for p in parts]), x_final=np.vstack([p["x_final"] for p in parts]),
        raw=np.vstack([p["raw"] for p in parts]),
        columns={k[4:]: np.concatenate([p[k] for p in parts]) for k in cols}, out=out,
        x_ref=x_ref)
