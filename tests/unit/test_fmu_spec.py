"""The FMUs' variables (hssv_casadi.flight.fmu.fmu2_spec): start values, units, refusals;
no compiler needed (tests/integration/test_fmu.py builds and flies the FMUs)."""

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.base import vectors as layout
from hssv_casadi.base.errors import ParameterError
from hssv_casadi.control import controllers
from hssv_casadi.flight.fmu import PLANT_PARAMS, fmu2_spec, param_unit, unit_exponents, unit_name
from hssv_casadi.model.functions import PLANT_INPUTS
from hssv_casadi.model.params import RAW_ENTRY_RULES, check_vectors


@pytest.mark.parametrize("unit, exps, name", [
    ("m/s^2", {"m": 1, "s": -2}, "m/s^2"), ("kg/m^3", {"kg": 1, "m": -3}, "kg/m^3"),
    ("rad/s", {"rad": 1, "s": -1}, "rad/s"), ("N", {"kg": 1, "m": 1, "s": -2}, "kg.m/s^2"),
    ("1/s", {"s": -1}, "1/s"), ("-", None, None)])
def test_units_to_si_base_exponents(unit, exps, name):
    assert unit_exponents(unit) == exps
    assert unit_name(exps) == name


def test_gain_units_are_rad_per_state_unit():
    p = hc.Params()
    got = [param_unit(f"K[0,{j}]", p) for j in range(len(layout.FEEDBACK_STATES))]
    assert got == ["rad/m", "s.rad/m", "s", None, None, None]
    assert param_unit("rho", p) == "kg/m^3" and param_unit("x_ref[w]", p) == "m/s"


def test_closed_loop_spec_exposes_every_raw_parameter_with_its_exact_value():
    params = controllers.by_name("ladrc").params(hc.Params())
    spec = fmu2_spec("closed-loop", params, (0.05, 0, 0, 0))
    by_name = {v.name: v for v in spec.variables}
    for name, value in zip(layout.param_names(), params.to_vector()):
        assert by_name[name].start == float(value) and by_name[name].causality == "parameter"
    assert [v.name for v in spec.variables[:spec.n_states]] == list(layout.cl_states(2))
    assert by_name["x0_z"].start == 0.05 and by_name["x0_zhat3"].start == 0.0
    assert by_name["dt"].start == 1e-4 and not any(v.causality == "input"
                                                   for v in spec.variables)
    # the LESO's states carry the units of its output Y = z and its derivatives
    assert by_name["zhat2"].unit == "m/s" and by_name["zhat3"].unit == "m/s^2"


def test_plant_spec_inputs_and_parameters():
    spec = fmu2_spec("plant", hc.Params(), (0.0,) * 6)
    assert [v.name for v in spec.variables if v.causality == "input"] == list(PLANT_INPUTS)
    params = [v.name for v in spec.variables if v.causality == "parameter"]
    assert params == [f"x0_{s}" for s in layout.FEEDBACK_STATES] + list(PLANT_PARAMS) + ["dt"]
    rates = [v for v in spec.variables if v.feedthrough]
    assert {v.name for v in rates} == {"delta_c_rate", "delta_f_rate", "delta_c_rate_demand",
                                       "delta_f_rate_demand"}
    assert np.array_equal(spec.p_default, hc.Params().to_vector())


@pytest.mark.parametrize("kind, params, x0, dt, match", [
    ("model", hc.Params(), None, 1e-4, "kind"),
    ("plant", hc.Params(actuators=hc.Actuators(mode="no_lag")), None, 1e-4, "no_lag"),
    ("plant", hc.Params(), (0.0,) * 5, 1e-4, "x0"),
    ("closed-loop", hc.Params(), (np.nan, 0, 0, 0), 1e-4, "x0"),
    ("closed-loop", hc.Params(), None, 0.1, "dt"),
    ("closed-loop", hc.Params(), None, -1e-4, "dt"),
])
def test_spec_refuses_before_any_work(kind, params, x0, dt, match):
    with pytest.raises(ParameterError, match=match):
        fmu2_spec(kind, params, x0, dt)


#: A value each rule refuses.
BREAKS = {"nonnegative": -1.0, "positive": 0.0, "flag": 0.5, "sign": 0.5, "nonzero": 0.0}


def test_the_rules_the_fmus_c_checks_are_check_vectors_own():
    """The FMUs' C refuses a raw entry by RAW_ENTRY_RULES: each rule's entries are refused by
    check_vectors (the Python paths' check) with a value that breaks the rule."""
    names = layout.param_names()
    base = controllers.by_name("ladrc").params(hc.Params()).to_vector()
    check_vectors(base[None, :])
    for rule, entries in RAW_ENTRY_RULES.items():
        for n in entries:
            p = base.copy()
            p[names.index(n)] = BREAKS[rule]
            with pytest.raises(ParameterError, match=n.replace("[", r"\[")):
                check_vectors(p[None, :])
