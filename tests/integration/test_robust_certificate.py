"""The region certified with both servo limits for every vehicle of a box (docs/robust.md):
it tends to the nominal certificate as the box shrinks to a point, and starts on 0.99 x its
boundary converge on the worst vehicles (the compiled batch engine, per-run parameters)."""

import numpy as np
import pytest

from hssv_casadi.analysis.saturation import robust_box as rb
from hssv_casadi.analysis.saturation import robust_lmi as rl
from hssv_casadi.analysis.saturation import saturation_lmi as sat
from hssv_casadi.analysis.saturation.saturated_loop import saturated_loop
from hssv_casadi.control import controllers
from hssv_casadi.model.params import Params
from hssv_casadi.studies import robust_checks as rc

pytestmark = pytest.mark.integration

AXES = ("z", "w", "theta")


@pytest.fixture(scope="module")
def lqr():
    loop = saturated_loop(controllers.by_name("lqr-rate").params(Params()), name="lqr-rate")
    box = rb.ParameterBox.relative(loop.params, 0.01)
    data = rb.loop_over_box(loop, box, l_cells=1)
    return loop, box, rl.robust_certify(loop, box, data=data)


def test_the_robust_region_tends_to_the_nominal_one(lqr):
    loop, box, cert = lqr
    nominal = sat.certify(loop).intercepts()
    point = rl.robust_certify(loop, rb.ParameterBox.relative(loop.params, 0.0)).intercepts()
    small = cert.intercepts()
    for k in AXES:
        # a point box is the nominal loop (2 identical vertices, remainder ~3e-7): equal to
        # the solvers' accuracy (1e-3 relative, far above Clarabel's 1e-8 gaps)
        assert point[k] == pytest.approx(nominal[k], rel=1e-3)
        # +-1 %: certified for more vehicles, so no larger, and not collapsed
        assert 0.5 * nominal[k] < small[k] <= nominal[k] * (1 + 1e-3)
    assert small["z"] < 0.99 * nominal["z"]      # the box costs something
    assert "not proved" in cert.equilibrium_bound["method"]


def test_starts_on_the_boundary_converge_on_the_worst_vehicles(lqr):
    loop, box, cert = lqr
    verts = box.vertices()
    tp = rb.nominal(loop.params)
    # the four vertices whose linear parts decay slowest
    data = rb.loop_over_box(loop, box, l_cells=1)
    m = [-np.linalg.eigvals(data.linear_part(t)).real.max() for t in verts]
    worst = verts[np.argsort(m)[:4]]
    assert not np.allclose(worst, tp)
    res = rc.check(cert, loop, box, worst, n_per_vehicle=3).require()
    assert res.counts()["converged"] == 12


def test_cli_refuses_a_bad_box_file_naming_the_field(tmp_path, capsys):
    from hssv_casadi.cli import main
    bad = tmp_path / "box.toml"
    bad.write_text('rel = 0.01\nm = [1.9, "2.1"]\n')
    assert main(["roa", "--limits", "--robust", "--box", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "m[1]" in err and "2.1" in err and "Traceback" not in err
    bad.write_text("L = [1.9, 1.7]\n")
    assert main(["roa", "--limits", "--robust", "--box", str(bad)]) == 2
    assert "low <= high" in capsys.readouterr().err
    assert main(["roa", "--rel", "0.1"]) == 2          # --rel without --limits --robust
