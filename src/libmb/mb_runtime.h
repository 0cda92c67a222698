/* libmb: the supervised control loop of motionbase, in plain C99 over generated/.
 *
 * One loop for every use: the Python extension (simulation, live runs), the C example and
 * benchmark (benchmarks/bench_loop.c), its own tests (tests/test_libmb.c), a real-time target.
 * No allocation, no globals, no Python. Per control period, mb_loop_step takes the leg
 * sensors and the raw command and returns the three motor voltages:
 *
 *   readings  -> plausibility (finite, a pose has them), a lost reading replaced (docs/safety.md)
 *   command   -> the governor: a C2 trajectory inside the workspace and [safety], exact derivatives
 *   estimate  -> the controller kernel (forward kinematics, derivative filter, eq. 9-13, eq. 7),
 *                with a cold forward-kinematics retry when the warm start fails
 *   status    -> saturation timer, faults, controlled stop, park, verified rest
 *
 * The plant (mb_plant, mb_run) is here too, for simulation: it is the only part a real target
 * replaces by its drives and sensors.
 */
#ifndef MB_RUNTIME_H
#define MB_RUNTIME_H

#include <stddef.h>

#include "mb_kernels.h"
#include "mb_layout.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The kernels libmb calls, indexed by MB_KERNEL_<name> (mb_layout.h): generated/mb_kernels.c as
 * compiled, or, where src/libmb/mb_kernels_v3.c is linked in (GCC on x86-64) and the CPU has AVX2
 * and FMA, the same code compiled for x86-64-v3 (docs/performance.md). The two agree to rounding:
 * FMA rounds a*b + c once. MB_KERNEL_BUILD=baseline in the environment at start-up keeps the first.
 * mb_kernels_build() names the one in use: "x86-64-v3" or "baseline". */
const mb_kernel_fn *mb_kernels(void);
const char *mb_kernels_build(void);

typedef enum { MB_CONTROLLER_OPERATIONAL, MB_CONTROLLER_JOINT, MB_CONTROLLER_PD } mb_controller_kind;

typedef enum {
#define MB_MODE_ENUM(NAME, name) MB_MODE_##NAME,
    MB_MODES(MB_MODE_ENUM)
#undef MB_MODE_ENUM
} mb_mode;

/* errors of mb_loop_init */
enum {
    MB_OK = 0,
    MB_ERROR_ARGUMENT = -1, /* an unknown controller */
    MB_ERROR_READINGS = -2, /* non-finite readings, or no pose has them */
    MB_ERROR_COMMAND = -3,  /* a non-finite start command, or one outside the workspace on a start on it */
    MB_ERROR_PARAMS = -4    /* a vector no platform has: loop->params_check names the value and why */
};

/* -- the parameter check: p as motionbase's Params checks a platform ------------------------
 *
 * One check for every user of p: mb_loop_init runs it and refuses to start on any failure (a C
 * deployer's mb_params.h, edited or not, has no Python to check it), the FMU runs it at
 * initialisation, and motionbase.Params calls it through the binding. The kinds of values, their
 * bounds and the thresholds are generated from Params' field specifications (mb_layout.h:
 * mb_param_kinds, mb_param_layout, MB_PARAM_<NAME>): every value within its kind's bounds, each
 * entry's structure (a range around 0, a rigid body's inertia), then the checks across keys (the
 * strokes ordered and covering neutral, the joints apart, J well-conditioned over the declared
 * workspace, which the legs reach within their strokes, the park pose inside it, the controller's
 * frequencies below the control rate's). */
typedef struct {
    int problem;      /* MB_PARAM_<PROBLEM> (mb_layout.h); MB_PARAM_OK: none */
    int index;        /* the value at fault, p[index] (-1: an entry checked alone) */
    int entry;        /* its entry in mb_param_layout, which names its key (-1: an entry checked alone) */
    int element;      /* its place in the entry, row * cols + column (0 for a scalar; -1: the entry as a whole) */
    double detail[8]; /* the numbers mb_params_describe quotes */
} mb_param_report;

/* Check the whole vector p (MB_N_PARAMS values); returns report->problem, MB_PARAM_OK (0) if p
 * is a platform's. */
int mb_params_check(const double *p, mb_param_report *report);
/* Check one entry of `n` values of kind `kind` (MB_KIND_<NAME>) alone: bounds and structure. */
int mb_param_entry_check(int kind, const double *values, int n, mb_param_report *report);
/* The report in one line naming the index and the key, e.g. "p[1] payload.mass = -4000: must be > 0". */
void mb_params_describe(const mb_param_report *report, char *text, size_t size);
/* The first axis (0 z, 1 phi, 2 theta) on which the pose x lies outside p's declared workspace, or -1. */
int mb_workspace_axis_outside(const double *p, const double x[3]);

/* The governed command: per axis z, phi, theta, position, rate and acceleration. */
typedef struct {
    double x[3], xd[3], xdd[3];
    double target[3]; /* where a stop or a park is going */
    int locked;       /* following the raw command exactly */
} mb_governor;

/* One axis' limits for the governor, derived from p by mb_loop_init: the declared workspace,
 * shrunk; [safety]'s velocity, acceleration and jerk; and the constants of its stopping bound. */
typedef struct {
    double low, high; /* the workspace, shrunk */
    double v, a, j;   /* [safety] velocity, acceleration, jerk */
    double inv_j, inv_2a, inv_2j, final_reach; /* 1/j, 1/2a, 1/2j, a^3/2j^2 */
} mb_axis_limits;

typedef struct {
    /* configuration, fixed by mb_loop_init */
    double p[MB_N_PARAMS];
    double period_s;             /* T = 1 / control.rate_hz */
    mb_axis_limits limits[3];    /* heave, roll, pitch */
    long settle_periods;         /* SETTLE_TIME in periods, rounded up */
    long saturation_periods;     /* safety.saturation_time in periods */
    int controller;      /* mb_controller_kind */
    double use_filter;   /* 1: the paper's derivative filter; 0: the command's derivatives */
    int stop_mask;       /* statuses that start a controlled stop (MB_STATUS_FAULTS), 0 to ride through */
    int hold_after_stop; /* safety.after_stop = "hold" */
    int ungoverned;      /* 1: the raw command reaches the controller as it is: for identifying the
                          * closed loop in simulation (motionbase bode), never with a person on it */
    mb_param_report params_check; /* why mb_loop_init refused p (MB_ERROR_PARAMS) */
    /* state */
    double cstate[MB_CONTROLLER_STATE_SIZE];
    double info[MB_INFO_SIZE]; /* the last step's: x_hat, xd_hat, i*, FK residual, status */
    mb_governor governor;
    double last_command[3]; /* the last finite raw command's pose */
    double last_l[3], last_ld[3];   /* what the controller was given last */
    double previous_command[3];     /* the governed pose last period */
    double offset[3];               /* a lost leg's tracking error at its last good reading */
    int lost_legs;                  /* bit j: leg j's reading is being replaced */
    long saturated; /* consecutive periods of drive saturation */
    long trusted;   /* consecutive periods of trusted readings */
    long period;    /* periods stepped */
    int mode;       /* mb_mode */
    int status;     /* the last step's status bits */
    int fault;      /* the status that started the stop (0: none, or a requested park) */
    long fault_period;
    long parked_period; /* the first period verified parked since the stop began (-1: not yet) */
    int stop_trusted; /* every period of the stop on trusted readings */
    /* scratch of the kernels, sized by the generated contract */
    double w[MB_MAX_SZ_W + 1];
    casadi_int iw[MB_MAX_SZ_IW + 1];
} mb_loop;

/* Start the loop from the sensors l, ld (forward kinematics from neutral, never the plant's
 * true state). `command` (9: x, xd, xdd) is where the governed command starts, clipped into the
 * workspace and [safety]: the first raw command (the paper's start, its offset the controller's
 * to correct), or the estimate at rest (NULL) for a platform that must not jump. `on_trajectory`
 * starts the derivative filters on the command's derivatives (the platform is on it). */
int mb_loop_init(mb_loop *loop, const double *p, int controller, int use_filter, int stop_mask,
                 const double l[3], const double ld[3], const double *command, int on_trajectory);

/* One control period: readings and the raw command (x, xd, xdd; anything, NaN included) in,
 * voltages out; returns the period's status bits (also loop->status). */
int mb_loop_step(mb_loop *loop, const double l[3], const double ld[3], const double command[9], double v[3]);

/* End the run: brake to rest and park at safety.park_pose. After mb_loop_init, set
 * loop->hold_after_stop = 1 to hold where a fault's stop ends instead (safety.after_stop). */
void mb_loop_park(mb_loop *loop);

/* The governed command handed to the controller at the last step (9: x, xd, xdd). */
void mb_loop_command(const mb_loop *loop, double command[9]);

/* Whether `loop` is a state mb_loop_init and mb_loop_step make: its p a platform's (mb_params_check),
 * its configuration the one mb_loop_init derives from p, every index and flag in range, every number
 * finite, the governed command inside the workspace and [safety]. A loop restored from storage (an
 * FMU state, a file) runs only after it. MB_OK, or the kind of fault: MB_ERROR_PARAMS (p),
 * MB_ERROR_ARGUMENT (the configuration, an index, a counter), MB_ERROR_READINGS (a non-finite state),
 * MB_ERROR_COMMAND (the governed command). */
int mb_loop_check(const mb_loop *loop);

/* -- simulation: the complete plant in place of the drives and sensors -------------------- */

typedef struct {
    double p[MB_N_PARAMS]; /* may differ from the controller's (another payload) */
    double state[MB_STATE_SIZE];
    int substeps; /* Runge-Kutta-Nystrom 4 steps per control period */
    double w[MB_MAX_SZ_W + 1];
    casadi_int iw[MB_MAX_SZ_IW + 1];
} mb_plant;

/* Whether `plant` is one to run: its p a platform's, 1 to MB_PARAM_MAX_COUNT substeps, a finite state
 * (MB_OK, or MB_ERROR_PARAMS, MB_ERROR_ARGUMENT, MB_ERROR_READINGS as mb_loop_check). */
int mb_plant_check(const mb_plant *plant);

/* The plant's sensors: leg lengths and rates. */
void mb_plant_sensors(mb_plant *plant, double l[3], double ld[3]);
/* Hold v over one control period; `force` (may be NULL) gets F_a at the period's start. */
void mb_plant_advance(mb_plant *plant, const double v[3], double period, double force[3]);

/* Rows of a run, one per period, each pointer may be NULL. */
typedef struct {
    double *state;   /* MB_STATE_SIZE: the plant before the period */
    double *voltage; /* 3 */
    double *force;   /* 3: F_a at the period's start */
    double *lengths, *rates; /* 3 each: what the controller was given (readings or substitutes) */
    double *info;    /* MB_INFO_SIZE */
    double *command; /* 9: the governed command */
    double *raw;     /* 3: the raw command's pose */
    double *time;    /* 1: the period's start, s (period / control.rate_hz) */
} mb_trace;

/* Run up to `n` periods; period k's raw command is row min(k, rows - 1) of `commands` (9 each),
 * `sensor_faults` (6 per row, added to l, ld; NaN is a lost reading; may be NULL) row k. At
 * period `park_at` (-1: never) request a park. With `until_settled`, return before the first
 * period at which the loop runs normally or is parked (a stop or park is no longer under way).
 * Every period whose global index (loop->period) is a multiple of `every` is recorded in the
 * next row of `trace`, *recorded counts the rows. Returns the periods run, or -1 - k when the
 * plant's state went non-finite at period k. (A caller that must stay interruptible runs it in
 * chunks, as the Python binding does.) */
long mb_run(mb_loop *loop, mb_plant *plant, long n, const double *commands, long rows, const double *sensor_faults,
            long park_at, int until_settled, long every, mb_trace trace, long *recorded);

#ifdef __cplusplus
}
#endif

#endif /* MB_RUNTIME_H */
