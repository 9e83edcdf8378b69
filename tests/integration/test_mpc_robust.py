"""The robust MPC (control/mpc/mpc_robust.py, docs/mpc.md "Robust MPC"): the tightened
transom bound is the certified onset bound's; the scenario tree with one scenario is the
nominal RTI; non-anticipativity holds; in the depth change on a vehicle of the onset's worst
corner the nominal MPC has planing contact and the multi-stage MPC none; the CLI option."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.base.errors import ParameterError, SimulationDiverged
from hssv_casadi.cli import mpc_options as mpc_cli
from hssv_casadi.control import mpc
from hssv_casadi.control.mpc import mpc_ocp as O
from hssv_casadi.control.mpc.mpc_robust import (MultistageRtiSolver, certified_onset,
                                                default_scenarios)
from hssv_casadi.control.mpc.mpc_solvers import RtiSolver
from hssv_casadi.model.params import Params, Vehicle
from hssv_casadi.reproduction.robust_mpc_study import MANOEUVRE_X0, worst_corner

X_OFFSET = np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])


def test_tighten_sets_the_bound_from_the_certified_onset_and_the_default_is_unchanged():
    b = certified_onset(Vehicle(), 0.10)
    tight = mpc.make_controller(Params(), mpc.MpcOptions(robust="tighten", functions="symbolic"))
    assert tight.ocp.w_soft == 0.9 * b.lower
    nominal = mpc.make_controller(Params(), mpc.MpcOptions(functions="symbolic"))
    assert nominal.ocp.w_soft == O.W_SOFT_FRACTION * Vehicle().planing_onset_w
    with pytest.raises(ParameterError, match="transom_w_max"):
        mpc.MpcOptions(robust="tighten", transom_w_max=1.0)
    with pytest.raises(ParameterError, match="robust"):
        mpc.MpcOptions(robust="multistage", solver="ipopt")
    with pytest.raises(ParameterError, match="robust"):
        mpc.MpcOptions(robust="loose")


def test_one_scenario_is_the_nominal_rti_and_the_first_input_is_shared():
    ocp = O.build_ocp(Params(), N=8)
    guess = O.initial_guess(ocp, X_OFFSET)
    w_ref = RtiSolver(ocp).solve(X_OFFSET, guess).w
    one = MultistageRtiSolver([ocp]).solve(X_OFFSET, guess)
    assert one.ok
    # the same QP (one copy): PIQP at eps_abs 1e-8 on both
    assert np.max(np.abs(one.w - w_ref)) < 1e-7
    vs = default_scenarios(Vehicle())
    ocps = [ocp] + [O.build_ocp(dataclasses.replace(Params(), vehicle=v), N=8,
                                w_soft=ocp.w_soft) for v in vs[1:]]
    tree = MultistageRtiSolver(ocps).solve(X_OFFSET, guess)
    assert tree.ok and tree.w.size == 5 * ocp.nw
    v0 = tree.w.reshape(5, ocp.nw)[:, O.NX:O.NX + O.NV]
    assert np.max(np.abs(v0 - v0[0])) < 1e-7        # non-anticipativity (QP tolerance)
    # the scenarios differ after the first input (the tree is not one plan copied)
    assert np.max(np.abs(tree.w.reshape(5, ocp.nw)[:, -O.NX:] - tree.w[ocp.nw - O.NX:ocp.nw])) \
        > 1e-4


def _planing(plant, ctl, model):
    c = dataclasses.replace(ctl, loop_params=dataclasses.replace(ctl.loop_params,
                                                                 vehicle=plant.vehicle))
    try:
        res = mpc.simulate_mpc(plant, model=model, controller=c, x0=MANOEUVRE_X0, t_final=0.4)
    except SimulationDiverged as exc:
        return exc.partial.summary["time_in_planing_s"], True
    return res.summary["time_in_planing_s"], False


def test_nominal_planes_on_the_worst_corner_and_multistage_does_not(model):
    # a vehicle of the onset's worst corner (L, V, sigma) that is not one of the scenarios
    # (m, n, Cx0 nominal): the nominal MPC (predicting the nominal vehicle) drives it into
    # the cavity wall and it diverges; the scenario tree keeps it off the wall
    plant = Params(vehicle=worst_corner(Vehicle(), 0.10))
    nominal = mpc.make_controller(Params(), mpc.MpcOptions())
    t_nom, div_nom = _planing(plant, nominal, model)
    assert t_nom > 0.05 and div_nom
    ms = mpc.make_controller(Params(), mpc.MpcOptions(robust="multistage"))
    t_ms, div_ms = _planing(plant, ms, model)
    assert t_ms == 0.0 and not div_ms


def test_the_cli_option():
    import argparse
    p = argparse.ArgumentParser()
    p.add_argument("--controller", default="mpc")
    mpc_cli.add_arguments(p)
    assert mpc_cli.options(p.parse_args([])).robust is None
    assert mpc_cli.options(p.parse_args(["--mpc-robust", "tighten"])).robust == "tighten"
    assert mpc_cli.options(p.parse_args(["--mpc-robust", "multistage"])).robust == "multistage"
    with pytest.raises(SystemExit):
        p.parse_args(["--mpc-robust", "loose"])
