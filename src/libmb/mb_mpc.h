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
 * C99, no dependencies beyond libm (and POSIX's clock_gettime for the step's timing).
 *
 * mb_mpc_step is the receding-horizon step around the solves (motionbase.studies.mpc.MpcStepper): the
 * vehicle's perception advanced by the step's inputs, the held (or previewed) reference, the three solves
 * (roll, pitch, then heave, told the tilts' f_z drop at the head), the fallbacks, the warm start, the safety
 * filter and the axes' models advanced. The models are the caller's (read-only, built offline), and so is one
 * block of work memory sized by mb_mpc_stepper_work: nothing is allocated, no lock taken, per step.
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

/* y (m) = G x (x: n): the constrained quantities' forced response to the jerks x */
void mb_mpc_g_matvec(const mb_mpc_qp *qp, const double *x, double *y);

/* -- the receding-horizon step ------------------------------------------------------------------ */

enum { MB_MPC_HEAVE = 0, MB_MPC_ROLL = 1, MB_MPC_PITCH = 2, MB_MPC_AXES = 3, MB_MPC_CHANNELS = 2 };

/* the vehicle's perception of one channel (the otolith on the force, the canal on the rate), discrete at the
 * step, and its prediction over the horizon with the input held: y_i = hold_x_i x + hold_u_i u (i = 1..N) */
typedef struct {
    int n;                 /* its state */
    const double *ad, *bd; /* n x n, n */
    const double *hold_x;  /* N x n */
    const double *hold_u;  /* N */
} mb_mpc_channel;

/* one platform axis: its QP, its model and its vehicle's perception (all read-only, the caller's) */
typedef struct {
    mb_mpc_qp qp;                               /* qp.n: the horizon N; qp.nr = channels N */
    int ns;                                     /* the model's state (qp.ns): the axis' pose, rate, acceleration,
                                                   then the perception's states */
    const double *Ad, *Bd;                      /* ns x ns, ns: the model's step, zero-order hold on the jerk */
    double jerk_scale;                          /* u = jerk / jerk_scale in the QP */
    double bound[4];                            /* pose, rate, acceleration, jerk: the safety filter's (no back-off) */
    int channels;                               /* 1 (force) or 2 (force and rate) */
    mb_mpc_channel vehicle[MB_MPC_CHANNELS];
} mb_mpc_axis;

/* one step's record: per axis (heave, roll, pitch) */
typedef struct {
    int status[MB_MPC_AXES];        /* mb_mpc_solve's */
    int iterations[MB_MPC_AXES];
    int fallback[MB_MPC_AXES];      /* the solve failed: the last plan shifted, or the brake */
    double seconds[MB_MPC_AXES];    /* the solve's wall time (CLOCK_MONOTONIC) */
    double cpu_seconds[MB_MPC_AXES]; /* and its thread's CPU time */
    double step_seconds;            /* the whole step's wall time */
    double step_cpu_seconds;        /* and its thread's CPU time */
} mb_mpc_record;

typedef struct {
    /* set by the caller before mb_mpc_stepper_init */
    mb_mpc_axis axis[MB_MPC_AXES]; /* heave, roll, pitch */
    const double *forced;          /* N x N: the heave's otolith over the horizon of a known input (Toeplitz) */
    double dt;                     /* the MPC's step, s */
    double head[3], gravity;       /* the head from the pivot (deck axes, m); g */
    double brake_rate;             /* rad/s: the triple pole of the brake to neutral (no plan to fall back on) */
    double drop_gain;              /* 1 + the heave's false weight: on the tilts' perceived f_z drop */
    int warm_start, tilt_drop, fail;
    /* the state: in the work memory (mb_mpc_stepper_init), set by mb_mpc_stepper_start */
    double f0, drop0;              /* the first sample's f_z (heave's force), the start's f_z at the head */
    long k;                        /* steps so far */
    double *s[MB_MPC_AXES], *before[MB_MPC_AXES];       /* the axes' states now and at the step's start */
    double *vehicle[MB_MPC_AXES][MB_MPC_CHANNELS];      /* the vehicle's perception */
    double *u[MB_MPC_AXES], *z[MB_MPC_AXES], *y[MB_MPC_AXES], *solve_work[MB_MPC_AXES]; /* the warm starts */
    double *plan[MB_MPC_AXES];     /* the last accepted plan of jerks (N − 1), shifted */
    int plan_at[MB_MPC_AXES], plan_len[MB_MPC_AXES];    /* its next jerk, and how many are left (0: none) */
    double *drop_state, *drop_before; /* the heave's otolith on the tilts' f_z drop, now and at the step's start */
    double *r;                     /* 2 N: a solve's reference */
    double *pva;                   /* (N + 1) x 3 x 3: the tilts' predicted pose, rate, acceleration */
    double *jerks;                 /* N: a prediction's jerks */
    double *drop;                  /* N: the tilts' f_z drop over the horizon */
    double *drop_perceived;        /* N: the heave's otolith on it */
    double *scratch;               /* the largest state (an axis' or a channel's) */
} mb_mpc_stepper;

/* The doubles of work memory the stepper needs (its models set). */
long mb_mpc_stepper_work(const mb_mpc_stepper *st);
/* Lay the state out in work (mb_mpc_stepper_work doubles, the caller's, kept for the stepper's life). */
void mb_mpc_stepper_init(mb_mpc_stepper *st, double *work);
/* Start: f0 the first sample's f_z; per axis its state s0 (ns) and the vehicle's perception (per channel n),
 * each concatenated over the axes (heave, roll, pitch) and, for the perception, their channels. */
void mb_mpc_stepper_start(mb_mpc_stepper *st, double f0, const double *s0, const double *vehicle0);
/* One step: inputs (3 x 2) per axis the vehicle's [force, rate] averaged over the step before; future
 * (N x 3 x 2) the vehicle's perceived signals over the horizon, or NULL: the input held. Writes the safe
 * jerks (3) and the step's record (may be NULL). */
void mb_mpc_step(mb_mpc_stepper *st, const double *inputs, const double *future, double *jerks,
                 mb_mpc_record *record);
/* The platform applied these jerks (3) over the last step instead: the axes and the heave's otolith on the
 * tilts' f_z drop advance from the step's start by them (a live runner that braked, docs/live.md). */
void mb_mpc_applied(mb_mpc_stepper *st, const double *jerks);
/* The specific force f_z at the head of the tilts alone (heave at rest) for a row pose, rate, acceleration
 * (3 axes x 3): perception.head_motion's, r = R h, f = Rᵀ (r̈ − g), R = Ry(θ) Rx(φ). */
double mb_mpc_tilt_fz(const mb_mpc_stepper *st, const double *pva);

#ifdef __cplusplus
}
#endif

#endif
