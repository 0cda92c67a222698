/* libmb: the supervised control loop (mb_runtime.h). Plain C99, no allocation. */
#include "mb_runtime.h"
#include "mb_motion.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* The governor steers each axis along the fastest stop that ends on its target (a time-optimal,
 * jerk-limited approach within [safety]), and passes the raw command through unchanged while
 * that command is itself a trajectory within the limits. */
/* how close the governed state must come to a target to be set onto it (m or rad, /s): a step
 * of at most these sizes, far below what the legs feel */
#define SNAP_POSITION 1e-6
#define SNAP_RATE 1e-5
/* the workspace the governor keeps to: the declared one, shrunk by this share of its width, so
 * that rounding never takes the command onto the controller's own clamp */
#define WORKSPACE_SHRINK 1e-7
/* verifying that the platform is at rest: trusted readings for this long, |x_hat rate| below */
#define SETTLE_TIME 0.1
#define REST_RATE 1e-4

static const int WORKSPACE[3] = {MB_P_WORKSPACE_HEAVE, MB_P_WORKSPACE_ROLL, MB_P_WORKSPACE_PITCH};

/* The kernels: generated/mb_kernels.c as compiled here, or the same code compiled for x86-64-v3
 * (mb_kernels_v3.c) when that file is linked in and the CPU runs it. */
#if defined(__GNUC__)
const mb_kernel_fn *mb_kernels_v3(void) __attribute__((weak));
#else
static const mb_kernel_fn *(*const mb_kernels_v3)(void) = 0;
#endif

#define BASELINE_ENTRY(name, checks_outputs, signature) mb_##name,
static const mb_kernel_fn BASELINE[MB_N_KERNELS] = {MB_KERNELS(BASELINE_ENTRY)};

const mb_kernel_fn *mb_kernels(void) {
    const mb_kernel_fn *v3 = mb_kernels_v3 ? mb_kernels_v3() : NULL;
    return v3 ? v3 : BASELINE;
}

const char *mb_kernels_build(void) { return mb_kernels() == BASELINE ? "baseline" : "x86-64-v3"; }

/* Call a kernel (MB_KERNEL_<name>) with argument and result slots for the largest kernel: CasADi
 * functions use the slots past their own inputs and outputs as scratch (mb_plant_step calls
 * mb_plant_rhs). */
static void call(int kernel, const double *const *arg, int n_arg, double *const *res, int n_res, casadi_int *iw,
                 double *w) {
    const double *arg_slots[MB_MAX_SZ_ARG + 1] = {NULL};
    double *res_slots[MB_MAX_SZ_RES + 1] = {NULL};
    for (int k = 0; k < n_arg; ++k) arg_slots[k] = arg[k];
    for (int k = 0; k < n_res; ++k) res_slots[k] = res[k];
    mb_kernels()[kernel](arg_slots, res_slots, iw, w, 0);
}

static const int CONTROLLER_KERNELS[3] = {MB_KERNEL_controller_step, MB_KERNEL_controller_step_joint,
                                          MB_KERNEL_controller_step_pd};

static int all_finite(const double *v, int n) {
    for (int k = 0; k < n; ++k)
        if (!isfinite(v[k])) return 0;
    return 1;
}

/* Readings a leg can give: within its stroke, to the 10 mm the controller kernel allows too. */
static int in_strokes(const double *p, const double l[3]) {
    for (int k = 0; k < 3; ++k)
        if (!(l[k] >= p[MB_P_GEOMETRY_LEG_LENGTH_MIN] - 0.01 && l[k] <= p[MB_P_GEOMETRY_LEG_LENGTH_MAX] + 0.01)) return 0;
    return 1;
}

/* Solve A x = b for a 3x3 row-major A by Gaussian elimination with partial pivoting; 0 if singular. */
static int solve3(const double A_in[9], const double b_in[3], double x[3]) {
    double A[3][4];
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) A[r][c] = A_in[3 * r + c];
        A[r][3] = b_in[r];
    }
    for (int c = 0; c < 3; ++c) {
        int pivot = c;
        for (int r = c + 1; r < 3; ++r)
            if (fabs(A[r][c]) > fabs(A[pivot][c])) pivot = r;
        if (!(fabs(A[pivot][c]) > 0)) return 0;
        for (int k = 0; k < 4; ++k) {
            double t = A[c][k];
            A[c][k] = A[pivot][k];
            A[pivot][k] = t;
        }
        for (int r = c + 1; r < 3; ++r) {
            double f = A[r][c] / A[c][c];
            for (int k = c; k < 4; ++k) A[r][k] -= f * A[c][k];
        }
    }
    for (int r = 2; r >= 0; --r) {
        double s = A[r][3];
        for (int k = r + 1; k < 3; ++k) s -= A[r][k] * x[k];
        x[r] = s / A[r][r];
    }
    return all_finite(x, 3);
}

/* -- the command governor ------------------------------------------------------------------ */

typedef mb_axis_limits axis_limits;

static axis_limits limits_of(const double *p, int k) {
    double low = p[WORKSPACE[k]], high = p[WORKSPACE[k] + 1], margin = WORKSPACE_SHRINK * (high - low);
    double A = p[MB_P_SAFETY_ACCELERATION + k], J = p[MB_P_SAFETY_JERK + k];
    axis_limits lim = {low + margin, high - margin, p[MB_P_SAFETY_VELOCITY + k], A, J,
                       1 / J, 1 / (2 * A), 1 / (2 * J), A * A * A / (2 * J * J)};
    return lim;
}

/* A position the governor may aim at: inside the limits by twice the overshoot (below). */
static double aim(double x, const axis_limits *lim, double T) {
    double hair = 20 * lim->j * T * T;
    return mb_clamp(x, lim->low + hair, lim->high - hair);
}

/* The fastest stop from (x, v, a) to rest with |a| <= A, |jerk| <= J: at most three segments of
 * constant jerk (to the braking acceleration, hold it, back to zero as the rate reaches zero).
 * Gives the extremes of x and of |v| over the stop, where it ends, and its first jerk. */
typedef struct {
    double low, high, speed, end, first_jerk;
} stop_extent;

static stop_extent brake(double x, double v, double a, double A, double J) {
    /* the rate once the acceleration is brought to zero as fast as possible */
    double rest_rate = v + a * fabs(a) / (2 * J);
    if (rest_rate < 0) { /* mirror: brake with a positive acceleration */
        stop_extent m = brake(-x, -v, -a, A, J);
        stop_extent s = {-m.high, -m.low, m.speed, -m.end, -m.first_jerk};
        return s;
    }
    double jerk[3], time[3];
    int n;
    if (rest_rate == 0) {
        jerk[0] = a > 0 ? -J : J;
        time[0] = fabs(a) / J;
        n = 1;
    } else { /* decelerate: a -> a_peak < 0 (held when it reaches -A) -> 0 as v reaches 0 */
        double peak = -sqrt(J * v + a * a / 2), hold = 0;
        if (peak < -A) {
            peak = -A;
            hold = fmax(0.0, (v + (a * a - 2 * A * A) / (2 * J)) / A);
        }
        jerk[0] = -J, time[0] = fmax(0.0, (a - peak) / J);
        jerk[1] = 0, time[1] = hold;
        jerk[2] = J, time[2] = -peak / J;
        n = 3;
    }
    stop_extent s = {x, x, fabs(v), x, 0};
    int first = 1;
    for (int k = 0; k < n; ++k) {
        double j = jerk[k], d = time[k];
        if (!(d > 0)) continue;
        if (first) s.first_jerk = j, first = 0;
        /* interior extremes: x where v(t) = v + a t + j t^2/2 = 0, |v| where a + j t = 0 */
        double roots[2];
        int m = 0;
        if (j != 0) {
            double disc = a * a - 2 * j * v;
            if (disc >= 0) {
                roots[m++] = (-a + sqrt(disc)) / j;
                roots[m++] = (-a - sqrt(disc)) / j;
            }
            double t = -a / j, xe = x, ve = v, ae = a;
            if (t > 0 && t < d) {
                mb_constant_jerk(&xe, &ve, &ae, j, t);
                s.speed = fmax(s.speed, fabs(ve));
            }
        } else if (a != 0) {
            roots[m++] = -v / a;
        }
        for (int r = 0; r < m; ++r) {
            double t = roots[r], xr = x, vr = v, ar = a;
            if (t > 0 && t < d) {
                mb_constant_jerk(&xr, &vr, &ar, j, t);
                s.low = fmin(s.low, xr);
                s.high = fmax(s.high, xr);
            }
        }
        mb_constant_jerk(&x, &v, &a, j, d);
        s.low = fmin(s.low, x);
        s.high = fmax(s.high, x);
        s.speed = fmax(s.speed, fabs(v));
    }
    s.end = x;
    return s;
}

/* Whether the platform, commanded from (x, v, a), can still stop inside the workspace and [safety],
 * the position and speed limits widened by `dx` and `dv` (narrowed where they are negative). */
static int within(double x, double v, double a, const axis_limits *lim, double dx, double dv) {
    if (!(fabs(a) <= lim->a * (1 + 1e-12) && x >= lim->low - dx && x <= lim->high + dx)) return 0;
    /* far from every limit, a bound of the stop is enough (the common case, and cheap): its speed
     * never exceeds |v| + a^2/2J; it travels at most that speed for (|a| + A)/J while the
     * acceleration turns, that speed squared over 2A while it is held, and A^3/2J^2 at the end */
    const double speed = fabs(v) + a * a * lim->inv_2j;
    const double reach = speed * (fabs(a) + lim->a) * lim->inv_j + speed * speed * lim->inv_2a + lim->final_reach;
    if (speed <= lim->v + dv && x - reach >= lim->low - dx && x + reach <= lim->high + dx) return 1;
    stop_extent s = brake(x, v, a, lim->a, lim->j);
    return s.low >= lim->low - dx && s.high <= lim->high + dx && s.speed <= lim->v + dv;
}

/* A state the governor is handed (a sampled command) may be off by its rounding. */
static int viable(double x, double v, double a, const axis_limits *lim) {
    return within(x, v, a, lim, 1e-9 * (lim->high - lim->low), 1e-9 * lim->v);
}

/* What following the fastest stop a period at a time can overshoot it by, when its switches fall
 * between periods (a few periods of jerk: J T^2 in rate, J T^2 times the stop's length in
 * position; 10 J T^2 covers both here). The states the governor chooses keep this far inside, so
 * the brake that follows never passes the limits themselves. */
static double overshoot(const axis_limits *lim, double T) { return 10 * lim->j * T * T; }

/* x, v, a after jerk j for one period keeps inside the limits by the overshoot */
static int viable_after(double x, double v, double a, double j, const axis_limits *lim, double T) {
    mb_constant_jerk(&x, &v, &a, j, T);
    return within(x, v, a, lim, -overshoot(lim, T), -overshoot(lim, T));
}

/* The jerk that puts the axis, one period on, on the fastest stop ending at the target (xt, vt, at):
 * in coordinates relative to the target (taken to go on at its own rate and acceleration), the
 * stop's end is monotonic in the jerk, so bisection finds it; beyond reach, full jerk. */
static double stop_point_jerk(double x, double v, double a, double xt, double vt, double at, const axis_limits *lim,
                              double T) {
    const double A = fmax(lim->a - fabs(at), 0.1 * lim->a), J = lim->j;
    double low = -J, high = J;
    for (int side = 0; side < 2; ++side) {
        double j = side ? high : low, e = x - xt, ed = v - vt, edd = a - at;
        mb_constant_jerk(&e, &ed, &edd, j, T);
        double end = brake(e, ed, edd, A, J).end;
        if (side == 0 && end >= 0) return low;
        if (side == 1 && end <= 0) return high;
    }
    for (int it = 0; it < 30; ++it) {
        double mid = (low + high) / 2, e = x - xt, ed = v - vt, edd = a - at;
        mb_constant_jerk(&e, &ed, &edd, mid, T);
        if (brake(e, ed, edd, A, J).end > 0)
            high = mid;
        else
            low = mid;
    }
    return (low + high) / 2;
}

/* The jerk nearest to `wanted` that keeps the axis viable after the period; *infeasible when none
 * of the candidates does (never expected: the brake's own jerk keeps a viable state viable). */
static double safe_jerk(double x, double v, double a, double wanted, const axis_limits *lim, double T,
                        int *infeasible) {
    double low, high;
    mb_jerk_window(a, T, lim->j, lim->a, &low, &high);
    if (low > high) low = high = mb_clamp(-a / T, -lim->j, lim->j); /* beyond A: back towards it within J */
    wanted = mb_clamp(wanted, low, high);
    if (viable_after(x, v, a, wanted, lim, T)) return wanted;
    const double candidates[4] = {mb_clamp(brake(x, v, a, lim->a, lim->j).first_jerk, low, high), low, 0, high};
    double good = candidates[0];
    int found = 0;
    for (int k = 0; k < 4 && !found; ++k)
        if (viable_after(x, v, a, mb_clamp(candidates[k], low, high), lim, T))
            good = mb_clamp(candidates[k], low, high), found = 1;
    if (!found) { /* on the narrowed limits' edge: the brake, which must keep to the limits themselves */
        double xn = x, vn = v, an = a;
        mb_constant_jerk(&xn, &vn, &an, candidates[0], T);
        if (!viable(xn, vn, an, lim)) *infeasible = 1;
        return candidates[0];
    }
    double bad = wanted; /* bisect between a viable jerk and the wanted one */
    for (int it = 0; it < 40; ++it) {
        double mid = (good + bad) / 2;
        if (viable_after(x, v, a, mid, lim, T))
            good = mid;
        else
            bad = mid;
    }
    return good;
}

/* Move the governed command one period towards (xt, vt, at) on every axis; 1 when every axis is
 * on it. An axis within SNAP_POSITION, SNAP_RATE and one period of jerk of it is set onto it: the
 * discrete approach would otherwise circle the target at the jerk limit. */
static int govern_towards(mb_loop *L, const double xt[3], const double vt[3], const double at[3], int *status) {
    mb_governor *g = &L->governor;
    const double T = L->period_s;
    int arrived = 1, infeasible = 0;
    for (int k = 0; k < 3; ++k) {
        const axis_limits *lim = &L->limits[k];
        if (fabs(g->x[k] - xt[k]) <= SNAP_POSITION && fabs(g->xd[k] - vt[k]) <= SNAP_RATE &&
            fabs(g->xdd[k] - at[k]) <= lim->j * T && viable(xt[k], vt[k], at[k], lim)) {
            g->x[k] = xt[k], g->xd[k] = vt[k], g->xdd[k] = at[k];
            continue;
        }
        arrived = 0;
        double j = stop_point_jerk(g->x[k], g->xd[k], g->xdd[k], xt[k], vt[k], at[k], lim, T);
        j = safe_jerk(g->x[k], g->xd[k], g->xdd[k], j, lim, T, &infeasible);
        mb_constant_jerk(&g->x[k], &g->xd[k], &g->xdd[k], j, T);
    }
    if (infeasible) *status |= MB_STATUS_GOVERNOR_INFEASIBLE;
    return arrived;
}

/* Whether the raw command's row continues the governed command within one period of jerk
 * (the cubic through the last governed state, to the rounding of a sampled smooth command). */
static int continues(const mb_loop *L, const double xt[3], const double vt[3], const double at[3]) {
    const mb_governor *g = &L->governor;
    const double T = L->period_s;
    for (int k = 0; k < 3; ++k) {
        const axis_limits *lim = &L->limits[k];
        double j = (at[k] - g->xdd[k]) / T, x = g->x[k], v = g->xd[k], a = g->xdd[k];
        if (!(fabs(j) <= lim->j * (1 + 1e-6))) return 0;
        mb_constant_jerk(&x, &v, &a, j, T);
        if (!(fabs(x - xt[k]) <= 1e-9 + lim->j * T * T * T && fabs(v - vt[k]) <= 1e-9 + lim->j * T * T)) return 0;
        if (!(fabs(vt[k]) <= lim->v && viable(xt[k], vt[k], at[k], lim))) return 0;
    }
    return 1;
}

/* The raw command made a target: a non-finite row is replaced by the last finite pose at rest;
 * a pose outside the workspace is clipped to it (that axis at rest), rates and accelerations to
 * [safety]. Returns the status bits it earned. */
static int target_of(mb_loop *L, const double command[9], double xt[3], double vt[3], double at[3]) {
    int status = 0;
    if (!all_finite(command, 9)) {
        status |= MB_STATUS_COMMAND_INVALID | MB_STATUS_COMMAND_GOVERNED;
        for (int k = 0; k < 3; ++k) xt[k] = L->last_command[k], vt[k] = 0, at[k] = 0;
        return status;
    }
    for (int k = 0; k < 3; ++k) {
        const axis_limits *lim = &L->limits[k];
        xt[k] = aim(command[k], lim, L->period_s);
        vt[k] = mb_clamp(command[3 + k], -lim->v, lim->v);
        at[k] = mb_clamp(command[6 + k], -lim->a, lim->a);
        if (xt[k] != command[k]) vt[k] = 0, at[k] = 0;
        if (xt[k] != command[k] || vt[k] != command[3 + k] || at[k] != command[6 + k])
            status |= MB_STATUS_COMMAND_GOVERNED;
        L->last_command[k] = xt[k];
    }
    return status;
}

/* Where the governed command comes to rest braking at half the limits, inside the workspace. */
static void stop_target(mb_loop *L) {
    mb_governor *g = &L->governor;
    for (int k = 0; k < 3; ++k) {
        const axis_limits *lim = &L->limits[k];
        g->target[k] = aim(brake(g->x[k], g->xd[k], g->xdd[k], lim->a / 2, lim->j / 2).end, lim, L->period_s);
    }
    g->locked = 0;
}

static void begin_stop(mb_loop *L, int fault) {
    L->mode = MB_MODE_STOPPING;
    L->fault = fault;
    L->fault_period = L->period;
    L->parked_period = -1;
    L->stop_trusted = 1;
    stop_target(L);
}

void mb_loop_park(mb_loop *L) {
    if (L->mode == MB_MODE_RUN) begin_stop(L, 0);
}

/* One period of the governor in the loop's mode. */
static int govern(mb_loop *L, const double command[9]) {
    mb_governor *g = &L->governor;
    static const double zero[3] = {0, 0, 0};
    double xt[3], vt[3], at[3];
    int status = 0;
    switch (L->mode) {
    case MB_MODE_RUN:
        if (L->ungoverned && all_finite(command, 9)) {
            for (int k = 0; k < 3; ++k) g->x[k] = command[k], g->xd[k] = command[3 + k], g->xdd[k] = command[6 + k];
            break;
        }
        status |= target_of(L, command, xt, vt, at);
        if (g->locked && !(status & MB_STATUS_COMMAND_GOVERNED) && continues(L, xt, vt, at)) {
            for (int k = 0; k < 3; ++k) g->x[k] = xt[k], g->xd[k] = vt[k], g->xdd[k] = at[k];
        } else {
            g->locked = govern_towards(L, xt, vt, at, &status) && !(status & MB_STATUS_COMMAND_GOVERNED);
            status |= MB_STATUS_COMMAND_GOVERNED;
        }
        break;
    case MB_MODE_STOPPING:
        if (govern_towards(L, g->target, zero, zero, &status)) {
            L->mode = MB_MODE_PARKING;
            for (int k = 0; (!L->hold_after_stop || L->fault == 0) && k < 3; ++k) /* a requested park parks */
                g->target[k] = aim(L->p[MB_P_SAFETY_PARK_POSE + k], &L->limits[k], L->period_s);
        }
        break;
    case MB_MODE_PARKING:
    case MB_MODE_PARKED:
        govern_towards(L, g->target, zero, zero, &status);
        break;
    }
    return status;
}

void mb_loop_command(const mb_loop *L, double command[9]) {
    memcpy(command, L->governor.x, 3 * sizeof(double));
    memcpy(command + 3, L->governor.xd, 3 * sizeof(double));
    memcpy(command + 6, L->governor.xdd, 3 * sizeof(double));
}

/* -- the parameter check ---------------------------------------------------------------------- */

/* The eigenvalues of a symmetric 3x3 matrix (row-major), ascending: cyclic Jacobi rotations, each
 * zeroing one off-diagonal pair (Golub & Van Loan, Matrix Computations, 4th ed., sec. 8.5); for
 * a 3x3 a handful of sweeps reach rounding. */
static void eigenvalues3(const double S[9], double lambda[3]) {
    static const int PAIRS[3][2] = {{0, 1}, {0, 2}, {1, 2}};
    double A[3][3];
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) A[r][c] = S[3 * r + c];
    for (int sweep = 0, rotated = 1; rotated && sweep < 50; ++sweep) {
        rotated = 0;
        for (int k = 0; k < 3; ++k) {
            const int p = PAIRS[k][0], q = PAIRS[k][1];
            if (!(fabs(A[p][q]) > 1e-300 + 1e-18 * (fabs(A[p][p]) + fabs(A[q][q])))) continue; /* NaN too */
            rotated = 1;
            const double theta = (A[q][q] - A[p][p]) / (2 * A[p][q]);
            const double t = (theta >= 0 ? 1.0 : -1.0) / (fabs(theta) + hypot(theta, 1.0));
            const double c = 1 / sqrt(t * t + 1), s = t * c;
            for (int r = 0; r < 3; ++r) { /* A P: columns p and q */
                const double arp = A[r][p], arq = A[r][q];
                A[r][p] = c * arp - s * arq;
                A[r][q] = s * arp + c * arq;
            }
            for (int r = 0; r < 3; ++r) { /* P^T A P: rows p and q */
                const double apr = A[p][r], aqr = A[q][r];
                A[p][r] = c * apr - s * aqr;
                A[q][r] = s * apr + c * aqr;
            }
            A[p][q] = A[q][p] = 0;
        }
    }
    for (int k = 0; k < 3; ++k) lambda[k] = A[k][k];
    for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2 - i; ++j)
            if (lambda[j] > lambda[j + 1]) {
                const double t = lambda[j];
                lambda[j] = lambda[j + 1];
                lambda[j + 1] = t;
            }
}

/* The 2-norm condition number of J with its columns scaled by `scale`: the square root of the
 * ratio of the extreme eigenvalues of (J S)^T (J S); inf where J is singular. */
static double condition3(const double J[9], const double scale[3]) {
    double G[9], lambda[3];
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
            double sum = 0;
            for (int k = 0; k < 3; ++k) sum += J[3 * k + r] * J[3 * k + c];
            G[3 * r + c] = sum * scale[r] * scale[c];
        }
    eigenvalues3(G, lambda);
    const double condition = sqrt(lambda[2] / lambda[0]);
    return lambda[0] > 0 && isfinite(condition) ? condition : INFINITY;
}

static int flag(mb_param_report *r, int problem, int element, double d0, double d1, double d2) {
    r->problem = problem;
    r->element = element;
    r->detail[0] = d0, r->detail[1] = d1, r->detail[2] = d2;
    return problem;
}

/* the report's place: p[index], its entry and its element there */
static int at(mb_param_report *r, int index) {
    r->index = index;
    for (int e = MB_N_PARAM_ENTRIES - 1; e >= 0; --e)
        if (mb_param_layout[e].offset <= index) {
            r->entry = e;
            r->element = index - mb_param_layout[e].offset;
            break;
        }
    return r->problem;
}

/* the report's place: an entry as a whole, from p[offset] (element -1) */
static int whole(mb_param_report *r, int offset) {
    at(r, offset);
    r->element = -1;
    return r->problem;
}

int mb_param_entry_check(int kind, const double *v, int n, mb_param_report *r) {
    memset(r, 0, sizeof *r);
    r->index = r->entry = -1;
    if (kind < 0 || kind >= MB_N_PARAM_KINDS) return flag(r, MB_PARAM_NOT_FINITE, 0, NAN, 0, 0);
    const mb_param_kind *k = &mb_param_kinds[kind];
    /* in the order motionbase.core.params reports them: every value finite, of its sign, bounded, then the entry */
    for (int j = 0; j < n; ++j)
        if (isnan(v[j]) || (isinf(v[j]) && !k->unlimited)) return flag(r, MB_PARAM_NOT_FINITE, j, v[j], 0, 0);
    for (int j = 0; j < n; ++j) {
        if (k->sign == MB_SIGN_POSITIVE && !(v[j] > 0)) return flag(r, MB_PARAM_NOT_POSITIVE, j, v[j], 0, 0);
        if (k->sign == MB_SIGN_NONNEGATIVE && !(v[j] >= 0)) return flag(r, MB_PARAM_NEGATIVE, j, v[j], 0, 0);
    }
    for (int j = 0; j < n; ++j)
        if (isfinite(v[j]) && fabs(v[j]) > MB_PARAM_MAX_MAGNITUDE) return flag(r, MB_PARAM_TOO_LARGE, j, v[j], 0, 0);
    for (int j = 0; j < n; ++j)
        if (k->least > 0 && v[j] < k->least) return flag(r, MB_PARAM_TOO_SMALL, j, v[j], k->least, 0);
    if (k->structure == MB_STRUCTURE_RANGE && n == 2 && !(v[0] < 0 && 0 < v[1]))
        return flag(r, MB_PARAM_RANGE_ORDER, -1, v[0], v[1], 0);
    if (k->structure == MB_STRUCTURE_INERTIA && n == 9) {
        for (int row = 0; row < 3; ++row)
            for (int col = 0; col < 3; ++col) {
                const double a = v[3 * row + col], b = v[3 * col + row];
                if (!(fabs(a - b) <= MB_PARAM_INERTIA_TOLERANCE * fabs(b)))
                    return flag(r, MB_PARAM_NOT_SYMMETRIC, 3 * row + col, a, b, 0);
            }
        double moments[3]; /* the principal moments of inertia, ascending */
        eigenvalues3(v, moments);
        if (!(moments[0] > 0)) return flag(r, MB_PARAM_NOT_POSITIVE_DEFINITE, -1, moments[0], moments[1], moments[2]);
        /* a body's principal moments J_k = sum over its mass of the squared distances to axis k: each is at most
         * the sum of the other two (equal for a plane body) */
        if (!(moments[2] <= (moments[0] + moments[1]) * (1 + MB_PARAM_INERTIA_TOLERANCE)))
            return flag(r, MB_PARAM_NOT_RIGID, -1, moments[0], moments[1], moments[2]);
    }
    return MB_PARAM_OK;
}

int mb_workspace_axis_outside(const double *p, const double x[3]) {
    for (int k = 0; k < 3; ++k)
        if (!(x[k] >= p[WORKSPACE[k]] && x[k] <= p[WORKSPACE[k] + 1])) return k;
    return -1;
}

/* Pose k of the grid over the declared workspace box checked: heave outermost (as itertools.product),
 * MB_PARAM_WORKSPACE_GRID points per axis from its low to its high end (as numpy.linspace). */
enum { GRID = MB_PARAM_WORKSPACE_GRID, GRID_POSES = GRID * GRID * GRID };

static void grid_pose(const double *p, int k, double x[3]) {
    const int step[3] = {k / (GRID * GRID), k / GRID % GRID, k % GRID};
    for (int a = 0; a < 3; ++a) {
        const double low = p[WORKSPACE[a]], high = p[WORKSPACE[a] + 1];
        x[a] = step[a] == GRID - 1 ? high : low + step[a] * ((high - low) / (GRID - 1));
    }
}

/* The geometry across keys: strokes ordered, joints apart, legs at neutral within their strokes and J
 * regular there, and over a grid of the declared workspace box the legs within their strokes and J
 * well-conditioned (plain, and with rotations as arcs at the mean leg length). */
static int check_geometry(const double *p, mb_param_report *r) {
    const double l_min = p[MB_P_GEOMETRY_LEG_LENGTH_MIN], l_max = p[MB_P_GEOMETRY_LEG_LENGTH_MAX];
    double w[MB_MAX_SZ_W + 1], l[3], J[9];
    casadi_int iw[MB_MAX_SZ_IW + 1];
    if (!(l_min < l_max)) {
        flag(r, MB_PARAM_STROKE_ORDER, 0, l_min, l_max, 0);
        return at(r, MB_P_GEOMETRY_LEG_LENGTH_MIN);
    }
    static const int JOINTS[2] = {MB_P_GEOMETRY_PLATFORM_JOINTS, MB_P_GEOMETRY_BASE_JOINTS};
    for (int s = 0; s < 2; ++s)
        for (int i = 0; i < 3; ++i)
            for (int j = i + 1; j < 3; ++j) {
                const double *a = p + JOINTS[s] + 3 * i, *b = p + JOINTS[s] + 3 * j;
                const double apart = sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                                          (a[2] - b[2]) * (a[2] - b[2]));
                if (!(apart >= MB_PARAM_MIN_JOINT_DISTANCE)) {
                    flag(r, MB_PARAM_SHARED_JOINT, 0, i + 1, j + 1, apart);
                    r->detail[3] = MB_PARAM_MIN_JOINT_DISTANCE;
                    return at(r, JOINTS[s] + 3 * j);
                }
            }
    static const double neutral[3] = {0, 0, 0}, unscaled[3] = {1, 1, 1};
    const double *arg[] = {neutral, p};
    double *res_l[] = {l}, *res_j[] = {J};
    call(MB_KERNEL_leg_lengths, arg, 2, res_l, 1, iw, w);
    for (int i = 0; i < 3; ++i)
        if (!(l[i] >= l_min && l[i] <= l_max)) {
            flag(r, MB_PARAM_NEUTRAL_OUTSIDE_STROKE, 0, i + 1, l[i], l_min);
            r->detail[3] = l_max;
            return at(r, MB_P_GEOMETRY_BASE_JOINTS + 3 * i);
        }
    call(MB_KERNEL_jacobian, arg, 2, res_j, 1, iw, w);
    const double at_neutral = condition3(J, unscaled);
    if (!(at_neutral < MB_PARAM_NEUTRAL_CONDITION)) {
        flag(r, MB_PARAM_SINGULAR_AT_NEUTRAL, 0, at_neutral, MB_PARAM_NEUTRAL_CONDITION, 0);
        return whole(r, MB_P_GEOMETRY_BASE_JOINTS);
    }
    /* rotations as arcs at the legs' mean length at neutral: joints close together need forces without
     * bound for a moment, whatever the units make of the plain condition */
    const double length = (l[0] + l[1] + l[2]) / 3, arcs[3] = {1, 1 / length, 1 / length};
    double x[3];
    const double *arg_x[] = {x, p};
    for (int k = 0; k < GRID_POSES; ++k) { /* the strokes at every pose first */
        grid_pose(p, k, x);
        call(MB_KERNEL_leg_lengths, arg_x, 2, res_l, 1, iw, w);
        if (!(l[0] >= l_min && l[1] >= l_min && l[2] >= l_min && l[0] <= l_max && l[1] <= l_max && l[2] <= l_max)) {
            flag(r, MB_PARAM_WORKSPACE_OUTSIDE_STROKE, -1, x[0], x[1], x[2]);
            for (int i = 0; i < 3; ++i) r->detail[3 + i] = l[i];
            r->detail[6] = l_min, r->detail[7] = l_max;
            return whole(r, MB_P_WORKSPACE_HEAVE);
        }
    }
    /* then J at every pose, plain; a pose where it is fine plain but not in arcs is reported only after */
    int in_arcs = -1;
    double arcs_condition = 0;
    for (int k = 0; k < GRID_POSES; ++k) {
        grid_pose(p, k, x);
        call(MB_KERNEL_jacobian, arg_x, 2, res_j, 1, iw, w);
        const double plain = condition3(J, unscaled);
        if (!(plain < MB_PARAM_WORKSPACE_CONDITION)) {
            flag(r, MB_PARAM_ILL_CONDITIONED, -1, x[0], x[1], x[2]);
            r->detail[3] = plain, r->detail[4] = MB_PARAM_WORKSPACE_CONDITION;
            return whole(r, MB_P_GEOMETRY_PLATFORM_JOINTS);
        }
        const double scaled = condition3(J, arcs);
        if (in_arcs < 0 && !(scaled < MB_PARAM_SCALED_CONDITION)) in_arcs = k, arcs_condition = scaled;
    }
    if (in_arcs >= 0) {
        grid_pose(p, in_arcs, x);
        flag(r, MB_PARAM_JOINTS_TOO_CLOSE, -1, x[0], x[1], x[2]);
        r->detail[3] = arcs_condition, r->detail[4] = MB_PARAM_SCALED_CONDITION, r->detail[5] = length;
        return whole(r, MB_P_GEOMETRY_PLATFORM_JOINTS);
    }
    return MB_PARAM_OK;
}

int mb_params_check(const double *p, mb_param_report *r) {
    for (int e = 0; e < MB_N_PARAM_ENTRIES; ++e) {
        const mb_param_entry *entry = &mb_param_layout[e];
        if (mb_param_entry_check(entry->kind, p + entry->offset, entry->rows * entry->cols, r))
            return r->element < 0 ? whole(r, entry->offset) : at(r, entry->offset + r->element);
    }
    if (check_geometry(p, r)) return r->problem;
    const int axis = mb_workspace_axis_outside(p, p + MB_P_SAFETY_PARK_POSE);
    if (axis >= 0) {
        flag(r, MB_PARAM_PARK_OUTSIDE_WORKSPACE, 0, p[MB_P_SAFETY_PARK_POSE + axis], p[WORKSPACE[axis]],
             p[WORKSPACE[axis] + 1]);
        return at(r, MB_P_SAFETY_PARK_POSE + axis);
    }
    const double pi = 3.14159265358979323846, rate = p[MB_P_CONTROL_RATE_HZ];
    const double nyquist = MB_PARAM_NYQUIST_SHARE * pi * rate, filter = MB_PARAM_FILTER_SHARE * rate;
    if (!(p[MB_P_CONTROL_NATURAL_FREQUENCY] < nyquist)) {
        flag(r, MB_PARAM_NATURAL_FREQUENCY_TOO_HIGH, 0, p[MB_P_CONTROL_NATURAL_FREQUENCY], nyquist, 0);
        return at(r, MB_P_CONTROL_NATURAL_FREQUENCY);
    }
    if (!(p[MB_P_CONTROL_FILTER_HZ] < filter)) {
        flag(r, MB_PARAM_FILTER_TOO_HIGH, 0, p[MB_P_CONTROL_FILTER_HZ], rate, filter);
        return at(r, MB_P_CONTROL_FILTER_HZ);
    }
    return MB_PARAM_OK;
}

/* the report's subject: p[index] and the key (with the element where the problem is one value's) */
static int subject(const mb_param_report *r, char *text, size_t size) {
    if (r->problem == MB_PARAM_WORKSPACE_OUTSIDE_STROKE)
        return snprintf(text, size, "p[%d..%d] workspace", MB_P_WORKSPACE_HEAVE, MB_P_WORKSPACE_PITCH + 1);
    if (r->problem == MB_PARAM_ILL_CONDITIONED || r->problem == MB_PARAM_JOINTS_TOO_CLOSE)
        return snprintf(text, size, "p[%d..%d] geometry.platform_joints, geometry.base_joints",
                        MB_P_GEOMETRY_PLATFORM_JOINTS, MB_P_GEOMETRY_BASE_JOINTS + 8);
    if (r->entry < 0) /* an entry checked alone */
        return r->element < 0 ? snprintf(text, size, "the entry") : snprintf(text, size, "its value %d", r->element);
    const mb_param_entry *e = &mb_param_layout[r->entry];
    if (r->element < 0 || e->rows * e->cols == 1) return snprintf(text, size, "p[%d] %s", r->index, e->key);
    if (e->cols == 1) return snprintf(text, size, "p[%d] %s[%d]", r->index, e->key, r->element);
    return snprintf(text, size, "p[%d] %s[%d][%d]", r->index, e->key, r->element / e->cols, r->element % e->cols);
}

void mb_params_describe(const mb_param_report *r, char *text, size_t size) {
    if (size == 0) return;
    const int n = subject(r, text, size);
    if (n < 0 || (size_t)n >= size) return;
    char *rest = text + n;
    const size_t left = size - (size_t)n;
    const double *d = r->detail;
    const int unlimited = r->entry >= 0 && mb_param_kinds[mb_param_layout[r->entry].kind].unlimited;
    switch (r->problem) {
    case MB_PARAM_OK: snprintf(rest, left, ": a platform's"); break;
    case MB_PARAM_NOT_FINITE: snprintf(rest, left, " = %g: must be finite%s", d[0], unlimited ? " or inf" : ""); break;
    case MB_PARAM_NOT_POSITIVE: snprintf(rest, left, " = %g: must be > 0", d[0]); break;
    case MB_PARAM_NEGATIVE: snprintf(rest, left, " = %g: must be >= 0", d[0]); break;
    case MB_PARAM_TOO_LARGE:
        snprintf(rest, left, " = %g: must be at most %g in magnitude (SI units)", d[0], MB_PARAM_MAX_MAGNITUDE);
        break;
    case MB_PARAM_TOO_SMALL: snprintf(rest, left, " = %g: must be at least %g (SI units)", d[0], d[1]); break;
    case MB_PARAM_RANGE_ORDER: snprintf(rest, left, " = [%g, %g]: must be [low, high] with low < 0 < high", d[0], d[1]); break;
    case MB_PARAM_NOT_SYMMETRIC:
        snprintf(rest, left, " = %g: must be symmetric, [%d][%d] is %g", d[0], r->element % 3, r->element / 3, d[1]);
        break;
    case MB_PARAM_NOT_POSITIVE_DEFINITE:
        snprintf(rest, left, ": must be positive definite, its eigenvalues are %g, %g, %g", d[0], d[1], d[2]);
        break;
    case MB_PARAM_NOT_RIGID:
        snprintf(rest, left, ": principal moments %g, %g, %g kg m^2: the largest must be at most the sum of the others "
                             "(a rigid body's)", d[0], d[1], d[2]);
        break;
    case MB_PARAM_STROKE_ORDER: snprintf(rest, left, " = %g m: must be below geometry.leg_length_max (%g m)", d[0], d[1]); break;
    case MB_PARAM_SHARED_JOINT:
        snprintf(rest, left, ": legs %.0f and %.0f share a joint (%g m apart, at least %g m): J is singular", d[0], d[1],
                 d[2], d[3]);
        break;
    case MB_PARAM_NEUTRAL_OUTSIDE_STROKE:
        snprintf(rest, left, ": leg %.0f is %g m long at neutral, outside the stroke [%g, %g] m", d[0], d[1], d[2], d[3]);
        break;
    case MB_PARAM_SINGULAR_AT_NEUTRAL:
        snprintf(rest, left, ": J = dl/dx is singular at neutral (condition %g, the limit %g)", d[0], d[1]);
        break;
    case MB_PARAM_WORKSPACE_OUTSIDE_STROKE:
        snprintf(rest, left, ": the pose z, phi, theta = %g, %g, %g needs leg lengths %g, %g, %g m, outside the stroke "
                             "[%g, %g] m", d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]);
        break;
    case MB_PARAM_ILL_CONDITIONED:
        snprintf(rest, left, ": J = dl/dx has condition %g at the workspace's pose z, phi, theta = %g, %g, %g (the "
                             "limit %g)", d[3], d[0], d[1], d[2], d[4]);
        break;
    case MB_PARAM_JOINTS_TOO_CLOSE:
        snprintf(rest, left, ": the joints are too close together for the legs' %g m: J with rotations as arcs at that "
                             "length has condition %g at z, phi, theta = %g, %g, %g (the limit %g)", d[5], d[3], d[0],
                 d[1], d[2], d[4]);
        break;
    case MB_PARAM_PARK_OUTSIDE_WORKSPACE:
        snprintf(rest, left, " = %g: outside the declared workspace [%g, %g]", d[0], d[1], d[2]);
        break;
    case MB_PARAM_NATURAL_FREQUENCY_TOO_HIGH:
        snprintf(rest, left, " = %g rad/s: must be below %g times the control rate's Nyquist frequency (%g rad/s)", d[0],
                 MB_PARAM_NYQUIST_SHARE, d[1]);
        break;
    case MB_PARAM_FILTER_TOO_HIGH:
        snprintf(rest, left, " = %g Hz: must be below %g times control.rate_hz (%g Hz)", d[0], MB_PARAM_FILTER_SHARE, d[1]);
        break;
    default: snprintf(rest, left, ": problem %d", r->problem); break;
    }
}

/* -- start ------------------------------------------------------------------------------------ */

/* The configuration mb_loop_init derives from p: the period, the governor's limits, the timers. */
typedef struct {
    double period_s;
    axis_limits limits[3];
    long settle_periods, saturation_periods;
} configuration;

static configuration configuration_of(const double *p) {
    configuration c;
    c.period_s = 1.0 / p[MB_P_CONTROL_RATE_HZ];
    for (int k = 0; k < 3; ++k) c.limits[k] = limits_of(p, k);
    c.settle_periods = (long)ceil(SETTLE_TIME / c.period_s);
    c.saturation_periods = (long)lround(p[MB_P_SAFETY_SATURATION_TIME] / c.period_s);
    return c;
}

static void configure(mb_loop *L, const double *p) {
    const configuration c = configuration_of(p);
    memcpy(L->p, p, sizeof L->p);
    L->period_s = c.period_s;
    memcpy(L->limits, c.limits, sizeof L->limits);
    L->settle_periods = c.settle_periods;
    L->saturation_periods = c.saturation_periods;
}

int mb_loop_init(mb_loop *L, const double *p, int controller, int use_filter, int stop_mask, const double l[3],
                 const double ld[3], const double *command, int on_trajectory) {
    memset(L, 0, sizeof *L);
    L->parked_period = -1;
    if (controller < MB_CONTROLLER_OPERATIONAL || controller > MB_CONTROLLER_PD) return MB_ERROR_ARGUMENT;
    if (mb_params_check(p, &L->params_check) != MB_PARAM_OK) return MB_ERROR_PARAMS; /* nothing runs on it */
    configure(L, p);
    L->controller = controller;
    L->use_filter = use_filter ? 1.0 : 0.0;
    L->stop_mask = stop_mask;
    L->hold_after_stop = 0;
    if (!all_finite(l, 3) || !all_finite(ld, 3) || !in_strokes(p, l)) return MB_ERROR_READINGS;

    /* the estimate: forward kinematics from neutral (cold start), x_hat rate = J^-1 l rate (eq. 2) */
    static const double neutral[3] = {0, 0, 0};
    double x[3], residual, J[9], xd[3];
    {
        const double *arg[] = {l, neutral, L->p};
        double *res[] = {x, &residual};
        call(MB_KERNEL_forward_kinematics, arg, 3, res, 2, L->iw, L->w);
    }
    if (!(residual <= MB_FK_TOLERANCE) || !all_finite(x, 3)) return MB_ERROR_READINGS;
    {
        const double *arg[] = {x, L->p};
        double *res[] = {J};
        call(MB_KERNEL_jacobian, arg, 2, res, 1, L->iw, L->w);
    }
    if (!solve3(J, ld, xd)) return MB_ERROR_READINGS;

    /* the governed command's start */
    mb_governor *g = &L->governor;
    double start[9] = {0};
    if (command == NULL) {
        memcpy(start, x, sizeof x);
    } else {
        if (!all_finite(command, 9)) return MB_ERROR_COMMAND;
        memcpy(start, command, sizeof start);
    }
    if (on_trajectory && mb_workspace_axis_outside(p, start) >= 0) return MB_ERROR_COMMAND;
    g->locked = 1;
    for (int k = 0; k < 3; ++k) {
        const axis_limits *lim = &L->limits[k];
        g->x[k] = mb_clamp(start[k], lim->low, lim->high);
        g->xd[k] = mb_clamp(start[3 + k], -lim->v, lim->v);
        g->xdd[k] = mb_clamp(start[6 + k], -lim->a, lim->a);
        if (!viable(g->x[k], g->xd[k], g->xdd[k], lim)) g->xdd[k] = 0;
        while (!viable(g->x[k], g->xd[k], g->xdd[k], lim) && fabs(g->xd[k]) > 1e-12) g->xd[k] /= 2;
        if (!viable(g->x[k], g->xd[k], g->xdd[k], lim)) g->xd[k] = 0;
        if (g->x[k] != start[k] || g->xd[k] != start[3 + k] || g->xdd[k] != start[6 + k]) g->locked = 0;
        L->last_command[k] = g->x[k];
    }

    /* the controller state: estimate, reference at k - 1 and the filters (at rest on it, or on its
     * derivatives), i* at k - 1 from the inverse dynamics */
    double reference[9], *cs = L->cstate;
    mb_loop_command(L, reference);
    if (!on_trajectory) memset(reference + 3, 0, 6 * sizeof(double));
    memcpy(cs + MB_CSTATE_X_HAT, x, sizeof x);
    memcpy(cs + MB_CSTATE_XD_HAT, xd, sizeof xd);
    if (controller == MB_CONTROLLER_OPERATIONAL) {
        memcpy(cs + MB_CSTATE_REFERENCE, reference, 3 * sizeof(double));
        memcpy(cs + MB_CSTATE_FILTERED_RATE, reference + 3, 3 * sizeof(double));
        memcpy(cs + MB_CSTATE_FILTERED_ACCELERATION, reference + 6, 3 * sizeof(double));
    } else { /* joint space: the command's leg lengths and their derivatives */
        double Jc[9], jdot[3];
        {
            const double *arg[] = {reference, L->p};
            double *res[] = {cs + MB_CSTATE_REFERENCE};
            call(MB_KERNEL_leg_lengths, arg, 2, res, 1, L->iw, L->w);
            double *res_j[] = {Jc};
            call(MB_KERNEL_jacobian, arg, 2, res_j, 1, L->iw, L->w);
            const double *arg_r[] = {reference, reference + 3, L->p};
            double *res_r[] = {jdot};
            call(MB_KERNEL_jacobian_rate, arg_r, 3, res_r, 1, L->iw, L->w);
        }
        for (int r = 0; r < 3; ++r) {
            double rate = 0, acc = on_trajectory ? jdot[r] : 0;
            for (int c = 0; c < 3; ++c) rate += Jc[3 * r + c] * reference[3 + c], acc += Jc[3 * r + c] * reference[6 + c];
            cs[MB_CSTATE_FILTERED_RATE + r] = rate;
            cs[MB_CSTATE_FILTERED_ACCELERATION + r] = acc;
        }
    }
    {
        double v[3];
        const double *arg[] = {x, xd, reference + 6, L->p};
        double *res[] = {cs + MB_CSTATE_CURRENT, v};
        call(MB_KERNEL_motor_inverse_dynamics, arg, 4, res, 2, L->iw, L->w);
    }
    if (!all_finite(cs, MB_CONTROLLER_STATE_SIZE)) return MB_ERROR_READINGS;
    memcpy(L->last_l, l, sizeof L->last_l);
    memcpy(L->last_ld, ld, sizeof L->last_ld);
    memcpy(L->previous_command, L->governor.x, sizeof L->previous_command);
    L->mode = MB_MODE_RUN;
    return MB_OK;
}

static int flag01(int value) { return value == 0 || value == 1; }

int mb_loop_check(const mb_loop *L) {
    mb_param_report report;
    if (mb_params_check(L->p, &report) != MB_PARAM_OK) return MB_ERROR_PARAMS;
    const configuration c = configuration_of(L->p);
    if (!(c.period_s == L->period_s) || memcmp(c.limits, L->limits, sizeof L->limits) != 0 ||
        c.settle_periods != L->settle_periods || c.saturation_periods != L->saturation_periods)
        return MB_ERROR_ARGUMENT;
    int known = 0; /* every status bit libmb sets */
#define MB_KNOWN_BIT(NAME, name, bit) known |= bit;
    MB_STATUS_BITS(MB_KNOWN_BIT)
#undef MB_KNOWN_BIT
    const mb_governor *g = &L->governor;
    if (L->controller < MB_CONTROLLER_OPERATIONAL || L->controller > MB_CONTROLLER_PD ||
        !(L->use_filter == 0 || L->use_filter == 1) || (L->stop_mask & ~known) || !flag01(L->hold_after_stop) ||
        !flag01(L->ungoverned) || L->mode < MB_MODE_RUN || L->mode > MB_MODE_PARKED || (L->lost_legs & ~7) ||
        !flag01(L->stop_trusted) || !flag01(g->locked) || (L->status & ~known) || (L->fault & ~known) ||
        L->saturated < 0 || L->trusted < 0 || L->period < 0 || L->fault_period < 0 || L->fault_period > L->period ||
        L->parked_period < -1 || L->parked_period > L->period)
        return MB_ERROR_ARGUMENT;
    double info[MB_INFO_SIZE]; /* the FK residual may be inf: the kernel reports its failure there */
    memcpy(info, L->info, sizeof info);
    info[MB_INFO_FK_RESIDUAL] = 0;
    if (!all_finite(L->cstate, MB_CONTROLLER_STATE_SIZE) || !all_finite(info, MB_INFO_SIZE) || !all_finite(g->x, 3) ||
        !all_finite(g->xd, 3) || !all_finite(g->xdd, 3) || !all_finite(g->target, 3) || !all_finite(L->last_command, 3) ||
        !all_finite(L->last_l, 3) || !all_finite(L->last_ld, 3) || !all_finite(L->previous_command, 3) ||
        !all_finite(L->offset, 3))
        return MB_ERROR_READINGS;
    /* the governed command inside the workspace and [safety], as mb_loop_step keeps it (to rounding) */
    for (int k = 0; !L->ungoverned && k < 3; ++k) {
        const axis_limits *lim = &L->limits[k];
        const double tolerance = 1 + 1e-9;
        if (mb_workspace_axis_outside(L->p, g->x) >= 0 || mb_workspace_axis_outside(L->p, g->target) >= 0 ||
            !(fabs(g->xd[k]) <= lim->v * tolerance) || !(fabs(g->xdd[k]) <= lim->a * tolerance))
            return MB_ERROR_COMMAND;
    }
    return MB_OK;
}

int mb_plant_check(const mb_plant *plant) {
    mb_param_report report;
    if (mb_params_check(plant->p, &report) != MB_PARAM_OK) return MB_ERROR_PARAMS;
    if (plant->substeps < 1 || plant->substeps > MB_PARAM_MAX_COUNT) return MB_ERROR_ARGUMENT;
    return all_finite(plant->state, MB_STATE_SIZE) ? MB_OK : MB_ERROR_READINGS;
}

/* -- one period --------------------------------------------------------------------------------- */

/* The command's leg lengths and rates (9: l, ld, and the lengths at the previous governed pose). */
static void command_legs(mb_loop *L, const double governed[9], double lc[3], double ldc[3]) {
    double J[9];
    const double *arg[] = {governed, L->p};
    double *res[] = {lc};
    call(MB_KERNEL_leg_lengths, arg, 2, res, 1, L->iw, L->w);
    double *res_j[] = {J};
    call(MB_KERNEL_jacobian, arg, 2, res_j, 1, L->iw, L->w);
    for (int r = 0; r < 3; ++r) ldc[r] = J[3 * r] * governed[3] + J[3 * r + 1] * governed[4] + J[3 * r + 2] * governed[5];
}

/* A lost reading replaced: the governed command's leg, plus the tracking error that leg had at its
 * last good reading (held), at the command's rate. For a short loss this is the dead-reckoned
 * reading; for a long one it keeps the controller steering the other legs along the command. */
static void substitute(mb_loop *L, int leg, const double governed[9], double l[3], double ld[3]) {
    double lc[3], ldc[3];
    if (!(L->lost_legs & (1 << leg))) { /* just lost: the tracking error at the last good reading */
        double previous[9] = {0}, lp[3], ldp[3];
        memcpy(previous, L->previous_command, sizeof L->previous_command);
        command_legs(L, previous, lp, ldp);
        L->offset[leg] = L->last_l[leg] - lp[leg];
        L->lost_legs |= 1 << leg;
    }
    command_legs(L, governed, lc, ldc);
    l[leg] = lc[leg] + L->offset[leg];
    ld[leg] = ldc[leg];
}

int mb_loop_step(mb_loop *L, const double l_in[3], const double ld_in[3], const double command[9], double v[3]) {
    const double T = L->period_s;
    double l[3], ld[3], info[MB_INFO_SIZE], next[MB_CONTROLLER_STATE_SIZE], governed[9];
    int status = govern(L, command);
    mb_loop_command(L, governed);
    for (int j = 0; j < 3; ++j) { /* never hand a NaN to the controller */
        l[j] = l_in[j];
        ld[j] = ld_in[j];
        if (!isfinite(l[j]) || !isfinite(ld[j])) {
            substitute(L, j, governed, l, ld);
            status |= MB_STATUS_SENSOR_FAULT;
        }
    }

    const int controller = CONTROLLER_KERNELS[L->controller];
    const double *arg[] = {l, ld, governed, &L->use_filter, L->cstate, L->p};
    double *res[] = {v, next, info};
    call(controller, arg, 6, res, 3, L->iw, L->w);
    if ((int)info[MB_INFO_STATUS] & MB_STATUS_FK_FAILED) {
        /* the warm start lost the pose: full Newton iterations from the prediction */
        double guess[3], pose[3], residual;
        for (int j = 0; j < 3; ++j) guess[j] = L->cstate[MB_CSTATE_X_HAT + j] + T * L->cstate[MB_CSTATE_XD_HAT + j];
        const double *fk_arg[] = {l, guess, L->p};
        double *fk_res[] = {pose, &residual};
        call(MB_KERNEL_forward_kinematics, fk_arg, 3, fk_res, 2, L->iw, L->w);
        if (!(status & MB_STATUS_SENSOR_FAULT) && residual <= MB_FK_TOLERANCE && in_strokes(L->p, l)) {
            /* found: restart the estimate there */
            for (int j = 0; j < 3; ++j) L->cstate[MB_CSTATE_X_HAT + j] = pose[j] - T * L->cstate[MB_CSTATE_XD_HAT + j];
        } else { /* readings no pose has: which leg is wrong is unknown; replace them all */
            for (int j = 0; j < 3; ++j) substitute(L, j, governed, l, ld);
            status |= MB_STATUS_SENSOR_FAULT | MB_STATUS_FK_FAILED;
        }
        call(controller, arg, 6, res, 3, L->iw, L->w); /* the period again */
    }
    if (!(status & MB_STATUS_SENSOR_FAULT)) L->lost_legs = 0;
    memcpy(L->last_l, l, sizeof l); /* good readings, or their substitutes */
    memcpy(L->last_ld, ld, sizeof ld);
    memcpy(L->previous_command, governed, sizeof L->previous_command);
    memcpy(L->cstate, next, sizeof next);
    memcpy(L->info, info, sizeof info);
    status |= (int)info[MB_INFO_STATUS];

    L->saturated = (status & (MB_STATUS_VOLTAGE_LIMITED | MB_STATUS_CURRENT_LIMITED)) ? L->saturated + 1 : 0;
    if (L->saturated > L->saturation_periods) status |= MB_STATUS_SATURATION_FAULT;
    L->trusted = (status & (MB_STATUS_SENSOR_FAULT | MB_STATUS_FK_FAILED)) ? 0 : L->trusted + 1;
    if (L->mode == MB_MODE_RUN && (status & L->stop_mask)) begin_stop(L, status & L->stop_mask);
    if (L->mode != MB_MODE_RUN && L->trusted == 0) L->stop_trusted = 0;

    /* parked: the governed command at rest on its target, the platform at rest inside the
     * workspace, on readings trusted for SETTLE_TIME */
    if (L->mode == MB_MODE_PARKING || L->mode == MB_MODE_PARKED) {
        int rest = L->trusted >= L->settle_periods;
        for (int k = 0; k < 3; ++k) {
            double x = L->info[MB_INFO_X_HAT + k];
            rest &= L->governor.x[k] == L->governor.target[k] && L->governor.xd[k] == 0 && L->governor.xdd[k] == 0;
            rest &= fabs(L->info[MB_INFO_XD_HAT + k]) <= REST_RATE && x >= L->p[WORKSPACE[k]] &&
                    x <= L->p[WORKSPACE[k] + 1];
        }
        L->mode = rest ? MB_MODE_PARKED : MB_MODE_PARKING;
        if (rest && L->parked_period < 0) L->parked_period = L->period;
    }
    static const int MODE_BITS[] = {0, MB_STATUS_STOPPING, MB_STATUS_PARKING, MB_STATUS_PARKED};
    status |= MODE_BITS[L->mode];
    L->info[MB_INFO_STATUS] = status;
    L->status = status;
    L->period += 1;
    return status;
}

/* -- the simulated plant --------------------------------------------------------------------------- */

void mb_plant_sensors(mb_plant *plant, double l[3], double ld[3]) {
    const double *arg[] = {plant->state, plant->p};
    double *res[] = {l, ld};
    call(MB_KERNEL_leg_sensors, arg, 2, res, 2, plant->iw, plant->w);
}

void mb_plant_advance(mb_plant *plant, const double v[3], double period, double force[3]) {
    const double h = period / plant->substeps;
    double stepped[MB_STATE_SIZE], scratch[3];
    for (int s = 0; s < plant->substeps; ++s) {
        const double *arg[] = {plant->state, v, &h, plant->p};
        double *res[] = {stepped, (s == 0 && force != NULL) ? force : scratch};
        call(MB_KERNEL_plant_step, arg, 4, res, 2, plant->iw, plant->w);
        memcpy(plant->state, stepped, sizeof stepped);
    }
}

static void record(double *rows, long k, const double *values, int width) {
    if (rows != NULL) memcpy(rows + (size_t)k * (size_t)width, values, sizeof(double) * (size_t)width);
}

long mb_run(mb_loop *L, mb_plant *plant, long n, const double *commands, long rows, const double *sensor_faults,
            long park_at, int until_settled, long every, mb_trace out, long *recorded) {
    const double T = L->period_s;
    double l[3], ld[3], v[3], force[3], governed[9];
    for (long k = 0; k < n; ++k) {
        if (k == park_at) mb_loop_park(L);
        if (until_settled && (L->mode == MB_MODE_RUN || L->mode == MB_MODE_PARKED)) return k;
        mb_plant_sensors(plant, l, ld);
        if (sensor_faults != NULL)
            for (int j = 0; j < 3; ++j) {
                l[j] += sensor_faults[6 * k + j];
                ld[j] += sensor_faults[6 * k + 3 + j];
            }
        const int keep = every <= 1 || L->period % every == 0;
        const long row = *recorded;
        const double *command = commands + 9 * (k < rows ? k : rows - 1);
        if (keep) {
            const double time = (double)L->period / L->p[MB_P_CONTROL_RATE_HZ];
            record(out.state, row, plant->state, MB_STATE_SIZE);
            record(out.raw, row, command, 3);
            record(out.time, row, &time, 1);
        }
        mb_loop_step(L, l, ld, command, v);
        mb_plant_advance(plant, v, T, keep ? force : NULL);
        if (keep) {
            mb_loop_command(L, governed);
            record(out.voltage, row, v, 3);
            record(out.lengths, row, L->last_l, 3);
            record(out.rates, row, L->last_ld, 3);
            record(out.info, row, L->info, MB_INFO_SIZE);
            record(out.command, row, governed, 9);
            record(out.force, row, force, 3);
            *recorded = row + 1;
        }
        if (!all_finite(plant->state, MB_STATE_SIZE)) return -1 - k;
    }
    return n;
}
