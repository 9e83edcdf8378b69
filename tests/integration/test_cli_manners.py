"""The command line's manners (issue 13): --help with defaults and a description for every
option, a line naming what was written, notes for ignored options and re-designs, warnings
for trims beyond the servo limits, a first run that works."""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.control import controllers
from hssv_casadi.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[2]


def _commands():
    ap = build_parser()
    (sub,) = [a for a in ap._actions if isinstance(a, argparse._SubParsersAction)]
    return sub.choices


@pytest.mark.parametrize("name", sorted(_commands()))
def test_every_option_is_described_and_shows_its_default(name):
    parser = _commands()[name]
    text = parser.format_help()
    assert "(default: None)" not in text and "(default: False)" not in text
    for action in parser._actions:
        if action.dest == "help":
            continue
        assert action.help and len(action.help) >= 10, (name, action.option_strings)
        if action.default not in (None, False) and action.option_strings:
            assert "default" in parser._get_formatter()._get_help_string(action) \
                or "%(default)" in action.help, (name, action.option_strings)


def test_help_shows_defaults_and_says_why_ladrc(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: 2.0)" in text and "(default: 0.0001)" in text
    assert "(default: ladrc;" in text and "recommended design" in text
    assert "diverges at 0.29 s" in text  # and why pp is not the default


def test_first_run_with_no_options_is_the_recommended_design(capsys):
    assert main(["simulate"]) == 0
    text = capsys.readouterr().out           # for people: a few lines, no JSON
    assert text.startswith("ladrc: V 75 m/s") and "verdict: bounded" in text
    assert len(text.splitlines()) <= 6 and "{" not in text
    assert main(["simulate", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["controller"] == "ladrc" and s["diverged_at_s"] is None
    expect = controllers.ladrc()
    np.testing.assert_array_equal(np.asarray(s["K"]), expect.params().gain)
    assert s["ladrc"]["enabled"] and s["ladrc"]["b"] == expect.ladrc.b
    for u in ("delta_c", "delta_f"):  # within the servo limits all along
        assert s[u]["time_at_angle_limit_s"] == 0.0 and s[u]["time_at_rate_limit_s"] == 0.0


def test_own_gain_without_controller_is_state_feedback(tmp_path, capsys):
    K = controllers.pole_placement_slow().K
    (tmp_path / "K.json").write_text(json.dumps({"K": K.tolist()}))
    assert main(["simulate", "--gain-file", str(tmp_path / "K.json"), "--t-final", "0.3",
                 "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["controller"] == "pp" and s["ladrc"]["enabled"] is False
    np.testing.assert_array_equal(np.asarray(s["K"])[:, :4], K)


def test_success_names_what_was_written(tmp_path, capsys):
    out = tmp_path / "a"
    assert main(["simulate", "--t-final", "0.3", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1] == (f"wrote {out}: trajectory.npz, trajectory.csv, simulation.png, "
                         "summary.json")
    for f in lines[-1].split(": ", 1)[1].split(", "):
        assert (out / f).stat().st_size > 0
    assert main(["design", "--out", str(tmp_path / "K.json")]) == 0
    assert f"wrote {tmp_path / 'K.json'}" in capsys.readouterr().out


def test_options_ignored_by_scenario_are_named(tmp_path, capsys):
    from hssv_casadi.scenarios.scenario_files import scenario_dir

    sc = str(scenario_dir() / "fig10_leso.toml")
    assert main(["simulate", "--scenario", sc, "--speed", "60", "--z0", "0.1", "--actuators",
                 "ideal", "--json"]) == 0
    err = capsys.readouterr().err
    (line,) = [x for x in err.splitlines() if x.startswith("hssv: note: --scenario")]
    assert line.endswith("ignoring --speed, --z0")  # not --actuators: that one applies
    assert main(["simulate", "--scenario", sc, "--json"]) == 0
    assert "note" not in capsys.readouterr().err


def test_redesign_at_another_speed_is_said(tmp_path, capsys):
    assert main(["simulate", "--speed", "60", "--t-final", "0.2", "--json"]) == 0
    err = capsys.readouterr().err
    assert "note: K and the LADRC's b designed at this operating point (V = 60 m/s" in err
    assert main(["simulate", "--t-final", "0.2", "--json"]) == 0
    assert "designed at" not in capsys.readouterr().err
    (tmp_path / "K.json").write_text(json.dumps(controllers.pole_placement().K.tolist()))
    assert main(["simulate", "--speed", "60", "--gain-file", str(tmp_path / "K.json"),
                 "--t-final", "0.2", "--json"]) == 0
    assert "designed at" not in capsys.readouterr().err  # the file's gain is not re-designed


@pytest.mark.parametrize("command", [["linearize"], ["design"],
                                     ["simulate", "--t-final", "0.2", "--json"]])
def test_trim_beyond_the_servo_limit_is_a_warning(command, capsys):
    main(command + ["--speed", "30"])
    err = capsys.readouterr().err
    t = hc.trim(hc.Params(vehicle=hc.Vehicle(V=30.0)))
    fin = math.degrees(t.delta_f)
    assert fin > 20.0
    assert (f"warning: level-flight trim at V = 30 m/s, sigma = 0.03 needs delta_f = "
            f"{fin:.1f} deg, beyond the 20 deg servo limit") in err
    assert "35.6 deg" in err  # the number of issue 13
    main(command)
    assert "warning" not in capsys.readouterr().err


def test_roa_study_shows_progress(capsys):
    from hssv_casadi.studies.roa_study import LINEAR_PARTS, study

    study(None, simulate=False, progress=True)
    err = capsys.readouterr().err
    assert "roa: analysis" in err and f"{2 * len(LINEAR_PARTS)}/{2 * len(LINEAR_PARTS)}" in err


@pytest.mark.parametrize("argv, expect", [
    (["simulate", "--x0", "0.02", "0", "0", "0", "--z0", "0.1"],
     "--x0 gives the whole initial state: ignoring --z0"),
    (["simulate", "--controller", "pp", "--actuators", "ideal", "--ref-step", "0.1", "0.5"],
     "--controller pp has none: ignoring --ref-step"),
    (["design", "--samples", "50"], "not asked for: ignoring --samples"),
])
def test_options_that_do_nothing_are_named(argv, expect, capsys):
    assert main(argv + (["--t-final", "0.2", "--json"] if argv[0] == "simulate" else [])) == 0
    (line,) = [x for x in capsys.readouterr().err.splitlines() if x.startswith("hssv: note:")]
    assert line.endswith(expect)


def test_no_note_when_the_options_are_used(capsys):
    assert main(["simulate", "--x0", "0.02", "0", "0", "0", "--ref-step", "0.01", "0.5",
                 "--t-final", "0.2", "--json"]) == 0
    assert "note" not in capsys.readouterr().err


def test_reproduce_names_what_it_wrote(tmp_path, monkeypatch, capsys):
    """The line itself (the reproduction is tested in test_scenarios; here its files are
    stand-ins, so that the line is checked against what is in the folder)."""
    from hssv_casadi.cli import reproduce_command as run

    seen = {}

    def fake(out, size):
        seen["size"] = size.name
        out = Path(out)
        for f in ("report.md", "report.html", "summary.json", "fig02_states.png", "a.png"):
            (out / f).write_text("x")
        return out / "report.md"

    monkeypatch.setattr(run, "reproduce", fake)
    assert main(["reproduce", "--out", str(tmp_path)]) == 0 and seen["size"] == "full"
    assert capsys.readouterr().out.strip() == (f"wrote {tmp_path}: report.md, report.html, "
                                               "summary.json, 2 figures")



def test_the_default_simulation_imports_no_heavy_dependency():
    # docs/architecture.md, "A CLI that starts at once": the default run needs none of these
    # (tests/unit/test_cli_start.py: nor --help; benchmarks/bench_cli_start.py: the times)
    heavy = ("control", "cvxpy", "matplotlib", "scipy.signal", "scipy.optimize", "plotly")
    probe = ("import contextlib, io, json, sys\nfrom hssv_casadi.cli import main\n"
             "with contextlib.redirect_stdout(io.StringIO()):\n"
             "    assert main(['simulate']) == 0\n"
             f"print(json.dumps([m for m in {heavy!r} if m in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         cwd=ROOT, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []
