/*
 * What the two scalar C loops (sim_driver.c, batch_driver.c) share: the choice of the step
 * and the divergence test. Include it only in files compiled without -ffinite-math-only.
 */
#ifndef HSSV_SCALAR_LOOP_H
#define HSSV_SCALAR_LOOP_H

#include <math.h>

#include "hssv_gen.h"
#include "hssv_config.h"

/* The generated RK4 step specialised for the servo mode that the raw parameters p ask for:
 * bitwise the same results as hssv_step_pd, fewer instructions (the other modes' selects are
 * folded away at code generation). */
typedef int (*hssv_step_fn)(const casadi_real **arg, casadi_real **res, casadi_int *iw,
                            casadi_real *w, int mem);

static inline hssv_step_fn hssv_step_for(const double *p) {
    int limits_on = p[HSSV_P_LIMITS_ON] > 0.5, lag_on = p[HSSV_P_LAG_ON] > 0.5;
    if (limits_on && lag_on) return hssv_step_pd_limited;
    if (lag_on) return hssv_step_pd_ideal;
    if (!limits_on) return hssv_step_pd_no_lag;
    return hssv_step_pd;  /* limits without lag: not a mode of Params, kept general */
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

#endif
