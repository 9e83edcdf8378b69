"""The compiled library agrees with the symbolic graph, and the C loop with the step."""

import dataclasses

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.base import vectors as layout
from hssv_casadi.codegen import identity as codegen_info
from hssv_casadi.model.functions import build


def random_params(rng) -> np.ndarray:
    """A raw parameter vector near the defaults, with every option switched at random."""
    K = rng.normal(size=(2, 6)) * [1, 1, 1, 10, 0.1, 0.1]
    params = hc.Params(
        vehicle=hc.Vehicle(V=rng.uniform(60, 90), sigma=rng.uniform(0.025, 0.035),
                           convention=str(rng.choice(["consistent", "published"]))),
        actuators=hc.Actuators(mode=str(rng.choice(["limited", "ideal"])),
                               delta_max=rng.uniform(0.05, 0.4), rate_max=rng.uniform(1, 20)),
        K=K,
        ladrc=hc.Ladrc(enabled=bool(rng.integers(2)), b=rng.uniform(1, 20),
                       omega_c=rng.uniform(1, 10), omega_o=rng.uniform(2, 20),
                       output_row=rng.normal(size=6), input_row=rng.normal(size=2)),
        reference=hc.Reference(step=rng.normal(), step_time=rng.uniform(0, 1),
                               sin_amp=rng.normal(), sin_omega=rng.uniform(0, 10)),
        disturbance=hc.Disturbance(amplitude=rng.normal(), start=rng.uniform(0, 1),
                                   width=rng.uniform(0, 0.5)),
        delta_ff=0.05 * rng.normal(size=2),
        x_ref=rng.normal(size=6) * [0.5, 0.5, 0.1, 0.05, 0.05, 0.05],
    )
    return params.to_vector()


def random_input(f, i, rng, p):
    name = f.name_in(i)
    shape = f.size_in(i)
    if name == "p":
        return p
    if name in ("pd", "pd0", "pd_half", "pd1"):
        return np.array(build()["hssv_derive"](p)).ravel()
    if name in ("dt",):
        return 1e-3
    if name.startswith("z_delayed"):
        return rng.normal() * 0.05
    if name in ("t", "t0"):
        return rng.uniform(0, 2)
    scale = {"w": 4.0}.get(name, 1.0)
    return rng.normal(size=shape) * scale


@pytest.mark.parametrize("name", codegen_info.EXPORTED)
def test_compiled_equals_symbolic(model, rng, name):
    sym = build(model.options)[name]
    ext = model.functions[name]
    assert ext.n_in() == sym.n_in() and ext.n_out() == sym.n_out()
    worst = 0.0
    for _ in range(20):
        p = random_params(rng)
        args = [random_input(sym, i, rng, p) for i in range(sym.n_in())]
        a = sym(*args)
        b = ext(*args)
        a = a if isinstance(a, (list, tuple)) else [a]
        b = b if isinstance(b, (list, tuple)) else [b]
        for x, y in zip(a, b):
            x, y = np.array(x), np.array(y)
            assert np.all(np.isfinite(x))
            scale = np.maximum(np.abs(x), 1.0)
            worst = max(worst, float(np.max(np.abs(x - y) / scale)))
    assert worst <= 1e-12, f"{name}: largest relative difference {worst:.3g}"


def test_c_loop_equals_stepping_the_graph(model, rng, pp_gain):
    params = hc.Params(K=pp_gain, ladrc=hc.Ladrc(enabled=True, output_row=[1, 0, 0, 0, 0, 0]),
                       disturbance=hc.Disturbance(amplitude=5.0, start=0.002, width=0.003))
    p = params.to_vector()
    step = build(model.options)["hssv_step"]
    x = np.zeros(model.nx)
    x[:4] = [0.05, 2.5, 0.1, 0.01]   # starts in planing contact
    dt, n = 1e-4, 60
    raw = model.run_raw(x, p, t0=0.0, dt=dt, n_steps=n, record_every=1,
                        bound=np.full(model.nx, 1e9))
    assert raw.status == 0
    for k in range(n):
        xn, sig = step(x, k * dt, dt, p)
        np.testing.assert_allclose(raw.x[k], x, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(raw.signals[k], np.array(sig).ravel(), rtol=1e-12, atol=1e-12)
        x = np.array(xn).ravel()
    np.testing.assert_allclose(raw.x[n], x, rtol=1e-12, atol=1e-15)


def test_sim_chunk_equals_repeated_steps(model, rng):
    fns = build(model.options)
    p = random_params(rng)
    x0 = rng.normal(size=model.nx) * 0.1
    X, S = fns["hssv_sim"](x0, 0.1, 1e-4, p)
    x = x0
    for k in range(model.options.sim_chunk):
        x, sig = fns["hssv_step"](x, 0.1 + k * 1e-4, 1e-4, p)
        np.testing.assert_allclose(np.array(S)[:, k], np.array(sig).ravel(), rtol=1e-12,
                                   atol=1e-14)
    np.testing.assert_allclose(np.array(X)[:, -1], np.array(x).ravel(), rtol=1e-12, atol=1e-14)


def test_jacobians_against_central_differences(rng, pp_gain):
    fns = build()
    for _ in range(10):
        p = random_params(rng)
        # away from the switches: w well inside planing contact, commands inside the limits
        x = np.concatenate([[0.01, rng.uniform(2.2, 4.0), 0.1 * rng.normal(), 0.01],
                            0.01 * rng.normal(size=2), 0.01 * rng.normal(size=3)])
        v = rng.normal(size=3) * 0.1
        t = 0.5
        A, B = (np.array(m) for m in fns["hssv_cl_jac"](x, v, t, p))
        xdot = fns["hssv_cl_rhs"]
        for M, arg, vec in ((A, 0, x), (B, 1, v)):
            for j in range(vec.size):
                h = 1e-6 * max(1.0, abs(vec[j]))
                e = np.zeros_like(vec)
                e[j] = h
                args_p = [x, v, t, p]
                args_m = [x, v, t, p]
                args_p[arg] = vec + e
                args_m[arg] = vec - e
                fd = (np.array(xdot(*args_p)[0]) - np.array(xdot(*args_m)[0])).ravel() / (2 * h)
                scale = np.maximum(np.abs(M[:, j]), 1.0)
                assert np.max(np.abs(fd - M[:, j]) / scale) < 1e-6
        # the plant Jacobian too
        xp, u = x[:4], rng.normal(size=2) * 0.05
        Ap, Bp = (np.array(m) for m in fns["hssv_plant_jac"](xp, u, p))
        f = fns["hssv_plant_rhs"]
        for j in range(4):
            e = np.zeros(4)
            e[j] = 1e-6
            fd = (np.array(f(xp + e, u, p)) - np.array(f(xp - e, u, p))).ravel() / 2e-6
            assert np.max(np.abs(fd - Ap[:, j]) / np.maximum(np.abs(Ap[:, j]), 1)) < 1e-6
        for j in range(2):
            e = np.zeros(2)
            e[j] = 1e-7
            fd = (np.array(f(xp, u + e, p)) - np.array(f(xp, u - e, p))).ravel() / 2e-7
            assert np.max(np.abs(fd - Bp[:, j]) / np.maximum(np.abs(Bp[:, j]), 1)) < 1e-6


def test_manifest_describes_functions(model):
    m = model.manifest
    assert m["param_names"] == list(layout.param_names())
    assert m["signals"] == list(layout.SIGNALS)
    assert set(m["functions"]) == set(codegen_info.EXPORTED)
    assert m["functions"]["hssv_plant_rhs"]["inputs"][0] == {"name": "x", "shape": [4, 1]}


def test_independent_python_implementation_agrees(rng):
    """The graph against a closed loop written separately in plain Python (docs/model.md)."""
    from hssv_casadi.model.reference_python import PythonClosedLoop

    rhs = build()["hssv_cl_rhs"]
    for _ in range(30):
        p = random_params(rng)
        # rebuild the Params that random_params made, from the same draws
        params = _params_from_vector(p)
        ref = PythonClosedLoop(params)
        x = np.concatenate([[0.01, rng.uniform(-4, 4), rng.normal(), 0.05 * rng.normal()],
                            0.1 * rng.normal(size=2), rng.normal(size=3)])
        t = rng.uniform(0, 2)
        a = np.array(rhs(x, np.zeros(3), t, p)[0]).ravel()
        b = np.array(ref.rhs(list(x), t))
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-9)


def _params_from_vector(p):
    names = layout.param_names()
    q = dict(zip(names, p))
    conv = "consistent" if q["s"] > 0 else "published"
    mode = "limited" if q["limits_on"] else ("ideal" if q["lag_on"] else "no_lag")
    K = np.array([q[f"K[{i},{j}]"] for i in range(2) for j in range(6)]).reshape(2, 6)
    return hc.Params(
        vehicle=hc.Vehicle(**{k: q[k] for k in ("g", "m", "L", "n", "Rn", "R", "V", "sigma",
                                                 "Cx0", "rho")}, convention=conv),
        actuators=hc.Actuators(mode=mode, omega=q["omega_a"], delta_max=q["delta_max"],
                               rate_max=q["rate_max"]),
        K=K,
        ladrc=hc.Ladrc(enabled=bool(q["ladrc_on"]), b=q["b"], omega_c=q["omega_c"],
                       omega_o=q["omega_o"],
                       output_row=[q[f"c_y[{s}]"] for s in layout.FEEDBACK_STATES],
                       input_row=[q[f"g_u[{u}]"] for u in layout.INPUTS]),
        reference=hc.Reference(step=q["r_step"], step_time=q["r_step_time"],
                               sin_amp=q["r_sin_amp"], sin_omega=q["r_sin_omega"]),
        disturbance=hc.Disturbance(amplitude=q["d_amp"], start=q["d_start"],
                                   width=q["d_width"]),
        delta_ff=[q[f"delta_ff[{u}]"] for u in layout.INPUTS],
        x_ref=[q[f"x_ref[{s}]"] for s in layout.FEEDBACK_STATES],
    )


def test_params_vector_roundtrip(rng):
    p = random_params(rng)
    np.testing.assert_array_equal(_params_from_vector(p).to_vector(), p)


@pytest.mark.parametrize("mode", ["limited", "ideal", "no_lag"])
def test_specialised_steps_equal_the_general_step(rng, mode):
    """The C loop runs the step specialised for the servo mode: it must be the same map."""
    fns = build()
    for _ in range(20):
        params = _params_from_vector(random_params(rng))
        K = params.gain
        if mode == "no_lag":
            K[:, 4:] = 0.0
            params = dataclasses.replace(params, K=K, ladrc=dataclasses.replace(
                params.ladrc, output_row=(*params.ladrc.output_row[:4], 0.0, 0.0)))
        params = dataclasses.replace(params, actuators=dataclasses.replace(params.actuators,
                                                                           mode=mode))
        p = params.to_vector()
        pd = np.array(fns["hssv_derive"](p)).ravel()
        x = rng.normal(size=9) * [0.1, 3, 1, 0.1, 0.2, 0.2, 1, 1, 1]
        t = rng.uniform(0, 2)
        a = fns["hssv_step_pd"](x, t, 1e-4, pd)
        b = fns[f"hssv_step_pd_{mode}"](x, t, 1e-4, pd)
        for u, w in zip(a, b):
            np.testing.assert_array_equal(np.array(u), np.array(w))


def test_reference_rotation_is_exact_to_rounding(model):
    """The step rotates sin/cos(omega t) by omega dt/2 with Taylor polynomials: compare a run
    against the closed loop evaluated with sin(omega t) at each stage (a direct RK4)."""
    from hssv_casadi.model.reference_python import PythonClosedLoop

    params = hc.Params(reference=hc.Reference(sin_amp=0.3, sin_omega=40.0),
                       ladrc=hc.Ladrc(enabled=True, output_row=[1, 0, 0, 0, 0, 0]),
                       actuators=hc.Actuators(mode="ideal"))
    x0 = np.zeros(model.nx)
    r = model.simulate(params, x0=x0, t_final=0.05, dt=1e-4)
    ref = np.array(PythonClosedLoop(params).rk4(list(x0), 0.0, 1e-4, 500))
    np.testing.assert_allclose(r.states, ref, rtol=1e-9, atol=1e-12)


def test_command_law_feed_forward_and_set_point(model):
    """delta_cmd = delta_ff + K (x_f - x_ref): flown about the level trim with its deflections as
    feed-forward and the trim as set point, a loop started at the trim stays there, and the
    default (zero) law is bit for bit the law K x_f."""
    from hssv_casadi.analysis.linear.trim import trim
    from hssv_casadi.scenarios.paper_runs import pole_placement_gain

    K = pole_placement_gain()
    base = hc.Params(K=K, actuators=hc.Actuators(mode="ideal"))
    tp = trim(base)
    assert abs(tp.delta_f) > 1e-3          # a trim that needs a deflection: the test has teeth
    x_eq = np.concatenate([tp.x, tp.u])
    flown = hc.Params(K=K, actuators=hc.Actuators(mode="ideal"), delta_ff=tp.u, x_ref=x_eq)
    x0 = np.concatenate([x_eq, np.zeros(model.nx - 6)])
    r = model.simulate(flown, x0=x0, t_final=0.5, dt=1e-4)
    drift = np.max(np.abs(r.states[:, :6] - x_eq), axis=0)
    # the trim solves f = 0 to its own residual; the loop must hold it to that order
    assert np.all(drift < 1e-6 + 1e3 * tp.residual), drift
    # without the feed-forward the same start moves away: the fin command is K(x - x_eq) = 0
    r0 = model.simulate(dataclasses.replace(flown, delta_ff=(0.0, 0.0)), x0=x0, t_final=0.5,
                        dt=1e-4)
    assert np.max(np.abs(r0.states[:, 0] - x_eq[0])) > 1e-4
    # zero feed-forward and set point are the paper's law, bit for bit
    a = model.simulate(base, x0=(0.05, 0, 0, 0), t_final=0.2, dt=1e-4)
    b = model.simulate(dataclasses.replace(base, delta_ff=[0.0, 0.0], x_ref=[0.0] * 4),
                       x0=(0.05, 0, 0, 0), t_final=0.2, dt=1e-4)
    np.testing.assert_array_equal(a.states, b.states)
