"""Translate CasADi's generated scalar step into GCC vector-extension C (one lane a trajectory).

Used by ``codegen/generate.py`` at every code generation: it reads the body of the
``casadi_fN`` that implements an exported Function (``hssv_step_pd``) from the generated C and
rewrites every statement into the same operation on ``vd`` vectors (``HSSV_W`` doubles), so
that lane i of the result is, operation by operation, what the scalar code computes for
trajectory i:

* ``+ - * /``, ``casadi_sq``, ``casadi_fabs``, ``sqrt``: the same IEEE operations on vectors;
* comparisons, ``!``, ``&&``, ``||``: lane masks turned back into 0.0/1.0 doubles;
* ``c ? a : b``: a bitwise select;
* ``casadi_fmin``/``casadi_fmax``: selects (identical to fmin/fmax for non-NaN lanes);
* ``pow``: libm's pow lane by lane (``hssv_vpow``);
* libm calls (``sin``, ``cos``, ...): the same libm function per lane, through a per-call-site
  cache (:c:func:`hssv_vcall` in ``codegen/batch_simd.h``): when the argument vector is bitwise
  the one of the previous step (``sin(omega dt/2)``, or ``sin(omega t)`` with omega = 0) the
  cached value is reused, and when all lanes share one argument one scalar call serves them all.
  The results are therefore bitwise those of the scalar path.

Any statement the translator does not know is refused with the line, so a change of CasADi's
output cannot silently produce wrong vector code.
"""

from __future__ import annotations

import re

_NUM = r"[-+]?(?:\d+\.?\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?)"
_VAR = r"a\d+"
_OPND = rf"(?:{_VAR}|{_NUM})"

_RE_DECL = re.compile(r"^casadi_real\s+(.*);$")
_RE_ARG = re.compile(rf"^({_VAR})=arg\[(\d+)\]\? arg\[\2\]\[(\d+)\] : 0;$")
_RE_CONST = re.compile(rf"^({_VAR})=({_NUM});$")
_RE_COPY = re.compile(rf"^({_VAR})=({_VAR});$")
_RE_BIN = re.compile(rf"^({_VAR})=\(({_OPND})(\+|-|\*|/|<=|>=|<|>|==|!=|&&|\|\|)({_OPND})\);$")
_RE_NOT = re.compile(rf"^({_VAR})=\(!({_VAR})\);$")
_RE_NEG = re.compile(rf"^({_VAR})=\(-({_VAR})\);$")
_RE_SEL = re.compile(rf"^({_VAR})=\(({_VAR})\?({_OPND}):({_OPND})\);$")
_RE_CALL1 = re.compile(rf"^({_VAR})=([A-Za-z_]\w*)\(({_OPND})\);$")
_RE_CALL2 = re.compile(rf"^({_VAR})=([A-Za-z_]\w*)\(({_OPND}),({_OPND})\);$")
_RE_RES = re.compile(rf"^if \(res\[(\d+)\]!=0\) res\[\1\]\[(\d+)\]=({_VAR});$")

#: libm functions of one argument that go through the per-site cache.
LIBM1 = ("sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp", "log",
         "log1p", "expm1", "erf", "floor", "ceil")
_CMP = {"<", "<=", ">", ">=", "==", "!="}


class TranslationError(RuntimeError):
    """The generated C contains a statement the translator does not know."""


def function_body(c_src: str, exported: str) -> tuple[str, str]:
    """(name of the casadi_fN implementing ``exported``, its body) from the generated C."""
    m = re.search(rf"CASADI_SYMBOL_EXPORT int {re.escape(exported)}\(const casadi_real\*\* arg,"
                  rf"[^)]*\)\s*\{{\s*return (casadi_f\d+)\(arg, res, iw, w, mem\);", c_src)
    if not m:
        raise TranslationError(f"no wrapper for {exported} in the generated C")
    fname = m.group(1)
    m2 = re.search(rf"^static int {fname}\(const casadi_real\*\* arg, casadi_real\*\* res, "
                   rf"casadi_int\* iw, casadi_real\* w, int mem\) \{{\n(.*?)^\}}", c_src,
                   re.S | re.M)
    if not m2:
        raise TranslationError(f"no body for {fname} ({exported})")
    return fname, m2.group(1)


def _o(tok: str) -> str:
    return tok if re.fullmatch(_VAR, tok) else f"vb({tok})"


_STEP_PARAMS = "const vd *X, vd T, vd DT, const vd *PD, vd *XN, vd *SIG, hssv_vcache *cache"


def translate(c_src: str, exported: str, vname: str, inputs: dict[int, str],
              outputs: dict[int, str], params: str = _STEP_PARAMS) -> tuple[str, int]:
    """Vector C of ``exported``; returns (code of ``static inline void vname(...)``, n_sites).

    ``inputs`` maps an argument index to a C expression: ``"X[{j}]"`` for a vector input
    (``{j}`` = element), or a plain name for a scalar-shaped input. ``outputs`` likewise maps a
    result index to ``"XN[{j}]"``-like lvalues; ``params`` is the C parameter list of the
    vector function (default: the constant-coefficient step's).
    """
    _, body = function_body(c_src, exported)
    out: list[str] = []
    n_sites = 0
    # Booleans (results of comparisons, !, &&, ||) are stored as 0.0/1.0 like the scalar code,
    # and their lane mask is kept alongside (vl m<n>) so that a select on them is one blend
    # rather than a compare and a blend; unused masks and doubles are removed by the compiler.
    mask_of: dict[str, str] = {}
    n_masks = 0

    def new_mask(expr: str, dest: str) -> None:
        nonlocal n_masks
        name = f"m{n_masks}"
        n_masks += 1
        out.append(f"  vl {name}={expr}; {dest}=vmask({name});")
        mask_of[dest] = name

    def mask(tok: str) -> str:
        return mask_of.get(tok) or f"({_o(tok)}!=vb(0.0))"

    for raw in body.splitlines():
        s = raw.strip()
        if not s or s == "return 0;":
            continue
        m = _RE_DECL.match(s)
        if m:
            out.append(f"  vd {m.group(1)};")
            continue
        dest = re.match(rf"^({_VAR})=", s)
        pending = dest.group(1) if dest else None
        if m := _RE_ARG.match(s):
            k, j = int(m.group(2)), int(m.group(3))
            if k not in inputs:
                raise TranslationError(f"{exported}: argument {k} not mapped: {s}")
            out.append(f"  {m.group(1)}={inputs[k].format(j=j)};")
        elif m := _RE_CONST.match(s):
            out.append(f"  {m.group(1)}=vb({m.group(2)});")
        elif m := _RE_COPY.match(s):
            out.append(f"  {m.group(1)}={m.group(2)};")
            if m.group(2) in mask_of:
                mask_of[m.group(1)] = mask_of[m.group(2)]
                continue
        elif m := _RE_BIN.match(s):
            d, a, op, b = m.groups()
            if op in _CMP:
                new_mask(f"({_o(a)}{op}{_o(b)})", d)
                continue
            if op in ("&&", "||"):
                new_mask(f"({mask(a)}{'&' if op == '&&' else '|'}{mask(b)})", d)
                continue
            out.append(f"  {d}=({_o(a)}{op}{_o(b)});")
        elif m := _RE_NOT.match(s):
            d, a = m.groups()
            new_mask(f"(~{mask_of[a]})" if a in mask_of else f"({a}==vb(0.0))", d)
            continue
        elif m := _RE_NEG.match(s):
            out.append(f"  {m.group(1)}=(-{m.group(2)});")
        elif m := _RE_SEL.match(s):
            d, c, a, b = m.groups()
            out.append(f"  {d}=vselm({mask(c)},{_o(a)},{_o(b)});")
        elif m := _RE_CALL1.match(s):
            d, fn, a = m.groups()
            a = _o(a)
            if fn == "casadi_sq":
                out.append(f"  {d}=({a}*{a});")
            elif fn in ("casadi_fabs", "fabs"):
                out.append(f"  {d}=vabs({a});")
            elif fn == "sqrt":
                out.append(f"  {d}=vsqrt({a});")
            elif fn == "casadi_sign":
                out.append(f"  {d}=vsign({a});")
            elif fn in LIBM1:
                out.append(f"  {d}=hssv_vcall({fn},{a},&cache[{n_sites}]);")
                n_sites += 1
            else:
                raise TranslationError(f"{exported}: unknown function {fn}: {s}")
        elif m := _RE_CALL2.match(s):
            d, fn, a, b = m.groups()
            if fn == "casadi_fmax":
                out.append(f"  {d}=vmax({_o(a)},{_o(b)});")
            elif fn == "pow":
                out.append(f"  {d}=hssv_vpow({_o(a)},{_o(b)});")
            elif fn == "casadi_fmin":
                out.append(f"  {d}=vmin({_o(a)},{_o(b)});")
            else:
                raise TranslationError(f"{exported}: unknown function {fn}: {s}")
        elif m := _RE_RES.match(s):
            k, j, v = int(m.group(1)), int(m.group(2)), m.group(3)
            if k not in outputs:
                raise TranslationError(f"{exported}: result {k} not mapped: {s}")
            out.append(f"  {outputs[k].format(j=j)}={v};")
            continue
        else:
            raise TranslationError(f"{exported}: statement not understood: {s!r}")
        if pending is not None:
            mask_of.pop(pending, None)  # reassigned: no longer the boolean it was
    n_cache = max(n_sites, 1)
    head = (f"/* {exported}, translated lane-wise by codegen/simd_translate.py */\n"
            f"#define {vname.upper()}_NCACHE {n_cache}\n"
            f"static inline void {vname}({params}) {{\n")
    return head + "\n".join(out) + "\n}\n", n_cache
