/*
 * A block of HSSV_W trajectories advanced in lock-step, one trajectory a vector lane, with
 * the step translated from the generated C (generated/hssv_step_simd.h). Compiled once per
 * width (-DHSSV_W=8 -mavx512f, -DHSSV_W=4 -mavx2); batch_driver.c picks one at run time.
 *
 * Returns 0, 2 if a step failed, 3 if stopped (hssv_batch_stop).
 * Metrics are accumulated exactly as hssv_batch_scalar (batch_driver.c) and
 * hssv_casadi/metrics.py do on the recorded trajectory; memory is independent of the horizon.
 * Compiled without -ffinite-math-only so the divergence test sees NaN and Inf.
 */
#include <immintrin.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hssv_gen.h"
#include "hssv_config.h"
#include "hssv_batch_config.h"
#include "scalar_loop.h"
#include "batch_common.h"
#include "batch_simd.h"
#include "hssv_step_simd.h"

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define BLOCKFN CAT(hssv_block_w, HSSV_W)

static inline vl out_of_bound(const vd *x, const vd *b) {
    vl m = vlb(0);
    /* NaN compares false: counts as out of bound */
    for (int j = 0; j < HSSV_NX; ++j) m |= ~(vabs(x[j]) <= b[j]);
    return m;
}

/* running max of |v| over alive lanes */
static inline vd peak(vd pk, vd v, vl alive) {
    vd a = vabs(v);
    return vselm(alive & (a > pk), a, pk);
}

typedef void (*vstep_fn)(const vd *X, vd T, vd DT, const vd *PD, vd *XN, vd *SIG,
                         hssv_vcache *cache);
typedef void (*vprof_fn)(const vd *X, vd T, vd DT, const vd *PD, const vd *PDH, const vd *PD1,
                         vd *XN, vd *SIG, hssv_vcache *cache);
typedef void (*vmem_fn)(const vd *X, vd T, vd DT, const vd *PD, vd ZD0, vd ZDH, vd ZD1,
                        vd *XN, vd *SIG, hssv_vcache *cache);
typedef void (*vprofmem_fn)(const vd *X, vd T, vd DT, const vd *PD, const vd *PDH,
                            const vd *PD1, vd ZD0, vd ZDH, vd ZD1, vd *XN, vd *SIG,
                            hssv_vcache *cache);

/* The servo mode (hssv_mode_of) every lane has, or 0 (the general step): each step is also
 * specialised for the mode (the same results, fewer instructions). */
static int vmode_for(int n_lanes, const double *p, long stride) {
    int m = hssv_mode_of(p);
    for (int i = 1; i < n_lanes; ++i)
        if (hssv_mode_of(p + i * stride) != m) return 0;
    return m;
}

static const vstep_fn vstep_by_mode[4] = {hssv_step_v, hssv_step_v_limited, hssv_step_v_ideal,
                                          hssv_step_v_no_lag};
static const vprof_fn vprof_by_mode[4] = {hssv_step_v_prof, hssv_step_v_prof_limited,
                                          hssv_step_v_prof_ideal, hssv_step_v_prof_no_lag};
static const vmem_fn vmem_by_mode[4] = {hssv_step_v_mem, hssv_step_v_mem_limited,
                                        hssv_step_v_mem_ideal, hssv_step_v_mem_no_lag};
typedef void (*vheld_fn)(const vd *X, vd T, vd DT, const vd *PD, const vd *U, vd *XN, vd *SIG,
                         hssv_vcache *cache);
static const vheld_fn vheld_by_mode[4] = {hssv_step_v_held, hssv_step_v_held_limited,
                                          hssv_step_v_held_ideal, hssv_step_v_held_no_lag};
static const vprofmem_fn vprofmem_by_mode[4] = {
    hssv_step_v_prof_mem, hssv_step_v_prof_mem_limited, hssv_step_v_prof_mem_ideal,
    hssv_step_v_prof_mem_no_lag};

/* ---- a block's trajectories, whatever they fly: scalar_loop.h's hssv_traj_t, lane-wise ----
 * prof: every lane's coefficients along its own table (the knot times are shared): the
 * entries that move in some lane's table interpolated as hssv_coef_p does, all lanes at once
 * (the segment and the fraction are the same for every lane), and derived with the vector
 * translation of the split derivation (hssv_derive_at_*_v; its fixed part once a block, lane
 * by lane with the scalar pre-step) or of hssv_derive, bitwise the scalar engine's.
 * mem: one history a lane (padding lanes repeat lane 0), its delayed depths with the scalar
 * engine's calls. The located steps are below (vloc_t). */
#define VLOOK 32
/* one delayed time's data (vlook_fill_one) */
typedef struct {
    vd W0, W1, W2, W3, PREV;
    vl pre;
    long j[HSSV_W];
    int same;   /* stage 0 only: its delayed times are bitwise the previous step's stage 2's */
} vlook_t;

/* A segment's lane vectors (knot i's distance and speed, the slope), cached by segment. */
typedef struct {
    int i;
    vd CUM, V, SLOPE, CUM1;   /* CUM1: the next knot's distance (delayed segments) */
} vseg_t;

typedef struct {
    hssv_profile_t tab;
    int n_lanes, prof, mem;
    int mode;                      /* the steps' servo mode (0: general) */
    /* the profile */
    int seg, seg_ab, split, nvar, var[HSSV_NP];
    int ncopy, nchg;               /* the moving copied entries (hssv_split_copies) */
    int copy_pd[HSSV_NPD], copy_p[HSSV_NPD];
    int chg[HSSV_NPD];             /* the pd entries that change along the table */
    vd PV[HSSV_NP], AUX[HSSV_SPLIT_MAX_NAUX];
    vd A[HSSV_NP], D[HSSV_NP];
    vl EQ[HSSV_NP];                /* segment seg_ab's ends and differences, entries var[] */
    /* the cavity's memory */
    hist_t H[HSSV_W];
    hssv_path_t path[HSSV_W];
    double V[HSSV_W], tau[HSSV_W], L[HSSV_W];
    vd TAU, Z0, ZDT0;              /* the lanes' delays (constant speed), z and z' before t0 */
    vd LV;                         /* along a profile: the lanes' body lengths */
    vseg_t GT, GD;                 /* the distance's and the delayed distance's segments */
    vd VV;                         /* constant speed: the lanes' V */
    long look_k;                   /* the first step of look[] (-1: none) */
    vd look_tq2, zd2;              /* the last filled step's last delayed times; the last
                                    * step's last delayed depths */
    vlook_t (*look)[3];            /* [VLOOK][3]: the delayed times' data of the next steps
                                    * (allocated with the histories) */
} vtraj_t;

static inline const double *vtraj_kp(const vtraj_t *P, int i) {
    const int l = i < P->n_lanes ? i : 0;   /* padding lanes repeat lane 0 */
    return P->tab.kp + (long)l * P->tab.n_knots * HSSV_NP;
}

/* the profile's coefficients: which entries move (in any lane), the split, the fixed part */
static int vtraj_coef_init(vtraj_t *P) {
    const int nk = P->tab.n_knots;
    unsigned char moving[HSSV_NP] = {0};
    for (int i = 0; i < P->n_lanes; ++i) hssv_table_moving(nk, vtraj_kp(P, i), moving);
    P->seg = 0;
    P->seg_ab = -1;
    P->nvar = 0;
    for (int j = 0; j < HSSV_NP; ++j)
        if (moving[j]) P->var[P->nvar++] = j;
    P->split = hssv_split_for(moving);
    if (moving[HSSV_P_LIMITS_ON] || moving[HSSV_P_LAG_ON]) P->mode = 0;
    else P->mode = vmode_for(P->n_lanes, P->tab.kp, (long)nk * HSSV_NP);
    P->nchg = 0;
    if (P->split == HSSV_SPLIT_NONE) {
        for (int j = 0; j < HSSV_NPD; ++j) P->chg[P->nchg++] = j;
    } else {
        const hssv_split_t *S = &hssv_splits[P->split];
        P->ncopy = hssv_split_copies(P->split, moving, P->copy_pd, P->copy_p);
        for (int i = 0; i < S->ncomp; ++i) P->chg[P->nchg++] = S->comp[i];
        for (int i = 0; i < P->ncopy; ++i) P->chg[P->nchg++] = P->copy_pd[i];
    }
    for (int i = 0; i < HSSV_W; ++i) {
        const double *kp = vtraj_kp(P, i);
        double aux[HSSV_SPLIT_MAX_NAUX];
        for (int j = 0; j < HSSV_NP; ++j) P->PV[j][i] = kp[j];
        if (P->split == HSSV_SPLIT_NONE) continue;
        static const hssv_gen_fn pre[HSSV_N_SPLITS] = HSSV_SPLIT_PRE_FNS;
        if (hssv_call(pre[P->split], kp, 0, aux)) return 1;
        for (int j = 0; j < hssv_splits[P->split].naux; ++j) P->AUX[j][i] = aux[j];
    }
    return 0;
}

/* PD at time t: bitwise, lane by lane, hssv_coef_at of the lane's table (into a PD that
 * holds a full derivation of the tables; full: derive in full) */
static inline void vtraj_coef_at(vtraj_t *P, double t, vd *PD, int full) {
    const int nk = P->tab.n_knots;
    int row;
    double f = 0.0;
    hssv_profile_where(nk, P->tab.kt, t, &P->seg, &row, &f);
    if (row >= 0) {
        for (int v = 0; v < P->nvar; ++v)
            for (int i = 0; i < HSSV_W; ++i)
                P->PV[P->var[v]][i] = vtraj_kp(P, i)[(long)row * HSSV_NP + P->var[v]];
    } else {
        if (P->seg_ab != P->seg) {   /* the segment's ends, once a segment */
            for (int v = 0; v < P->nvar; ++v) {
                const int j = P->var[v];
                vd a, b;
                for (int i = 0; i < HSSV_W; ++i) {
                    const double *r = vtraj_kp(P, i) + (long)P->seg * HSSV_NP;
                    a[i] = r[j];
                    b[i] = r[HSSV_NP + j];
                }
                P->A[v] = a;
                P->D[v] = b - a;
                P->EQ[v] = a == b;
            }
            P->seg_ab = P->seg;
        }
        const vd F = vb(f);
        for (int v = 0; v < P->nvar; ++v)   /* a == b ? a : a + (b - a) f */
            P->PV[P->var[v]] = vselm(P->EQ[v], P->A[v], P->A[v] + P->D[v] * F);
    }
    if (full || P->split == HSSV_SPLIT_NONE) {
        hssv_derive_v(P->PV, PD);
        return;
    }
    static void (*const at[HSSV_N_SPLITS])(const vd *, const vd *, vd *) = HSSV_SPLIT_AT_V_FNS;
    at[P->split](P->PV, P->AUX, PD);
    for (int i = 0; i < P->ncopy; ++i) PD[P->copy_pd[i]] = P->PV[P->copy_p[i]];
}

/* before row 0 (again for a second pass): the coefficients at t0, in full, also as the
 * entries of PDH and PD1 that are fixed along the tables */
static inline void vtraj_begin(vtraj_t *P, double t0, vd *PD, vd *PDH, vd *PD1) {
    P->look_k = -VLOOK - 1;
    if (!P->prof) return;
    P->seg = 0;
    for (int i = 0; i < HSSV_W; ++i) if (P->mem) P->path[i].seg_t = P->path[i].seg_d = 0;
    vtraj_coef_at(P, t0, PD, 1);
    for (int j = 0; j < HSSV_NPD; ++j) PDH[j] = PD1[j] = PD[j];
}

/* The delayed depth of every lane at its delayed time: hssv_hist_at lane by lane, its
 * arithmetic on vectors (the same operations on the same values, so the same bits), the ring
 * entries gathered lane by lane (the lanes share t0 and dt). What depends on the delayed time
 * only (before t0 or not, the interval j, the Hermite weights, h00 and h10 h ...; the value
 * before t0) is computed VLOOK steps ahead (vlook_fill: the delayed times do not depend on
 * the state), so that a step only gathers and combines. */
static inline void vlook_fill_one(const vtraj_t *P, vd TQ, vlook_t *Q) {
    const vd T0 = vb(P->H[0].t0), DTV = vb(P->H[0].dt), HV = DTV;
    const vl pre = TQ <= T0;   /* before t0: steady flight on the initial state */
    const vd U = (TQ - T0) / DTV;
    vd J;
    for (int i = 0; i < HSSV_W; ++i) {
        Q->j[i] = pre[i] ? 0 : (long)floor(U[i]);
        J[i] = pre[i] ? 0.0 : (double)Q->j[i];
    }
    const vd S = U - J, S2 = S * S, S3 = S2 * S;
    const vd H00 = vb(2.0) * S3 - vb(3.0) * S2 + vb(1.0), H10 = S3 - vb(2.0) * S2 + S;
    const vd H01 = vb(-2.0) * S3 + vb(3.0) * S2, H11 = S3 - S2;
    Q->pre = pre;
    Q->W0 = H00;
    Q->W1 = H10 * HV;
    Q->W2 = H01;
    Q->W3 = H11 * HV;
    Q->PREV = P->Z0 + (TQ - T0) * P->ZDT0;
}

/* h00 z_a + h10 h z'_a + h01 z_b + h11 h z'_b, or the value before t0 */
static inline vd vlook_at(const vtraj_t *P, const vlook_t *Q) {
    vd ZA, ZDA, ZB, ZDB;
    for (int i = 0; i < HSSV_W; ++i) {
        const hist_t *H = &P->H[i];
        if (Q->pre[i]) { ZA[i] = ZDA[i] = ZB[i] = ZDB[i] = 0.0; continue; }
        const long a = hssv_hist_slot(H, Q->j[i]), b = a + 1 == H->cap ? 0 : a + 1;
        ZA[i] = H->z[a]; ZDA[i] = H->zd[a]; ZB[i] = H->z[b]; ZDB[i] = H->zd[b];
    }
    const vd HERM = Q->W0 * ZA + Q->W1 * ZDA + Q->W2 * ZB + Q->W3 * ZDB;
    return vselm(Q->pre, Q->PREV, HERM);
}

/* the correctly rounded square root of every lane (the instruction, so without libm's errno
 * path: the same value as sqrt) */
static inline vd vsqrt_ieee(vd a) {
#if HSSV_W == 8
    return (vd)_mm512_sqrt_pd((__m512d)a);
#else
    return (vd)_mm256_sqrt_pd((__m256d)a);
#endif
}

/* lane values of a path's per-knot arrays at knot (or segment) i */
static inline vd vpath_cum(const vtraj_t *P, int i) {
    vd r;
    for (int l = 0; l < HSSV_W; ++l) r[l] = P->path[l].cum[i];
    return r;
}
static inline vd vpath_slope(const vtraj_t *P, int i) {
    vd r;
    for (int l = 0; l < HSSV_W; ++l) r[l] = P->path[l].slope[i];
    return r;
}
static inline vd vpath_V(const vtraj_t *P, int i) {
    vd r;
    for (int l = 0; l < HSSV_W; ++l) r[l] = hssv_knot_V(P->path[l].kp, i);
    return r;
}

static inline void vseg_load(const vtraj_t *P, vseg_t *G, int i) {
    if (G->i == i) return;
    G->i = i;
    G->CUM = vpath_cum(P, i);
    G->V = vpath_V(P, i);
    if (i + 1 < P->tab.n_knots) {
        G->SLOPE = vpath_slope(P, i);
        G->CUM1 = vpath_cum(P, i + 1);
    }
}

/* The lanes' delayed times at t: hssv_path_delayed_time lane by lane, its arithmetic on
 * vectors (the same operations on the same values) when the lanes' delayed distances lie in
 * one segment, else lane by lane with the scalar code. The distance's segment is the same
 * for every lane (the knot times are shared). */
static inline __attribute__((always_inline)) vd vpath_delayed(vtraj_t *P, vseg_t *GT,
                                                               vseg_t *GD, double t) {
    const int nk = P->tab.n_knots;
    const double *kt = P->tab.kt;
    const int i = hssv_path_seg_t(&P->path[0], t);
    vd D;
    if (i < 0) {
        vseg_load(P, GT, 0);
        D = GT->V * vb(t - kt[0]);
    } else {
        vseg_load(P, GT, i);
        if (i == nk - 1) {
            D = GT->CUM + GT->V * vb(t - kt[i]);
        } else {
            const vd S = vb(t - kt[i]);
            D = GT->CUM + GT->V * S + vb(0.5) * GT->SLOPE * S * S;
        }
    }
    const vd DQ = D - P->LV;
    int j = GD->i;
    /* every lane in the cached interior segment j (hssv_path_seg_d's choice), else search */
    if (!(j >= 0 && j < nk - 1 &&
          vall((DQ > vb(0.0)) & (DQ >= GD->CUM) & (DQ < GD->CUM1)))) {
        int seg[HSSV_W], same = 1;
        for (int l = 0; l < HSSV_W; ++l) {
            seg[l] = hssv_path_seg_d(&P->path[l], DQ[l]);
            same &= seg[l] == seg[0];
        }
        if (!same) {
            vd TQ = DQ;   /* (every lane set below) */
            for (int l = 0; l < HSSV_W; ++l)
                TQ[l] = hssv_path_time_at(&P->path[l], DQ[l], seg[l]);
            return TQ;
        }
        j = seg[0];
        if (j < 0) return vb(kt[0]) + DQ / vpath_V(P, 0);
        if (j == nk - 1) return vb(kt[j]) + (DQ - vpath_cum(P, j)) / vpath_V(P, j);
        vseg_load(P, GD, j);
    }
    const vd A = GD->V, C = DQ - GD->CUM;
    return vb(kt[j]) + vb(2.0) * C / (A + vsqrt_ieee(A * A + vb(2.0) * GD->SLOPE * C));
}

/* the delayed-time data of steps k .. k + VLOOK - 1 (the three stage times of each: those of
 * hssv_traj_step: a body length behind along a profile, t - L/V at constant speed) */
static void vlook_fill(vtraj_t *P, long k0, double t0, double dt) {
    for (int s = 0; s < VLOOK; ++s) {
        const long k = k0 + s;
        const double t = t0 + (double)k * dt;
        vd TQ0, TQH, TQ1;
        if (P->prof) {   /* t_q a body length behind, along each lane's own table; the first
                          * is the previous step's last (both from t0 + k dt) */
            TQ0 = s > 0 ? P->look_tq2 : vpath_delayed(P, &P->GT, &P->GD, t);
            TQH = vpath_delayed(P, &P->GT, &P->GD, t + 0.5 * dt);
            TQ1 = vpath_delayed(P, &P->GT, &P->GD, t0 + (double)(k + 1) * dt);
        } else {
            TQ0 = vb(t) - P->TAU;
            TQH = vb(t + 0.5 * dt) - P->TAU;
            TQ1 = vb(t + dt) - P->TAU;
        }
        /* the step's first delayed times are often its predecessor's last (along a profile
         * always: both t0 + k dt): the same depths, since the ring entries they read are
         * not overwritten in between (the ring is longer than the delay by 4 steps) */
        vlook_t *Q = P->look[s];
        Q[0].same = s > 0 && vall((vl)TQ0 == (vl)P->look_tq2);
        if (!Q[0].same) vlook_fill_one(P, TQ0, &Q[0]);
        vlook_fill_one(P, TQH, &Q[1]);
        vlook_fill_one(P, TQ1, &Q[2]);
        P->look_tq2 = TQ1;
    }
    P->look_k = k0;
}

/* one step of the block: the constant-coefficient step, or along the profile with PD (the
 * coefficients at t_k) advanced to t_{k+1}; with the memory, the delayed depths lane by lane
 * with the scalar engine's calls (hssv_traj_step's) */
static inline void vstep(vstep_fn fn, vtraj_t *P, const vd *X, long k, double t0, double dt,
                         vd *PD, vd *PDH, vd *PD1, vd *XN, vd *SIG, hssv_vcache *cache) {
    const double t = t0 + (double)k * dt;
    const vd T = vb(t), DT = vb(dt);
    if (P->prof) {
        vtraj_coef_at(P, t + 0.5 * dt, PDH, 0);
        vtraj_coef_at(P, t0 + (double)(k + 1) * dt, PD1, 0);
    }
    if (!P->mem) {
        if (P->prof) vprof_by_mode[P->mode](X, T, DT, PD, PDH, PD1, XN, SIG, cache);
        else fn(X, T, DT, PD, XN, SIG, cache);
    } else {
        /* store step k's state of every lane (V_k its speed at t_k: along a profile pd0's),
         * then the delayed depths at the step's three stage times */
        const vd VK = P->prof ? PD[HSSV_PD_V] : P->VV;
        const vd ZK = X[0], ZDK = X[1] - VK * X[3];
        for (int i = 0; i < HSSV_W; ++i) hssv_hist_store(&P->H[i], k, ZK[i], ZDK[i]);
        if (!(k >= P->look_k && k < P->look_k + VLOOK)) vlook_fill(P, k, t0, dt);
        const vlook_t *Q = P->look[k - P->look_k];
        const vd ZD0 = Q[0].same ? P->zd2 : vlook_at(P, &Q[0]);
        const vd ZDH = vlook_at(P, &Q[1]), ZD1 = vlook_at(P, &Q[2]);
        P->zd2 = ZD1;
        if (P->prof)
            vprofmem_by_mode[P->mode](X, T, DT, PD, PDH, PD1, ZD0, ZDH, ZD1, XN, SIG, cache);
        else
            vmem_by_mode[P->mode](X, T, DT, PD, ZD0, ZDH, ZD1, XN, SIG, cache);
    }
    if (P->prof)   /* the entries that change: the others are equal in PD and PD1 */
        for (int c = 0; c < P->nchg; ++c) PD[P->chg[c]] = PD1[P->chg[c]];
}

/* ---- the sampled controller (docs/sensors.md §4), lane by lane ----------------------------
 * Each lane has its own sampler (scalar_loop.h's hssv_smp_t, padding lanes repeat lane 0):
 * at a lane's controller tick its state is taken out of the vectors and measured, corrupted
 * and controlled with the single run's calls (the same bits); the block's step is the vector
 * translation of the held step with the lanes' commands U. */
typedef struct {
    hssv_smp_t S[HSSV_W];
    hssv_work_t wk;
    const double *pd[HSSV_W];
    vd U[2];
} vsmp_t;

static int vsmp_init(vsmp_t *M, const hssv_smp_in_t *in, int n_lanes, const double *pd) {
    for (int i = 0; i < HSSV_W; ++i) {
        const int l = i < n_lanes ? i : 0;
        if (hssv_smp_init(&M->S[i], in->sc + (long)l * HSSV_SC_LEN, in->pc + (long)l * HSSV_NPC,
                          in->seed, in->run[l]))
            return 1;
        M->pd[i] = pd + (long)l * HSSV_NPD;
    }
    return 0;
}

static void vsmp_reset(vsmp_t *M) {
    for (int i = 0; i < HSSV_W; ++i) {
        hssv_smp_reset(&M->S[i]);
        M->U[0][i] = M->S[i].u[0];
        M->U[1][i] = M->S[i].u[1];
    }
}

static inline int vsmp_step(vsmp_t *M, vheld_fn fn, const vd *X, long k, double t0, double dt,
                            const vd *PD, vd *XN, vd *SIG, hssv_vcache *cache) {
    const double t = t0 + (double)k * dt;
    for (int i = 0; i < HSSV_W; ++i) {
        hssv_smp_t *S = &M->S[i];
        if (k % S->nsub) continue;
        double xl[HSSV_NX];
        for (int j = 0; j < HSSV_NX; ++j) xl[j] = X[j][i];
        if (hssv_smp_tick(S, M->wk.arg, M->wk.res, M->wk.iw, M->wk.w, xl, t, M->pd[i],
                          k / S->nsub))
            return 1;
        M->U[0][i] = S->u[0];
        M->U[1][i] = S->u[1];
    }
    fn(X, vb(t), vb(dt), PD, M->U, XN, SIG, cache);
    return 0;
}

static void vtraj_free(vtraj_t *P) {
    free(P->look);
    P->look = 0;
    for (int i = 0; i < HSSV_W; ++i) {
        hssv_hist_free(&P->H[i]);
        hssv_path_free(&P->path[i]);
    }
}

/* ---- the switch-located steps (docs/envelope.md §4), a block in lock-step ------------------
 * sim_driver.c's hssv_run_located, lane by lane: the one full step every located step takes
 * (from the candidate x_{k+1} at t_{k+1}: the next row's signals and the next candidate) is
 * the vector step; a lane that crosses a jump time or a corner takes its split pieces, the
 * secant iteration and its repeated full step with the scalar step of its servo mode, the
 * same calls with the same arguments as the single run (the vector step is bitwise the scalar
 * one). Lanes that cross nothing cost the plain vector step and their switch tests. */
#define VLOC_MAX_SW 5

typedef struct {
    const casadi_real *arg[HSSV_SZ_ARG];
    casadi_real *res[HSSV_SZ_RES];
    casadi_int iw[HSSV_SZ_IW];
    casadi_real w[HSSV_SZ_W];
} swork_t;

typedef struct {
    int n_lanes;
    const double *p, *pd;        /* lane-major raw and derived parameters of the block */
    hssv_step_fn fn[HSSV_W];     /* each lane's scalar step (its servo mode) */
    double te[HSSV_W][3];        /* each lane's jump times */
    int nte[HSSV_W];
    vd SIG[HSSV_NS];             /* the signals of the current row */
    vd XN[HSSV_NX];              /* the unsplit candidates for x_{k+1} */
    vd XNN[HSSV_NX], SIG1[HSSV_NS];
    swork_t wk;
} vloc_t;

static inline int sstep(vloc_t *L, int i, const double *x, double t, double h, double *xn,
                        double *sig) {
    swork_t *W = &L->wk;
    W->arg[0] = x; W->arg[1] = &t; W->arg[2] = &h; W->arg[3] = L->pd + (long)i * HSSV_NPD;
    W->res[0] = xn; W->res[1] = sig;
    return L->fn[i](W->arg, W->res, W->iw, W->w, 0);
}

static inline int vloc_switches(const vloc_t *L, int i, const double *x, const double *sig,
                                double *s) {
    return hssv_switches(x, sig, L->p + (long)i * HSSV_NP, L->pd + (long)i * HSSV_NPD, s);
}

static int vloc_split(vloc_t *L, int i, const double *x, double t, double tau, double tn,
                      double *xn) {
    double xm[HSSV_NX], sg[HSSV_NS];
    if (sstep(L, i, x, t, tau - t, xm, sg)) return 1;
    return sstep(L, i, xm, tau, tn - tau, xn, sg);
}

static void vloc_init(vloc_t *L, int n_lanes, const double *p, const double *pd) {
    L->n_lanes = n_lanes;
    L->p = p;
    L->pd = pd;
    for (int i = 0; i < n_lanes; ++i) {
        const double *q = p + (long)i * HSSV_NP;
        L->fn[i] = hssv_step_for(q);
        L->nte[i] = hssv_jump_times(q, L->te[i]);
    }
}

/* before row 0: the first full step from x0 (its signals are row 0's) */
static void vloc_begin(vloc_t *L, vstep_fn fn, const vd *X0, double t0, double dt,
                       const vd *PD, hssv_vcache *cache) {
    fn(X0, vb(t0), vb(dt), PD, L->XN, L->SIG, cache);
}

/* row k (states X): its signals into SIG and, for k < n_steps, x_{k+1} into XN; the scalar
 * work only for the lanes in `live` (the others' XN is not used). Returns 1 if a step failed. */
static int vloc_row(vloc_t *L, vstep_fn fn, const vd *X, long k, double t0, double dt,
                    long n_steps, const vd *PD, vl live, vd *XN, vd *SIG,
                    hssv_vcache *cache) {
    for (int j = 0; j < HSSV_NS; ++j) SIG[j] = L->SIG[j];
    if (k == n_steps) return 0;
    const double t = t0 + (double)k * dt, tn = t0 + (double)(k + 1) * dt;
    double tau[HSSV_W];
    /* a jump in the step: the lane's step split a hair before and after it (as
     * hssv_run_located) */
    for (int i = 0; i < L->n_lanes; ++i) {
        double tb = tn;
        tau[i] = tn;
        if (!live[i]) continue;
        for (int e = 0; e < L->nte[i]; ++e)
            hssv_jump_pieces(L->te[i][e], t, dt, tn, &tau[i], &tb);
        if (tau[i] < tn) {
            double x[HSSV_NX], xn[HSSV_NX], xb[HSSV_NX], sg[HSSV_NS];
            for (int j = 0; j < HSSV_NX; ++j) x[j] = X[j][i];
            if (tb < tn) {
                if (vloc_split(L, i, x, t, tau[i], tb, xb) || sstep(L, i, xb, tb, tn - tb, xn, sg))
                    return 1;
            } else if (vloc_split(L, i, x, t, tau[i], tn, xn)) {
                return 1;
            }
            for (int j = 0; j < HSSV_NX; ++j) L->XN[j][i] = xn[j];
        }
    }
    for (int i = L->n_lanes; i < HSSV_W; ++i)   /* padding lanes repeat lane 0 */
        for (int j = 0; j < HSSV_NX; ++j) L->XN[j][i] = L->XN[j][0];
    fn(L->XN, vb(tn), vb(dt), PD, L->XNN, L->SIG1, cache);
    for (int i = 0; i < L->n_lanes; ++i) {
        if (!live[i] || tau[i] != tn) continue;
        /* a corner crossed: locate it */
        double x[HSSV_NX], sig[HSSV_NS], xn[HSSV_NX], sig1[HSSV_NS];
        double s0[VLOC_MAX_SW], s1[VLOC_MAX_SW], sm[VLOC_MAX_SW];
        for (int j = 0; j < HSSV_NX; ++j) { x[j] = X[j][i]; xn[j] = L->XN[j][i]; }
        for (int j = 0; j < HSSV_NS; ++j) { sig[j] = L->SIG[j][i]; sig1[j] = L->SIG1[j][i]; }
        int n = vloc_switches(L, i, x, sig, s0), state_ev;
        vloc_switches(L, i, xn, sig1, s1);
        double best = hssv_first_crossing(s0, s1, n, t, dt, tn, &state_ev);
        if (state_ev >= 0 && best > t && best < tn) {
            double xm[HSSV_NX], xm2[HSSV_NX], sgm[HSSV_NS], xnn[HSSV_NX];
            if (sstep(L, i, x, t, best - t, xm, sgm)) return 1;
            if (sstep(L, i, xm, best, dt, xm2, sgm)) return 1;
            vloc_switches(L, i, xm, sgm, sm);
            best = hssv_secant_crossing(s0, sm, s1, state_ev, t, best, tn);
            if (vloc_split(L, i, x, t, best, tn, xn)) return 1;
            if (sstep(L, i, xn, tn, dt, xnn, sig1)) return 1;
            for (int j = 0; j < HSSV_NX; ++j) { L->XN[j][i] = xn[j]; L->XNN[j][i] = xnn[j]; }
            for (int j = 0; j < HSSV_NS; ++j) L->SIG1[j][i] = sig1[j];
        }
    }
    for (int i = L->n_lanes; i < HSSV_W; ++i) {
        for (int j = 0; j < HSSV_NX; ++j) {
            L->XN[j][i] = L->XN[j][0];
            L->XNN[j][i] = L->XNN[j][0];
        }
        for (int j = 0; j < HSSV_NS; ++j) L->SIG1[j][i] = L->SIG1[j][0];
    }
    for (int j = 0; j < HSSV_NX; ++j) { XN[j] = L->XN[j]; L->XN[j] = L->XNN[j]; }
    for (int j = 0; j < HSSV_NS; ++j) L->SIG[j] = L->SIG1[j];
    return 0;
}

int BLOCKFN(int n_lanes, const double *x0, const double *pd, const double *p,
             hssv_profile_t prof, double t0, double dt, long n_steps, const double *bound,
             int settle, const hssv_smp_in_t *smp, double *xf, double *met) {
    vd X0[HSSV_NX], X[HSSV_NX], XN[HSSV_NX], XF[HSSV_NX], SIG[HSSV_NS], PD[HSSV_NPD];
    vd PDH[HSSV_NPD], PD1[HSSV_NPD];
    vtraj_t P = {.tab = prof, .n_lanes = n_lanes, .prof = prof.n_knots > 0,
                 .mem = prof.memory};
    int hist_ok = 1;
    for (int i = 0; i < HSSV_W; ++i) { P.H[i].z = P.H[i].zd = 0; P.path[i].cum = 0; }
    P.GT.i = P.GD.i = -2;   /* no segment cached */
    P.look_k = -VLOOK - 1;
    if (P.prof && vtraj_coef_init(&P)) return 2;
    if (prof.memory) {   /* as hssv_traj_init, lane by lane */
        P.look = aligned_alloc(_Alignof(vlook_t), sizeof(vlook_t) * 3 * VLOOK);
        if (!P.look) hist_ok = 0;
        for (int i = 0; i < HSSV_W; ++i) {
            int l = i < n_lanes ? i : 0;
            double xl[HSSV_NX];
            for (int j = 0; j < HSSV_NX; ++j) xl[j] = x0[l * HSSV_NX + j];
            P.V[i] = p[l * HSSV_NP + HSSV_P_V];
            P.tau[i] = p[l * HSSV_NP + HSSV_P_L] / P.V[i];
            if (P.prof) {
                /* V at t0, the ring for the longest delay L / min V of the lane's table */
                const int nk = prof.n_knots;
                const double *kp = vtraj_kp(&P, i);
                double p0[HSSV_NP], vmin, vmax;
                int seg = 0;
                P.L[i] = hssv_table_speeds(nk, kp, &vmin, &vmax);
                hssv_profile_p(nk, prof.kt, kp, t0, &seg, p0);
                P.V[i] = p0[HSSV_P_V];
                P.tau[i] = P.L[i] / vmin;
                if (hssv_path_init(&P.path[i], nk, prof.kt, kp)) hist_ok = 0;
            }
            if (hssv_hist_init(&P.H[i], xl, t0, dt, P.V[i], P.tau[i])) hist_ok = 0;
            P.Z0[i] = P.H[i].z0;
            P.ZDT0[i] = P.H[i].zd0;
        }
        for (int i = 0; i < HSSV_W; ++i) { P.TAU[i] = P.tau[i]; P.LV[i] = P.L[i]; P.VV[i] = P.V[i]; }
    }
    if (!hist_ok) {  /* no memory for the history: every metric NaN, which Python refuses */
        vtraj_free(&P);
        for (int i = 0; i < n_lanes * HSSV_NM; ++i) met[i] = NAN;
        return 0;
    }
    vd B[HSSV_NX], dmax, rmax;
    hssv_vcache cache[HSSV_STEP_V_MAX_NCACHE];
    hssv_vcache_init(cache, HSSV_STEP_V_MAX_NCACHE);
    if (!P.prof) P.mode = vmode_for(n_lanes, p, HSSV_NP);
    const vstep_fn hssv_step_sel = vstep_by_mode[P.mode];
    /* the sampled controller (constant parameters; batch_driver.c refuses the other options) */
    vsmp_t *Ms = 0;
    vheld_fn held_sel = vheld_by_mode[P.mode];
    if (smp) {
        Ms = aligned_alloc(64, (sizeof(vsmp_t) + 63) / 64 * 64);
        if (!Ms || vsmp_init(Ms, smp, n_lanes, pd)) { free(Ms); vtraj_free(&P); return 2; }
        vsmp_reset(Ms);
    }
    for (int i = 0; i < HSSV_W; ++i) {
        int l = i < n_lanes ? i : 0;   /* padding lanes repeat lane 0 */
        for (int j = 0; j < HSSV_NX; ++j) X0[j][i] = x0[l * HSSV_NX + j];
        for (int j = 0; j < HSSV_NPD; ++j) PD[j][i] = pd[l * HSSV_NPD + j];
        for (int j = 0; j < HSSV_NX; ++j) B[j][i] = bound[l * HSSV_NX + j];
        dmax[i] = p[l * HSSV_NP + HSSV_P_DELTA_MAX];
        rmax[i] = p[l * HSSV_NP + HSSV_P_RATE_MAX];
    }
    vtraj_begin(&P, t0, PD, PDH, PD1);
    const int loc = prof.located;   /* constant parameters, no memory (batch_driver.c) */
    vloc_t Lc;
    if (loc) {
        vloc_init(&Lc, n_lanes, p, pd);
        vloc_begin(&Lc, hssv_step_sel, X0, t0, dt, PD, cache);
    }
    for (int j = 0; j < HSSV_NX; ++j) { X[j] = X0[j]; XF[j] = X0[j]; }
    const vd ONE = vb(1.0), ZERO = vb(0.0);
    vd pk_dc = ZERO, pk_df = ZERO, pk_rc = ZERO, pk_rf = ZERO, pk_fp = ZERO, pk_w = ZERO;
    vd n_ac = ZERO, n_af = ZERO, n_rc = ZERO, n_rf = ZERO, n_pl = ZERO;
    vd l_ac = ZERO, l_af = ZERO, l_rc = ZERO, l_rf = ZERO, l_pl = ZERO;
    vd zf = ZERO, n_rows = ZERO, fail = vb(-1.0), last_out = vb(-2.0);
    vl alive = ~out_of_bound(X0, B);
    fail = vselm(alive, fail, ZERO);

    for (long k = 0; k <= n_steps && vany(alive); ++k) {
        if (hssv_stop_requested(k)) {
            free(Ms);
            vtraj_free(&P);
            return 3;
        }
        if (loc) {
            if (vloc_row(&Lc, hssv_step_sel, X, k, t0, dt, n_steps, PD, alive, XN, SIG, cache))
                return 2;
        } else if (Ms) {
            if (vsmp_step(Ms, held_sel, X, k, t0, dt, PD, XN, SIG, cache)) {
                free(Ms);
                vtraj_free(&P);
                return 2;
            }
        } else {
            vstep(hssv_step_sel, &P, X, k, t0, dt, PD, PDH, PD1, XN, SIG, cache);
        }
        /* row k: state X, signals SIG */
        pk_dc = peak(pk_dc, SIG[HSSV_S_DELTA_C], alive);
        pk_df = peak(pk_df, SIG[HSSV_S_DELTA_F], alive);
        pk_rc = peak(pk_rc, SIG[HSSV_S_DELTA_C_RATE], alive);
        pk_rf = peak(pk_rf, SIG[HSSV_S_DELTA_F_RATE], alive);
        pk_fp = peak(pk_fp, SIG[HSSV_S_PLANING_FORCE], alive);
        pk_w = peak(pk_w, X[HSSV_X_W], alive);
        vd i_ac = vmask(vabs(SIG[HSSV_S_DELTA_C_CMD]) > dmax);
        vd i_af = vmask(vabs(SIG[HSSV_S_DELTA_F_CMD]) > dmax);
        vd i_rc = vmask(vabs(SIG[HSSV_S_DELTA_C_RATE_DEMAND]) > rmax);
        vd i_rf = vmask(vabs(SIG[HSSV_S_DELTA_F_RATE_DEMAND]) > rmax);
        vd i_pl = vmask(SIG[HSSV_S_IMMERSION] > ZERO);
        n_ac += vselm(alive, i_ac, ZERO); l_ac = vselm(alive, i_ac, l_ac);
        n_af += vselm(alive, i_af, ZERO); l_af = vselm(alive, i_af, l_af);
        n_rc += vselm(alive, i_rc, ZERO); l_rc = vselm(alive, i_rc, l_rc);
        n_rf += vselm(alive, i_rf, ZERO); l_rf = vselm(alive, i_rf, l_rf);
        n_pl += vselm(alive, i_pl, ZERO); l_pl = vselm(alive, i_pl, l_pl);
        n_rows += vselm(alive, ONE, ZERO);
        zf = vselm(alive, X[HSSV_X_Z], zf);
        if (k == n_steps) {
            for (int j = 0; j < HSSV_NX; ++j) XF[j] = vselm(alive, X[j], XF[j]);
            break;
        }
        vl ob = alive & out_of_bound(XN, B);
        fail = vselm(ob, vb((double)(k + 1)), fail);
        for (int j = 0; j < HSSV_NX; ++j) XF[j] = vselm(ob, XN[j], XF[j]);
        alive &= ~ob;
        for (int j = 0; j < HSSV_NX; ++j) X[j] = vselm(alive, XN[j], X[j]);
    }

    if (settle) {
        /* second pass, bitwise the same trajectory: last row outside the band around z_final */
        vd band = vmax(vb(HSSV_SETTLING_FRACTION) * vabs(X0[HSSV_X_Z] - zf),
                       vb(HSSV_SETTLING_FLOOR_M));
        /* max(a, b) of Python keeps a when a == b: the same value either way */
        vl want = n_rows > ONE;
        last_out = vselm(want, vb(-1.0), last_out);
        double max_rows = 0.0;
        for (int i = 0; i < HSSV_W; ++i) if (want[i] && n_rows[i] > max_rows) max_rows = n_rows[i];
        for (int j = 0; j < HSSV_NX; ++j) X[j] = X0[j];
        vtraj_begin(&P, t0, PD, PDH, PD1);
        if (loc) vloc_begin(&Lc, hssv_step_sel, X0, t0, dt, PD, cache);
        if (Ms) vsmp_reset(Ms);
        for (long k = 0; (double)k < max_rows; ++k) {
            if (hssv_stop_requested(k)) {
                free(Ms);
                vtraj_free(&P);
                return 3;
            }
            vd kk = vb((double)k);
            vl out = want & (kk < n_rows) & (vabs(X[HSSV_X_Z] - zf) > band);
            last_out = vselm(out, kk, last_out);
            if ((double)(k + 1) >= max_rows) break;
            if (loc) {   /* the scalar work only for lanes with a row k + 1 */
                vl live = want & (vb((double)(k + 1)) < n_rows);
                if (vloc_row(&Lc, hssv_step_sel, X, k, t0, dt, n_steps, PD, live, XN, SIG,
                             cache))
                    return 2;
            } else if (Ms) {
                if (vsmp_step(Ms, held_sel, X, k, t0, dt, PD, XN, SIG, cache)) {
                    free(Ms);
                    vtraj_free(&P);
                    return 2;
                }
            } else {
                vstep(hssv_step_sel, &P, X, k, t0, dt, PD, PDH, PD1, XN, SIG, cache);
            }
            for (int j = 0; j < HSSV_NX; ++j) X[j] = XN[j];
        }
    }

    free(Ms);
    vtraj_free(&P);
    for (int i = 0; i < n_lanes; ++i) {
        double *m = met + (long)i * HSSV_NM;
        for (int j = 0; j < HSSV_NX; ++j) xf[(long)i * HSSV_NX + j] = XF[j][i];
        m[HSSV_M_PEAK_DELTA_C] = pk_dc[i];
        m[HSSV_M_PEAK_DELTA_F] = pk_df[i];
        m[HSSV_M_PEAK_RATE_C] = pk_rc[i];
        m[HSSV_M_PEAK_RATE_F] = pk_rf[i];
        m[HSSV_M_N_ANGLE_C] = n_ac[i] - l_ac[i];
        m[HSSV_M_N_ANGLE_F] = n_af[i] - l_af[i];
        m[HSSV_M_N_RATE_C] = n_rc[i] - l_rc[i];
        m[HSSV_M_N_RATE_F] = n_rf[i] - l_rf[i];
        m[HSSV_M_PEAK_FP] = pk_fp[i];
        m[HSSV_M_N_PLANING] = n_pl[i] - l_pl[i];
        m[HSSV_M_PEAK_W] = pk_w[i];
        m[HSSV_M_Z_FINAL] = zf[i];
        m[HSSV_M_N_ROWS] = n_rows[i];
        m[HSSV_M_FAIL_STEP] = fail[i];
        m[HSSV_M_LAST_OUT] = last_out[i];
    }
    return 0;
}
