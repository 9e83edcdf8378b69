/*
 * The generated RK4 step specialised for the servo mode that the raw parameters p ask for:
 * bitwise the same results as hssv_step_pd, fewer instructions (the other modes' selects are
 * folded away at code generation). Shared by sim_driver.c and batch_driver.c.
 */
#ifndef HSSV_STEP_SELECT_H
#define HSSV_STEP_SELECT_H

#include "hssv_gen.h"
#include "hssv_config.h"

typedef int (*hssv_step_fn)(const casadi_real **arg, casadi_real **res, casadi_int *iw,
                            casadi_real *w, int mem);

static inline hssv_step_fn hssv_step_for(const double *p) {
    int limits_on = p[HSSV_P_LIMITS_ON] > 0.5, lag_on = p[HSSV_P_LAG_ON] > 0.5;
    if (limits_on && lag_on) return hssv_step_pd_limited;
    if (lag_on) return hssv_step_pd_ideal;
    if (!limits_on) return hssv_step_pd_no_lag;
    return hssv_step_pd;  /* limits without lag: not a mode of Params, kept general */
}

#endif
