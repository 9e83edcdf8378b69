"""Operating points: level-flight trim of the plant at a chosen speed and cavitation number.

Level flight means z' = 0 and w' = q' = theta' = 0. With q = 0 this is
``w = V theta`` and the 2x2 linear system ``B_wq u = -(A_wq [w, 0] + gravity + P_n Fp(w))``
for u = [delta_c, delta_f] (the plant is affine in u). The free choice is the body-normal
velocity w (equivalently the pitch angle theta = w/V):

* ``w = 0`` (the default): no planing, theta = 0: the trim of docs/model.md §3.
* ``|w|`` above the planing onset: the transom rides on the cavity wall and the planing force
  carries part of the weight; such trims exist only where the cavity allows contact, and
  their Jacobians are exact (one-sided only exactly at the onset, which is refused).

Bad operating points are refused with a :class:`~hssv_casadi.base.errors.ParameterError` before any
work: cavity formulas undefined (by :class:`~hssv_casadi.model.params.Vehicle`), no trim (B_wq
singular), w at the planing kink.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ...base import vectors as layout
from ...base.errors import ParameterError
from ...model.functions import build
from ...model.params import Params
from .linearize import plant_jacobians, plant_rhs_value


@dataclass(frozen=True)
class TrimPoint:
    """A level-flight operating point.

    Attributes
    ----------
    params : Params
        The parameters it was computed for.
    x : numpy.ndarray
        Plant state [z [m], w [m/s], q [rad/s], theta [rad]] (z = 0: the depth is
        arbitrary in level flight).
    u : numpy.ndarray
        Inputs [delta_c, delta_f] [rad].
    planing_force : float
        Fp at the trim [N] (positive down).
    immersion : float
        h' at the trim [body radii].
    planing_contact : bool
        Whether the transom touches the cavity wall (h' > 0).
    within_limits : bool
        ``|delta| <= Actuators.delta_max`` for both surfaces.
    limit_margin : float
        ``delta_max - max |delta|`` [rad] (negative: beyond the limit).
    residual : float
        ``||f(x, u)||_inf``, the trim's own check [SI].
    """

    params: Params
    x: np.ndarray
    u: np.ndarray
    planing_force: float
    immersion: float
    planing_contact: bool
    within_limits: bool
    limit_margin: float
    residual: float

    @property
    def delta_c(self) -> float:
        """The cavitator deflection at the trim [rad]."""
        return float(self.u[0])

    @property
    def delta_f(self) -> float:
        """The fin deflection at the trim [rad]."""
        return float(self.u[1])

    def as_dict(self) -> dict:
        """JSON-ready summary, angles in rad and deg."""
        v = self.params.vehicle
        return {
            "V": v.V, "sigma": v.sigma, "convention": v.convention,
            "x": dict(zip(layout.PLANT_STATES, map(float, self.x))),
            "delta_c_rad": self.delta_c, "delta_f_rad": self.delta_f,
            "delta_c_deg": math.degrees(self.delta_c), "delta_f_deg": math.degrees(self.delta_f),
            "planing_force_N": self.planing_force, "immersion": self.immersion,
            "planing_contact": self.planing_contact, "within_limits": self.within_limits,
            "limit_margin_deg": math.degrees(self.limit_margin), "residual": self.residual,
        }


def trim(params: Params | None = None, w: float = 0.0) -> TrimPoint:
    """Level-flight trim at body-normal velocity ``w`` [m/s] (theta = w/V, q = 0).

    Parameters
    ----------
    params : Params, optional
        Its vehicle gives V, sigma, the convention; its actuators the limits. Default
        ``Params()``.
    w : float, optional
        Body-normal velocity of the cavitator [m/s]; 0 gives the no-planing trim of
        docs/model.md section 3; ``|w| > Vehicle.planing_onset_w`` a trim in planing contact.

    Returns
    -------
    TrimPoint
        The state, the deflections [rad], the planing force [N], the immersion, whether
        the deflections are within the servo limits, and the residual of f(x, u).

    Raises
    ------
    ParameterError
        for a non-finite w, w within 1e-9 relative of the planing onset (the kink: the
        Jacobian there is one-sided), or a vehicle whose surfaces cannot balance the forces.

    Examples
    --------
    >>> import math, hssv_casadi as hc
    >>> from hssv_casadi.analysis.linear.trim import trim
    >>> t = trim(hc.Params())
    >>> round(math.degrees(t.delta_c), 4), round(math.degrees(t.delta_f), 4)
    (1.8412, 5.691)
    """
    params = params or Params()
    if not isinstance(params, Params):
        raise ParameterError("params", params, "a hssv_casadi.Params")
    try:
        w = float(w)
    except (TypeError, ValueError):
        raise ParameterError("w", w, "a real number [m/s]") from None
    if not math.isfinite(w):
        raise ParameterError("w", w, "a finite number [m/s]")
    v = params.vehicle
    onset = v.planing_onset_w
    if abs(abs(w) - onset) <= 1e-9 * onset:
        raise ParameterError("w", w, f"|w| away from the planing onset {onset:.6g} m/s "
                             "(the planing force has a kink there)")
    x = np.array([0.0, w, 0.0, w / v.V])
    zero_u = np.zeros(len(layout.INPUTS))
    f0 = plant_rhs_value(params, x, zero_u)
    _, B = plant_jacobians(params, x, zero_u)
    Bwq = B[1:3, :]
    if abs(np.linalg.det(Bwq)) <= 1e-12 * np.linalg.norm(Bwq) ** 2:
        raise ParameterError("params", f"V = {v.V}, sigma = {v.sigma}, n = {v.n}",
                             "a vehicle whose cavitator and fin can balance the forces "
                             "(the w-q rows of B are singular: no trim)")
    u = np.linalg.solve(Bwq, -f0[1:3])
    resid = float(np.max(np.abs(plant_rhs_value(params, x, u))))
    fp, h = (float(a) for a in build()["hssv_planing"](w, params.to_vector()))
    dmax = params.actuators.delta_max
    margin = float(dmax - np.max(np.abs(u)))
    x.setflags(write=False)
    u.setflags(write=False)
    return TrimPoint(params, x, u, fp, h, h > 0.0, margin >= 0.0, margin, resid)


def operating_point(V: float = 75.0, sigma: float = 0.03, *, convention: str = "consistent",
                    w: float = 0.0, params: Params | None = None) -> TrimPoint:
    """Trim at speed ``V`` [m/s] and cavitation number ``sigma`` (the other parameters from
    ``params``, default :class:`Params`); an invalid (V, sigma) raises ParameterError from
    :class:`Vehicle` (cavity formulas undefined)."""
    base = params or Params()
    vehicle = dataclasses.replace(base.vehicle, V=V, sigma=sigma, convention=convention)
    return trim(dataclasses.replace(base, vehicle=vehicle), w=w)


def planing_trims(params: Params | None = None, n: int = 9, w_max: float = 5.0
                  ) -> list[TrimPoint]:
    """Trims in planing contact: ``n`` values of w from just above the onset to ``w_max``
    [m/s] (both signs of contact are symmetric; positive w here). Empty when the onset is
    above ``w_max``."""
    params = params or Params()
    onset = params.vehicle.planing_onset_w
    if onset >= w_max:
        return []
    ws = np.linspace(onset * (1 + 1e-3), w_max, int(n))
    return [trim(params, w) for w in ws]


def level_trim(params: Params) -> dict:
    """Level-flight trim as a dict: ``{"delta_c": rad, "delta_f": rad, "within_limits":
    bool}`` of :func:`trim` (what ``hssv linearize`` prints)."""
    t = trim(params)
    return {"delta_c": t.delta_c, "delta_f": t.delta_f, "within_limits": t.within_limits}
