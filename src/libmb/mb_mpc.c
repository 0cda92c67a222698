/* mb_mpc: ADMM on a condensed dense QP with a fixed factor (mb_mpc.h). */
#include "mb_mpc.h"

#include <math.h>

/* a dot product with four accumulators: the chain of dependent additions broken (no -ffast-math needed) */
static double dot(const double *a, const double *x, int n) {
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    int j = 0;
    for (; j + 4 <= n; j += 4) {
        s0 += a[j] * x[j];
        s1 += a[j + 1] * x[j + 1];
        s2 += a[j + 2] * x[j + 2];
        s3 += a[j + 3] * x[j + 3];
    }
    for (; j < n; ++j) s0 += a[j] * x[j];
    return (s0 + s1) + (s2 + s3);
}

static void matvec(const double *A, int rows, int cols, const double *x, double *y) {
    for (int i = 0; i < rows; ++i) y[i] = dot(A + (long)i * cols, x, cols);
}

static void matvec_add(const double *A, int rows, int cols, const double *x, double *y) {
    for (int i = 0; i < rows; ++i) y[i] += dot(A + (long)i * cols, x, cols);
}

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
static void g_matvec(const mb_mpc_qp *qp, const double *u, double *y) {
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

static double clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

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

    matvec(qp->Fx, n, qp->ns, s, q);
    matvec_add(qp->Fr, n, qp->nr, r, q);
    matvec(qp->Gx, m, qp->ns, s, gu); /* the free response of the constrained quantities */
    for (i = 0; i < m; ++i) lo[i] = qp->lo[i] - gu[i];
    /* the upper bounds hi - Gx s are formed on the fly: hi[i] - (qp->lo[i] - lo[i]) */

    for (k = 1; k <= qp->max_iter; ++k) {
        /* u~ = Minv (sigma u - q + G^T (rho z - y)) */
        for (i = 0; i < n; ++i) rhs[i] = sigma * u[i] - q[i];
        for (i = 0; i < m; ++i) gu[i] = rho[i] * z[i] - y[i];
        g_matvec_t_add(qp, gu, rhs);
        matvec(qp->Minv, n, n, rhs, gu); /* gu holds u~ for now (n <= m, mb_mpc.h) */
        for (i = 0; i < n; ++i) rhs[i] = gu[i];
        for (i = 0; i < n; ++i) u[i] = alpha * rhs[i] + (1.0 - alpha) * u[i];
        g_matvec(qp, rhs, gu); /* z~ = G u~ */
        for (i = 0; i < m; ++i) {
            const double free = qp->lo[i] - lo[i];
            const double relaxed = alpha * gu[i] + (1.0 - alpha) * z[i];
            const double znew = clamp(relaxed + y[i] / rho[i], lo[i], qp->hi[i] - free);
            y[i] += rho[i] * (relaxed - znew);
            z[i] = znew;
        }
        if (k % 5 == 0 || k == qp->max_iter) {
            /* residuals at the current u: primal ||G u - z||, dual ||H u + q + G^T y|| */
            g_matvec(qp, u, gu);
            primal = 0.0;
            for (i = 0; i < m; ++i) {
                const double d = fabs(gu[i] - z[i]);
                if (d > primal || d != d) primal = d;
            }
            matvec(qp->H, n, n, u, rhs);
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
    g_matvec(qp, u, gu);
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
