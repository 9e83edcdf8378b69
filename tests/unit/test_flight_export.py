"""The exporter's refusals and what it writes (hssv_casadi.flight; docs/flight-code.md), and
the sampled designs' discrete observers. No compiler here: tests/integration/test_flight.py
builds and flies the C."""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest

from hssv_casadi.base.errors import ParameterError
from hssv_casadi.control import controllers as cc
from hssv_casadi.flight import sampled_designs as sd
from hssv_casadi.flight.export import Block, c_double, export_controller, generated_code


def _fn(names_in=("y", "r", "xhat", "pc"), names_out=("u", "xhat_next"), nr=2, nu=2):
    y, r, xh, pc = ca.SX.sym("y", 3), ca.SX.sym("r", nr), ca.SX.sym("xhat", 2), ca.SX.sym("pc", 4)
    u = ca.vertcat(pc[0] * y[0] + r[0], pc[1] * xh[0])[:nu]
    return ca.Function("hssv_ctrl_test", [y, r, xh, pc], [u, pc[2:4] * xh],
                       list(names_in), list(names_out))


BLOCKS = (Block("k", np.array([1.0, 2.0]), "gains"), Block("lim", np.array([[0.1, 0.2]]),
                                                            "limits", 0.0, 1.0))


@pytest.mark.parametrize("kwargs, field", [
    ({"fn": _fn(names_in=("y", "ref", "xhat", "pc"))}, "interface"),
    ({"fn": _fn(names_out=("cmd", "xhat_next"))}, "interface"),
    ({"fn": _fn(nr=3)}, "sizes of r and u"),
    ({"fn": _fn(nu=1)}, "sizes of r and u"),
    ({"params": BLOCKS[:1]}, "params size"),
    ({"params": (BLOCKS[0], Block("k", np.zeros(2), ""))}, "block name"),
    ({"params": (BLOCKS[0], Block("lim", np.array([0.1, np.nan]), ""))}, "parameter block lim"),
    ({"params": (BLOCKS[0], Block("lim", np.array([0.1, 2.0]), "", 0.0, 1.0))},
     "parameter block lim"),
    ({"params": (BLOCKS[0], Block("2x", np.zeros(2), ""))}, "block name"),
    ({"prefix": "Hssv_"}, "prefix"), ({"prefix": "hssv"}, "prefix"),
    ({"prefix": "h" * 40 + "_"}, "prefix"),
    ({"xhat0": [0.0]}, "xhat0"), ({"xhat0": [0.0, np.inf]}, "xhat0"),
    ({"period": 0.0}, "period"), ({"period": 1}, "period"),
])
def test_the_exporter_refuses_before_writing(tmp_path, kwargs, field):
    args = {"fn": _fn(), "params": BLOCKS, "prefix": "t_", "xhat0": None, "period": 1e-3,
            **kwargs}
    out = tmp_path / "out"
    with pytest.raises(ParameterError, match=field):
        export_controller(args["fn"], args["params"], out, args["prefix"],
                          xhat0=args["xhat0"], period=args["period"])
    assert not out.exists()


def test_the_header_sizes_come_from_the_function(tmp_path):
    fn = _fn()
    res = export_controller(fn, BLOCKS, tmp_path, "t_", xhat0=[1.0, 2.0], period=2e-3)
    h = (tmp_path / "hssv_controller.h").read_text()
    _, sizes = generated_code(fn, "t_")
    assert res.sizes["sz_w"] == sizes["sz_w"] == fn.sz_w()
    for macro, value in (("NY", 3), ("NX", 2), ("NP", 4), ("SZ_ARG", fn.sz_arg()),
                         ("SZ_RES", fn.sz_res()), ("SZ_W", fn.sz_w())):
        assert f"#define T_{macro} {value}\n" in h
    assert "double k[2];" in h and "double lim[2];" in h
    assert f"double w[{max(fn.sz_w(), 1)}];" in h and "#define T_PERIOD 0.002" in h
    c = (tmp_path / "hssv_controller.c").read_text()
    # the generated body is present under the prefix; nothing allocates or prints
    assert "int t_eval(const casadi_real** arg" in c
    for word in ("malloc", "free(", "printf", "exit(", "stdio"):
        assert word not in c
    meta = json.loads((tmp_path / "export.json").read_text())
    assert meta["pc"] == [1.0, 2.0, 0.1, 0.2] and meta["xhat0"] == [1.0, 2.0]


def test_c_literals_read_back_to_the_same_double():
    rng = np.random.default_rng(0)
    for v in np.concatenate([rng.normal(size=50) * 10.0 ** rng.integers(-300, 300, 50),
                             [0.0, -0.0, 1.0, 5e-324, 1.7976931348623157e308]]):
        assert float(c_double(v)) == v
    with pytest.raises(ParameterError):
        c_double(float("nan"))


def test_the_discrete_leso_places_its_poles():
    Ts, wo = 1e-3, 8.0
    Phi, Gam, Ld = sd._leso(2, 10.0, wo, Ts)
    C = np.array([[1.0, 0.0, 0.0]])
    # the characteristic polynomial's coefficients (a triple root's eigenvalues are only
    # accurate to eps^(1/3)); coefficients of order 1, rounding ~1e-15 each
    assert np.allclose(np.poly(Phi - np.outer(Ld, C)), np.poly([np.exp(-wo * Ts)] * 3),
                       rtol=0, atol=1e-12)
    # the zero-order hold of the chain of integrators with b on the second row
    assert np.allclose(Gam, [10.0 * Ts ** 2 / 2, 10.0 * Ts, 0.0], rtol=1e-12, atol=0)


def test_the_kalman_filter_is_stable_and_the_period_is_checked():
    d = sd.sampled_design(cc.by_name("lqr-rate"))
    Ad, _, _, _ = sd._model(cc.by_name("lqr-rate").params(), d.period)
    M = np.reshape(next(b.values for b in d.blocks if b.name == "M"), (6, 5))
    assert np.max(np.abs(np.linalg.eigvals(Ad @ (np.eye(6) - M @ d.measure)))) < 1.0
    with pytest.raises(ParameterError, match="period"):
        sd.sampled_design(cc.by_name("lqr-rate"), period=1.0)
