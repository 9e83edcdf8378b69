"""The console command ``hssv`` (also ``python -m hssv_casadi``): one parser, each command
one library call; bad input is one line on stderr and exit status 2, never a traceback."""

from __future__ import annotations

import argparse
import os
import sys

import matplotlib

from ..base.errors import HssvError
from . import (design_command as design, falsify_command as falsify, plot_command as plot,
               roa_command as roa, run_commands as run, sweep_command as sweep)


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """--help shows each option's default, except where there is none to show (None, a
    flag's False) or the help text already says it."""

    def _get_help_string(self, action):
        if action.default in (None, False) or action.default is argparse.SUPPRESS:
            return action.help
        return super()._get_help_string(action)


def build_parser() -> argparse.ArgumentParser:
    """The ``hssv`` parser: every command's subparser, one help formatter.

    Each command's defaults are recorded (``option_defaults``), so that a command can tell
    an option given from one left alone.

    Returns
    -------
    argparse.ArgumentParser
        The parser; each command sets ``func`` to its ``cmd_*`` function.
    """
    ap = argparse.ArgumentParser(prog="hssv", description="HSSV models, controllers and the "
                                 "simulations of Bai & Song 2022, compiled with CasADi.",
                                 formatter_class=HelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    for module in (run, roa, design, sweep, plot, falsify):
        module.register(sub)
    for command in sub.choices.values():  # one formatter for every command's --help
        command.formatter_class = HelpFormatter
        # each command's defaults, so that it can tell an option given from one left alone
        command.set_defaults(option_defaults={a.dest: a.default for a in command._actions
                                              if a.dest != "help"})
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run the ``hssv`` command line: parse, call the command, turn errors into exit codes.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``hssv``; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: the command's (0 success; 3 a diverged run or a certificate that
        failed its check; 4 a robust design not accepted), 2 for an
        :class:`~hssv_casadi.base.errors.HssvError` or an ``OSError`` (one line on stderr,
        no traceback), 0 when the reader of stdout left, 130 on Ctrl-C.
    """
    matplotlib.use("Agg")  # an entry point: figures go to files, never a window
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except HssvError as exc:
        # a user's mistake (bad input, a missing or stale library): one line, exit 2
        print(f"hssv: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `hssv ... | head`: the reader left, nothing is wrong here
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # no second error when Python flushes stdout
        return 0
    except OSError as exc:
        # the user's files or disk (missing, a folder where a file was named, read-only,
        # full): one line naming the file
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"hssv: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hssv: interrupted", file=sys.stderr)
        return 130


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


__all__ = ["build_parser", "main"]
