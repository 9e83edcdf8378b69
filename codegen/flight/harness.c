/* The C harness with no Python (docs/flight-code.md §3): flies an exported controller against
 * the generated plant. Each period k: y = the measured entries of x_f, r = the depth step of
 * the scenario, u = step(y, r) (held over the period), x_f <- hssv_plant_eval(x_f, u, p): RK4
 * at the plant step of the project's loops with the servos' limits. Writes t, x_f, u and the
 * status of every sample as CSV (%.17g: every double reads back exactly).
 *
 * harness_config.h (written by hssv_casadi.flight.harness) names the design (its prefix as
 * the h_* aliases), the scenario and the plant's parameters; this file is the same for all. */
#include <stdio.h>
#include "harness_config.h"

static h_workspace ws;
static const double *parg[HSSV_PLANT_SZ_ARG];
static double *pres[HSSV_PLANT_SZ_RES];
static int piw[HSSV_PLANT_SZ_IW > 0 ? HSSV_PLANT_SZ_IW : 1];
static double pw[HSSV_PLANT_SZ_W > 0 ? HSSV_PLANT_SZ_W : 1];

int main(int argc, char **argv) {
    double x[6], xn[6], y[H_NY], r[2], u[2];
    long k;
    int i, s;
    FILE *out;
    if (argc != 2) {
        fprintf(stderr, "usage: %s OUT.csv\n", argv[0]);
        return 2;
    }
    out = fopen(argv[1], "w");
    if (!out) {
        fprintf(stderr, "cannot write %s\n", argv[1]);
        return 2;
    }
    s = h_init(&ws, NULL);
    if (s == H_OK) s = h_reset(&ws, h_xhat0);
    if (s != H_OK) {
        fprintf(stderr, "init/reset: %s\n", h_status_name(s));
        fclose(out);
        return 3;
    }
    for (i = 0; i < 6; ++i) x[i] = h_x0[i];
    fprintf(out, "t,z,w,q,theta,delta_c,delta_f,u_c,u_f,status\n");
    for (k = 0; k < H_STEPS; ++k) {
        double t = (double) k * H_PERIOD;
        if (h_measure(x, y) != 0) {
            fclose(out);
            return 4;
        }
        r[0] = t >= H_REF_TIME - 1e-12 * H_PERIOD ? H_REF_STEP : 0.0;
        r[1] = 0.0;
        s = h_step(&ws, y, r, u);
        fprintf(out, "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%d\n", t, x[0], x[1],
                x[2], x[3], x[4], x[5], u[0], u[1], s);
        if (s < 0) break;
        parg[0] = x;
        parg[1] = u;
        parg[2] = h_p;
        pres[0] = xn;
        if (hssv_plant_eval(parg, pres, piw, pw, 0) != 0) {
            fclose(out);
            return 4;
        }
        for (i = 0; i < 6; ++i) x[i] = xn[i];
    }
    fclose(out);
    return s < 0 ? 5 : 0;
}
