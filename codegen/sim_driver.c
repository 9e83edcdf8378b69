/*
 * The thin C loop around the generated RK4 step (hssv_step_pd): N steps in one call,
 * N chosen at run time, the trajectory written into caller-owned arrays.
 *
 * Compiled WITHOUT -ffinite-math-only / -ffast-math so that the divergence check below
 * (which must see NaN and Inf) is reliable; the generated code is a separate translation unit.
 */
#include <math.h>
#include <string.h>

#include "hssv_gen.h"
#include "hssv_config.h"
#include "scalar_loop.h"

#define HSSV_EXPORT __attribute__((visibility("default")))

HSSV_EXPORT const char *hssv_build_id(void) { return HSSV_BUILD_ID; }
HSSV_EXPORT int hssv_nx(void) { return HSSV_NX; }
HSSV_EXPORT int hssv_ns(void) { return HSSV_NS; }

enum { HSSV_OK = 0, HSSV_DIVERGED = 1, HSSV_EVAL_FAILED = 2 };

/*
 * Steps k = k_first .. k_last of a run of RK4 steps of size dt from t0 (time t0 + k dt, so a
 * run cut into slices gives bitwise the results of one call) with raw parameters p, from the
 * state x0 at step k_first. Records rows k = 0, r, 2r, ... (r = record_every) that fall in
 * the slice, at row index k / r of the whole run's arrays:
 *   x_out   [rows * HSSV_NX]  states at t0 + k dt
 *   sig_out [rows * HSSV_NS]  signals at t0 + k dt
 * On HSSV_OK, x_end holds the state at step k_last (the next slice's x0). Returns HSSV_OK, or
 * HSSV_DIVERGED with *fail_step = k and x_fail = the state at step k (the first one that left
 * |x_i| <= bound_i or was not finite).
 */
HSSV_EXPORT int hssv_run_slice(const double *x0, double t0, double dt, long k_first,
                               long k_last, long record_every, const double *p,
                               const double *bound, double *x_out, double *sig_out,
                               long *fail_step, double *x_fail, double *x_end) {
    const casadi_real *arg[HSSV_SZ_ARG];
    casadi_real *res[HSSV_SZ_RES];
    casadi_int iw[HSSV_SZ_IW];
    casadi_real w[HSSV_SZ_W];
    double pd[HSSV_NPD], x[HSSV_NX], xn[HSSV_NX], sig[HSSV_NS], t;
    hssv_step_fn step = hssv_step_for(p);

    if (k_first < 0 || k_last < k_first || record_every < 1) return HSSV_EVAL_FAILED;
    arg[0] = p;
    res[0] = pd;
    if (hssv_derive(arg, res, iw, w, 0)) return HSSV_EVAL_FAILED;
    memcpy(x, x0, sizeof x);
    *fail_step = -1;
    if (hssv_out_of_bound(x, bound)) {
        *fail_step = k_first;
        memcpy(x_fail, x, sizeof x);
        return HSSV_DIVERGED;
    }
    for (long k = k_first; k <= k_last; ++k) {
        int record = k % record_every == 0;
        if (k == k_last && !record) break;  /* the slice's end: its state is all we need */
        t = t0 + (double)k * dt;
        arg[0] = x; arg[1] = &t; arg[2] = &dt; arg[3] = pd;
        res[0] = xn; res[1] = sig;
        if (step(arg, res, iw, w, 0)) return HSSV_EVAL_FAILED;
        if (record) {
            long row = k / record_every;
            memcpy(x_out + row * HSSV_NX, x, sizeof x);
            memcpy(sig_out + row * HSSV_NS, sig, sizeof sig);
        }
        if (k == k_last) break;  /* the last call only gave the final signals */
        if (hssv_out_of_bound(xn, bound)) {
            *fail_step = k + 1;
            memcpy(x_fail, xn, sizeof xn);
            return HSSV_DIVERGED;
        }
        memcpy(x, xn, sizeof x);
    }
    memcpy(x_end, x, sizeof x);
    return HSSV_OK;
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
