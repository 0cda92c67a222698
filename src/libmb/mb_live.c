/* mb_live: the live runner (mb_live.h). */
#define _GNU_SOURCE
#include "mb_live.h"
#include "mb_motion.h"

#include <errno.h>
#include <math.h>
#include <sched.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <time.h>

#define LOAD(x) __atomic_load_n(&(x), __ATOMIC_ACQUIRE)
#define STORE(x, v) __atomic_store_n(&(x), (v), __ATOMIC_RELEASE)

static long long now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long long)t.tv_sec * 1000000000LL + t.tv_nsec;
}

/* -- set up ------------------------------------------------------------------------------------- */

int mb_live_init(mb_live *L, const mb_live_config *cfg) {
    memset(L, 0, sizeof *L);
    L->cfg = *cfg;
    const int n = cfg->n, m = MB_LIVE_INPUTS, every = cfg->every;
    if (n < 1 || n > MB_LIVE_MAX_STATES || every < 1 || !(cfg->h > 0) || cfg->decimate < 1 || cfg->substeps < 1)
        return MB_ERROR_ARGUMENT;
    if (cfg->cueing != MB_LIVE_WASHOUT && cfg->cueing != MB_LIVE_MPC) return MB_ERROR_ARGUMENT;
    if (cfg->cueing == MB_LIVE_MPC) {
        int bad = cfg->step_periods < 1 || cfg->sample_every < 1 || cfg->step_periods % cfg->sample_every != 0 ||
                  !(cfg->brake_rate > 0 && isfinite(cfg->brake_rate));
        for (int k = 0; k < MB_LIVE_AXES; ++k)
            bad |= !(cfg->jerk_bound[k] > 0 && isfinite(cfg->jerk_bound[k])) ||
                   !(cfg->acceleration_bound[k] > 0 && isfinite(cfg->acceleration_bound[k]));
        if (bad) return MB_ERROR_ARGUMENT;
    }
    size_t sizes[7] = {(size_t)n * n, (size_t)n * m, (size_t)n * m, (size_t)every * n * n, (size_t)every * n * m,
                       (size_t)every * n * m, (size_t)3 * m * n};
    const double *sources[7] = {cfg->phi, cfg->f1, cfg->f2, cfg->phi_j, cfg->f1_j, cfg->f2_j, cfg->outputs};
    size_t total = 0;
    for (int k = 0; k < 7; ++k) total += sizes[k];
    L->matrices = malloc(total * sizeof(double));
    L->rows = malloc((size_t)MB_LIVE_RING * MB_LIVE_ROW_WIDTH * sizeof(double));
    if (L->matrices == NULL || L->rows == NULL) {
        mb_live_free(L);
        return MB_ERROR_ARGUMENT;
    }
    /* touch every page now, not in the real-time loop */
    memset(L->rows, 0, (size_t)MB_LIVE_RING * MB_LIVE_ROW_WIDTH * sizeof(double));
    double *at = L->matrices;
    const double **targets[7] = {&L->cfg.phi, &L->cfg.f1, &L->cfg.f2, &L->cfg.phi_j, &L->cfg.f1_j, &L->cfg.f2_j,
                                 &L->cfg.outputs};
    for (int k = 0; k < 7; ++k) {
        memcpy(at, sources[k], sizes[k] * sizeof(double));
        *targets[k] = at;
        at += sizes[k];
    }

    memcpy(L->plant.p, cfg->plant_p, sizeof L->plant.p);
    memcpy(L->plant.state, cfg->plant_state, sizeof L->plant.state);
    L->plant.substeps = cfg->substeps;
    double l[3], ld[3];
    mb_plant_sensors(&L->plant, l, ld);
    int error = mb_loop_init(&L->loop, cfg->p, cfg->controller, cfg->use_filter, cfg->stop_mask, l, ld, NULL, 0);
    if (error != MB_OK) {
        mb_live_free(L);
        return error;
    }
    L->loop.hold_after_stop = cfg->hold_after_stop;
    L->park_at = -1;
    L->end_at = -1;
    L->mpc_starting = cfg->cueing == MB_LIVE_MPC;
    return MB_OK;
}

void mb_live_free(mb_live *L) {
    free(L->matrices);
    free(L->rows);
    L->matrices = NULL;
    L->rows = NULL;
}

/* -- the rings ---------------------------------------------------------------------------------- */

int mb_live_push(mb_live *L, const mb_live_event *event) {
    long head = L->queue_head, tail = LOAD(L->queue_tail);
    if (head - tail >= MB_LIVE_QUEUE) return -1;
    L->queue[head & (MB_LIVE_QUEUE - 1)] = *event;
    STORE(L->queue_head, head + 1);
    return 0;
}

long mb_live_drain_rows(mb_live *L, double *out, long max) {
    long tail = L->rows_tail, head = LOAD(L->rows_head), k = 0;
    for (; tail < head && k < max; ++tail, ++k)
        memcpy(out + k * MB_LIVE_ROW_WIDTH, L->rows + (tail & (MB_LIVE_RING - 1)) * MB_LIVE_ROW_WIDTH,
               MB_LIVE_ROW_WIDTH * sizeof(double));
    STORE(L->rows_tail, tail);
    return k;
}

long mb_live_drain_applied(mb_live *L, long *out, long max) {
    long tail = L->applied_tail, head = LOAD(L->applied_head), k = 0;
    for (; tail < head && k < max; ++tail, ++k) {
        out[2 * k] = L->applied[tail & (MB_LIVE_RING - 1)][0];
        out[2 * k + 1] = L->applied[tail & (MB_LIVE_RING - 1)][1];
    }
    STORE(L->applied_tail, tail);
    return k;
}

int mb_live_push_jerks(mb_live *L, long period, const double jerk[MB_LIVE_AXES]) {
    long head = L->jerks_head, tail = LOAD(L->jerks_tail);
    if (head - tail >= MB_LIVE_STEPS) return -1;
    mb_live_jerks *e = &L->jerks[head & (MB_LIVE_STEPS - 1)];
    e->period = period;
    memcpy(e->jerk, jerk, sizeof e->jerk);
    STORE(L->jerks_head, head + 1);
    return 0;
}

long mb_live_drain_steps(mb_live *L, mb_live_step *out, long max) {
    long tail = L->steps_tail, head = LOAD(L->steps_head), k = 0;
    for (; tail < head && k < max; ++tail, ++k) out[k] = L->steps[tail & (MB_LIVE_STEPS - 1)];
    STORE(L->steps_tail, tail);
    return k;
}

long mb_live_rows_ready(const mb_live *L) { return LOAD(L->rows_head) - L->rows_tail; }
long mb_live_applied_ready(const mb_live *L) { return LOAD(L->applied_head) - L->applied_tail; }
long mb_live_steps_ready(const mb_live *L) { return LOAD(L->steps_head) - L->steps_tail; }

/* -- one period --------------------------------------------------------------------------------- */

static void apply(mb_live *L, const mb_live_event *e) {
    const long p = L->period;
    switch (e->kind) {
    case MB_LIVE_INPUT:
        if (L->ending) break;
        if (L->lost) { /* the stream is back: resume once the platform may move again */
            L->lost = 0;
            L->resume_pending = 1;
        }
        memcpy(L->resume_pending ? L->u_pending : L->u_latest, e->u, sizeof e->u);
        break;
    case MB_LIVE_LOSS: /* wash out to neutral, then park */
        if (L->ending || L->lost) break;
        L->lost = 1;
        L->mpc_active = 0; /* the MPC: the braking law from the next boundary */
        L->resume_pending = 0;
        memset(L->u_latest, 0, sizeof L->u_latest);
        L->park_at = p + L->cfg.washout_periods;
        break;
    case MB_LIVE_END:
        if (L->ending) break;
        L->ending = 1;
        L->end_at = p;
        L->mpc_active = 0;
        memset(L->u_latest, 0, sizeof L->u_latest);
        mb_loop_park(&L->loop);
        break;
    default:
        break;
    }
    long head = L->applied_head;
    if (head - LOAD(L->applied_tail) < MB_LIVE_RING) {
        L->applied[head & (MB_LIVE_RING - 1)][0] = e->seq;
        L->applied[head & (MB_LIVE_RING - 1)][1] = p;
        STORE(L->applied_head, head + 1);
    }
}

/* the events due: all queued ones live, those of this period or before in virtual time */
static void take_events(mb_live *L, int virtual_time) {
    long tail = L->queue_tail, head = LOAD(L->queue_head);
    for (; tail < head; ++tail) {
        const mb_live_event *e = &L->queue[tail & (MB_LIVE_QUEUE - 1)];
        if (virtual_time && e->period > L->period) break;
        apply(L, e);
    }
    STORE(L->queue_tail, tail);
}

/* the input's ramp (mb_ramp) after a start or a resume */
static double ramp_at(const mb_live *L, long period) {
    if (L->cfg.ramp_periods <= 0) return 1.0;
    return mb_ramp((double)(period - L->ramp_start) / (double)L->cfg.ramp_periods);
}

/* the cued command of this period (9: x, xd, xdd) */
static void cue(mb_live *L, double command[9]) {
    const int n = L->cfg.n, m = MB_LIVE_INPUTS, every = L->cfg.every;
    const int j = (int)(L->period % every);
    double slope_u[MB_LIVE_INPUTS], state[MB_LIVE_MAX_STATES], y[3 * MB_LIVE_INPUTS];
    if (j == 0) { /* a grid point: the washout steps over the last grid interval */
        if (L->period > 0) {
            double w[MB_LIVE_MAX_STATES];
            for (int c = 0; c < m; ++c) slope_u[c] = (L->u_next[c] - L->u_now[c]) / L->cfg.h;
            mb_matvec(L->cfg.phi, n, n, L->w, w);
            mb_matvec_add(L->cfg.f1, n, m, L->u_now, w);
            mb_matvec_add(L->cfg.f2, n, m, slope_u, w);
            memcpy(L->w, w, sizeof(double) * (size_t)n);
            memcpy(L->u_now, L->u_next, sizeof L->u_now);
        }
        L->ramp = ramp_at(L, L->period + every);
        for (int c = 0; c < m; ++c) L->u_next[c] = L->ramp * L->u_latest[c];
        if (L->cfg.tilt_step > 0) /* the tilts' slopes within the tilt rate threshold: not felt as rotation */
            for (int c = 3; c < m; ++c)
                L->u_next[c] = L->u_now[c] + mb_clamp(L->u_next[c] - L->u_now[c], -L->cfg.tilt_step, L->cfg.tilt_step);
        memcpy(state, L->w, sizeof(double) * (size_t)n);
    } else {
        for (int c = 0; c < m; ++c) slope_u[c] = (L->u_next[c] - L->u_now[c]) / L->cfg.h;
        mb_matvec(L->cfg.phi_j + (size_t)j * n * n, n, n, L->w, state);
        mb_matvec_add(L->cfg.f1_j + (size_t)j * n * m, n, m, L->u_now, state);
        mb_matvec_add(L->cfg.f2_j + (size_t)j * n * m, n, m, slope_u, state);
    }
    mb_matvec(L->cfg.outputs, 3 * m, n, state, y);
    /* axes: heave; roll + roll tilt; pitch + pitch tilt (cueing.CuedCommand.command_and_limited) */
    for (int d = 0; d < 3; ++d) {
        const double *row = y + d * m;
        command[3 * d + 0] = row[0];
        command[3 * d + 1] = row[1] + row[4];
        command[3 * d + 2] = row[2] + row[3];
    }
    for (int k = 0; k < 3; ++k) { /* the pose smoothly limited (cueing.CuedCommand.limit) */
        double limited[3];
        mb_soft_limit_motion(command[k], command[3 + k], command[6 + k], L->cfg.low[k], L->cfg.high[k], L->cfg.knee,
                             limited);
        command[k] = limited[0], command[3 + k] = limited[1], command[6 + k] = limited[2];
    }
}

/* -- the MPC's command (docs/live.md, "MPC cueing") ------------------------------------------------ */

/* The braking law of axis k over the next step h: the MPC's fallback without a plan (mb_brake_jerk, to rest at
 * neutral), within the first two constraints of its safety filter (mb_jerk_window, as mb_mpc.c's safe_jerk): the
 * jerk within its bound and the acceleration at the next boundary within its bound; where they do not meet, the
 * acceleration's alone (an infinite jerk bound). */
static double brake(const mb_live *L, int k, double h) {
    const double *x = L->axis[k], A = L->cfg.acceleration_bound[k];
    double low, high;
    mb_jerk_window(x[2], h, L->cfg.jerk_bound[k], A, &low, &high);
    if (low > high) mb_jerk_window(x[2], h, INFINITY, A, &low, &high);
    return mb_clamp(mb_brake_jerk(x[0], x[1], x[2], L->cfg.brake_rate), low, high);
}

/* the jerks queued for the step at `boundary`: those of earlier steps are stale (they came too late) */
static int take_jerks(mb_live *L, long boundary, double jerk[MB_LIVE_AXES]) {
    long tail = L->jerks_tail, head = LOAD(L->jerks_head);
    int found = 0;
    for (; tail < head; ++tail) {
        const mb_live_jerks *e = &L->jerks[tail & (MB_LIVE_STEPS - 1)];
        if (e->period > boundary) break; /* a later step's */
        if (e->period < boundary) {
            L->stats.jerks_stale += 1;
            continue;
        }
        memcpy(jerk, e->jerk, sizeof e->jerk);
        found = 1;
        ++tail;
        break;
    }
    STORE(L->jerks_tail, tail);
    return found;
}

static void publish_step(mb_live *L, long period, const double inputs[MB_LIVE_INPUTS]) {
    long head = L->steps_head;
    if (head - LOAD(L->steps_tail) >= MB_LIVE_STEPS) {
        L->stats.overflow_steps += 1;
        return;
    }
    mb_live_step *r = &L->steps[head & (MB_LIVE_STEPS - 1)];
    r->period = period;
    r->source = L->step_source;
    memcpy(r->jerk, L->jerk, sizeof r->jerk);
    memcpy(r->inputs, inputs, sizeof r->inputs);
    STORE(L->steps_head, head + 1);
}

/* The MPC's cued command of this period (9: x, xd, xdd). Per step: the jerks applied from its boundary,
 * the axes advanced exactly to it, a record of the step published; between boundaries the cubic. The
 * input (the latest event's, ramped as the washout's) is sampled every sample_every periods after the
 * step's start up to its boundary: their mean is the record's, the vehicle's input over the step. */
static void cue_mpc(mb_live *L, double command[9]) {
    const long p = L->period, every = L->cfg.step_periods;
    const double dt = L->loop.period_s, h = (double)every * dt;
    if (L->mpc_starting) { /* at rest at neutral, the vehicle's input at rest: the MPC's jerk is 0 */
        memset(L->axis, 0, sizeof L->axis);
        memset(L->jerk, 0, sizeof L->jerk);
        memset(L->input_sum, 0, sizeof L->input_sum);
        const long head = LOAD(L->jerks_head); /* what an earlier start left queued: stale */
        L->stats.jerks_stale += head - L->jerks_tail;
        STORE(L->jerks_tail, head);
        L->mpc_starting = 0;
        L->mpc_active = 1;
        L->step_start = p;
        L->next_boundary = p + every;
        L->step_source = MB_LIVE_STEP_START;
        L->stats.steps += 1;
        publish_step(L, p, L->input_sum);
    } else {
        if ((p - L->step_start) % L->cfg.sample_every == 0) {
            const double ramp = ramp_at(L, p);
            for (int c = 0; c < MB_LIVE_INPUTS; ++c) L->input_sum[c] += ramp * L->u_latest[c];
        }
        if (p == L->next_boundary) {
            double inputs[MB_LIVE_INPUTS], jerk[MB_LIVE_AXES];
            const double samples = (double)(every / L->cfg.sample_every);
            for (int c = 0; c < MB_LIVE_INPUTS; ++c) inputs[c] = L->input_sum[c] / samples;
            memset(L->input_sum, 0, sizeof L->input_sum);
            for (int k = 0; k < MB_LIVE_AXES; ++k) {
                double *x = L->axis[k];
                mb_constant_jerk(&x[0], &x[1], &x[2], L->jerk[k], h);
            }
            int source = MB_LIVE_STEP_BRAKE;
            if (L->mpc_active) {
                source = MB_LIVE_STEP_LATE;
                if (take_jerks(L, p, jerk)) {
                    source = MB_LIVE_STEP_MPC;
                    for (int k = 0; k < MB_LIVE_AXES; ++k)
                        if (!isfinite(jerk[k])) source = MB_LIVE_STEP_REJECTED;
                }
            }
            for (int k = 0; k < MB_LIVE_AXES; ++k) L->jerk[k] = source == MB_LIVE_STEP_MPC ? jerk[k] : brake(L, k, h);
            L->step_source = source;
            L->step_start = p;
            L->next_boundary = p + every;
            L->stats.steps += L->mpc_active;
            L->stats.steps_late += source == MB_LIVE_STEP_LATE;
            L->stats.steps_rejected += source == MB_LIVE_STEP_REJECTED;
            L->stats.steps_braked += source == MB_LIVE_STEP_BRAKE;
            if (L->mpc_active) publish_step(L, p, inputs);
        }
    }
    const double tau = (double)(p - L->step_start) * dt;
    for (int k = 0; k < MB_LIVE_AXES; ++k) {
        double x = L->axis[k][0], v = L->axis[k][1], a = L->axis[k][2];
        mb_constant_jerk(&x, &v, &a, L->jerk[k], tau);
        command[k] = x, command[3 + k] = v, command[6 + k] = a;
    }
}

/* little-endian stores of the drive datagram's fields */
static void put_u32(unsigned char *at, unsigned long v) {
    for (int k = 0; k < 4; ++k) at[k] = (unsigned char)(v >> (8 * k));
}
static void put_u64(unsigned char *at, unsigned long long v) {
    for (int k = 0; k < 8; ++k) at[k] = (unsigned char)(v >> (8 * k));
}
static void put_f64(unsigned char *at, double v) {
    unsigned long long bits;
    memcpy(&bits, &v, sizeof bits);
    put_u64(at, bits);
}

/* The period's setpoints for external drives: the governed command's leg lengths and rates
 * (l = leg_lengths(x_c), l rate = J(x_c) x_c rate) and the voltages. */
static void send_drive(mb_live *L, long period, const double governed[9], const double v[3], int status) {
    double lc[3], J[9];
    const double *arg[MB_MAX_SZ_ARG + 1] = {governed, L->cfg.p};
    double *res[MB_MAX_SZ_RES + 1] = {lc};
    mb_kernels()[MB_KERNEL_leg_lengths](arg, res, L->loop.iw, L->loop.w, 0);
    res[0] = J;
    mb_kernels()[MB_KERNEL_jacobian](arg, res, L->loop.iw, L->loop.w, 0);
    unsigned char b[MB_LIVE_DRIVE_SIZE];
    put_u32(b, MB_LIVE_DRIVE_MAGIC);
    put_u32(b + 4, MB_LIVE_DRIVE_VERSION);
    put_u64(b + 8, (unsigned long long)period);
    put_f64(b + 16, (double)period * L->loop.period_s);
    for (int k = 0; k < 3; ++k) {
        put_f64(b + 24 + 8 * k, lc[k]);
        put_f64(b + 48 + 8 * k, J[3 * k] * governed[3] + J[3 * k + 1] * governed[4] + J[3 * k + 2] * governed[5]);
        put_f64(b + 72 + 8 * k, v[k]);
    }
    put_u32(b + 96, (unsigned long)status);
    put_u32(b + 100, (unsigned long)L->loop.mode);
    if (send(L->cfg.drive_fd, b, sizeof b, MSG_DONTWAIT) == (ssize_t)sizeof b)
        L->stats.drive_sent += 1;
    else
        L->stats.drive_errors += 1;
}

static void step(mb_live *L, int virtual_time) {
    take_events(L, virtual_time);
    const long p = L->period;
    if (L->lost && p == L->park_at && L->loop.mode == MB_MODE_RUN) mb_loop_park(&L->loop);
    if (L->resume_pending && !L->ending) {
        int resume = 0;
        if (L->loop.mode == MB_MODE_RUN && L->cfg.cueing == MB_LIVE_WASHOUT) { /* lost and back before the park: go on */
            resume = 1; /* (the MPC starts again from rest at neutral: it waits for the park) */
        } else if (L->loop.mode == MB_MODE_PARKED) { /* start the loop again from its sensors */
            double l[3], ld[3];
            mb_plant_sensors(&L->plant, l, ld);
            long periods = L->loop.period;
            if (mb_loop_init(&L->loop, L->cfg.p, L->cfg.controller, L->cfg.use_filter, L->cfg.stop_mask, l, ld, NULL,
                             0) == MB_OK) {
                L->loop.hold_after_stop = L->cfg.hold_after_stop;
                L->loop.period = periods;
                /* the washout from rest at neutral, where the platform is: the cued command starts
                 * on the governed one (at rest) instead of wherever the washout's transient is */
                memset(L->w, 0, sizeof L->w);
                memset(L->u_now, 0, sizeof L->u_now);
                memset(L->u_next, 0, sizeof L->u_next);
                L->mpc_starting = L->cfg.cueing == MB_LIVE_MPC;
                resume = 1;
            }
        }
        if (resume) {
            L->resume_pending = 0;
            L->park_at = -1;
            L->ramp_start = p;
            memcpy(L->u_latest, L->u_pending, sizeof L->u_latest);
        }
    }
    double command[9], l[3], ld[3], v[3], force[3], governed[9];
    if (L->cfg.cueing == MB_LIVE_MPC)
        cue_mpc(L, command);
    else
        cue(L, command);
    double *row = NULL;
    if (p % L->cfg.decimate == 0) {
        long head = L->rows_head;
        if (head - LOAD(L->rows_tail) < MB_LIVE_RING)
            row = L->rows + (head & (MB_LIVE_RING - 1)) * MB_LIVE_ROW_WIDTH;
        else
            L->stats.overflow_rows += 1;
    }
    if (row != NULL) memcpy(row + MB_LIVE_ROW_STATE, L->plant.state, sizeof L->plant.state);
    mb_plant_sensors(&L->plant, l, ld);
    int status = mb_loop_step(&L->loop, l, ld, command, v);
    mb_plant_advance(&L->plant, v, L->loop.period_s, force);
    if (row != NULL || (!virtual_time && L->cfg.drive_fd >= 0)) mb_loop_command(&L->loop, governed);
    if (!virtual_time && L->cfg.drive_fd >= 0) send_drive(L, p, governed, v, status);
    if (row != NULL) {
        row[MB_LIVE_ROW_PERIOD] = (double)p;
        row[MB_LIVE_ROW_STATUS] = (double)status;
        const int braking = L->cfg.cueing == MB_LIVE_MPC && L->step_source != MB_LIVE_STEP_MPC &&
                            L->step_source != MB_LIVE_STEP_START;
        row[MB_LIVE_ROW_FLAGS] = (double)(L->lost | (L->resume_pending << 1) | (L->ending << 2) | (braking << 3));
        row[MB_LIVE_ROW_RAMP] = L->ramp;
        memcpy(row + MB_LIVE_ROW_RAW, command, sizeof command);
        memcpy(row + MB_LIVE_ROW_GOVERNED, governed, sizeof governed);
        memcpy(row + MB_LIVE_ROW_VOLTAGE, v, sizeof v);
        memcpy(row + MB_LIVE_ROW_LENGTHS, L->loop.last_l, sizeof L->loop.last_l);
        memcpy(row + MB_LIVE_ROW_FORCE, force, sizeof force);
        STORE(L->rows_head, L->rows_head + 1);
    }
    for (int k = 0; k < MB_STATE_SIZE; ++k)
        if (!isfinite(L->plant.state[k])) L->failed = 1;
    L->period = p + 1;
    if (L->ending && (L->loop.mode == MB_MODE_PARKED || L->period - L->end_at > L->cfg.end_periods)) L->done = 1;
    if (L->failed) L->done = 1;
}

long mb_live_run_until(mb_live *L, long period) {
    long start = L->period;
    while (L->period < period && !L->done) step(L, 1);
    return L->period - start;
}

/* -- real time ---------------------------------------------------------------------------------- */

static void record(long *histogram, double seconds) {
    long bin = (long)(seconds * 1e6);
    if (bin < 0) bin = 0;
    if (bin >= MB_LIVE_BINS) bin = MB_LIVE_BINS - 1;
    histogram[bin] += 1;
}

static void *run_thread(void *arg) {
    mb_live *L = arg;
    /* wake at the deadline, not 50 us after it (the default timer slack) */
    prctl(PR_SET_TIMERSLACK, 1UL, 0, 0, 0);
    struct sched_param sp = {.sched_priority = sched_get_priority_min(SCHED_FIFO) + 10};
    L->realtime_policy = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
    const long long period_ns = (long long)llround(L->loop.period_s * 1e9);
    long long deadline = now_ns() + 1000000LL; /* 1 ms to settle */
    L->start_ns = deadline;
    while (!LOAD(L->stop_requested) && !L->done) {
        struct timespec t = {(time_t)(deadline / 1000000000LL), (long)(deadline % 1000000000LL)};
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, NULL) == EINTR) {
        }
        long long woke = now_ns();
        step(L, 0);
        long long finished = now_ns();
        double lateness = (double)(woke - deadline) * 1e-9, compute = (double)(finished - woke) * 1e-9;
        mb_live_stats *s = &L->stats;
        s->periods += 1;
        if (finished > deadline + period_ns) s->late += 1;
        if (lateness > s->worst_lateness) s->worst_lateness = lateness;
        if (compute > s->worst_compute) s->worst_compute = compute;
        s->sum_compute += compute;
        record(s->lateness, lateness);
        record(s->compute, compute);
        deadline += period_ns; /* absolute: a late period does not delay the next deadlines */
    }
    STORE(L->running, 0);
    return NULL;
}

int mb_live_start(mb_live *L) {
    STORE(L->running, 1);
    int error = pthread_create(&L->thread, NULL, run_thread, L);
    if (error != 0) STORE(L->running, 0);
    return error;
}

void mb_live_stop(mb_live *L) {
    STORE(L->stop_requested, 1);
    pthread_join(L->thread, NULL);
}

double mb_live_percentile(const long *histogram, double share) {
    long total = 0;
    for (int k = 0; k < MB_LIVE_BINS; ++k) total += histogram[k];
    if (total == 0) return 0.0;
    long target = (long)ceil(share * (double)total), seen = 0;
    for (int k = 0; k < MB_LIVE_BINS; ++k) {
        seen += histogram[k];
        if (seen >= target) return (k + 1) * 1e-6;
    }
    return MB_LIVE_BINS * 1e-6;
}
