"""Named controllers: state-feedback gains and LADRC settings, ready for :class:`Params`.

Every builder takes the vehicle (the design model is linearised there) and returns a
:class:`Controller` (K 2x4 or 2x6 plus a :class:`~hssv_casadi.model.params.Ladrc`). Gains can be
passed in (``K=``) so a user's own design slots in the same way.

Presets
-------
``pp``            pole placement of the paper's poles (``controllers.pole_placement_gain``)
``pp-slow``       pole placement of slower poles :data:`SLOW_POLES`
``lqr-rate``      LQR on [x; delta] with a penalty on the actuator rate
``paper-k``       the paper's printed K (Eq. 32): does not place its poles (docs/model.md §6)
``sat-lmi``       the state feedback on [x; delta] synthesised by LMI to maximise the region
                  certified with the servo limits at decay rate 2 1/s, flown about the level
                  trim with its feed-forward (docs/saturation.md)
``ladrc-aw``      the depth LADRC with an LMI static anti-windup on its LESO
``ladrc``         pole placement is replaced by the depth LADRC design (the default LADRC,
                  preset ``depth``); ``--ladrc-preset paper`` / ``paper-model-b`` give the
                  paper's Figure 9 wiring around the pp gain with b = 10 / the model's b.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..analysis.design import ladrc_design
from ..analysis.linear.linearize import plant_jacobians
from ..analysis.design.lqr import lqr_rate_penalty
from ..analysis.design.placement import PLACEMENT_METHODS, place_scipy, robust_place
from ..base.errors import ParameterError
from ..base import paper
from ..base.paper import PAPER_K as _PAPER_K_PRINTED
from ..base.paper import PAPER_POLES
from ..model.params import Ladrc, Params, Vehicle

#: The paper's printed gain (Eq. 32), rows [delta_c, delta_f], columns [z, w, q, theta]
#: (defined once, in :mod:`hssv_casadi.base.paper`).
PAPER_K = np.array(_PAPER_K_PRINTED)
#: Slower poles for the "pole placement with slower poles" alternative [1/s].
SLOW_POLES = (-5.0, -10.0, -20.0, -40.0)
#: LQR alternative: state weight over [z, w, q, theta] and rate weight [per (rad/s)^2].
LQR_Q = (100.0, 1.0, 1.0, 10.0)
LQR_R_RATE = (0.01, 0.01)

LADRC_PRESETS = ("depth", "paper", "paper-model-b")
DEFAULT_LADRC_PRESET = "depth"
CONTROLLERS = ("pp", "pp-slow", "lqr-rate", "paper-k", "ladrc", "open-loop", "sat-lmi",
               "ladrc-aw")
#: Decay-rate floor of the shipped saturation design [1/s] (docs/saturation.md).
SAT_LMI_DECAY = 2.0


@dataclass(frozen=True)
class Controller:
    """A named control law:
    ``delta_cmd = delta_ff + K ([x; delta] - x_ref) + input_row * u_ladrc``."""

    name: str
    K: np.ndarray
    ladrc: Ladrc = field(default_factory=Ladrc)
    description: str = ""
    delta_ff: tuple = (0.0, 0.0)
    x_ref: tuple = (0.0,) * 6
    anti_windup: tuple = ((0.0,) * 4, (0.0,) * 4)

    @classmethod
    def of_params(cls, params: Params, name: str = "", description: str = "") -> "Controller":
        """The law ``params`` flies (K, LADRC, delta_ff, x_ref, the LESO's anti-windup) as a
        Controller: the inverse of :meth:`params`."""
        return cls(name, params.gain, params.ladrc, description, tuple(params.delta_ff),
                   tuple(params.x_ref), tuple(map(tuple, params.anti_windup)))

    def params(self, base: Params | None = None) -> Params:
        """``base`` (default ``Params()``) with this law (K, LADRC, delta_ff, x_ref, the
        LESO's anti-windup)."""
        return dataclasses.replace(base or Params(), K=self.K, ladrc=self.ladrc,
                                   delta_ff=tuple(self.delta_ff), x_ref=tuple(self.x_ref),
                                   anti_windup=tuple(map(tuple, self.anti_windup)))


def pole_placement_gain(vehicle: Vehicle | None = None, poles=PAPER_POLES,
                        method: str = "robust") -> np.ndarray:
    """K (2x4, delta = +K x) placing ``poles`` on the plant linearised at level flight.

    Parameters
    ----------
    vehicle : Vehicle, optional
        The vehicle (speed, cavitation number, convention) to linearise; default
        ``Vehicle()``, the paper's nominal point.
    poles : sequence of complex, optional
        The four closed-loop poles [1/s]; default the paper's (-5, -15, -58, -178).
    method : {"robust", "YT", "KNV0"}, optional
        "robust" (the minimum-kappa_F design of
        :func:`hssv_casadi.analysis.design.placement.robust_place`, the default), or scipy's
        "YT" or "KNV0" (the baselines).

    Returns
    -------
    numpy.ndarray
        (2, 4) gain from [z [m], w [m/s], q [rad/s], theta [rad]] to [delta_c, delta_f]
        [rad].

    Raises
    ------
    ParameterError
        An unknown ``method``, or poles that cannot be placed (a PlacementError).
    DesignNotAccepted
        The robust design fails its acceptance test.
    """
    if method not in PLACEMENT_METHODS:
        raise ParameterError("method", method, f"one of {PLACEMENT_METHODS}")
    A, B = plant_jacobians(Params(vehicle=vehicle or Vehicle()))
    if method == "robust":
        return np.array(robust_place(A, B, poles).K)
    K, _ = place_scipy(A, B, poles, method=method)
    return K


def _jac(vehicle: Vehicle | None):
    return plant_jacobians(Params(vehicle=vehicle or Vehicle()))


def pole_placement(vehicle: Vehicle | None = None, poles=PAPER_POLES, K=None) -> Controller:
    """Pole placement alone (the LESO runs on the paper's Y, u is not applied)."""
    K = pole_placement_gain(vehicle, poles) if K is None else np.asarray(K, float)
    return Controller("pp" if tuple(poles) == PAPER_POLES else "pp-slow", K,
                      ladrc_design.paper_ladrc(K[:, :4], enabled=False),
                      f"pole placement, poles {tuple(poles)}")


def pole_placement_slow(vehicle: Vehicle | None = None) -> Controller:
    """Pole placement of the slower poles :data:`SLOW_POLES` (``pp-slow``), LESO not applied."""
    return pole_placement(vehicle, SLOW_POLES)


def lqr_rate(vehicle: Vehicle | None = None, Q=LQR_Q, R_rate=LQR_R_RATE) -> Controller:
    """LQR with the servo states in the design model and a rate penalty (2x6 gain)."""
    A, B = _jac(vehicle)
    K = lqr_rate_penalty(A, B, Q, R_rate)
    return Controller("lqr-rate", K, Ladrc(),
                      f"LQR on [x; delta], Q = diag{tuple(Q)}, R_rate = diag{tuple(R_rate)}")


def saturation_lmi(vehicle: Vehicle | None = None, alpha: float = SAT_LMI_DECAY) -> Controller:
    """The LMI synthesis of docs/saturation.md: K on [x; delta] maximising the box
    (z 3 m, w 1.5 m/s, theta 5 deg) certified with both servo limits, V' <= -2 alpha V on it,
    flown about the level trim (delta_ff, x_ref)."""
    from ..analysis.saturation.saturation_synthesis import synthesize  # deferred: cvxpy

    r = synthesize(Params(vehicle=vehicle or Vehicle()), alpha=alpha, objective="box")
    return Controller("sat-lmi", r.K, Ladrc(),
                      f"LMI synthesis with the servo limits, decay >= {alpha:g} 1/s, about the "
                      f"trim", delta_ff=tuple(r.delta_ff), x_ref=tuple(r.x_ref))


def ladrc_anti_windup(vehicle: Vehicle | None = None) -> Controller:
    """The depth LADRC with a static anti-windup of its LESO synthesised by LMI to maximise the
    certified box (z 3 m, w 1.5 m/s, theta 5 deg) with both servo limits (docs/saturation.md
    §6); K and the LESO are the depth design's."""
    c = ladrc(vehicle)
    from ..analysis.saturation.saturation_synthesis import (  # deferred: cvxpy
        synthesize_anti_windup)

    r = synthesize_anti_windup(c.params(Params(vehicle=vehicle or Vehicle())), objective="box")
    return dataclasses.replace(c, name="ladrc-depth-aw",
                               description=c.description + ", LMI static anti-windup on the LESO",
                               anti_windup=tuple(map(tuple, r.aw)))


def paper_k() -> Controller:
    """The paper's printed K (Eq. 32). Never a default: it does not place the stated poles."""
    return Controller("paper-k", PAPER_K.copy(), Ladrc(), "the paper's printed K (Eq. 32)")


def ladrc(vehicle: Vehicle | None = None, preset: str = DEFAULT_LADRC_PRESET, *, b=None,
          omega_c=None, omega_o=None, K=None) -> Controller:
    """A LADRC controller. ``preset``: "depth" (default: the anti-saturation design),
    "paper" (Figure 9 around the pp gain, b = 10, omega_c = 6, omega_o = 8) or
    "paper-model-b" (the same with the model-derived b). ``b``, ``omega_c``, ``omega_o``
    override the preset's values; ``K`` replaces the preset's state feedback."""
    if preset not in LADRC_PRESETS:
        raise ParameterError("ladrc preset", preset, f"one of {LADRC_PRESETS}")
    for name, val in (("omega_c", omega_c), ("omega_o", omega_o)):
        if val is not None and not float(val) > 0:
            raise ParameterError(name, val, "a number > 0")
    A, B = _jac(vehicle)
    if preset == "depth":
        wc = ladrc_design.DEPTH_OMEGA_C if omega_c is None else float(omega_c)
        K_in, lad = ladrc_design.depth_design(A, B, omega_c=wc, omega_o=omega_o)
        if b is not None:
            lad = dataclasses.replace(lad, b=float(b))
        if K is not None:
            K_in = np.asarray(K, float)
        return Controller("ladrc-depth", K_in, lad,
                          f"inner rate-penalised LQR + LADRC on z via the fin "
                          f"(b = {lad.b:.4g}, omega_c = {lad.omega_c:g}, "
                          f"omega_o = {lad.omega_o:g})")
    Kpp = pole_placement_gain(vehicle) if K is None else np.asarray(K, float)
    b_val = b if b is not None else (paper.PAPER_B if preset == "paper"
                                     else ladrc_design.paper_model_b(A, B, Kpp[:, :4]))
    lad = ladrc_design.paper_ladrc(
        Kpp[:, :4], b=float(b_val),
        omega_c=paper.PAPER_OMEGA_C if omega_c is None else float(omega_c),
        omega_o=paper.PAPER_OMEGA_O if omega_o is None else float(omega_o))
    return Controller(f"ladrc-{preset}", Kpp, lad,
                      f"paper's wiring (Y = 3 K_c x, u on the cavitator), b = {lad.b:.4g}, "
                      f"omega_c = {lad.omega_c:g}, omega_o = {lad.omega_o:g}")


def by_name(name: str, vehicle: Vehicle | None = None, **ladrc_options) -> Controller:
    """The controller called ``name`` (one of :data:`CONTROLLERS`)."""
    if name == "pp":
        return pole_placement(vehicle)
    if name == "pp-slow":
        return pole_placement_slow(vehicle)
    if name == "lqr-rate":
        return lqr_rate(vehicle)
    if name == "paper-k":
        return paper_k()
    if name == "ladrc":
        return ladrc(vehicle, **ladrc_options)
    if name == "sat-lmi":
        return saturation_lmi(vehicle)
    if name == "ladrc-aw":
        return ladrc_anti_windup(vehicle)
    if name == "open-loop":
        return Controller("open-loop", np.zeros((2, 4)), Ladrc(), "no feedback")
    raise ParameterError("controller", name, f"one of {CONTROLLERS}")
