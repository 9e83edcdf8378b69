"""`make codegen`: write the deterministic C of every exported Function into generated/.

Writes, atomically:
  generated/hssv_gen.c, generated/hssv_gen.h   CasADi-generated code
  generated/hssv_config.h                      sizes and the build id for codegen/sim_driver.c
  generated/manifest.json                      what the loader checks (hssv_casadi.runtime.library)
  generated/hssv_mpc_gen.c, hssv_mpc_id.c,
  generated/mpc_manifest.json                  the MPC's functions (hssv_casadi.control.mpc.mpc_compiled)
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import casadi as ca

# the installed package (`make setup` installs it editable); simd_translate sits next to this
# script, whose folder Python searches first
import simd_translate
from hssv_casadi.base import vectors as layout
from hssv_casadi.runtime import metrics
from hssv_casadi.codegen import identity as codegen_info
from hssv_casadi.base.files import atomic_write_text, repository_root
from hssv_casadi.model.functions import STEP_MODES, BuildOptions, build
from hssv_casadi.control.mpc.mpc_compiled import write_generated as write_mpc

from hssv_casadi.model.coefficients import PD_INDEX, unpack
from hssv_casadi.model import sampled_law, sensors

HERE = Path(__file__).resolve().parent  # the hand-written C sources

#: The derivation split for a profile whose table moves only some entries (docs/envelope.md
#: §1): the raw entries each split holds fixed along the table (the vehicle's constants; and
#: sigma in "speed"). ``hssv_derive_pre_<split>(p) -> aux`` computes, once a run, every
#: subexpression of hssv_derive that depends on those entries only (CasADi's
#: extract_parametric on the derive graph); ``hssv_derive_at_<split>(p, aux) -> pd`` the rest,
#: at every stage time (it still reads fixed entries that enter bare, e.g. L). The same operations on the same values as hssv_derive, hence the same
#: bits, while the entries held fixed are bitwise those the pre-step saw (the C loop checks
#: the table before it picks a split, and derives in full otherwise).
#: Tried in this order: "v" holds fixed every entry but V that pd does not merely copy (a
#: speed profile: only V, and copied entries such as a schedule's K or trim, move), "speed"
#: the vehicle's constants and sigma (a schedule's b moves too), "flow" the vehicle's constants.
DERIVE_SPLITS: dict[str, tuple[str, ...] | None] = {
    "v": None,
    "speed": ("g", "m", "L", "n", "Rn", "R", "sigma", "Cx0", "rho", "s"),
    "flow": ("g", "m", "L", "n", "Rn", "R", "Cx0", "rho", "s"),
}


def derive_splits(fns: dict) -> dict[str, tuple[ca.Function, ca.Function, list[int], dict]]:
    """split -> (pre, at, indices of the fixed entries, layout), from the graph of hssv_derive.

    ``at`` returns only the entries of pd that are computed (``layout["comp"]``: their pd
    indices); the others are a raw entry copied (``layout["pass_pd"]`` from
    ``layout["pass_p"]``: the C loop copies those that move) or fixed along the table (a
    constant, or what ``pre`` computes: the loop keeps them from the derivation at t0)."""
    derive = fns["hssv_derive"]
    names = layout.param_names()
    p = ca.SX.sym("p", derive.size1_in(0))
    pd = derive(p)
    # the raw entries that pd only copies (every entry of pd that depends on them is them)
    dep = ca.jacobian(pd, p).sparsity()
    copied = set()
    for j in range(p.numel()):
        rows = {k for k in range(pd.numel()) if dep.has_nz(k, j)}
        if rows and all(ca.is_equal(pd[k], p[j]) for k in rows):
            copied.add(j)
    out = {}
    for split, fixed in DERIVE_SPLITS.items():
        if fixed is None:
            idx = [j for j in range(p.numel()) if j != names.index("V") and j not in copied]
        else:
            idx = [names.index(n) for n in fixed]
        expr, syms, pars = ca.extract_parametric(pd, ca.vertcat(*[p[i] for i in idx]))
        aux, vals = ca.vertcat(*syms), ca.vertcat(*pars)
        comp, pass_pd, pass_p = [], [], []
        for k in range(expr.numel()):
            e = expr[k]
            if e.is_constant():
                continue
            if e.is_symbolic():
                hit = [j for j in range(p.numel()) if ca.is_equal(e, p[j])]
                if hit:
                    pass_pd.append(k)
                    pass_p.append(hit[0])
                continue   # an aux symbol: fixed along the table
            comp.append(k)
        pre = ca.Function(f"hssv_derive_pre_{split}", [p], [vals], ["p"], ["aux"])
        at = ca.Function(f"hssv_derive_at_{split}", [p, aux],
                         [ca.vertcat(*[expr[k] for k in comp])], ["p", "aux"], ["pd"])
        out[split] = (pre, at, idx, {"comp": comp, "pass_pd": pass_pd, "pass_p": pass_p})
    return out


class _Scatter:
    """An output format for simd_translate: nonzero j of the output goes to PD[index[j]]."""

    def __init__(self, fmt: str, index: list[int]) -> None:
        self.fmt, self.index = fmt, index

    def format(self, j) -> str:
        return self.fmt.format(j=self.index[int(j)])


#: The steps along a profile and with the memory, and their stage coefficient inputs: each also
#: specialised for the servo modes of STEP_MODES, as hssv_step_pd is (hssv_step_pd_<mode>).
MODE_FAMILIES: dict[str, tuple[int, ...]] = {
    "hssv_step_prof": (3, 4, 5), "hssv_step_mem": (3,), "hssv_step_prof_mem": (3, 4, 5),
}


def mode_steps(fns: dict, order: int) -> dict[str, ca.Function]:
    """``<family>_<mode>``: the family's step called with the servo mode's flags as constants
    in its coefficient inputs (CasADi folds the other modes' selects away, as for
    hssv_step_pd_<mode>): same signature, same results for a run of that mode, fewer
    instructions. The C loops pick one when the mode does not move along the table."""
    npd = fns["hssv_step_pd"].size1_in(3)
    pd = ca.SX.sym("pd", npd)
    c = unpack(pd, order)
    where = {name: [i for i in range(npd) if ca.is_equal(pd[i], getattr(c, name))]
             for name in ("limits_on", "lag_on")}
    if any(len(v) != 1 for v in where.values()):
        raise RuntimeError(f"internal: the servo flags in pd: {where}")
    i_lim, i_lag = where["limits_on"][0], where["lag_on"][0]
    out = {}
    for family, stage_args in MODE_FAMILIES.items():
        f = fns[family]
        for mode, (lim, lag) in STEP_MODES.items():
            args = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
            call = list(args)
            for a in stage_args:
                v = [args[a][j] for j in range(npd)]
                v[i_lim], v[i_lag] = ca.SX(lim), ca.SX(lag)
                call[a] = ca.vertcat(*v)
            name = f"{family}_{mode}"
            out[name] = ca.Function(name, args, f(*call), f.name_in(), f.name_out())
    return out


def batch_step_simd(c_src: str, splits: dict) -> str:
    """The batch step as GCC vector C, translated from the generated scalar C (every build)."""
    # the general step, and the steps specialised for each servo mode (batch_block.c picks
    # one when every lane of a block has that mode)
    parts, n_cache = [], []
    for exported, vname in [(codegen_info.BATCH_STEP, "hssv_step_v")] + [
            (f"{codegen_info.BATCH_STEP}_{m}", f"hssv_step_v_{m}") for m in STEP_MODES]:
        code, n = simd_translate.translate(
            c_src, exported, vname,
            inputs={0: "X[{j}]", 1: "T", 2: "DT", 3: "PD[{j}]"},
            outputs={0: "XN[{j}]", 1: "SIG[{j}]"})
        parts.append(code)
        n_cache.append(n)
    # the profile step: coefficients at the three stage times (docs/envelope.md §1)
    for suffix in [""] + [f"_{m}" for m in STEP_MODES]:
        code, n = simd_translate.translate(
            c_src, codegen_info.PROFILE_STEP + suffix, "hssv_step_v_prof" + suffix,
            inputs={0: "X[{j}]", 1: "T", 2: "DT", 3: "PD[{j}]", 4: "PDH[{j}]", 5: "PD1[{j}]"},
            outputs={0: "XN[{j}]", 1: "SIG[{j}]"},
            params="const vd *X, vd T, vd DT, const vd *PD, const vd *PDH, const vd *PD1, "
                   "vd *XN, vd *SIG, hssv_vcache *cache")
        parts.append(code)
        n_cache.append(n)
    # the derivation, for the coefficients along a profile (docs/envelope.md §1)
    code, n = simd_translate.translate(
        c_src, "hssv_derive", "hssv_derive_v", inputs={0: "P[{j}]"}, outputs={0: "PD[{j}]"},
        params="const vd *P, vd *PD")
    parts.append(code)
    n_cache.append(n)
    # the derivation along a profile that moves only the split's entries: aux once a run
    for split, (_, at, _, lay) in splits.items():
        code, n = simd_translate.translate(
            c_src, at.name(), f"{at.name()}_v", inputs={0: "P[{j}]", 1: "AUX[{j}]"},
            outputs={0: _Scatter("PD[{j}]", lay["comp"])},
            params="const vd *P, const vd *AUX, vd *PD")
        parts.append(code)
        n_cache.append(n)
    # the step with the cavity's memory: the delayed depths are lane vectors
    for suffix in [""] + [f"_{m}" for m in STEP_MODES]:
        code, n = simd_translate.translate(
            c_src, "hssv_step_mem" + suffix, "hssv_step_v_mem" + suffix,
            inputs={0: "X[{j}]", 1: "T", 2: "DT", 3: "PD[{j}]", 4: "ZD0", 5: "ZDH", 6: "ZD1"},
            outputs={0: "XN[{j}]", 1: "SIG[{j}]"},
            params="const vd *X, vd T, vd DT, const vd *PD, vd ZD0, vd ZDH, vd ZD1, vd *XN, "
                   "vd *SIG, hssv_vcache *cache")
        parts.append(code)
        n_cache.append(n)
    # the memory along a profile: the profile step's coefficients and the delayed depths
    for suffix in [""] + [f"_{m}" for m in STEP_MODES]:
        code, n = simd_translate.translate(
            c_src, "hssv_step_prof_mem" + suffix, "hssv_step_v_prof_mem" + suffix,
            inputs={0: "X[{j}]", 1: "T", 2: "DT", 3: "PD[{j}]", 4: "PDH[{j}]", 5: "PD1[{j}]",
                    6: "ZD0", 7: "ZDH", 8: "ZD1"},
            outputs={0: "XN[{j}]", 1: "SIG[{j}]"},
            params="const vd *X, vd T, vd DT, const vd *PD, const vd *PDH, const vd *PD1, "
                   "vd ZD0, vd ZDH, vd ZD1, vd *XN, vd *SIG, hssv_vcache *cache")
        parts.append(code)
        n_cache.append(n)
    # the step with the command held (the sampled loop, docs/sensors.md §4): U a lane vector
    for suffix in [""] + [f"_{m}" for m in STEP_MODES]:
        code, n = simd_translate.translate(
            c_src, codegen_info.HELD_STEP + suffix, "hssv_step_v_held" + suffix,
            inputs={0: "X[{j}]", 1: "T", 2: "DT", 3: "PD[{j}]", 4: "U[{j}]"},
            outputs={0: "XN[{j}]", 1: "SIG[{j}]"},
            params="const vd *X, vd T, vd DT, const vd *PD, const vd *U, vd *XN, vd *SIG, "
                   "hssv_vcache *cache")
        parts.append(code)
        n_cache.append(n)
    at_v = ", ".join(f"{at.name()}_v" for _, at, _, _ in splits.values())
    return ("/* Generated by codegen/generate.py from hssv_gen.c: do not edit. */\n"
            + "\n".join(parts) + f"#define HSSV_STEP_V_MAX_NCACHE {max(n_cache)}\n"
            + f"#define HSSV_SPLIT_AT_V_FNS {{{at_v}}}\n")


def batch_config(manifest: dict) -> str:
    """Indices and constants the batch C needs, from hssv_casadi.base.vectors and .metrics."""
    sig = {n: i for i, n in enumerate(layout.SIGNALS)}
    names = layout.param_names()
    cl = layout.PLANT_STATES
    lines = ["/* Generated by codegen/generate.py: indices for codegen/batch_*.c. */",
             "#ifndef HSSV_BATCH_CONFIG_H", "#define HSSV_BATCH_CONFIG_H",
             f'#define HSSV_BATCH_BUILD_ID "{manifest["batch_build_id"]}"']
    for n in ("delta_c", "delta_f", "delta_c_rate", "delta_f_rate", "delta_c_rate_demand",
              "delta_f_rate_demand", "delta_c_cmd", "delta_f_cmd", "planing_force", "immersion"):
        lines.append(f"#define HSSV_S_{n.upper()} {sig[n]}")
    lines += [f"#define HSSV_X_Z {cl.index('z')}", f"#define HSSV_X_W {cl.index('w')}",
              f"#define HSSV_P_DELTA_MAX {names.index('delta_max')}",
              f"#define HSSV_P_RATE_MAX {names.index('rate_max')}",
              f"#define HSSV_SETTLING_FRACTION {metrics.SETTLING_FRACTION!r}",
              f"#define HSSV_SETTLING_FLOOR_M {metrics.SETTLING_FLOOR_M!r}", "#endif", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=str(repository_root() / "generated"), help="output folder")
    ap.add_argument("--sim-chunk", type=int, default=BuildOptions().sim_chunk)
    ap.add_argument("--cflags", action="append", default=[], metavar="NAME=FLAGS",
                    help="compiler flags of one object kind (gen, driver, batch), recorded in "
                         "the manifest and checked against the libraries' build records")
    args = ap.parse_args(argv)
    options = BuildOptions(sim_chunk=args.sim_chunk)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fns = build(options)
    splits = derive_splits(fns)
    modes = mode_steps(fns, options.ladrc_order)

    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            gen = ca.CodeGenerator(codegen_info.C_BASENAME + ".c",
                                   {"with_header": True, "verbose": False})
            for name in codegen_info.EXPORTED:
                gen.add(fns[name])
            for pre, at, _, _ in splits.values():   # after the exported ones: their C unchanged
                gen.add(pre)
                gen.add(at)
            for f in modes.values():
                gen.add(f)
            gen.generate()
            c_src = Path(codegen_info.C_BASENAME + ".c").read_text()
            h_src = Path(codegen_info.C_BASENAME + ".h").read_text()
        finally:
            os.chdir(cwd)

    # the C loop's identity: its source and the header it shares with the batch driver
    driver_src = "".join((HERE / n).read_text() for n in codegen_info.DRIVER_SOURCES)
    step_simd_src = batch_step_simd(c_src, splits)
    batch_sources = {n: (HERE / n).read_text() for n in codegen_info.BATCH_SOURCES}
    manifest = codegen_info.make_manifest(fns, options, c_src, driver_src, step_simd_src,
                                          batch_sources)
    step = fns["hssv_step_pd"]
    derive = fns["hssv_derive"]
    loop_fns = [derive, step, fns[codegen_info.PROFILE_STEP], fns["hssv_step_mem"],
                              fns["hssv_step_prof_mem"]] + \
        [fns[f"hssv_step_pd_{m}"] for m in STEP_MODES] + \
        [f for pre, at, _, _ in splits.values() for f in (pre, at)] + list(modes.values()) + \
        [fns[n] for n in codegen_info.EXPORTED if n.startswith(("hssv_step_held", "hssv_meas",
                                                                 "hssv_ctrl_"))]

    def c_list(v):
        return "{" + ", ".join(map(str, v)) + "}"
    # the splits, in the order the loops try them (scalar_loop.h hssv_split_t)
    rows = []
    for split, (pre, _, idx, lay) in splits.items():
        rows.append(f"    {{{len(idx)}, {c_list(idx)}, {pre.size1_out(0)}, {len(lay['comp'])}, "
                    f"{c_list(lay['comp'])}, {len(lay['pass_pd'])}, {c_list(lay['pass_pd'])}, "
                    f"{c_list(lay['pass_p'])}}}")
    split_defs = [
        f"#define HSSV_N_SPLITS {len(splits)}",
        f"#define HSSV_SPLIT_MAX_NAUX {max(v[0].size1_out(0) for v in splits.values())}",
        f"#define HSSV_SPLIT_MAX_NCOMP {max(len(v[3]['comp']) for v in splits.values())}",
        "#define HSSV_SPLITS { \\\n" + ", \\\n".join(rows) + "}",
        f"#define HSSV_SPLIT_PRE_FNS {{{', '.join(v[0].name() for v in splits.values())}}}",
        f"#define HSSV_SPLIT_AT_FNS {{{', '.join(v[1].name() for v in splits.values())}}}"]
    for split, (pre, _, idx, lay) in splits.items():   # each by name (tests, readers)
        u = split.upper()
        split_defs += [f"#define HSSV_SPLIT_{u}_NAUX {pre.size1_out(0)}",
                       f"#define HSSV_SPLIT_{u}_FIXED {c_list(idx)}",
                       f"#define HSSV_SPLIT_{u}_COMP {c_list(lay['comp'])}",
                       f"#define HSSV_SPLIT_{u}_PASS_PD {c_list(lay['pass_pd'])}",
                       f"#define HSSV_SPLIT_{u}_PASS_P {c_list(lay['pass_p'])}"]
    names = layout.param_names()
    config = "\n".join([
        "/* Generated by codegen/generate.py: sizes and identity for sim_driver.c. */",
        "#ifndef HSSV_CONFIG_H",
        "#define HSSV_CONFIG_H",
        f'#define HSSV_BUILD_ID "{manifest["build_id"]}"',
        f"#define HSSV_NX {step.size1_in(0)}",
        f"#define HSSV_NS {step.size1_out(1)}",
        f"#define HSSV_NP {derive.size1_in(0)}",
        f"#define HSSV_NPD {derive.size1_out(0)}",
        f"#define HSSV_P_LIMITS_ON {names.index('limits_on')}",
        f"#define HSSV_P_LAG_ON {names.index('lag_on')}",
        # what the switch-located loop (sim_driver.c, docs/envelope.md §4) reads
        f"#define HSSV_P_DELTA_MAX_1 {names.index('delta_max')}",
        f"#define HSSV_P_RATE_MAX_1 {names.index('rate_max')}",
        f"#define HSSV_P_R_STEP_TIME {names.index('r_step_time')}",
        f"#define HSSV_P_R_STEP {names.index('r_step')}",
        f"#define HSSV_P_D_START {names.index('d_start')}",
        f"#define HSSV_P_D_WIDTH {names.index('d_width')}",
        f"#define HSSV_P_D_AMP {names.index('d_amp')}",
        f"#define HSSV_PD_GAP {PD_INDEX['gap']}",
        f"#define HSSV_PD_V {PD_INDEX['V']}",
        f"#define HSSV_P_L {names.index('L')}",
        f"#define HSSV_P_V {names.index('V')}",
        f"#define HSSV_P_R {names.index('R')}",
        f"#define HSSV_PD_IPW {PD_INDEX['immersion_per_w']}",
        f"#define HSSV_SIG_CMD_C {layout.SIGNALS.index('delta_c_cmd')}",
        f"#define HSSV_SIG_CMD_F {layout.SIGNALS.index('delta_f_cmd')}",
        f"#define HSSV_SIG_RATE_DEMAND_C {layout.SIGNALS.index('delta_c_rate_demand')}",
        f"#define HSSV_SIG_RATE_DEMAND_F {layout.SIGNALS.index('delta_f_rate_demand')}",
        # the sampled loop (codegen/hssv_sampled.h, docs/sensors.md)
        f"#define HSSV_NCH {len(sensors.CHANNELS)}",
        f"#define HSSV_NY_MAX {sampled_law.NY_MAX}",
        f"#define HSSV_NXH_MAX {sampled_law.NXH_MAX}",
        f"#define HSSV_NPC {sampled_law.N_PC}",
        f"#define HSSV_PC_U0 {sampled_law.PC_OFFSETS['u0'][0]}",
        f"#define HSSV_MAX_DELAY {sensors.MAX_DELAY}",
        *split_defs,
        f"#define HSSV_SZ_ARG {max(f.sz_arg() for f in loop_fns)}",
        f"#define HSSV_SZ_RES {max(f.sz_res() for f in loop_fns)}",
        f"#define HSSV_SZ_IW {max(f.sz_iw() for f in loop_fns) + 1}",
        f"#define HSSV_SZ_W {max(f.sz_w() for f in loop_fns) + 1}",
        "#endif",
        "",
    ])
    generated = {codegen_info.C_BASENAME + ".h": h_src, "hssv_config.h": config,
                 "hssv_step_simd.h": step_simd_src, "hssv_batch_config.h": batch_config(manifest)}
    # every input of the libraries, so that the loader can tell which one changed
    manifest["generated"] = {n: codegen_info.sha256(generated[n])
                             for n in codegen_info.GENERATED_FILES}
    manifest["sources"] = {f"codegen/{n}": codegen_info.sha256((HERE / n).read_text())
                           for n in sorted(set(codegen_info.DRIVER_SOURCES)
                                           | set(codegen_info.BATCH_SOURCES))}
    manifest["cflags"] = dict(kv.split("=", 1) for kv in args.cflags)
    atomic_write_text(out / (codegen_info.C_BASENAME + ".c"), c_src)
    for name, text in generated.items():
        atomic_write_text(out / name, text)
    atomic_write_text(out / "manifest.json", codegen_info.dump_manifest(manifest))
    # The MPC's functions (QP data of the real-time iteration): own C, id and manifest.
    mpc = write_mpc(out)
    print(f"wrote {out}/{codegen_info.C_BASENAME}.c ({len(c_src)} bytes), build id "
          f"{manifest['build_id'][:16]}; MPC functions, build id {mpc['build_id'][:16]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
