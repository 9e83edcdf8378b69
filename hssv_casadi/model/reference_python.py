"""An independent closed loop in plain Python floats: a cross-check of the CasADi graph and
the pure-Python baseline of the benchmarks. Written from docs/model.md, sharing no code with
:mod:`hssv_casadi.model` beyond the parameter dataclasses.
"""

from __future__ import annotations

import math
from math import comb

from scipy.integrate import solve_ivp

from .params import Params


class PythonClosedLoop:
    """x_cl' = f(x_cl, t) of the default closed loop (any LADRC order), floats only."""

    def __init__(self, params: Params) -> None:
        v = params.vehicle
        s = v.s
        C = v.C
        n, m, L, R, V = v.n, v.m, v.L, v.R, v.V
        M = [[7 / 9, s * 17 / 36 * L], [s * 17 / 36 * L, 11 / 60 * R**2 + 133 / 405 * L**2]]
        det = M[0][0] * M[1][1] - M[0][1] * M[1][0]
        Mi = [[M[1][1] / det, -M[0][1] / det], [-M[1][0] / det, M[0][0] / det]]
        An = [[-C * V * n / (m * L), -C * V * n / m + 7 / 9 * V],
              [-C * V * n / m, -C * V * n * L / m + s * 17 / 36 * L * V]]
        # columns [delta_c, delta_f]
        Bn = [[-C * V**2 / (m * L), -C * V**2 * n / (m * L)], [0.0, -C * V**2 * n / m]]
        Gn = [7 / 9 * v.g, s * 17 / 36 * L * v.g]
        Pn = [1 / (m * L) / (v.rho * math.pi * R**2), 1 / m / (v.rho * math.pi * R**2)]

        def mul(A, B):
            return [[sum(A[i][k] * B[k][j] for k in range(2)) for j in range(2)] for i in range(2)]

        self.A = mul(Mi, An)
        self.B = mul(Mi, Bn)
        self.G = [Mi[i][0] * Gn[0] + Mi[i][1] * Gn[1] for i in range(2)]
        self.P = [Mi[i][0] * Pn[0] + Mi[i][1] * Pn[1] for i in range(2)]
        self.V = V
        self.gap = (v.cavity_radius - R) / R
        self.ipw = L / (R * V)
        self.rcd = v.cavity_radius_rate
        self.fscale = v.rho * math.pi * R**2 * V**2
        a = params.actuators
        self.omega, self.dmax, self.rmax = a.omega, a.delta_max, a.rate_max
        self.limited, self.lag = a.mode == "limited", a.mode != "no_lag"
        self.K = [list(row) for row in params.gain]
        self.ff = list(params.delta_ff)
        self.xref = list(params.x_ref)
        lad = params.ladrc
        self.p = lad.order
        self.on = 1.0 if lad.enabled else 0.0
        self.b = lad.b
        self.Lo = [comb(self.p + 1, i) * lad.omega_o**i for i in range(1, self.p + 2)]
        self.Ko = [comb(self.p, i - 1) * lad.omega_c ** (self.p - i + 1) / lad.b
                   for i in range(1, self.p + 1)] + [1 / lad.b]
        self.cy = list(lad.output_row)
        self.gu = list(lad.input_row)
        self.ref = params.reference
        self.dist = params.disturbance

    def planing(self, w: float) -> float:
        """The planing force Fp [N], positive down, at body-normal velocity ``w`` [m/s]."""
        h = max(self.ipw * abs(w) - self.gap, 0.0)
        if h == 0.0:
            return 0.0
        alpha = (w - self.rcd) / self.V if w > 0 else (w + self.rcd) / self.V
        shape = (1 - (self.gap / (h + self.gap)) ** 2) * (1 + h) / (1 + 2 * h)
        return -self.fscale * shape * alpha

    def rhs(self, x, t: float):
        """The closed loop's x' at state ``x`` and time ``t`` [s], in plain Python.

        Parameters
        ----------
        x : sequence of float
            The closed-loop state: plant [z, w, q, theta], servo angles [delta_c, delta_f]
            [rad], then the LESO states.
        t : float
            Time [s] (for the reference and the disturbance).

        Returns
        -------
        list of float
            x', in the order of ``x``.
        """
        z, w, q, th, dc, df = x[:6]
        zh = x[6:]
        r = self.ref
        rd = [r.sin_amp * r.sin_omega**k * math.sin(r.sin_omega * t + k * math.pi / 2)
              for k in range(self.p)] + [0.0]
        if t >= r.step_time:
            rd[0] += r.step
        u = self.on * sum(self.Ko[i] * (rd[i] - zh[i]) for i in range(self.p + 1))
        xf = [z, w, q, th, dc, df]
        y = sum(c * s for c, s in zip(self.cy, xf))
        cmd = [self.ff[j] + sum(k * (s - r) for k, s, r in zip(self.K[j], xf, self.xref))
               + self.gu[j] * u for j in range(2)]
        if self.lag:
            ddot = []
            for j, d in enumerate((dc, df)):
                c = min(max(cmd[j], -self.dmax), self.dmax) if self.limited else cmd[j]
                rate = self.omega * (c - d)
                ddot.append(min(max(rate, -self.rmax), self.rmax) if self.limited else rate)
            applied = (dc, df)
        else:
            ddot, applied = [0.0, 0.0], cmd
        fp = self.planing(w)
        dist = self.dist
        d = dist.amplitude if dist.start <= t < dist.start + dist.width else 0.0
        wd = (self.A[0][0] * w + self.A[0][1] * q + self.B[0][0] * applied[0]
              + self.B[0][1] * applied[1] + self.G[0] + self.P[0] * fp + d)
        qd = (self.A[1][0] * w + self.A[1][1] * q + self.B[1][0] * applied[0]
              + self.B[1][1] * applied[1] + self.G[1] + self.P[1] * fp)
        e = y - zh[0]
        zd = []
        for i in range(self.p + 1):
            val = (zh[i + 1] if i < self.p else 0.0) + self.Lo[i] * e
            if i == self.p - 1:
                val += self.b * u
            zd.append(val)
        return [w - self.V * th, wd, qd, q, ddot[0], ddot[1], *zd]

    def rk4(self, x0, t0: float, dt: float, n_steps: int):
        """Fixed-step RK4; returns the list of states (n_steps + 1)."""
        x = list(x0)
        out = [x]
        f = self.rhs
        for k in range(n_steps):
            t = t0 + k * dt
            k1 = f(x, t)
            k2 = f([a + 0.5 * dt * b for a, b in zip(x, k1)], t + 0.5 * dt)
            k3 = f([a + 0.5 * dt * b for a, b in zip(x, k2)], t + 0.5 * dt)
            k4 = f([a + dt * b for a, b in zip(x, k3)], t + dt)
            x = [a + dt / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)]
            out.append(x)
        return out


class PythonDelayedLoop(PythonClosedLoop):
    """The plain-Python closed loop whose immersion uses the cavity centreline laid down one
    delay L/V earlier, read from ``history(t)`` (docs/envelope.md §5): the independent
    reference of the delay equation, for the tests and the work-precision benchmark."""

    def __init__(self, params, history):
        super().__init__(params)
        self.L, self.R, self.history = params.vehicle.L, params.vehicle.R, history
        self.tau = params.vehicle.L / params.vehicle.V
        self._x, self._t = None, 0.0

    def planing(self, w):
        """The planing force Fp [N], the immersion against the delayed cavity centreline."""
        off = (self._x[0] + self.L * self._x[3] - self.history(self._t - self.tau)) / self.R
        h = max(abs(off) - self.gap, 0.0)
        if h == 0.0:
            return 0.0
        alpha = (w - self.rcd) / self.V if off > 0 else (w + self.rcd) / self.V
        shape = (1 - (self.gap / (h + self.gap)) ** 2) * (1 + h) / (1 + 2 * h)
        return -self.fscale * shape * alpha

    def rhs(self, x, t):
        """The closed loop's x' at ``x`` and ``t`` [s], with the delayed centreline."""
        self._x, self._t = x, t
        return super().rhs(x, t)


def method_of_steps(params, x0, t_end: float, ts, *, method: str = "DOP853",
                    rtol: float = 1e-12, atol: float | None = None):
    """z(ts) of the delay equation (:class:`PythonDelayedLoop`) by the method of steps:
    scipy's ``solve_ivp`` over one delay L/V at a time, the history from the earlier
    segments' dense output (before 0: steady flight on x0, z(t) = z0 + t z'0). ``atol``
    default rtol / 100. Returns None when a segment's solve fails. The independent solution
    of the memory tests and the scipy side of the work-precision benchmark."""
    V = params.vehicle.V
    tau = params.vehicle.L / V
    zd0 = x0[1] - V * x0[3]
    segments = []

    def history(t):
        if t <= 0.0:
            return x0[0] + t * zd0
        for lo, hi, sol in reversed(segments):
            if lo - 1e-12 <= t <= hi + 1e-12:      # segment ends carry rounding
                return float(sol(t)[0])
        raise ValueError(f"the history at t = {t} is not yet computed")

    loop = PythonDelayedLoop(params, history)
    x, lo = list(map(float, x0)), 0.0
    while lo < t_end - 1e-12:
        hi = min(lo + tau, t_end)
        sol = solve_ivp(lambda t, y: loop.rhs(y, t), (lo, hi), x, method=method, rtol=rtol,
                        atol=rtol * 1e-2 if atol is None else atol, dense_output=True)
        if not sol.success:
            return None
        segments.append((lo, hi, sol.sol))
        x, lo = sol.y[:, -1], hi
    return [history(t) for t in ts]
