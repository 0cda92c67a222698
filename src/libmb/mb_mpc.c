/* mb_mpc: ADMM on a condensed dense QP with a fixed factor, and the receding-horizon step around it (mb_mpc.h). */
#define _POSIX_C_SOURCE 199309L
#include "mb_mpc.h"
#include "mb_motion.h"

#include <math.h>
#include <string.h>
#include <time.h>

/* y = G u: the axis' recursion x_(i+1) = A x_i + b u_i from x_0 = 0, whose first nout states are the constrained
 * outputs, then the jerks (mb_mpc.h). nx is a parameter so that each call below with a constant compiles to
 * unrolled loops, the state in registers (the recursion with a run-time nx is twice as slow). */
static inline void recursion(const mb_mpc_qp *qp, const double *u, double *y, const int nx, const int nout) {
    const int n = qp->n;
    const double *A = qp->A, *b = qp->b;
    double x[MB_MPC_MAX_STATE] = {0.0}, next[MB_MPC_MAX_STATE];
    for (int i = 0; i < n; ++i) {
        for (int r = 0; r < nx; ++r) {
            double acc = b[r] * u[i];
            for (int q = 0; q < nx; ++q) acc += A[r * nx + q] * x[q];
            next[r] = acc;
        }
        for (int r = 0; r < nx; ++r) x[r] = next[r];
        for (int k = 0; k < nout; ++k) y[k * n + i] = x[k];
        y[nout * n + i] = u[i];
    }
}

/* y += G^T w: the adjoint recursion backwards over the horizon, l_j = A^T l_(j+1) + (w_j over the outputs),
 * (G^T w)_j = b^T l_j + w_u,j (mb_mpc.h) */
static inline void adjoint(const mb_mpc_qp *qp, const double *w, double *y, const int nx, const int nout) {
    const int n = qp->n;
    const double *A = qp->A, *b = qp->b;
    double l[MB_MPC_MAX_STATE] = {0.0}, next[MB_MPC_MAX_STATE];
    for (int j = n - 1; j >= 0; --j) {
        for (int r = 0; r < nx; ++r) {
            double acc = r < nout ? w[r * n + j] : 0.0;
            for (int q = 0; q < nx; ++q) acc += A[q * nx + r] * l[q];
            next[r] = acc;
        }
        double acc = w[nout * n + j];
        for (int r = 0; r < nx; ++r) {
            l[r] = next[r];
            acc += b[r] * l[r];
        }
        y[j] += acc;
    }
}

/* the axes' recursions with constant sizes: the triple integrator (heave), with the canal's three states (roll, pitch) */
void mb_mpc_g_matvec(const mb_mpc_qp *qp, const double *u, double *y) {
    if (qp->nx == 3 && qp->nout == 3)
        recursion(qp, u, y, 3, 3);
    else if (qp->nx == 6 && qp->nout == 4)
        recursion(qp, u, y, 6, 4);
    else
        recursion(qp, u, y, qp->nx, qp->nout);
}

static void g_matvec_t_add(const mb_mpc_qp *qp, const double *w, double *y) {
    if (qp->nx == 3 && qp->nout == 3)
        adjoint(qp, w, y, 3, 3);
    else if (qp->nx == 6 && qp->nout == 4)
        adjoint(qp, w, y, 6, 4);
    else
        adjoint(qp, w, y, qp->nx, qp->nout);
}

int mb_mpc_solve(const mb_mpc_qp *qp, const double *s, const double *r, double *u, double *z, double *y,
                 double *work, mb_mpc_info *info) {
    const int n = qp->n, m = qp->m;
    double *q = work;          /* n */
    double *rhs = work + n;    /* n */
    double *lo = work + 2 * n; /* m: the bounds less the free response; the upper bounds in place of Gu later */
    double *gu = lo + m;       /* m */
    const double *rho = qp->rho, sigma = qp->sigma, alpha = qp->alpha;
    int k, i, status = MB_MPC_FAILED;
    double primal = INFINITY, dual = INFINITY;
    if (qp->nx < 1 || qp->nx > MB_MPC_MAX_STATE || qp->nout < 1 || qp->nout > qp->nx || m != (qp->nout + 1) * n) {
        /* a QP of another shape than mb_mpc.h's: the recursion's buffers do not hold it, so nothing is read */
        if (info) *info = (mb_mpc_info){MB_MPC_FAILED, 0, INFINITY, INFINITY, INFINITY};
        return MB_MPC_FAILED;
    }

    mb_matvec(qp->Fx, n, qp->ns, s, q);
    mb_matvec_add(qp->Fr, n, qp->nr, r, q);
    mb_matvec(qp->Gx, m, qp->ns, s, gu); /* the free response of the constrained quantities */
    for (i = 0; i < m; ++i) lo[i] = qp->lo[i] - gu[i];
    /* the upper bounds hi - Gx s are formed on the fly: hi[i] - (qp->lo[i] - lo[i]) */

    for (k = 1; k <= qp->max_iter; ++k) {
        /* u~ = Minv (sigma u - q + G^T (rho z - y)) */
        for (i = 0; i < n; ++i) rhs[i] = sigma * u[i] - q[i];
        for (i = 0; i < m; ++i) gu[i] = rho[i] * z[i] - y[i];
        g_matvec_t_add(qp, gu, rhs);
        mb_matvec(qp->Minv, n, n, rhs, gu); /* gu holds u~ for now (n <= m, mb_mpc.h) */
        for (i = 0; i < n; ++i) rhs[i] = gu[i];
        for (i = 0; i < n; ++i) u[i] = alpha * rhs[i] + (1.0 - alpha) * u[i];
        mb_mpc_g_matvec(qp, rhs, gu); /* z~ = G u~ */
        for (i = 0; i < m; ++i) {
            const double free = qp->lo[i] - lo[i];
            const double relaxed = alpha * gu[i] + (1.0 - alpha) * z[i];
            const double znew = mb_clamp(relaxed + y[i] / rho[i], lo[i], qp->hi[i] - free);
            y[i] += rho[i] * (relaxed - znew);
            z[i] = znew;
        }
        if (k % 5 == 0 || k == qp->max_iter) {
            /* residuals at the current u: primal ||G u - z||, dual ||H u + q + G^T y|| */
            mb_mpc_g_matvec(qp, u, gu);
            primal = 0.0;
            for (i = 0; i < m; ++i) {
                const double d = fabs(gu[i] - z[i]);
                if (d > primal || d != d) primal = d;
            }
            mb_matvec(qp->H, n, n, u, rhs);
            for (i = 0; i < n; ++i) rhs[i] += q[i];
            g_matvec_t_add(qp, y, rhs);
            dual = 0.0;
            for (i = 0; i < n; ++i) {
                const double d = fabs(rhs[i]);
                if (d > dual || d != d) dual = d;
            }
            if (!(primal == primal) || !(dual == dual)) break;
            if (primal < qp->eps && dual < qp->eps) {
                status = MB_MPC_SOLVED;
                break;
            }
        }
    }
    if (k > qp->max_iter) k = qp->max_iter;
    /* the violation of the bounds by the iterate actually used */
    mb_mpc_g_matvec(qp, u, gu);
    double violation = 0.0;
    int finite = 1;
    for (i = 0; i < n; ++i)
        if (!isfinite(u[i])) finite = 0;
    for (i = 0; i < m; ++i) {
        const double free = qp->lo[i] - lo[i];
        const double v = fmax(lo[i] - gu[i], gu[i] - (qp->hi[i] - free));
        const int output = i / n; /* the row's output block (nout: the jerks) */
        const int hard = output < qp->hard || output == qp->nout;
        if (v > violation && hard && (qp->block <= 0 || i % qp->block < qp->checked)) violation = v;
        if (!isfinite(gu[i])) finite = 0;
    }
    if (!finite)
        status = MB_MPC_FAILED;
    else if (status != MB_MPC_SOLVED)
        status = violation <= qp->accept ? MB_MPC_INACCURATE : MB_MPC_FAILED;
    if (info) {
        info->status = status;
        info->iterations = k;
        info->primal = primal;
        info->dual = dual;
        info->violation = finite ? violation : INFINITY;
    }
    return status;
}

/* -- the receding-horizon step (motionbase.studies.mpc.MpcStepper; docs/cueing.md) ------------------------------ */

static double seconds_of(clockid_t clock) {
    struct timespec t;
    clock_gettime(clock, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* Python's max(a, b) and min(a, b): the first unless the second is strictly beyond it */
static double first_max(double a, double b) { return b > a ? b : a; }
static double first_min(double a, double b) { return b < a ? b : a; }

/* y = A x + b u, A rows x cols */
static void affine(const double *A, int rows, int cols, const double *x, const double *b, double u, double *y) {
    for (int i = 0; i < rows; ++i) y[i] = mb_dot(A + (long)i * cols, x, cols) + b[i] * u;
}


long mb_mpc_stepper_work(const mb_mpc_stepper *st) {
    const long N = st->axis[0].qp.n;
    long total = 0, largest = 0;
    for (int a = 0; a < MB_MPC_AXES; ++a) {
        const mb_mpc_axis *ax = &st->axis[a];
        const long m = ax->qp.m;
        total += 2 * ax->ns + N + m + m + (2 * N + 2 * m) + N; /* s, before, u, z, y, the solve's work, plan */
        if (ax->ns > largest) largest = ax->ns;
        for (int ch = 0; ch < ax->channels; ++ch) {
            total += ax->vehicle[ch].n;
            if (ax->vehicle[ch].n > largest) largest = ax->vehicle[ch].n;
        }
    }
    total += 2 * st->axis[MB_MPC_HEAVE].vehicle[0].n; /* the drop's otolith, now and at the step's start */
    total += MB_MPC_CHANNELS * N + 9 * (N + 1) + 3 * N + largest; /* r, pva, jerks, drop, drop_perceived, scratch */
    return total;
}

void mb_mpc_stepper_init(mb_mpc_stepper *st, double *work) {
    const int N = st->axis[0].qp.n;
    double *w = work;
    memset(work, 0, (size_t)mb_mpc_stepper_work(st) * sizeof(double));
    for (int a = 0; a < MB_MPC_AXES; ++a) {
        mb_mpc_axis *ax = &st->axis[a];
        const int m = ax->qp.m;
        st->s[a] = w, w += ax->ns;
        st->before[a] = w, w += ax->ns;
        for (int ch = 0; ch < ax->channels; ++ch) st->vehicle[a][ch] = w, w += ax->vehicle[ch].n;
        for (int ch = ax->channels; ch < MB_MPC_CHANNELS; ++ch) st->vehicle[a][ch] = NULL;
        st->u[a] = w, w += N;
        st->z[a] = w, w += m;
        st->y[a] = w, w += m;
        st->solve_work[a] = w, w += 2 * N + 2 * m;
        st->plan[a] = w, w += N;
    }
    const int no = st->axis[MB_MPC_HEAVE].vehicle[0].n;
    st->drop_state = w, w += no;
    st->drop_before = w, w += no;
    st->r = w, w += MB_MPC_CHANNELS * N;
    st->pva = w, w += 9 * (N + 1);
    st->jerks = w, w += N;
    st->drop = w, w += N;
    st->drop_perceived = w, w += N;
    st->scratch = w;
}

/* 3 x 3 row-major products: c = a b, c = a b s (a scalar) */
static void mul3(const double *a, const double *b, double s, double *c) {
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) c[3 * i + j] = (a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j]) * s;
}

/* the rotation about axis (0: x, 1: y) by angle, and its skew generator S (dR/dangle = R S): perception._axis_rotation */
static void axis_rotation(int axis, double angle, double *R, double *S) {
    const int i = axis == 0 ? 1 : 2, j = axis == 0 ? 2 : 0;
    const double c = cos(angle), s = sin(angle);
    memset(R, 0, 9 * sizeof(double));
    memset(S, 0, 9 * sizeof(double));
    R[3 * axis + axis] = 1.0;
    R[3 * i + i] = c, R[3 * i + j] = -s, R[3 * j + i] = s, R[3 * j + j] = c;
    S[3 * i + j] = -1.0, S[3 * j + i] = 1.0;
}

/* the second derivative of one axis' rotation, R (S² rate² + S acceleration); and its first, R S rate */
static void axis_derivatives(const double *R, const double *S, double rate, double acceleration, double *R_d,
                             double *R_dd) {
    double SS[9], inner[9];
    mul3(S, S, 1.0, SS);
    for (int k = 0; k < 9; ++k) inner[k] = SS[k] * pow(rate, 2) + S[k] * acceleration;
    mul3(R, inner, 1.0, R_dd);
    mul3(R, S, rate, R_d);
}

double mb_mpc_tilt_fz(const mb_mpc_stepper *st, const double *pva) {
    const double *roll = pva + 3 * MB_MPC_ROLL, *pitch = pva + 3 * MB_MPC_PITCH, *h = st->head;
    double Rx[9], Sx[9], Ry[9], Sy[9], Rx_d[9], Rx_dd[9], Ry_d[9], Ry_dd[9], R[9], R_dd[9], t0[9], t1[9], t2[9];
    axis_rotation(0, roll[0], Rx, Sx);
    axis_rotation(1, pitch[0], Ry, Sy);
    axis_derivatives(Rx, Sx, roll[1], roll[2], Rx_d, Rx_dd);
    axis_derivatives(Ry, Sy, pitch[1], pitch[2], Ry_d, Ry_dd);
    mul3(Ry, Rx, 1.0, R);
    /* R̈ = R̈y Rx + 2 Ṙy Ṙx + Ry R̈x */
    mul3(Ry_dd, Rx, 1.0, t0);
    double Ry_d2[9];
    for (int k = 0; k < 9; ++k) Ry_d2[k] = 2.0 * Ry_d[k];
    mul3(Ry_d2, Rx_d, 1.0, t1);
    mul3(Ry, Rx_dd, 1.0, t2);
    for (int k = 0; k < 9; ++k) R_dd[k] = t0[k] + t1[k] + t2[k];
    double r_dd[3];
    for (int i = 0; i < 3; ++i) r_dd[i] = R_dd[3 * i] * h[0] + R_dd[3 * i + 1] * h[1] + R_dd[3 * i + 2] * h[2];
    r_dd[2] -= st->gravity; /* the specific force r̈ − g, g pointing down (+z); the heave at rest */
    return R[2] * r_dd[0] + R[5] * r_dd[1] + R[8] * r_dd[2]; /* (Rᵀ (r̈ − g))_z */
}

/* the state (3 axes x 3: pose, rate, acceleration) now */
static void state_now(const mb_mpc_stepper *st, double *pva) {
    for (int a = 0; a < MB_MPC_AXES; ++a) memcpy(pva + 3 * a, st->s[a], 3 * sizeof(double));
}

/* the tilts' f_z drop over this step, at its end, into the heave's otolith on it (from its state at from) */
static void advance_drop(mb_mpc_stepper *st, const double *from) {
    if (!st->tilt_drop) return;
    const mb_mpc_channel *o = &st->axis[MB_MPC_HEAVE].vehicle[0];
    double pva[9];
    state_now(st, pva);
    affine(o->ad, o->n, o->n, from, o->bd, mb_mpc_tilt_fz(st, pva) - st->drop0, st->drop_state);
}

void mb_mpc_stepper_start(mb_mpc_stepper *st, double f0, const double *s0, const double *vehicle0) {
    const int N = st->axis[0].qp.n;
    st->f0 = f0;
    st->k = 0;
    for (int a = 0; a < MB_MPC_AXES; ++a) {
        mb_mpc_axis *ax = &st->axis[a];
        const int m = ax->qp.m;
        memcpy(st->s[a], s0, (size_t)ax->ns * sizeof(double));
        memcpy(st->before[a], s0, (size_t)ax->ns * sizeof(double));
        s0 += ax->ns;
        for (int ch = 0; ch < ax->channels; ++ch) {
            memcpy(st->vehicle[a][ch], vehicle0, (size_t)ax->vehicle[ch].n * sizeof(double));
            vehicle0 += ax->vehicle[ch].n;
        }
        memset(st->u[a], 0, (size_t)N * sizeof(double));
        memset(st->z[a], 0, (size_t)m * sizeof(double));
        memset(st->y[a], 0, (size_t)m * sizeof(double));
        st->plan_at[a] = st->plan_len[a] = 0;
    }
    const int no = st->axis[MB_MPC_HEAVE].vehicle[0].n;
    memset(st->drop_state, 0, (size_t)no * sizeof(double));
    memset(st->drop_before, 0, (size_t)no * sizeof(double));
    double pva[9];
    state_now(st, pva);
    st->drop0 = mb_mpc_tilt_fz(st, pva); /* the f_z at the head of the start's tilts: the pilot adapted to it */
}

/* The jerk clipped to what keeps the next step inside the bounds, whatever the solver's accuracy
 * (tests/mpc_reference.py's safe, the step's Python reference):
 * the jerk and the next acceleration within their bounds; the next rate, and its peak inside the step after;
 * the pose with room to stop at half the acceleration bound, |p + v |v| / A|, by bisection (monotone in j).
 * Where the intervals do not meet, the acceleration's wins (a braking jerk). */
static double ahead(double p, double v, double a, double j, double dt, double A) {
    mb_constant_jerk(&p, &v, &a, j, dt);
    return p + v * fabs(v) / A;
}

static double clip(double j, double low, double high) {
    /* numpy.clip, min(max(j, low), high), as the reference's: mb_clamp but where the window is empty (high then,
     * mb_clamp's low below it), which only an acceleration beyond A + J dt makes */
    const double lifted = j < low ? low : j;
    return lifted > high ? high : lifted;
}

static double safe_jerk(const mb_mpc_axis *ax, const double *s, double j, double dt) {
    const double P = ax->bound[0], V = ax->bound[1], A = ax->bound[2], J = ax->bound[3];
    const double p = s[0], v = s[1], a = s[2], dt2 = pow(dt, 2);
    double low, high;
    mb_jerk_window(a, dt, J, A, &low, &high);
    const double brake_low = low, brake_high = high;
    low = first_max(low, (-V - v - a * dt) / (dt2 / 2)), high = first_min(high, (V - v - a * dt) / (dt2 / 2));
    low = first_max(low, (-V - v - 1.5 * a * dt) / dt2), high = first_min(high, (V - v - 1.5 * a * dt) / dt2);
    if (!(low <= high)) return clip(j, brake_low, brake_high);
    if (ahead(p, v, a, high, dt, A) > P) {
        double lo = low, hi = high;
        for (int k = 0; k < 40; ++k) {
            const double mid = 0.5 * (lo + hi);
            if (ahead(p, v, a, mid, dt, A) <= P)
                lo = mid;
            else
                hi = mid;
        }
        high = first_max(lo, low);
    }
    if (ahead(p, v, a, low, dt, A) < -P) {
        double lo = low, hi = high;
        for (int k = 0; k < 40; ++k) {
            const double mid = 0.5 * (lo + hi);
            if (ahead(p, v, a, mid, dt, A) >= -P)
                hi = mid;
            else
                lo = mid;
        }
        low = first_min(hi, high);
    }
    return clip(j, low, high);
}

/* the axis' pose, rate, acceleration (N + 1) from s along the jerk j, then its plan, then none, into the column
 * of pva (MpcStepper._predict): the exact cubic of each step's jerk (the axis' own triple integrator) */
static void predict(mb_mpc_stepper *st, int a, double j) {
    const int N = st->axis[a].qp.n;
    st->jerks[0] = j;
    for (int i = 1; i < N; ++i) st->jerks[i] = i - 1 < st->plan_len[a] ? st->plan[a][st->plan_at[a] + i - 1] : 0.0;
    double *row = st->pva + 3 * a;
    memcpy(row, st->before[a], 3 * sizeof(double));
    for (int i = 0; i < N; ++i, row += 9) {
        memcpy(row + 9, row, 3 * sizeof(double));
        mb_constant_jerk(&row[9], &row[10], &row[11], st->jerks[i], st->dt);
    }
}

/* Axis a's state at the step's end, from its start by the jerk j: the pose, rate and acceleration the exact cubic
 * (mb_constant_jerk: the command the live runner applies, and MpcCommand's), the perception's states by their rows
 * of the model's Ad, Bd (whose first three rows are that cubic, to the rounding of its matrix exponential). */
static void advance_axis(mb_mpc_stepper *st, int a, double j) {
    const mb_mpc_axis *ax = &st->axis[a];
    const double *from = st->before[a];
    double *s = st->s[a];
    affine(ax->Ad + 3L * ax->ns, ax->ns - 3, ax->ns, from, ax->Bd + 3, j, s + 3);
    memcpy(s, from, 3 * sizeof(double));
    mb_constant_jerk(&s[0], &s[1], &s[2], j, st->dt);
}

/* (N): the heave's otolith output over the horizon of the tilts' planned f_z change (MpcStepper._drop_perceived):
 * two tilts at once lower f_z at the head by g (1 − cos φ cos θ), which the per-axis linear model does not see */
static void drop_perceived(mb_mpc_stepper *st) {
    const mb_mpc_channel *o = &st->axis[MB_MPC_HEAVE].vehicle[0];
    const int N = st->axis[MB_MPC_HEAVE].qp.n;
    for (int i = 0; i < N; ++i) st->drop[i] = mb_mpc_tilt_fz(st, st->pva + 9 * (i + 1)) - st->drop0;
    mb_matvec(o->hold_x, N, o->n, st->drop_state, st->drop_perceived); /* the free response, then the forced */
    mb_matvec_add(st->forced, N, N, st->drop, st->drop_perceived);
}

/* the reference of one axis' solve: the vehicle's perceived signals over the horizon, held or previewed */
static void reference(mb_mpc_stepper *st, int a, const double *u_in, const double *future) {
    const mb_mpc_axis *ax = &st->axis[a];
    const int N = ax->qp.n;
    for (int ch = 0; ch < ax->channels; ++ch) {
        const mb_mpc_channel *c = &ax->vehicle[ch];
        double *r = st->r + ch * N;
        if (future)
            for (int i = 0; i < N; ++i) r[i] = future[(i * MB_MPC_AXES + a) * MB_MPC_CHANNELS + ch];
        else
            affine(c->hold_x, N, c->n, st->vehicle[a][ch], c->hold_u, u_in[MB_MPC_CHANNELS * a + ch], r);
    }
    if (st->fail)
        for (int i = 0; i < ax->channels * N; ++i) st->r[i] = NAN;
}

void mb_mpc_step(mb_mpc_stepper *st, const double *inputs, const double *future, double *jerks,
                 mb_mpc_record *record) {
    static const int order[MB_MPC_AXES] = {MB_MPC_ROLL, MB_MPC_PITCH, MB_MPC_HEAVE}; /* the heave told the tilts' drop */
    const double start = seconds_of(CLOCK_MONOTONIC), start_cpu = seconds_of(CLOCK_THREAD_CPUTIME_ID), dt = st->dt;
    const int N = st->axis[0].qp.n;
    double u_in[MB_MPC_AXES * MB_MPC_CHANNELS];
    memcpy(u_in, inputs, sizeof(u_in));
    u_in[0] -= st->f0; /* the heave cannot hold a sustained f_z: the pilot adapted to the first */
    for (int a = 0; a < MB_MPC_AXES; ++a) memcpy(st->before[a], st->s[a], (size_t)st->axis[a].ns * sizeof(double));
    memcpy(st->drop_before, st->drop_state, (size_t)st->axis[MB_MPC_HEAVE].vehicle[0].n * sizeof(double));
    memset(st->pva, 0, (size_t)(9 * (N + 1)) * sizeof(double));
    for (int o = 0; o < MB_MPC_AXES; ++o) {
        const int a = order[o];
        const mb_mpc_axis *ax = &st->axis[a];
        const mb_mpc_qp *qp = &ax->qp;
        const int m = qp->m;
        double *u = st->u[a], *z = st->z[a], *y = st->y[a];
        if (st->k > 0) /* at the first step the perception is the first sample's steady state */
            for (int ch = 0; ch < ax->channels; ++ch) {
                const mb_mpc_channel *c = &ax->vehicle[ch];
                affine(c->ad, c->n, c->n, st->vehicle[a][ch], c->bd, u_in[MB_MPC_CHANNELS * a + ch], st->scratch);
                memcpy(st->vehicle[a][ch], st->scratch, (size_t)c->n * sizeof(double));
            }
        reference(st, a, u_in, future);
        if (a == MB_MPC_HEAVE && st->tilt_drop) {
            drop_perceived(st);
            for (int i = 0; i < N; ++i) st->r[i] -= st->drop_gain * st->drop_perceived[i];
        }
        mb_mpc_info info;
        const double c0 = seconds_of(CLOCK_THREAD_CPUTIME_ID), t0 = seconds_of(CLOCK_MONOTONIC);
        const int status = mb_mpc_solve(qp, st->s[a], st->r, u, z, y, st->solve_work[a], &info);
        const double t1 = seconds_of(CLOCK_MONOTONIC), c1 = seconds_of(CLOCK_THREAD_CPUTIME_ID);
        double j;
        if (status == MB_MPC_FAILED) {
            if (st->plan_len[a] > 0) { /* the last accepted plan, shifted */
                j = st->plan[a][st->plan_at[a]++];
                --st->plan_len[a];
            } else {
                j = mb_brake_jerk(st->s[a][0], st->s[a][1], st->s[a][2], st->brake_rate); /* to rest at neutral */
            }
            /* the next solve starts from the plan applied (the remaining fallback plan), its multipliers unknown */
            memset(u, 0, (size_t)N * sizeof(double));
            memset(y, 0, (size_t)m * sizeof(double));
            if (st->warm_start)
                for (int i = 0; i < st->plan_len[a]; ++i) u[i] = st->plan[a][st->plan_at[a] + i] / ax->jerk_scale;
            mb_mpc_g_matvec(qp, u, z);
        } else {
            for (int i = 1; i < N; ++i) st->plan[a][i - 1] = u[i] * ax->jerk_scale;
            st->plan_at[a] = 0, st->plan_len[a] = N - 1;
            j = u[0] * ax->jerk_scale;
            if (st->warm_start) {
                /* the plan shifted by one step, its multipliers too (per block of N rows); z = G u of the shifted
                 * plan (z is the plan's forced response: shifting z itself would be inconsistent with it, as
                 * part of the old forced response becomes the new state's free response) */
                memmove(u, u + 1, (size_t)(N - 1) * sizeof(double));
                u[N - 1] = 0.0;
                for (int block = 0; block < m / N; ++block) {
                    memmove(y + block * N, y + block * N + 1, (size_t)(N - 1) * sizeof(double));
                    y[block * N + N - 1] = 0.0;
                }
                mb_mpc_g_matvec(qp, u, z);
            } else {
                memset(u, 0, (size_t)N * sizeof(double));
                memset(z, 0, (size_t)m * sizeof(double));
                memset(y, 0, (size_t)m * sizeof(double));
            }
        }
        j = safe_jerk(ax, st->s[a], j, dt);
        if (a != MB_MPC_HEAVE && st->tilt_drop) predict(st, a, j);
        jerks[a] = j;
        advance_axis(st, a, j);
        if (record) {
            record->status[a] = status;
            record->iterations[a] = info.iterations;
            record->fallback[a] = status == MB_MPC_FAILED;
            record->seconds[a] = t1 - t0;
            record->cpu_seconds[a] = c1 - c0;
        }
    }
    advance_drop(st, st->drop_before);
    ++st->k;
    if (record) {
        record->step_cpu_seconds = seconds_of(CLOCK_THREAD_CPUTIME_ID) - start_cpu;
        record->step_seconds = seconds_of(CLOCK_MONOTONIC) - start;
    }
}

void mb_mpc_applied(mb_mpc_stepper *st, const double *jerks) {
    for (int a = 0; a < MB_MPC_AXES; ++a) advance_axis(st, a, jerks[a]);
    advance_drop(st, st->drop_before);
}
