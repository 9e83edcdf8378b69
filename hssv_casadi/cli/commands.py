"""The ``hssv`` commands: name -> the ``cli`` module that registers it and its one-line help.

``hssv --help`` is built from this table alone; a command's own module, and everything it
imports (python-control, scipy.signal, cvxpy, matplotlib, the compiled library), is loaded only
when that command runs or its ``--help`` is asked (docs/architecture.md, "A CLI that starts at
once"). A module's commands are contiguous here: the listing keeps this order.
"""

from __future__ import annotations

#: command -> (module of hssv_casadi.cli, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "simulate": ("run_commands", "simulate the closed loop; write trajectory, figure, summary"),
    "linearize": ("run_commands", "A, B and level-flight trim at an operating point"),
    "reproduce": ("reproduce_command", "the paper's scenarios: figures, tables, report"),
    "roa": ("roa_command", "circle criterion, Riccati ROA estimate (paper Eqs. 33-38) and its "
                           "check by simulation"),
    "design": ("design_command", "state-feedback gain placing poles (robust minimum-kappa_F "
                                 "design, with scipy YT/KNV0 and python-control place beside "
                                 "it)"),
    "sweep": ("sweep_command", "run a sweep (ROA map, Monte Carlo, custom) from a TOML file"),
    "plot": ("plot_command", "draw saved runs (folders of `hssv simulate --out`) side by side "
                             "into a PNG"),
    "falsify": ("falsify_command", "worst-case search (CMA-ES on the batch engine) of a design "
                                   "over the +-10 %% parameter box, the start and a pulse: the "
                                   "least robustness of a temporal-logic spec"),
    "export": ("export_command", "write a design as C99 (hssv_controller.h/.c, no allocation; "
                                 "docs/flight-code.md)"),
    "export-fmu": ("export_fmu_command", "write the plant (with its servo limits) and the closed "
                                         "loop as FMUs: FMI 2.0 co-simulation and FMI 3.0 model "
                                         "exchange (docs/fmu.md)"),
}


def help_of(command: str) -> str:
    """The one-line help of ``command`` (its module's ``register`` shows the same)."""
    return COMMANDS[command][1]


def command_of(argv: list[str]) -> str | None:
    """The command named in ``argv`` (the first word that is not an option), or None when
    there is none or it is not a command (the parser then says so)."""
    for word in argv:
        if not word.startswith("-"):
            return word if word in COMMANDS else None
        if word in ("-h", "--help"):   # hssv --help [...]: the listing only
            return None
    return None


__all__ = ["COMMANDS", "help_of", "command_of"]
