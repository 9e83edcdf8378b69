"""The worst-case search (docs/falsification.md): it finds the failing vehicle of a design
that fails at a corner of the +-10 % box, and its vectorised robustness is rtamt's.

The failing vehicle was found honestly before the test was written: the default LADRC
(limited servos, z0 = 5 cm, 2 s) diverges at 10 of the 64 corners of the box, among them
(m -10 %, L +10 %, n -10 %, V -10 %, sigma +10 %, Cx0 -10 %); the first test confirms by
direct simulation that it fails there and not at the nominal vehicle, then that the search
finds a failing vehicle within the budget, and that the vehicle it reports fails when
simulated again on the single-run path.
"""

from __future__ import annotations

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.base.errors import ParameterError
from hssv_casadi.control.mpc.mpc_loop import simulate_mpc
from hssv_casadi.studies import falsification as fz
from hssv_casadi.studies.falsification_rtamt import rtamt_robustness
from hssv_casadi.studies.falsification_spec import metrics_from_batch, robustness
from hssv_casadi.studies.monte_carlo import MC_PARAMETERS
from hssv_casadi.sweeps.editing import apply_sample

#: The corner where the default LADRC diverges (signs of the MC_PARAMETERS deviations).
CORNER = (-1, 1, -1, -1, 1, -1)
#: The search's run budget in the test: a sixth of what the plain Monte Carlo needs on
#: average at the measured 0.2-0.8 % failure fraction (one failure in 125-500 runs).
BUDGET = 240


@pytest.fixture(scope="module")
def ladrc():
    return fz.design_params("ladrc")


def corner_params(base, signs):
    nominal = np.array([getattr(base.vehicle, n.split(".")[1]) for n in MC_PARAMETERS])
    x0 = np.zeros(6)
    return apply_sample(base, x0, MC_PARAMETERS, nominal * (1 + 0.1 * np.array(signs)))[0]


def test_the_search_finds_the_failing_corner_within_its_budget(ladrc, model, batch_model):
    # the known failure, by direct simulation: diverges at the corner, not at nominal
    hc.simulate(ladrc, model=model, x0=(0.05, 0, 0, 0), t_final=2.0)
    with pytest.raises(hc.SimulationDiverged):
        hc.simulate(corner_params(ladrc, CORNER), model=model, x0=(0.05, 0, 0, 0),
                    t_final=2.0)
    space = fz.search_space(ladrc)
    out = fz.falsify(space, fz.parse_spec("divergence"),
                     fz.BatchEvaluator(model=batch_model), budget=BUDGET, seed=0,
                     design="ladrc")
    assert out.falsified and out.first_failure_run <= BUDGET
    assert out.n_runs == BUDGET and out.history[-1] == (BUDGET, out.worst_robustness)
    assert all(b >= a for (_, a), (_, b) in zip(out.history[1:], out.history))  # least so far
    # the worst vehicle is inside the box, and fails again on the single-run path
    assert all(lo <= v <= hi for v, lo, hi in zip(out.worst_values, space.low, space.high))
    worst, x0 = space.runs(np.array([out.worst_values]))
    with pytest.raises(hc.SimulationDiverged):
        hc.simulate(worst[0], model=model, x0=x0[0], t_final=2.0)
    # deterministic by seed: the first generations again
    again = fz.falsify(space, fz.parse_spec("divergence"),
                       fz.BatchEvaluator(model=batch_model), budget=18, seed=0)
    assert again.history == out.history[:2]


def test_the_vectorised_robustness_is_rtamts(ladrc, model, batch_model):
    # every part of the spec on four runs: nominal, a corner, a start with w0, a pulse; ideal
    # servos for one so that the servo part is not pinned at its limit
    spec = fz.parse_spec("all", w_divergence=50.0, settle_tol=0.02)
    runs = [ladrc, corner_params(ladrc, (1, 1, -1, 1, -1, 1)),
            hc.Params(K=hc.pole_placement_gain(), actuators=hc.Actuators(mode="ideal")),
            fz.search_space(ladrc, pulse=True).runs(np.array(
                [[2.1, 1.75, 0.52, 72.0, 0.031, 0.8, 15.0, 0.1, 0.05]]))[0][0]]
    x0 = np.array([[0.05, 0, 0, 0], [0.02, 0.3, 0, 0], [0.05, 0, 0, 0], [0.0, 0, 0, 0]])
    t_final = 0.3
    res = batch_model.run(runs, x0=x0, t_final=t_final, dt=1e-4, settling=False)
    rob = robustness(spec, metrics_from_batch(res, t_final))
    assert not res.diverged.any()
    specs = [spec] + [fz.Spec(parts=(k,), w_divergence=50.0, settle_tol=0.02)
                      for k in spec.parts]
    for i, p in enumerate(runs):
        sim = hc.simulate(p, model=model, x0=x0[i], t_final=t_final, dt=1e-4)
        for one in specs:   # the conjunction, and each part alone
            # same rows, same operations (the batch engine is bitwise the single run,
            # docs/batch.md); rtamt's min/max are exact and its predicate is the same IEEE
            # subtraction, so they agree to the rounding of that subtraction (|rho| < 20)
            want = rob["total"][i] if one is spec else rob[one.parts[0]][i]
            assert rtamt_robustness(one, sim, p) == pytest.approx(want, rel=0, abs=1e-12)
    # the runs are not trivial: the servo part of the ideal loop is violated, the settling
    # part is violated and satisfied among them
    assert rob["servo"][2] < 0 < rob["servo"][0]
    assert rob["settling"].min() < 0 < rob["settling"].max()


def test_the_baseline_and_the_interval(ladrc, batch_model):
    out = fz.monte_carlo_search(fz.search_space(ladrc), fz.parse_spec("default"),
                                fz.BatchEvaluator(model=batch_model), budget=20, batch=8,
                                seed=3)
    assert out.n_runs == 20 and [n for n, _ in out.history] == [8, 16, 20]
    # Clopper-Pearson: 0 of n gives [0, 1 - (alpha/2)^(1/n)]; k of n brackets k/n
    lo, hi = fz.failure_interval(0, 500)
    assert lo == 0.0 and hi == pytest.approx(1 - 0.025 ** (1 / 500), rel=1e-12)
    lo, hi = fz.failure_interval(2, 500)
    assert lo < 2 / 500 < hi
    with pytest.raises(ParameterError):
        fz.failure_interval(3, 2)
    with pytest.raises(ParameterError):
        fz.parse_spec("divergence,nope")
    with pytest.raises(ParameterError):
        fz.falsify(fz.search_space(ladrc), fz.parse_spec("default"), fz.BatchEvaluator(),
                   budget=0)


def test_the_mpc_is_searched_through_its_one_evaluation(model):
    # the MPC's evaluation (one simulate_mpc a run today) gives the metrics the robustness
    # reads: checked against rtamt on the MPC's own trajectory of the same run
    space = fz.search_space(fz.design_params("mpc"), starts=True)
    ev = fz.MpcEvaluator(t_final=0.1)
    out = fz.falsify(space, fz.parse_spec("all"), ev, budget=3, popsize=3, seed=1,
                     design="mpc")
    assert out.n_runs == 3 and ev.calls == 1
    params, x0 = space.runs(np.array([out.worst_values]))
    met, _ = fz.evaluate_mpc_runs(space.base, params, x0, t_final=0.1, model=model)
    assert robustness(fz.parse_spec("all"), met)["total"][0] == out.worst_robustness
    sim = simulate_mpc(params[0], controller=ev.controller_for(space.base, params[0]),
                          model=model, x0=x0[0], t_final=0.1)
    assert rtamt_robustness(fz.parse_spec("all"), sim, params[0]) == pytest.approx(
        out.worst_robustness, rel=0, abs=1e-12)
