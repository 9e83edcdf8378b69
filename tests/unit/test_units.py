"""Units of the named arrays (CSV headers, plots): the LESO's states carry the units of its
output Y, and a result lists its names where a name is wrong."""

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.base import vectors
from hssv_casadi.control import controllers
from hssv_casadi.runtime.results import SimResult


def test_leso_units_follow_its_output():
    depth = controllers.by_name("ladrc").params().ladrc.output_row   # Y = z
    assert [vectors.units(f"zhat{i}", depth) for i in (1, 2, 3)] == ["m", "m/s", "m/s^2"]
    assert vectors.units("ladrc_y", depth) == vectors.units("reference", depth) == "m"
    mixed = (3.0, 1.0, 0.0, 2.0, 0.0, 0.0)                           # the paper's 3 K x
    assert vectors.units("zhat2", mixed) == "-" and vectors.units("zhat1") == "-"
    assert vectors.units("w", depth) == "m/s" and vectors.units("planing_force") == "N"
    with pytest.raises(KeyError):
        vectors.units("nothing")


def test_a_result_names_its_arrays():
    names = vectors.cl_states(2)
    n = 3
    res = SimResult(np.arange(n) * 1e-4, np.zeros((n, len(names))),
                    np.zeros((n, len(vectors.SIGNALS))), names, hc.Params(), 1e-4, 1)
    with pytest.raises(AttributeError, match=r"named arrays: z, w, q, theta, .*zhat3, "
                                             r".*planing_force"):
        res.t
    assert "named arrays: z, w" in repr(res) and "3 samples" in repr(res)
    assert res.names()[:4] == ("z", "w", "q", "theta") and "delta_f_rate" in res.names()
