"""The cavity's memory on and off (docs/envelope.md §5): the pulse that first brings the transom
into contact and the largest pulse survived, and the Monte Carlo of the shipped studies re-run
on the batch engine.

The linear margins about level flight do not change: the memory enters only through the
planing force, which is zero out of contact, so the Jacobians at the trim are the same.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..base.errors import SimulationDiverged
from ..scenarios.paper_runs import DISTURBANCE, PULSE_GRID
from ..sweeps.editing import apply_sample
from ..studies.monte_carlo import monte_carlo_sweep

X0 = (0.05, 0.0, 0.0, 0.0)


def _run(model, params, memory: bool, t_final: float = 2.0, x0=X0):
    try:
        r = model.simulate(params, x0=x0, t_final=t_final, record_every=10,
                           cavity_memory=memory)
        return r, None
    except SimulationDiverged as exc:
        return exc.partial, exc.time_s


def pulse_margins(model, params) -> dict:
    """For memory off and on: the smallest pulse of PULSE_GRID [m/s^2] that brings the transom
    into contact, the first contact time for it, and the largest pulse survived (stopping at
    the first divergence)."""
    out = {}
    for mem in (False, True):
        first_contact, t_contact, survived = None, None, None
        for amp in PULSE_GRID:
            p = dataclasses.replace(params, disturbance=dataclasses.replace(DISTURBANCE,
                                                                            amplitude=amp))
            r, div = _run(model, p, mem)
            if first_contact is None and r is not None and np.any(r.immersion > 0):
                first_contact = amp
                t_contact = float(r.time[np.argmax(r.immersion > 0)])
            if div is not None:
                break
            survived = amp
        out["memory" if mem else "memoryless"] = {
            "first_contact_pulse_m_s2": first_contact, "first_contact_time_s": t_contact,
            "largest_pulse_survived_m_s2": survived}
    return out


def monte_carlo(batch, params, n: int = 1000, seed: int = 20221, threads: int = 2) -> dict:
    """The Latin-hypercube Monte Carlo of the shipped studies (same samples), memory off and
    on, on the batch engine: runs diverged, runs in contact, and the runs whose outcome
    changes."""
    sw = monte_carlo_sweep(params, n=n, seed=seed, lhs=True)
    values = sw.sample_values()
    names = sw.samples.names
    x0 = np.zeros(9)
    x0[:4] = sw.x0
    runs, xs = [], []
    for row in values:
        p, x = apply_sample(params, x0, names, row)
        runs.append(p)
        xs.append(x)
    div, contact = {}, {}
    for mem in (False, True):
        r = batch.run(runs, x0=np.array(xs), t_final=sw.t_final, dt=sw.dt, threads=threads,
                      settling=False, cavity_memory=mem)
        div[mem] = r.diverged
        contact[mem] = r.metric("n_planing") > 0
    return {"n": len(values),
            "diverged_memoryless": int(div[False].sum()), "diverged_memory": int(div[True].sum()),
            "contact_memoryless": int(contact[False].sum()),
            "contact_memory": int(contact[True].sum()),
            "saved_by_memory": int((div[False] & ~div[True]).sum()),
            "lost_with_memory": int((~div[False] & div[True]).sum())}
