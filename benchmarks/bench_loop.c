/* The generated controller and plant called from a plain C loop, with no Python.
 *
 * The floor the Python path is measured against, and the example of deploying the
 * generated controller on a real-time target (docs/c-interface.md): the kernels need only
 * generated/mb_kernels.c, the parameter vector p and two small work buffers.
 *
 *   cc -O3 -fno-math-errno -std=c99 -Igenerated benchmarks/bench_loop.c generated/mb_kernels.c -lm
 *   ./a.out INPUT [PERIODS]
 *
 * INPUT holds whitespace-separated numbers: p (MB_N_PARAMS), the plant state (9), the
 * controller state (MB_CONTROLLER_STATE_SIZE), then the command rows x_c, xd_c, xdd_c (9 each) of the run.
 * benchmarks/bench_controller.py writes it. Prints ns per controller step and per period.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mb_kernels.h"
#include "mb_layout.h"

/* Argument and result slots per call: CasADi kernels use the slots past their own inputs and
 * outputs as scratch, up to what *_work reports as sz_arg and sz_res (checked below). */
#define SLOTS 16

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int read_numbers(FILE *f, double *v, long n) {
    for (long k = 0; k < n; ++k)
        if (fscanf(f, "%lf", &v[k]) != 1) return -1;
    return 0;
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s INPUT [PERIODS]\n", argv[0]);
        return 2;
    }
    FILE *f = fopen(argv[1], "r");
    if (f == NULL) {
        perror(argv[1]);
        return 2;
    }
    long periods = argc > 2 ? atol(argv[2]) : 100000;
    static double p[MB_N_PARAMS], state[MB_STATE_SIZE], cstate[MB_CONTROLLER_STATE_SIZE];
    double *commands = malloc(sizeof(double) * 9 * (size_t)periods);
    if (commands == NULL || read_numbers(f, p, MB_N_PARAMS) || read_numbers(f, state, MB_STATE_SIZE) ||
        read_numbers(f, cstate, MB_CONTROLLER_STATE_SIZE) || read_numbers(f, commands, 9 * periods)) {
        fprintf(stderr, "%s: expected p, state, controller state and %ld command rows\n", argv[1], periods);
        return 2;
    }
    fclose(f);

    /* work buffers, sized once: no allocation in the loop */
    casadi_int sz_arg, sz_res, sz_iw, sz_w, n_iw = 0, n_w = 0;
    int (*work[])(casadi_int *, casadi_int *, casadi_int *, casadi_int *) = {
        mb_leg_sensors_work, mb_controller_step_work, mb_plant_step_work};
    for (int k = 0; k < 3; ++k) {
        work[k](&sz_arg, &sz_res, &sz_iw, &sz_w);
        if (sz_arg > SLOTS || sz_res > SLOTS) {
            fprintf(stderr, "a kernel needs more than %d argument slots\n", SLOTS);
            return 2;
        }
        if (sz_iw > n_iw) n_iw = sz_iw;
        if (sz_w > n_w) n_w = sz_w;
    }
    casadi_int *iw = calloc((size_t)n_iw + 1, sizeof *iw);
    double *w = calloc((size_t)n_w + 1, sizeof *w);

    const double use_filter = 1.0;
    double l[3], ld[3], v[3], next[MB_CONTROLLER_STATE_SIZE], info[MB_INFO_SIZE], stepped[MB_STATE_SIZE], force[3];
    double period = 0.0;
    for (int k = 0, offset = 0; k < MB_N_PARAM_ENTRIES; offset += mb_param_layout[k].rows * mb_param_layout[k].cols, ++k)
        if (strcmp(mb_param_layout[k].key, "control.rate_hz") == 0) period = 1.0 / p[offset];

    /* the closed loop: sensors, controller, one RK4 step of the plant per period */
    double max_error = 0.0, start = now();
    for (long k = 0; k < periods; ++k) {
        const double *sa[SLOTS] = {state, p};
        double *sr[SLOTS] = {l, ld};
        mb_leg_sensors(sa, sr, iw, w, 0);
        const double *ca[SLOTS] = {l, ld, commands + 9 * k, &use_filter, cstate, p};
        double *cr[SLOTS] = {v, next, info};
        mb_controller_step(ca, cr, iw, w, 0);
        memcpy(cstate, next, sizeof next);
        const double *pa[SLOTS] = {state, v, &period, p};
        double *pr[SLOTS] = {stepped, force};
        mb_plant_step(pa, pr, iw, w, 0);
        memcpy(state, stepped, sizeof stepped);
        double e = commands[9 * k + 1] - state[1];
        if (k > periods / 10 && (e > max_error || -e > max_error)) max_error = e > 0 ? e : -e;
    }
    double loop = (now() - start) / (double)periods;

    /* the controller step alone, on the last period's sensors and command */
    const long repeats = 1000000;
    double sink = 0.0;
    start = now();
    for (long k = 0; k < repeats; ++k) {
        const double *ca[SLOTS] = {l, ld, commands + 9 * (periods - 1), &use_filter, cstate, p};
        double *cr[SLOTS] = {v, next, info};
        mb_controller_step(ca, cr, iw, w, 0);
        sink += v[0];
    }
    double controller = (now() - start) / (double)repeats;
    printf("controller_step_ns %.1f\nperiod_ns %.1f\nroll_error_late %.3e\nsink %.3g\n", 1e9 * controller,
           1e9 * loop, max_error, sink);
    free(commands);
    free(iw);
    free(w);
    return 0;
}
