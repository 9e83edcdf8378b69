"""No silent wrong result, no traceback, no crash (docs/reliability.md): the CLI's one-line
refusals, sweep folders with corrupted files, a killed local worker, an interrupted sweep."""

from __future__ import annotations

import errno
import hashlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi import cli, files
from hssv_casadi.errors import ParameterError, SimulationDiverged
from hssv_casadi.runtime import library
from hssv_casadi.studies import RandomUniform, Sweep, chunk_path, collect, run_sweep
from hssv_casadi.studies.npz import checksum_path
from conftest import sigint_as_a_terminal_sends_it

CONFIG = """
[sweep]
study = "custom"
t_final = 0.02
dt = 1e-3
workers = 1
[controller]
kind = "open_loop"
[samples]
kind = "grid"
[samples.parameters]
"vehicle.V" = {values = [70.0, 80.0]}
"""


def _cli(argv, capsys):
    """(exit code, stderr) of the CLI; a traceback escaping main fails the test."""
    try:
        code = cli.main(argv)
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    err = capsys.readouterr().err
    return code, err


def _one_line_refusal(code, err, *words):
    assert code == 2, (code, err)
    assert "Traceback" not in err
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert lines and ("hssv: error: " in lines[-1] or "error: argument" in lines[-1]), err
    assert len([ln for ln in lines if "error" in ln]) == 1, err
    for w in words:
        assert w in err, (w, err)


@pytest.fixture
def toml(tmp_path):
    def make(text, name="c.toml"):
        p = tmp_path / name
        p.write_text(text)
        return str(p)
    return make


GAINS = [('abc', "--gain"), ('[[1,2],[3]]', "--gain"), ('[["a",0,0,0],[0,0,0,0]]', "--gain"),
         ('[[1e400,0,0,0],[0,0,0,0]]', "--gain"), ('{"gain": 1}', "--gain"),
         ('[[1j,0,0,0],[0,0,0,0]]', "--gain"), ('[[1,2,3,4],[1,2,3,"x"]]', "--gain")]


@pytest.mark.parametrize("text, option", GAINS)
def test_malformed_gain_is_one_line(capsys, text, option):
    _one_line_refusal(*_cli(["simulate", option, text, "--t-final", "0.01"], capsys), "--gain")


@pytest.mark.parametrize("content", [None, "{K: [1, 2]}", '{"K": [[1, 2, 3, 4], [1, 2]]}',
                                     '{"K": [["a", 0, 0, 0], [0, 0, 0, 0]]}', "directory",
                                     b"\xff\xfe"])
def test_malformed_gain_file_is_one_line(tmp_path, capsys, content):
    path = tmp_path / "K.json"
    if content == "directory":
        path.mkdir()
    elif isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    _one_line_refusal(*_cli(["simulate", "--gain-file", str(path), "--t-final", "0.01"],
                            capsys), "gain file", str(path))


@pytest.mark.parametrize("argv, words", [
    (["simulate", "--speed", "1e308"], ["Vehicle.V"]),
    (["simulate", "--dt", "5e-324"], ["dt"]),
    (["simulate", "--dt", "1e-9", "--t-final", "2"], ["memory budget"]),
    (["simulate", "--t-final", "1e15", "--record-every", "10000000000000000000"], ["t_final"]),
    (["simulate", "--record-every", "0"], ["record_every"]),
    (["design", "--seed", "-1"], ["--seed"]),
    (["roa", "--seed", "-1"], ["--seed"]),
    (["design", "--starts", "0"], ["--starts"]),
])
def test_bad_options_are_one_line(capsys, argv, words):
    _one_line_refusal(*_cli(argv, capsys), *words)


def test_out_naming_a_file_is_one_line(tmp_path, capsys):
    f = tmp_path / "a-file"
    f.write_text("x")
    _one_line_refusal(*_cli(["simulate", "--t-final", "0.01", "--out", str(f)], capsys),
                      str(f))
    _one_line_refusal(*_cli(["simulate", "--t-final", "0.01", "--out", str(f / "sub")],
                            capsys), str(f))


def test_full_disk_is_one_line(tmp_path, capsys, monkeypatch):
    def full(path, *a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
    monkeypatch.setattr(files, "_atomic", full)
    _one_line_refusal(*_cli(["simulate", "--t-final", "0.01", "--out", str(tmp_path / "o")],
                            capsys), "No space left on device")


@pytest.mark.parametrize("edit, words", [
    (lambda c: c.replace("workers = 1", 'workers = 1\nsettling = "no"'), ["sweep.settling"]),
    (lambda c: c.replace("t_final = 0.02", 't_final = "long"'), ["sweep.t_final"]),
    (lambda c: c.replace("workers = 1", 'workers = 1\nx0 = "zero"'), ["sweep.x0"]),
    (lambda c: c.replace("workers = 1", "workers = 0"), ["sweep.workers"]),
    (lambda c: "controller = 3\n" + c.replace('[controller]\nkind = "open_loop"\n', ""),
     ["c.toml: controller = 3"]),
    (lambda c: 'base = "fast"\n' + c, ['c.toml: base = "fast"']),
    (lambda c: c.replace('"vehicle.V" = {values = [70.0, 80.0]}', '"vehicle.V" = 5'),
     ['samples.parameters."vehicle.V" = 5']),
    (lambda c: c.replace('kind = "open_loop"', 'kind = "gain"\nK = 3'), ["controller.K = 3"]),
    (lambda c: c + '[base]\n"vehicle.V" = "fast"\n', ["Vehicle.V"]),
    (lambda c: c.replace('"vehicle.V" = {values = [70.0, 80.0]}',
                         '"reference.sin_omega" = {values = [0.0, 1e5]}'), ["dt"]),
])
def test_bad_sweep_configs_are_one_line_and_write_nothing(tmp_path, capsys, toml, edit, words):
    out = tmp_path / "out"
    _one_line_refusal(*_cli(["sweep", toml(edit(CONFIG)), "--out", str(out), "--no-progress"],
                            capsys), *words)
    assert not out.exists(), "a refused config must not have written sweep.json"


def test_workers_zero_and_unreachable_dask_fail_fast(tmp_path, capsys, toml, monkeypatch):
    path = toml(CONFIG)
    _one_line_refusal(*_cli(["sweep", path, "--out", str(tmp_path / "o"), "--workers", "0"],
                            capsys), "--workers")
    from hssv_casadi.cli import sweep as cli_sweep
    monkeypatch.setattr(cli_sweep, "DASK_CONNECT_TIMEOUT_S", 1)
    t = time.perf_counter()
    _one_line_refusal(*_cli(["sweep", path, "--out", str(tmp_path / "d"), "--dask",
                             "tcp://127.0.0.1:9", "--no-progress"], capsys), "--dask")
    assert time.perf_counter() - t < 15


def test_out_an_existing_foreign_folder_is_refused(tmp_path, capsys, toml):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("x")
    _one_line_refusal(*_cli(["sweep", toml(CONFIG), "--out", str(out), "--no-progress"],
                            capsys), "holds other files")
    assert sorted(p.name for p in out.iterdir()) == ["thesis.tex"]


def test_refused_plan_does_not_block_the_corrected_config(tmp_path):
    """A folder with a sweep.json but no finished chunk (a run refused in a worker) takes
    the corrected sweep; one with finished chunks still refuses another sweep."""
    base = hc.Params(K=hc.pole_placement_gain(), actuators=hc.Actuators(mode="ideal"))
    a = Sweep(base=base, samples=RandomUniform({"vehicle.V": (70.0, 80.0)}, n=4, seed=1),
              t_final=0.02, chunk_size=2)
    b = Sweep(base=base, samples=RandomUniform({"vehicle.V": (70.0, 80.0)}, n=4, seed=2),
              t_final=0.02, chunk_size=2)
    out = tmp_path / "o"
    assert run_sweep(a, out, max_chunks=0, progress=False) is None
    assert (out / "sweep.json").is_file()
    assert len(run_sweep(b, out, progress=False)) == 4
    with pytest.raises(ParameterError, match="holds another"):
        run_sweep(a, out, progress=False)


@pytest.fixture
def finished(tmp_path):
    base = hc.Params(K=hc.pole_placement_gain(), actuators=hc.Actuators(mode="ideal"))
    sw = Sweep(base=base, samples=RandomUniform({"vehicle.V": (70.0, 80.0),
                                                 "x0.z": (-0.05, 0.05)}, n=12, seed=3),
               t_final=0.05, chunk_size=4)
    out = tmp_path / "done"
    res = run_sweep(sw, out, progress=False)
    return sw, out, res


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


@pytest.mark.parametrize("damage", ["truncate", "flip", "delete-checksum", "empty"])
def test_corrupted_chunk_is_recomputed(finished, damage):
    sw, out, res = finished
    path = chunk_path(out, 1)
    good = _sha(path)
    data = bytearray(path.read_bytes())
    if damage == "truncate":
        path.write_bytes(bytes(data[: len(data) // 2]))
    elif damage == "flip":
        data[len(data) // 2] ^= 0xFF
        path.write_bytes(bytes(data))
    elif damage == "delete-checksum":
        checksum_path(out, 1).unlink()
    else:
        path.write_bytes(b"")
    if damage != "delete-checksum":
        with pytest.raises(ParameterError, match=r"chunk_00001\.npz.*corrupted or truncated"):
            collect(out)
    again = run_sweep(sw, out, progress=False)
    assert _sha(path) == good
    np.testing.assert_array_equal(again.raw, res.raw)


@pytest.mark.parametrize("text", ["", '{"plan_sha256": "', "[1, 2]", '{"plan": 3}'])
def test_corrupted_plan_is_refused_by_name(finished, text):
    sw, out, _ = finished
    (out / "sweep.json").write_text(text)
    with pytest.raises(ParameterError, match=r"sweep\.json.*delete the folder"):
        run_sweep(sw, out, progress=False)
    with pytest.raises(ParameterError, match=r"sweep\.json"):
        collect(out)


def test_edited_plan_is_refused_by_name(finished):
    sw, out, _ = finished
    d = json.loads((out / "sweep.json").read_text())
    d["plan"]["t_final"] = 99.0
    (out / "sweep.json").write_text(json.dumps(d))
    with pytest.raises(ParameterError, match=r"does not match its checksum"):
        run_sweep(sw, out, progress=False)


def test_simresult_never_holds_a_non_finite_signal(model, monkeypatch):
    """The C loop checks the states; a signal that overflows ends the run as a divergence."""
    real = library.CompiledModel.run_raw

    def overflowing(self, *a, **k):
        raw = real(self, *a, **k)
        raw.signals[7, 3] = np.inf
        return raw

    monkeypatch.setattr(library.CompiledModel, "run_raw", overflowing)
    with pytest.raises(SimulationDiverged, match="not finite") as e:
        model.simulate(hc.Params(), t_final=0.01, dt=1e-3)
    assert e.value.partial.states.shape[0] == 7
    assert np.all(np.isfinite(e.value.partial.signals))


# --- processes ------------------------------------------------------------------------------

def _kill_sweep(n_chunks=12):
    base = hc.Params(K=hc.pole_placement_gain(method="YT"), actuators=hc.Actuators(mode="ideal"))
    return Sweep(base=base, samples=RandomUniform({"vehicle.V": (67.5, 82.5),
                                                   "x0.z": (-0.05, 0.05)}, n=8 * n_chunks,
                                                  seed=5),
                 t_final=1.0, chunk_size=8, engine="scalar", settling=True)


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            if ppid == pid:
                out.append(int(d.name))
    return out


def _descendants(pid: int) -> list[int]:
    todo, seen = [pid], []
    while todo:
        for c in _children(todo.pop()):
            seen.append(c)
            todo.append(c)
    return seen


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_killed_local_worker_does_not_abort_the_sweep(tmp_path):
    sw = _kill_sweep()
    serial = run_sweep(sw, tmp_path / "serial", progress=False)
    out = tmp_path / "pool"
    killed = {}

    def kill_one_worker():
        deadline = time.time() + 60
        me = os.getpid()
        while time.time() < deadline:
            done = sum(chunk_path(out, c).is_file() for c in range(12))
            # the pool's workers are children of the forkserver, a child of this process
            workers = [p for c in _children(me) for p in _children(c)]
            if done >= 1 and workers:
                killed["pid"], killed["done_before"] = workers[0], done
                os.kill(workers[0], signal.SIGKILL)
                return
            time.sleep(0.02)

    t = threading.Thread(target=kill_one_worker)
    t.start()
    res = run_sweep(sw, out, workers=2, progress=False)
    t.join()
    assert "pid" in killed, "no worker was killed: the test proved nothing"
    assert killed["done_before"] < 12
    for c in range(12):
        assert _sha(chunk_path(out, c)) == _sha(chunk_path(tmp_path / "serial", c))
    np.testing.assert_array_equal(res.raw, serial.raw)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_a_stopped_sweep_leaves_no_process(tmp_path, sig):
    """Ctrl-C (SIGINT) or kill -9 of `hssv sweep`: its forkserver, resource tracker and
    workers end too."""
    cfg = tmp_path / "long.toml"
    cfg.write_text(CONFIG.replace("t_final = 0.02", "t_final = 20.0").replace(
        "dt = 1e-3", "dt = 1e-4\nchunk_size = 1\nengine = \"scalar\"").replace(
        "workers = 1", "workers = 2").replace(
        "kind = \"open_loop\"", "kind = \"pole_placement\"\nactuators = \"ideal\"").replace(
        "{values = [70.0, 80.0]}", "{values = [70.0, 72.0, 74.0, 76.0, 78.0, 80.0]}"))
    proc = subprocess.Popen([sys.executable, "-m", "hssv_casadi", "sweep", str(cfg), "--out",
                             str(tmp_path / "out"), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=sigint_as_a_terminal_sends_it)
    try:
        deadline = time.time() + 60
        while time.time() < deadline and len(_descendants(proc.pid)) < 3:
            time.sleep(0.05)
        family = _descendants(proc.pid)
        assert len(family) >= 3, "the pool did not start"
        time.sleep(0.5)
        proc.send_signal(sig)
        proc.communicate(timeout=30)
        left = family
        for _ in range(100):
            left = [p for p in family if Path(f"/proc/{p}").exists()
                    and "Z" not in Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1][:3]]
            if not left:
                break
            time.sleep(0.1)
        assert not left, f"left running: {left}"
        if sig == signal.SIGINT:
            assert proc.returncode == 130
    finally:
        if proc.poll() is None:
            proc.kill()
        for p in _descendants(proc.pid):
            try:
                os.kill(p, signal.SIGKILL)
            except OSError:
                pass
