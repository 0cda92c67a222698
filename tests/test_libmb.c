/* C tests of the supervised loop (src/libmb/), without Python: every path of the supervisor.
 *
 *   cc -std=c99 -Igenerated -Isrc/libmb tests/test_libmb.c src/libmb/mb_runtime.c generated/mb_kernels.c \
 *      src/libmb/mb_kernels_v3.c -lm
 *   ./a.out PAPER_P REALISTIC_P
 *
 * PAPER_P and REALISTIC_P hold the parameter vectors of the two presets (tests/test_libmb.py
 * writes them and runs this program; `make sanitize` runs it under ASan and UBSan). Ends with
 * the line "N passed, N failed"; exit status 1 if any failed.
 *
 *   ./a.out --init PLANT_P EDITED_P...
 *
 * is a C deployer's start with vectors of its own (an mb_params.h edited by hand): mb_loop_init on
 * each EDITED_P from the readings of PLANT_P's plant at rest at neutral, one line per file, "FILE:
 * CODE MESSAGE" (CODE mb_loop_init's, MESSAGE mb_params_describe's when it refused the vector;
 * tests/test_hostile_platform.py compares it with what Params and the FMU say).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "mb_runtime.h"

#include "mb_check.h"
#include "mb_tanh.h"

#if defined(__GNUC__)
double mb_kernels_v3_tanh(double x) __attribute__((weak)); /* mb_kernels_v3.c, where it is built */
#else
static double (*const mb_kernels_v3_tanh)(double) = 0;
#endif

static double paper[MB_N_PARAMS], realistic[MB_N_PARAMS];
static mb_loop loop;
static mb_plant plant;

static int read_vector(const char *path, double *p) {
    FILE *f = fopen(path, "r");
    if (f == NULL) return -1;
    for (int k = 0; k < MB_N_PARAMS; ++k)
        if (fscanf(f, "%lf", &p[k]) != 1) return fclose(f), -1;
    fclose(f);
    return 0;
}

/* the plant at rest at neutral, holding itself: a few seconds of the loop parked there */
static void plant_at_neutral(const double *p) {
    memset(&plant, 0, sizeof plant);
    memcpy(plant.p, p, sizeof plant.p);
    plant.substeps = 1;
}

static int start(const double *p, const double *command) {
    double l[3], ld[3];
    mb_plant_sensors(&plant, l, ld);
    return mb_loop_init(&loop, p, MB_CONTROLLER_OPERATIONAL, 1, MB_STATUS_FAULTS, l, ld, command, 0);
}

/* the bounds every period must keep: finite voltages within the drive, legs in their strokes, the
 * governed command inside the workspace and [safety] */
typedef struct {
    double worst_voltage, leg_low, leg_high, worst_jerk_ratio;
    int outside, non_finite, modes_seen;
} bounds;

static void run(long periods, const double *command_of_period(long k), const double *fault_of_period(long k),
                bounds *b) {
    const double T = 1.0 / loop.p[MB_P_CONTROL_RATE_HZ];
    double l[3], ld[3], v[3], previous[9];
    mb_loop_command(&loop, previous);
    for (long k = 0; k < periods; ++k) {
        mb_plant_sensors(&plant, l, ld);
        if (fault_of_period != NULL) {
            const double *f = fault_of_period(k);
            for (int j = 0; j < 3; ++j) l[j] += f[j], ld[j] += f[3 + j];
        }
        mb_loop_step(&loop, l, ld, command_of_period(k), v);
        double c[9];
        mb_loop_command(&loop, c);
        for (int j = 0; j < 3; ++j) {
            b->non_finite |= !isfinite(v[j]);
            b->worst_voltage = fmax(b->worst_voltage, fabs(v[j]));
            double low = loop.p[MB_P_WORKSPACE_HEAVE + 2 * j], high = loop.p[MB_P_WORKSPACE_HEAVE + 2 * j + 1];
            b->outside |= c[j] < low || c[j] > high || fabs(c[3 + j]) > loop.p[MB_P_SAFETY_VELOCITY + j] * (1 + 1e-9) ||
                          fabs(c[6 + j]) > loop.p[MB_P_SAFETY_ACCELERATION + j] * (1 + 1e-9);
            b->worst_jerk_ratio =
                fmax(b->worst_jerk_ratio, fabs(c[6 + j] - previous[6 + j]) / T / loop.p[MB_P_SAFETY_JERK + j]);
        }
        memcpy(previous, c, sizeof c);
        b->modes_seen |= 1 << loop.mode;
        mb_plant_advance(&plant, v, T, NULL);
        double lengths[3], rates[3];
        mb_plant_sensors(&plant, lengths, rates);
        for (int j = 0; j < 3; ++j) b->leg_low = fmin(b->leg_low, lengths[j]), b->leg_high = fmax(b->leg_high, lengths[j]);
    }
}

static bounds fresh(void) {
    bounds b = {0, INFINITY, -INFINITY, 0, 0, 0, 0};
    return b;
}

static double rest_row[9];
static const double *at_rest(long k) { return (void)k, rest_row; }
static double huge_row[9] = {1e300, -1e300, 1e300, 1e300, 1e300, -1e300, 1e300, 1e300, 1e300};
static const double *huge(long k) { return (void)k, huge_row; }
static double nan_row[9];
static const double *jumps_and_nan(long k) {
    static double row[9];
    if ((k / 3000) % 3 == 2) return nan_row;
    for (int j = 0; j < 9; ++j) row[j] = ((k / 1000 + j) % 2 ? 100.0 : -100.0);
    return row;
}
static double sine_row[9];
static const double *gentle_sine(long k) {
    const double t = k * 1e-4, w = 2.0, A[3] = {0.05, 0.1, 0.08};
    for (int j = 0; j < 3; ++j) {
        sine_row[j] = A[j] * sin(w * t), sine_row[3 + j] = A[j] * w * cos(w * t), sine_row[6 + j] = -A[j] * w * w * sin(w * t);
    }
    return sine_row;
}
static double no_fault[6];
static double lost_leg2[6] = {0, NAN, 0, 0, 0, 0};
static const double *lose_leg2_briefly(long k) { return k >= 1000 && k < 1100 ? lost_leg2 : no_fault; }
static double wrong_leg1[6] = {0.9, 0, 0, 0, 0, 0};
static const double *leg1_reads_no_pose(long k) { return k >= 1000 && k < 1020 ? wrong_leg1 : no_fault; }

static void test_init_checks(void) {
    plant_at_neutral(paper);
    CHECK(start(paper, NULL) == MB_OK, "init at neutral");
    for (int j = 0; j < 3; ++j) CHECK(fabs(loop.cstate[MB_CSTATE_X_HAT + j]) < 1e-9, "estimate %g", loop.cstate[j]);
    CHECK(loop.mode == MB_MODE_RUN, "mode %d", loop.mode);
    double l[3] = {NAN, 2.0, 2.0}, ld[3] = {0, 0, 0};
    CHECK(mb_loop_init(&loop, paper, MB_CONTROLLER_OPERATIONAL, 1, 0, l, ld, NULL, 0) == MB_ERROR_READINGS, "NaN l");
    double far[3] = {9.0, 9.0, 9.0};
    CHECK(mb_loop_init(&loop, paper, MB_CONTROLLER_OPERATIONAL, 1, 0, far, ld, NULL, 0) == MB_ERROR_READINGS,
          "no pose");
    double cmd[9] = {0.5, 0, 0, 0, 0, 0, 0, 0, 0};
    CHECK(start(paper, nan_row) == MB_ERROR_COMMAND, "NaN start command");
    mb_plant_sensors(&plant, l, ld);
    CHECK(mb_loop_init(&loop, paper, MB_CONTROLLER_OPERATIONAL, 1, 0, l, ld, cmd, 1) == MB_ERROR_COMMAND,
          "on-trajectory start outside the workspace");
    CHECK(mb_loop_init(&loop, paper, 7, 1, 0, l, ld, NULL, 0) == MB_ERROR_ARGUMENT, "unknown controller");
    CHECK(start(paper, cmd) == MB_OK, "a start off the workspace is clipped");
    CHECK(loop.governor.x[0] < paper[MB_P_WORKSPACE_HEAVE + 1] && !loop.governor.locked, "clipped, not locked");
}

/* A C deployer's vector edited by hand (an mb_params.h from `motionbase export c-params`, changed):
 * mb_loop_init refuses to start on each, and its report names the index and the key (issue 37). The
 * readings are the real plant's at neutral. Each refusal is printed, for the hostile tests' table. */
typedef struct {
    const char *what;
    int index[2];
    double value[2];
    int problem, at; /* what mb_params_check reports, and at which p[at] */
} edit;

static void test_init_refuses_edited_vectors(void) {
    static const edit EDITS[] = {
        {"payload mass -4000", {MB_P_PAYLOAD_MASS, -1}, {-4000, 0}, MB_PARAM_NOT_POSITIVE, MB_P_PAYLOAD_MASS},
        {"payload mass 0", {MB_P_PAYLOAD_MASS, -1}, {0, 0}, MB_PARAM_NOT_POSITIVE, MB_P_PAYLOAD_MASS},
        {"rate_hz 0", {MB_P_CONTROL_RATE_HZ, -1}, {0, 0}, MB_PARAM_NOT_POSITIVE, MB_P_CONTROL_RATE_HZ},
        {"rate_hz -10000", {MB_P_CONTROL_RATE_HZ, -1}, {-10000, 0}, MB_PARAM_NOT_POSITIVE, MB_P_CONTROL_RATE_HZ},
        {"voltage limit 0", {MB_P_LIMITS_VOLTAGE, -1}, {0, 0}, MB_PARAM_NOT_POSITIVE, MB_P_LIMITS_VOLTAGE},
        {"voltage limit -50", {MB_P_LIMITS_VOLTAGE, -1}, {-50, 0}, MB_PARAM_NOT_POSITIVE, MB_P_LIMITS_VOLTAGE},
        {"voltage limit -inf", {MB_P_LIMITS_VOLTAGE, -1}, {-INFINITY, 0}, MB_PARAM_NOT_POSITIVE, MB_P_LIMITS_VOLTAGE},
        {"current limit 0", {MB_P_LIMITS_CURRENT, -1}, {0, 0}, MB_PARAM_NOT_POSITIVE, MB_P_LIMITS_CURRENT},
        {"safety velocity -0.5 (phi)", {MB_P_SAFETY_VELOCITY + 1, -1}, {-0.5, 0}, MB_PARAM_NOT_POSITIVE,
         MB_P_SAFETY_VELOCITY + 1},
        {"workspace heave inverted", {MB_P_WORKSPACE_HEAVE, MB_P_WORKSPACE_HEAVE + 1}, {0.22, -0.22},
         MB_PARAM_RANGE_ORDER, MB_P_WORKSPACE_HEAVE},
        {"park pose z 0.5, outside the workspace", {MB_P_SAFETY_PARK_POSE, -1}, {0.5, 0},
         MB_PARAM_PARK_OUTSIDE_WORKSPACE, MB_P_SAFETY_PARK_POSE},
        {"inertia asymmetric ([0][1] = 10)", {MB_P_PAYLOAD_INERTIA + 1, -1}, {10, 0}, MB_PARAM_NOT_SYMMETRIC,
         MB_P_PAYLOAD_INERTIA + 1},
        {"inertia indefinite ([1][1] = -5667)", {MB_P_PAYLOAD_INERTIA + 4, -1}, {-5667, 0},
         MB_PARAM_NOT_POSITIVE_DEFINITE, MB_P_PAYLOAD_INERTIA},
        {"inertia no body has ([2][2] = 20000)", {MB_P_PAYLOAD_INERTIA + 8, -1}, {20000, 0}, MB_PARAM_NOT_RIGID,
         MB_P_PAYLOAD_INERTIA},
        {"resistance 0", {MB_P_MOTOR_RESISTANCE, -1}, {0, 0}, MB_PARAM_NOT_POSITIVE, MB_P_MOTOR_RESISTANCE},
        {"workspace beyond the strokes (heave to 0.9 m)", {MB_P_WORKSPACE_HEAVE + 1, -1}, {0.9, 0},
         MB_PARAM_WORKSPACE_OUTSIDE_STROKE, MB_P_WORKSPACE_HEAVE},
        {"stroke inverted (leg_length_min 3.5 m)", {MB_P_GEOMETRY_LEG_LENGTH_MIN, -1}, {3.5, 0},
         MB_PARAM_STROKE_ORDER, MB_P_GEOMETRY_LEG_LENGTH_MIN},
        {"NaN gravity", {MB_P_GRAVITY, -1}, {NAN, 0}, MB_PARAM_NOT_FINITE, MB_P_GRAVITY},
        {"filter_hz 6000 at 10 kHz", {MB_P_CONTROL_FILTER_HZ, -1}, {6000, 0}, MB_PARAM_FILTER_TOO_HIGH,
         MB_P_CONTROL_FILTER_HZ},
    };
    double l[3], ld[3], p[MB_N_PARAMS];
    char text[512];
    plant_at_neutral(paper);
    mb_plant_sensors(&plant, l, ld);
    for (size_t k = 0; k < sizeof EDITS / sizeof EDITS[0]; ++k) {
        const edit *e = &EDITS[k];
        memcpy(p, paper, sizeof p);
        for (int j = 0; j < 2 && e->index[j] >= 0; ++j) p[e->index[j]] = e->value[j];
        const int error = mb_loop_init(&loop, p, MB_CONTROLLER_OPERATIONAL, 1, MB_STATUS_FAULTS, l, ld, NULL, 0);
        const mb_param_report *r = &loop.params_check;
        mb_params_describe(r, text, sizeof text);
        printf("mb_loop_init refuses %s: %s\n", e->what, text);
        CHECK(error == MB_ERROR_PARAMS, "%s: mb_loop_init returned %d", e->what, error);
        CHECK(r->problem == e->problem && r->index == e->at, "%s: problem %d at p[%d]", e->what, r->problem, r->index);
        CHECK(strstr(text, mb_param_layout[r->entry].key) != NULL || r->problem == MB_PARAM_WORKSPACE_OUTSIDE_STROKE,
              "%s: the message names no key: %s", e->what, text);
        CHECK(loop.mode == MB_MODE_RUN && loop.period == 0, "%s: a loop that refused runs nothing", e->what);
    }
    /* the presets are platforms; a start command 5 m away is refused on a start on it, clipped otherwise */
    mb_param_report report;
    CHECK(mb_params_check(paper, &report) == MB_PARAM_OK && mb_params_check(realistic, &report) == MB_PARAM_OK,
          "the presets: problem %d", report.problem);
    double far_start[9] = {5.0, 0, 0, 0, 0, 0, 0, 0, 0};
    CHECK(mb_loop_init(&loop, paper, MB_CONTROLLER_OPERATIONAL, 1, 0, l, ld, far_start, 1) == MB_ERROR_COMMAND,
          "a start on a command 5 m away");
    CHECK(mb_loop_init(&loop, paper, MB_CONTROLLER_OPERATIONAL, 1, 0, l, ld, far_start, 0) == MB_OK &&
              loop.governor.x[0] <= paper[MB_P_WORKSPACE_HEAVE + 1],
          "a command 5 m away clipped into the workspace");
    printf("mb_loop_init refuses a start on a command 5 m away: error %d (MB_ERROR_COMMAND)\n", MB_ERROR_COMMAND);
}

/* A loop restored from storage runs only after mb_loop_check: each field corrupted is refused */
static void test_a_corrupted_loop_is_refused(void) {
    plant_at_neutral(paper);
    CHECK(start(paper, gentle_sine(-1)) == MB_OK, "init");
    bounds b = fresh();
    run(3000, gentle_sine, NULL, &b);
    CHECK(mb_loop_check(&loop) == MB_OK, "a loop that ran is one mb_loop_check accepts");
    const mb_loop good = loop;
    loop.mode = 7;
    CHECK(mb_loop_check(&loop) == MB_ERROR_ARGUMENT, "mode 7");
    loop = good, loop.controller = 1000000;
    CHECK(mb_loop_check(&loop) == MB_ERROR_ARGUMENT, "controller 10^6");
    loop = good, loop.p[MB_P_CONTROL_RATE_HZ] = 20000; /* a platform, but not the one its period is of */
    CHECK(mb_loop_check(&loop) == MB_ERROR_ARGUMENT, "a rate its period is not");
    loop = good, loop.p[MB_P_PAYLOAD_MASS] = -4000;
    CHECK(mb_loop_check(&loop) == MB_ERROR_PARAMS, "a mass of -4000");
    loop = good, loop.cstate[MB_CSTATE_X_HAT] = NAN;
    CHECK(mb_loop_check(&loop) == MB_ERROR_READINGS, "a NaN estimate");
    loop = good, loop.governor.x[0] = 5;
    CHECK(mb_loop_check(&loop) == MB_ERROR_COMMAND, "a governed command 5 m away");
    loop = good, loop.lost_legs = 1 << 20;
    CHECK(mb_loop_check(&loop) == MB_ERROR_ARGUMENT, "lost legs beyond three");
    loop = good, loop.parked_period = loop.period + 1;
    CHECK(mb_loop_check(&loop) == MB_ERROR_ARGUMENT, "parked in the future");
    loop = good;
}

static void test_smooth_command_passes_unchanged(void) {
    plant_at_neutral(paper);
    CHECK(start(paper, gentle_sine(-1)) == MB_OK, "init");
    double l[3], ld[3], v[3], c[9];
    long changed = 0;
    for (long k = 0; k < 20000; ++k) {
        mb_plant_sensors(&plant, l, ld);
        int status = mb_loop_step(&loop, l, ld, gentle_sine(k), v);
        mb_loop_command(&loop, c);
        changed += memcmp(c, sine_row, sizeof c) != 0 || (status & MB_STATUS_COMMAND_GOVERNED);
        mb_plant_advance(&plant, v, 1e-4, NULL);
    }
    CHECK(changed == 0, "%ld periods changed by the governor", changed);
}

static void test_governor_bounds_any_command(const double *p, const double *(*command)(long), const char *name) {
    plant_at_neutral(p);
    CHECK(start(p, NULL) == MB_OK, "init");
    bounds b = fresh();
    run(30000, command, NULL, &b);
    CHECK(!b.outside, "%s: the governed command left the workspace or [safety]", name);
    CHECK(b.worst_jerk_ratio <= 1 + 1e-6, "%s: jerk %g of the limit", name, b.worst_jerk_ratio);
    CHECK(!b.non_finite, "%s: a non-finite voltage", name);
    CHECK(b.leg_low >= p[MB_P_GEOMETRY_LEG_LENGTH_MIN] && b.leg_high <= p[MB_P_GEOMETRY_LEG_LENGTH_MAX],
          "%s: legs %g..%g", name, b.leg_low, b.leg_high);
    CHECK(!(loop.status & MB_STATUS_GOVERNOR_INFEASIBLE), "%s: infeasible", name);
}

static void test_nan_command_is_reported(void) {
    plant_at_neutral(paper);
    CHECK(start(paper, NULL) == MB_OK, "init");
    double l[3], ld[3], v[3];
    mb_plant_sensors(&plant, l, ld);
    int status = mb_loop_step(&loop, l, ld, nan_row, v);
    CHECK(status & MB_STATUS_COMMAND_INVALID, "status %d", status);
    CHECK(isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]), "finite voltages");
}

/* hold = 0: a requested park, which parks whatever safety.after_stop says; hold = 1: a fault's
 * stop with after_stop = "hold", which stays where the stop ends */
static const double *lose_leg2_at_half_a_second(long k) { return k >= 5000 && k < 5100 ? lost_leg2 : no_fault; }

static void test_stop_and_park(int hold) {
    plant_at_neutral(paper);
    CHECK(start(paper, gentle_sine(-1)) == MB_OK, "init");
    loop.hold_after_stop = 1; /* a requested park ignores it */
    bounds b = fresh();
    if (hold) {
        run(5001, gentle_sine, lose_leg2_at_half_a_second, &b);
        CHECK(loop.mode == MB_MODE_STOPPING && (loop.fault & MB_STATUS_SENSOR_FAULT), "a fault's stop");
    } else {
        run(5000, gentle_sine, NULL, &b);
        mb_loop_park(&loop);
        CHECK(loop.mode == MB_MODE_STOPPING, "stopping");
    }
    run(40000, gentle_sine, NULL, &b);
    CHECK(loop.mode == MB_MODE_PARKED && (loop.status & MB_STATUS_PARKED), "%s: mode %d", hold ? "hold" : "park",
          loop.mode);
    for (int j = 0; j < 3; ++j) {
        double goal = hold ? loop.governor.target[j] : paper[MB_P_SAFETY_PARK_POSE + j];
        CHECK(fabs(loop.governor.x[j] - goal) < 1e-5 && loop.governor.xd[j] == 0, "axis %d at %g", j,
              loop.governor.x[j]);
        CHECK(fabs(loop.info[MB_INFO_X_HAT + j] - goal) < 1e-3, "estimate %g", loop.info[MB_INFO_X_HAT + j]);
    }
    if (hold) CHECK(fabs(loop.governor.x[1] - paper[MB_P_SAFETY_PARK_POSE + 1]) > 1e-3, "held, not parked");
    CHECK(!b.outside && !b.non_finite && b.worst_jerk_ratio <= 1 + 1e-6, "bounded");
    if (!hold) CHECK(loop.fault == 0 && loop.stop_trusted, "a requested stop on trusted readings");
}

static void test_lost_reading(void) {
    plant_at_neutral(paper);
    CHECK(start(paper, gentle_sine(-1)) == MB_OK, "init");
    bounds b = fresh();
    run(20000, gentle_sine, lose_leg2_briefly, &b);
    CHECK(loop.fault & MB_STATUS_SENSOR_FAULT, "fault %d", loop.fault);
    CHECK(loop.fault_period == 1000, "at period %ld", loop.fault_period);
    CHECK(!loop.stop_trusted, "the stop ran on a substitute for a while");
    CHECK(loop.mode == MB_MODE_PARKED, "parked once the reading is back: mode %d", loop.mode);
    CHECK(!b.non_finite && b.leg_low >= paper[MB_P_GEOMETRY_LEG_LENGTH_MIN], "bounded");
}

static void test_readings_no_pose_has(void) {
    plant_at_neutral(paper);
    CHECK(start(paper, gentle_sine(-1)) == MB_OK, "init");
    bounds b = fresh();
    run(1001, gentle_sine, leg1_reads_no_pose, &b);
    CHECK((loop.status & MB_STATUS_FK_FAILED) && (loop.status & MB_STATUS_SENSOR_FAULT), "status %d", loop.status);
    run(20000, gentle_sine, leg1_reads_no_pose, &b);
    CHECK(loop.mode == MB_MODE_PARKED && !b.non_finite, "parked: mode %d", loop.mode);
}

static void test_saturation_times_out(void) {
    double weak[MB_N_PARAMS];
    memcpy(weak, realistic, sizeof weak);
    weak[MB_P_LIMITS_VOLTAGE] = 40.0; /* far below what the sine needs */
    plant_at_neutral(weak);
    CHECK(start(weak, NULL) == MB_OK, "init");
    double fast[9] = {0.2, 0, 0, 0, 0, 0, 0, 0, 0};
    bounds b = fresh();
    long saturated = 0;
    double l[3], ld[3], v[3];
    for (long k = 0; k < 30000 && !(loop.status & MB_STATUS_SATURATION_FAULT); ++k, ++saturated) {
        mb_plant_sensors(&plant, l, ld);
        mb_loop_step(&loop, l, ld, fast, v);
        mb_plant_advance(&plant, v, 1e-4, NULL);
    }
    CHECK(loop.fault & MB_STATUS_SATURATION_FAULT, "fault %d after %ld periods", loop.fault, saturated);
    run(60000, at_rest, NULL, &b);
    CHECK(b.worst_voltage <= 40.0, "voltage %g", b.worst_voltage);
    CHECK(loop.mode == MB_MODE_PARKED || loop.mode == MB_MODE_PARKING, "mode %d", loop.mode);
}

/* mb_tanh against libm's tanh: within 3 ulp of it over the whole range (each within 1-2 ulp of the
 * exact value), +-1 beyond 22, the sign of zero, NaN; as compiled here and in mb_kernels_v3.c */
static void test_tanh_matches_libm(double (*tanh_of)(double), const char *build) {
    double worst = 0, worst_at = 0;
    int exact_beyond_22 = 1;
    for (long k = -3000000; k <= 3000000; ++k) {
        const double x = k * 1e-5 * (1 + 1e-9 * (k % 7)); /* [-30, 30], off the decimal grid */
        const double want = tanh(x), got = tanh_of(x);
        const double ulps = fabs(got - want) / (nextafter(fabs(want), INFINITY) - fabs(want));
        if (ulps > worst) worst = ulps, worst_at = x;
        if (fabs(x) > 22 && got != want) exact_beyond_22 = 0;
    }
    for (int e = -1074; e < 0; ++e) { /* small arguments, down to the subnormal */
        const double x = ldexp(1.0, e) * 1.37, want = tanh(x), got = tanh_of(x);
        const double ulps = fabs(got - want) / (nextafter(fabs(want), INFINITY) - fabs(want));
        if (ulps > worst) worst = ulps, worst_at = x;
    }
    printf("%s tanh: at most %.2f ulp from libm's (at %.17g)\n", build, worst, worst_at);
    CHECK(worst <= 3, "%s tanh: %.2f ulp from libm's at %.17g", build, worst, worst_at);
    CHECK(exact_beyond_22, "%s tanh: not exactly libm's +-1 beyond 22", build);
    CHECK(tanh_of(INFINITY) == 1 && tanh_of(-INFINITY) == -1 && isnan(tanh_of(NAN)), "%s tanh: inf, NaN", build);
    CHECK(tanh_of(0.0) == 0 && !signbit(tanh_of(0.0)) && signbit(tanh_of(-0.0)), "%s tanh: signed zeros", build);
}

/* --init PLANT_P EDITED_P...: mb_loop_init on each edited vector (the usage above) */
static int init_each(int n, char **paths) {
    double p[MB_N_PARAMS], l[3], ld[3];
    char text[512];
    if (n < 1 || read_vector(paths[0], paper)) {
        fprintf(stderr, "usage: --init PLANT_P EDITED_P... (parameter vectors, one number per line)\n");
        return 2;
    }
    plant_at_neutral(paper);
    mb_plant_sensors(&plant, l, ld);
    for (int k = 1; k < n; ++k) {
        if (read_vector(paths[k], p)) {
            printf("%s: unreadable\n", paths[k]);
            continue;
        }
        const int error = mb_loop_init(&loop, p, MB_CONTROLLER_OPERATIONAL, 1, MB_STATUS_FAULTS, l, ld, NULL, 0);
        text[0] = '\0';
        if (error == MB_ERROR_PARAMS) mb_params_describe(&loop.params_check, text, sizeof text);
        printf("%s: %d %s\n", paths[k], error, text);
    }
    return 0;
}

int main(int argc, char **argv) {
    if (argc >= 2 && strcmp(argv[1], "--init") == 0) return init_each(argc - 2, argv + 2);
    if (argc < 3 || read_vector(argv[1], paper) || read_vector(argv[2], realistic)) {
        fprintf(stderr, "usage: %s PAPER_P REALISTIC_P (the presets' parameter vectors)\n", argv[0]);
        return 2;
    }
    for (int j = 0; j < 9; ++j) nan_row[j] = NAN;
    test_init_checks();
    test_init_refuses_edited_vectors();
    test_a_corrupted_loop_is_refused();
    test_smooth_command_passes_unchanged();
    test_governor_bounds_any_command(paper, huge, "1e300 everywhere");
    test_governor_bounds_any_command(realistic, jumps_and_nan, "jumps of 100 and NaN bursts");
    test_nan_command_is_reported();
    test_stop_and_park(0);
    test_stop_and_park(1);
    test_lost_reading();
    test_readings_no_pose_has();
    test_saturation_times_out();
    test_tanh_matches_libm(mb_tanh, "mb_tanh.h");
    if (mb_kernels_v3_tanh != NULL) test_tanh_matches_libm(mb_kernels_v3_tanh, "the x86-64-v3 build's");
    printf("%d passed, %d failed\n", passed, failed);
    return failed != 0;
}
