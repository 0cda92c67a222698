/* libmb on its own: the supervised loop against the simulated plant, in C, with no input files and
 * no Python at build or run time (docs/c-interface.md).
 *
 *   make libmb PREFIX=$HOME/.local                      # once, from the repository: libmb.a, headers, .pc
 *   export PKG_CONFIG_PATH=$HOME/.local/lib/pkgconfig
 *   cc -O2 -std=c99 supervised_loop.c $(pkg-config --cflags --libs motionbase) -o supervised_loop
 *   ./supervised_loop
 *
 * (or `make` in this folder; `make PREFIX=DIR` without pkg-config). The platform is mb_params.h,
 * the realistic preset written by `motionbase export c-params --preset realistic --out mb_params.h`;
 * another platform is another such header, never other code.
 *
 * What it does, period by period at control.rate_hz, as a target would (the plant standing in for
 * the drives, the encoders and the tachometers):
 *   1. the plant at rest at neutral, its payload 10 % heavier than the controller's model, holding
 *      itself with the currents mb_motor_inverse_dynamics gives;
 *   2. the loop started from the plant's sensors (never its true state), at rest where they put it;
 *   3. RUN_S seconds of a built-in command: heave, roll and pitch sines faded in from rest;
 *   4. a park requested (mb_loop_park): brake to rest, go to safety.park_pose, verify rest there
 *      on trusted readings;
 *   5. prints what happened and the time per period; exits 0 if the park was verified, 3 if not
 *      (as `motionbase simulate --park` does), 1 if the loop refused to start.
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mb_runtime.h"

#include "mb_params.h"

#define RUN_S 6.0            /* the built-in command's length */
#define FADE_S 1.0           /* its fade-in from rest */
#define PARK_TIMEOUT_S 20.0  /* a park not verified by then is a failure */
#define MAX_PERIODS 400000   /* timings kept (40 s at 10 kHz) */

static mb_loop loop; /* ~3 kB each (the kernels' scratch): static, not on the stack */
static mb_plant plant;
static float step_ns[MAX_PERIODS];

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* The built-in command at time t: per axis A sin(w t + phase), faded in by the quintic smoothstep
 * s(t / FADE_S), which starts and ends with zero rate and acceleration; x, xd, xdd exact. Well
 * inside the realistic drives (legs below 0.5 m/s, 560 V at most of their 750 V) and [safety]. */
static void command_at(double t, double c[9]) {
    static const double A[3] = {0.08, 0.12, 0.10}; /* m, rad, rad */
    static const double w[3] = {2.0, 1.5, 1.2};    /* rad/s */
    static const double phase[3] = {0.0, 0.5, 1.0};
    double u = t < FADE_S ? t / FADE_S : 1.0;
    double s = u * u * u * (10 - 15 * u + 6 * u * u);
    double sd = t < FADE_S ? 30 * u * u * (1 - u) * (1 - u) / FADE_S : 0.0;
    double sdd = t < FADE_S ? 60 * u * (1 - u) * (1 - 2 * u) / (FADE_S * FADE_S) : 0.0;
    for (int j = 0; j < 3; ++j) {
        double f = A[j] * sin(w[j] * t + phase[j]), fd = A[j] * w[j] * cos(w[j] * t + phase[j]);
        double fdd = -w[j] * w[j] * f;
        c[j] = s * f;
        c[3 + j] = sd * f + s * fd;
        c[6 + j] = sdd * f + 2 * sd * fd + s * fdd;
    }
}

static int by_value(const void *a, const void *b) {
    float x = *(const float *)a, y = *(const float *)b;
    return (x > y) - (x < y);
}

int main(void) {
    const double rate = mb_params[MB_P_CONTROL_RATE_HZ], period = 1.0 / rate;

    /* 1. the plant: another payload than the model's, at rest at neutral, holding itself */
    memcpy(plant.p, mb_params, sizeof plant.p);
    plant.p[MB_P_PAYLOAD_MASS] *= 1.1;
    plant.substeps = 1;
    {
        const double zero[3] = {0, 0, 0};
        double v[3];
        const double *arg[MB_MAX_SZ_ARG + 1] = {zero, zero, zero, plant.p};
        double *res[MB_MAX_SZ_RES + 1] = {plant.state + 6, v};
        memset(plant.state, 0, sizeof plant.state);
        mb_kernels()[MB_KERNEL_motor_inverse_dynamics](arg, res, plant.iw, plant.w, 0);
    }

    /* 2. the loop, from the sensors, at rest where they put the platform */
    double l[3], ld[3], v[3], c[9];
    mb_plant_sensors(&plant, l, ld);
    int error = mb_loop_init(&loop, mb_params, MB_CONTROLLER_OPERATIONAL, 1, MB_STATUS_FAULTS, l, ld, NULL, 0);
    if (error != MB_OK) { /* an edited mb_params.h no platform has: which value, and why */
        char why[512] = "";
        if (error == MB_ERROR_PARAMS) mb_params_describe(&loop.params_check, why, sizeof why);
        fprintf(stderr, "mb_loop_init refused to start: %d %s\n", error, why);
        return 1;
    }

    /* 3. and 4.: the command, then the park; every period read, step, apply */
    const long run = lround(RUN_S * rate), limit = run + lround(PARK_TIMEOUT_S * rate);
    const long settled = lround(FADE_S * rate);
    double worst[3] = {0, 0, 0}, peak_v = 0;
    int seen = 0;
    long governed = 0, k;
    double begin = now();
    for (k = 0; k < limit; ++k) {
        if (k == run) mb_loop_park(&loop);
        command_at((double)k * period, c); /* after the park request the loop ignores it */
        mb_plant_sensors(&plant, l, ld);   /* a target: read the encoders and tachometers */
        double t0 = now();
        int status = mb_loop_step(&loop, l, ld, c, v);
        double t1 = now();
        if (k < MAX_PERIODS) step_ns[k] = (float)(1e9 * (t1 - t0));
        mb_plant_advance(&plant, v, period, NULL); /* a target: the drives hold v over the period */
        seen |= status;
        governed += (status & MB_STATUS_COMMAND_GOVERNED) != 0;
        for (int j = 0; j < 3; ++j) peak_v = fmax(peak_v, fabs(v[j]));
        if (k >= settled && k < run) { /* tracking of the governed command, on the plant's true pose */
            double g[9];
            mb_loop_command(&loop, g);
            for (int j = 0; j < 3; ++j) worst[j] = fmax(worst[j], fabs(plant.state[j] - g[j]));
        }
        if (status & MB_STATUS_PARKED) {
            ++k;
            break;
        }
    }
    double wall = now() - begin;

    /* 5. what happened */
    const double *park = mb_params + MB_P_SAFETY_PARK_POSE;
    double off_estimate = 0, off_plant = 0;
    for (int j = 0; j < 3; ++j) {
        off_estimate = fmax(off_estimate, fabs(loop.info[MB_INFO_X_HAT + j] - park[j]));
        off_plant = fmax(off_plant, fabs(plant.state[j] - park[j]));
    }
    int verified = loop.mode == MB_MODE_PARKED && (loop.status & MB_STATUS_PARKED) && loop.fault == 0 &&
                   loop.stop_trusted && loop.parked_period >= 0 && off_estimate < 1e-3 && off_plant < 1e-3;
    long timed = k < MAX_PERIODS ? k : MAX_PERIODS;
    double sum = 0;
    for (long n = 0; n < timed; ++n) sum += step_ns[n];
    qsort(step_ns, (size_t)timed, sizeof step_ns[0], by_value);

    printf("libmb: kernels %s, control at %g Hz, plant payload %g kg (model %g kg)\n", mb_kernels_build(), rate,
           plant.p[MB_P_PAYLOAD_MASS], mb_params[MB_P_PAYLOAD_MASS]);
    printf("command: %.1f s of heave, roll and pitch sines; governed in %ld periods; peak |v| %.1f V of %g V\n",
           RUN_S, governed, peak_v, mb_params[MB_P_LIMITS_VOLTAGE]);
    printf("tracking after the fade-in: max |x - x_governed| %.3f mm, %.4f mrad, %.4f mrad\n", 1e3 * worst[0],
           1e3 * worst[1], 1e3 * worst[2]);
    printf("park: requested at %.3f s, verified parked at %.3f s (period %ld), mode %d, fault %d, trusted %d\n",
           (double)run * period, (double)loop.parked_period * period, loop.parked_period, loop.mode, loop.fault,
           loop.stop_trusted);
    printf("park: estimate %.2e, plant %.2e from safety.park_pose; statuses seen 0x%x\n", off_estimate, off_plant,
           (unsigned)seen);
    printf("timing: %ld periods, mb_loop_step mean %.0f ns, median %.0f ns, p99 %.0f ns, max %.0f ns\n", k,
           sum / (double)timed, step_ns[timed / 2], step_ns[timed * 99 / 100], step_ns[timed - 1]);
    printf("timing: a whole period with the plant %.0f ns, %.1f s simulated in %.3f s wall (%.3gx real time)\n",
           1e9 * wall / (double)k, (double)k * period, wall, (double)k * period / wall);
    printf("%s\n", verified ? "PARK VERIFIED" : "PARK NOT VERIFIED");
    return verified ? 0 : 3;
}
