/*
 * The RTI MPC as flight code: one C99 translation unit (docs/mpc.md "The MPC in C").
 * hssv_casadi.flight.mpc_export writes it from this file: the CasADi C of the step's graph
 * parts (rti_prep: the stage linearisations and the QP's data; rti_qp: qrqp with its
 * iteration cap; rti_post: the QP solution's check and the predicted next state) replaces
 * the CASADI mark, the OCP's constant data the DATA mark, and the prefix hssv_mpc_ /
 * HSSV_MPC_ the export's. The rest is the Python loop's controller
 * (hssv_casadi/control/mpc/mpc_loop.py, Controller), operation for operation: the depth
 * governor, the disturbance estimate and its target, the shift of the plan, the acceptance
 * test, the shifted-plan fallback projected onto the limits, the status.
 * No allocation, no I/O: the object calls libm, memcpy and memset only.
 */
#include <math.h>
#include <string.h>

#include "hssv_controller.h"

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
/* @CASADI@ */
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

/* @DATA@ */

#define HSSV_MPC_MAGIC 0x4d504346UL   /* "MPCF" */
#define NXS 6                          /* the OCP's state  */
#define NUS 3                          /* [v (2), slack]   */
#define STRIDE (NXS + NUS)
#define NW HSSV_MPC_NX

static int finite_all(const double *x, int n) {
    int i;
    for (i = 0; i < n; ++i)
        if (!(x[i] - x[i] == 0.0)) return 0;   /* NaN and +-Inf give NaN */
    return 1;
}

static double clip(double x, double lo, double hi) {
    /* np.clip: min(max(x, lo), hi) */
    double a = x > lo ? x : lo;
    if (x != x) a = x;
    return a < hi ? a : hi;
}

void hssv_mpc_default_params(hssv_mpc_params *params) {
    if (params) *params = hssv_mpc_DEFAULTS;
}

static int params_ok(const hssv_mpc_params *p) {
    const double *v[] = {&p->delta_max, &p->rate_max, &p->omega, &p->target_limit,
                         &p->max_depth_error, &p->Ts, &p->qp_tol};
    int i;
    for (i = 0; i < 7; ++i)
        if (!(isfinite(*v[i]) && *v[i] > 0.0)) return 0;
    if (!(isfinite(p->backoff) && p->backoff >= 0.0 && p->backoff < 0.5)) return 0;
    if (!(isfinite(p->estimator_gain) && p->estimator_gain > 0.0 && p->estimator_gain <= 1.0))
        return 0;
    if (!finite_all(p->u_trim, 2) || !finite_all(p->B_wq_inv, 4)) return 0;
    if (p->offset_free != 0 && p->offset_free != 1) return 0;
    return 1;
}

/* OcpData.target(d): the steady state under the disturbance d (the plant is affine in
 * delta: the trim moves by -B_wq^-1 d), the command within target_limit. */
static void retarget(hssv_mpc_workspace *ws, double z_target) {
    const hssv_mpc_params *p = &ws->params;
    int i;
    for (i = 0; i < 2; ++i) {
        double c = p->u_trim[i] - (p->B_wq_inv[2 * i] * ws->d_hat[0]
                                   + p->B_wq_inv[2 * i + 1] * ws->d_hat[1]);
        c = clip(c, -p->target_limit, p->target_limit);
        ws->x_t[4 + i] = c;
        ws->v_t[i] = c;
    }
    ws->x_t[0] = z_target;
    ws->x_t[1] = ws->x_t[2] = ws->x_t[3] = 0.0;
}

int hssv_mpc_set_params(hssv_mpc_workspace *ws, const hssv_mpc_params *params) {
    if (!ws || !params || ws->magic != HSSV_MPC_MAGIC) return HSSV_MPC_ERR_ARG;
    if (!params_ok(params)) return HSSV_MPC_ERR_PARAM;
    ws->params = *params;
    return HSSV_MPC_OK;
}

int hssv_mpc_reset(hssv_mpc_workspace *ws, const double xhat0[HSSV_MPC_NX]) {
    if (!ws || ws->magic != HSSV_MPC_MAGIC) return HSSV_MPC_ERR_ARG;
    if (xhat0 && !finite_all(xhat0, NW)) return HSSV_MPC_ERR_INPUT;
    memcpy(ws->plan0, xhat0 ? xhat0 : hssv_mpc_COLD_PLAN, sizeof ws->plan0);
    memcpy(ws->plan, ws->plan0, sizeof ws->plan);
    memset(ws->lam_x, 0, sizeof ws->lam_x);
    memset(ws->lam_a, 0, sizeof ws->lam_a);
    ws->d_hat[0] = ws->d_hat[1] = 0.0;
    memset(ws->x1, 0, sizeof ws->x1);
    ws->have_x1 = 0;
    ws->first = 1;
    ws->last_u[0] = ws->last_u[1] = 0.0;
    ws->z_off = 0.0;
    ws->steps = 0;
    ws->qp_rc = 0;
    ws->violation = 0.0;
    retarget(ws, hssv_mpc_COLD_PLAN[0]);
    return HSSV_MPC_OK;
}

int hssv_mpc_init(hssv_mpc_workspace *ws, const hssv_mpc_params *params) {
    if (!ws) return HSSV_MPC_ERR_ARG;
    ws->magic = 0;
    if (params && !params_ok(params)) return HSSV_MPC_ERR_PARAM;
    ws->params = params ? *params : hssv_mpc_DEFAULTS;
    ws->magic = HSSV_MPC_MAGIC;
    return hssv_mpc_reset(ws, 0);
}

/* mpc_ocp.shift: stage k takes stage k+1's values, the last repeats */
static void shift_plan(const double *w, double *out) {
    memcpy(out, w + STRIDE, sizeof(double) * (NW - NXS - STRIDE));
    memcpy(out + NW - STRIDE - NXS, w + NW - NXS, sizeof(double) * NXS);
    memcpy(out + NW - NXS - NUS, w + NW - NXS - NUS, sizeof(double) * NUS);
    memcpy(out + NW - NXS, w + NW - NXS, sizeof(double) * NXS);
}

/* Controller.project: the fallback's first command onto the angle and rate limits at the
 * measured state xs (c = v + K_in (xs - x_t)). */
static void project(const hssv_mpc_workspace *ws, const double *xs, double *v) {
    const hssv_mpc_params *p = &ws->params;
    double dmax = p->delta_max * (1 - p->backoff);
    double rstep = p->rate_max * (1 - p->backoff) / p->omega;
    int i, j;
    for (i = 0; i < 2; ++i) {
        double fb = 0.0, c;
        for (j = 0; j < NXS; ++j) fb += hssv_mpc_K_IN[i * NXS + j] * (xs[j] - ws->x_t[j]);
        c = v[i] + fb;
        c = clip(c, xs[4 + i] - rstep, xs[4 + i] + rstep);
        c = clip(c, -dmax, dmax);
        v[i] = c - fb;
    }
}

/* one QP from the prepared data and the multipliers lam_x, lam_a, and its check
 * (RtiSolver._result): 1 when accepted; *rc the QP's return code (0 solved, -1 at the cap,
 * 4 no search direction, 1 bad bounds). */
static int solve_qp(hssv_mpc_workspace *ws, const double *lam_x, const double *lam_a, int *rc) {
    ws->arg[0] = hssv_mpc_H_NZ; ws->arg[1] = ws->g; ws->arg[2] = ws->A; ws->arg[3] = ws->lba;
    ws->arg[4] = ws->uba; ws->arg[5] = ws->lbw; ws->arg[6] = ws->ubw; ws->arg[7] = ws->guess;
    ws->arg[8] = lam_x; ws->arg[9] = lam_a; ws->arg[10] = 0; ws->arg[11] = 0;
    ws->res[0] = ws->w; ws->res[1] = &ws->cost; ws->res[2] = ws->lao; ws->res[3] = ws->lxo;
    *rc = hssv_mpc_rti_qp(ws->arg, ws->res, ws->iw, ws->work, 0);
    if (*rc != 0 && *rc != -1) return 0;   /* solved, or stopped at the cap (QP_MAX_ITER) */
    ws->arg[0] = ws->A; ws->arg[1] = ws->lba; ws->arg[2] = ws->uba; ws->arg[3] = ws->lbw;
    ws->arg[4] = ws->ubw; ws->arg[5] = ws->w; ws->arg[6] = ws->xs; ws->arg[7] = ws->x_t;
    ws->arg[8] = ws->d_hat;
    ws->res[0] = &ws->violation; ws->res[1] = ws->x1n;
    if (hssv_mpc_rti_post(ws->arg, ws->res, ws->iw, ws->work, 0)) return 0;
    /* accepted when finite and within the QP's own constraints */
    return isfinite(ws->violation) && ws->violation <= ws->params.qp_tol &&
           finite_all(ws->w, NW);
}

int hssv_mpc_step(hssv_mpc_workspace *ws, const double y[HSSV_MPC_NY],
                  const double r[HSSV_MPC_NR], double u[HSSV_MPC_NU]) {
    const hssv_mpc_params *p;
    double zr, m, v[2];
    int i, rc, ok, status;
    if (!ws || !y || !r || !u || ws->magic != HSSV_MPC_MAGIC) {
        if (u && ws && ws->magic == HSSV_MPC_MAGIC) memcpy(u, ws->last_u, sizeof ws->last_u);
        return HSSV_MPC_ERR_ARG;
    }
    p = &ws->params;
    if (!finite_all(y, HSSV_MPC_NY) || !finite_all(r, HSSV_MPC_NR)) {
        memcpy(u, ws->last_u, sizeof ws->last_u);
        return HSSV_MPC_ERR_INPUT;
    }
    /* Controller.governed: the depth error the OCP sees clipped to +-max_depth_error */
    zr = r[0];
    m = p->max_depth_error;
    memcpy(ws->xs, y, sizeof ws->xs);
    ws->xs[0] = zr + clip(y[0] - zr, -m, m);
    ws->z_off = y[0] - ws->xs[0];
    /* Controller.estimate: the disturbance from the last period's prediction error */
    if (p->offset_free && ws->have_x1) {
        double e0 = ws->xs[1] - ws->x1[1], e1 = ws->xs[2] - ws->x1[2];
        if (isfinite(e0) && isfinite(e1)) {
            ws->d_hat[0] = ws->d_hat[0] + p->estimator_gain * e0 / p->Ts;
            ws->d_hat[1] = ws->d_hat[1] + p->estimator_gain * e1 / p->Ts;
        }
    }
    retarget(ws, zr);
    /* the linearisation point: the previous plan shifted one period (not at the first) */
    if (ws->first) memcpy(ws->guess, ws->plan, sizeof ws->guess);
    else shift_plan(ws->plan, ws->guess);
    memcpy(ws->guess, ws->xs, sizeof ws->xs);
    /* the QP's data */
    ws->arg[0] = ws->xs; ws->arg[1] = ws->guess; ws->arg[2] = ws->x_t; ws->arg[3] = ws->v_t;
    ws->arg[4] = ws->d_hat;
    ws->res[0] = ws->A; ws->res[1] = ws->lba; ws->res[2] = ws->uba; ws->res[3] = ws->lbw;
    ws->res[4] = ws->ubw; ws->res[5] = ws->g;
    if (hssv_mpc_rti_prep(ws->arg, ws->res, ws->iw, ws->work, 0)) {
        memcpy(u, ws->last_u, sizeof ws->last_u);
        return HSSV_MPC_ERR_EVAL;
    }
    /* the QP, warm-started by the guess and the last accepted multipliers; a QP not
     * accepted is solved once more from zero multipliers (a cold active set: qrqp's warm
     * start can stop without a search direction at a degenerate vertex) */
    ws->retried = 0;
    ok = solve_qp(ws, ws->lam_x, ws->lam_a, &rc);
    if (!ok) {
        memset(ws->lam0_x, 0, sizeof ws->lam0_x);
        memset(ws->lam0_a, 0, sizeof ws->lam0_a);
        ws->retried = 1;
        ok = solve_qp(ws, ws->lam0_x, ws->lam0_a, &rc);
    }
    ws->qp_rc = rc;
    if (ok) {
        memcpy(ws->lam_x, ws->lxo, sizeof ws->lam_x);
        memcpy(ws->lam_a, ws->lao, sizeof ws->lam_a);
        memcpy(ws->plan, ws->w, sizeof ws->plan);
        memcpy(ws->x1, ws->x1n, sizeof ws->x1);
        ws->have_x1 = 1;
        v[0] = ws->plan[NXS];
        v[1] = ws->plan[NXS + 1];
        status = rc == 0 ? HSSV_MPC_OK : HSSV_MPC_CAPPED;
    } else {
        /* the shifted plan (x_0 the measurement), its first command projected */
        memcpy(ws->plan, ws->guess, sizeof ws->plan);
        ws->have_x1 = 0;
        v[0] = ws->plan[NXS];
        v[1] = ws->plan[NXS + 1];
        project(ws, ws->xs, v);
        status = HSSV_MPC_FALLBACK;
    }
    ws->first = 0;
    ++ws->steps;
    if (!finite_all(v, 2)) {
        memcpy(u, ws->last_u, sizeof ws->last_u);
        return HSSV_MPC_ERR_EVAL;
    }
    for (i = 0; i < 2; ++i) u[i] = ws->last_u[i] = v[i];
    return status;
}

const char *hssv_mpc_status_name(int status) {
    switch (status) {
    case HSSV_MPC_OK: return "OK";
    case HSSV_MPC_CAPPED: return "CAPPED";
    case HSSV_MPC_FALLBACK: return "FALLBACK";
    case HSSV_MPC_ERR_ARG: return "ERR_ARG";
    case HSSV_MPC_ERR_PARAM: return "ERR_PARAM";
    case HSSV_MPC_ERR_INPUT: return "ERR_INPUT";
    case HSSV_MPC_ERR_EVAL: return "ERR_EVAL";
    default: return "UNKNOWN";
    }
}
