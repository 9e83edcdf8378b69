/*
 * The one scalar loop (sim_driver.c's single runs and batch_driver.c's scalar engine fly it;
 * batch_block.c's vector engine uses its pieces lane by lane), so that a batch run is bit for
 * bit its single run: the choice of the step (options and servo mode), the divergence test,
 * the coefficients along a profile (the moving entries, the split derivation), the cavity's
 * history and the inversion of the distance travelled, the switch-located row stepper and its
 * arithmetic (jump times and pieces, switching functions, crossings), and the trajectory
 * stepper hssv_traj_t with the row loop hssv_traj_loop, whose options compose as flags and
 * whose rows go to a hook (records, metrics). Include it only in files compiled without
 * -ffinite-math-only.
 */
#ifndef HSSV_SCALAR_LOOP_H
#define HSSV_SCALAR_LOOP_H

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hssv_gen.h"
#include "hssv_config.h"
#include "hssv_sampled.h"

/* The generated RK4 step specialised for the servo mode that the raw parameters p ask for:
 * bitwise the same results as hssv_step_pd, fewer instructions (the other modes' selects are
 * folded away at code generation). */
typedef int (*hssv_step_fn)(const casadi_real **arg, casadi_real **res, casadi_int *iw,
                            casadi_real *w, int mem);

/* The servo mode of p: 1 limited, 2 ideal, 3 no_lag, 0 none of them (the general step). */
static inline int hssv_mode_of(const double *p) {
    int limits_on = p[HSSV_P_LIMITS_ON] > 0.5, lag_on = p[HSSV_P_LAG_ON] > 0.5;
    if (limits_on && lag_on) return 1;
    if (lag_on) return 2;
    if (!limits_on) return 3;
    return 0;  /* limits without lag: not a mode of Params, kept general */
}

static inline hssv_step_fn hssv_step_for(const double *p) {
    static const hssv_step_fn by_mode[4] = {hssv_step_pd, hssv_step_pd_limited,
                                            hssv_step_pd_ideal, hssv_step_pd_no_lag};
    return by_mode[hssv_mode_of(p)];
}

/* The step for the options (a profile's coefficients, the memory) in servo mode `mode`
 * (hssv_mode_of; 0: the general step, e.g. when the mode moves along a table). */
static inline hssv_step_fn hssv_step_of(int prof, int mem, int mode) {
    static const hssv_step_fn by[4][4] = {
        {hssv_step_pd, hssv_step_pd_limited, hssv_step_pd_ideal, hssv_step_pd_no_lag},
        {hssv_step_prof, hssv_step_prof_limited, hssv_step_prof_ideal, hssv_step_prof_no_lag},
        {hssv_step_mem, hssv_step_mem_limited, hssv_step_mem_ideal, hssv_step_mem_no_lag},
        {hssv_step_prof_mem, hssv_step_prof_mem_limited, hssv_step_prof_mem_ideal,
         hssv_step_prof_mem_no_lag}};
    return by[(prof ? 1 : 0) + (mem ? 2 : 0)][mode];
}

/* hssv_derive on a raw vector p into pd (0 on success). */
static inline int hssv_derive_vec(const double *p, double *pd) {
    const casadi_real *arg[HSSV_SZ_ARG];
    casadi_real *res[HSSV_SZ_RES];
    casadi_int iw[HSSV_SZ_IW];
    casadi_real w[HSSV_SZ_W];
    arg[0] = p;
    res[0] = pd;
    return hssv_derive(arg, res, iw, w, 0);
}

/* 1 if some |x_i| > bound_i or x_i is not finite (NaN compares false: out of bound). */
static inline int hssv_out_of_bound(const double *x, const double *bound) {
    for (int i = 0; i < HSSV_NX; ++i)
        if (!(fabs(x[i]) <= bound[i])) return 1;
    return 0;
}

/*
 * Profiles (docs/envelope.md §1): the raw parameter vector as a piecewise-linear table of
 * n_knots rows kp[i*NP..] at strictly increasing times kt[i], held before the first knot and
 * after the last. *seg is a search hint (times only grow along a run). An entry equal at both
 * ends of its segment is copied, not interpolated, so a constant entry stays bitwise itself.
 */
static inline void hssv_profile_p(int n_knots, const double *kt, const double *kp, double t,
                                  int *seg, double *p) {
    if (n_knots == 1 || t <= kt[0]) { for (int j = 0; j < HSSV_NP; ++j) p[j] = kp[j]; return; }
    if (t >= kt[n_knots - 1]) {
        const double *last = kp + (long)(n_knots - 1) * HSSV_NP;
        for (int j = 0; j < HSSV_NP; ++j) p[j] = last[j];
        return;
    }
    int i = *seg;
    if (i < 0 || i > n_knots - 2 || t < kt[i]) i = 0;
    while (t >= kt[i + 1]) ++i;
    *seg = i;
    const double *a = kp + (long)i * HSSV_NP, *b = a + HSSV_NP;
    const double f = (t - kt[i]) / (kt[i + 1] - kt[i]);
    for (int j = 0; j < HSSV_NP; ++j) p[j] = a[j] == b[j] ? a[j] : a[j] + (b[j] - a[j]) * f;
}

/* ---- the cavity's memory (docs/envelope.md §5), shared by sim_driver.c and the batch ----
 * The history of the cavitator's depth z_k and rate z'_k = w_k - V theta_k at the grid times,
 * in a ring buffer, interpolated with cubic Hermite polynomials (O(dt^4)); before t0 the
 * vehicle is taken in steady flight on its initial state (z(t0 - s) = z_0 - s z'_0).
 * The ring's slot of step j is j % cap; it is found from the last stored step's slot when j
 * is within the ring behind it (the same integer without a division a lookup: the divisions
 * were most of the memory's cost). */
typedef struct {
    long cap;
    double *z, *zd;
    double t0, dt, z0, zd0;
    long k, m;   /* the last step stored with hssv_hist_store and its slot (-1: none) */
} hist_t;

static inline long hssv_hist_slot(const hist_t *H, long j) {
    const long back = H->k - j;
    if (back >= 0 && back < H->cap) {
        const long a = H->m - back;
        return a < 0 ? a + H->cap : a;
    }
    return j % H->cap;
}

static inline void hssv_hist_store(hist_t *H, long k, double z, double zd) {
    const long m = k == H->k + 1 ? (H->m + 1 == H->cap ? 0 : H->m + 1) : k % H->cap;
    H->k = k;
    H->m = m;
    H->z[m] = z;
    H->zd[m] = zd;
}

static inline double hssv_hist_at(const hist_t *H, double tq) {
    if (tq <= H->t0) return H->z0 + (tq - H->t0) * H->zd0;
    double u = (tq - H->t0) / H->dt;
    long j = (long)floor(u);
    double s = u - (double)j, h = H->dt;
    long a = hssv_hist_slot(H, j), b = a + 1 == H->cap ? 0 : a + 1;
    double s2 = s * s, s3 = s2 * s;
    double h00 = 2.0 * s3 - 3.0 * s2 + 1.0, h10 = s3 - 2.0 * s2 + s;
    double h01 = -2.0 * s3 + 3.0 * s2, h11 = s3 - s2;
    return h00 * H->z[a] + h10 * h * H->zd[a] + h01 * H->z[b] + h11 * h * H->zd[b];
}

static inline int hssv_hist_init(hist_t *H, const double *x0, double t0, double dt, double V,
                                 double tau) {
    H->cap = (long)ceil(tau / dt) + 4;
    H->z = malloc(sizeof(double) * (size_t)H->cap);
    H->zd = malloc(sizeof(double) * (size_t)H->cap);
    if (!H->z || !H->zd) { free(H->z); free(H->zd); H->z = H->zd = 0; return 1; }
    H->t0 = t0; H->dt = dt; H->z0 = x0[0]; H->zd0 = x0[1] - V * x0[3];
    H->k = H->m = -1;
    return 0;
}

static inline void hssv_hist_free(hist_t *H) { free(H->z); free(H->zd); H->z = H->zd = 0; }

/* The distance travelled along the knot table's piecewise-linear V(t), from kt[0] (negative
 * before it; V held outside the knots), and its inverse: the time t_q < t at which the
 * cavitator was a body length L behind, distance(t) - distance(t_q) = L (docs/envelope.md §5).
 * cum[i] is the distance at knot i, the running sum 0.5 (V_i + V_{i+1}) h_i from knot 0 in
 * knot order (the sum a scan of the knots would form), computed once a run; seg_t, seg_d are
 * search hints (times only grow along a run), which change no result. */
static inline double hssv_knot_V(const double *kp, int i) { return kp[(long)i * HSSV_NP + HSSV_P_V]; }

typedef struct {
    int nk;
    const double *kt, *kp;
    double *cum, *slope;   /* slope[i] = (V_{i+1} - V_i) / h_i, as the scan computed it */
    int seg_t, seg_d;
} hssv_path_t;

static inline int hssv_path_init(hssv_path_t *P, int nk, const double *kt, const double *kp) {
    P->nk = nk; P->kt = kt; P->kp = kp; P->seg_t = P->seg_d = 0;
    P->cum = 0;
    if (nk < 1) return 1;   /* (never: a table has a knot; tells gcc's bounds analysis) */
    P->cum = malloc(sizeof(double) * 2 * (size_t)nk);
    if (!P->cum) return 1;
    P->slope = P->cum + nk;
    double D = 0.0;
    P->cum[0] = D;
    P->slope[nk - 1] = 0.0;
    for (int i = 0; i + 1 < nk; ++i) {
        const double a = hssv_knot_V(kp, i), b = hssv_knot_V(kp, i + 1), h = kt[i + 1] - kt[i];
        D += 0.5 * (a + b) * h;
        P->cum[i + 1] = D;
        P->slope[i] = (b - a) / h;
    }
    return 0;
}

static inline void hssv_path_free(hssv_path_t *P) { free(P->cum); P->cum = 0; }

/* The segment of the distance at t: -1 before the first knot (or one knot), nk - 1 after the
 * last, else the first i with t < kt[i + 1] (the knot times are shared: a block's lanes have
 * the same). */
static inline int hssv_path_seg_t(hssv_path_t *P, double t) {
    const int nk = P->nk;
    const double *kt = P->kt;
    if (nk == 1 || t <= kt[0]) return -1;
    if (!(t < kt[nk - 1])) return nk - 1;
    int i = P->seg_t;
    while (i > 0 && t < kt[i]) --i;
    while (!(t < kt[i + 1])) ++i;
    P->seg_t = i;
    return i;
}

/* The segment of the delayed distance Dq: -1 before the first knot (or one knot), nk - 1
 * beyond the last, else the first i with Dq < cum[i + 1]. */
static inline int hssv_path_seg_d(hssv_path_t *P, double Dq) {
    const int nk = P->nk;
    if (nk == 1 || Dq <= 0.0) return -1;
    if (!(Dq < P->cum[nk - 1])) return nk - 1;
    int i = P->seg_d;
    while (i > 0 && Dq < P->cum[i]) --i;
    while (!(Dq < P->cum[i + 1])) ++i;
    P->seg_d = i;
    return i;
}

static inline double hssv_path_distance(hssv_path_t *P, double t) {
    const double *kt = P->kt, *kp = P->kp;
    const int i = hssv_path_seg_t(P, t);
    if (i < 0) return hssv_knot_V(kp, 0) * (t - kt[0]);
    if (i == P->nk - 1) return P->cum[i] + hssv_knot_V(kp, i) * (t - kt[i]);
    const double a = hssv_knot_V(kp, i), s = t - kt[i];
    return P->cum[i] + a * s + 0.5 * P->slope[i] * s * s;
}

/* the time at which the distance was Dq, in its segment i (hssv_path_seg_d) */
static inline double hssv_path_time_at(const hssv_path_t *P, double Dq, int i) {
    const double *kt = P->kt, *kp = P->kp;
    if (i < 0) return kt[0] + Dq / hssv_knot_V(kp, 0);
    if (i == P->nk - 1) return kt[i] + (Dq - P->cum[i]) / hssv_knot_V(kp, i);
    /* 0.5 slope s^2 + a s = Dq - D, the root of the stable form */
    const double a = hssv_knot_V(kp, i), c = Dq - P->cum[i];
    return kt[i] + 2.0 * c / (a + sqrt(a * a + 2.0 * P->slope[i] * c));
}

static inline double hssv_path_delayed_time(hssv_path_t *P, double t, double L) {
    const double Dq = hssv_path_distance(P, t) - L;
    return hssv_path_time_at(P, Dq, hssv_path_seg_d(P, Dq));
}

/* The jump times of the right-hand side (the reference step, the disturbance pulse's two
 * edges) into te (room for 3); returns their number. */
static inline int hssv_jump_times(const double *p, double *te) {
    int n = 0;
    if (p[HSSV_P_R_STEP] != 0.0) te[n++] = p[HSSV_P_R_STEP_TIME];
    if (p[HSSV_P_D_AMP] != 0.0 && p[HSSV_P_D_WIDTH] > 0.0) {
        te[n++] = p[HSSV_P_D_START];
        te[n++] = p[HSSV_P_D_START] + p[HSSV_P_D_WIDTH];
    }
    return n;
}

/* The split points of the step [t, tn] of size dt for a jump at te (hair = 1e-12 s, relative
 * beyond 1 s): *ta < tn the first, *tb the second (tn: none), if *ta is the earliest so far.
 * The jump is in the step if te is in (t, tn] or in (t, t + dt]: the generated step evaluates
 * its last stage at t + dt, which may round above the grid time tn = t0 + (k + 1) dt.
 *   te within a hair of t (a grid time that rounds below te): [t, te + hair], [te + hair, tn];
 *   te within a hair of tn: [t, te - hair], [te - hair, tn];
 *   else [t, te - hair], [te - hair, te + hair], [te + hair, tn]. */
static inline void hssv_jump_pieces(double te, double t, double dt, double tn, double *ta,
                                    double *tb) {
    const double hair = 1e-12 * (fabs(te) > 1.0 ? fabs(te) : 1.0);
    if (!(te > t && (te <= tn || te <= t + dt))) return;
    double a = te - hair, b = te + hair;
    if (a <= t) { a = b; b = tn; }
    if (a < tn && a < *ta) { *ta = a; *tb = b < tn ? b : tn; }
}


/* The switch-located loops' corners (docs/envelope.md §4), shared by the single run and the
 * batch engines so that they stay bit for bit equal. The switching functions at (x, sig):
 * the immersion argument L|w|/(R V) - R' (from the derived parameters), and with limits the
 * commands' |cmd| - delta_max and, with the servo lag, the rate demands' |demand| - rate_max.
 * Returns their number (at most 5). */
static inline int hssv_switches(const double *x, const double *sig, const double *p,
                                const double *pd, double *s) {
    int n = 0;
    s[n++] = pd[HSSV_PD_IPW] * fabs(x[1]) - pd[HSSV_PD_GAP];
    if (p[HSSV_P_LIMITS_ON] > 0.5) {
        s[n++] = fabs(sig[HSSV_SIG_CMD_C]) - p[HSSV_P_DELTA_MAX_1];
        s[n++] = fabs(sig[HSSV_SIG_CMD_F]) - p[HSSV_P_DELTA_MAX_1];
        if (p[HSSV_P_LAG_ON] > 0.5) {
            s[n++] = fabs(sig[HSSV_SIG_RATE_DEMAND_C]) - p[HSSV_P_RATE_MAX_1];
            s[n++] = fabs(sig[HSSV_SIG_RATE_DEMAND_F]) - p[HSSV_P_RATE_MAX_1];
        }
    }
    return n;
}

/* The earliest crossing in (t, tn] of the n switching functions, interpolated linearly from
 * the step's ends s0 (at t) and s1 (at tn = t + dt); *ev its index, -1 (and tn) if none. */
static inline double hssv_first_crossing(const double *s0, const double *s1, int n, double t,
                                         double dt, double tn, int *ev) {
    double best = tn;
    *ev = -1;
    for (int i = 0; i < n; ++i) {
        if ((s0[i] > 0.0) != (s1[i] > 0.0)) {
            double c = t + dt * (s0[i] / (s0[i] - s1[i]));
            if (c < best) { best = c; *ev = i; }
        }
    }
    return best;
}

/* One secant iteration on the crossing component ev, with its value sm at the first estimate
 * best (t < best < tn): the refined crossing, or best when it leaves (t, tn). */
static inline double hssv_secant_crossing(const double *s0, const double *sm, const double *s1,
                                          int ev, double t, double best, double tn) {
    double a, b, lo, hi;
    if ((sm[ev] > 0.0) != (s0[ev] > 0.0)) { a = s0[ev]; lo = t; b = sm[ev]; hi = best; }
    else { a = sm[ev]; lo = best; b = s1[ev]; hi = tn; }
    double c = (a != b) ? lo + (hi - lo) * (a / (a - b)) : best;
    return (c > t && c < tn) ? c : best;
}

/* The body length L of a knot table (its first knot's: callers refuse a varying one) and its
 * slowest and fastest speeds, for the memory along a profile (delays L / vmax .. L / vmin). */
static inline double hssv_table_speeds(int nk, const double *kp, double *vmin, double *vmax) {
    *vmin = *vmax = hssv_knot_V(kp, 0);
    for (int i = 1; i < nk; ++i) {
        const double v = hssv_knot_V(kp, i);
        if (v < *vmin) *vmin = v;
        if (v > *vmax) *vmax = v;
    }
    return kp[HSSV_P_L];
}

/* ---- the coefficients along a profile (docs/envelope.md §1) ------------------------------
 * pd(t) = hssv_derive(p(t)), p(t) the table interpolated as hssv_profile_p does. Only the
 * entries that move along the table (some knot's differs bitwise from the first knot's) are
 * interpolated: the others are the first knot's, bitwise what hssv_profile_p copies. When the
 * entries a split holds fixed do not move (a speed profile, with or without its schedule: K,
 * b, trim; or with sigma), the derivation is split (codegen/generate.py, DERIVE_SPLITS): what
 * depends on the fixed entries only (the mass matrix's inverse, the cavity's powers and
 * roots, the LADRC's gains) once a run, the rest at every stage time, with the same operations
 * on the same values as hssv_derive. */
/* The splits (codegen/generate.py writes them, in the order they are tried): the entries each
 * holds fixed; its aux size; the pd entries its at-function computes (comp); the pd entries
 * that are a raw entry copied (pass_pd from pass_p). Every other entry of pd is fixed along a
 * table the split serves (kept from the full derivation at t0). */
typedef struct {
    int nfixed, fixed[HSSV_NP];
    int naux, ncomp, comp[HSSV_NPD];
    int npass, pass_pd[HSSV_NPD], pass_p[HSSV_NPD];
} hssv_split_t;

static const hssv_split_t hssv_splits[HSSV_N_SPLITS] = HSSV_SPLITS;
enum { HSSV_SPLIT_NONE = -1 };

/* moving[j] |= 1 if entry j of the table (nk rows of NP) differs bitwise from its first row */
static inline void hssv_table_moving(int nk, const double *kp, unsigned char *moving) {
    for (int i = 1; i < nk; ++i)
        for (int j = 0; j < HSSV_NP; ++j)
            if (memcmp(&kp[(long)i * HSSV_NP + j], &kp[j], sizeof(double))) moving[j] = 1;
}

/* the first split whose fixed entries do not move, or HSSV_SPLIT_NONE */
static inline int hssv_split_for(const unsigned char *moving) {
    for (int s = 0; s < HSSV_N_SPLITS; ++s) {
        int ok = 1;
        for (int i = 0; i < hssv_splits[s].nfixed; ++i) ok &= !moving[hssv_splits[s].fixed[i]];
        if (ok) return s;
    }
    return HSSV_SPLIT_NONE;
}

/* the copied pd entries whose raw entry moves: copy_pd[i] = p[copy_p[i]]; their number */
static inline int hssv_split_copies(int split, const unsigned char *moving, int *copy_pd,
                                    int *copy_p) {
    const hssv_split_t *S = &hssv_splits[split];
    int n = 0;
    for (int i = 0; i < S->npass; ++i)
        if (moving[S->pass_p[i]]) { copy_pd[n] = S->pass_pd[i]; copy_p[n] = S->pass_p[i]; ++n; }
    return n;
}

/* call one of the generated functions with inputs in[] and outputs out[] (0 on success) */
typedef int (*hssv_gen_fn)(const casadi_real **arg, casadi_real **res, casadi_int *iw,
                           casadi_real *w, int mem);
static inline int hssv_call(hssv_gen_fn f, const double *in0, const double *in1, double *out) {
    const casadi_real *arg[HSSV_SZ_ARG];
    casadi_real *res[HSSV_SZ_RES];
    casadi_int iw[HSSV_SZ_IW];
    casadi_real w[HSSV_SZ_W];
    arg[0] = in0;
    arg[1] = in1;
    res[0] = out;
    return f(arg, res, iw, w, 0);
}

/* The segment of t (kt[i] <= t < kt[i+1]) and the interpolation fraction, or the row held
 * (before the first knot, after the last): *row >= 0. Exactly hssv_profile_p's choice. */
static inline void hssv_profile_where(int nk, const double *kt, double t, int *seg, int *row,
                                      double *f) {
    if (nk == 1 || t <= kt[0]) { *row = 0; return; }
    if (t >= kt[nk - 1]) { *row = nk - 1; return; }
    int i = *seg;
    if (i < 0 || i > nk - 2 || t < kt[i]) i = 0;
    while (t >= kt[i + 1]) ++i;
    *seg = i;
    *row = -1;
    *f = (t - kt[i]) / (kt[i + 1] - kt[i]);
}

typedef struct {
    int nk;
    const double *kt, *kp;
    int seg, split, nvar;
    int ncopy;                          /* the moving copied entries (hssv_split_copies) */
    int copy_pd[HSSV_NPD], copy_p[HSSV_NPD];
    int mode;                           /* hssv_mode_of the table, 0 if the mode moves */
    int var[HSSV_NP];                   /* the entries that move */
    double p[HSSV_NP];                  /* p(t): the first knot's row, moving entries set */
    double aux[HSSV_SPLIT_MAX_NAUX];    /* the split's fixed part (hssv_derive_pre_*) */
} hssv_coef_t;

/* moving: the entries that move (a block's lanes share them: their union), or 0 for this
 * table's own */
static inline int hssv_coef_init(hssv_coef_t *C, int nk, const double *kt, const double *kp,
                                 const unsigned char *moving) {
    unsigned char own[HSSV_NP] = {0};
    if (!moving) { hssv_table_moving(nk, kp, own); moving = own; }
    C->nk = nk; C->kt = kt; C->kp = kp; C->seg = 0; C->nvar = 0;
    for (int j = 0; j < HSSV_NP; ++j) {
        C->p[j] = kp[j];
        if (moving[j]) C->var[C->nvar++] = j;
    }
    C->split = hssv_split_for(moving);
    C->mode = moving[HSSV_P_LIMITS_ON] || moving[HSSV_P_LAG_ON] ? 0 : hssv_mode_of(C->p);
    if (C->split == HSSV_SPLIT_NONE) return 0;
    static const hssv_gen_fn pre[HSSV_N_SPLITS] = HSSV_SPLIT_PRE_FNS;
    C->ncopy = hssv_split_copies(C->split, moving, C->copy_pd, C->copy_p);
    return hssv_call(pre[C->split], C->p, 0, C->aux);
}

/* p(t) into C->p (the moving entries as hssv_profile_p computes them) */
static inline void hssv_coef_p(hssv_coef_t *C, double t) {
    int row;
    double f = 0.0;
    hssv_profile_where(C->nk, C->kt, t, &C->seg, &row, &f);
    if (row >= 0) {
        const double *r = C->kp + (long)row * HSSV_NP;
        for (int v = 0; v < C->nvar; ++v) C->p[C->var[v]] = r[C->var[v]];
        return;
    }
    const double *a = C->kp + (long)C->seg * HSSV_NP, *b = a + HSSV_NP;
    for (int v = 0; v < C->nvar; ++v) {
        const int j = C->var[v];
        C->p[j] = a[j] == b[j] ? a[j] : a[j] + (b[j] - a[j]) * f;
    }
}

/* pd(t) = hssv_derive(hssv_profile_p(t)), in full; 0 on success */
static inline int hssv_coef_full(hssv_coef_t *C, double t, double *pd) {
    hssv_coef_p(C, t);
    return hssv_call(hssv_derive, C->p, 0, pd);
}

/* pd(t), bitwise hssv_coef_full, into a pd that holds a full derivation of this table: with a
 * split only the entries that change along the table are written. 0 on success. */
static inline int hssv_coef_at(hssv_coef_t *C, double t, double *pd) {
    if (C->split == HSSV_SPLIT_NONE) return hssv_coef_full(C, t, pd);
    static const hssv_gen_fn at[HSSV_N_SPLITS] = HSSV_SPLIT_AT_FNS;
    const hssv_split_t *S = &hssv_splits[C->split];
    double pdc[HSSV_SPLIT_MAX_NCOMP];
    hssv_coef_p(C, t);
    if (hssv_call(at[C->split], C->p, C->aux, pdc)) return 1;
    for (int i = 0; i < S->ncomp; ++i) pd[S->comp[i]] = pdc[i];
    for (int i = 0; i < C->ncopy; ++i) pd[C->copy_pd[i]] = C->p[C->copy_p[i]];
    return 0;
}

/* ---- the switch-located steps (docs/envelope.md §4), one call a row -----------------------
 * A step is split a hair before and after a jump time (reference step, pulse edges) in
 * (t_k, t_{k+1}], or where a switching function (immersion argument, angle and rate clips)
 * interpolated between the step's ends and refined by one secant iteration crosses zero.
 * Constant parameters. The single run (hssv_run_located) and the batch's scalar engine both
 * step this; batch_block.c's vector engine does the same calls lane by lane. */
#define HSSV_LOC_MAX_SW 5

typedef struct {
    const casadi_real *arg[HSSV_SZ_ARG];
    casadi_real *res[HSSV_SZ_RES];
    casadi_int iw[HSSV_SZ_IW];
    casadi_real w[HSSV_SZ_W];
} hssv_work_t;

static inline int hssv_work_step(hssv_work_t *wk, hssv_step_fn fn, const double *x, double t,
                                 double dt, const double *pd, double *xn, double *sig) {
    wk->arg[0] = x; wk->arg[1] = &t; wk->arg[2] = &dt; wk->arg[3] = pd;
    wk->res[0] = xn; wk->res[1] = sig;
    return fn(wk->arg, wk->res, wk->iw, wk->w, 0);
}

typedef struct {
    hssv_work_t *wk;
    hssv_step_fn fn;
    const double *p, *pd;
    double te[3];
    int nte;
    double sig[HSSV_NS];                  /* the signals of the current row (x at t_k) */
    double xn[HSSV_NX];                   /* the unsplit candidate for x_{k+1} */
    double xnn[HSSV_NX], sig1[HSSV_NS];
    long splits;
} hssv_loc_t;

static inline int hssv_loc_step(hssv_loc_t *L, const double *x, double t, double h,
                                double *xn, double *sig) {
    return hssv_work_step(L->wk, L->fn, x, t, h, L->pd, xn, sig);
}

/* x at t advanced to tn with the step split at tau (t < tau < tn) */
static inline int hssv_loc_split(hssv_loc_t *L, const double *x, double t, double tau,
                                 double tn, double *xn) {
    double xm[HSSV_NX], sg[HSSV_NS];
    if (hssv_loc_step(L, x, t, tau - t, xm, sg)) return 1;
    return hssv_loc_step(L, xm, tau, tn - tau, xn, sg);
}

/* before row 0: the jump times, and the first full step from x0 (its signals are row 0's) */
static inline int hssv_loc_begin(hssv_loc_t *L, const double *x0, double t0, double dt) {
    L->nte = hssv_jump_times(L->p, L->te);
    L->splits = 0;
    return hssv_loc_step(L, x0, t0, dt, L->xn, L->sig);
}

/* row k (state x): its signals into sig_out and, for k < n_steps, x_{k+1} into xn_out */
static inline int hssv_loc_row(hssv_loc_t *L, const double *x, long k, double t0, double dt,
                               long n_steps, double *xn_out, double *sig_out) {
    memcpy(sig_out, L->sig, sizeof L->sig);
    if (k == n_steps) return 0;
    double s0[HSSV_LOC_MAX_SW], s1[HSSV_LOC_MAX_SW], sm[HSSV_LOC_MAX_SW];
    double *xn = L->xn, *xnn = L->xnn, *sig = L->sig, *sig1 = L->sig1;
    const double t = t0 + (double)k * dt, tn = t0 + (double)(k + 1) * dt;
    double tau = tn, tb = tn;
    int state_ev = -1;
    /* a jump in the step: split a hair before and after it */
    for (int i = 0; i < L->nte; ++i) hssv_jump_pieces(L->te[i], t, dt, tn, &tau, &tb);
    if (tau < tn) {
        if (tb < tn) {
            double xb[HSSV_NX], sg[HSSV_NS];
            if (hssv_loc_split(L, x, t, tau, tb, xb) || hssv_loc_step(L, xb, tb, tn - tb, xn, sg))
                return 1;
        } else if (hssv_loc_split(L, x, t, tau, tn, xn)) {
            return 1;
        }
        ++L->splits;
    }
    if (hssv_loc_step(L, xn, tn, dt, xnn, sig1)) return 1;
    if (tau == tn) {  /* a corner crossed: locate it */
        int n = hssv_switches(x, sig, L->p, L->pd, s0);
        hssv_switches(xn, sig1, L->p, L->pd, s1);
        double best = hssv_first_crossing(s0, s1, n, t, dt, tn, &state_ev);
        if (state_ev >= 0 && best > t && best < tn) {
            double xm[HSSV_NX], xm2[HSSV_NX], sgm[HSSV_NS];
            if (hssv_loc_step(L, x, t, best - t, xm, sgm)) return 1;
            if (hssv_loc_step(L, xm, best, dt, xm2, sgm)) return 1;
            hssv_switches(xm, sgm, L->p, L->pd, sm);
            best = hssv_secant_crossing(s0, sm, s1, state_ev, t, best, tn);
            if (hssv_loc_split(L, x, t, best, tn, xn)) return 1;
            if (hssv_loc_step(L, xn, tn, dt, xnn, sig1)) return 1;
            ++L->splits;
        }
    }
    memcpy(xn_out, xn, sizeof L->xn);
    /* the next row's signals and candidate (a run that leaves its bounds stops at this row,
     * so shifting before the bound check is the same) */
    memcpy(L->sig, sig1, sizeof L->sig);
    memcpy(L->xn, xnn, sizeof L->xn);
    return 0;
}

/* ---- one trajectory, whatever it flies: the options compose in one stepper ----------------
 * prof: the coefficients along a knot table (hssv_coef_t) at the step's three stage times;
 * mem: the cavity's memory, the delayed depths of the history (at constant speed t - L/V,
 * along a profile the distance's inverse); loc: the switch-located steps (constant
 * parameters, no memory). The generated step is the one for the options and the servo mode
 * (hssv_step_of; codegen/generate.py specialises every step for the modes), all with the arguments x, t, dt, pd [, pd_half, pd1]
 * [, z_d0, z_dh, z_d1]. The single run (sim_driver.c) and the batch's scalar engine
 * (batch_driver.c) both fly it, so that they are bitwise equal by construction. */
typedef struct {
    int prof, mem, loc;
    double t0, dt;
    hssv_step_fn fn;
    const double *p;                    /* constant parameters (no profile) */
    double pd0[HSSV_NPD], pdh[HSSV_NPD], pd1[HSSV_NPD];   /* at t_k, t_k + dt/2, t_{k+1} */
    hssv_coef_t C;
    hist_t H;
    hssv_path_t path;
    double V, tau, L;                   /* the memory at constant speed; L along a profile */
    long zq_k;                          /* the last step's last delayed time and depth */
    double tq2, zq2;
    hssv_work_t wk;
    hssv_loc_t B;
    hssv_smp_t *smp;                    /* the sampled controller (docs/sensors.md), or 0 */
} hssv_traj_t;

enum { HSSV_TRAJ_OK = 0, HSSV_TRAJ_FAILED = 1, HSSV_TRAJ_NO_MEMORY = 2 };

/* Set up a trajectory from x0 at t0: p (constant parameters) or the table (nk > 0 rows kt,
 * kp; moving: see hssv_coef_init), the options mem and loc. HSSV_TRAJ_FAILED: a derivation
 * failed, a delay not above dt, or options not built together (loc with mem or a profile);
 * HSSV_TRAJ_NO_MEMORY: no memory for the history. Free with hssv_traj_free (also after a
 * failure). */
static inline int hssv_traj_init(hssv_traj_t *T, const double *x0, double t0, double dt,
                                 const double *p, int nk, const double *kt, const double *kp,
                                 const unsigned char *moving, int mem, int loc) {
    T->prof = nk > 0; T->mem = mem; T->loc = loc; T->t0 = t0; T->dt = dt; T->p = p;
    T->H.z = T->H.zd = 0;
    T->path.cum = 0;
    T->smp = 0;
    if (loc && (mem || T->prof)) return HSSV_TRAJ_FAILED;
    if (T->prof) {
        if (hssv_coef_init(&T->C, nk, kt, kp, moving)) return HSSV_TRAJ_FAILED;
        if (hssv_coef_full(&T->C, t0, T->pd0)) return HSSV_TRAJ_FAILED;
        memcpy(T->pdh, T->pd0, sizeof T->pdh);   /* the entries fixed along the table */
        memcpy(T->pd1, T->pd0, sizeof T->pd1);
        T->fn = hssv_step_of(1, mem, T->C.mode);
    } else {
        if (hssv_derive_vec(p, T->pd0)) return HSSV_TRAJ_FAILED;
        T->fn = hssv_step_of(0, mem, hssv_mode_of(p));
    }
    if (mem) {
        if (T->prof) {   /* the ring for the longest delay L / min V; V at t0 */
            double vmin, vmax;
            T->L = hssv_table_speeds(nk, kp, &vmin, &vmax);
            if (!(T->L / vmax > dt)) return HSSV_TRAJ_FAILED;
            if (hssv_path_init(&T->path, nk, kt, kp)) return HSSV_TRAJ_NO_MEMORY;
            if (hssv_hist_init(&T->H, x0, t0, dt, T->C.p[HSSV_P_V], T->L / vmin))
                return HSSV_TRAJ_NO_MEMORY;
        } else {
            T->V = p[HSSV_P_V];
            T->tau = p[HSSV_P_L] / T->V;
            if (!(T->tau > dt)) return HSSV_TRAJ_FAILED;
            if (hssv_hist_init(&T->H, x0, t0, dt, T->V, T->tau)) return HSSV_TRAJ_NO_MEMORY;
        }
    }
    if (loc) {
        T->B.wk = &T->wk; T->B.fn = T->fn; T->B.p = p; T->B.pd = T->pd0;
    }
    return HSSV_TRAJ_OK;
}

/* After hssv_traj_init: fly the sampled controller S (configured with hssv_smp_init): the
 * step with the command held (constant parameters; not with a profile, the memory or the
 * located steps). HSSV_TRAJ_FAILED otherwise. */
static inline int hssv_traj_sampled(hssv_traj_t *T, hssv_smp_t *S) {
    if (T->prof || T->mem || T->loc) return HSSV_TRAJ_FAILED;
    T->smp = S;
    T->fn = hssv_held_for(hssv_mode_of(T->p));
    return HSSV_TRAJ_OK;
}

static inline void hssv_traj_free(hssv_traj_t *T) {
    hssv_hist_free(&T->H);
    hssv_path_free(&T->path);
}

/* before row 0 (again for a second pass): the profile's coefficients at t0 and, located, the
 * first full step. The history is not reset: step k stores z_k before it reads, and reads only
 * the delay's span behind, so the ring's older entries are never seen. 0 on success. */
static inline int hssv_traj_begin(hssv_traj_t *T, const double *x0) {
    if (T->prof) {
        T->C.seg = 0;
        T->path.seg_t = T->path.seg_d = 0;
        if (hssv_coef_full(&T->C, T->t0, T->pd0)) return 1;
    }
    T->zq_k = -2;
    if (T->smp) hssv_smp_reset(T->smp);
    if (T->loc) return hssv_loc_begin(&T->B, x0, T->t0, T->dt);
    return 0;
}

/* row k (state x): its signals into sig and x_{k+1} into xn (located: only for k < n_steps) */
static inline int hssv_traj_step(hssv_traj_t *T, const double *x, long k, long n_steps,
                                 double *xn, double *sig) {
    if (T->loc) return hssv_loc_row(&T->B, x, k, T->t0, T->dt, n_steps, xn, sig);
    const double t0 = T->t0;
    double t = t0 + (double)k * T->dt, dt = T->dt, zq[3];
    hssv_work_t *W = &T->wk;
    int n = 4;
    if (T->smp) {   /* a controller tick: measure, control; the command held over the step */
        hssv_smp_t *S = T->smp;
        if (k % S->nsub == 0
            && hssv_smp_tick(S, W->arg, W->res, W->iw, W->w, x, t, T->pd0, k / S->nsub))
            return 1;
        W->arg[4] = S->u;
    }
    W->arg[0] = x; W->arg[1] = &t; W->arg[2] = &dt; W->arg[3] = T->pd0;
    if (T->prof) {
        if (hssv_coef_at(&T->C, t + 0.5 * dt, T->pdh)) return 1;
        if (hssv_coef_at(&T->C, t0 + (double)(k + 1) * dt, T->pd1)) return 1;
        W->arg[4] = T->pdh; W->arg[5] = T->pd1;
        n = 6;
    }
    if (T->mem) {
        /* store step k's state (z'_k with the speed at t_k), then the delayed depths at the
         * step's three stage times: a body length behind along a profile (hssv_path_delayed_time),
         * t - L/V at constant speed. The first are often the previous step's last (along a
         * profile always: both from t0 + k dt), and so are their depths: the ring entries
         * they read are not overwritten in between (it is longer than the delay by 4 steps). */
        double tq[3];
        if (T->prof) {
            hssv_hist_store(&T->H, k, x[0], x[1] - T->pd0[HSSV_PD_V] * x[3]);
            const int reuse = T->zq_k == k - 1;
            if (!reuse) tq[0] = hssv_path_delayed_time(&T->path, t, T->L);
            tq[1] = hssv_path_delayed_time(&T->path, t + 0.5 * dt, T->L);
            tq[2] = hssv_path_delayed_time(&T->path, t0 + (double)(k + 1) * dt, T->L);
            zq[0] = reuse ? T->zq2 : hssv_hist_at(&T->H, tq[0]);
        } else {
            hssv_hist_store(&T->H, k, x[0], x[1] - T->V * x[3]);
            tq[0] = t - T->tau;
            tq[1] = (t + 0.5 * dt) - T->tau;
            tq[2] = (t + dt) - T->tau;
            const int reuse = T->zq_k == k - 1 && !memcmp(&tq[0], &T->tq2, sizeof(double));
            zq[0] = reuse ? T->zq2 : hssv_hist_at(&T->H, tq[0]);
        }
        zq[1] = hssv_hist_at(&T->H, tq[1]);
        zq[2] = hssv_hist_at(&T->H, tq[2]);
        T->zq_k = k; T->tq2 = tq[2]; T->zq2 = zq[2];
        W->arg[n] = &zq[0]; W->arg[n + 1] = &zq[1]; W->arg[n + 2] = &zq[2];
    }
    W->res[0] = xn; W->res[1] = sig;
    if (T->fn(W->arg, W->res, W->iw, W->w, 0)) return 1;
    if (T->prof) memcpy(T->pd0, T->pd1, sizeof T->pd0);
    return 0;
}

/* ---- the row loop every scalar run shares ------------------------------------------------
 * Rows k = k_first .. k_last from x at k_first (hssv_traj_begin first, once x is in its
 * bounds): each row's state and signals go to the hook
 * row(ctx, k, x, sig); the last row's step is taken only if last_sig (its signals wanted).
 * bound (0: none) is checked on every x_{k+1}; stop (0: none) is polled every 4096 steps.
 * Returns 0 with x_end the state of row k_last, 1 diverged (*fail the step, x_end the state
 * that left the bounds; also for x at k_first), 2 a step failed, 3 stopped. Inlined with its
 * hook, so the flags of T are the only branches a step adds. */
#define HSSV_LOOP_STOP_POLL 4096
typedef void (*hssv_row_fn)(void *ctx, long k, const double *x, const double *sig);

static inline __attribute__((always_inline)) int
hssv_traj_loop(hssv_traj_t *T, const double *x0, long k_first, long k_last, long n_steps,
               int last_sig, const double *bound, const int *stop, hssv_row_fn row, void *ctx,
               long *fail, double *x_end) {
    double x[HSSV_NX], xn[HSSV_NX], sig[HSSV_NS];
    memcpy(x, x0, sizeof x);
    *fail = -1;
    if (bound && hssv_out_of_bound(x, bound)) {
        *fail = k_first;
        memcpy(x_end, x, sizeof x);
        return 1;
    }
    if (hssv_traj_begin(T, x)) return 2;
    for (long k = k_first; k <= k_last; ++k) {
        if (stop && (k % HSSV_LOOP_STOP_POLL) == 0 && __atomic_load_n(stop, __ATOMIC_RELAXED))
            return 3;
        if (k == k_last && !last_sig) break;
        if (hssv_traj_step(T, x, k, n_steps, xn, sig)) return 2;
        row(ctx, k, x, sig);
        if (k == k_last) break;
        if (bound && hssv_out_of_bound(xn, bound)) {
            *fail = k + 1;
            memcpy(x_end, xn, sizeof xn);
            return 1;
        }
        memcpy(x, xn, sizeof x);
    }
    memcpy(x_end, x, sizeof x);
    return 0;
}

#endif
