/* Per-trajectory metrics accumulated in C (docs/model.md §9); mirrored by
 * hssv_casadi/batch.py METRIC_FIELDS. Counts are numbers of rows (times are count * dt). */
#ifndef HSSV_BATCH_COMMON_H
#define HSSV_BATCH_COMMON_H
enum {
    HSSV_M_PEAK_DELTA_C = 0,  /* max |delta_c| over the rows [rad] */
    HSSV_M_PEAK_DELTA_F,      /* max |delta_f| [rad] */
    HSSV_M_PEAK_RATE_C,       /* max |delta_c'| [rad/s] */
    HSSV_M_PEAK_RATE_F,       /* max |delta_f'| [rad/s] */
    HSSV_M_N_ANGLE_C,         /* rows but the last with |delta_c_cmd| > delta_max */
    HSSV_M_N_ANGLE_F,
    HSSV_M_N_RATE_C,          /* rows but the last with |delta_c_rate_demand| > rate_max */
    HSSV_M_N_RATE_F,
    HSSV_M_PEAK_FP,           /* max |Fp| [N] */
    HSSV_M_N_PLANING,         /* rows but the last with immersion > 0 */
    HSSV_M_PEAK_W,            /* max |w| [m/s] */
    HSSV_M_Z_FINAL,           /* z of the last row [m] */
    HSSV_M_N_ROWS,            /* rows simulated: n_steps + 1, or fail_step if it diverged */
    HSSV_M_FAIL_STEP,         /* -1, or the step whose state left the bounds */
    HSSV_M_LAST_OUT,          /* last row with |z - z_final| > band; -1 none; -2 not computed */
    HSSV_NM
};
#define HSSV_EXPORT __attribute__((visibility("default")))
#include <stdint.h>

/* The sampled controller of a block's trajectories (docs/sensors.md), or none (a null
 * pointer): per trajectory its sampler configuration sc [HSSV_SC_LEN], the law's parameters
 * pc [HSSV_NPC] and its run index (the noise key's second word); the seed is shared. The
 * pointers are at the block's first trajectory. */
typedef struct {
    const double *sc, *pc;
    const uint64_t *run;
    uint64_t seed;
} hssv_smp_in_t;

/* A profile (docs/envelope.md §1): n_knots > 0 rows of raw parameters a trajectory at the
 * shared times kt[n_knots]; trajectory i's table is kp + i * n_knots * NP. n_knots = 0: none. */
typedef struct {
    int n_knots;
    const double *kt, *kp;
    int memory;   /* 1: the cavity's memory (docs/envelope.md §5), with or without a profile */
    int located;  /* 1: the switch-located steps (docs/envelope.md §4): constant
                   * parameters, no memory */
} hssv_profile_t;
/* Set (to 1) by the Python side to stop a batch call early (Ctrl-C): the loops poll it every
 * HSSV_STOP_POLL steps and return; the results of a stopped call are discarded. */
extern int hssv_batch_stop;
#define HSSV_STOP_POLL 4096
static inline int hssv_stop_requested(long k) {
    return (k % HSSV_STOP_POLL) == 0 && __atomic_load_n(&hssv_batch_stop, __ATOMIC_RELAXED);
}

/* One block of <= w trajectories: x0 [n*NX], pd [n*NPD] (from hssv_derive), p [n*NP],
 * bound [n*NX] (each trajectory its own), prof (the block's tables, or n_knots = 0).
 * Returns 0, 2 if a step failed, 3 if stopped. */
typedef int (*hssv_block_fn)(int n_lanes, const double *x0, const double *pd, const double *p,
                              hssv_profile_t prof, double t0, double dt, long n_steps,
                              const double *bound, int settle, const hssv_smp_in_t *smp,
                              double *xf, double *met);
int hssv_block_w8(int n_lanes, const double *x0, const double *pd, const double *p,
                   hssv_profile_t prof, double t0, double dt, long n_steps,
                   const double *bound, int settle, const hssv_smp_in_t *smp, double *xf,
                   double *met);
int hssv_block_w4(int n_lanes, const double *x0, const double *pd, const double *p,
                   hssv_profile_t prof, double t0, double dt, long n_steps,
                   const double *bound, int settle, const hssv_smp_in_t *smp, double *xf,
                   double *met);
#endif
