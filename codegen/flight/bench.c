/* Per-step timing of an exported controller in C (benchmarks/bench_flight.py): the closed loop
 * of harness.c, each step timed with clock_gettime(CLOCK_MONOTONIC); the plant between steps
 * is not timed. The first step after init is the cold start, reported apart; then REPEATS
 * runs of H_STEPS periods (reset between runs) give the warm samples. Prints one JSON line. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "harness_config.h"

static h_workspace ws;
static const double *parg[HSSV_PLANT_SZ_ARG];
static double *pres[HSSV_PLANT_SZ_RES];
static int piw[HSSV_PLANT_SZ_IW > 0 ? HSSV_PLANT_SZ_IW : 1];
static double pw[HSSV_PLANT_SZ_W > 0 ? HSSV_PLANT_SZ_W : 1];

static double now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double) ts.tv_sec * 1e9 + (double) ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *) a, y = *(const double *) b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    long repeats = argc > 1 ? atol(argv[1]) : 1, n = 0, k, j;
    double x[6], xn[6], y[H_NY], r[2], u[2], cold, t0, sink = 0.0;
    double *samples;
    int i, s;
    if (repeats < 1) return 2;
    samples = malloc(sizeof(double) * (size_t) (repeats * H_STEPS));
    if (!samples) return 2;
    t0 = now_ns();
    s = h_init(&ws, NULL);
    if (s == H_OK) s = h_reset(&ws, h_xhat0);
    for (i = 0; i < 6; ++i) x[i] = h_x0[i];
    h_measure(x, y);
    r[0] = r[1] = 0.0;
    if (s == H_OK) s = h_step(&ws, y, r, u);
    cold = now_ns() - t0;
    if (s < 0) return 3;
    for (j = 0; j < repeats; ++j) {
        h_reset(&ws, h_xhat0);
        for (i = 0; i < 6; ++i) x[i] = h_x0[i];
        for (k = 0; k < H_STEPS; ++k) {
            double t = (double) k * H_PERIOD, a;
            h_measure(x, y);
            r[0] = t >= H_REF_TIME - 1e-12 * H_PERIOD ? H_REF_STEP : 0.0;
            r[1] = 0.0;
            a = now_ns();
            s = h_step(&ws, y, r, u);
            samples[n++] = now_ns() - a;
            if (s < 0) return 3;
            sink += u[0];
            parg[0] = x; parg[1] = u; parg[2] = h_p; pres[0] = xn;
            if (hssv_plant_eval(parg, pres, piw, pw, 0) != 0) return 4;
            for (i = 0; i < 6; ++i) x[i] = xn[i];
        }
    }
    qsort(samples, (size_t) n, sizeof(double), cmp);
    printf("{\"n\": %ld, \"cold_init_and_first_step_ns\": %.1f, \"p50_ns\": %.1f, "
           "\"p99_ns\": %.1f, \"max_ns\": %.1f, \"sink\": %.3g}\n", n, cold,
           samples[n / 2], samples[(long) (0.99 * (double) (n - 1))], samples[n - 1], sink);
    free(samples);
    return 0;
}
