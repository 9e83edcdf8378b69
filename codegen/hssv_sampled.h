/*
 * The sampled loop's pieces every engine shares (docs/sensors.md §3-§5), so that the single
 * run, the scalar batch and the SIMD batch (lane by lane) compute the same bits:
 *   - Philox4x64-10 exactly as numpy's np.random.Philox (hssv_casadi/model/noise.py is its
 *     Python twin), keyed by (noise seed, run index), counter (sample, channel, stream, 0);
 *   - the fixed transform of a block to four normals (Box-Muller on 53-bit uniforms, libm's
 *     log, cos, sin, IEEE sqrt);
 *   - the sensor suite's errors at a channel's sample (white noise, bias random walk,
 *     Gauss-Markov bias instability, quantisation), its delay ring and zero-order hold;
 *   - the controller tick: the noise-free measurement (generated hssv_meas), the errors, the
 *     controller-only function (generated hssv_ctrl_linear), the command held to the next tick.
 * Include it only in files compiled without -ffinite-math-only / -ffast-math.
 *
 * The configuration sc (HSSV_SC_LEN doubles, written by hssv_casadi/runtime/sampled.py):
 *   sc[0] ny, sc[1] the controller period in RK4 steps, sc[2] the IMU's arm [m], sc[3] nxh
 *   (the controller state's entries recorded), sc[4 .. 4 + NXH_MAX) its initial state,
 *   then per measurement i < ny, HSSV_SC_CH doubles: channel id (index in sensors.CHANNELS),
 *   decimation, delay, white sigma, random-walk step, Gauss-Markov a, Gauss-Markov b,
 *   initial bias sigma, quantum, noisy (0: the channel adds no noise nor bias).
 */
#ifndef HSSV_SAMPLED_H
#define HSSV_SAMPLED_H

#include <math.h>
#include <stdint.h>
#include <string.h>

#include "hssv_gen.h"
#include "hssv_config.h"

/* ---- Philox4x64-10 (Salmon et al. 2011; numpy's philox.h) ---- */
static inline void hssv_mulhilo64(uint64_t a, uint64_t b, uint64_t *hi, uint64_t *lo) {
    const unsigned __int128 p = (unsigned __int128)a * b;
    *hi = (uint64_t)(p >> 64);
    *lo = (uint64_t)p;
}

static inline void hssv_philox4x64(const uint64_t ctr_in[4], const uint64_t key_in[2],
                                   uint64_t out[4]) {
    uint64_t c0 = ctr_in[0], c1 = ctr_in[1], c2 = ctr_in[2], c3 = ctr_in[3];
    uint64_t k0 = key_in[0], k1 = key_in[1];
    for (int r = 0; r < 10; ++r) {
        if (r) { k0 += 0x9E3779B97F4A7C15ULL; k1 += 0xBB67AE8584CAA73BULL; }
        uint64_t hi0, lo0, hi1, lo1;
        hssv_mulhilo64(0xD2E7470EE14C6C93ULL, c0, &hi0, &lo0);
        hssv_mulhilo64(0xCA5A826395121157ULL, c2, &hi1, &lo1);
        const uint64_t n0 = hi1 ^ c1 ^ k0, n2 = hi0 ^ c3 ^ k1;
        c0 = n0; c1 = lo1; c2 = n2; c3 = lo0;
    }
    out[0] = c0; out[1] = c1; out[2] = c2; out[3] = c3;
}

/* the normals of counter (sample, channel, stream, 0): pairs 1 or 2 of Box-Muller */
static inline void hssv_normals(const uint64_t key[2], uint64_t sample, uint64_t channel,
                                uint64_t stream, int pairs, double n[4]) {
    const uint64_t ctr[4] = {sample, channel, stream, 0};
    uint64_t w[4];
    hssv_philox4x64(ctr, key, w);
    const double inv53 = 1.0 / 9007199254740992.0, two_pi = 2.0 * 3.141592653589793;
    for (int p = 0; p < pairs; ++p) {
        const double ua = (double)(w[2 * p] >> 11) * inv53;
        const double ub = (double)(w[2 * p + 1] >> 11) * inv53;
        const double r = sqrt(-2.0 * log(1.0 - ua)), a = two_pi * ub;
        n[2 * p] = r * cos(a);
        n[2 * p + 1] = r * sin(a);
    }
}

/* ---- the sensor suite and the controller tick ---- */
#define HSSV_SC_HEAD (4 + HSSV_NXH_MAX)
#define HSSV_SC_CH 10
#define HSSV_SC_LEN (HSSV_SC_HEAD + HSSV_NY_MAX * HSSV_SC_CH)
#define HSSV_SMP_RING (HSSV_MAX_DELAY + 1)

typedef struct {
    const double *sc, *pc;
    uint64_t key[2];
    int ny, nxh;
    long nsub;
    double arm;
    double brw[HSSV_NY_MAX], bgm[HSSV_NY_MAX];
    double ring[HSSV_NY_MAX][HSSV_SMP_RING];
    double y[HSSV_NY_MAX];           /* held measurement (padded with zeros) */
    double u[2], xhat[HSSV_NXH_MAX], xnext[HSSV_NXH_MAX];
    double yall[HSSV_NCH], r[2];
} hssv_smp_t;

/* 0 if sc is a configuration the loop can fly (sizes, channel ids, decimation, delay) */
static inline int hssv_smp_init(hssv_smp_t *S, const double *sc, const double *pc,
                                uint64_t seed, uint64_t run) {
    S->sc = sc; S->pc = pc; S->key[0] = seed; S->key[1] = run;
    if (!(sc[0] >= 1.0 && sc[0] <= HSSV_NY_MAX && sc[1] >= 1.0 && sc[3] >= 0.0
          && sc[3] <= HSSV_NXH_MAX))
        return 1;
    S->ny = (int)sc[0];
    S->nxh = (int)sc[3];
    S->nsub = (long)sc[1];
    S->arm = sc[2];
    for (int i = 0; i < S->ny; ++i) {
        const double *c = sc + HSSV_SC_HEAD + i * HSSV_SC_CH;
        if (!(c[0] >= 0.0 && c[0] < HSSV_NCH && c[1] >= 1.0 && c[2] >= 0.0
              && c[2] <= HSSV_MAX_DELAY))
            return 1;
    }
    return 0;
}

/* before the first tick (again for a second pass): the initial biases, the controller's
 * initial state, the command before the first tick u0 */
static inline void hssv_smp_reset(hssv_smp_t *S) {
    memset(S->y, 0, sizeof S->y);
    memset(S->ring, 0, sizeof S->ring);
    for (int i = 0; i < S->ny; ++i) {
        const double *c = S->sc + HSSV_SC_HEAD + i * HSSV_SC_CH;
        S->brw[i] = 0.0;
        S->bgm[i] = 0.0;
        if (c[9] != 0.0 && c[7] != 0.0) {
            double n[4];
            hssv_normals(S->key, 0, (uint64_t)c[0], 1, 1, n);
            S->bgm[i] = c[7] * n[0];
        }
    }
    for (int j = 0; j < HSSV_NXH_MAX; ++j) S->xhat[j] = S->sc[4 + j];
    S->u[0] = S->pc[HSSV_PC_U0];
    S->u[1] = S->pc[HSSV_PC_U0 + 1];
}

/* measurement i at controller tick kc from the noise-free values yall */
static inline void hssv_smp_channel(hssv_smp_t *S, int i, long kc) {
    const double *c = S->sc + HSSV_SC_HEAD + i * HSSV_SC_CH;
    const int id = (int)c[0];
    const long dec = (long)c[1];
    if (kc % dec) return;                       /* no sample: the value is held */
    const long m = kc / dec;
    double v = S->yall[id];
    if (c[9] != 0.0) {   /* n0 white, n1 Gauss-Markov, n2 random walk: the second pair only
                          * for a random walk */
        double n[4];
        hssv_normals(S->key, (uint64_t)m, (uint64_t)id, 0, c[4] != 0.0 ? 2 : 1, n);
        v = v + S->brw[i] + S->bgm[i] + c[3] * n[0];
        if (c[4] != 0.0) S->brw[i] = S->brw[i] + c[4] * n[2];
        if (c[6] != 0.0) S->bgm[i] = c[5] * S->bgm[i] + c[6] * n[1];
    }
    if (c[8] > 0.0) v = c[8] * rint(v / c[8]);
    S->ring[i][m % HSSV_SMP_RING] = v;
    const long back = m - (long)c[2];
    S->y[i] = S->ring[i][(back < 0 ? 0 : back) % HSSV_SMP_RING];
}

/* the controller tick kc at (x, t): measure (with the command held so far), the errors, the
 * controller; S->u is then the command held to the next tick. 0 on success. */
static inline int hssv_smp_tick(hssv_smp_t *S, const casadi_real **arg, casadi_real **res,
                                casadi_int *iw, casadi_real *w, const double *x, double t,
                                const double *pd, long kc) {
    arg[0] = x; arg[1] = &t; arg[2] = S->u; arg[3] = pd; arg[4] = &S->arm;
    res[0] = S->yall; res[1] = S->r;
    if (hssv_meas(arg, res, iw, w, 0)) return 1;
    for (int i = 0; i < S->ny; ++i) hssv_smp_channel(S, i, kc);
    arg[0] = S->y; arg[1] = S->r; arg[2] = S->xhat; arg[3] = S->pc;
    res[0] = S->u; res[1] = S->xnext;
    if (hssv_ctrl_linear(arg, res, iw, w, 0)) return 1;
    memcpy(S->xhat, S->xnext, sizeof S->xhat);
    return 0;
}

/* the row record (ny + nxh doubles): held measurement, controller state (the command is the
 * signals' delta_*_cmd) */
static inline void hssv_smp_aux(const hssv_smp_t *S, double *out) {
    memcpy(out, S->y, sizeof(double) * (size_t)S->ny);
    memcpy(out + S->ny, S->xhat, sizeof(double) * (size_t)S->nxh);
}

/* the held step for the servo mode (hssv_mode_of) */
typedef int (*hssv_held_fn)(const casadi_real **arg, casadi_real **res, casadi_int *iw,
                            casadi_real *w, int mem);
static inline hssv_held_fn hssv_held_for(int mode) {
    static const hssv_held_fn by_mode[4] = {hssv_step_held, hssv_step_held_limited,
                                            hssv_step_held_ideal, hssv_step_held_no_lag};
    return by_mode[mode];
}
#endif
