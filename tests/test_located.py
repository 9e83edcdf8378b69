"""The switch-located loop (docs/envelope.md §4): bit for bit the plain loop where nothing is
crossed, and RK4's fourth order restored across the planing corner and the pulse's jumps
(the plain fixed step drops to order ~2.5 and ~1 there)."""

from __future__ import annotations

import numpy as np

import hssv_casadi as hc
from hssv_casadi import controllers
from hssv_casadi.scenarios import DISTURBANCE


def _order(model, params, x0, dts, located):
    z = [model.simulate(params, x0=x0, t_final=1.0, dt=dt, record_every=int(round(0.01 / dt)),
                        locate_switches=located).z for dt in dts]
    e1 = np.max(np.abs(z[0] - z[1]))
    e2 = np.max(np.abs(z[1] - z[2]))
    return np.log2(e1 / e2)


def test_located_equals_plain_when_nothing_is_crossed(model, pp_gain):
    p = hc.Params(K=pp_gain, actuators=hc.Actuators(mode="ideal"))
    a = model.simulate(p, t_final=0.5)
    b = model.simulate(p, t_final=0.5, locate_switches=True)
    assert b.extra["split_steps"] == 0
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.signals, b.signals)


def test_located_restores_the_order_across_planing(model):
    from hssv_casadi.controllers import pole_placement_gain

    # the robust design leaves planing contact at 0.25 s (the YT one stays in it)
    p = hc.Params(K=pole_placement_gain(), actuators=hc.Actuators(mode="ideal"))
    x0 = [0.05, 2.2, 0.0, 0.0]
    dts = (1e-3, 5e-4, 2.5e-4)
    plain = _order(model, p, x0, dts, False)
    located = _order(model, p, x0, dts, True)
    r = model.simulate(p, x0=x0, t_final=1.0, dt=5e-4, locate_switches=True)
    assert r.extra["split_steps"] >= 1
    assert located > 3.5 and plain < 3.2, (plain, located)


def test_located_restores_the_order_across_the_pulse(model):
    p = controllers.ladrc().params(hc.Params(disturbance=DISTURBANCE))
    x0 = [0.05, 0.0, 0.0, 0.0]
    # the pulse's edges (1.0 s and 1.1 s) lie on every grid: the plain step's last stage
    # sees the jump early; the located one ends a hair before it
    z = {}
    for loc in (False, True):
        z[loc] = [model.simulate(p, x0=x0, t_final=1.5, dt=dt, record_every=int(round(0.01 / dt)),
                                 locate_switches=loc).z for dt in (1e-3, 5e-4, 2.5e-4)]
    o = {loc: np.log2(np.max(np.abs(v[0] - v[1])) / np.max(np.abs(v[1] - v[2])))
         for loc, v in z.items()}
    assert o[True] > 3.5 and o[False] < 2.0, o
