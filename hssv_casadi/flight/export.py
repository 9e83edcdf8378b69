"""One controller Function as a self-contained C99 library (docs/flight-code.md §1).

:func:`export_controller` writes ``hssv_controller.h`` / ``hssv_controller.c`` / ``README.md`` /
``export.json`` into a folder: CasADi's code generation of the Function (renamed with the
prefix, no header, no export macros, no ``main``, no memory objects) wrapped by the
``init`` / ``set_params`` / ``reset`` / ``step`` API on a caller-owned workspace whose arrays are
sized at export from the Function's work vectors (``sz_arg``, ``sz_res``, ``sz_iw``, ``sz_w``).

The exporter is generic over the controller Function: inputs ``y``, ``r`` (2), ``xhat``, ``pc``;
outputs ``u`` (2), ``xhat_next`` and optionally ``status`` (1, the MPC's solver status: 0 OK,
1 CAPPED, 2 FALLBACK, anything else an evaluation error).
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from ..base import files
from ..base.errors import ParameterError

HEADER, SOURCE = "hssv_controller.h", "hssv_controller.c"
INPUTS = ("y", "r", "xhat", "pc")
OUTPUTS = ("u", "xhat_next")
#: The status codes of the API, the same values for every design (docs/flight-code.md §1).
STATUS = {"OK": 0, "CAPPED": 1, "FALLBACK": 2, "ERR_ARG": -1, "ERR_PARAM": -2,
          "ERR_INPUT": -3, "ERR_EVAL": -4}
#: Bound written for "no bound" (the finite check refuses anything beyond it anyway).
NO_BOUND = 1.0e308
_PREFIX = re.compile(r"^[a-z][a-z0-9_]{0,30}_$")
_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,31}$")
#: CodeGenerator options: one translation unit without CasADi's header, its export macros, a
#: main or memory objects; double and int as CasADi's real and int (no long long on the MCU).
CODEGEN_OPTIONS = {"with_header": False, "with_export": False, "with_mem": False,
                   "main": False, "casadi_real": "double", "casadi_int": "int",
                   "verbose": False}


@dataclass(frozen=True)
class Block:
    """One named block of the flat parameters ``pc``: its default values, what it is, and the
    range ``[lo, hi]`` every entry must lie in (``set_params`` in the C refuses others)."""

    name: str
    values: np.ndarray
    doc: str
    lo: float = -np.inf
    hi: float = np.inf


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_controller` wrote: the folder, the prefix, the sizes and the files'
    SHA-256."""

    out_dir: Path
    prefix: str
    sizes: dict
    sha256: dict


def c_double(v: float) -> str:
    """A double literal that reads back to the same double (17 significant digits)."""
    s = repr(float(v))
    if s in ("inf", "-inf", "nan"):
        raise ParameterError("value", v, "a finite number")
    return s if any(ch in s for ch in ".e") else s + ".0"


def c_array(values) -> str:
    """A C initialiser ``{...}`` of ``values`` (flattened, row-major; one 0.0 if empty)."""
    vals = [c_double(v) for v in np.ravel(values)] or ["0.0"]
    lines = [", ".join(vals[i:i + 4]) for i in range(0, len(vals), 4)]
    return "{\n    " + ",\n    ".join(lines) + "\n}"


def _check_function(fn) -> tuple[int, int, int, bool]:
    if not isinstance(fn, ca.Function):
        raise ParameterError("controller Function", type(fn).__name__, "a casadi.Function")
    names_in, names_out = tuple(fn.name_in()), tuple(fn.name_out())
    status = names_out == OUTPUTS + ("status",)
    if names_in != INPUTS or not (names_out == OUTPUTS or status):
        raise ParameterError(f"Function {fn.name()} interface", (names_in, names_out),
                             f"inputs {INPUTS} and outputs {OUTPUTS} (+ 'status')")
    for i in range(fn.n_in()):
        if fn.size2_in(i) != 1 or not fn.sparsity_in(i).is_dense():
            raise ParameterError(f"Function {fn.name()} input {fn.name_in(i)}",
                                 fn.size_in(i), "a dense column")
    for i in range(fn.n_out()):
        if fn.size2_out(i) != 1 or not fn.sparsity_out(i).is_dense():
            raise ParameterError(f"Function {fn.name()} output {fn.name_out(i)}",
                                 fn.size_out(i), "a dense column")
    if fn.size1_in("r") != 2 or fn.size1_out("u") != 2:
        raise ParameterError(f"Function {fn.name()} sizes of r and u",
                             (fn.size1_in("r"), fn.size1_out("u")), "(2, 2)")
    if fn.size1_in("xhat") != fn.size1_out("xhat_next"):
        raise ParameterError(f"Function {fn.name()} xhat / xhat_next sizes",
                             (fn.size1_in("xhat"), fn.size1_out("xhat_next")), "equal sizes")
    if status and fn.size1_out("status") != 1:
        raise ParameterError(f"Function {fn.name()} status size", fn.size1_out("status"), "1")
    return fn.size1_in("y"), fn.size1_in("xhat"), fn.size1_in("pc"), status


def _check_blocks(params, npc: int) -> tuple[Block, ...]:
    if isinstance(params, Block):
        params = (params,)
    if not isinstance(params, (list, tuple)):
        params = (Block("pc", np.asarray(params, float), "the controller's flat parameters"),)
    seen = set()
    for b in params:
        if not isinstance(b, Block):
            raise ParameterError("params", type(b).__name__, "Block objects or one flat array")
        if not _IDENT.match(b.name) or b.name in seen:
            raise ParameterError("parameter block name", b.name,
                                 "a unique C identifier of at most 32 characters")
        seen.add(b.name)
        v = np.asarray(b.values, float)
        if v.ndim > 2 or v.size == 0 or not np.all(np.isfinite(v)):
            raise ParameterError(f"parameter block {b.name}", b.values,
                                 "a non-empty finite scalar, vector or matrix")
        if not (b.lo <= b.hi) or np.any(v < b.lo) or np.any(v > b.hi):
            raise ParameterError(f"parameter block {b.name}", v.tolist(),
                                 f"values within [{b.lo:g}, {b.hi:g}]")
    total = sum(int(np.size(b.values)) for b in params)
    if total != npc:
        raise ParameterError("params size", total, f"{npc}, the size of the Function's pc")
    return tuple(params)


def _renamed(fn: ca.Function, name: str) -> ca.Function:
    """``fn`` under the C name ``name`` (an SX Function re-expressed, an MX one wrapped)."""
    if fn.is_a("SXFunction"):
        ins = fn.sx_in()
    else:
        ins = fn.mx_in()
    return ca.Function(name, ins, fn.call(ins), list(fn.name_in()), list(fn.name_out()))


def generated_code(fn: ca.Function, prefix: str) -> tuple[str, dict]:
    """CasADi's C of ``fn`` as ``<prefix>eval`` (one translation unit, no header) and its
    work-vector sizes."""
    f = _renamed(fn, prefix + "eval")
    cg = ca.CodeGenerator(prefix + "cg", CODEGEN_OPTIONS)
    cg.add(f)
    sizes = {"sz_arg": int(f.sz_arg()), "sz_res": int(f.sz_res()), "sz_iw": int(f.sz_iw()),
             "sz_w": int(f.sz_w())}
    return cg.dump(), sizes


def _header(P: str, U: str, n: dict, blocks, description: str, status: bool) -> str:
    fields = []
    for b in blocks:
        size = int(np.size(b.values))
        shape = "x".join(map(str, np.shape(b.values))) or "scalar"
        decl = f"double {b.name};" if np.ndim(b.values) == 0 else f"double {b.name}[{size}];"
        fields.append(f"    {decl:<28}/* {b.doc} ({shape}) */")
    return f"""/* {HEADER}: the exported controller "{P}" (docs/flight-code.md).
 * {description}
 * Generated by hssv export; do not edit. C99, no allocation, no I/O. */
#ifndef {U}CONTROLLER_H
#define {U}CONTROLLER_H

#ifdef __cplusplus
extern "C" {{
#endif

#define {U}NY {n['ny']}
#define {U}NR 2
#define {U}NU 2
#define {U}NX {n['nx']}
#define {U}NP {n['np']}
#define {U}PERIOD {c_double(n['period'])}
#define {U}HAS_STATUS_OUTPUT {1 if status else 0}

#define {U}OK 0
#define {U}CAPPED 1
#define {U}FALLBACK 2
#define {U}ERR_ARG (-1)
#define {U}ERR_PARAM (-2)
#define {U}ERR_INPUT (-3)
#define {U}ERR_EVAL (-4)

/* CasADi's work vectors of this design (Function.sz_arg/sz_res/sz_iw/sz_w at export) */
#define {U}SZ_ARG {n['sz_arg']}
#define {U}SZ_RES {n['sz_res']}
#define {U}SZ_IW {n['sz_iw']}
#define {U}SZ_W {n['sz_w']}

/* the parameters: named blocks in the order of the flat pc */
typedef struct {{
{chr(10).join(fields)}
}} {P}params;

/* caller-owned; every array has a fixed size (at least 1: C99 has no empty arrays) */
typedef struct {{
    {P}params params;
    double pc[{U}NP];
    double xhat[{max(n['nx'], 1)}];
    double xhat_next[{max(n['nx'], 1)}];
    double xhat0[{max(n['nx'], 1)}];
    double u_next[{U}NU];
    double u_last[{U}NU];
    double status_out[1];
    const double *arg[{max(n['sz_arg'], 1)}];
    double *res[{max(n['sz_res'], 1)}];
    int iw[{max(n['sz_iw'], 1)}];
    double w[{max(n['sz_w'], 1)}];
    unsigned long steps;
    unsigned long magic;
}} {P}workspace;

#define {U}WORKSPACE_BYTES (sizeof({P}workspace))

void {P}default_params({P}params *params);
int {P}init({P}workspace *ws, const {P}params *params);
int {P}set_params({P}workspace *ws, const {P}params *params);
int {P}reset({P}workspace *ws, const double *xhat0);
int {P}step({P}workspace *ws, const double *y, const double *r, double *u);
const char *{P}status_name(int status);

#ifdef __cplusplus
}}
#endif

#endif
"""


def _wrapper(P: str, U: str, n: dict, blocks, xhat0, status: bool) -> str:
    defaults, pack, lo, hi = [], [], [], []
    off = 0
    for b in blocks:
        size = int(np.size(b.values))
        vals = np.ravel(b.values)
        if np.ndim(b.values) == 0:
            defaults.append(f"    params->{b.name} = {c_double(vals[0])};")
            pack.append(f"    pc[{off}] = params->{b.name};")
        else:
            defaults.append(f"    {{ static const double v[{size}] = {c_array(vals)};\n"
                            f"      memcpy(params->{b.name}, v, sizeof v); }}")
            pack.append(f"    memcpy(pc + {off}, params->{b.name}, {size} * sizeof(double));")
        lo += [max(b.lo, -NO_BOUND)] * size
        hi += [min(b.hi, NO_BOUND)] * size
        off += size
    status_call = (f"""    s = (int) ws->status_out[0];
    if (ws->status_out[0] != (double) s || s < {U}OK || s > {U}FALLBACK) return {U}ERR_EVAL;
""" if status else f"    s = {U}OK;\n")
    return f"""
/* ---- the API (docs/flight-code.md §1) ---- */
#include "{HEADER}"
#include <string.h>

#define {U}MAGIC 0x48535356UL

static const double {P}lo[{U}NP] = {c_array(lo)};
static const double {P}hi[{U}NP] = {c_array(hi)};
static const double {P}xhat0_default[{max(n['nx'], 1)}] = {c_array(xhat0 if n['nx'] else [0.0])};

/* finite: v - v is 0 for finite v, NaN for an infinity or a NaN (no libm call) */
static int {P}finite(const double *v, int n) {{
    int i;
    for (i = 0; i < n; ++i) if (!(v[i] - v[i] == 0.0)) return 0;
    return 1;
}}

void {P}default_params({P}params *params) {{
    if (!params) return;
{chr(10).join(defaults)}
}}

static void {P}pack(const {P}params *params, double *pc) {{
{chr(10).join(pack)}
}}

int {P}set_params({P}workspace *ws, const {P}params *params) {{
    double pc[{U}NP];
    int i;
    if (!ws || !params || ws->magic != {U}MAGIC) return {U}ERR_ARG;
    {P}pack(params, pc);
    if (!{P}finite(pc, {U}NP)) return {U}ERR_PARAM;
    for (i = 0; i < {U}NP; ++i)
        if (pc[i] < {P}lo[i] || pc[i] > {P}hi[i]) return {U}ERR_PARAM;
    memcpy(&ws->params, params, sizeof *params);
    memcpy(ws->pc, pc, sizeof pc);
    return {U}OK;
}}

int {P}reset({P}workspace *ws, const double *xhat0) {{
    if (!ws || ws->magic != {U}MAGIC) return {U}ERR_ARG;
    if (xhat0 && !{P}finite(xhat0, {U}NX)) return {U}ERR_INPUT;
    if ({U}NX > 0) memcpy(ws->xhat, xhat0 ? xhat0 : ws->xhat0, {U}NX * sizeof(double));
    memset(ws->u_last, 0, sizeof ws->u_last);
    ws->steps = 0;
    return {U}OK;
}}

int {P}init({P}workspace *ws, const {P}params *params) {{
    {P}params defaults;
    int s;
    if (!ws) return {U}ERR_ARG;
    memset(ws, 0, sizeof *ws);
    ws->magic = {U}MAGIC;
    if (!params) {{
        {P}default_params(&defaults);
        params = &defaults;
    }}
    s = {P}set_params(ws, params);
    if (s != {U}OK) {{
        ws->magic = 0;
        return s;
    }}
    memcpy(ws->xhat0, {P}xhat0_default, sizeof ws->xhat0);
    return {P}reset(ws, 0);
}}

int {P}step({P}workspace *ws, const double *y, const double *r, double *u) {{
    int s;
    if (!ws || !y || !r || !u || ws->magic != {U}MAGIC) return {U}ERR_ARG;
    memcpy(u, ws->u_last, sizeof ws->u_last);
    if (!{P}finite(y, {U}NY) || !{P}finite(r, {U}NR)) return {U}ERR_INPUT;
    ws->arg[0] = y;
    ws->arg[1] = r;
    ws->arg[2] = ws->xhat;
    ws->arg[3] = ws->pc;
    ws->res[0] = ws->u_next;
    ws->res[1] = ws->xhat_next;
{"    ws->res[2] = ws->status_out;" if status else ""}
    if ({P}eval(ws->arg, ws->res, ws->iw, ws->w, 0) != 0) return {U}ERR_EVAL;
    if (!{P}finite(ws->u_next, {U}NU) || !{P}finite(ws->xhat_next, {U}NX)) return {U}ERR_EVAL;
{status_call}    if ({U}NX > 0) memcpy(ws->xhat, ws->xhat_next, {U}NX * sizeof(double));
    memcpy(ws->u_last, ws->u_next, sizeof ws->u_last);
    memcpy(u, ws->u_next, sizeof ws->u_next);
    ws->steps += 1;
    return s;
}}

const char *{P}status_name(int status) {{
    switch (status) {{
{chr(10).join(f'    case {v}: return "{k}";' for k, v in STATUS.items())}
    default: return "UNKNOWN";
    }}
}}
"""


def _readme(P: str, U: str, n: dict, blocks, description: str, y_names, xhat_names,
            status: bool) -> str:
    rows = "\n".join(
        f"| `{b.name}` | {np.size(b.values)} | "
        f"{'-inf' if b.lo == -np.inf else f'{b.lo:g}'} .. "
        f"{'inf' if b.hi == np.inf else f'{b.hi:g}'} | {b.doc} |" for b in blocks)
    return f"""# Exported controller `{P}`

{description}

Generated by `hssv export` from the CasADi Function of the design (docs/flight-code.md of
hssv_casadi): `{HEADER}` and `{SOURCE}`, C99, one translation unit. No allocation, no I/O,
no exit: the object calls only libm, `memcpy` and `memset`.

- controller period `{U}PERIOD` = {n['period']:g} s: call `{P}step` once a period, hold `u`
- `y` ({n['ny']}): {", ".join(y_names) if y_names else "see the design"}
- `r` (2): depth reference [m], its rate [m/s]
- `u` (2): servo commands [delta_c, delta_f] [rad]
- `xhat` ({n['nx']}): {", ".join(xhat_names) if xhat_names else "the controller's state"}
- status output from the Function: {"yes (the solver's status)" if status else "no (OK or an error)"}
- workspace: `sizeof({P}workspace)` bytes, caller-owned (CasADi work vectors: sz_arg
  {n['sz_arg']}, sz_res {n['sz_res']}, sz_iw {n['sz_iw']}, sz_w {n['sz_w']})

## Parameters (`{P}params`, changeable at run time with `{P}set_params`)

| block | entries | range | what |
|---|---|---|---|
{rows}

Every entry must be finite and within its range, else `{P}set_params` returns
`{U}ERR_PARAM` and the previous parameters stay in force. A matrix block's order is in its
description (row-major unless it says column-major).

## Build

```
cc -std=c99 -Wall -Wextra -Werror -pedantic -O2 -c {SOURCE}
arm-none-eabi-gcc -mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard -mthumb -O2 -std=c99 -c {SOURCE}
```

## Use

```c
#include "{HEADER}"
static {P}workspace ws;
/* once */   {P}init(&ws, NULL);          /* NULL: the exported parameters */
/* optional */ {P}reset(&ws, xhat0);       /* the controller state at the first sample */
/* every {n['period']:g} s */ status = {P}step(&ws, y, r, u);   /* < 0: u holds the last good command */
```
"""


def export_controller(fn: ca.Function, params, out_dir, prefix: str = "hssv_ctrl_", *,
                      xhat0=None, period: float, description: str = "",
                      y_names=(), xhat_names=()) -> ExportResult:
    """Write the C library of the controller Function ``fn`` into ``out_dir``.

    Parameters
    ----------
    fn : casadi.Function
        Inputs ``y``, ``r`` (2), ``xhat``, ``pc``; outputs ``u`` (2), ``xhat_next`` (and
        optionally ``status`` (1): 0 OK, 1 CAPPED, 2 FALLBACK).
    params : sequence of Block, or array
        The default parameters: named blocks in the order of ``pc``, or one flat array.
    out_dir : path
        The folder to write (created).
    prefix : str
        The C prefix of every symbol: lower-case letters, digits, ``_``, ending in ``_``.
    xhat0 : array, optional
        The controller state :c:func:`init` and :c:func:`reset` start from (default 0).
    period : float
        The controller period [s] the design is discretised at.
    description, y_names, xhat_names
        For the header and the folder's README.

    Returns
    -------
    ExportResult
        The folder, the prefix, the sizes and the SHA-256 of the files written.

    Raises
    ------
    ParameterError
        A Function of another interface, a bad prefix, parameters that do not match ``pc``
        or are not finite, a bad ``xhat0`` or period.
    """
    if not isinstance(prefix, str) or not _PREFIX.match(prefix):
        raise ParameterError("prefix", prefix, "a C prefix: a lower-case letter, then letters, "
                             "digits or '_', ending in '_', at most 32 characters")
    ny, nx, npc, status = _check_function(fn)
    blocks = _check_blocks(params, npc)
    x0 = np.zeros(nx) if xhat0 is None else np.asarray(xhat0, float).ravel()
    if x0.shape != (nx,) or not np.all(np.isfinite(x0)):
        raise ParameterError("xhat0", xhat0, f"{nx} finite numbers")
    if not (isinstance(period, float) and 0.0 < period < 10.0):
        raise ParameterError("period", period, "a controller period in seconds, (0, 10)")
    code, sizes = generated_code(fn, prefix)
    n = {"ny": ny, "nx": nx, "np": npc, "period": period, **sizes}
    U = prefix.upper()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    source = (f"/* {SOURCE}: the exported controller \"{prefix}\" (docs/flight-code.md).\n"
              f" * Generated by hssv export from CasADi {ca.__version__}; do not edit. */\n"
              "/* CasADi's generated functions have the fixed signature (arg, res, iw, w, mem)\n"
              " * whether they use it or not: only that warning is silenced, only here. */\n"
              "#if defined(__GNUC__)\n#pragma GCC diagnostic push\n"
              "#pragma GCC diagnostic ignored \"-Wunused-parameter\"\n#endif\n"
              + code +
              "#if defined(__GNUC__)\n#pragma GCC diagnostic pop\n#endif\n"
              + _wrapper(prefix, U, n, blocks, x0, status))
    texts = {HEADER: _header(prefix, U, n, blocks, description or fn.name(), status),
             SOURCE: source,
             "README.md": _readme(prefix, U, n, blocks, description or fn.name(), y_names,
                                  xhat_names, status)}
    sha = {}
    for name, text in texts.items():
        files.atomic_write_text(out / name, text)
        sha[name] = hashlib.sha256(text.encode()).hexdigest()
    files.atomic_write_json(out / "export.json", {
        "prefix": prefix, "function": fn.name(), "casadi": ca.__version__, "sizes": n,
        "status_output": status, "blocks": [{"name": b.name, "size": int(np.size(b.values)),
                                             "lo": b.lo if np.isfinite(b.lo) else None,
                                             "hi": b.hi if np.isfinite(b.hi) else None} for b in blocks],
        "pc": np.concatenate([np.ravel(b.values) for b in blocks]).tolist(),
        "xhat0": x0.tolist(), "sha256": sha})
    return ExportResult(out, prefix, n, sha)
