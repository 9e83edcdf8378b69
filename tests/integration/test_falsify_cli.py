"""``hssv falsify`` (docs/falsification.md): the search's JSON on stdout and in --out, exit 3
when the spec is falsified, one line and exit 2 for bad input."""

from __future__ import annotations

import json

import pytest

from hssv_casadi.cli import main


def test_falsify_prints_and_writes_the_worst_run(tmp_path, capsys):
    out = tmp_path / "worst.json"
    argv = ["falsify", "--controller", "ladrc", "--spec", "divergence", "--budget", "27",
            "--seed", "0", "--json", "--out", str(out)]
    rc = main(argv)
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads(out.read_text())
    # the LADRC fails at a corner of the box (tests/integration/test_falsification.py): seed 0
    # finds one in its second generation (of 9 runs)
    assert rc == 3 and printed["falsified"] and printed["first_failure_run"] <= 27
    assert printed["n_runs"] == 27 and printed["worst"]["robustness"] < 0
    assert set(printed["worst"]["settings"]) == {"vehicle.m", "vehicle.L", "vehicle.n",
                                                 "vehicle.V", "vehicle.sigma", "vehicle.Cx0"}
    assert all(abs(v) <= 10.0 + 1e-9 for v in printed["worst"]["deviation_percent"].values())


@pytest.mark.parametrize("bad", [["--spec", "divergence,nope"], ["--rel", "1.5"],
                                 ["--settle-tol", "-1"], ["--servo-rel", "0"]])
def test_falsify_refuses_bad_input_in_one_line(bad, capsys):
    assert main(["falsify", "--budget", "8", *bad]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hssv: error: ") and err.count("\n") == 1
