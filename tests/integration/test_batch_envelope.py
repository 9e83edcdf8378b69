"""The batch engines along the flight envelope (docs/envelope.md §4-§5, docs/batch.md): the
cavity memory along a speed profile and the switch-located steps. Every trajectory's final state
and metrics are bit for bit those of the single run (``simulate`` with the same options, then
``summarize``), the vector widths bit for bit the scalar engine, threads change nothing, and
the combinations that are not built are refused by name before any work.

Tolerance: none (as tests/integration/test_batch.py): the batch calls the same generated steps with the
same arguments in the same order as the single-run loops, so a difference is a bug.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.control import controllers
from hssv_casadi.base.errors import ParameterError, SimulationDiverged
from hssv_casadi.model.profiles import KnotTable, Profile
from hssv_casadi.runtime.batch import load_batch

from test_batch import same_values

T_FINAL = 0.3
ACCEL = Profile(speed="0:60,0.15:95,0.3:95", sigma="0:0.03,0.2:0.034")
DECEL = Profile(speed="0:95,0.2:60")


@pytest.fixture(scope="module")
def batch():
    return load_batch()


def _single(model, params, x0, **kw):
    """(final state or the state that left the bounds, summary + diverged_at_s) of the single
    run, as hssv_casadi.scenarios.paper_runs.run reports them."""
    try:
        r = model.simulate(params, x0=x0, t_final=T_FINAL, **kw)
    except SimulationDiverged as exc:
        s = dict(exc.partial.summary) if exc.partial is not None else {}
        s["diverged_at_s"] = exc.time_s
        return np.array(list(exc.state.values())), s
    s = dict(r.summary)
    s["diverged_at_s"] = None
    return r.states[-1], s


def _assert_single_runs(res, model, params, x0, **kw):
    for i in range(len(params)):
        x_ref, s_ref = _single(model, params[i], x0[i], **kw)
        np.testing.assert_array_equal(res.x_final[i], x_ref, err_msg=f"run {i}")
        assert same_values(res.summary(i), s_ref), (i, res.summary(i), s_ref)


def _engines(batch):
    return ["scalar"] + [f"simd{w}" for w in (4, 8) if w <= batch.simd_width]


def _memory_cases(n=13):
    """13 runs (a block of 8 and a padded one): body lengths (so delays and tables) differ lane
    by lane, ideal and limited servos and the LADRC, most started in planing contact; the
    limited pole-placement runs start far out and diverge."""
    rng = np.random.default_rng(11)
    K = controllers.pole_placement_gain()
    lad = controllers.ladrc()
    params = []
    for i in range(n):
        veh = hc.Vehicle(L=float(rng.uniform(1.7, 1.9)))
        if i % 4 == 3:
            params.append(lad.params(hc.Params(vehicle=veh)))
        else:
            params.append(hc.Params(K=K, vehicle=veh,
                                    actuators=hc.Actuators(mode="limited" if i % 4 == 1
                                                           else "ideal")))
    x0 = np.zeros((n, 4))
    x0[:, 0] = 0.05
    x0[:, 1] = rng.uniform(1.5, 2.5, size=n)
    x0[::5, 1] = 0.0   # and some out of contact
    x0[1::4] = [0.3, 3.0, 3.0, 0.05]   # the limited runs from far out: they diverge
    return params, x0


@pytest.mark.parametrize("profile", [ACCEL, DECEL], ids=["accelerate", "decelerate"])
def test_memory_along_a_profile_equals_single_runs(batch, model, profile):
    params, x0 = _memory_cases()
    res = {e: batch.run(params, x0=x0, t_final=T_FINAL, engine=e, profile=profile,
                        cavity_memory=True) for e in _engines(batch)}
    for e in res:
        np.testing.assert_array_equal(res[e].x_final, res["scalar"].x_final, err_msg=e)
        np.testing.assert_array_equal(res[e].raw, res["scalar"].raw, err_msg=e)
    r = res["scalar"]
    assert r.diverged.any() and not r.diverged.all()      # both kinds are exercised
    assert (r.metric("n_planing") > 0).sum() >= 6         # and the memory acts (contact)
    _assert_single_runs(r, model, params, x0, profile=profile, cavity_memory=True)
    two = batch.run(params, x0=x0, t_final=T_FINAL, profile=profile, cavity_memory=True,
                    threads=2)
    np.testing.assert_array_equal(two.raw, r.raw)
    # the memory and the profile both matter: neither the memoryless profile run nor the
    # constant-speed memory gives these numbers
    ok = ~r.diverged
    for other in (batch.run(params, x0=x0, t_final=T_FINAL, profile=profile),
                  batch.run(params, x0=x0, t_final=T_FINAL, cavity_memory=True)):
        assert not np.array_equal(other.x_final[ok], r.x_final[ok])


def test_memory_along_scheduled_tables_equals_single_runs(batch, model):
    """One KnotTable a run (as the scheduled controllers give): each lane its own table."""
    params, x0 = _memory_cases(5)
    tables = []
    for i, p in enumerate(params):
        v1 = 60.0 + 8.0 * i
        ps = [dataclasses.replace(p, vehicle=dataclasses.replace(p.vehicle, V=v))
              for v in (v1, 95.0, 80.0)]
        tables.append(KnotTable(times=(0.0, 0.1, 0.25), params=tuple(ps)))
    res = {e: batch.run(None, x0=x0, t_final=T_FINAL, engine=e, profile=tables,
                        cavity_memory=True) for e in _engines(batch)}
    for e in res:
        np.testing.assert_array_equal(res[e].raw, res["scalar"].raw, err_msg=e)
    for i in (0, 2, 4):
        x_ref, s_ref = _single(model, tables[i].params[0], x0[i], profile=tables[i],
                               cavity_memory=True)
        np.testing.assert_array_equal(res["scalar"].x_final[i], x_ref)
        assert same_values(res["scalar"].summary(i), s_ref)


def _located_cases():
    """Runs with every kind of switch: planing contact (ideal servos started in it), the pulse's
    jumps and the clips (LADRC-depth with limited servos), a reference step, runs that diverge
    (limited pole placement from large states), and a run that crosses nothing."""
    K = controllers.pole_placement_gain()
    lad = controllers.ladrc()
    pulse = hc.Disturbance(amplitude=30.0, start=0.1, width=0.05)
    step = hc.Reference(step=0.05, step_time=0.12)
    params = [
        hc.Params(K=K, actuators=hc.Actuators(mode="ideal")),                    # contact
        lad.params(hc.Params(disturbance=pulse)),                                 # jumps, clips
        lad.params(hc.Params(reference=step)),                                    # a step
        hc.Params(K=K, actuators=hc.Actuators(mode="limited")),                   # diverges
        hc.Params(K=K, actuators=hc.Actuators(mode="ideal"), disturbance=pulse),  # jumps
        hc.Params(K=K, actuators=hc.Actuators(mode="ideal")),                     # nothing
        hc.Params(K=K, actuators=hc.Actuators(mode="no_lag"), reference=step),
    ]
    x0 = np.array([[0.05, 2.2, 0, 0], [0.05, 0, 0, 0], [0.0, 0.5, 0, 0], [0.05, 2.0, 0.5, 0],
                   [0.02, 1.8, 0, 0], [0.001, 0, 0, 0], [0.02, 0.3, 0, 0]])
    return params, x0


def test_located_equals_single_runs(batch, model):
    params, x0 = _located_cases()
    n = len(params)
    # twice over: a full block of 8 and a padded one, each run in two different lanes
    res = {e: batch.run(params * 2, x0=np.vstack([x0, x0]), t_final=T_FINAL, engine=e,
                        locate_switches=True) for e in _engines(batch)}
    for e in res:
        np.testing.assert_array_equal(res[e].x_final, res["scalar"].x_final, err_msg=e)
        np.testing.assert_array_equal(res[e].raw, res["scalar"].raw, err_msg=e)
    r = res["scalar"]
    np.testing.assert_array_equal(r.raw[:n], r.raw[n:])
    assert r.diverged.any() and not r.diverged.all()
    _assert_single_runs(r, model, params, x0, locate_switches=True)
    # a block of one servo mode takes the vector step specialised for it
    ideal = [0, 4, 5]
    for e in res:
        one = batch.run([params[i] for i in ideal], x0=x0[ideal], t_final=T_FINAL, engine=e,
                        locate_switches=True)
        np.testing.assert_array_equal(one.raw, r.raw[ideal], err_msg=e)
    for kw in (dict(threads=2), dict(settling=False)):
        other = batch.run(params, x0=x0, t_final=T_FINAL, locate_switches=True, **kw)
        np.testing.assert_array_equal(other.x_final, r.x_final[:n], err_msg=str(kw))
        same = slice(None, -1) if "settling" in kw else slice(None)
        np.testing.assert_array_equal(other.raw[:, same], r.raw[:n, same], err_msg=str(kw))
    # the steps were split where something was crossed, and only there
    plain = batch.run(params, x0=x0, t_final=T_FINAL)
    moved = np.any(plain.x_final != r.x_final[:n], axis=1)
    assert moved[[0, 1, 2, 4]].all() and not moved[5], moved
    # a constant profile runs the constant-parameter engine, located too
    flat = batch.run(params[:3], x0=x0[:3], t_final=T_FINAL, locate_switches=True,
                     profile=Profile(speed="0:75"))
    np.testing.assert_array_equal(flat.raw, r.raw[:3])
    traj = r.trajectory(1)            # re-simulated with the same options
    np.testing.assert_array_equal(traj.states[-1], r.x_final[1])


def test_envelope_combinations_not_built_are_refused_by_name(batch, monkeypatch):
    p = hc.Params(K=controllers.pole_placement_gain(), actuators=hc.Actuators(mode="ideal"))
    with pytest.raises(ParameterError, match="locate_switches.*varying profile"):
        batch.run(p, t_final=0.1, locate_switches=True, profile=ACCEL)
    with pytest.raises(ParameterError, match="cavity_memory.*locate_switches"):
        batch.run(p, t_final=0.1, locate_switches=True, cavity_memory=True)
    with pytest.raises(ParameterError, match="locate_switches"):
        batch.run(p, t_final=0.1, locate_switches="yes")
    # memory along a profile: one body length a table, every delay above dt
    longer = dataclasses.replace(p, vehicle=hc.Vehicle(L=1.9))
    with pytest.raises(ParameterError, match=r"profile\[0\].*varying L"):
        batch.run(None, t_final=0.1, cavity_memory=True,
                  profile=[KnotTable(times=(0.0, 0.05), params=(p, longer))])
    with pytest.raises(ParameterError, match="cavity delay"):
        # 900 m/s at the end: L/V = 2.0 ms, below the step
        batch.run(p, t_final=0.1, dt=2.5e-3, cavity_memory=True,
                  profile=Profile(speed="0:75,0.05:900"))
    monkeypatch.setenv("HSSV_MEMORY_BUDGET", "4096")
    with pytest.raises(ParameterError, match="cavity history within the memory budget"):
        batch.run([p] * 4, t_final=0.1, cavity_memory=True, profile=ACCEL, threads=2)


def test_constant_profile_flies_its_own_speed(batch, model):
    """A constant profile runs the constant-parameter engine on the profile's values, as the
    single run does (before, the batch flew the Params' own V: 80 m/s here, not 75)."""
    p = hc.Params(K=controllers.pole_placement_gain(), actuators=hc.Actuators(mode="ideal"),
                  vehicle=hc.Vehicle(V=80.0))
    x0 = np.array([[0.05, 0.0, 0.0, 0.0], [0.02, 2.0, 0.0, 0.0]])
    flat = Profile(speed="0:75", sigma="0:0.031")
    for kw in ({}, {"cavity_memory": True}, {"locate_switches": True}):
        res = batch.run([p, p], x0=x0, t_final=T_FINAL, profile=flat, **kw)
        _assert_single_runs(res, model, [p, p], x0, profile=flat, **kw)
        at_75 = batch.run(dataclasses.replace(p, vehicle=hc.Vehicle(V=75.0, sigma=0.031)),
                          x0=x0, t_final=T_FINAL, **kw)
        np.testing.assert_array_equal(res.raw, at_75.raw)
