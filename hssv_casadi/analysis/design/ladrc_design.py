"""LADRC/LESO design from the linearised model, and the study of the paper's wiring.

Two arrangements (docs/model.md §6, docs/ladrc.md):

* **paper** (Figure 9): ``Y = k_Y K_c [x; delta]`` with k_Y = 3 and K_c the cavitator row of
  K; the extra command u goes to the cavitator; p = 2. The true high-frequency gain of Y
  w.r.t. u (relative degree 2 through the servo lag) is ``b = k_Y omega K_c B g_u``
  (:func:`paper_model_b`).
* **depth** (this project's default): an inner rate-penalised LQR that stabilises the attitude
  and leaves the depth almost free (tiny depth weight), and a LADRC of order 2 on
  ``Y = z`` acting on the fin. b is the high-frequency gain the inner loop presents at the
  controller bandwidth, ``b = -Re(G(j omega_c)) omega_c^2`` with G(s) the transfer from u to z
  of the linearised inner loop with servos (:func:`inner_loop_b`): y'' = b u + f then holds
  where it matters, at the crossover.

Eigenvalues are those of the exact Jacobian of the full closed loop (plant, servos, LESO)
from :func:`hssv_casadi.model.functions.build` (``hssv_cl_jac``), at the level-flight origin.
"""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import numpy as np

from ...base import vectors as layout
from ...base.errors import ParameterError
from ...model.functions import build
from ...model.params import Actuators, Ladrc, Params
from ...base.paper import PAPER_B, PAPER_K_Y, PAPER_OMEGA_C, PAPER_OMEGA_O
from .lqr import augmented_model, lqr_rate_penalty


#: The depth design's weights (docs/ladrc.md): inner LQR on [x; delta] with a tiny depth
#: weight, unit w and q weights, theta weight 10, rate weight 0.01 per (rad/s)^2.
DEPTH_INNER_Q = (0.01, 1.0, 1.0, 10.0)
DEPTH_INNER_R_RATE = (0.01, 0.01)
DEPTH_OMEGA_C = 6.0
DEPTH_OMEGA_O_FACTOR = 3.0
DEPTH_INPUT_ROW = (0.0, 1.0)


@lru_cache(maxsize=1)
def _cl_jac():
    return build()["hssv_cl_jac"]


def closed_loop_jacobian(params: Params, x_cl=None, t: float = 0.0) -> np.ndarray:
    """Exact A_cl (9x9 for p = 2) of the whole closed loop at ``x_cl`` (default: origin).

    The servos are linearised without their limits (``Actuators(mode="ideal")`` with the
    same bandwidth): at the origin the limits are inactive anyway.
    """
    if params.ladrc.order != 2:
        raise ParameterError("Ladrc.order", params.ladrc.order,
                             "2 (the in-memory functions are built for p = 2)")
    p = dataclasses.replace(params, actuators=Actuators(mode="ideal",
                                                        omega=params.actuators.omega))
    n = len(layout.cl_states(2))
    x = np.zeros(n) if x_cl is None else np.asarray(x_cl, float)
    A_cl, _ = _cl_jac()(x, np.zeros(len(layout.CL_INPUTS)), t, p.to_vector())
    return np.array(A_cl)


def closed_loop_eigenvalues(params: Params) -> np.ndarray:
    """Eigenvalues of :func:`closed_loop_jacobian`, sorted by decreasing real part."""
    ev = np.linalg.eigvals(closed_loop_jacobian(params))
    return ev[np.argsort(-ev.real, kind="stable")]


# --- the paper's wiring -------------------------------------------------------------------
def paper_output_row(K, k_Y: float = PAPER_K_Y) -> tuple[float, ...]:
    """c_Y = k_Y K_c over [z, w, q, theta, delta_c, delta_f] (K_c: cavitator row of K)."""
    K = np.asarray(K, float)
    row = np.zeros(len(layout.FEEDBACK_STATES))
    row[:K.shape[1]] = k_Y * K[0]
    return tuple(float(v) for v in row)


def paper_model_b(A, B, K, k_Y: float = PAPER_K_Y, omega: float = 300.0,
                  input_row=(1.0, 0.0)) -> float:
    """High-frequency gain of Y = k_Y K_c x w.r.t. u through the servo lag:
    Y'' = ... + k_Y K_c B delta' and delta' = omega (g_u u + ...), so b = k_Y omega K_c B g_u.
    """
    K = np.asarray(K, float)
    if K.shape[1] > 4 and np.any(K[0, 4:] != 0.0):
        raise ParameterError("K", K.tolist(), "zero actuator-angle columns in the cavitator "
                                              "row (else Y has relative degree 1 in u)")
    return float(k_Y * omega * K[0, :4] @ np.asarray(B, float) @ np.asarray(input_row, float))


def paper_ladrc(K, b: float = PAPER_B, omega_c: float = PAPER_OMEGA_C,
                omega_o: float = PAPER_OMEGA_O, k_Y: float = PAPER_K_Y,
                enabled: bool = True) -> Ladrc:
    """The paper's LADRC (Figure 9) around the gain K."""
    return Ladrc(enabled=enabled, order=2, b=b, omega_c=omega_c, omega_o=omega_o,
                 output_row=paper_output_row(K, k_Y), input_row=(1.0, 0.0))


def b_study(params_pp: Params, A, B, bs=None) -> dict:
    """Eigenvalues of the linearised loop with the paper's wiring around ``params_pp.K``.

    Returns {label: {"b", "eigenvalues" (complex list), "max_real_part"}} for b = 10, the
    model-derived b and any extra ``bs``; plus "pp_alone" (LADRC off, LESO running).
    """
    K = params_pp.gain
    b_model = paper_model_b(A, B, K[:, :4], omega=params_pp.actuators.omega)
    cases = {"b_paper": PAPER_B, "b_model": b_model}
    for b in bs or ():
        cases[f"b={b:g}"] = float(b)
    out = {}
    off = dataclasses.replace(params_pp, ladrc=paper_ladrc(K[:, :4], enabled=False))
    ev = closed_loop_eigenvalues(off)
    out["pp_alone"] = {"b": None, "eigenvalues": ev.tolist(), "max_real_part": float(ev.real.max())}
    for name, b in cases.items():
        p = dataclasses.replace(params_pp, ladrc=paper_ladrc(K[:, :4], b=b))
        ev = closed_loop_eigenvalues(p)
        out[name] = {"b": b, "eigenvalues": ev.tolist(), "max_real_part": float(ev.real.max())}
    return out


# --- the depth design ---------------------------------------------------------------------
def inner_loop_b(A, B, K_inner, input_row, omega_c: float, omega: float = 300.0) -> float:
    """b = -Re(G(j omega_c)) omega_c^2, G(s) = z(s)/u(s) of the linearised inner loop.

    For a true double integrator G = b/s^2 this is exactly b; for the HSSV it is the gain
    the LESO's model y'' = b u should have at the controller's crossover.
    """
    Aa, Ba = augmented_model(A, B, omega)
    Acl = Aa + Ba @ np.asarray(K_inner, float)
    bu = Ba @ np.asarray(input_row, float)
    c = np.zeros(Aa.shape[0])
    c[0] = 1.0
    G = c @ np.linalg.solve(1j * omega_c * np.eye(Aa.shape[0]) - Acl, bu)
    return float(-(G * omega_c**2).real)


def depth_design(A, B, *, omega_c: float = DEPTH_OMEGA_C,
                 omega_o: float | None = None, input_row=DEPTH_INPUT_ROW,
                 Q=DEPTH_INNER_Q, R_rate=DEPTH_INNER_R_RATE,
                 omega: float = 300.0) -> tuple[np.ndarray, Ladrc]:
    """(K_inner 2x6, Ladrc) of the depth arrangement (module docstring, docs/ladrc.md)."""
    K_inner = lqr_rate_penalty(A, B, Q, R_rate, omega=omega)
    omega_o = DEPTH_OMEGA_O_FACTOR * omega_c if omega_o is None else omega_o
    b = inner_loop_b(A, B, K_inner, input_row, omega_c, omega)
    row = np.zeros(len(layout.FEEDBACK_STATES))
    row[layout.FEEDBACK_STATES.index("z")] = 1.0
    lad = Ladrc(enabled=True, order=2, b=b, omega_c=omega_c, omega_o=omega_o,
                output_row=tuple(row), input_row=tuple(float(v) for v in input_row))
    return K_inner, lad
