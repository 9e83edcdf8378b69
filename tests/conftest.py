"""Shared fixtures, and the tiers of the suite (docs/architecture.md, "Tests"): a test is
``unit``, ``integration`` or ``system`` by the folder it sits in (tests/unit, ...), unless it
carries one of those markers itself (a slow end-to-end test in an integration file is
``system``). ``make test`` runs every tier; ``make test-fast`` the unit tier;
``pytest -m integration`` one tier."""

import signal

import numpy as np
import pytest

import hssv_casadi as hc

TIERS = ("unit", "integration", "system")


def pytest_collection_modifyitems(config, items):
    for item in items:
        if any(item.get_closest_marker(t) for t in TIERS):
            continue
        folder = item.path.parent.name
        if folder not in TIERS:
            raise pytest.UsageError(f"{item.nodeid}: a test sits in tests/unit, "
                                    f"tests/integration or tests/system")
        item.add_marker(getattr(pytest.mark, folder))


@pytest.fixture(scope="session")
def model():
    return hc.load_compiled()


@pytest.fixture(scope="session")
def batch_model():
    return hc.load_batch()


@pytest.fixture(scope="session")
def pp_gain():
    # YT explicitly: docs/model.md's independent numbers (section 9) are for the YT gain.
    from hssv_casadi.control.controllers import pole_placement_gain

    return pole_placement_gain(method="YT")


@pytest.fixture
def rng():
    return np.random.default_rng(20221115)


@pytest.fixture(scope="session")
def method_of_steps():
    """z(ts) of the delay equation (the cavity's memory, docs/envelope.md §5) by an
    independent solution: scipy DOP853 at rtol 1e-12 on the plain-Python loop, one delay a
    segment (reference_python.method_of_steps, which shares no code with the compiled loop)."""
    from hssv_casadi.model.reference_python import method_of_steps as solve_delay

    def solve(params, x0, t_end, ts):
        z = solve_delay(params, x0, t_end, ts, method="DOP853", rtol=1e-12, atol=1e-14)
        assert z is not None, "the method-of-steps reference failed"
        return np.array(z)

    return solve


def sigint_as_a_terminal_sends_it():
    """preexec_fn for a child the test will Ctrl-C: the default SIGINT disposition. A shell
    without job control starts background commands with SIGINT ignored (POSIX), the child
    would inherit that and no KeyboardInterrupt could ever reach it: `make test &` would fail
    the Ctrl-C tests for a reason that is not the code's."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)

