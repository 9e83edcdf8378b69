"""The derivation along a profile, split (codegen/generate.py DERIVE_SPLITS; docs/envelope.md
§1): what depends only on the entries a table holds fixed once a run
(``hssv_derive_pre_<split>``), the rest at every stage time (``hssv_derive_at_<split>``, the
computed entries only; the others are a raw entry copied or fixed along the table). Compiled,
it must give bit for bit what ``hssv_derive`` gives, for every speed (and sigma) a table can
move to; and the loops that pick a split (or not: a table that moves a vehicle constant) stay
bit for bit the single run in both batch engines.

Tolerance: none. The split performs the same operations on the same values.
"""

from __future__ import annotations

import ctypes
import dataclasses
import re

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.control import controllers
from hssv_casadi.base import vectors as layout
from hssv_casadi.control.controllers import pole_placement_gain
from hssv_casadi.model.profiles import KnotTable
from hssv_casadi.runtime.batch import load_batch

from test_batch import same_values

T_FINAL = 0.2


@pytest.fixture(scope="module")
def model():
    return hc.load_compiled()


def _config(directory) -> dict:
    text = (directory / "hssv_config.h").read_text()
    return {m.group(1): m.group(2).strip() for m in
            re.finditer(r"^#define (HSSV_SPLIT_\w+) (.*)$", text, re.M)}


def _ints(v: str) -> list[int]:
    return [int(x) for x in v.strip("{}").split(",") if x.strip()]


def _call(lib, name, inputs, n_out):
    """One generated function, inputs as float64 arrays, one output of n_out."""
    f = getattr(lib, name)
    sz = [ctypes.c_longlong() for _ in range(4)]
    getattr(lib, name + "_work")(*[ctypes.byref(s) for s in sz])
    arg = (ctypes.c_void_p * max(sz[0].value, len(inputs)))()
    for i, a in enumerate(inputs):
        arg[i] = a.ctypes.data
    out = np.zeros(n_out)
    res = (ctypes.c_void_p * max(sz[1].value, 1))()
    res[0] = out.ctypes.data
    iw = (ctypes.c_longlong * max(sz[2].value, 1))()
    w = (ctypes.c_double * max(sz[3].value, 1))()
    assert f(arg, res, iw, w, 0) == 0
    return out


@pytest.mark.parametrize("split,moving", [("v", ("V",)), ("speed", ("V",)),
                                          ("flow", ("V", "sigma"))])
def test_split_derivation_is_hssv_derive_bit_for_bit(model, split, moving):
    lib = ctypes.CDLL(str(model.directory / "libhssv.so"))
    cfg = _config(model.directory)
    u = split.upper()
    comp = _ints(cfg[f"HSSV_SPLIT_{u}_COMP"])
    pass_pd, pass_p = _ints(cfg[f"HSSV_SPLIT_{u}_PASS_PD"]), _ints(cfg[f"HSSV_SPLIT_{u}_PASS_P"])
    fixed = _ints(cfg[f"HSSV_SPLIT_{u}_FIXED"])
    names = layout.param_names()
    assert not {names.index(n) for n in moving} & set(fixed)
    n_aux = int(cfg[f"HSSV_SPLIT_{u}_NAUX"])
    rng = np.random.default_rng(19)
    for base in (hc.Params(K=pole_placement_gain()), controllers.ladrc().params()):
        p0 = base.to_vector()
        full0 = _call(lib, "hssv_derive", [p0], 76)
        aux = _call(lib, f"hssv_derive_pre_{split}", [p0], n_aux)
        for _ in range(300):
            p = p0.copy()
            p[names.index("V")] = rng.uniform(40.0, 120.0)
            if "sigma" in moving:
                p[names.index("sigma")] = p0[names.index("sigma")] * rng.uniform(0.9, 1.1)
            full = _call(lib, "hssv_derive", [p], 76)
            got = full0.copy()                      # the entries fixed along the table
            got[comp] = _call(lib, f"hssv_derive_at_{split}", [p, aux], len(comp))
            got[pass_pd] = p[pass_p]                # the raw entries copied
            assert got.tobytes() == full.tobytes(), (split, p[names.index("V")])


def _single(model, table, x0):
    r = model.simulate(table.params[0], x0=x0, t_final=T_FINAL, profile=table)
    s = dict(r.summary)
    s["diverged_at_s"] = None
    return r.states[-1], s


@pytest.mark.parametrize("moves", ["speed", "speed+b", "speed+sigma", "mass"])
def test_each_split_and_none_batch_is_single_run(model, moves):
    """A table that moves the speed (split "v"), the speed and the LADRC's b ("speed"), the
    speed and sigma ("flow"), or a vehicle constant too (the mass: no split, the full
    derivation): the batch engines are bit for bit the single run."""
    batch = load_batch()
    base = hc.Params(K=pole_placement_gain(), actuators=hc.Actuators(mode="ideal"))
    if moves == "speed+b":
        base = controllers.ladrc().params()
    tables, x0 = [], []
    for i, v in enumerate(np.linspace(68.0, 82.0, 6)):
        a = dataclasses.replace(base, vehicle=dataclasses.replace(base.vehicle, V=float(v)))
        veh = dict(V=1.15 * v)
        if moves in ("speed+sigma", "mass"):
            veh["sigma"] = 1.05 * base.vehicle.sigma
        if moves == "mass":
            veh["m"] = 1.02 * base.vehicle.m
        b = dataclasses.replace(a, vehicle=dataclasses.replace(a.vehicle, **veh))
        if moves == "speed+b":
            b = dataclasses.replace(b, ladrc=dataclasses.replace(b.ladrc, b=1.1 * b.ladrc.b))
        tables.append(KnotTable((0.0, T_FINAL / 2), (a, b)))
        x0.append((0.01 * i, 0.0, 0.0, 0.0))
    refs = [_single(model, t, x) for t, x in zip(tables, x0)]
    engines = ["scalar"] + [f"simd{w}" for w in (4, 8) if w <= batch.simd_width]
    for e in engines:
        res = batch.run(None, np.array(x0), t_final=T_FINAL, profile=tables, engine=e)
        for i, (x_ref, s_ref) in enumerate(refs):
            np.testing.assert_array_equal(res.x_final[i], x_ref, err_msg=f"{e} run {i}")
            assert same_values(res.summary(i), s_ref), (e, i, res.summary(i), s_ref)
