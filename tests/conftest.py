import numpy as np
import pytest

import hssv_casadi as hc


@pytest.fixture(scope="session")
def model():
    return hc.load_compiled()


@pytest.fixture(scope="session")
def pp_gain():
    # YT explicitly: docs/model.md's independent numbers (section 9) are for the YT gain.
    from hssv_casadi.controllers import pole_placement_gain

    return pole_placement_gain(method="YT")


@pytest.fixture
def rng():
    return np.random.default_rng(20221115)
