"""A sweep on a real Dask LocalCluster (scheduler + worker processes), one worker killed
while it runs: the result is complete and identical, file by file, to the serial run."""

from __future__ import annotations

import hashlib
import os
import signal
import threading
import time

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.sweeps import RandomUniform, Sweep, chunk_path, run_sweep

distributed = pytest.importorskip("distributed")

N_CHUNKS = 24


def _digests(out):
    return [hashlib.sha256(chunk_path(out, c).read_bytes()).hexdigest() for c in range(N_CHUNKS)]


def test_dask_cluster_survives_a_killed_worker(tmp_path, pp_gain):
    base = hc.Params(K=pp_gain, actuators=hc.Actuators(mode="limited"))
    # scalar engine: chunks of ~0.1 s, so the kill lands while chunks are running
    sw = Sweep(base=base, samples=RandomUniform({"vehicle.V": (67.5, 82.5),
                                                 "x0.z": (-0.06, 0.06)}, n=16 * N_CHUNKS,
                                                seed=11),
               t_final=2.0, chunk_size=16, engine="scalar")
    serial = run_sweep(sw, tmp_path / "serial")

    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=40)
    client = distributed.Client(cluster)
    out = tmp_path / "dask"
    killed = {}

    def kill_one_worker():
        deadline = time.time() + 60
        while time.time() < deadline:
            done = sum(chunk_path(out, c).is_file() for c in range(N_CHUNKS))
            busy = [w for w, tasks in client.processing().items() if tasks]
            if done >= 1 and busy:
                pids = client.run(os.getpid, workers=[busy[0]])
                killed["done_before"] = done
                killed["pid"] = pids[busy[0]]
                os.kill(pids[busy[0]], signal.SIGKILL)
                return
            time.sleep(0.02)

    try:
        t = threading.Thread(target=kill_one_worker)
        t.start()
        res = run_sweep(sw, out, executor=client.get_executor())
        t.join()
    finally:
        client.close()
        cluster.close()
    assert "pid" in killed, "the worker was not killed: the test proved nothing"
    assert killed["done_before"] < N_CHUNKS
    assert _digests(out) == _digests(tmp_path / "serial")
    np.testing.assert_array_equal(res.raw, serial.raw)
    assert len(res) == 16 * N_CHUNKS
