/*
 * The thin C loop around the generated RK4 step (hssv_step_pd): N steps in one call,
 * N chosen at run time, the trajectory written into caller-owned arrays.
 *
 * Compiled WITHOUT -ffinite-math-only / -ffast-math so that the divergence check below
 * (which must see NaN and Inf) is reliable; the generated code is a separate translation unit.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hssv_gen.h"
#include "hssv_config.h"
#include "scalar_loop.h"

#define HSSV_EXPORT __attribute__((visibility("default")))

HSSV_EXPORT const char *hssv_build_id(void) { return HSSV_BUILD_ID; }
HSSV_EXPORT int hssv_nx(void) { return HSSV_NX; }
HSSV_EXPORT int hssv_ns(void) { return HSSV_NS; }

enum { HSSV_OK = 0, HSSV_DIVERGED = 1, HSSV_EVAL_FAILED = 2, HSSV_STOPPED = 3 };

/* Set (to 1) by the Python side to stop a single-run call early (Ctrl-C, docs/reliability.md):
 * the profile, memory and located loops, which keep state beyond x (a knot segment, the
 * history ring, the split count) and so run in one call, poll it every HSSV_RUN_STOP_POLL
 * steps and return HSSV_STOPPED; the outputs of a stopped call are discarded. The plain loop
 * is cut into slices instead (hssv_run_slice). Polling reads the flag and changes nothing
 * else, so an unstopped call is bitwise the same. */
HSSV_EXPORT int hssv_run_stop = 0;
#define HSSV_RUN_STOP_POLL 4096
static inline int run_stop_requested(long k) {
    return (k % HSSV_RUN_STOP_POLL) == 0 && __atomic_load_n(&hssv_run_stop, __ATOMIC_RELAXED);
}

/* ---- every loop but the located one with the memory: one row loop (scalar_loop.h) --------
 * hssv_traj_loop flies whatever the options ask (constant parameters or a profile, the
 * cavity's memory, the located steps) and hands each row to a hook; here the hook records the
 * rows k = 0, r, 2r, ... (r = record_every) at row index k / r of the whole run's arrays:
 *   x_out   [rows * HSSV_NX]  states at t0 + k dt
 *   sig_out [rows * HSSV_NS]  signals at t0 + k dt
 * The batch's scalar engine (batch_driver.c) flies the same loop with a hook that accumulates
 * the metrics instead, so that a batch run is bit for bit its single run. */
typedef struct {
    long every;
    double *x_out, *sig_out;
} rec_t;

static inline void rec_row(void *ctx, long k, const double *x, const double *sig) {
    const rec_t *R = (const rec_t *)ctx;
    if (k % R->every) return;
    const long row = k / R->every;
    memcpy(R->x_out + row * HSSV_NX, x, sizeof(double) * HSSV_NX);
    memcpy(R->sig_out + row * HSSV_NS, sig, sizeof(double) * HSSV_NS);
}

/* Rows k_first .. k_last of a run of RK4 steps of size dt from t0 (time t0 + k dt, so a run
 * cut into slices gives bitwise the results of one call), from the state x0 at k_first, with
 * the raw parameters p or the knot table (n_knots > 0), the memory and the located steps.
 * On HSSV_OK, x_end (if given) holds the state at k_last; HSSV_DIVERGED with *fail_step = k
 * and x_fail = the state at step k (the first one that left |x_i| <= bound_i or was not
 * finite). stop: the flag polled every 4096 steps (0: none). */
static int run_rows(const double *x0, double t0, double dt, long k_first, long k_last,
                    long n_steps, long record_every, const double *p, int n_knots,
                    const double *knot_t, const double *knot_p, int memory, int located,
                    const double *bound, const int *stop, double *x_out, double *sig_out,
                    long *fail_step, double *x_fail, double *x_end, long *n_splits) {
    hssv_traj_t T;
    double xe[HSSV_NX];
    rec_t R = {record_every, x_out, sig_out};
    T.B.splits = 0;   /* (set by the located loop's start, which a run that fails first skips) */
    int rc = hssv_traj_init(&T, x0, t0, dt, p, n_knots, knot_t, knot_p, 0, memory, located);
    if (rc == HSSV_TRAJ_OK)
        rc = hssv_traj_loop(&T, x0, k_first, k_last, n_steps, k_last % record_every == 0,
                            bound, stop, rec_row, &R, fail_step, xe);
    else
        rc = 2;
    if (n_splits) *n_splits = T.B.splits;
    hssv_traj_free(&T);
    if (rc == 0) {
        if (x_end) memcpy(x_end, xe, sizeof xe);
        return HSSV_OK;
    }
    if (rc == 1) {
        memcpy(x_fail, xe, sizeof xe);
        return HSSV_DIVERGED;
    }
    return rc == 3 ? HSSV_STOPPED : HSSV_EVAL_FAILED;
}

/*
 * Steps k = k_first .. k_last of a run with constant raw parameters p, from the state x0 at
 * step k_first (run_rows). The plain loop is cut into slices by the caller (so it needs no stop
 * flag); on HSSV_OK, x_end holds the state at step k_last (the next slice's x0).
 */
HSSV_EXPORT int hssv_run_slice(const double *x0, double t0, double dt, long k_first,
                               long k_last, long record_every, const double *p,
                               const double *bound, double *x_out, double *sig_out,
                               long *fail_step, double *x_fail, double *x_end) {
    if (k_first < 0 || k_last < k_first || record_every < 1) return HSSV_EVAL_FAILED;
    return run_rows(x0, t0, dt, k_first, k_last, k_last, record_every, p, 0, 0, 0, 0, 0, bound,
                    0, x_out, sig_out, fail_step, x_fail, x_end, 0);
}

/*
 * Simulate n_steps RK4 steps of size dt from x0 at t0 with raw parameters p (one slice
 * 0 .. n_steps of hssv_run_slice; record_every divides n_steps):
 *   x_out   [(n_steps/r + 1) * HSSV_NX]  states at t0 + k dt
 *   sig_out [(n_steps/r + 1) * HSSV_NS]  signals at t0 + k dt
 * Returns HSSV_OK, or HSSV_DIVERGED with *fail_step = k and x_fail = the state at step k.
 */
HSSV_EXPORT int hssv_run(const double *x0, double t0, double dt, long n_steps,
                         long record_every, const double *p, const double *bound,
                         double *x_out, double *sig_out, long *fail_step, double *x_fail) {
    double x_end[HSSV_NX];
    return hssv_run_slice(x0, t0, dt, 0, n_steps, record_every, p, bound, x_out, sig_out,
                          fail_step, x_fail, x_end);
}

/*
 * hssv_run along a profile (docs/envelope.md §1): the raw parameters are the piecewise-linear
 * table (knot_t[n_knots], knot_p[n_knots*NP]), derived at t_k, t_k + dt/2 and t_{k+1} of
 * every step (t_{k+1} = t0 + (k+1) dt also serves as the next step's first stage) and fed to
 * the profile step hssv_step_prof. Same outputs and statuses as hssv_run.
 */
HSSV_EXPORT int hssv_run_profile(const double *x0, double t0, double dt, long n_steps,
                                 long record_every, int n_knots, const double *knot_t,
                                 const double *knot_p, const double *bound, double *x_out,
                                 double *sig_out, long *fail_step, double *x_fail) {
    if (n_knots < 1 || record_every < 1) return HSSV_EVAL_FAILED;
    return run_rows(x0, t0, dt, 0, n_steps, n_steps, record_every, 0, n_knots, knot_t, knot_p,
                    0, 0, bound, &hssv_run_stop, x_out, sig_out, fail_step, x_fail, 0, 0);
}

/* ---- the switch-located loop (docs/envelope.md §4) ------------------------------------
 * The right-hand side has corners: the transom touching the cavity wall (the immersion's
 * max), and with limits the angle and rate clips; and jumps in time: the reference step and
 * the disturbance pulse's edges. A fixed step across a corner loses the method's order (the
 * error of one step is O(dt^2) there), so this loop, an option, splits a step where one is
 * crossed (hssv_loc_row in scalar_loop.h, shared with the batch engines): at a jump time, a
 * hair before and a hair after it, so that no stage of a piece is on the wrong side of the
 * jump; at a corner where the switching function, interpolated linearly from the step's two
 * ends and refined by one secant iteration, crosses zero. The records stay on the grid
 * t0 + k dt. */
#define HSSV_MAX_SW HSSV_LOC_MAX_SW

/*
 * hssv_run with the switch-located steps (same arguments, outputs and statuses; constant
 * parameters). *n_splits counts the steps that were split.
 */
HSSV_EXPORT int hssv_run_located(const double *x0, double t0, double dt, long n_steps,
                                 long record_every, const double *p, const double *bound,
                                 double *x_out, double *sig_out, long *fail_step, double *x_fail,
                                 long *n_splits) {
    *n_splits = 0;
    if (record_every < 1) return HSSV_EVAL_FAILED;
    return run_rows(x0, t0, dt, 0, n_steps, n_steps, record_every, p, 0, 0, 0, 0, 1, bound,
                    &hssv_run_stop, x_out, sig_out, fail_step, x_fail, 0, n_splits);
}

/* ---- the cavity's memory (docs/envelope.md §5) ------------------------------------------
 * The immersion uses the cavity centreline the cavitator laid down one delay tau = L/V
 * earlier: the step hssv_step_mem takes z(s - tau) at its three stage times s. The loop keeps
 * the cavitator's depth z_k and its rate z'_k = w_k - V theta_k at every grid time in a ring
 * buffer and interpolates them with cubic Hermite polynomials (error O(dt^4), the order of
 * RK4). Before t0 the vehicle is taken in steady flight on its initial state:
 * z(t0 - s) = z_0 - s z'_0 (with which the memory starts equal to the memoryless immersion).
 * Needs tau > dt (every delayed time of a step is then on the recorded history). */
HSSV_EXPORT int hssv_run_memory(const double *x0, double t0, double dt, long n_steps,
                                long record_every, const double *p, const double *bound,
                                double *x_out, double *sig_out, long *fail_step,
                                double *x_fail) {
    if (record_every < 1) return HSSV_EVAL_FAILED;
    return run_rows(x0, t0, dt, 0, n_steps, n_steps, record_every, p, 0, 0, 0, 1, 0, bound,
                    &hssv_run_stop, x_out, sig_out, fail_step, x_fail, 0, 0);
}

/*
 * The cavity's memory along a profile (docs/envelope.md §5): hssv_run_profile whose immersion
 * uses the cavitator's depth at the time it was a body length L behind (the delay follows the
 * distance travelled along the table's V(t)). Needs every delay above dt (Python checks the
 * smallest, L / max V). Same outputs and statuses as hssv_run.
 */
HSSV_EXPORT int hssv_run_profile_memory(const double *x0, double t0, double dt, long n_steps,
                                        long record_every, int n_knots, const double *knot_t,
                                        const double *knot_p, const double *bound,
                                        double *x_out, double *sig_out, long *fail_step,
                                        double *x_fail) {
    if (n_knots < 1 || record_every < 1) return HSSV_EVAL_FAILED;
    return run_rows(x0, t0, dt, 0, n_steps, n_steps, record_every, 0, n_knots, knot_t, knot_p,
                    1, 0, bound, &hssv_run_stop, x_out, sig_out, fail_step, x_fail, 0, 0);
}

/* ---- the switch-located loop with the cavity's memory (docs/envelope.md §4-§5) ----------
 * hssv_run_located's splitting on the memory step hssv_step_mem. Where the right-hand side
 * switches:
 *   - corners: the immersion's max, whose switching function is |offset| - R' with the
 *     memory's offset (z + L theta - z(t - tau)) / R, and with limits the servo clips;
 *   - jumps in time: the reference step and the pulse's edges (split a hair before and after
 *     them, as in hssv_run_located);
 *   - the delay's images of the jumps: the history z(t) has a jump in z'' at t0 (steady flight
 *     before, the dynamics after) and at each jump time, so the delayed depth has one at
 *     t0 + tau and te + tau; the step is split exactly there while in planing contact (out of
 *     contact the delayed depth does not enter the dynamics).
 * The ring buffer holds the grid values z_k, z'_k (written once the step to t_k is final,
 * so a step that is redone after a split overwrites the value it had first stored). A split
 * step also records its split point (time, z, z') as a knot of the interval [t_k, t_{k+1}]:
 * the history is then interpolated piecewise, Hermite on [t_k, t_s] and [t_s, t_{k+1}], so
 * that a jump in z'' at t_s (a pulse edge) does not cost the interpolation its order. An
 * interval without a knot is interpolated by hssv_hist_at itself, so a run that crosses
 * nothing is bit for bit hssv_run_memory. */
typedef struct {
    const casadi_real *arg[HSSV_SZ_ARG];
    casadi_real *res[HSSV_SZ_RES];
    casadi_int iw[HSSV_SZ_IW];
    casadi_real w[HSSV_SZ_W];
    const double *pd;
    hist_t H;
    long *kj;          /* kj[j % cap] == j: interval j has a knot at kt[..], kz, kzd */
    double *kt, *kz, *kzd;
    double V, lag;
} lm_work_t;

static inline double hermite(double tq, double ta, double za, double da, double tb, double zb,
                             double db) {
    const double h = tb - ta, s = (tq - ta) / h, s2 = s * s, s3 = s2 * s;
    return (2.0 * s3 - 3.0 * s2 + 1.0) * za + (s3 - 2.0 * s2 + s) * h * da +
           (-2.0 * s3 + 3.0 * s2) * zb + (s3 - s2) * h * db;
}

/* the delayed depth at tq: hssv_hist_at (the same arithmetic, so the same bits), piecewise in
 * an interval that has a knot */
static double lm_hist(const lm_work_t *W, double tq) {
    const hist_t *H = &W->H;
    if (tq <= H->t0) return H->z0 + (tq - H->t0) * H->zd0;
    const double u = (tq - H->t0) / H->dt;
    const long j = (long)floor(u), a = j % H->cap, b = a + 1 == H->cap ? 0 : a + 1;
    if (W->kj[a] == j) {
        const double ta = H->t0 + (double)j * H->dt, tb = H->t0 + (double)(j + 1) * H->dt;
        if (tq <= W->kt[a])
            return hermite(tq, ta, H->z[a], H->zd[a], W->kt[a], W->kz[a], W->kzd[a]);
        return hermite(tq, W->kt[a], W->kz[a], W->kzd[a], tb, H->z[b], H->zd[b]);
    }
    const double s = u - (double)j, h = H->dt, s2 = s * s, s3 = s2 * s;
    const double h00 = 2.0 * s3 - 3.0 * s2 + 1.0, h10 = s3 - 2.0 * s2 + s;
    const double h01 = -2.0 * s3 + 3.0 * s2, h11 = s3 - s2;
    return h00 * H->z[a] + h10 * h * H->zd[a] + h01 * H->z[b] + h11 * h * H->zd[b];
}

static void lm_store(lm_work_t *W, long k, const double *x) {
    W->H.z[k % W->H.cap] = x[0];
    W->H.zd[k % W->H.cap] = x[1] - W->V * x[3];
}

/* interval k = [t_k, t_{k+1}] has the knot (ts, xs) */
static void lm_knot(lm_work_t *W, long k, double ts, const double *xs) {
    const long m = k % W->H.cap;
    W->kj[m] = k; W->kt[m] = ts; W->kz[m] = xs[0]; W->kzd[m] = xs[1] - W->V * xs[3];
}

/* one memory step of size h from x at t (the delayed depths as hssv_run_memory takes them) */
static int lm_step(lm_work_t *W, const double *x, double t, double h, double *xn, double *sig) {
    double zq[3];
    zq[0] = lm_hist(W, t - W->lag);
    zq[1] = lm_hist(W, (t + 0.5 * h) - W->lag);
    zq[2] = lm_hist(W, (t + h) - W->lag);
    W->arg[0] = x; W->arg[1] = &t; W->arg[2] = &h; W->arg[3] = W->pd;
    W->arg[4] = &zq[0]; W->arg[5] = &zq[1]; W->arg[6] = &zq[2];
    W->res[0] = xn; W->res[1] = sig;
    return hssv_step_mem(W->arg, W->res, W->iw, W->w, 0);
}

/* the step k from x at t to tn split at ts (t < ts < tn), and again at tb if ts < tb < tn (a
 * jump at (ts + tb) / 2, as hssv_loc_row splits it); the first split point is step k's knot */
static int lm_split(lm_work_t *W, long k, const double *x, double t, double ts, double tb,
                    double tn, double *xn) {
    double xm[HSSV_NX], xb[HSSV_NX], sg[HSSV_NS];
    if (lm_step(W, x, t, ts - t, xm, sg)) return 1;
    lm_knot(W, k, ts, xm);
    if (!(tb > ts && tb < tn)) return lm_step(W, xm, ts, tn - ts, xn, sg);
    if (lm_step(W, xm, ts, tb - ts, xb, sg)) return 1;
    return lm_step(W, xb, tb, tn - tb, xn, sg);
}

/* the immersion's switching function with the memory, |offset| - R', at (x, t) */
static double lm_immersion(const lm_work_t *W, const double *x, double t, const double *p) {
    const double off = (x[0] + p[HSSV_P_L] * x[3] - lm_hist(W, t - W->lag)) / p[HSSV_P_R];
    return fabs(off) - W->pd[HSSV_PD_GAP];
}

/* the switching functions with the memory: the immersion's, then the servo clips' */
static int lm_switches(const lm_work_t *W, const double *x, const double *sig, double t,
                       const double *p, double *s) {
    int n = hssv_switches(x, sig, p, W->pd, s);
    s[0] = lm_immersion(W, x, t, p);
    return n;
}

/*
 * hssv_run_memory with the switch-located steps (same arguments, outputs and statuses;
 * constant parameters; needs tau = L/V > dt). *n_splits counts the steps that were split.
 */
HSSV_EXPORT int hssv_run_located_memory(const double *x0, double t0, double dt, long n_steps,
                                        long record_every, const double *p,
                                        const double *bound, double *x_out, double *sig_out,
                                        long *fail_step, double *x_fail, long *n_splits) {
    lm_work_t W;
    double pd[HSSV_NPD], x[HSSV_NX], xn[HSSV_NX], xnn[HSSV_NX], sig[HSSV_NS], sig1[HSSV_NS];
    double s0[HSSV_MAX_SW], s1[HSSV_MAX_SW], sm[HSSV_MAX_SW], te[3], td[4];
    int nte = 0, ntd = 0, status = HSSV_OK;
    long row = 0;

    W.V = p[HSSV_P_V];
    W.lag = p[HSSV_P_L] / W.V;
    if (!(W.lag > dt)) return HSSV_EVAL_FAILED;
    if (hssv_hist_init(&W.H, x0, t0, dt, W.V, W.lag)) return HSSV_EVAL_FAILED;
    const size_t cap = (size_t)W.H.cap;
    W.kj = malloc(sizeof(long) * cap);
    W.kt = malloc(sizeof(double) * cap);
    W.kz = malloc(sizeof(double) * cap);
    W.kzd = malloc(sizeof(double) * cap);
    if (!W.kj || !W.kt || !W.kz || !W.kzd) { status = HSSV_EVAL_FAILED; goto done; }
    for (size_t i = 0; i < cap; ++i) { W.kj[i] = -1; W.H.z[i] = W.H.zd[i] = 0.0; }
    W.pd = pd;
    if (hssv_derive_vec(p, pd)) { status = HSSV_EVAL_FAILED; goto done; }
    nte = hssv_jump_times(p, te);
    td[ntd++] = t0 + W.lag;
    for (int i = 0; i < nte; ++i) td[ntd++] = te[i] + W.lag;
    *n_splits = 0;
    memcpy(x, x0, sizeof x);
    *fail_step = -1;
    if (hssv_out_of_bound(x, bound)) {
        *fail_step = 0;
        memcpy(x_fail, x, sizeof x);
        status = HSSV_DIVERGED;
        goto done;
    }
    lm_store(&W, 0, x);
    if (lm_step(&W, x, t0, dt, xn, sig)) { status = HSSV_EVAL_FAILED; goto done; }
    /* s0: the switching functions at t_k, carried from the previous step's end */
    const int n = lm_switches(&W, x, sig, t0, p, s0);
    for (long k = 0; k <= n_steps; ++k) {
        if (run_stop_requested(k)) { status = HSSV_STOPPED; goto done; }
        const double t = t0 + (double)k * dt;
        if (k % record_every == 0) {
            memcpy(x_out + row * HSSV_NX, x, sizeof x);
            memcpy(sig_out + row * HSSV_NS, sig, sizeof sig);
            ++row;
        }
        if (k == n_steps) break;
        const double tn = t0 + (double)(k + 1) * dt;
        /* a jump in (t, tn]: split a hair before and after it */
        double ts = tn, tb = tn;
        for (int i = 0; i < nte; ++i) hssv_jump_pieces(te[i], t, dt, tn, &ts, &tb);
        /* the immersion's switching function at the unsplit step's end (its delayed depth is
         * on the history up to t_k, tau > dt); in contact at either end, a delayed image of a
         * jump inside (t, tn) is split exactly there */
        const double imm1 = lm_immersion(&W, xn, tn, p);
        if (s0[0] > 0.0 || imm1 > 0.0) {
            for (int i = 0; i < ntd; ++i) {
                double hair = 1e-12 * (fabs(td[i]) > 1.0 ? fabs(td[i]) : 1.0);
                if (td[i] > t + hair && td[i] < tn - hair && td[i] < ts) ts = tb = td[i];
            }
        }
        if (ts < tn) {
            if (lm_split(&W, k, x, t, ts, tb, tn, xn)) { status = HSSV_EVAL_FAILED; goto done; }
            ++*n_splits;
        } else {
            W.kj[k % W.H.cap] = -1;   /* no knot in [t_k, t_{k+1}] (yet) */
        }
        lm_store(&W, k + 1, xn);
        if (lm_step(&W, xn, tn, dt, xnn, sig1)) { status = HSSV_EVAL_FAILED; goto done; }
        hssv_switches(xn, sig1, p, pd, s1);
        s1[0] = ts < tn ? lm_immersion(&W, xn, tn, p) : imm1;   /* the same xn: imm1 */
        if (ts == tn) {  /* a corner crossed: locate it */
            int ev;
            double best = hssv_first_crossing(s0, s1, n, t, dt, tn, &ev);
            if (ev >= 0 && best > t && best < tn) {
                /* one secant iteration on the crossing component */
                double xm[HSSV_NX], xm2[HSSV_NX], sgm[HSSV_NS];
                if (lm_step(&W, x, t, best - t, xm, sgm) || lm_step(&W, xm, best, dt, xm2, sgm)) {
                    status = HSSV_EVAL_FAILED;
                    goto done;
                }
                lm_switches(&W, xm, sgm, best, p, sm);
                best = hssv_secant_crossing(s0, sm, s1, ev, t, best, tn);
                if (lm_split(&W, k, x, t, best, best, tn, xn)) {
                    status = HSSV_EVAL_FAILED;
                    goto done;
                }
                lm_store(&W, k + 1, xn);    /* the final value at t_{k+1} replaces the first */
                if (lm_step(&W, xn, tn, dt, xnn, sig1)) { status = HSSV_EVAL_FAILED; goto done; }
                lm_switches(&W, xn, sig1, tn, p, s1);
                ++*n_splits;
            }
        }
        if (hssv_out_of_bound(xn, bound)) {
            *fail_step = k + 1;
            memcpy(x_fail, xn, sizeof xn);
            status = HSSV_DIVERGED;
            goto done;
        }
        memcpy(x, xn, sizeof x);
        memcpy(sig, sig1, sizeof sig);
        memcpy(xn, xnn, sizeof xn);
        memcpy(s0, s1, sizeof s0);
    }
done:
    free(W.kj); free(W.kt); free(W.kz); free(W.kzd);
    hssv_hist_free(&W.H);
    return status;
}

/* ---- the sampled controller (docs/sensors.md §4) -----------------------------------------
 * hssv_run with a sampled controller: at every sc[1]-th step the noise-free measurement, the
 * sensor suite's errors (hssv_sampled.h, keyed by (seed, run)), the controller-only function
 * hssv_ctrl_linear with the law's parameters pc; the command held over the steps between
 * (hssv_step_held). Constant parameters. One call (the sampler keeps state beyond x), polling
 * hssv_run_stop. aux_out [(n_steps / sc[1] + 1) * (ny + nxh)]: per controller tick (every
 * sc[1]-th step, whatever record_every) the measurement read (ny = sc[0]) and the controller's
 * state after it (nxh = sc[3]). Same statuses as hssv_run. */
typedef struct {
    rec_t R;
    const hssv_smp_t *S;
    double *aux_out;
} rec_smp_t;

static inline void rec_row_smp(void *ctx, long k, const double *x, const double *sig) {
    rec_smp_t *C = (rec_smp_t *)ctx;
    const hssv_smp_t *S = C->S;
    if (k % S->nsub == 0) hssv_smp_aux(S, C->aux_out + (k / S->nsub) * (S->ny + S->nxh));
    if (k % C->R.every) return;
    rec_row(&C->R, k, x, sig);
}

HSSV_EXPORT int hssv_smp_sc_len(void) { return HSSV_SC_LEN; }

HSSV_EXPORT int hssv_run_sampled(const double *x0, double t0, double dt, long n_steps,
                                 long record_every, const double *p, const double *bound,
                                 const double *sc, const double *pc, uint64_t seed,
                                 uint64_t run, double *x_out, double *sig_out, double *aux_out,
                                 long *fail_step, double *x_fail) {
    hssv_traj_t T;
    hssv_smp_t S;
    double xe[HSSV_NX];
    *fail_step = -1;
    if (record_every < 1 || hssv_smp_init(&S, sc, pc, seed, run)) return HSSV_EVAL_FAILED;
    rec_smp_t C = {{record_every, x_out, sig_out}, &S, aux_out};
    int rc = hssv_traj_init(&T, x0, t0, dt, p, 0, 0, 0, 0, 0, 0);
    if (rc == HSSV_TRAJ_OK) rc = hssv_traj_sampled(&T, &S);
    if (rc == HSSV_TRAJ_OK)
        rc = hssv_traj_loop(&T, x0, 0, n_steps, n_steps, n_steps % record_every == 0, bound,
                            &hssv_run_stop, rec_row_smp, &C, fail_step, xe);
    else
        rc = 2;
    hssv_traj_free(&T);
    if (rc == 0) return HSSV_OK;
    if (rc == 1) {
        memcpy(x_fail, xe, sizeof xe);
        return HSSV_DIVERGED;
    }
    return rc == 3 ? HSSV_STOPPED : HSSV_EVAL_FAILED;
}

/* The generator alone, for the tests: n blocks' normals (4 each) of counters
 * (sample0 + i, channel, stream, 0) under the key (seed, run). */
HSSV_EXPORT void hssv_noise_normals(uint64_t seed, uint64_t run, uint64_t sample0, long n,
                                    uint64_t channel, uint64_t stream, double *out) {
    const uint64_t key[2] = {seed, run};
    for (long i = 0; i < n; ++i)
        hssv_normals(key, sample0 + (uint64_t)i, channel, stream, 2, out + 4 * i);
}

/* Philox4x64-10 of one counter under one key, for the tests against numpy's Philox. */
HSSV_EXPORT void hssv_philox_block(const uint64_t *ctr, const uint64_t *key, uint64_t *out) {
    hssv_philox4x64(ctr, key, out);
}
