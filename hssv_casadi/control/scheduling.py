"""Gain scheduling along a profile: the shipped designs on a (V, sigma) grid, interpolated.

A design (:data:`DESIGNS`: robust pole placement ``pp``, the rate-penalised LQR ``lqr-rate``,
the LADRC-depth design ``ladrc``, the saturation-aware LMI synthesis ``sat-lmi``) is computed at
every node of a (V, sigma) grid together with the level-flight trim deflections of that node
(for ``sat-lmi`` one LMI solve a node, its K, delta_ff and x_ref about that node's trim; every
node design is cached in-process by (design, vehicle)). Along a
:class:`~hssv_casadi.model.profiles.Profile` the gain K, the LADRC's b and the trim feed-forward delta_ff (also the actuator entries of the
set point x_ref, so that the feedback acts on deviations from the trim) are interpolated
bilinearly on the grid at the profile's (V(t), sigma(t)), and written into a
:class:`~hssv_casadi.model.profiles.KnotTable` whose knots are the profile's own knots plus every time
at which V(t) or sigma(t) crosses a grid line. Between knots the C loop interpolates linearly in
time: along a segment where only V (or only sigma) varies that is exactly the grid's linear
interpolation; where both vary it is the chord of the bilinear surface (docs/envelope.md §2).

``schedule="none"``: the same design computed once, at the profile's first point (or at
``frozen_at``), with its trim, flown unchanged: the baseline.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import controllers
from ..base import vectors as layout
from ..analysis.linear.trim import trim
from ..base.errors import ParameterError
from ..model.params import Ladrc, Params, Vehicle
from ..model.profiles import MAX_TABLE_KNOTS, KnotTable, Profile, params_at

#: The scheduled designs: name for controllers.by_name.
DESIGNS = ("pp", "lqr-rate", "ladrc", "sat-lmi")
SCHEDULES = ("none", "grid")
#: Grid spacing in speed [m/s] (a node at both ends of the profile's range).
V_STEP = 12.5
#: Grid nodes in sigma when the profile varies sigma.
N_SIGMA = 3


@dataclass(frozen=True)
class PointDesign:
    """One design at one (V, sigma): gain (2x6), LADRC, trim deflections [rad]."""

    V: float
    sigma: float
    K: np.ndarray
    ladrc: Ladrc
    trim: tuple[float, float]


@lru_cache(maxsize=512)
def _design_cached(name: str, vehicle: Vehicle, mode: str) -> PointDesign:
    c = controllers.by_name(name, vehicle)
    K = np.zeros((2, len(layout.FEEDBACK_STATES)))
    K[:, :c.K.shape[1]] = c.K
    tp = trim(Params(vehicle=vehicle))
    tr = (float(tp.u[0]), float(tp.u[1]))
    if name == "sat-lmi" and not np.allclose(c.delta_ff, tr, rtol=1e-12, atol=1e-15):
        # the synthesis is about its own trim: it must be the one scheduled with its K
        raise RuntimeError(f"internal: sat-lmi's delta_ff {c.delta_ff} is not the trim {tr}")
    return PointDesign(vehicle.V, vehicle.sigma, K, c.ladrc, tr)


def design_at(name: str, vehicle: Vehicle) -> PointDesign:
    """The design ``name`` (one of :data:`DESIGNS`) and its trim at ``vehicle``."""
    if name not in DESIGNS:
        raise ParameterError("design", name, f"one of {DESIGNS}")
    return _design_cached(name, vehicle, "")


def _axis(lo: float, hi: float, step: float | None, n: int | None) -> np.ndarray:
    if hi - lo <= 1e-12 * max(1.0, abs(hi)):
        return np.array([lo])
    if step is not None:
        m = max(1, int(np.ceil((hi - lo) / step - 1e-9)))
    else:
        m = max(1, n - 1)
    return np.linspace(lo, hi, m + 1)


def bilinear_weights(V_nodes, sigma_nodes, V: float, sigma: float) -> list:
    """[((i, j), weight)] of the bilinear interpolation at (V, sigma) on the grid
    V_nodes x sigma_nodes (held at the grid's edges outside it)."""
    def bracket(nodes, v):
        if nodes.size == 1 or v <= nodes[0]:
            return 0, 0, 0.0
        if v >= nodes[-1]:
            return nodes.size - 1, nodes.size - 1, 0.0
        i = int(np.searchsorted(nodes, v, side="right") - 1)
        return i, i + 1, (v - nodes[i]) / (nodes[i + 1] - nodes[i])

    i0, i1, fv = bracket(np.asarray(V_nodes, float), V)
    j0, j1, fs = bracket(np.asarray(sigma_nodes, float), sigma)
    return [((i0, j0), (1 - fv) * (1 - fs)), ((i1, j0), fv * (1 - fs)),
            ((i0, j1), (1 - fv) * fs), ((i1, j1), fv * fs)]


def grid_nodes(vehicle: Vehicle, profile: Profile, *, V_step: float = V_STEP,
               n_sigma: int = N_SIGMA) -> tuple[np.ndarray, np.ndarray]:
    """(V nodes, sigma nodes) of the grid covering the profile's (V, sigma) range."""
    ts = profile.times() or (0.0,)
    Vs = [profile.speed_at(t, vehicle.V) for t in ts]
    ss = [profile.sigma_at(t, vehicle.sigma) for t in ts]
    return _axis(min(Vs), max(Vs), V_step, None), _axis(min(ss), max(ss), None, n_sigma)


@dataclass(frozen=True)
class DesignGrid:
    """A design on the grid V_nodes x sigma_nodes."""

    name: str
    V_nodes: np.ndarray
    sigma_nodes: np.ndarray
    designs: tuple  # designs[i][j] at (V_nodes[i], sigma_nodes[j])

    def at(self, V: float, sigma: float) -> tuple[np.ndarray, float, tuple[float, float]]:
        """(K, b, trim) interpolated bilinearly at (V, sigma), held outside the grid."""
        K = np.zeros((2, len(layout.FEEDBACK_STATES)))
        b = 0.0
        tr = np.zeros(2)
        for (i, j), wt in bilinear_weights(self.V_nodes, self.sigma_nodes, V, sigma):
            if wt == 0.0:
                continue
            d = self.designs[i][j]
            K += wt * d.K
            b += wt * d.ladrc.b
            tr += wt * np.array(d.trim)
        return K, b, (float(tr[0]), float(tr[1]))


def design_grid(name: str, vehicle: Vehicle, profile: Profile, *, V_step: float = V_STEP,
                n_sigma: int = N_SIGMA, V_nodes=None, sigma_nodes=None) -> DesignGrid:
    """The design ``name`` on a grid covering the profile's (V, sigma) range."""
    Vg, sg = grid_nodes(vehicle, profile, V_step=V_step, n_sigma=n_sigma)
    Vn = np.asarray(V_nodes, float) if V_nodes is not None else Vg
    sn = np.asarray(sigma_nodes, float) if sigma_nodes is not None else sg
    designs = tuple(tuple(design_at(name, dataclasses.replace(vehicle, V=float(V),
                                                              sigma=float(s)))
                          for s in sn) for V in Vn)
    return DesignGrid(name, Vn, sn, designs)


def _crossings(profile: Profile, vehicle: Vehicle, grid: DesignGrid) -> list[float]:
    """Times where V(t) or sigma(t) crosses a grid node, within the profile's segments."""
    ts = list(profile.times())
    out = []
    for table, nodes in ((profile.speed, grid.V_nodes), (profile.sigma, grid.sigma_nodes)):
        for (t0, v0), (t1, v1) in zip(table[:-1], table[1:]):
            if v0 == v1:
                continue
            for v in nodes:
                f = (v - v0) / (v1 - v0)
                if 0.0 < f < 1.0:
                    out.append(t0 + f * (t1 - t0))
    merged = sorted(set(ts) | set(out))
    # drop crossings that fall within rounding of a knot
    keep = []
    for t in merged:
        if not keep or t - keep[-1] > 1e-9:
            keep.append(t)
    return keep


def schedule_table(name: str, profile: Profile, base: Params | None = None, *,
                   schedule: str = "grid", frozen_at: Vehicle | None = None,
                   grid: DesignGrid | None = None) -> KnotTable:
    """The knot table of design ``name`` flown along ``profile`` on ``base``'s vehicle,
    actuators, reference and disturbance.

    schedule : "grid" (interpolated on the design grid) or "none" (designed once at the
        profile's first point, or at ``frozen_at``, and flown unchanged)
    """
    base = base or Params()
    if schedule not in SCHEDULES:
        raise ParameterError("schedule", schedule, f"one of {SCHEDULES}")
    if not isinstance(profile, Profile):
        raise ParameterError("profile", profile, "a hssv_casadi.model.profiles.Profile")
    profile.check(base.vehicle)
    lad_design = name == "ladrc"
    if profile.depth and lad_design:
        raise ParameterError("profile.depth", profile.depth,
                             "no depth profile with the LADRC design (its depth reference is "
                             "Reference.step / sin_amp)")
    if schedule == "none":
        at = frozen_at or profile.start(base.vehicle)
        d = design_at(name, at)
        fixed = dataclasses.replace(base, K=d.K, ladrc=d.ladrc, delta_ff=d.trim,
                                    x_ref=(*base.x_ref[:4], *d.trim))
        times = profile.times() or (0.0,)
        return KnotTable(times, tuple(params_at(fixed, profile, t) for t in times), profile,
                         "none")
    grid = grid or design_grid(name, base.vehicle, profile)
    times = _crossings(profile, base.vehicle, grid) or [0.0]
    if len(times) > MAX_TABLE_KNOTS:
        raise ParameterError("profile", f"{len(times)} knots with the grid crossings",
                             f"at most {MAX_TABLE_KNOTS}")
    template = grid.designs[0][0].ladrc
    rows = []
    for t in times:
        p = params_at(base, profile, t)
        K, b, tr = grid.at(p.vehicle.V, p.vehicle.sigma)
        lad = dataclasses.replace(template, b=b) if lad_design else template
        rows.append(dataclasses.replace(p, K=K, ladrc=lad, delta_ff=tr,
                                        x_ref=(*p.x_ref[:4], *tr)))
    return KnotTable(tuple(times), tuple(rows), profile, "grid")


def trim_x0(table: KnotTable, z0: float = 0.0, order: int = 2) -> np.ndarray:
    """A closed-loop initial state at the first knot's trim: plant at (z0, 0, 0, 0), the
    servos at the feed-forward angles, the observer at rest."""
    p = table.params[0]
    x = np.zeros(len(layout.cl_states(order)))
    x[0] = z0
    x[4:6] = p.delta_ff
    return x


def profile_run(controller: str, profile, base: Params, schedule: str = "none", x0=None):
    """(params at the first knot, KnotTable, closed-loop x0) of ``controller`` flying
    ``profile`` (a Profile or a dict of its tables) on ``base``, for the CLI and scenario files.
    ``x0``: the plant's [z, w, q, theta] (default zero); the servos start at the trim."""
    if not isinstance(profile, Profile):
        profile = Profile.from_dict(profile, "profile")
    if controller not in DESIGNS:
        raise ParameterError("controller", controller,
                             f"one of {DESIGNS} with a profile (the designs that are scheduled)")
    table = schedule_table(controller, profile, base, schedule=schedule)
    x = trim_x0(table, order=base.ladrc.order)
    if x0 is not None:
        x[:len(x0)] = x0
    return table.params[0], table, tuple(float(v) for v in x)


def design_params_at(design: str, vehicle: Vehicle, grid: DesignGrid | None = None,
                     frozen_at: float | None = None):
    """``V -> Params`` of a design, for the rate-bounded check (analysis/lpv/lpv_stability.py):
    interpolated on ``grid`` (scheduled) or the design of ``frozen_at`` [m/s] (frozen), at
    ``vehicle`` with speed V."""
    if grid is None and frozen_at is None:
        raise ParameterError("design_params_at", None, "a grid or a frozen_at speed")

    def at(V: float) -> Params:
        veh = dataclasses.replace(vehicle, V=V)
        if grid is not None:
            K, b, _ = grid.at(V, vehicle.sigma)
            lad = grid.designs[0][0].ladrc
            lad = dataclasses.replace(lad, b=b) if design == "ladrc" else lad
        else:
            d = design_at(design, dataclasses.replace(vehicle, V=frozen_at))
            K, lad = d.K, d.ladrc
        return Params(vehicle=veh, K=K, ladrc=lad)

    return at
