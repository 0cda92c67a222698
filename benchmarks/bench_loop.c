/* The supervised loop (src/libmb/) driven from plain C, with no Python: the example of deploying
 * it on a real-time target (docs/c-interface.md), and the benchmark of its cost per period.
 *
 *   cc -O3 -fno-math-errno -std=c99 -Igenerated -Isrc/libmb benchmarks/bench_loop.c \
 *      src/libmb/mb_runtime.c generated/mb_kernels.c src/libmb/mb_kernels_v3.c -lm
 *   ./a.out INPUT PERIODS [TRACE]
 *
 * INPUT holds whitespace-separated numbers: the controller's p (MB_N_PARAMS), the plant's p
 * (MB_N_PARAMS: it may differ, e.g. another payload), the plant's state (MB_STATE_SIZE), the
 * governed command's start (9), then PERIODS command rows x_c, xd_c, xdd_c (9 each);
 * benchmarks/bench_controller.py and tests/test_libmb.py write it. TRACE, if given, receives per
 * period the plant state before it, the voltages and the status, as raw doubles. Prints ns per
 * supervised period (mb_loop_step), per controller step alone, and per whole period with the
 * plant's integrator step. Its input comes from Python (it is checked bit for bit against
 * mb.simulate); examples/c/supervised_loop.c is the same loop with no input file and no Python.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "mb_runtime.h"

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

static mb_loop loop; /* large (the kernels' scratch): static, not on the stack */
static mb_plant plant;

int main(int argc, char **argv) {
    if (argc < 3) {
        fprintf(stderr, "usage: %s INPUT PERIODS [TRACE]\n", argv[0]);
        return 2;
    }
    FILE *f = fopen(argv[1], "r");
    if (f == NULL) {
        perror(argv[1]);
        return 2;
    }
    long periods = atol(argv[2]);
    static double p[MB_N_PARAMS];
    double start[9];
    double *commands = malloc(sizeof(double) * 9 * (size_t)periods);
    if (periods < 1 || commands == NULL || read_numbers(f, p, MB_N_PARAMS) || read_numbers(f, plant.p, MB_N_PARAMS) ||
        read_numbers(f, plant.state, MB_STATE_SIZE) || read_numbers(f, start, 9) ||
        read_numbers(f, commands, 9 * periods)) {
        fprintf(stderr, "%s: expected two parameter vectors, a state, a start and %ld command rows\n", argv[1], periods);
        return 2;
    }
    fclose(f);
    FILE *trace = argc > 3 ? fopen(argv[3], "wb") : NULL;
    plant.substeps = 1;

    /* start from the sensors: forward kinematics inside mb_loop_init, never the plant's true state */
    double l[3], ld[3], v[3];
    mb_plant_sensors(&plant, l, ld);
    const int error = mb_loop_init(&loop, p, MB_CONTROLLER_OPERATIONAL, 1, MB_STATUS_FAULTS, l, ld, start, 0);
    if (error != MB_OK) {
        char why[512] = "the readings have no pose, or the start is not finite";
        if (error == MB_ERROR_PARAMS) mb_params_describe(&loop.params_check, why, sizeof why);
        fprintf(stderr, "mb_loop_init refused to start (%d): %s\n", error, why);
        return 1;
    }
    const double period = 1.0 / p[MB_P_CONTROL_RATE_HZ];

    /* the loop a target runs: read the sensors, one supervised period, apply the voltages */
    double in_loop = 0.0, begin = now();
    for (long k = 0; k < periods; ++k) {
        mb_plant_sensors(&plant, l, ld); /* on a target: the encoders and tachometers */
        if (trace != NULL) fwrite(plant.state, sizeof(double), MB_STATE_SIZE, trace);
        double t0 = now();
        int status = mb_loop_step(&loop, l, ld, commands + 9 * k, v);
        in_loop += now() - t0;
        if (trace != NULL) {
            double record[4] = {v[0], v[1], v[2], (double)status};
            fwrite(record, sizeof(double), 4, trace);
        }
        mb_plant_advance(&plant, v, period, NULL); /* on a target: the drives, held until the next period */
    }
    double whole = (now() - begin) / (double)periods;
    if (trace != NULL) fclose(trace);

    /* the controller kernel alone, on the last period's readings and command */
    const long repeats = 1000000;
    double next[MB_CONTROLLER_STATE_SIZE], info[MB_INFO_SIZE], sink = 0.0, command[9];
    mb_loop_command(&loop, command);
    const double use_filter = 1.0;
    const double *arg[MB_MAX_SZ_ARG + 1] = {l, ld, command, &use_filter, loop.cstate, loop.p};
    double *res[MB_MAX_SZ_RES + 1] = {v, next, info};
    begin = now();
    for (long k = 0; k < repeats; ++k) {
        mb_kernels()[MB_KERNEL_controller_step](arg, res, loop.iw, loop.w, 0); /* the build libmb uses */
        sink += v[0];
    }
    double controller = (now() - begin) / (double)repeats;
    printf("controller_step_ns %.1f\nloop_step_ns %.1f\nperiod_ns %.1f\nstatus %d\nsink %.3g\n", 1e9 * controller,
           1e9 * in_loop / (double)periods, 1e9 * whole, loop.status, sink);
    free(commands);
    return 0;
}
