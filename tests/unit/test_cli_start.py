"""The CLI starts at once (docs/architecture.md, "A CLI that starts at once"): ``hssv --help``
loads no command module and no heavy dependency, a command loads only its own, and the lazy
parser of each command is the full parser's. Timing lives in benchmarks/bench_cli_start.py;
these are the structural facts the time comes from."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hssv_casadi.cli import build_parser
from hssv_casadi.cli.commands import COMMANDS, command_of

ROOT = Path(__file__).resolve().parents[2]
#: what `hssv --help` may not import (tests/integration/test_cli_manners.py: nor the default
#: `hssv simulate`)
HEAVY = ("control", "cvxpy", "matplotlib", "scipy.signal", "scipy.optimize", "plotly")


def _loaded_after(code: str) -> dict:
    probe = (f"import sys, json\n{code}\n"
             f"print(json.dumps({{m: m in sys.modules for m in "
             f"{HEAVY + ('casadi', 'hssv_casadi.jobs', 'hssv_casadi.report')!r}}}))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         cwd=ROOT, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_help_imports_no_command_and_no_heavy_dependency():
    loaded = _loaded_after("from hssv_casadi.cli import build_parser\n"
                           "build_parser(None, lazy=True).format_help()")
    assert not any(loaded.values()), {m for m, v in loaded.items() if v}


def _options(parser, command):
    sub = next(a for a in parser._actions if a.dest == "command").choices[command]
    return sorted((tuple(a.option_strings), a.dest, repr(a.default), repr(a.choices))
                  for a in sub._actions)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_commands_lazy_parser_is_the_full_one(command):
    full = build_parser()
    assert _options(build_parser(command, lazy=True), command) == _options(full, command)


def test_the_command_is_the_first_word_that_is_not_an_option():
    assert command_of(["simulate", "--json"]) == "simulate"
    assert command_of(["--help"]) is None
    assert command_of(["-h", "simulate"]) is None          # the listing, as argparse does
    assert command_of(["nonsense"]) is None                # argparse names the choices
    assert command_of([]) is None
