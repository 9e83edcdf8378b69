"""Options that do not apply are refused or noted, operating-point notes for a gain designed
elsewhere on every command that takes one, and bounded design work (issue 20)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

from hssv_casadi import cli
from hssv_casadi.cli import roa as roa_cli
from hssv_casadi.jobs.design import MAX_ROBUSTNESS_SAMPLES, MAX_STARTS


def _one_error_line(capsys, *words):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hssv: error:"), err
    for w in words:
        assert w in err[0], (w, err[0])


@pytest.fixture(scope="module")
def gain_at_60(tmp_path_factory):
    """A gain file `hssv design --speed 60` wrote (its operating point recorded)."""
    path = tmp_path_factory.mktemp("gain") / "K60.json"
    assert cli.main(["design", "--speed", "60", "--starts", "1", "--out", str(path)]) == 0
    return path


@pytest.mark.parametrize("controller", ["mpc", "mpc-cascade"])
def test_a_gain_with_the_mpc_is_refused(controller, capsys, gain_at_60):
    """It used to be dropped (the MPC's loop has no gain of the user's) and still recorded as
    the run's gain in the provenance."""
    capsys.readouterr()
    assert cli.main(["simulate", "--controller", controller, "--gain-file", str(gain_at_60),
                     "--t-final", "0.01"]) == 2
    _one_error_line(capsys, "--gain-file", f"--controller {controller}")
    assert cli.main(["simulate", "--controller", controller, "--gain",
                     "[[1,2,3,4],[0,0,0,0]]", "--t-final", "0.01"]) == 2
    _one_error_line(capsys, "--gain ", "no gain")


def test_mpc_options_without_an_mpc_are_noted(capsys):
    assert cli.main(["simulate", "--controller", "lqr-rate", "--mpc-horizon", "5",
                     "--mpc-solver", "ipopt", "--t-final", "0.01"]) == 0
    err = capsys.readouterr().err
    assert "hssv: note:" in err and "--mpc-horizon, --mpc-solver" in err


def test_the_mpcs_run_checks_on_the_cli(capsys):
    assert cli.main(["simulate", "--controller", "mpc", "--t-final", "1e6"]) == 2
    _one_error_line(capsys, "memory budget")


def _stub(monkeypatch, name):
    seen = {}

    def job(*a, **k):
        seen["called"] = True
        return SimpleNamespace(summary={}, studies=[], data={}, text="", figures={},
                               markdown_path=None, summary_path=None)
    monkeypatch.setattr(roa_cli, name, job)
    return seen


@pytest.mark.parametrize("limits", [False, True])
def test_roa_notes_a_gain_designed_elsewhere(limits, capsys, monkeypatch, gain_at_60):
    """`hssv roa` and `hssv roa --limits` say, as `hssv simulate` does, that the gain file
    was designed at 60 m/s and is used at 75 m/s (the study itself is stubbed: the note is
    the CLI's, printed before the work)."""
    seen = _stub(monkeypatch, "roa_limits_study_and_write" if limits
                 else "roa_study_and_write")
    capsys.readouterr()
    argv = ["roa", "--gain-file", str(gain_at_60), "--samples", "0", "--grid", "0"]
    assert cli.main(argv + (["--limits"] if limits else [])) == 0
    assert seen["called"]
    err = capsys.readouterr().err
    assert "hssv: note:" in err and "designed at another operating point" in err \
        and "60 m/s (designed) vs 75 m/s (used)" in err, err
    # and simulate prints the same note
    assert cli.main(["simulate", "--controller", "pp", "--gain-file", str(gain_at_60),
                     "--t-final", "0.01"]) in (0, 3)
    sim_note = [ln for ln in capsys.readouterr().err.splitlines() if "operating point" in ln]
    assert sim_note and sim_note[0] in err


def test_roa_at_the_gains_own_point_says_nothing(capsys, monkeypatch, gain_at_60):
    _stub(monkeypatch, "roa_study_and_write")
    capsys.readouterr()
    assert cli.main(["roa", "--gain-file", str(gain_at_60), "--speed", "60", "--samples", "0",
                     "--grid", "0"]) == 0
    assert "operating point" not in capsys.readouterr().err


@pytest.mark.parametrize("argv, words", [
    (["--starts", str(MAX_STARTS + 1)], ["--starts", str(MAX_STARTS)]),
    (["--robustness", "--samples", str(MAX_ROBUSTNESS_SAMPLES + 1)], ["--samples"]),
])
def test_design_work_is_bounded(argv, words, capsys):
    assert cli.main(["design"] + argv) == 2
    _one_error_line(capsys, *words)


def test_design_samples_are_held_to_the_memory_budget(capsys, monkeypatch):
    monkeypatch.setenv("HSSV_MEMORY_BUDGET", str(100_000))
    assert cli.main(["design", "--robustness", "--samples", "1000", "--starts", "1"]) == 2
    _one_error_line(capsys, "--samples", "memory budget")
    # without --robustness the samples are not drawn, and not checked
    assert cli.main(["design", "--starts", "1", "--json"]) == 0
    assert "K" in json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("controller", ["mpc", "mpc-cascade"])
def test_the_mpcs_provenance_names_the_mpc(controller, capsys):
    """The run's description and provenance said "no feedback" (the open loop the MPC is
    flown over) and named the open-loop controller as the gain's source."""
    assert cli.main(["simulate", "--controller", controller, "--mpc-horizon", "5",
                     "--t-final", "0.01", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    prov = s["provenance"]["controller"]
    assert "MPC" in s["description"] and "no feedback" not in s["description"]
    assert prov["name"] == controller and prov["gain"]["name"] == controller
