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
 * G is not stored: its rows are the forced response of the axis' triple integrator (pose, rate, acceleration)
 * to the jerks over the horizon, each scaled by 1/bound, then the jerks themselves (m = 4 n),
 *
 *     G = [S0 Γ0; S1 Γ1; S2 Γ2; I],   (Γk)_ij = (A^(i−j) b)_k for j <= i,
 *
 * so G u is the recursion x_(i+1) = A x_i + b u_i (x_0 = 0) and Gᵀ w its adjoint, λ_j = Aᵀ λ_(j+1) + S w_j,
 * (Gᵀ w)_j = bᵀ λ_j + w_(3n+j): O(n) each instead of the dense band's O(n²) (the condensed QP's structure,
 * as in the Riccati-based solvers: Frison & Jørgensen 2013; Jerez et al. 2012 for the fixed-factor case).
 * C99, no dependencies beyond libm.
 */
#ifndef MB_MPC_H
#define MB_MPC_H

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    int n;                 /* decision variables */
    int m;                 /* constraint rows, m = 4 n: pose, rate, acceleration over the horizon, the jerks */
    int ns;                /* model state */
    int nr;                /* reference entries */
    const double *Minv;    /* n x n, row-major: (H + sigma I + G^T diag(rho) G)^-1 */
    const double *H;       /* n x n */
    const double *A;       /* 3 x 3, row-major: the triple integrator's step (pose, rate, acceleration) */
    const double *b;       /* 3: its response to a unit jerk over the step */
    const double *scale;   /* 3: the rows' scale (the jerk's scale over the bound of pose, rate, acceleration) */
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
} mb_mpc_qp;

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
