/*
 * Lane-wise vector helpers for the translated step (generated/hssv_step_simd.h).
 * HSSV_W doubles a vector (8 with AVX-512, 4 with AVX2); every helper does, lane by lane,
 * exactly what the scalar generated code does, so lane i is bitwise the scalar result.
 */
#ifndef HSSV_BATCH_SIMD_H
#define HSSV_BATCH_SIMD_H
#ifndef HSSV_W
#error "define HSSV_W (lanes per vector)"
#endif

typedef double vd __attribute__((vector_size(8 * HSSV_W)));
typedef long long vl __attribute__((vector_size(8 * HSSV_W)));

/* cache of one libm call site: the last argument vector (bitwise) and its value */
typedef struct { vd arg; vd val; } hssv_vcache;

static inline vd vb(double c) {
    vd r;
    for (int i = 0; i < HSSV_W; ++i) r[i] = c;
    return r;
}
static inline vl vlb(long long c) {
    vl r;
    for (int i = 0; i < HSSV_W; ++i) r[i] = c;
    return r;
}
/* lane mask (-1 / 0) -> 1.0 / 0.0, as a scalar comparison stored in a double */
static inline vd vmask(vl m) { return (vd)(m & (vl)vb(1.0)); }
/* m ? a : b with a lane mask */
static inline vd vselm(vl m, vd a, vd b) { return (vd)((m & (vl)a) | (~m & (vl)b)); }
/* c ? a : b with c a double (true when != 0, as in C) */
static inline vd vsel(vd c, vd a, vd b) { return vselm(c != vb(0.0), a, b); }
static inline vd vabs(vd a) { return (vd)((vl)a & vlb(0x7fffffffffffffffLL)); }
static inline vd vmax(vd a, vd b) { return vselm(a > b, a, b); }
static inline vd vmin(vd a, vd b) { return vselm(a < b, a, b); }
static inline vd vsign(vd a) {
    return vselm(a < vb(0.0), vb(-1.0), vselm(a > vb(0.0), vb(1.0), a));
}
static inline vd vsqrt(vd a) {
    vd r = a;   /* (every lane is set below; initialised for gcc's maybe-uninitialized) */
    for (int i = 0; i < HSSV_W; ++i) r[i] = __builtin_sqrt(a[i]);
    return r;
}
/* libm's pow, lane by lane */
static inline vd hssv_vpow(vd a, vd b) {
    vd r;
    for (int i = 0; i < HSSV_W; ++i) r[i] = __builtin_pow(a[i], b[i]);
    return r;
}
static inline int vall(vl m) {
    long long acc = -1;
    for (int i = 0; i < HSSV_W; ++i) acc &= m[i];
    return acc != 0;
}
static inline int vany(vl m) {
    long long acc = 0;
    for (int i = 0; i < HSSV_W; ++i) acc |= m[i];
    return acc != 0;
}
static inline void hssv_vcache_init(hssv_vcache *c, int n) {
    for (int i = 0; i < n; ++i) {
        c[i].arg = (vd)vlb(-1LL); /* a NaN pattern no computed argument has */
        c[i].val = c[i].arg;
    }
}
/*
 * fn applied lane-wise, bitwise as the scalar code: reuse the previous value when the
 * argument vector is bitwise unchanged (sin(omega dt/2), or sin(omega t) with omega = 0),
 * one call when all lanes hold the same argument, else one call a lane.
 */
static inline vd hssv_vcall(double (*fn)(double), vd a, hssv_vcache *c) {
    if (vall((vl)a == (vl)c->arg)) return c->val;
    vd r;
    if (vall((vl)a == (vl)vb(a[0]))) {
        r = vb(fn(a[0]));
    } else {
        for (int i = 0; i < HSSV_W; ++i) r[i] = fn(a[i]);
    }
    c->arg = a;
    c->val = r;
    return r;
}
#endif
