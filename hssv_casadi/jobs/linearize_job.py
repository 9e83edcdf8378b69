"""``hssv linearize``'s work: A, B, their eigenvalues and the level-flight trim at an
operating point, in the paper's or the benchmark's vector order."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..base import vectors as layout
from ..analysis.linear.linearize import plant_jacobians
from ..analysis.linear.trim import level_trim
from ..model.params import Params


@dataclass(frozen=True)
class Linearization:
    """A, B in ``states``/``inputs`` order, and the JSON-ready dict of everything."""
    A: np.ndarray
    B: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    data: dict


def linearize_at(params: Params, order: str = "paper") -> Linearization:
    """Linearise ``params``' plant at level flight; ``order`` "paper" ([z, w, q, theta],
    [delta_c, delta_f]) or "benchmark" ([z, theta, w, q], [delta_f, delta_c])."""
    A, B = plant_jacobians(params)
    trim = level_trim(params)
    states, inputs = layout.PLANT_STATES, layout.INPUTS
    if order == "benchmark":
        A, B = layout.to_benchmark_order(A, B)
        states, inputs = layout.BENCHMARK_STATES, layout.BENCHMARK_INPUTS
    v = params.vehicle
    data = {
        "A": A.tolist(), "B": B.tolist(), "states": list(states), "inputs": list(inputs),
        "eigenvalues": {"real": np.linalg.eigvals(A).real.tolist(),
                        "imag": np.linalg.eigvals(A).imag.tolist()},
        "trim": {"delta_c_rad": trim["delta_c"], "delta_f_rad": trim["delta_f"],
                 "delta_c_deg": math.degrees(trim["delta_c"]),
                 "delta_f_deg": math.degrees(trim["delta_f"]),
                 "within_limits": trim["within_limits"]},
        "operating_point": {"V": v.V, "sigma": v.sigma, "convention": v.convention,
                            "x": [0.0] * 4, "planing": False},
    }
    return Linearization(A=A, B=B, states=states, inputs=inputs, data=data)
