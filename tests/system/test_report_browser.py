"""report.html in a real browser: Debian's chromium driven by Playwright, offline.

The page is rendered by the real renderer (hssv_casadi.report.html_report) from a small fixture:
a few short simulations of the compiled library for the time histories and summaries, and
small synthetic ROA / Monte Carlo / MPC arrays for the other sections. Every request that is
not ``file:`` is aborted (and counted: the page must make none). Playwright never downloads a
browser here: it is pointed at /usr/bin/chromium (`apt-get install chromium`, see .ci/run).
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.control import controllers
from hssv_casadi.base.errors import SimulationDiverged
from hssv_casadi.base.files import atomic_write_json
from hssv_casadi.report import report_data
from hssv_casadi.report import html_report as report_html
from hssv_casadi.report.summary_section import DESIGNS

#: the browser (HSSV_CHROMIUM overrides: another chromium build, or a missing path to see the skip)
CHROMIUM = os.environ.get("HSSV_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]


def _run(model, ctrl, mode, dist, t_final):
    params = ctrl.params(hc.Params(actuators=hc.Actuators(mode=mode),
                                   disturbance=dist or hc.Disturbance()))
    try:
        res = model.simulate(params, t_final=t_final, record_every=1)
        s = dict(res.summary)
        s["diverged_at_s"] = None
    except SimulationDiverged as exc:
        res = exc.partial
        s = dict(res.summary)
        s["diverged_at_s"] = exc.time_s
    return res, s


def make_fixture(model, folder: Path) -> Path:
    """summary.json + report_data.npz from four short runs and synthetic sweep arrays."""
    data = report_data.ReportData()
    headline = {}
    dist = hc.Disturbance(amplitude=10.0, start=0.1, width=0.05)
    for ctrl in (controllers.ladrc(), controllers.pole_placement()):
        for d_name, d in (("", None), ("_dist", dist)):
            for mode in ("ideal", "limited"):
                name = f"{ctrl.name}{d_name}_{mode}"
                res, s = _run(model, ctrl, mode, d, 0.4)
                s["max_real_eigenvalue"] = -1.0
                headline[name] = s
                data.add_history(name, res)
    headline["robustness"] = {"ladrc-depth": {"largest_pulse_m_s2": 35.0},
                              "pp": {"largest_pulse_m_s2": None}}
    rng = np.random.default_rng(0)
    g = np.linspace(-1.0, 1.0, 9)
    Z, W = np.meshgrid(g, 2.0 * g, indexing="ij")
    x = np.column_stack([Z.ravel(), W.ravel()])
    r2 = (x[:, 0] ** 2 + (x[:, 1] / 2.0) ** 2)
    outcome = np.where(r2 < 0.5, "converged", np.where(r2 < 1.0, "other", "diverged"))
    data.add_roa_plane("4-state/z-w", ("z", "w"), x, outcome,
                       (np.diag([1.0, 0.25]), 0.25, np.zeros(2)))
    data.add_map("pole placement, limited servos", ("x0.z", "x0.w"), x,
                 np.where(r2 < 0.5, 2, np.where(r2 < 1.0, 1, 0)))
    n = 200
    peaks = rng.uniform([1, 50, 5, 100], [4, 300, 15, 700], size=(n, 4))
    div = rng.random(n) < 0.05
    peaks[div] = np.nan
    data.add_monte_carlo("LADRC (default), limited servos", ("Vehicle.L", "Vehicle.sigma"),
                         rng.uniform(0.9, 1.1, size=(n, 2)), div, peaks)
    summary = {"headline": headline,
               "mpc": {"condensed QP": {"solve_time_s": list(rng.gamma(4.0, 5e-5, 300))}}}
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_json(folder / "summary.json", summary)
    data.write(folder / "report_data.npz")
    return report_html.write_report(folder)


@pytest.fixture(scope="module")
def report(tmp_path_factory, model):
    return make_fixture(model, tmp_path_factory.mktemp("report"))


def test_report_is_self_contained_and_within_budget(report):
    text = report.read_text()
    js = report_html.plotly_js()
    banner = js[:js.index("\n", 40)] if js.startswith("/**") else js[:200]
    assert text.count(banner) == 1                       # one inlined plotly.js
    assert "cdn" not in text.lower().replace(js.lower(), "")
    assert "<script src" not in text and "<link" not in text
    assert len(text.encode()) <= len(js.encode()) + report_html.DATA_BUDGET_BYTES
    # r = 0, pulse, diverging, ROA slices, ROA map, Monte Carlo scatter and histograms, and
    # the MPC section (the fixture's summary has an "mpc" key)
    assert text.count("Plotly.newPlot") == 8
    assert "MPC solve times" in text


def test_full_size_report_fits_the_budget(tmp_path):
    """The data of a full ``make reproduce`` (24 runs of 2 s at 1 ms, three 41x41 maps, three
    Monte Carlos of 1000, four ROA planes of 17x17) stays within the data budget: the arrays
    go in as base64 float32, not as decimal text."""
    rng = np.random.default_rng(1)
    arrays = {}
    runs = [f"{d}{x}_{m}" for d in DESIGNS
            for x in ("", "_dist") for m in ("ideal", "limited")]
    for name in runs:
        arrays[f"hist:{name}"] = rng.standard_normal((2001, len(
            report_data.HISTORY_COLUMNS))).astype(np.float32)
        arrays[f"hist_t0:{name}"] = np.array(0.0)
        arrays[f"hist_dt:{name}"] = np.array(1e-3)
    d = report_data.ReportData()
    g = np.linspace(-1, 1, 41)
    x = np.column_stack([a.ravel() for a in np.meshgrid(g, g, indexing="ij")])
    for c in ("a", "b", "c"):
        d.add_map(c, ("x0.z", "x0.w"), x, rng.integers(0, 3, x.shape[0]))
        d.add_monte_carlo(c, tuple("pqrstu"), rng.random((1000, 6)), rng.random(1000) < .1,
                          rng.random((1000, 4)))
    g = np.linspace(-1, 1, 17)
    x = np.column_stack([a.ravel() for a in np.meshgrid(g, g, indexing="ij")])
    for p in ("4-state/z-w", "4-state/w-theta", "6-state/z-w", "6-state/w-theta"):
        d.add_roa_plane(p, p.split("/")[1].split("-"), x, ["converged"] * x.shape[0],
                        (np.eye(2), 0.5, np.zeros(2)))
    arrays.update(d.arrays)
    headline = {n: {"diverged_at_s": 0.3 if n.startswith("pp_") else None} for n in runs}
    text = report_html.render({"headline": headline}, arrays)
    extra = len(text.encode()) - len(report_html.plotly_js().encode())
    assert 0 < extra <= report_html.DATA_BUDGET_BYTES
    assert "MPC solve times" not in text          # no "mpc" key, no MPC section


def _chromium_or_skip():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install -e '.[test]')")
    if not Path(CHROMIUM).is_file():
        pytest.skip(f"no browser: {CHROMIUM} missing (Debian: apt-get install -y chromium)")
    return sync_playwright


def test_report_in_headless_chromium(report, tmp_path):
    sync_playwright = _chromium_or_skip()
    t0 = time.perf_counter()
    errors, outside = [], []
    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(tmp_path / "profile"), executable_path=CHROMIUM, headless=True,
            args=CHROMIUM_ARGS, viewport={"width": 1400, "height": 1000})
        try:
            page = ctx.new_page()
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))

            def route(r):
                if r.request.url.startswith("file:"):
                    r.continue_()
                else:
                    outside.append(r.request.url)
                    r.abort()

            page.route("**/*", route)
            page.goto(report.resolve().as_uri())
            n_figs = report.read_text().count("Plotly.newPlot")
            page.wait_for_function(
                f"""() => {{ const d = [...document.querySelectorAll('.plotly-graph-div')];
                           return d.length === {n_figs} &&
                                  d.every(e => e.querySelector('svg.main-svg') &&
                                               e._fullData && e._fullData.length > 0); }}""",
                timeout=60_000)
            # every figure drew its traces (lines, markers, bars or a heatmap)
            drawn = page.eval_on_selector_all(
                ".plotly-graph-div",
                "els => els.map(e => e.querySelectorAll('g.trace, .hm, image').length)")
            assert len(drawn) == n_figs and all(k > 0 for k in drawn), drawn
            # a legend click hides a run (in every panel: one legend group a run)
            name = page.evaluate("document.getElementById('hist-r0').data[0].name")
            before = page.evaluate("document.querySelectorAll('#hist-r0 g.trace.scatter')"
                                   ".length")
            page.locator("#hist-r0 g.legend g.traces").first.click()
            page.wait_for_function(
                f"document.getElementById('hist-r0').data.filter(t => t.name === "
                f"{json.dumps(name)}).every(t => t.visible === 'legendonly')")
            after = page.evaluate("document.querySelectorAll('#hist-r0 g.trace.scatter')"
                                  ".length")
            assert after < before
            shot = tmp_path / "report.png"
            page.screenshot(path=str(shot), full_page=False)
            assert shot.stat().st_size > 10_000
        finally:
            ctx.close()
    assert errors == [], errors
    assert outside == [], f"the page asked for {outside}"
    print(f"browser test: {time.perf_counter() - t0:.2f} s, report {report.stat().st_size} B")
