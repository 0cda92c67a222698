/* mb_mpc: the embedded QP solver of the model-predictive cueing (docs/cueing.md, "Model-predictive cueing").
 *
 * One condensed, dense QP per platform axis and step,
 *
 *     minimise ½ uᵀ H u + qᵀ u   subject to   lo − Gx s ≤ G u ≤ hi − Gx s,   q = Fx s + Fr r,
 *
 * u the jerks over the horizon, s the model's state now (the axis' pose, rate, acceleration
 * and the vestibular models' states), r the vehicle's perceived signals over the horizon. H, G,
 * Fx, Fr, Gx and the factor Minv = (H + σ I + Gᵀ diag(ρ) G)⁻¹ are fixed (built offline by
 * motionbase.studies.mpc), so a solve is matrix-vector products only: ADMM in the form of OSQP
 * (Stellato et al. 2020) with a fixed step ρ per row (ρ_i ∝ 1/‖G_i‖², the rows' equilibration), a bounded number
 * of iterations, warm started from the caller's u, z, y. No allocation: the caller owns every buffer (work:
 * 2 n + 2 m doubles).
 *
 * G is not stored: its rows are the constrained outputs of the axis' linear recursion over the horizon,
 * x_(i+1) = A x_i + b u_i from x_0 = 0 (the triple integrator of pose, rate and acceleration and, on roll and
 * pitch, the canal model driven by the rate), in coordinates whose first nout states are those outputs, each over
 * its bound (pose, rate, acceleration, the canal's perceived rate), then the jerks themselves (m = (nout + 1) n),
 *
 *     G = [E_0 Γ; …; E_(nout−1) Γ; I],   Γ_ij = A^(i−j) b for j <= i,   E_k the k-th state,
 *
 * so G u is the recursion and Gᵀ w its adjoint, λ_j = Aᵀ λ_(j+1) + (w_(k n + j))_k, (Gᵀ w)_j = bᵀ λ_j + w_(nout n + j):
 * O(n nx²) each instead of the dense band's O(n²) (the condensed QP's structure, as in the Riccati-based solvers:
 * Frison & Jørgensen 2013; Jerez et al. 2012 for the fixed-factor case).
 * C99, no dependencies beyond libm.
 */
#ifndef MB_MPC_H
#define MB_MPC_H

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    int n;                 /* decision variables */
    int m;                 /* constraint rows, m = (nout + 1) n: each output over the horizon, then the jerks */
    int ns;                /* model state */
    int nr;                /* reference entries */
    const double *Minv;    /* n x n, row-major: (H + sigma I + G^T diag(rho) G)^-1 */
    const double *H;       /* n x n */
    int nx;                /* the recursion's state, at most MB_MPC_MAX_STATE */
    int nout;              /* its first nout states are the constrained outputs, each over its bound */
    const double *A;       /* nx x nx, row-major: the recursion's step */
    const double *b;       /* nx: its response to a unit u (the jerk over its scale) over the step */
    const double *Fx;      /* n x ns */
    const double *Fr;      /* n x nr */
    const double *Gx;      /* m x ns */
    const double *lo, *hi; /* m: the bounds on G u + Gx s */
    const double *rho;     /* m: the ADMM step per row */
    double sigma, alpha;
    double eps;            /* stop when the primal and dual residuals (inf-norm) are below it */
    int max_iter;          /* the bound on the iterations */
    double accept;         /* largest constraint violation of an unconverged iterate still used, */
    int block, checked;    /* over the rows i with i % block < checked (the horizon's first steps) */
    int hard;              /* and of the outputs the first hard (the platform's bounds) and the jerks: the
                              others (the canal's perceived rate) shape the plan, and an iterate beyond them is used */
} mb_mpc_qp;

enum { MB_MPC_MAX_STATE = 8 };

enum { MB_MPC_SOLVED = 0, MB_MPC_INACCURATE = 1, MB_MPC_FAILED = 2 };

typedef struct {
    int status;     /* MB_MPC_SOLVED, MB_MPC_INACCURATE (used: within accept), MB_MPC_FAILED (fall back) */
    int iterations;
    double primal;  /* ||G u - z||_inf */
    double dual;    /* ||H u + q + G^T y||_inf */
    double violation; /* largest violation of the bounds by G u */
} mb_mpc_info;

/* Solve one QP from the warm start u (n), z (m), y (m); writes them back. work: 2 n + 2 m doubles. */
int mb_mpc_solve(const mb_mpc_qp *qp, const double *s, const double *r, double *u, double *z, double *y,
                 double *work, mb_mpc_info *info);

#ifdef __cplusplus
}
#endif

#endif
