/*
 * Batch evaluation: many trajectories (initial states and parameter vectors) in one call,
 * returning the final states and the per-trajectory metrics of batch_common.h, never the
 * trajectories (memory independent of the horizon). Two engines with bitwise equal results:
 *   scalar  one trajectory at a time through the single run's loop (scalar_loop.h,
 *           hssv_traj_loop) with a row hook that accumulates the metrics;
 *   simd    blocks of 8 (AVX-512) or 4 (AVX2) trajectories in lock-step (batch_block.c),
 *           chosen at run time with __builtin_cpu_supports.
 * Threads (pthreads) take blocks from a shared counter; each has its own work arrays, and a
 * trajectory's result does not depend on which thread ran it.
 * Compiled without -ffinite-math-only so the divergence test sees NaN and Inf.
 */
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "hssv_gen.h"
#include "hssv_config.h"
#include "hssv_batch_config.h"
#include "batch_common.h"
#include "scalar_loop.h"

HSSV_EXPORT int hssv_batch_stop = 0;

HSSV_EXPORT const char *hssv_batch_build_id(void) { return HSSV_BATCH_BUILD_ID; }
HSSV_EXPORT int hssv_batch_nmetrics(void) { return HSSV_NM; }
HSSV_EXPORT int hssv_batch_nx(void) { return HSSV_NX; }
HSSV_EXPORT int hssv_batch_np(void) { return HSSV_NP; }

/* widest vector engine this CPU runs: 8, 4, or 1 (scalar only) */
HSSV_EXPORT int hssv_batch_simd_width(void) {
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f")) return 8;
    if (__builtin_cpu_supports("avx2")) return 4;
    return 1;
}


static inline double fmax_abs(double pk, double v) {
    double a = fabs(v);
    return a > pk ? a : pk;
}

/* The metrics of the rows (batch_common.h), accumulated by the row hook of hssv_traj_loop:
 * the same accumulation as batch_block.c and hssv_casadi/metrics.py. */
typedef struct {
    double dmax, rmax;
    double pk[6], cnt[5], last[5], zf;
    long rows;
} acc_t;

static inline void acc_row(void *ctx, long k, const double *x, const double *sig) {
    acc_t *A = (acc_t *)ctx;
    A->pk[0] = fmax_abs(A->pk[0], sig[HSSV_S_DELTA_C]);
    A->pk[1] = fmax_abs(A->pk[1], sig[HSSV_S_DELTA_F]);
    A->pk[2] = fmax_abs(A->pk[2], sig[HSSV_S_DELTA_C_RATE]);
    A->pk[3] = fmax_abs(A->pk[3], sig[HSSV_S_DELTA_F_RATE]);
    A->pk[4] = fmax_abs(A->pk[4], sig[HSSV_S_PLANING_FORCE]);
    A->pk[5] = fmax_abs(A->pk[5], x[HSSV_X_W]);
    double ind[5] = {
        fabs(sig[HSSV_S_DELTA_C_CMD]) > A->dmax, fabs(sig[HSSV_S_DELTA_F_CMD]) > A->dmax,
        fabs(sig[HSSV_S_DELTA_C_RATE_DEMAND]) > A->rmax,
        fabs(sig[HSSV_S_DELTA_F_RATE_DEMAND]) > A->rmax, sig[HSSV_S_IMMERSION] > 0.0};
    for (int i = 0; i < 5; ++i) { A->cnt[i] += ind[i]; A->last[i] = ind[i]; }
    ++A->rows;
    A->zf = x[HSSV_X_Z];
}

/* The settling pass's hook: the last row with |z - z_final| > band. */
typedef struct {
    double zf, band, last_out;
} settle_t;

static inline void settle_row(void *ctx, long k, const double *x, const double *sig) {
    settle_t *S = (settle_t *)ctx;
    if (fabs(x[HSSV_X_Z] - S->zf) > S->band) S->last_out = (double)k;
}

/* One trajectory, scalar: the single run's loop (scalar_loop.h, hssv_traj_loop) with the
 * metrics hook instead of the records. */
static int run_scalar(const double *x0, const double *p, hssv_profile_t tab, double t0,
                      double dt, long n_steps, const double *bound, int settle,
                      const hssv_smp_in_t *smp, double *xf, double *m) {
    hssv_traj_t T;
    hssv_smp_t S;
    int rc = hssv_traj_init(&T, x0, t0, dt, p, tab.n_knots, tab.kt, tab.kp, 0, tab.memory,
                            tab.located);
    if (!rc && smp)   /* the sampled controller (docs/sensors.md): the single run's sampler */
        rc = hssv_smp_init(&S, smp->sc, smp->pc, smp->seed, smp->run[0])
             || hssv_traj_sampled(&T, &S);
    if (rc) { hssv_traj_free(&T); return 2; }
    acc_t A = {.dmax = p[HSSV_P_DELTA_MAX], .rmax = p[HSSV_P_RATE_MAX]};
    long fail = -1;
    rc = hssv_traj_loop(&T, x0, 0, n_steps, n_steps, 1, bound, &hssv_batch_stop, acc_row, &A,
                        &fail, xf);
    if (rc == 2 || rc == 3) { hssv_traj_free(&T); return rc; }
    double last_out = -2.0;
    if (settle && A.rows > 1) {
        /* second pass, bitwise the same rows (bound 0: the first pass found where they end) */
        settle_t S = {.zf = A.zf, .band = HSSV_SETTLING_FRACTION * fabs(x0[HSSV_X_Z] - A.zf),
                      .last_out = -1.0};
        if (!(S.band > HSSV_SETTLING_FLOOR_M)) S.band = HSSV_SETTLING_FLOOR_M;
        double x_last[HSSV_NX];
        long f2;
        rc = hssv_traj_loop(&T, x0, 0, A.rows - 1, n_steps, 0, 0, &hssv_batch_stop,
                            settle_row, &S, &f2, x_last);
        if (rc) { hssv_traj_free(&T); return rc; }
        settle_row(&S, A.rows - 1, x_last, 0);   /* the last row: its step is not taken */
        last_out = S.last_out;
    }
    hssv_traj_free(&T);
    m[HSSV_M_PEAK_DELTA_C] = A.pk[0];
    m[HSSV_M_PEAK_DELTA_F] = A.pk[1];
    m[HSSV_M_PEAK_RATE_C] = A.pk[2];
    m[HSSV_M_PEAK_RATE_F] = A.pk[3];
    m[HSSV_M_PEAK_FP] = A.pk[4];
    m[HSSV_M_PEAK_W] = A.pk[5];
    m[HSSV_M_N_ANGLE_C] = A.cnt[0] - A.last[0];
    m[HSSV_M_N_ANGLE_F] = A.cnt[1] - A.last[1];
    m[HSSV_M_N_RATE_C] = A.cnt[2] - A.last[2];
    m[HSSV_M_N_RATE_F] = A.cnt[3] - A.last[3];
    m[HSSV_M_N_PLANING] = A.cnt[4] - A.last[4];
    m[HSSV_M_Z_FINAL] = A.zf;
    m[HSSV_M_N_ROWS] = (double)A.rows;
    m[HSSV_M_FAIL_STEP] = (double)fail;
    m[HSSV_M_LAST_OUT] = last_out;
    return 0;
}

#define MAX_W 8

typedef struct {
    long n, next, block;
    const double *x0, *p, *bound;
    hssv_profile_t prof;
    double t0, dt;
    long n_steps;
    int settle, width, status;
    const hssv_smp_in_t *smp;   /* the sampled controller, or 0 */
    double *xf, *met;
    pthread_mutex_t lock;
} job_t;

static void *worker(void *arg) {
    job_t *J = (job_t *)arg;
    double pd[MAX_W * HSSV_NPD];
    for (;;) {
        pthread_mutex_lock(&J->lock);
        long i0 = J->next;
        J->next += J->block;
        pthread_mutex_unlock(&J->lock);
        if (i0 >= J->n) break;
        if (__atomic_load_n(&hssv_batch_stop, __ATOMIC_RELAXED)) { J->status = 3; break; }
        long nl = J->n - i0 < J->block ? J->n - i0 : J->block;
        for (long i = 0; i < nl; ++i) {
            if (hssv_derive_vec(J->p + (i0 + i) * HSSV_NP, pd + i * HSSV_NPD)) { J->status = 2; return 0; }
        }
        hssv_profile_t tab = J->prof;
        if (tab.n_knots > 0) tab.kp += i0 * (long)tab.n_knots * HSSV_NP;
        hssv_smp_in_t smp_at, *smp = 0;
        if (J->smp) {   /* the block's first trajectory's sampler inputs */
            smp_at = *J->smp;
            smp_at.sc += i0 * HSSV_SC_LEN;
            smp_at.pc += i0 * HSSV_NPC;
            smp_at.run += i0;
            smp = &smp_at;
        }
        if (J->width == 1) {
            int rc = run_scalar(J->x0 + i0 * HSSV_NX, J->p + i0 * HSSV_NP, tab, J->t0,
                                J->dt, J->n_steps, J->bound + i0 * HSSV_NX, J->settle, smp,
                                J->xf + i0 * HSSV_NX, J->met + i0 * HSSV_NM);
            if (rc) {
                J->status = rc;
                return 0;
            }
        } else {
            hssv_block_fn f = J->width == 8 ? hssv_block_w8 : hssv_block_w4;
            int rc = f((int)nl, J->x0 + i0 * HSSV_NX, pd, J->p + i0 * HSSV_NP, tab, J->t0,
                       J->dt, J->n_steps, J->bound + i0 * HSSV_NX, J->settle, smp,
                       J->xf + i0 * HSSV_NX, J->met + i0 * HSSV_NM);
            if (rc) {
                J->status = rc;
                return 0;
            }
        }
    }
    return 0;
}

/*
 * n trajectories: x0 [n*NX], p [n*NP] raw parameters, n_steps RK4 steps of dt from t0,
 * divergence of trajectory k when |x_i| > bound[k*NX + i] (or not finite). width: 0 the widest this CPU runs,
 * 1 scalar, 4 or 8 a vector engine (refused with -1 if the CPU lacks it). settle: run the
 * second pass that finds the settling row. Writes xf [n*NX] (final state, or the state that
 * left the bounds) and met [n*NM]. Returns the width used (> 0), -3 if stopped by
 * hssv_batch_stop, or another value < 0 on error.
 * n_knots > 0: every trajectory flies a profile (docs/envelope.md §1), the raw parameters of
 * trajectory k interpolated in knot_p[(k*n_knots + i)*NP ..] at the shared times knot_t[i]
 * (p then only gives the servo limits for the metrics); n_knots = 0: knot_t, knot_p unused.
 * memory: the cavity's memory (docs/envelope.md §5), at constant parameters or along the
 * profile (the delay following the distance travelled; one body length a table, and every
 * delay above dt: Python checks both). located: the switch-located steps (docs/envelope.md
 * §4), constant parameters and no memory; in the vector engines the full steps are vector
 * steps and a lane's split pieces scalar ones (batch_block.c).
 */
static int batch_impl(long n, const double *x0, const double *p, int n_knots,
                      const double *knot_t, const double *knot_p, int memory, int located,
                      double t0, double dt, long n_steps, const double *bound, int settle,
                      int n_threads, int width, const hssv_smp_in_t *smp, double *xf,
                      double *met) {
    int have = hssv_batch_simd_width();
    if (width == 0) width = have;
    if (width != 1 && width != 4 && width != 8) return -1;
    if (width > have) return -1;
    if (n_threads < 1) n_threads = 1;
    if (n_threads > 64) n_threads = 64;
    if (n_knots < 0 || (located && (memory || n_knots > 0))) return -1;
    if (smp && (memory || located || n_knots > 0)) return -1;
    job_t J = {.n = n, .next = 0, .block = width, .x0 = x0, .p = p, .bound = bound,
               .prof = {.n_knots = n_knots, .kt = knot_t, .kp = knot_p, .memory = memory,
                        .located = located},
               .t0 = t0,
               .dt = dt, .n_steps = n_steps, .settle = settle, .width = width, .status = 0,
               .smp = smp, .xf = xf, .met = met};
    pthread_mutex_init(&J.lock, 0);
    if (n_threads == 1) {
        worker(&J);
    } else {
        pthread_t th[64];
        int started = 0;
        for (int i = 0; i < n_threads; ++i) {
            if (pthread_create(&th[i], 0, worker, &J) != 0) break;
            ++started;
        }
        if (started == 0) worker(&J);
        for (int i = 0; i < started; ++i) pthread_join(th[i], 0);
    }
    pthread_mutex_destroy(&J.lock);
    if (J.status == 3 || __atomic_load_n(&hssv_batch_stop, __ATOMIC_RELAXED)) return -3;
    return J.status ? -2 : width;
}


HSSV_EXPORT int hssv_batch(long n, const double *x0, const double *p, int n_knots,
                           const double *knot_t, const double *knot_p, int memory,
                           int located, double t0, double dt,
                           long n_steps, const double *bound, int settle, int n_threads,
                           int width, double *xf, double *met) {
    return batch_impl(n, x0, p, n_knots, knot_t, knot_p, memory, located, t0, dt, n_steps,
                      bound, settle, n_threads, width, 0, xf, met);
}

/*
 * hssv_batch with a sampled controller a trajectory (docs/sensors.md §4): constant parameters,
 * no profile, memory or located steps. sc [n*HSSV_SC_LEN] the sampler configurations,
 * pc [n*HSSV_NPC] the laws' parameters, run [n] the trajectories' run indices (the noise
 * key (seed, run[i]): a trajectory's noise does not depend on the batch it is in). Same
 * outputs and statuses as hssv_batch; bitwise the single run hssv_run_sampled's rows.
 */
HSSV_EXPORT int hssv_batch_sampled(long n, const double *x0, const double *p, double t0,
                                   double dt, long n_steps, const double *bound, int settle,
                                   int n_threads, int width, const double *sc,
                                   const double *pc, uint64_t seed, const uint64_t *run,
                                   double *xf, double *met) {
    const hssv_smp_in_t smp = {.sc = sc, .pc = pc, .run = run, .seed = seed};
    return batch_impl(n, x0, p, 0, 0, 0, 0, 0, t0, dt, n_steps, bound, settle, n_threads,
                      width, &smp, xf, met);
}
