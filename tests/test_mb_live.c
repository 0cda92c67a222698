/* C tests of the live runner (src/libmb/mb_live.c), without Python: the session's events in
 * virtual time (inputs, a loss, the park, the resume, the end) and a short real-time run, with the
 * washout's cueing and with the MPC's (synthetic jerks: in time, late, not finite, stale).
 *
 *   cc -std=c99 -pthread -Igenerated -Isrc/libmb tests/test_mb_live.c src/libmb/mb_live.c src/libmb/mb_motion.c \
 *      src/libmb/mb_runtime.c generated/mb_kernels.c src/libmb/mb_kernels_v3.c -lm && ./a.out CONFIG [emulated]
 *
 * CONFIG holds, as numbers: n, every, h, knee, washout, ramp and end periods, decimate, then p,
 * the plant's state, the propagators (phi, f1, f2, phi_j, f1_j, f2_j), outputs, low, high, then the
 * MPC's step and sample periods, brake rate, jerk and acceleration bounds (3 each)
 * (tests/conftest.py writes it from live.runner_config). With "emulated" (under qemu-user,
 * tests/test_libmb_aarch64.py) the real-time run is checked for what it does but not for its speed:
 * an emulator's time is not the target's. Ends with "N passed, N failed".
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mb_live.h"

#include "mb_check.h"

static int read_numbers(FILE *f, double *out, long n) {
    for (long k = 0; k < n; ++k)
        if (fscanf(f, "%lf", &out[k]) != 1) return -1;
    return 0;
}

static mb_live live; /* large: static */
static double rows[MB_LIVE_RING * MB_LIVE_ROW_WIDTH];

static mb_live_event event(long period, int kind, long seq, double scale) {
    mb_live_event e = {period, kind, seq, {0.5 * scale, 0.2 * scale, -0.2 * scale, 0.05 * scale, -0.05 * scale}};
    return e;
}

/* virtual time: drain and check every row (as many as were ready, none left): finite, the plant
 * inside the workspace; returns the last row's status */
static int drain_checked(const double *p, long *count) {
    long ready = mb_live_rows_ready(&live);
    long n = mb_live_drain_rows(&live, rows, MB_LIVE_RING);
    CHECK(n == ready && mb_live_rows_ready(&live) == 0, "drained %ld rows of %ld ready", n, ready);
    int status = 0, finite = 1, inside = 1;
    for (long r = 0; r < n; ++r) {
        const double *row = rows + r * MB_LIVE_ROW_WIDTH;
        for (int c = 0; c < MB_LIVE_ROW_WIDTH; ++c) finite &= isfinite(row[c]) != 0;
        for (int k = 0; k < 3; ++k) {
            double x = row[MB_LIVE_ROW_STATE + k];
            inside &= x >= p[MB_P_WORKSPACE_HEAVE + 2 * k] && x <= p[MB_P_WORKSPACE_HEAVE + 2 * k + 1];
        }
        status = (int)row[MB_LIVE_ROW_STATUS];
    }
    CHECK(finite, "non-finite trace rows");
    CHECK(inside, "the plant left the workspace");
    *count += n;
    return status;
}

/* -- the MPC's cueing, with synthetic jerks ------------------------------------------------------ */

static mb_live_step steps[MB_LIVE_STEPS];

/* a palindromic doublet of jerks (+ - - + - + + -) at a fifth of the bound: back at rest at neutral every 8 steps */
static double synthetic(const mb_live_config *cfg, long k, int axis) {
    static const double pattern[8] = {1, -1, -1, 1, -1, 1, 1, -1};
    return 0.2 * cfg->jerk_bound[axis] * pattern[k % 8] * (axis == 1 ? -1.0 : 1.0);
}

/* run to just after the boundary `period` and take its step record (1: one, as expected) */
static int step_record(long period, mb_live_step *out) {
    mb_live_run_until(&live, period + 1);
    long ready = mb_live_steps_ready(&live), n = mb_live_drain_steps(&live, steps, MB_LIVE_STEPS);
    if (n != 1 || ready != 1 || mb_live_steps_ready(&live) != 0 || steps[0].period != period) return 0;
    *out = steps[0];
    return 1;
}

/* the smooth ramp 3 s^2 - 2 s^3 (docs/live.md), for the expected inputs */
static double ramp(const mb_live_config *cfg, long period) {
    double s = fmin(fmax((double)period / (double)cfg->ramp_periods, 0.0), 1.0);
    return s * s * (3 - 2 * s);
}

static void mpc_virtual_time(const mb_live_config *base) {
    mb_live_config cfg = *base;
    cfg.cueing = MB_LIVE_MPC;
    CHECK(mb_live_init(&live, &cfg) == MB_OK, "mpc: init");
    const long E = cfg.step_periods, F = cfg.sample_every;
    const double dt = 1.0 / cfg.p[MB_P_CONTROL_RATE_HZ], h = (double)E * dt;
    mb_live_step r;
    CHECK(step_record(0, &r) && r.source == MB_LIVE_STEP_START, "mpc: a start record at period 0");
    CHECK(r.jerk[0] == 0 && r.jerk[1] == 0 && r.jerk[2] == 0, "mpc: the start's jerk is 0");
    /* an input from period 3: the records' inputs are the ramped input's mean over the step, sampled every F */
    mb_live_event in = event(3, MB_LIVE_INPUT, 1, 1.0);
    mb_live_push(&live, &in);
    long count = 0;
    int exact = 1, inputs = 1;
    double worst_rate = 0, worst_acceleration = 0;
    for (long k = 1; k <= 16; ++k) { /* the jerks of step k, queued one step ahead */
        double j[3] = {synthetic(&cfg, k - 1, 0), synthetic(&cfg, k - 1, 1), synthetic(&cfg, k - 1, 2)};
        CHECK(mb_live_push_jerks(&live, k * E, j) == 0, "mpc: push");
        CHECK(step_record(k * E, &r) && r.source == MB_LIVE_STEP_MPC, "mpc: step %ld applied in time", k);
        for (int a = 0; a < 3; ++a) exact &= r.jerk[a] == j[a];
        for (int c = 0; c < MB_LIVE_INPUTS; ++c) {
            double sum = 0;
            for (long q = (k - 1) * E + F; q <= k * E; q += F) sum += ramp(&cfg, q) * in.u[c];
            inputs &= fabs(r.inputs[c] - sum / (double)(E / F)) <= 1e-15 * fabs(in.u[c]);
        }
        /* the command between boundaries: its rate and acceleration the derivatives of its pose (the trace, 1 kHz) */
        long n = mb_live_drain_rows(&live, rows, MB_LIVE_RING);
        for (long i = 1; i + 1 < n; ++i)
            for (int a = 0; a < 3; ++a) {
                const double *row = rows + i * MB_LIVE_ROW_WIDTH + MB_LIVE_ROW_RAW;
                const double *before = row - MB_LIVE_ROW_WIDTH, *after = row + MB_LIVE_ROW_WIDTH;
                const double span = after[-MB_LIVE_ROW_RAW] - before[-MB_LIVE_ROW_RAW]; /* periods */
                worst_rate = fmax(worst_rate, fabs((after[a] - before[a]) / (span * dt) - row[3 + a]) / cfg.jerk_bound[a]);
                worst_acceleration =
                    fmax(worst_acceleration, fabs((after[3 + a] - before[3 + a]) / (span * dt) - row[6 + a]) / cfg.jerk_bound[a]);
            }
        count += n;
    }
    CHECK(exact, "mpc: the jerks applied are the ones queued");
    CHECK(inputs, "mpc: the step records' inputs are the mean of the ramped input over the step");
    /* a central difference of a cubic: exact for the acceleration's derivative, (h_t^2 / 6) j for the rate's */
    CHECK(count > 0 && worst_rate < 1e-6 && worst_acceleration < 1e-9, "mpc: derivatives exact (%.3g, %.3g of the jerk bound)",
          worst_rate, worst_acceleration);
    double zero[3] = {0.0, 0.0, 0.0};
    CHECK(mb_live_push_jerks(&live, 17 * E, zero) == 0 && step_record(17 * E, &r), "mpc: step 17");
    for (int a = 0; a < 3; ++a)
        CHECK(fabs(live.axis[a][0]) < 1e-12 && fabs(live.axis[a][1]) < 1e-12 && fabs(live.axis[a][2]) < 1e-12,
              "mpc: the doublets end at rest at neutral (axis %d: %g %g %g)", a, live.axis[a][0], live.axis[a][1],
              live.axis[a][2]);
    /* step 18: none queued (late): the braking law, from rest off neutral; 19 not finite: rejected; 20 in time */
    double pose[3] = {0.01, -0.02, 0.02};
    for (int a = 0; a < 3; ++a) live.axis[a][0] = pose[a]; /* the start of step 17 (jerk 0): at rest there at 18 */
    CHECK(step_record(18 * E, &r) && r.source == MB_LIVE_STEP_LATE, "mpc: late");
    for (int a = 0; a < 3; ++a) {
        const double w = cfg.brake_rate, j = -w * w * w * pose[a];
        const double A = cfg.acceleration_bound[a], J = cfg.jerk_bound[a];
        const double expected = fmin(fmax(j, fmax(-J, -A / h)), fmin(J, A / h));
        CHECK(fabs(r.jerk[a] - expected) <= 1e-12 * fabs(expected) && r.jerk[a] * pose[a] < 0,
              "mpc: late: the braking law towards neutral (axis %d: %g, expected %g)", a, r.jerk[a], expected);
    }
    double late[3] = {1, 1, 1}, bad[3] = {0.0, NAN, 0.0}, good[3] = {0.0, 0.0, 0.0};
    CHECK(mb_live_push_jerks(&live, 18 * E, late) == 0, "mpc: push late");
    CHECK(mb_live_push_jerks(&live, 19 * E, bad) == 0, "mpc: push non-finite");
    CHECK(step_record(19 * E, &r) && r.source == MB_LIVE_STEP_REJECTED, "mpc: not finite: rejected");
    CHECK(isfinite(r.jerk[0]) && isfinite(r.jerk[1]) && isfinite(r.jerk[2]), "mpc: rejected: finite braking jerks");
    CHECK(live.stats.jerks_stale == 1, "mpc: the late jerks stale (%ld)", live.stats.jerks_stale);
    CHECK(mb_live_push_jerks(&live, 20 * E, good) == 0 && step_record(20 * E, &r) && r.source == MB_LIVE_STEP_MPC,
          "mpc: in time again");
    CHECK(live.stats.steps == 21 && live.stats.steps_late == 1 && live.stats.steps_rejected == 1,
          "mpc: steps counted (%ld, late %ld, rejected %ld)", live.stats.steps, live.stats.steps_late,
          live.stats.steps_rejected);
    /* the stream lost: no more records, the braking law from the next boundary, the park after washout_periods */
    const long lost_at = 20 * E + 7;
    mb_live_event loss = event(lost_at, MB_LIVE_LOSS, 2, 0.0);
    mb_live_push(&live, &loss);
    mb_live_run_until(&live, lost_at + cfg.washout_periods + (long)(10.0 / dt));
    CHECK(mb_live_drain_steps(&live, steps, MB_LIVE_STEPS) == 0, "mpc: lost: no step records");
    CHECK(live.step_source == MB_LIVE_STEP_BRAKE && live.stats.steps_braked > 0, "mpc: lost: braking");
    CHECK(live.loop.mode == MB_MODE_PARKED, "mpc: lost: parked (mode %d)", live.loop.mode);
    double x_lost = 0;
    for (int a = 0; a < 3; ++a) x_lost = fmax(x_lost, fabs(live.axis[a][0]) + fabs(live.axis[a][1]) + fabs(live.axis[a][2]));
    CHECK(x_lost < 1e-5, "mpc: lost: washed out to neutral (%g)", x_lost); /* e^-22 (1 + 22 + 22^2 / 2) of 0.02 */
    /* back: a start at the resume period, from rest at neutral, the ramp from there */
    const long back = live.period + 13;
    mb_live_event again = event(back, MB_LIVE_INPUT, 3, 1.0);
    mb_live_push(&live, &again);
    CHECK(step_record(back, &r) && r.source == MB_LIVE_STEP_START, "mpc: resumed: a start record at %ld", back);
    CHECK(live.ramp_start == back && live.axis[0][0] == 0 && live.axis[1][1] == 0, "mpc: resumed from rest at neutral");
    CHECK(mb_live_push_jerks(&live, back + E, good) == 0 && step_record(back + E, &r) && r.source == MB_LIVE_STEP_MPC,
          "mpc: resumed: the next step's jerks applied");
    mb_live_event end = event(live.period, MB_LIVE_END, 4, 0.0);
    mb_live_push(&live, &end);
    mb_live_run_until(&live, live.period + (long)(30.0 / dt));
    CHECK(live.done && !live.failed && live.loop.mode == MB_MODE_PARKED, "mpc: ended parked");
    mb_live_free(&live);
}

/* real time: this thread as the MPC's, jerks 0 one step ahead, for 0.5 s: every step in time */
static void mpc_real_time(const mb_live_config *base, int emulated) {
    mb_live_config cfg = *base;
    cfg.cueing = MB_LIVE_MPC;
    CHECK(mb_live_init(&live, &cfg) == MB_OK, "mpc real time: init");
    CHECK(mb_live_start(&live) == 0, "mpc real time: start");
    struct timespec pause = {0, 1000000};
    const double zero[3] = {0, 0, 0};
    long records = 0;
    for (int k = 0; k < 500; ++k) {
        long n = mb_live_drain_steps(&live, steps, MB_LIVE_STEPS);
        for (long i = 0; i < n; ++i) mb_live_push_jerks(&live, steps[i].period + cfg.step_periods, zero);
        records += n;
        mb_live_drain_rows(&live, rows, MB_LIVE_RING);
        nanosleep(&pause, NULL);
    }
    mb_live_event stop = event(0, MB_LIVE_END, 1, 0.0);
    mb_live_push(&live, &stop);
    for (int k = 0; k < 10000 && __atomic_load_n(&live.running, __ATOMIC_ACQUIRE); ++k) {
        nanosleep(&pause, NULL);
        mb_live_drain_rows(&live, rows, MB_LIVE_RING);
    }
    mb_live_stop(&live);
    CHECK(live.done && live.loop.mode == MB_MODE_PARKED, "mpc real time: ended parked");
    CHECK(records >= 2 && live.stats.steps >= records, "mpc real time: step records %ld", records);
    if (!emulated)
        CHECK(live.stats.steps_late == 0, "mpc real time: no step late (%ld of %ld)", live.stats.steps_late,
              live.stats.steps);
    else
        printf("emulated: mpc real time ran %ld steps, %ld late (speed not checked)\n", live.stats.steps,
               live.stats.steps_late);
    mb_live_free(&live);
}

int main(int argc, char **argv) {
    if (argc != 2 && !(argc == 3 && strcmp(argv[2], "emulated") == 0))
        return fprintf(stderr, "usage: %s CONFIG [emulated]\n", argv[0]), 2;
    const int emulated = argc == 3;
    FILE *f = fopen(argv[1], "r");
    if (f == NULL) return perror(argv[1]), 2;
    double head[9];
    mb_live_config cfg = {0};
    if (read_numbers(f, head, 9) != 0) return fprintf(stderr, "%s: short\n", argv[1]), 2;
    cfg.n = (int)head[0], cfg.every = (int)head[1], cfg.h = head[2], cfg.knee = head[3], cfg.tilt_step = head[4];
    cfg.washout_periods = (long)head[5], cfg.ramp_periods = (long)head[6], cfg.end_periods = (long)head[7];
    cfg.decimate = (int)head[8];
    const long n = cfg.n, m = MB_LIVE_INPUTS, every = cfg.every;
    long sizes[7] = {n * n, n * m, n * m, every * n * n, every * n * m, every * n * m, 3 * m * n}, total = 0;
    for (int k = 0; k < 7; ++k) total += sizes[k];
    double *matrices = malloc(sizeof(double) * (size_t)total), *at = matrices;
    if (matrices == NULL || read_numbers(f, cfg.p, MB_N_PARAMS) || read_numbers(f, cfg.plant_state, MB_STATE_SIZE))
        return fprintf(stderr, "%s: short\n", argv[1]), 2;
    const double **targets[7] = {&cfg.phi, &cfg.f1, &cfg.f2, &cfg.phi_j, &cfg.f1_j, &cfg.f2_j, &cfg.outputs};
    for (int k = 0; k < 7; ++k) {
        if (read_numbers(f, at, sizes[k])) return fprintf(stderr, "%s: short\n", argv[1]), 2;
        *targets[k] = at;
        at += sizes[k];
    }
    if (read_numbers(f, cfg.low, 3) || read_numbers(f, cfg.high, 3)) return fprintf(stderr, "short\n"), 2;
    double grid[3];
    if (read_numbers(f, grid, 3) || read_numbers(f, cfg.jerk_bound, 3) || read_numbers(f, cfg.acceleration_bound, 3))
        return fprintf(stderr, "%s: short (the MPC's numbers)\n", argv[1]), 2;
    cfg.step_periods = (long)grid[0], cfg.sample_every = (long)grid[1], cfg.brake_rate = grid[2];
    fclose(f);
    for (int k = 0; k < MB_N_PARAMS; ++k) cfg.plant_p[k] = cfg.p[k];
    cfg.substeps = 1, cfg.controller = MB_CONTROLLER_OPERATIONAL, cfg.use_filter = 1;
    cfg.stop_mask = MB_STATUS_FAULTS, cfg.drive_fd = -1;

    /* virtual time: 60 Hz inputs for 1 s, lost at 1.5 s, back at 4 s, the end at 5 s */
    const double rate = cfg.p[MB_P_CONTROL_RATE_HZ];
    CHECK(mb_live_init(&live, &cfg) == MB_OK, "init");
    long seq = 0, count = 0, step = (long)(rate / 60);
    int status = 0;
    for (long k = 0; k < 60; ++k) {
        mb_live_event e = event(k * step, MB_LIVE_INPUT, ++seq, 1.0);
        CHECK(mb_live_push(&live, &e) == 0, "push");
        mb_live_run_until(&live, (k + 1) * step);
        status = drain_checked(cfg.p, &count);
    }
    CHECK(!(status & (MB_STATUS_STOPPING | MB_STATUS_PARKING | MB_STATUS_PARKED)), "streaming: running");
    mb_live_event loss = event((long)(1.5 * rate), MB_LIVE_LOSS, ++seq, 0.0);
    mb_live_push(&live, &loss);
    mb_live_run_until(&live, (long)(4.0 * rate));
    status = drain_checked(cfg.p, &count);
    CHECK(status & MB_STATUS_PARKED, "lost: parked by 4 s (status %d)", status);
    CHECK(live.lost, "lost");
    for (long k = 0; k < 60; ++k) {
        mb_live_event e = event((long)(4.0 * rate) + k * step, MB_LIVE_INPUT, ++seq, 1.0);
        mb_live_push(&live, &e);
        mb_live_run_until(&live, (long)(4.0 * rate) + (k + 1) * step);
        status = drain_checked(cfg.p, &count);
    }
    CHECK(!(status & MB_STATUS_PARKED) && !live.lost, "resumed (status %d)", status);
    mb_live_event end = event((long)(5.0 * rate), MB_LIVE_END, ++seq, 0.0);
    mb_live_push(&live, &end);
    mb_live_run_until(&live, (long)(60.0 * rate));
    status = drain_checked(cfg.p, &count);
    CHECK(live.done && !live.failed && live.loop.mode == MB_MODE_PARKED, "ended parked (mode %d)", live.loop.mode);
    CHECK(count == (live.period + cfg.decimate - 1) / cfg.decimate, "a row every %d periods", cfg.decimate);
    long applied[2 * 256];
    CHECK(mb_live_applied_ready(&live) == seq, "applied ready %ld of %ld", mb_live_applied_ready(&live), seq);
    long n_applied = mb_live_drain_applied(&live, applied, 256);
    CHECK(n_applied == seq, "every event applied once (%ld of %ld)", n_applied, seq);
    for (long k = 0; k < n_applied; ++k) CHECK(applied[2 * k] == k + 1, "in order");
    CHECK(applied[2 * 60 + 1] == (long)(1.5 * rate), "the loss at its period");
    mb_live_free(&live);

    /* real time: 0.3 s, then the end; the thread parks and stops */
    CHECK(mb_live_init(&live, &cfg) == MB_OK, "init");
    CHECK(mb_live_start(&live) == 0, "start");
    struct timespec pause = {0, 10000000};
    for (int k = 0; k < 30; ++k) {
        mb_live_event e = event(0, MB_LIVE_INPUT, k + 1, 0.2);
        mb_live_push(&live, &e);
        nanosleep(&pause, NULL);
        mb_live_drain_rows(&live, rows, MB_LIVE_RING);
    }
    mb_live_event stop = event(0, MB_LIVE_END, 31, 0.0);
    mb_live_push(&live, &stop);
    for (int k = 0; k < 1000 && __atomic_load_n(&live.running, __ATOMIC_ACQUIRE); ++k) {
        nanosleep(&pause, NULL);
        mb_live_drain_rows(&live, rows, MB_LIVE_RING);
    }
    mb_live_stop(&live);
    CHECK(live.done && live.loop.mode == MB_MODE_PARKED, "real time: ended parked");
    CHECK(live.stats.periods == live.period, "periods %ld, counted %ld", live.period, live.stats.periods);
    if (!emulated) {
        CHECK(live.period > (long)(0.25 * rate), "periods %ld", live.period);
        CHECK(live.stats.worst_compute < 0.01, "compute %g s", live.stats.worst_compute);
    } else {
        printf("emulated: real time ran %ld periods, worst compute %g s (speed not checked)\n", live.period,
               live.stats.worst_compute);
    }
    mb_live_free(&live);

    mpc_virtual_time(&cfg);
    mpc_real_time(&cfg, emulated);
    free(matrices);

    printf("%d passed, %d failed\n", passed, failed);
    return failed != 0;
}
