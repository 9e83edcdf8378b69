"""The switch-located loop (docs/envelope.md §4): bit for bit the plain loop where nothing is
crossed, and RK4's fourth order restored across the planing corner and the pulse's jumps
(the plain fixed step drops to order ~2.5 and ~1 there)."""

from __future__ import annotations

import numpy as np

import hssv_casadi as hc
from hssv_casadi.control import controllers
from hssv_casadi.scenarios.paper_runs import DISTURBANCE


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
    from hssv_casadi.control.controllers import pole_placement_gain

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


# ---- with the cavity's memory (hssv_run_located_memory, docs/envelope.md §4-§5) ------------
def _orders(model, params, x0, t_final, dts, every=0.01, **kw):
    """log2 of successive ratios of the differences between runs at halved dt (compared at
    the multiples of ``every`` seconds)."""
    z = [model.simulate(params, x0=x0, t_final=t_final, dt=dt,
                        record_every=int(round(every / dt)), **kw).z for dt in dts]
    e = [np.max(np.abs(a - b)) for a, b in zip(z, z[1:])]
    return [float(np.log2(a / b)) for a, b in zip(e, e[1:])]


def test_located_pulse_off_the_grid(model):
    """A pulse whose edges are not grid times, in planing contact: the step across an edge is
    cut in three (the last piece's first stage must see the far side of the jump); cut in two,
    the successive orders were 8.5, -7.4, 2.0."""
    p = hc.Params(K=controllers.pole_placement_gain(), actuators=hc.Actuators(mode="ideal"),
                  disturbance=hc.Disturbance(amplitude=10.0, start=0.0503, width=0.0311))
    o = _orders(model, p, [0.05, 2.2, 0.0, 0.0], 0.5, (1e-3, 5e-4, 2.5e-4, 1.25e-4),
                locate_switches=True)
    assert min(o) > 3.5, o


def test_located_pulse_on_a_grid_that_rounds_below_it(model):
    """Edges at 0.3003 s and 0.6003 s are grid times of dt = 3e-4 .. 7.5e-5, but k dt rounds
    to 0.30029999999999996 below 0.3003, while the generated step's last stage, t + dt, rounds
    to 0.3003: a jump within a hair after t (and one the last stage sees though the grid time
    is before it) must be split too; unsplit, the successive orders were 1.0 and 0.7."""
    p = controllers.ladrc().params(
        hc.Params(disturbance=hc.Disturbance(amplitude=10.0, start=0.3003, width=0.3)))
    for mem in (False, True):
        o = _orders(model, p, [0.05, 0.0, 0.0, 0.0], 1.2, (6e-4, 3e-4, 1.5e-4, 7.5e-5),
                    every=0.03, locate_switches=True, cavity_memory=mem)
        assert min(o) > 3.5, (mem, o)


def test_located_memory_equals_the_memory_loop_when_nothing_is_crossed(model, pp_gain):
    p = hc.Params(K=pp_gain, actuators=hc.Actuators(mode="ideal"))
    for every in (1, 7):
        a = model.simulate(p, t_final=0.7, record_every=every, cavity_memory=True)
        b = model.simulate(p, t_final=0.7, record_every=every, cavity_memory=True,
                           locate_switches=True)
        assert b.extra["split_steps"] == 0
        np.testing.assert_array_equal(a.states, b.states)
        np.testing.assert_array_equal(a.signals, b.signals)


def test_located_memory_restores_the_order_across_planing(model):
    """Started in contact, the memory's immersion |z + L theta - z(t - tau)|/R - R' crosses
    zero once (at 0.063 s): the plain memory loop converges at order ~2 there (mean of the
    successive orders over dt = 1e-3 .. 1.25e-4), the located one at ~3.7."""
    p = hc.Params(K=controllers.pole_placement_gain(), actuators=hc.Actuators(mode="ideal"))
    x0 = [0.05, 2.2, 0.0, 0.0]
    dts = (1e-3, 5e-4, 2.5e-4, 1.25e-4)
    plain = np.mean(_orders(model, p, x0, 1.0, dts, cavity_memory=True))
    located = np.mean(_orders(model, p, x0, 1.0, dts, cavity_memory=True,
                              locate_switches=True))
    r = model.simulate(p, x0=x0, t_final=1.0, dt=5e-4, cavity_memory=True,
                       locate_switches=True)
    assert r.extra["split_steps"] >= 1
    assert located > 3.5 and plain < 3.2, (plain, located)


def test_located_memory_splits_at_the_delay_of_the_start(model):
    """At V = 70 m/s the delay L/V = 25.7 ms is not a multiple of dt: the history's z'' jumps
    at t0 (steady flight before), so the delayed depth's does at t0 + tau, inside a step; the
    loop splits there while in contact (without it the orders were 4.9, 2.9)."""
    p = hc.Params(K=controllers.pole_placement_gain(), actuators=hc.Actuators(mode="ideal"),
                  vehicle=hc.Vehicle(V=70.0))
    o = _orders(model, p, [0.05, 2.2, 0.0, 0.0], 1.0, (1e-3, 5e-4, 2.5e-4, 1.25e-4),
                cavity_memory=True, locate_switches=True)
    assert min(o) > 3.5, o


def test_located_memory_across_a_pulse_in_contact(model):
    """A pulse (off the grid) while in planing contact: z'' jumps at its edges, so a split
    step records its split point into the history (a knot), and the delayed edges are split
    too; without the knots the successive orders were 6.8, 0.2, 3.7."""
    p = hc.Params(K=controllers.pole_placement_gain(), actuators=hc.Actuators(mode="ideal"),
                  disturbance=hc.Disturbance(amplitude=-30.0, start=0.0103, width=0.0211))
    o = _orders(model, p, [0.05, 2.2, 0.0, 0.0], 0.5, (1e-3, 5e-4, 2.5e-4, 1.25e-4),
                cavity_memory=True, locate_switches=True)
    assert min(o) > 3.5, o


def test_located_memory_against_method_of_steps(model, method_of_steps):
    """The located memory loop converges to the independent solution of the delay equation
    (tests/integration/test_cavity_memory.py) at fourth order: 5.4e-9 and 3.7e-10 of max |z| at
    dt = 2.5e-4 and 1.25e-4, where the plain memory loop is at 6.8e-7 and 9.6e-8."""
    p = hc.Params(K=controllers.pole_placement_gain(), actuators=hc.Actuators(mode="ideal"))
    x0 = np.zeros(9)
    x0[:4] = [0.05, 2.2, 0.0, 0.0]
    ts = np.linspace(0.0, 0.3, 61)
    z_ref = method_of_steps(p, x0, 0.3, ts)
    err = {}
    for loc in (False, True):
        for dt in (2.5e-4, 1.25e-4):
            r = model.simulate(p, x0=x0, t_final=0.3, dt=dt, record_every=int(round(0.005 / dt)),
                               cavity_memory=True, locate_switches=loc)
            err[loc, dt] = np.max(np.abs(r.z - z_ref)) / np.max(np.abs(z_ref))
    assert err[True, 1.25e-4] < 1e-9, err
    assert err[True, 2.5e-4] / err[True, 1.25e-4] > 2 ** 3.5, err
    assert err[False, 1.25e-4] > 30 * err[True, 1.25e-4], err


def test_cli_memory_with_located_steps(tmp_path):
    import json

    from hssv_casadi import cli

    rc = cli.main(["simulate", "--controller", "pp", "--actuators", "ideal", "--cavity-memory",
                   "--locate-switches", "--t-final", "0.2", "--out", str(tmp_path)])
    assert rc == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["cavity_memory"] is True and s["locate_switches"] is True
