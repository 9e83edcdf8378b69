/* The API's promises, checked in C (tests/integration/test_flight.py; docs/flight-code.md §1):
 * a workspace not initialised is refused; a non-finite parameter is refused by init and by
 * set_params, which then leaves the previous parameters in force; a non-finite measurement is
 * refused with the last good command in u and the state not advanced; reset makes the steps
 * repeat exactly; status names. Two workspaces step in lockstep as the reference. Prints the
 * first failed check and exits 1, or prints "ok". */
#include <stdio.h>
#include <string.h>
#include "harness_config.h"

static h_workspace ws, ref, never;

#define CHECK(cond, what) do { if (!(cond)) { printf("FAILED: %s\n", what); return 1; } } while (0)

static void measure(const double *x, double *y) {
    int i;
    h_measure(x, y);
    for (i = 0; i < H_NY; ++i) y[i] += 1e-3 * (double) (i + 1);
}

int main(void) {
    volatile double zero = 0.0;
    double nan = zero / zero, y[H_NY] = {0.0}, r[2] = {0.05, 0.0}, u[2], u_ref[2], u_first[2];
    h_params bad;
    int k;
    CHECK(H_WORKSPACE_BYTES == sizeof(h_workspace), "WORKSPACE_BYTES is sizeof");
    CHECK(h_step(&never, y, r, u) == H_ERR_ARG, "a workspace never initialised is refused");
    CHECK(h_init(0, 0) == H_ERR_ARG, "init(NULL) is refused");
    h_default_params(&bad);
    ((double *) &bad)[0] = nan;           /* the first entry of the first block */
    CHECK(h_init(&ws, &bad) == H_ERR_PARAM, "init refuses a NaN parameter");
    CHECK(h_step(&ws, y, r, u) == H_ERR_ARG, "a refused init leaves the workspace unusable");
    CHECK(h_init(&ws, 0) == H_OK && h_init(&ref, 0) == H_OK, "init with the defaults");
    CHECK(h_reset(&ws, h_xhat0) == H_OK && h_reset(&ref, h_xhat0) == H_OK, "reset");
    measure(h_x0, y);
    CHECK(h_step(&ws, y, r, u_first) >= 0, "a first step");
    CHECK(h_step(&ref, y, r, u_ref) >= 0, "a first step (reference)");
    CHECK(h_set_params(&ws, &bad) == H_ERR_PARAM, "set_params refuses a NaN parameter");
    CHECK(h_step(&ws, y, r, u) >= 0 && h_step(&ref, y, r, u_ref) >= 0, "steps");
    CHECK(memcmp(u, u_ref, sizeof u) == 0, "a refused set_params keeps the parameters");
    y[0] = nan;
    CHECK(h_step(&ws, y, r, u) == H_ERR_INPUT, "a NaN measurement is refused");
    CHECK(memcmp(u, u_ref, sizeof u) == 0, "after an error u is the last good command");
    measure(h_x0, y);
    for (k = 0; k < 5; ++k) {
        CHECK(h_step(&ws, y, r, u) >= 0 && h_step(&ref, y, r, u_ref) >= 0, "steps");
        CHECK(memcmp(u, u_ref, sizeof u) == 0, "a refused measurement does not advance xhat");
    }
    CHECK(h_reset(&ws, 0) == H_OK && h_reset(&ws, h_xhat0) == H_OK, "reset again");
    CHECK(h_step(&ws, y, r, u) >= 0 && memcmp(u, u_first, sizeof u) == 0,
          "after reset the steps repeat exactly");
    CHECK(h_step(0, y, r, u) == H_ERR_ARG && h_step(&ws, 0, r, u) == H_ERR_ARG,
          "NULL arguments are refused");
    CHECK(strcmp(h_status_name(H_ERR_INPUT), "ERR_INPUT") == 0
          && strcmp(h_status_name(H_OK), "OK") == 0, "status names");
    printf("ok\n");
    return 0;
}
