/* Closed loops through the C API of tests/c_api/src/decl.rs; tests/c_api.rs runs the same
 * loops in Rust and compares every printed line. Doubles are printed as their bit patterns. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "mpc_capi_check.h"

static unsigned long long bits(double v) {
    uint64_t b;
    memcpy(&b, &v, sizeof b);
    return (unsigned long long)b;
}

static int mpc_loop(void) {
    size_t size = di_size(), align = di_align();
    /* aligned_alloc wants a multiple of the alignment. */
    void *mem = aligned_alloc(align, (size + align - 1) / align * align);
    if (!mem) return 1;
    printf("di init_small %d\n", di_init(mem, size - 1));
    printf("di init_null %d\n", di_init(NULL, size));
    printf("di init_misaligned %d\n", di_init((char *)mem + 1, size));
    printf("di init %d\n", di_init(mem, size));
    double x[DI_NX] = {5.0, 0.0}, u[DI_NU] = {0.0};
    for (int k = 0; k < 60; k++) {
        if (k == 30) {
            /* Derate the input at run time: a bad call changes nothing, a good one applies. */
            const double lo_bad[DI_NU] = {0.5}, hi_bad[DI_NU] = {0.4};
            const double lo[DI_NU] = {-0.3}, hi[DI_NU] = {0.25};
            printf("di set_bad %d\n", di_set_input_bounds(mem, lo_bad, hi_bad));
            printf("di set_null %d\n", di_set_input_bounds(mem, NULL, hi));
            printf("di set %d\n", di_set_input_bounds(mem, lo, hi));
        }
        int status = di_step(mem, x, u);
        printf("di %d %d %016llx %016llx %016llx\n", k, status, bits(u[0]), bits(x[0]), bits(x[1]));
        double x0 = 1.0 * x[0] + 0.1 * x[1] + 0.005 * u[0];
        double x1 = 0.0 * x[0] + 1.0 * x[1] + 0.1 * u[0];
        x[0] = x0;
        x[1] = x1;
    }
    double bad[DI_NX] = {NAN, 0.0};
    printf("di nan %d\n", di_step(mem, bad, u));
    printf("di null %d\n", di_step(mem, NULL, u));
    printf("di reset %d\n", di_reset(mem));
    free(mem);
    return 0;
}

static void law_loop(void) {
    const double params[PENDULUM_NPARAM] = {2.0, 0.5, 9.81}; /* m, l, g: field order */
    double x[PENDULUM_NX] = {0.3, 0.0}, u[PENDULUM_NU] = {0.0};
    double y_ref[PENDULUM_NY * PENDULUM_NR] = {0.1, 0.0, 0.0};
    const double dt = 0.01;
    for (int k = 0; k < 200; k++) {
        int status = pendulum_control(params, x, y_ref, u);
        printf("pendulum %d %d %016llx %016llx %016llx\n", k, status, bits(u[0]), bits(x[0]),
               bits(x[1]));
        double x0 = x[0] + dt * x[1];
        double x1 = x[1] + dt * (-(params[2] / params[1]) * sin(x[0]) +
                                 u[0] / (params[0] * params[1] * params[1]));
        x[0] = x0;
        x[1] = x1;
    }
    double v[PENDULUM_NY] = {0.5};
    int status = pendulum_linearizing_control(params, x, v, u);
    printf("pendulum lin %d %016llx\n", status, bits(u[0]));
    const double zero_mass[PENDULUM_NPARAM] = {INFINITY, 0.5, 9.81};
    printf("pendulum inf_param %d\n", pendulum_control(zero_mass, x, y_ref, u));
    printf("pendulum null %d\n", pendulum_control(params, x, y_ref, NULL));
}

/* Output feedback: only y = x[0] is measured, an input disturbance of 0.3 acts on the plant. */
static int kf_loop(void) {
    size_t size = kf_size(), align = kf_align();
    void *mem = aligned_alloc(align, (size + align - 1) / align * align);
    if (!mem) return 1;
    printf("kf init %d\n", kf_init(mem, size));
    double x[KF_NX] = {0.0, 0.0}, y[KF_NY] = {0.0}, u[KF_NU] = {0.0};
    for (int k = 0; k < 150; k++) {
        y[0] = x[0];
        int status = kf_step_output(mem, y, u);
        printf("kf %d %d %016llx %016llx %016llx\n", k, status, bits(u[0]), bits(x[0]), bits(x[1]));
        double ud = u[0] + 0.3;
        double x0 = x[0] + 0.1 * x[1] + 0.005 * ud;
        double x1 = x[1] + 0.1 * ud;
        x[0] = x0;
        x[1] = x1;
    }
    double bad[KF_NY] = {NAN};
    printf("kf nan %d\n", kf_step_output(mem, bad, u));
    printf("kf null %d\n", kf_step_output(mem, NULL, u));
    free(mem);
    return 0;
}

int main(void) {
    if (mpc_loop() != 0) return 1;
    if (kf_loop() != 0) return 1;
    law_loop();
    return 0;
}
