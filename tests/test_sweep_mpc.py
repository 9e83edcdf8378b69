"""MPC sweeps from a TOML file (issue 13): each sample runs the MPC loop on the compiled
plant; the chunk's columns are those of the batch engine's chunks (docs/batch.md)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hssv_casadi import cli, mpc
from hssv_casadi.errors import ParameterError
from hssv_casadi.params import Actuators, Params
from hssv_casadi.studies.collect import collect
from hssv_casadi.studies.configs import load_config
from hssv_casadi.studies.editing import apply_sample

ROOT = Path(__file__).resolve().parents[1]


def _small(tmp_path, kind="mpc", extra_mpc="") -> Path:
    text = (ROOT / "sweeps" / "mc_mpc.toml").read_text()
    for a, b in [("n = 100", "n = 4"), ("t_final = 2.0", "t_final = 0.25"),
                 ("workers = 2", "workers = 1"), ("chunk_size = 10", "chunk_size = 3"),
                 ('kind = "mpc" ', f'kind = "{kind}" '),
                 ("horizon = 20", "horizon = 15" + extra_mpc)]:
        assert a in text, a
        text = text.replace(a, b)
    path = tmp_path / "mc_mpc.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("kind", ["mpc", "mpc-cascade"])
def test_mpc_sweep_from_the_cli_is_simulate_mpc_per_sample(tmp_path, capsys, kind):
    path = _small(tmp_path, kind)
    out = tmp_path / "out"
    assert cli.main(["sweep", str(path), "--out", str(out), "--no-progress"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    _, sw, _ = load_config(path)
    assert sw.mpc.horizon == 15 and sw.mpc.cascade == (kind == "mpc-cascade")
    res = collect(out)
    assert len(res) == 4 and sw.n_chunks == 2   # two chunks: 3 + 1 samples
    base = Params(actuators=Actuators(mode="limited"))
    opts = mpc.MpcOptions(horizon=15, cascade=kind == "mpc-cascade", model=base)
    x = np.zeros(len(res.x0[0]))
    x[:4] = sw.x0
    for i, row in enumerate(res.values):
        plant, xi = apply_sample(base, x, sw.samples.names, row)
        direct = mpc.simulate_mpc(plant, opts, x0=xi, t_final=0.25, dt=1e-4)
        np.testing.assert_array_equal(res.x_final[i], direct.states[-1])
        s = direct.summary
        assert res.columns["final_depth_error_m"][i] == s["final_depth_error_m"]
        assert res.columns["delta_f_peak_rate_deg_s"][i] == pytest.approx(
            s["delta_f"]["peak_rate_deg_s"], rel=1e-12)
        assert not res.columns["diverged"][i]
    # the varied parameters really vary the runs
    assert np.ptp(res.x_final[:, 1]) > 0
    # resume: the same sweep into the same folder recomputes nothing and collects the same
    assert cli.main(["sweep", str(path), "--out", str(out), "--no-progress"]) == 0
    again = collect(out)
    np.testing.assert_array_equal(again.x_final, res.x_final)


@pytest.mark.parametrize("table, name", [
    ("\nwarmstart = true", "[controller.mpc] key 'warmstart'"),
    ("\nsolver = 'osqp'", "[controller.mpc] mpc solver"),
])
def test_bad_mpc_keys_refused_by_name(tmp_path, table, name):
    text = _small(tmp_path).read_text().replace('solver = "rti"', "# solver")
    path = tmp_path / "bad.toml"
    path.write_text(text.replace("horizon = 15", "horizon = 15" + table))
    with pytest.raises(ParameterError, match=name.replace("[", r"\[").replace("]", r"\]")):
        load_config(path)


def test_mpc_settings_need_an_mpc_kind(tmp_path):
    with pytest.raises(ParameterError, match=r"\[controller\] mpc"):
        load_config(_small(tmp_path), controller="lqr-rate")
    text = _small(tmp_path).read_text().replace('actuators = "limited"',
                                                'actuators = "limited"\nK = [[0,0,0,0],[0,0,0,0]]')
    path = tmp_path / "k.toml"
    path.write_text(text)
    with pytest.raises(ParameterError, match=r"\[controller\] K"):
        load_config(path)


def test_cli_controller_mpc_on_a_state_feedback_file():
    """`hssv sweep FILE --controller mpc-cascade`: the MPC's defaults; a file's LADRC keys
    are refused for it, by name."""
    _, sw, _ = load_config(ROOT / "sweeps" / "mc_pp_limited.toml", controller="mpc-cascade")
    assert sw.mpc == dataclasses.replace(mpc.MpcOptions(), cascade=True)
    assert "mpc" in sw.plan()
    with pytest.raises(ParameterError, match=r"\[controller\] preset"):
        load_config(ROOT / "sweeps" / "mc_ladrc.toml", controller="mpc")


def test_sweep_refuses_what_the_mpc_loop_would(tmp_path):
    _, sw, _ = load_config(_small(tmp_path))
    with pytest.raises(ParameterError, match="t_final"):
        dataclasses.replace(sw, t_final=0.2512)
    with pytest.raises(ParameterError, match="Actuators.mode"):
        dataclasses.replace(sw, base=Params(actuators=Actuators(mode="no_lag")))


# ---- determinism: every sample starts from a freshly reset controller (issue 20) ----------

def _det_sweep(tmp_path, solver, chunk_size):
    from hssv_casadi.studies import LatinHypercube, Sweep
    base = Params(actuators=Actuators(mode="limited"))
    return Sweep(base=base, samples=LatinHypercube({"vehicle.V": (67.5, 82.5),
                                                   "x0.w": (-0.2, 0.2)}, n=3, seed=4),
                 t_final=0.04, chunk_size=chunk_size,
                 mpc=mpc.MpcOptions(horizon=5, solver=solver))


@pytest.mark.parametrize("solver", ["rti", "fatrop", "ipopt"])
def test_resumed_and_rechunked_mpc_sweeps_are_byte_identical(tmp_path, solver):
    """A chunk recomputed after the controller flew other samples (a resume, another worker's
    order) writes the same bytes as in a clean run, and one chunk of three samples collects
    the same numbers as three chunks of one: no warm start crosses from a sample to the next
    (before, IPOPT's multipliers did: 1e-4 in the metrics)."""
    from hssv_casadi.studies import run_sweep
    from hssv_casadi.studies.npz import chunk_path, checksum_path
    from hssv_casadi.studies import mpc_sweeps
    sw = _det_sweep(tmp_path, solver, 1)
    clean = tmp_path / "clean"
    mpc_sweeps._WORKER.clear()
    res = run_sweep(sw, clean, progress=False)
    first = {c: chunk_path(clean, c).read_bytes() for c in range(3)}
    # resume: chunks 0 and 1 lost; the cached controller last flew sample 2, then flies 1, 0
    for c in (0, 1):
        chunk_path(clean, c).unlink()
        checksum_path(clean, c).unlink()
    again = run_sweep(sw, clean, progress=False)
    for c in range(3):
        assert chunk_path(clean, c).read_bytes() == first[c], c
    np.testing.assert_array_equal(again.raw, res.raw)
    # re-chunked: one chunk of three, after everything above ran in this process
    one = run_sweep(dataclasses.replace(sw, chunk_size=3), tmp_path / "one", progress=False)
    np.testing.assert_array_equal(one.raw, res.raw)
    np.testing.assert_array_equal(one.x_final, res.x_final)
    # and a sample run alone, from a fresh controller, is the sweep's
    plant, xi = apply_sample(sw.base, np.concatenate([[0.05, 0, 0, 0], np.zeros(5)]),
                             sw.samples.names, res.values[1])
    direct = mpc.simulate_mpc(plant, dataclasses.replace(sw.mpc, model=sw.base), x0=xi,
                              t_final=sw.t_final)
    np.testing.assert_array_equal(res.x_final[1], direct.states[-1])
