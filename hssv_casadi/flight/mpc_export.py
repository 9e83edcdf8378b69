"""The RTI MPC as flight code: one self-contained C99 unit (docs/mpc.md "The MPC in C",
docs/flight-code.md).

The graph parts are the Python RTI's own (:class:`~hssv_casadi.control.mpc.mpc_solvers.RtiSolver`
built on the OCP as :func:`~hssv_casadi.control.mpc.mpc_loop.make_controller` builds it), cut
into three CasADi Functions generated as C:

- ``<prefix>rti_prep``: ``(x0, guess, x_t, v_t, d) -> (A, lba, uba, lbw, ubw, g)``: the N stage
  linearisations (exact Jacobians of the RK4 stage map) and the sparse QP's data;
- ``<prefix>rti_qp``: CasADi's ``qrqp`` active-set QP solver with a fixed iteration cap
  (:data:`QP_MAX_ITER`), which CasADi generates with no library and no allocation;
- ``<prefix>rti_post``: ``(A, lba, uba, lbw, ubw, w, x0, x_t, d) -> (violation, x1_pred)``: the
  check of the QP solution against its own constraints and the prediction of the next state.

The hand-written C (``codegen/flight/mpc_controller.c``) around them is the loop's controller
(:class:`~hssv_casadi.control.mpc.mpc_loop.Controller`): the depth governor, the disturbance
estimate and target, the shift of the previous plan, the acceptance test, the shifted-plan
fallback projected on the limits, the status code. This module writes the folder
(``hssv_controller.h``, ``hssv_controller.c``, ``README.md``): :func:`export_mpc`, and for
``make codegen`` the copy the C closed loop is built from (:func:`write_generated`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from ..base.errors import ParameterError
from ..base.files import atomic_write_text
from ..codegen import identity as codegen_info
from ..control.mpc import mpc_compiled, mpc_ocp as O
from ..control.mpc.mpc_loop import MpcOptions, make_controller
from ..control.mpc.mpc_solvers import RtiSolver
from ..model.params import Params

#: The active-set iteration cap of the generated qrqp (the worst case of a solve): the closed
#: loops of docs/mpc.md "The MPC in C" are the same with the cap as without it (measured by
#: benchmarks/bench_mpc_c.py: most iterations a solve 18 cold, <= 6 warm; 20 left the cold
#: first solve of the prototype failing the check).
QP_MAX_ITER = 50
DEFAULT_PREFIX = "hssv_mpc_"
#: The hand-written C of the controller (the token ``hssv_mpc_`` / ``HSSV_MPC_`` is the prefix).
SOURCE_DIR = Path(__file__).resolve().parents[2] / "codegen" / "flight"
TEMPLATE_C = "mpc_controller.c"
TEMPLATE_H = "mpc_controller.h"
HEADER = "hssv_controller.h"
SOURCE = "hssv_controller.c"
_PREFIX_RE = re.compile(r"^[a-z][a-z0-9_]*_$")


@dataclass(frozen=True)
class RtiParts:
    """The generated graph parts of one OCP and the numbers the C needs."""

    prep: ca.Function
    qp: ca.Function
    post: ca.Function
    ocp: O.OcpData
    H_nz: np.ndarray        # the cost Hessian's nonzeros (the QP's h, constant)
    cold_plan: np.ndarray   # the trim everywhere (x_0 replaced by the measurement)
    max_iter: int


def qrqp_options(max_iter: int = QP_MAX_ITER) -> dict:
    """The qrqp options of the flight code (and of the Python reference run in the VM)."""
    return {"max_iter": int(max_iter), "print_iter": False, "print_header": False,
            "print_info": False}


class FlightRtiSolver(RtiSolver):
    """The Python RTI with qrqp as the flight code runs it (the generated C's reference, bit
    for bit): a QP not accepted is solved once more from zero multipliers (qrqp's warm start
    can stop without a search direction at a degenerate vertex: 11 of the Monte Carlo's
    80 000 solves, which PIQP solved); a failed retry keeps the multipliers of before."""

    def _solve(self, x0, w_prev, shift: bool):
        first = super()._solve(x0, w_prev, shift)
        if first.ok:
            first.retried = False
            return first
        old = self._lam_x, self._lam_a
        self._lam_x = ca.DM.zeros(old[0].numel())
        self._lam_a = ca.DM.zeros(old[1].numel())
        again = super()._solve(x0, w_prev, shift)
        if not again.ok:
            self._lam_x, self._lam_a = old
        again.seconds += first.seconds
        again.retried = True
        return again


def rti_solver(ocp: O.OcpData, max_iter: int = QP_MAX_ITER, stage_jac=None) -> RtiSolver:
    """The Python RTI with qrqp capped at ``max_iter`` and the flight code's retry (the
    reference of the generated C); ``stage_jac`` default: the symbolic stage Jacobian."""
    if stage_jac is None:
        stage_jac = mpc_compiled.functions(ocp.extra.get("substeps", O.SUBSTEPS))[
            "hssv_mpc_stage_jac"]
    return FlightRtiSolver(ocp, qp="qrqp", stage_jac=stage_jac,
                           qp_options=qrqp_options(max_iter))


def rti_parts(ocp: O.OcpData, prefix: str = DEFAULT_PREFIX,
              max_iter: int = QP_MAX_ITER) -> RtiParts:
    """The three Functions of the RTI step, cut from the Python RTI's graph (same nodes)."""
    solver = rti_solver(ocp, max_iter)
    G = solver.graph
    ins = G["inputs"]
    x0, w_prev, do_shift, lam_x0, lam_a0, H_in, x_t, v_t, dist = ins
    outs = [G["A"], G["lba"], G["uba"], G["lbw"], G["ubw"], G["g"]]
    # the guess is w_prev with x_0 replaced (shift 0): the shift is done in C
    whole = ca.Function("rti_prep_all", ins, outs)
    guess = ca.MX.sym("guess", ocp.nw)
    out = whole(x0, guess, 0.0, ca.DM.zeros(lam_x0.numel()), ca.DM.zeros(lam_a0.numel()),
                ca.DM.zeros(H_in.sparsity()), x_t, v_t, dist)
    prep = ca.Function(prefix + "rti_prep", [x0, guess, x_t, v_t, dist], out,
                       ["x0", "guess", "x_t", "v_t", "d"], ["A", "lba", "uba", "lbw", "ubw", "g"])
    Hsp = solver._H.sparsity()
    Asp = G["A"].sparsity()
    qp = ca.conic(prefix + "rti_qp", "qrqp", {"h": Hsp, "a": Asp},
                  {"error_on_fail": False, **qrqp_options(max_iter)})
    # the acceptance check and the predicted next state, as RtiSolver forms them
    A = ca.MX.sym("A", Asp)
    ng, nw = Asp.size1(), Asp.size2()
    lba, uba = ca.MX.sym("lba", ng), ca.MX.sym("uba", ng)
    lbw, ubw = ca.MX.sym("lbw", nw), ca.MX.sym("ubw", nw)
    w = ca.MX.sym("w", nw)
    theta = ca.vertcat(ca.DM(ocp.theta[:O.N_THETA_CONST]), x_t, dist)
    x1_pred = G["stage_jac"](x0, w[O.NX:O.NX + O.NV], theta)[0]
    Aw = ca.mtimes(A, w)
    viol = ca.mmax(ca.vertcat(ca.fmax(lba - Aw, 0.0), ca.fmax(Aw - uba, 0.0),
                              ca.fmax(lbw - w, 0.0), ca.fmax(w - ubw, 0.0)))
    post = ca.Function(prefix + "rti_post", [A, lba, uba, lbw, ubw, w, x0, x_t, dist],
                       [viol, x1_pred], ["A", "lba", "uba", "lbw", "ubw", "w", "x0", "x_t", "d"],
                       ["violation", "x1_pred"])
    return RtiParts(prep, qp, post, ocp, np.array(solver._H.nonzeros(), float),
                    O.initial_guess(ocp, np.zeros(O.NX)), int(max_iter))


def _check_prefix(prefix) -> str:
    if not isinstance(prefix, str) or not _PREFIX_RE.match(prefix) or len(prefix) > 40:
        raise ParameterError("prefix", prefix, "a C identifier of lower-case letters, digits "
                             "and '_', starting with a letter, ending in '_' (at most 40)")
    return prefix


def _array(name: str, values, kind: str = "double") -> str:
    vals = np.asarray(values, float).ravel()
    body = ",\n  ".join(", ".join(repr(float(v)) if math.isfinite(v) else
                                   ("-HUGE_VAL" if v < 0 else "HUGE_VAL") for v in vals[i:i + 4])
                         for i in range(0, vals.size, 4))
    return f"static const {kind} {name}[{max(vals.size, 1)}] = {{\n  {body or '0.0'}\n}};\n"


def _casadi_c(parts: RtiParts, prefix: str) -> str:
    """The CasADi C of the three Functions (one file, helpers prefixed)."""
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            gen = ca.CodeGenerator("rti_gen.c", {"with_header": False, "verbose": False,
                                                 "prefix": prefix + "cg_"})
            for f in (parts.prep, parts.qp, parts.post):
                gen.add(f)
            gen.generate()
            src = Path("rti_gen.c").read_text()
        finally:
            os.chdir(cwd)
    return src


def _sizes(parts: RtiParts) -> dict:
    fns = (parts.prep, parts.qp, parts.post)
    return {"SZ_ARG": max(f.sz_arg() for f in fns), "SZ_RES": max(f.sz_res() for f in fns),
            "SZ_IW": max(max(f.sz_iw() for f in fns), 1),
            "SZ_W": max(max(f.sz_w() for f in fns), 1)}


def _subst(text: str, prefix: str, values: dict) -> str:
    for k, v in values.items():
        text = text.replace(f"@{k}@", str(v))
    return text.replace("hssv_mpc_", prefix).replace("HSSV_MPC_", prefix.upper())


def default_params(ctl) -> dict:
    """The run-time parameters of the exported controller (the struct's defaults)."""
    o, ocp = ctl.options, ctl.ocp
    a_loop, a_model = ctl.loop_params.actuators, ocp.params.actuators
    return {"delta_max": a_loop.delta_max, "rate_max": a_loop.rate_max, "omega": a_loop.omega,
            "backoff": float(ocp.extra["backoff"]),
            "target_limit": 0.9 * a_model.delta_max,
            "u_trim": list(map(float, ocp.u_trim0)),
            "B_wq_inv": list(map(float, np.asarray(ocp.B_wq_inv).ravel())),
            "estimator_gain": float(o.estimator_gain),
            "max_depth_error": float(o.max_depth_error) if math.isfinite(o.max_depth_error)
            else 1e300,
            "offset_free": int(bool(o.offset_free)), "Ts": float(ocp.Ts),
            "qp_feasibility_tol": RtiSolver.QP_FEASIBILITY_TOL}


def ocp_fingerprint(ctl) -> str:
    """SHA-256 of every number the generated C bakes in or defaults to (the OCP's data, the
    inner gain, the loop's run-time parameters): a compiled flight MPC serves a controller
    only when these are equal."""
    o = ctl.ocp
    h = hashlib.sha256()
    for a in (o.theta, o.H, o.c0, o.cost_map, o.lbw, o.ubw, o.lbg0, o.ubg0, o.path_map,
              o.G_path, ctl.K_in, o.x_trim, o.v_trim):
        h.update(np.ascontiguousarray(np.asarray(a, float)).tobytes())
    h.update(json.dumps(default_params(ctl), sort_keys=True).encode())
    h.update(f"N={o.N};Ts={o.Ts!r};substeps={o.extra.get('substeps')}".encode())
    return h.hexdigest()


def _check_exportable(options: MpcOptions) -> None:
    if options.cascade:
        raise ParameterError("mpc cascade", True, "False: the exported MPC is the pure MPC "
                             "(the cascade's inner loop runs at the plant's dt, not held)")
    if options.solver != "rti":
        raise ParameterError("mpc solver", options.solver, "'rti' (the exported MPC)")


def render(ctl, prefix: str = DEFAULT_PREFIX, max_iter: int = QP_MAX_ITER) -> dict:
    """The folder's files as text: {file name: text}, and the parts' description."""
    prefix = _check_prefix(prefix)
    _check_exportable(ctl.options)
    parts = rti_parts(ctl.ocp, prefix, max_iter)
    ocp = parts.ocp
    prm = default_params(ctl)
    sizes = _sizes(parts)
    values = {"N": ocp.N, "NW": ocp.nw, "NG": parts.prep.nnz_out(1),
              "NNZ_A": parts.prep.nnz_out(0), "NNZ_H": parts.H_nz.size,
              "MAX_ITER": max_iter, "PERIOD": repr(float(ocp.Ts)),
              "NXP": O.NX, "NUP": O.NU, **sizes}
    h_tmpl = (SOURCE_DIR / TEMPLATE_H).read_text()
    c_tmpl = (SOURCE_DIR / TEMPLATE_C).read_text()
    data = ("/* ---- the OCP's constant data (generated from the OCP at export) ---- */\n"
            + _array("hssv_mpc_H_NZ", parts.H_nz) + _array("hssv_mpc_COLD_PLAN", parts.cold_plan)
            + _array("hssv_mpc_K_IN", ctl.K_in))
    defaults = ("static const hssv_mpc_params hssv_mpc_DEFAULTS = {\n"
                f"  {prm['delta_max']!r}, {prm['rate_max']!r}, {prm['omega']!r}, "
                f"{prm['backoff']!r}, {prm['target_limit']!r},\n"
                f"  {{{prm['u_trim'][0]!r}, {prm['u_trim'][1]!r}}},\n"
                f"  {{{', '.join(repr(v) for v in prm['B_wq_inv'])}}},\n"
                f"  {prm['estimator_gain']!r}, {prm['max_depth_error']!r}, "
                f"{prm['offset_free']}, {prm['Ts']!r}, {prm['qp_feasibility_tol']!r}\n}};\n")
    casadi_src = _casadi_c(parts, prefix)
    header = _subst(h_tmpl, prefix, values)
    body = _subst(c_tmpl.replace("/* @DATA@ */", data + defaults)
                  .replace("/* @CASADI@ */", casadi_src), prefix, values)
    readme = _readme(ctl, prefix, values, prm)
    describe = {f.name(): codegen_info.describe(f) for f in (parts.prep, parts.qp, parts.post)}
    return {"files": {HEADER: header, SOURCE: body, "README.md": readme}, "values": values,
            "params": prm, "functions": describe,
            "graph_sha256": codegen_info.graph_hash(
                {f.name(): f for f in (parts.prep, parts.qp, parts.post)},
                [f.name() for f in (parts.prep, parts.qp, parts.post)])}


def _readme(ctl, prefix, values, prm) -> str:
    o = ctl.options
    return f"""# The RTI MPC as flight code (prefix `{prefix}`)

Generated by hssv_casadi (`hssv_casadi.flight.mpc_export`, CasADi {ca.__version__}) from the
MPC's OCP (docs/mpc.md): N = {values['N']}, Ts = {values['PERIOD']} s, pure MPC, one real-time
iteration a period (Gauss-Newton SQP step, the QP by CasADi's generated qrqp, at most
{values['MAX_ITER']} active-set iterations), offset-free (estimator gain {o.estimator_gain}),
depth governor +-{o.max_depth_error} m. The API is docs/flight-code.md §1.

- `y` (6): the measured state [z m, w m/s, q rad/s, theta rad, delta_c rad, delta_f rad].
- `r` (2): the depth target [m] and its rate (unused: the target is a set point).
- `u` (2): the servo commands [delta_c, delta_f] [rad], held over the period.
- Controller state `xhat`: the plan ({values['NW']} doubles, `[x_0, u_0, ..., x_N]`,
  `u_k = [v_k, slack_k]`); `reset(ws, NULL)` is the cold start (the trim everywhere).
- Status: OK (QP solved, its solution within {prm['qp_feasibility_tol']:g} of its
  constraints), CAPPED (the QP stopped at its iteration cap, its iterate passed the same check:
  flown), FALLBACK (QP failed, check failed, or NaN: the previous plan shifted one period,
  its first command projected onto the angle and rate limits at the measured state).
- Parameters (`{prefix}params`, checked by `set_params`): the limits and servo bandwidth of
  the fallback's projection, the target's trim and `B_wq^-1`, the estimator gain, the
  governor's clip, the period. The OCP's own numbers (vehicle, weights, horizon, the LQR
  terminal weight from a Riccati equation) are constants of the generated code: another
  vehicle is another export.
- Memory: `{prefix.upper()}WORKSPACE_BYTES` (caller-owned, no heap); work per step bounded
  by the iteration cap. Calls only libm, memcpy, memset.

Build: `cc -std=c99 -O2 -Wall -Wextra -Werror -pedantic -c {SOURCE}`.
"""


def export_mpc(out_dir, params: Params | None = None, options: MpcOptions | None = None,
               *, prefix: str = DEFAULT_PREFIX, max_iter: int = QP_MAX_ITER) -> dict:
    """Write the RTI MPC as a flight-code folder (``hssv export --controller mpc``).

    Parameters
    ----------
    out_dir : str or os.PathLike
        The folder to write ``hssv_controller.h``, ``hssv_controller.c`` and ``README.md``
        into (created).
    params : Params, optional
        The vehicle flown (its actuators are the fallback's limits); default ``Params()``.
    options : MpcOptions, optional
        The MPC (pure RTI only); ``options.model`` the prediction model; default
        ``MpcOptions()``.
    prefix : str, optional
        The prefix of every external symbol (macros upper-cased).
    max_iter : int, optional
        The QP's active-set iteration cap.

    Returns
    -------
    dict
        The files written (paths), the sizes (``values``), the default parameters and the
        generated Functions' description.

    Raises
    ------
    ParameterError
        A cascade or NLP MPC, a bad prefix or iteration cap, or options make_controller
        refuses.
    """
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or not 1 <= max_iter <= 10000:
        raise ParameterError("max_iter", max_iter, "an integer from 1 to 10000")
    options = _symbolic(options or MpcOptions())
    _check_prefix(prefix)
    _check_exportable(options)
    ctl = make_controller(params or Params(), options)
    out = render(ctl, prefix, max_iter)
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, text in out["files"].items():
        atomic_write_text(d / name, text)
        paths[name] = str(d / name)
    return {"files": paths, "values": out["values"], "params": out["params"],
            "functions": out["functions"], "graph_sha256": out["graph_sha256"]}


#: The Cortex-M7 with a double-precision FPU (the issue's hardware target).
CORTEX_M7_FLAGS = ("-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard", "-mthumb")


def arm_sizes(folder, cc: str = "arm-none-eabi-gcc", size: str = "arm-none-eabi-size",
              opt: str = "-O2") -> dict | None:
    """Flash and RAM of an exported folder on a Cortex-M7 (``arm-none-eabi-size`` of the unit
    and of a caller's static workspace), or None when the cross compiler is not installed.

    Parameters
    ----------
    folder : str or os.PathLike
        A folder :func:`export_mpc` wrote.
    cc, size : str, optional
        The cross compiler and its ``size``.
    opt : str, optional
        The optimisation flag.

    Returns
    -------
    dict or None
        ``flash_bytes`` (text + data of the unit), ``static_ram_bytes`` (data + bss of the
        unit), ``workspace_bytes`` (the caller-owned workspace), the flags used.
    """
    if shutil.which(cc) is None or shutil.which(size) is None:
        return None
    d = Path(folder)
    text = (d / HEADER).read_text()
    m = re.search(r"typedef struct \{[^}]*\} (\w+)_params;", text)
    prefix = (m.group(1) + "_") if m else DEFAULT_PREFIX
    flags = ["-std=c99", opt, *CORTEX_M7_FLAGS, "-Wall", "-Wextra", "-Werror", "-pedantic"]
    with tempfile.TemporaryDirectory() as tmp:
        ws = Path(tmp) / "ws.c"
        ws.write_text(f'#include "{(d / HEADER).resolve()}"\n{prefix}workspace the_ws;\n')
        out = {}
        for name, src in (("unit", d / SOURCE), ("ws", ws)):
            obj = Path(tmp) / f"{name}.o"
            subprocess.run([cc, *flags, "-c", str(src), "-o", str(obj)], check=True,
                           capture_output=True)
            row = subprocess.run([size, str(obj)], check=True, capture_output=True,
                                 text=True).stdout.splitlines()[1].split()
            out[name] = [int(v) for v in row[:3]]
    return {"flash_bytes": out["unit"][0] + out["unit"][1],
            "static_ram_bytes": out["unit"][1] + out["unit"][2],
            "workspace_bytes": out["ws"][1] + out["ws"][2], "flags": [opt, *CORTEX_M7_FLAGS]}


def _symbolic(options: MpcOptions) -> MpcOptions:
    """The options with the symbolic stage functions (the generator's: no library needed)."""
    if not isinstance(options, MpcOptions):
        raise ParameterError("mpc options", options, "a hssv_casadi.control.mpc.MpcOptions")
    return dataclasses.replace(options, functions="symbolic")


# --- the copy make codegen writes (the C closed loop's) --------------------------------------
FLIGHT_DIR = "flight_mpc"
MANIFEST = "mpc_flight_manifest.json"
ID_HEADER = "mpc_flight_id.h"
LIB_NAME = "libhssv_mpc_flight.so"
#: Hand-written sources of the closed-loop library (codegen/flight/), part of its build id.
LOOP_SOURCES: tuple[str, ...] = (TEMPLATE_C, TEMPLATE_H, "mpc_closed_loop.c")
MANIFEST_VERSION = 1


def write_generated(out: Path) -> dict:
    """``make codegen``: the default MPC's folder in ``out/flight_mpc`` (prefix ``hssv_mpc_``),
    the build id header and ``out/mpc_flight_manifest.json`` (CasADi version, graph hash, C
    hash, the hand-written sources' hashes, build id)."""
    out = Path(out)
    ctl = make_controller(Params(), _symbolic(MpcOptions()))
    r = render(ctl, DEFAULT_PREFIX, QP_MAX_ITER)
    d = out / FLIGHT_DIR
    d.mkdir(parents=True, exist_ok=True)
    srcs = {n: codegen_info.sha256((SOURCE_DIR / n).read_text()) for n in LOOP_SOURCES}
    c_sha = codegen_info.sha256(r["files"][SOURCE])
    build_id = codegen_info.sha256(c_sha + json.dumps(srcs, sort_keys=True) + "hssv_mpc_flight")
    for name, text in r["files"].items():
        atomic_write_text(d / name, text)
    atomic_write_text(d / ID_HEADER, "/* Generated by make codegen: the MPC flight library's "
                      f'identity. */\n#define HSSV_MPC_FLIGHT_BUILD_ID "{build_id}"\n')
    manifest = {"manifest_version": MANIFEST_VERSION, "casadi_version": ca.__version__,
                "graph_sha256": r["graph_sha256"], "c_sha256": c_sha,
                "h_sha256": codegen_info.sha256(r["files"][HEADER]),
                "sources_sha256": srcs, "build_id": build_id,
                "ocp_sha256": ocp_fingerprint(ctl), "qp_max_iter": QP_MAX_ITER, "values": r["values"],
                "params": r["params"], "functions": r["functions"]}
    atomic_write_text(out / MANIFEST, json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return manifest


if __name__ == "__main__":   # make codegen: python -m hssv_casadi.flight.mpc_export OUT
    import sys
    write_generated(Path(sys.argv[1] if len(sys.argv) > 1 else "generated"))
