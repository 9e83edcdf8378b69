/*
 * The C closed loop of the flight MPC (docs/mpc.md "The MPC in C"): the exported controller
 * (generated/flight_mpc/hssv_controller.c) against the generated plant, as
 * hssv_casadi/control/mpc/mpc_loop.py flies it: every period Ts one hssv_mpc_step on the
 * measured [x; delta], its command held over the period through the runtime delta_ff of the
 * compiled command law, the plant's RK4 steps at dt by the single run's loop (scalar_loop.h,
 * hssv_traj_loop, as hssv_run_slice flies a period), the rows kept every record_every steps
 * exactly where the Python loop keeps them. Many runs a call on pthreads (each its own
 * workspace; a run's result does not depend on the thread that ran it), stoppable through
 * hssv_mpc_flight_stop (polled every period; Python's runtime/interrupt.py sets it).
 * Compiled without -ffinite-math-only (the divergence test sees NaN and Inf).
 */
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hssv_gen.h"
#include "hssv_config.h"
#include "scalar_loop.h"
#include "hssv_controller.h"
#include "mpc_flight_id.h"

#ifndef HSSV_EXPORT
#define HSSV_EXPORT __attribute__((visibility("default")))
#endif

HSSV_EXPORT int hssv_mpc_flight_stop = 0;
HSSV_EXPORT const char *hssv_mpc_flight_build_id(void) { return HSSV_MPC_FLIGHT_BUILD_ID; }
HSSV_EXPORT int hssv_mpc_flight_nx(void) { return HSSV_NX; }
HSSV_EXPORT int hssv_mpc_flight_ns(void) { return HSSV_NS; }
HSSV_EXPORT int hssv_mpc_flight_np(void) { return HSSV_NP; }
HSSV_EXPORT int hssv_mpc_flight_nw(void) { return HSSV_MPC_NX; }
HSSV_EXPORT long hssv_mpc_flight_workspace_bytes(void) { return (long)HSSV_MPC_WORKSPACE_BYTES; }
HSSV_EXPORT void hssv_mpc_flight_default_params(hssv_mpc_params *p) { hssv_mpc_default_params(p); }

typedef struct {
    long every, base, spp;
    int last;
    double *x_out, *sig_out;
} rec_t;

/* the rows of period j (base = j spp) on the record grid; its last row only in the last
 * period (otherwise the next period's row 0, with the next command, is the one kept) */
static inline void rec_row(void *ctx, long k, const double *x, const double *sig) {
    const rec_t *R = (const rec_t *)ctx;
    long g = R->base + k;
    if (g % R->every || (k == R->spp && !R->last)) return;
    memcpy(R->x_out + (g / R->every) * HSSV_NX, x, sizeof(double) * HSSV_NX);
    memcpy(R->sig_out + (g / R->every) * HSSV_NS, sig, sizeof(double) * HSSV_NS);
}

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* the calling thread's CPU time (a solve's own work, without the other jobs of the host) */
static double cpu_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* One closed loop. out_info[6]: [n_rows, fail_step (global, -1: none), t_fail, d_hat0, d_hat1,
 * periods flown]; x_fail[NX]. Returns 0 (ran to the end), 1 diverged, 2 an evaluation failed,
 * 3 stopped, 4 a controller error (cmd_status holds it). */
static int run_one(hssv_mpc_workspace *ws, const hssv_mpc_params *mp, const double *x0,
                   const double *p_in, const double *bound, double z_ref, double dt,
                   long n_periods, long spp, long every, int i_ff, int i_xref, double *x_out,
                   double *sig_out, double *cmds, int *cmd_status, double *solve_s,
                   double *info, double *x_fail) {
    double p[HSSV_NP], x[HSSV_NX], xe[HSSV_NX], y[6], r[2] = {z_ref, 0.0}, u[2];
    long j, fail;
    int rc, st, i;
    memcpy(p, p_in, sizeof p);
    memcpy(x, x0, sizeof x);
    info[0] = 0; info[1] = -1; info[2] = NAN; info[5] = 0;
    if (hssv_mpc_init(ws, mp) != HSSV_MPC_OK) return 4;
    for (j = 0; j < n_periods; ++j) {
        double t = (double)(j * spp) * dt, t0, c0;
        if (__atomic_load_n(&hssv_mpc_flight_stop, __ATOMIC_RELAXED)) return 3;
        memcpy(y, x, sizeof y);
        t0 = now_s();
        c0 = cpu_s();
        st = hssv_mpc_step(ws, y, r, u);
        solve_s[2 * j + 1] = cpu_s() - c0;
        solve_s[2 * j] = now_s() - t0;
        if (st < 0) { cmd_status[j] = st; info[5] = (double)j; return 4; }
        cmd_status[j] = st | (ws->retried << 8);   /* bit 8: the QP was solved twice */
        cmds[2 * j] = u[0];
        cmds[2 * j + 1] = u[1];
        /* the inner loop's set point (the cascade's; K = 0 here) and the held command */
        for (i = 0; i < 6; ++i) p[i_xref + i] = ws->x_t[i];
        p[i_xref] = ws->x_t[0] + ws->z_off;
        p[i_ff] = u[0];
        p[i_ff + 1] = u[1];
        {
            hssv_traj_t T;
            rec_t R = {every, j * spp, spp, j == n_periods - 1, x_out, sig_out};
            T.B.splits = 0;
            rc = hssv_traj_init(&T, x, t, dt, p, 0, 0, 0, 0, 0, 0);
            if (rc == HSSV_TRAJ_OK)
                rc = hssv_traj_loop(&T, x, 0, spp, spp, 1, bound, 0, rec_row, &R, &fail, xe);
            else
                rc = 2;
            hssv_traj_free(&T);
        }
        if (rc == 1) {
            long n_ok = fail - 1 > 0 ? fail - 1 : 0;
            info[0] = (double)((j * spp + n_ok) / every + 1);
            info[1] = (double)(j * spp + fail);
            info[2] = t + (double)fail * dt;
            memcpy(x_fail, xe, sizeof xe);
            info[3] = ws->d_hat[0]; info[4] = ws->d_hat[1];
            info[5] = (double)(j + 1);
            return 1;
        }
        if (rc) return 2;
        memcpy(x, xe, sizeof x);
    }
    info[0] = (double)((n_periods * spp) / every + 1);
    info[3] = ws->d_hat[0]; info[4] = ws->d_hat[1];
    info[5] = (double)n_periods;
    return 0;
}

typedef struct {
    long n, next, n_periods, spp, every, rows;
    const double *x0, *p, *bound, *z_ref;
    const hssv_mpc_params *mp;
    double dt;
    int i_ff, i_xref;
    double *x_out, *sig_out, *cmds, *solve_s, *info, *x_fail;
    int *cmd_status, *rc;
    int stopped, failed;
    pthread_mutex_t lock;
} job_t;

static void *worker(void *arg) {
    job_t *J = (job_t *)arg;
    hssv_mpc_workspace *ws = (hssv_mpc_workspace *)malloc(sizeof(hssv_mpc_workspace));
    if (!ws) {
        pthread_mutex_lock(&J->lock);
        J->failed = 1;
        pthread_mutex_unlock(&J->lock);
        return 0;
    }
    for (;;) {
        long i;
        pthread_mutex_lock(&J->lock);
        i = J->next++;
        pthread_mutex_unlock(&J->lock);
        if (i >= J->n) break;
        J->rc[i] = run_one(ws, J->mp, J->x0 + i * HSSV_NX, J->p + i * HSSV_NP,
                           J->bound + i * HSSV_NX, J->z_ref[i], J->dt, J->n_periods, J->spp,
                           J->every, J->i_ff, J->i_xref, J->x_out + i * J->rows * HSSV_NX,
                           J->sig_out + i * J->rows * HSSV_NS, J->cmds + i * 2 * J->n_periods,
                           J->cmd_status + i * J->n_periods, J->solve_s + i * 2 * J->n_periods,
                           J->info + i * 6, J->x_fail + i * HSSV_NX);
        if (J->rc[i] == 3) { J->stopped = 1; break; }
    }
    free(ws);
    return 0;
}

/*
 * n closed loops: x0 [n*NX], p [n*NP] (the loop's raw parameters: K = 0, the plant flown),
 * bound [n*NX], z_ref [n] (the depth target), mp the controller's parameters (0: the
 * exported defaults), dt the plant's step, n_periods periods of spp steps, rows recorded
 * every `every` steps (rows = n_periods spp / every + 1 a run). Outputs per run: x_out
 * [rows*NX], sig_out [rows*NS], cmds [n_periods*2], cmd_status [n_periods], solve_s
 * [n_periods] (wall time of each hssv_mpc_step), info [6], x_fail [NX], rc (run_one's).
 * Returns 0, -3 stopped (hssv_mpc_flight_stop), -1 bad arguments, -2 no memory.
 */
HSSV_EXPORT int hssv_mpc_flight_batch(long n, const double *x0, const double *p,
                                      const double *bound, const double *z_ref,
                                      const hssv_mpc_params *mp, double dt, long n_periods,
                                      long spp, long every, int i_ff, int i_xref, int n_threads,
                                      double *x_out, double *sig_out, double *cmds,
                                      int *cmd_status, double *solve_s, double *info,
                                      double *x_fail, int *rc) {
    job_t J;
    if (n < 0 || n_periods < 1 || spp < 1 || every < 1 || (n_periods * spp) % every) return -1;
    if (i_ff < 0 || i_ff + 2 > HSSV_NP || i_xref < 0 || i_xref + 6 > HSSV_NP) return -1;
    if (n_threads < 1) n_threads = 1;
    if (n_threads > 64) n_threads = 64;
    memset(&J, 0, sizeof J);
    J.n = n; J.n_periods = n_periods; J.spp = spp; J.every = every;
    J.rows = (n_periods * spp) / every + 1;
    J.x0 = x0; J.p = p; J.bound = bound; J.z_ref = z_ref; J.mp = mp; J.dt = dt;
    J.i_ff = i_ff; J.i_xref = i_xref;
    J.x_out = x_out; J.sig_out = sig_out; J.cmds = cmds; J.solve_s = solve_s; J.info = info;
    J.x_fail = x_fail; J.cmd_status = cmd_status; J.rc = rc;
    pthread_mutex_init(&J.lock, 0);
    if (n_threads == 1) {
        worker(&J);
    } else {
        pthread_t th[64];
        int started = 0, i;
        for (i = 0; i < n_threads; ++i) {
            if (pthread_create(&th[i], 0, worker, &J) != 0) break;
            ++started;
        }
        if (started == 0) worker(&J);
        for (i = 0; i < started; ++i) pthread_join(th[i], 0);
    }
    pthread_mutex_destroy(&J.lock);
    if (J.stopped || __atomic_load_n(&hssv_mpc_flight_stop, __ATOMIC_RELAXED)) return -3;
    return J.failed ? -2 : 0;
}

/* One solve on a given state (for the benchmark: per-solve timing inside C). ws_buf of
 * hssv_mpc_flight_workspace_bytes(); reset: 1 to cold-start first; seconds[2]: wall, thread
 * CPU. Returns the status. */
HSSV_EXPORT int hssv_mpc_flight_step(void *ws_buf, int reset, const double *y, double z_ref,
                                     double *u, double *seconds, int *qp_rc) {
    hssv_mpc_workspace *ws = (hssv_mpc_workspace *)ws_buf;
    double r[2] = {z_ref, 0.0}, t0, c0;
    int st;
    if (reset && hssv_mpc_init(ws, 0) != HSSV_MPC_OK) return HSSV_MPC_ERR_ARG;
    t0 = now_s();
    c0 = cpu_s();
    st = hssv_mpc_step(ws, y, r, u);
    seconds[1] = cpu_s() - c0;
    seconds[0] = now_s() - t0;
    *qp_rc = ws->qp_rc;
    return st;
}
