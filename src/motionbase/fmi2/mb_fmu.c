/* motionbase as an FMI 2.0 co-simulation FMU: libmb's supervised loop and the simulated plant,
 * the same C code mb.simulate runs (src/libmb/mb_runtime.c over generated/mb_kernels.c), behind
 * the FMI 2.0 interface (docs/fmi.md). One of three parts, chosen at export by mb_fmu_config.h:
 *
 *   MB_FMU_CLOSED_LOOP  raw command (and park request) in; plant pose, legs, currents, voltages,
 *                       forces, status out: mb_run's period, one period per control period
 *   MB_FMU_PLANT        three motor voltages in; leg lengths and rates (the sensors), pose out
 *   MB_FMU_CONTROLLER   leg sensors and raw command in; voltages and status out: mb_loop_step
 *
 * Time: the communication step is the control period T = 1 / control.rate_hz or a whole number
 * of them (the inputs held over the step); a finer step, one that is not a whole number of
 * periods, or a communication point other than the FMU's own time is refused with fmi2Error and a
 * logged message. Outputs at a communication point t_k:
 *   closed loop, plant: the plant's state at t_k, and what the period that ended there applied
 *     and reported (voltages, F_a at its start, status; zeros at the start): no direct
 *     feedthrough, so any master reads them alike. mb_run's row k for the state, row k - 1 for
 *     the period's values.
 *   controller: the period that starts at t_k, computed from the readings and command set at t_k
 *     (direct feedthrough, declared in ModelStructure: a master sets the inputs, then reads the
 *     voltages; computed when first read and again whenever an input changes, committed by
 *     fmi2DoStep): mb_loop_step's period k, with no delay between readings and voltages.
 *
 * mb_fmu_config.h, written by motionbase.outputs.fmu at export, holds the part, the GUID, and the table
 * of variables (value reference = position in it) with their start values: the platform's
 * parameter vector and the settings. No globals but constant tables; memory from the
 * environment's allocateMemory. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "mb_fmi2.h"
#include "mb_runtime.h"

#define MB_FMU_CLOSED_LOOP 1
#define MB_FMU_PLANT 2
#define MB_FMU_CONTROLLER 3

/* where a variable lives (mb_fmu_config.h names these) */
enum {
    SLOT_P,                /* parameter: p[index], the platform (mb_param_layout) */
    SLOT_START_POSE,       /* parameter: the plant at rest at this pose at the start */
    SLOT_SUBSTEPS,         /* parameter: RKN4 steps of the plant per period */
    SLOT_CONTROLLER,       /* parameter: mb_controller_kind */
    SLOT_USE_FILTER,       /* parameter: the derivative filter (1) or the command's derivatives (0) */
    SLOT_STOP_ON_FAULT,    /* parameter: a fault starts a controlled stop */
    SLOT_HOLD_AFTER_STOP,  /* parameter: hold where a fault's stop ends instead of parking */
    SLOT_START_ON_COMMAND, /* parameter: the governed command starts at the command set at initialisation */
    SLOT_DIFFERENTIATE,    /* parameter: the command's rate and acceleration differenced from its pose inputs */
    SLOT_COMMAND,          /* input: the raw command, x, xd, xdd */
    SLOT_PARK,             /* input: a park request */
    SLOT_SENSOR,           /* input: l, ld */
    SLOT_VOLTAGE_IN,       /* input: the plant's motor voltages */
    SLOT_STATE,            /* output: the plant's state x, xd, i */
    SLOT_LENGTHS,          /* output: the plant's leg lengths */
    SLOT_RATES,            /* output: the plant's leg rates */
    SLOT_VOLTAGE,          /* output: the period's voltages */
    SLOT_FORCE,            /* output: F_a at the period's start */
    SLOT_STATUS,           /* output: the period's status bits */
    SLOT_MODE,             /* output: the supervisor's mode after the period */
    SLOT_GOVERNED,         /* output: the governed command of the period, x, xd, xdd */
    SLOT_ESTIMATE,         /* output: the controller's pose estimate */
    SLOT_READINGS          /* output: what the controller was given, l, ld (readings or substitutes) */
};
enum { TYPE_REAL, TYPE_INTEGER, TYPE_BOOLEAN };

typedef struct {
    int type, slot, index;
    double start;
} variable;

#include "mb_fmu_config.h"

#define MB_FMU_VARIABLE_ENTRY(type, slot, index, start) {TYPE_##type, SLOT_##slot, index, start},
static const variable VARIABLES[] = {MB_FMU_VARIABLES(MB_FMU_VARIABLE_ENTRY)};
#define N_VARIABLES (sizeof VARIABLES / sizeof VARIABLES[0])

#define TIME_TOLERANCE 1e-6 /* of a period: how far a communication point or step may be off the grid */

/* one period's worth of state: the loop and the plant before it, or after it with its outputs */
typedef struct {
    mb_loop loop;
    mb_plant plant;
    double v[3], force[3];
    int status;
    double last_pose[3], last_rate[3]; /* differentiate_command: the last finite pose input and its rate */
} period_state;

enum { PHASE_INSTANTIATED, PHASE_INITIALIZATION, PHASE_STEP, PHASE_TERMINATED, PHASE_ERROR };

/* everything an FMU state (fmi2GetFMUstate) holds: plain data, no pointers */
typedef struct {
    unsigned magic, size; /* a serialized state's check */
    /* parameters */
    double p[MB_N_PARAMS];
    double start_pose[3];
    int substeps, controller, use_filter, stop_on_fault, hold_after_stop, start_on_command, differentiate;
    /* inputs */
    double command[9], sensors[6], voltage_in[3];
    int park;
    /* the run */
    int phase;
    int initialized; /* the loop and plant are set up from the present parameters and inputs */
    double start_time, period_s;
    long period;       /* periods stepped */
    int current;       /* periods[current]: the state at the present communication point */
    int computed;      /* the controller's periods[1 - current]: the present period, from the present inputs */
    int logged_fault;  /* the stop's fault period that has been logged (-1: none) */
    unsigned nan_inputs; /* the command (bits 0-8) and sensor (9-14) inputs that are NaN, logged once */
    long logged_parked;
    period_state periods[2];
} fmu_state;

#define STATE_MAGIC (0x6d626600u + MB_FMU_PART) /* "mbf" and the part: a state of another part is refused */

typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocate;
    fmi2CallbackFreeMemory release;
    fmi2ComponentEnvironment environment;
    char name[128];
    int debug_logging;
    fmu_state s;
} instance;

/* -- logging ------------------------------------------------------------------------------------- */

static void log_message(instance *c, fmi2Status status, const char *category, const char *format, ...) {
    if (c == NULL || c->logger == NULL) return;
    if (status == fmi2OK && !c->debug_logging) return; /* errors and warnings always, events on request */
    char message[1024], escaped[2048];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    /* the message itself as the logger's format, its '%' doubled, and no arguments: a logger that formats
     * (printf-like, as the standard has it) prints it as it is, and one that cannot see C's variadic
     * arguments (a Python callback) receives it whole */
    size_t n = 0;
    for (const char *m = message; *m != '\0' && n + 2 < sizeof escaped; ++m) {
        if (*m == '%') escaped[n++] = '%';
        escaped[n++] = *m;
    }
    escaped[n] = '\0';
    c->logger(c->environment, c->name, status, category, escaped);
}

static fmi2Status fail(instance *c, const char *format, ...) {
    char message[1024];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    log_message(c, fmi2Error, "logStatusError", "%s", message);
    return fmi2Error;
}

/* the name of a variable for messages */
static const char *variable_name(unsigned vr) { return vr < N_VARIABLES ? MB_FMU_NAMES[vr] : "?"; }

#if MB_FMU_PART != MB_FMU_PLANT
/* the status bits by name, for messages */
static void describe_status(int status, char *text, size_t size) {
    static const struct {
        const char *name;
        int bit;
    } bits[] = {
#define MB_FMU_BIT_ENTRY(NAME, name, bit) {#name, bit},
        MB_STATUS_BITS(MB_FMU_BIT_ENTRY)
#undef MB_FMU_BIT_ENTRY
    };
    size_t used = 0;
    text[0] = '\0';
    for (size_t k = 0; k < sizeof bits / sizeof bits[0]; ++k)
        if ((status & bits[k].bit) && used < size) {
            int n = snprintf(text + used, size - used, "%s%s", used ? ", " : "", bits[k].name);
            if (n > 0) used += (size_t)n;
        }
}
#endif

#if MB_FMU_PART != MB_FMU_CONTROLLER
/* -- the plant's start: at rest at a pose, the currents that hold it (Plant.equilibrium) ---------- */

static void call_kernel(int kernel, const double *const *arg, int n_arg, double *const *res, int n_res,
                        casadi_int *iw, double *w) {
    const double *arg_slots[MB_MAX_SZ_ARG + 1] = {NULL};
    double *res_slots[MB_MAX_SZ_RES + 1] = {NULL};
    for (int k = 0; k < n_arg; ++k) arg_slots[k] = arg[k];
    for (int k = 0; k < n_res; ++k) res_slots[k] = res[k];
    mb_kernels()[kernel](arg_slots, res_slots, iw, w, 0);
}

/* solve A x = b (3x3 row-major) by Gaussian elimination with partial pivoting; 0 if singular */
static int solve3(const double A_in[9], const double b_in[3], double x[3]) {
    double A[3][4];
    for (int r = 0; r < 3; ++r) {
        for (int k = 0; k < 3; ++k) A[r][k] = A_in[3 * r + k];
        A[r][3] = b_in[r];
    }
    for (int k = 0; k < 3; ++k) {
        int pivot = k;
        for (int r = k + 1; r < 3; ++r)
            if (fabs(A[r][k]) > fabs(A[pivot][k])) pivot = r;
        if (!(fabs(A[pivot][k]) > 0)) return 0;
        for (int j = 0; j < 4; ++j) {
            double t = A[k][j];
            A[k][j] = A[pivot][j];
            A[pivot][j] = t;
        }
        for (int r = k + 1; r < 3; ++r) {
            double f = A[r][k] / A[k][k];
            for (int j = k; j < 4; ++j) A[r][j] -= f * A[k][j];
        }
    }
    for (int r = 2; r >= 0; --r) {
        double sum = A[r][3];
        for (int j = r + 1; j < 3; ++j) sum -= A[r][j] * x[j];
        x[r] = sum / A[r][r];
    }
    return isfinite(x[0]) && isfinite(x[1]) && isfinite(x[2]);
}

/* the plant at rest at `pose`: the acceleration is affine in the currents; solve for zero */
static int equilibrium(mb_plant *plant, const double pose[3]) {
    static const double zero[3] = {0, 0, 0};
    double state[MB_STATE_SIZE] = {0}, rate[MB_STATE_SIZE], base[3], effect[9], minus_base[3];
    memcpy(state, pose, 3 * sizeof(double));
    const double *arg[] = {state, zero, plant->p};
    double *res[] = {rate};
    call_kernel(MB_KERNEL_plant_rhs, arg, 3, res, 1, plant->iw, plant->w);
    for (int r = 0; r < 3; ++r) base[r] = rate[3 + r];
    for (int k = 0; k < 3; ++k) {
        state[6 + k] = 1.0;
        call_kernel(MB_KERNEL_plant_rhs, arg, 3, res, 1, plant->iw, plant->w);
        for (int r = 0; r < 3; ++r) effect[3 * r + k] = rate[3 + r] - base[r];
        state[6 + k] = 0.0;
    }
    for (int r = 0; r < 3; ++r) minus_base[r] = -base[r];
    if (!solve3(effect, minus_base, state + 6)) return 0;
    memcpy(plant->state, state, sizeof state);
    return 1;
}

/* Whether the platform and the start pose are the exported ones: then the start state is the one
 * motionbase computed at export (Plant.equilibrium, NumPy's solve), bit for bit mb.simulate's;
 * otherwise equilibrium() computes it here, equal to rounding (the currents to an ulp or so). */
static int exported_start(const fmu_state *s) {
    for (unsigned vr = 0; vr < N_VARIABLES; ++vr) {
        const variable *v = &VARIABLES[vr];
        if (v->slot == SLOT_P && !(s->p[v->index] == v->start)) return 0;
        if (v->slot == SLOT_START_POSE && !(s->start_pose[v->index] == v->start)) return 0;
    }
    return 1;
}
#endif

/* -- set-up -------------------------------------------------------------------------------------- */

static void defaults(fmu_state *s) {
    for (unsigned vr = 0; vr < N_VARIABLES; ++vr) {
        const variable *v = &VARIABLES[vr];
        switch (v->slot) {
        case SLOT_P: s->p[v->index] = v->start; break;
        case SLOT_START_POSE: s->start_pose[v->index] = v->start; break;
        case SLOT_SUBSTEPS: s->substeps = (int)v->start; break;
        case SLOT_CONTROLLER: s->controller = (int)v->start; break;
        case SLOT_USE_FILTER: s->use_filter = (int)v->start; break;
        case SLOT_STOP_ON_FAULT: s->stop_on_fault = (int)v->start; break;
        case SLOT_HOLD_AFTER_STOP: s->hold_after_stop = (int)v->start; break;
        case SLOT_START_ON_COMMAND: s->start_on_command = (int)v->start; break;
        case SLOT_DIFFERENTIATE: s->differentiate = (int)v->start; break;
        case SLOT_COMMAND: s->command[v->index] = v->start; break;
        case SLOT_PARK: s->park = (int)v->start; break;
        case SLOT_SENSOR: s->sensors[v->index] = v->start; break;
        case SLOT_VOLTAGE_IN: s->voltage_in[v->index] = v->start; break;
        default: break;
        }
    }
}

/* the parameter entry of p[k] for messages: its key and the entry's place (1-based) */
static void parameter_name(int k, char *text, size_t size) {
    int offset = 0;
    for (int e = 0; e < MB_N_PARAM_ENTRIES; ++e) {
        const mb_param_entry *entry = &mb_param_layout[e];
        int n = entry->rows * entry->cols;
        if (k < offset + n) {
            int j = k - offset;
            if (n == 1)
                snprintf(text, size, "%s", entry->key);
            else if (entry->cols == 1)
                snprintf(text, size, "%s[%d]", entry->key, j + 1);
            else
                snprintf(text, size, "%s[%d,%d]", entry->key, j / entry->cols + 1, j % entry->cols + 1);
            return;
        }
        offset += n;
    }
    snprintf(text, size, "p[%d]", k);
}

#if MB_FMU_PART != MB_FMU_PLANT
static const char *const LOOP_ERRORS[] = {
    "",
    "an unknown controller",
    "the leg readings at the start are not finite, outside the strokes, or no pose has them",
    "the start command is not finite, or outside the workspace",
    "the parameters are no platform's",
};
#endif

/* The platform's parameters through libmb's check (mb_params_check: motionbase.Params' own, and
 * mb_loop_init's): a message names the variable and libmb's index and key. */
static fmi2Status check_parameters(instance *c) {
    mb_param_report report;
    char name[64], text[512];
    if (mb_params_check(c->s.p, &report) == MB_PARAM_OK) return fmi2OK;
    if (report.element < 0) /* the entry as a whole: its key names its variables */
        snprintf(name, sizeof name, "%s", mb_param_layout[report.entry].key);
    else
        parameter_name(report.index, name, sizeof name);
    mb_params_describe(&report, text, sizeof text);
    return fail(c, "parameter %s is refused: %s", name, text);
}

/* Set up the loop and the plant from the parameters and inputs as they are now. */
static fmi2Status initialize(instance *c) {
    fmu_state *s = &c->s;
    if (check_parameters(c) != fmi2OK) return fmi2Error;
    const double rate = s->p[MB_P_CONTROL_RATE_HZ];
    s->period_s = 1.0 / rate;
    period_state *now = &s->periods[0];
    memset(s->periods, 0, sizeof s->periods);
    s->current = 0;
    s->computed = 0;
    s->period = 0;
    s->logged_fault = -1;
    s->logged_parked = -1;
#if MB_FMU_PART != MB_FMU_CONTROLLER
    if (s->substeps < 1 || s->substeps > MB_PARAM_MAX_COUNT)
        return fail(c, "parameter simulation.substeps must be 1 to %d, got %d", MB_PARAM_MAX_COUNT, s->substeps);
    const int axis = mb_workspace_axis_outside(s->p, s->start_pose); /* the plant starts at rest there */
    if (axis >= 0) {
        static const char *const AXES[3] = {"z", "phi", "theta"};
        char low[64];
        parameter_name(MB_P_WORKSPACE_HEAVE + 2 * axis, low, sizeof low);
        return fail(c, "parameter start.%s = %g is outside the declared workspace [%g, %g] (%s and the next)",
                    AXES[axis], s->start_pose[axis], s->p[MB_P_WORKSPACE_HEAVE + 2 * axis],
                    s->p[MB_P_WORKSPACE_HEAVE + 2 * axis + 1], low);
    }
    memcpy(now->plant.p, s->p, sizeof now->plant.p);
    now->plant.substeps = s->substeps;
    if (exported_start(s)) { /* motionbase's own numbers, as mb.simulate starts from them */
        static const double start[MB_STATE_SIZE] = MB_FMU_START_STATE;
        memcpy(now->plant.state, start, sizeof start);
    } else if (!equilibrium(&now->plant, s->start_pose))
        return fail(c, "no currents hold the plant at rest at the start pose (%g, %g, %g)", s->start_pose[0],
                    s->start_pose[1], s->start_pose[2]);
#endif
#if MB_FMU_PART != MB_FMU_PLANT
    if (s->controller < MB_CONTROLLER_OPERATIONAL || s->controller > MB_CONTROLLER_PD)
        return fail(c, "parameter controller must be 0 (operational), 1 (joint) or 2 (pd), got %d", s->controller);
    double l[3], ld[3];
#if MB_FMU_PART == MB_FMU_CLOSED_LOOP
    mb_plant_sensors(&now->plant, l, ld);
#else
    memcpy(l, s->sensors, sizeof l);
    memcpy(ld, s->sensors + 3, sizeof ld);
#endif
    int error = mb_loop_init(&now->loop, s->p, s->controller, s->use_filter, s->stop_on_fault ? MB_STATUS_FAULTS : 0,
                             l, ld, s->start_on_command ? s->command : NULL, 0);
    if (error != MB_OK)
        return fail(c, "the supervised loop cannot start: %s (l = %g, %g, %g m, ld = %g, %g, %g m/s)",
                    LOOP_ERRORS[-error], l[0], l[1], l[2], ld[0], ld[1], ld[2]);
    now->loop.hold_after_stop = s->hold_after_stop;
    for (int k = 0; k < 3; ++k) now->last_pose[k] = isfinite(s->command[k]) ? s->command[k] : now->loop.governor.x[k];
#endif
    s->initialized = 1;
    return fmi2OK;
}

/* -- one period ---------------------------------------------------------------------------------- */

/* One period on `ps` from the present inputs: the state before it becomes the state after it,
 * with the period's voltages, F_a at its start and status. */
static void run_period(const fmu_state *s, period_state *ps) {
#if MB_FMU_PART != MB_FMU_PLANT
    double command[9];
    memcpy(command, s->command, sizeof command);
    if (s->differentiate) { /* backward differences of the pose inputs; a non-finite pose is libmb's to replace */
        for (int k = 0; k < 3; ++k) {
            const double rate = (command[k] - ps->last_pose[k]) / s->period_s;
            command[3 + k] = rate;
            command[6 + k] = (rate - ps->last_rate[k]) / s->period_s;
            if (isfinite(command[k])) ps->last_pose[k] = command[k], ps->last_rate[k] = rate;
        }
    }
    if (s->park) mb_loop_park(&ps->loop);
#endif
#if MB_FMU_PART == MB_FMU_CLOSED_LOOP
    double l[3], ld[3];
    mb_plant_sensors(&ps->plant, l, ld);
    ps->status = mb_loop_step(&ps->loop, l, ld, command, ps->v);
    mb_plant_advance(&ps->plant, ps->v, s->period_s, ps->force);
#elif MB_FMU_PART == MB_FMU_CONTROLLER
    ps->status = mb_loop_step(&ps->loop, s->sensors, s->sensors + 3, command, ps->v);
#else
    memcpy(ps->v, s->voltage_in, sizeof ps->v);
    mb_plant_advance(&ps->plant, ps->v, s->period_s, ps->force);
#endif
}

#if MB_FMU_PART == MB_FMU_CONTROLLER
/* The controller's present period, from the present inputs, into periods[1 - current], once: its
 * outputs are read before fmi2DoStep commits it (direct feedthrough). */
static void compute(fmu_state *s) {
    if (s->computed) return;
    period_state *next = &s->periods[1 - s->current];
    const period_state *now = &s->periods[s->current];
    memcpy(&next->loop, &now->loop, sizeof next->loop);
    memcpy(next->last_pose, now->last_pose, sizeof next->last_pose);
    memcpy(next->last_rate, now->last_rate, sizeof next->last_rate);
    run_period(s, next);
    s->computed = 1;
}
#endif

static double now_time(const fmu_state *s) { return s->start_time + (double)s->period * s->period_s; }

/* Log a stop's start and the park, once each (on fmi2SetDebugLogging's events). */
static void log_events(instance *c, const mb_loop *L) {
#if MB_FMU_PART != MB_FMU_PLANT
    fmu_state *s = &c->s;
    char text[256];
    if (L->fault_period >= 0 && L->fault_period != s->logged_fault && L->mode != MB_MODE_RUN) {
        s->logged_fault = (int)L->fault_period;
        describe_status(L->fault, text, sizeof text);
        log_message(c, fmi2OK, "logEvents", "t = %.6g s: %s", s->start_time + (double)L->fault_period * s->period_s,
                    L->fault ? "a fault starts a controlled stop" : "a park was requested");
        if (L->fault) log_message(c, fmi2OK, "logEvents", "the fault: %s", text);
    }
    if (L->parked_period >= 0 && L->parked_period != s->logged_parked) {
        s->logged_parked = L->parked_period;
        log_message(c, fmi2OK, "logEvents", "t = %.6g s: parked, verified at rest",
                    s->start_time + (double)L->parked_period * s->period_s);
    }
#else
    (void)c;
    (void)L;
#endif
}

/* Commit the present period and move on by one. */
static fmi2Status advance(instance *c) {
    fmu_state *s = &c->s;
#if MB_FMU_PART == MB_FMU_CONTROLLER
    compute(s);
    s->current = 1 - s->current;
    s->computed = 0;
    const period_state *after = &s->periods[s->current];
#else /* in place: the closed loop's and the plant's outputs are the last period's */
    period_state *after = &s->periods[s->current];
    run_period(s, after);
    for (int k = 0; k < MB_STATE_SIZE; ++k)
        if (!isfinite(after->plant.state[k])) {
            s->phase = PHASE_ERROR;
            return fail(c, "t = %.6g s: the plant's state went non-finite (the voltages: %g, %g, %g V)",
                        now_time(s), after->v[0], after->v[1], after->v[2]);
        }
#endif
    s->period += 1;
    log_events(c, &after->loop);
    return fmi2OK;
}

/* -- variables ----------------------------------------------------------------------------------- */

static int settable(const fmu_state *s, int slot) {
    int parameter = slot <= SLOT_DIFFERENTIATE;
    if (parameter) return s->phase == PHASE_INSTANTIATED || s->phase == PHASE_INITIALIZATION;
    return s->phase == PHASE_INSTANTIATED || s->phase == PHASE_INITIALIZATION || s->phase == PHASE_STEP;
}

static int is_input(int slot) { return slot >= SLOT_COMMAND && slot <= SLOT_VOLTAGE_IN; }

/* A value a variable can take: NaN is a lost reading or an invalid command, which libmb handles
 * (docs/safety.md); the plant cannot integrate a NaN voltage; parameters are checked at start. */
static fmi2Status check_real(instance *c, unsigned vr, const variable *v, double value) {
    if (v->slot == SLOT_VOLTAGE_IN && !isfinite(value))
        return fail(c, "input %s must be a finite voltage, got %g", variable_name(vr), value);
    if (v->slot == SLOT_P && isnan(value)) return fail(c, "parameter %s cannot be NaN", variable_name(vr));
    if (v->slot == SLOT_START_POSE && !isfinite(value))
        return fail(c, "parameter %s must be finite, got %g", variable_name(vr), value);
    if (v->slot == SLOT_COMMAND || v->slot == SLOT_SENSOR) {
        const unsigned bit = 1u << (v->slot == SLOT_SENSOR ? 9 + v->index : v->index);
        if (!isnan(value)) {
            c->s.nan_inputs &= ~bit;
            return fmi2OK;
        }
        if (!(c->s.nan_inputs & bit)) /* logged when it becomes NaN, not every period it stays so */
            log_message(c, fmi2Warning, "logStatusWarning", "t = %.6g s: input %s is NaN: %s", now_time(&c->s),
                        variable_name(vr),
                        v->slot == SLOT_SENSOR ? "a lost reading, replaced (status sensor_fault; a controlled stop)"
                                               : "an invalid command, replaced by the last finite one "
                                                 "(command_invalid)");
        c->s.nan_inputs |= bit;
        return fmi2Warning;
    }
    return fmi2OK;
}

static fmi2Status lookup(instance *c, const char *what, unsigned vr, int type, const variable **out) {
    static const char *const TYPES[] = {"Real", "Integer", "Boolean"};
    if (vr >= N_VARIABLES) return fail(c, "%s: no variable has value reference %u", what, vr);
    if (VARIABLES[vr].type != type)
        return fail(c, "%s: %s (value reference %u) is a %s", what, variable_name(vr), vr, TYPES[VARIABLES[vr].type]);
    *out = &VARIABLES[vr];
    return fmi2OK;
}

static double *real_slot(fmu_state *s, int slot) {
    switch (slot) {
    case SLOT_P: return s->p;
    case SLOT_START_POSE: return s->start_pose;
    case SLOT_COMMAND: return s->command;
    case SLOT_SENSOR: return s->sensors;
    case SLOT_VOLTAGE_IN: return s->voltage_in;
    default: return NULL;
    }
}

static int *int_slot(fmu_state *s, int slot) {
    switch (slot) {
    case SLOT_SUBSTEPS: return &s->substeps;
    case SLOT_CONTROLLER: return &s->controller;
    case SLOT_USE_FILTER: return &s->use_filter;
    case SLOT_STOP_ON_FAULT: return &s->stop_on_fault;
    case SLOT_HOLD_AFTER_STOP: return &s->hold_after_stop;
    case SLOT_START_ON_COMMAND: return &s->start_on_command;
    case SLOT_DIFFERENTIATE: return &s->differentiate;
    case SLOT_PARK: return &s->park;
    default: return NULL;
    }
}

/* outputs need the loop and plant set up: before fmi2ExitInitializationMode, from the parameters
 * and inputs as they are (again after any of them changes) */
static fmi2Status ready_for_outputs(instance *c) {
    fmu_state *s = &c->s;
    if (s->phase == PHASE_ERROR) return fail(c, "the FMU is in an error state: fmi2Reset or fmi2FreeInstance");
    if (s->phase == PHASE_INSTANTIATED)
        return fail(c, "outputs are available from fmi2EnterInitializationMode on");
    if (!s->initialized) return initialize(c);
    return fmi2OK;
}

static fmi2Status get_output(instance *c, const variable *v, double *out) {
    fmu_state *s = &c->s;
    fmi2Status status = ready_for_outputs(c);
    if (status != fmi2OK) return status;
    period_state *now = &s->periods[s->current];
    const int k = v->index;
    double l[3], ld[3], governed[9];
    switch (v->slot) {
    case SLOT_STATE: *out = now->plant.state[k]; return fmi2OK;
    case SLOT_LENGTHS:
    case SLOT_RATES:
        mb_plant_sensors(&now->plant, l, ld);
        *out = v->slot == SLOT_LENGTHS ? l[k] : ld[k];
        return fmi2OK;
    default: break;
    }
#if MB_FMU_PART == MB_FMU_CONTROLLER
    compute(s); /* direct feedthrough: the present period, from the present readings and command */
    const period_state *next = &s->periods[1 - s->current];
#else
    const period_state *next = now; /* the period just completed (zeros at the start) */
#endif
    switch (v->slot) {
    case SLOT_VOLTAGE: *out = next->v[k]; break;
    case SLOT_FORCE: *out = next->force[k]; break;
    case SLOT_STATUS: *out = next->status; break;
    case SLOT_MODE: *out = next->loop.mode; break;
    case SLOT_GOVERNED:
        mb_loop_command(&next->loop, governed);
        *out = governed[k];
        break;
    case SLOT_ESTIMATE: *out = next->loop.info[MB_INFO_X_HAT + k]; break;
    case SLOT_READINGS: *out = k < 3 ? next->loop.last_l[k] : next->loop.last_ld[k - 3]; break;
    default: return fail(c, "internal: no output in slot %d", v->slot);
    }
    return fmi2OK;
}

/* -- the FMI functions --------------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean logging_on, size_t n_categories,
                               const fmi2String categories[]) {
    instance *c = component;
    if (c == NULL) return fmi2Error;
    static const char *const KNOWN[] = {"logEvents", "logStatusWarning", "logStatusError"};
    if (n_categories > 0 && categories == NULL) return fail(c, "fmi2SetDebugLogging: no categories");
    for (size_t k = 0; k < n_categories; ++k) {
        int known = 0;
        for (size_t j = 0; j < sizeof KNOWN / sizeof KNOWN[0]; ++j)
            known |= categories[k] && !strcmp(categories[k], KNOWN[j]);
        if (!known)
            return fail(c, "fmi2SetDebugLogging: unknown log category %s (logEvents, logStatusWarning, logStatusError)",
                        categories[k] ? categories[k] : "(null)");
    }
    c->debug_logging = logging_on ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instance_name, fmi2Type type, fmi2String guid, fmi2String resource_location,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging_on) {
    (void)resource_location;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) return NULL;
    instance scratch; /* for the messages before there is an instance */
    memset(&scratch, 0, sizeof scratch - sizeof scratch.s);
    scratch.logger = functions->logger;
    scratch.environment = functions->componentEnvironment;
    snprintf(scratch.name, sizeof scratch.name, "%s", instance_name ? instance_name : "motionbase");
    if (type != fmi2CoSimulation) {
        fail(&scratch, "fmi2Instantiate: this FMU is for co-simulation only");
        return NULL;
    }
    if (guid == NULL || strcmp(guid, MB_FMU_GUID) != 0) {
        fail(&scratch, "fmi2Instantiate: GUID %s is not this FMU's (%s): modelDescription.xml and binary differ",
             guid ? guid : "(null)", MB_FMU_GUID);
        return NULL;
    }
    instance *c = functions->allocateMemory(1, sizeof *c);
    if (c == NULL) {
        fail(&scratch, "fmi2Instantiate: out of memory");
        return NULL;
    }
    memset(c, 0, sizeof *c);
    c->logger = functions->logger;
    c->allocate = functions->allocateMemory;
    c->release = functions->freeMemory;
    c->environment = functions->componentEnvironment;
    memcpy(c->name, scratch.name, sizeof c->name);
    c->debug_logging = logging_on ? 1 : 0;
    defaults(&c->s);
    c->s.phase = PHASE_INSTANTIATED;
    return c;
}

void fmi2FreeInstance(fmi2Component component) {
    instance *c = component;
    if (c != NULL) c->release(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                               fmi2Real start_time, fmi2Boolean stop_time_defined, fmi2Real stop_time) {
    instance *c = component;
    (void)tolerance_defined;
    (void)tolerance;
    (void)stop_time_defined;
    (void)stop_time;
    if (c == NULL) return fmi2Error;
    if (c->s.phase != PHASE_INSTANTIATED) return fail(c, "fmi2SetupExperiment: only after fmi2Instantiate");
    if (!isfinite(start_time)) return fail(c, "fmi2SetupExperiment: the start time must be finite, got %g", start_time);
    c->s.start_time = start_time;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component) {
    instance *c = component;
    if (c == NULL) return fmi2Error;
    if (c->s.phase != PHASE_INSTANTIATED) return fail(c, "fmi2EnterInitializationMode: only after fmi2Instantiate");
    c->s.phase = PHASE_INITIALIZATION;
    c->s.initialized = 0;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component) {
    instance *c = component;
    if (c == NULL) return fmi2Error;
    if (c->s.phase != PHASE_INITIALIZATION)
        return fail(c, "fmi2ExitInitializationMode: only after fmi2EnterInitializationMode");
    if (!c->s.initialized && initialize(c) != fmi2OK) {
        c->s.phase = PHASE_ERROR;
        return fmi2Error;
    }
    c->s.phase = PHASE_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component component) {
    instance *c = component;
    if (c == NULL) return fmi2Error;
    if (c->s.phase != PHASE_STEP && c->s.phase != PHASE_INITIALIZATION)
        return fail(c, "fmi2Terminate: only after initialization");
    c->s.phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component component) {
    instance *c = component;
    if (c == NULL) return fmi2Error;
    memset(&c->s, 0, sizeof c->s);
    defaults(&c->s);
    c->s.phase = PHASE_INSTANTIATED;
    return fmi2OK;
}

static fmi2Status get_values(fmi2Component component, const fmi2ValueReference vr[], size_t n, int type,
                             fmi2Real *reals, fmi2Integer *integers, const char *what) {
    instance *c = component;
    if (c == NULL) return fmi2Error;
    if (n > 0 && (vr == NULL || (reals == NULL && integers == NULL))) return fail(c, "%s: no value references", what);
    fmu_state *s = &c->s;
    for (size_t j = 0; j < n; ++j) {
        const variable *v = NULL; /* set by lookup when it returns fmi2OK (GCC's -O3 cannot tell) */
        if (lookup(c, what, vr[j], type, &v) != fmi2OK) return fmi2Error;
        double value = 0;
        if (v->slot >= SLOT_STATE) {
            if (get_output(c, v, &value) != fmi2OK) return fmi2Error;
        } else if (type == TYPE_REAL) {
            value = real_slot(s, v->slot)[v->index];
        } else {
            value = *int_slot(s, v->slot);
        }
        if (type == TYPE_REAL)
            reals[j] = value;
        else
            integers[j] = (fmi2Integer)value;
    }
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    return get_values(c, vr, n, TYPE_REAL, value, NULL, "fmi2GetReal");
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]) {
    return get_values(c, vr, n, TYPE_INTEGER, NULL, value, "fmi2GetInteger");
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
    return get_values(c, vr, n, TYPE_BOOLEAN, NULL, value, "fmi2GetBoolean");
}

fmi2Status fmi2GetString(fmi2Component component, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
    (void)value;
    instance *c = component;
    if (c == NULL) return fmi2Error;
    if (n == 0) return fmi2OK;
    return fail(c, "fmi2GetString: this FMU has no String variables (value reference %u)", vr ? vr[0] : 0u);
}

/* after a change: a parameter or an input changes the set-up before the start, an input the period */
static void changed(fmu_state *s, int slot) {
    if (s->phase != PHASE_STEP) s->initialized = 0;
    if (is_input(slot)) s->computed = 0;
}

static fmi2Status set_values(fmi2Component component, const fmi2ValueReference vr[], size_t n, int type,
                             const fmi2Real *reals, const fmi2Integer *integers, const char *what) {
    instance *c = component;
    if (c == NULL) return fmi2Error;
    if (n > 0 && (vr == NULL || (reals == NULL && integers == NULL))) return fail(c, "%s: no values", what);
    fmu_state *s = &c->s;
    fmi2Status result = fmi2OK;
    for (size_t j = 0; j < n; ++j) {
        const variable *v = NULL; /* set by lookup when it returns fmi2OK (GCC's -O3 cannot tell) */
        if (lookup(c, what, vr[j], type, &v) != fmi2OK) return fmi2Error;
        if (v->slot >= SLOT_STATE) return fail(c, "%s: %s is an output", what, variable_name(vr[j]));
        if (!settable(s, v->slot)) {
            if (v->slot <= SLOT_DIFFERENTIATE)
                return fail(c, "%s: %s is a parameter fixed at initialization; it can be set only before "
                               "fmi2ExitInitializationMode", what, variable_name(vr[j]));
            return fail(c, "%s: input %s cannot be set after fmi2Terminate or an error", what, variable_name(vr[j]));
        }
        if (type == TYPE_REAL) {
            fmi2Status check = check_real(c, vr[j], v, reals[j]);
            if (check == fmi2Error) return fmi2Error;
            if (check > result) result = check;
            double *slot = real_slot(s, v->slot);
            if (slot[v->index] != reals[j] || isnan(reals[j])) changed(s, v->slot);
            slot[v->index] = reals[j];
        } else {
            int value = integers[j];
            if (type == TYPE_BOOLEAN) value = value ? 1 : 0;
            int *slot = int_slot(s, v->slot);
            if (*slot != value) changed(s, v->slot);
            *slot = value;
        }
    }
    return result;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    return set_values(c, vr, n, TYPE_REAL, value, NULL, "fmi2SetReal");
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]) {
    return set_values(c, vr, n, TYPE_INTEGER, NULL, value, "fmi2SetInteger");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
    return set_values(c, vr, n, TYPE_BOOLEAN, NULL, value, "fmi2SetBoolean");
}

fmi2Status fmi2SetString(fmi2Component component, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
    (void)value;
    instance *c = component;
    if (c == NULL) return fmi2Error;
    if (n == 0) return fmi2OK;
    return fail(c, "fmi2SetString: this FMU has no String variables (value reference %u)", vr ? vr[0] : 0u);
}

/* A state restored (fmi2SetFMUstate, fmi2DeSerializeFMUstate) is checked as fully as a fresh one:
 * its phase and flags in range, its inputs what fmi2SetReal accepts, and once set up, its parameters
 * through libmb's check, its loop (mb_loop_check) and plant (mb_plant_check) those they make from
 * them, every index and counter in range. A state that is not one this FMU can be in is refused
 * with fmi2Error: bytes from a file or a network are not trusted to index anything. */
static int flag01(int value) { return value == 0 || value == 1; }

static const char *state_problem(const fmu_state *s) {
    if (s->magic != STATE_MAGIC || s->size != sizeof *s) return "not a state of this FMU (its header)";
    if (s->phase < PHASE_INSTANTIATED || s->phase > PHASE_ERROR) return "its phase";
    if (!flag01(s->initialized) || !flag01(s->current) || !flag01(s->computed)) return "its set-up flags";
    if ((s->phase == PHASE_STEP || s->phase == PHASE_TERMINATED) && !s->initialized) return "its set-up flags";
    if (!flag01(s->use_filter) || !flag01(s->stop_on_fault) || !flag01(s->hold_after_stop) ||
        !flag01(s->start_on_command) || !flag01(s->differentiate) || !flag01(s->park))
        return "a Boolean variable";
    for (int k = 0; k < MB_N_PARAMS; ++k)
        if (isnan(s->p[k])) return "a NaN parameter";
    for (int k = 0; k < 3; ++k)
        if (!isfinite(s->start_pose[k]) || !isfinite(s->voltage_in[k])) return "a start pose or voltage input";
    if (!isfinite(s->start_time) || (s->nan_inputs >> 15) != 0) return "its start time or input flags";
    if (!s->initialized || s->phase == PHASE_ERROR) return NULL; /* set up again from the variables before any use */
    /* set up: as initialize() leaves it, and as the periods since have */
    mb_param_report report;
    if (mb_params_check(s->p, &report) != MB_PARAM_OK) return "its parameters (libmb's check)";
    if (!(s->period_s == 1.0 / s->p[MB_P_CONTROL_RATE_HZ]) || s->period < 0 ||
        !isfinite(s->start_time + (double)s->period * s->period_s))
        return "its period";
    if (s->logged_fault < -1 || s->logged_parked < -1 || s->logged_fault > s->period || s->logged_parked > s->period)
        return "its logged events";
    const period_state *now = &s->periods[s->current];
    for (int k = 0; k < 3; ++k)
        if (!isfinite(now->v[k]) || !isfinite(now->force[k]) || !isfinite(now->last_pose[k]) ||
            !isfinite(now->last_rate[k]))
            return "its last period's outputs";
#if MB_FMU_PART != MB_FMU_CONTROLLER
    if (s->substeps < 1 || s->substeps > MB_PARAM_MAX_COUNT || mb_workspace_axis_outside(s->p, s->start_pose) >= 0)
        return "its substeps or start pose";
    if (mb_plant_check(&now->plant) != MB_OK || now->plant.substeps != s->substeps ||
        memcmp(now->plant.p, s->p, sizeof s->p) != 0)
        return "its plant (libmb's check)";
#endif
#if MB_FMU_PART != MB_FMU_PLANT
    if (s->controller < MB_CONTROLLER_OPERATIONAL || s->controller > MB_CONTROLLER_PD) return "its controller";
    for (int j = 0; j < 1 + (MB_FMU_PART == MB_FMU_CONTROLLER && s->computed); ++j) { /* the present period too */
        const mb_loop *L = &s->periods[j == 0 ? s->current : 1 - s->current].loop;
        if (mb_loop_check(L) != MB_OK || memcmp(L->p, s->p, sizeof s->p) != 0 || L->controller != s->controller ||
            L->use_filter != s->use_filter || L->stop_mask != (s->stop_on_fault ? MB_STATUS_FAULTS : 0) ||
            L->hold_after_stop != s->hold_after_stop || L->ungoverned || L->period != s->period + j)
            return "its supervised loop (libmb's check)";
    }
#endif
    return NULL;
}

/* FMU states: copies of the plain state */
fmi2Status fmi2GetFMUstate(fmi2Component component, fmi2FMUstate *state) {
    instance *c = component;
    if (c == NULL || state == NULL) return fmi2Error;
    fmu_state *copy = *state != NULL ? *state : c->allocate(1, sizeof *copy);
    if (copy == NULL) return fail(c, "fmi2GetFMUstate: out of memory");
    memcpy(copy, &c->s, sizeof *copy);
    copy->magic = STATE_MAGIC;
    copy->size = (unsigned)sizeof *copy;
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component component, fmi2FMUstate state) {
    instance *c = component;
    if (c == NULL) return fmi2Error;
    const fmu_state *copy = state;
    if (copy == NULL) return fail(c, "fmi2SetFMUstate: no state");
    const char *problem = state_problem(copy);
    if (problem != NULL) return fail(c, "fmi2SetFMUstate: not a state this FMU can be in: %s", problem);
    memcpy(&c->s, copy, sizeof c->s);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component component, fmi2FMUstate *state) {
    instance *c = component;
    if (c == NULL || state == NULL) return fmi2Error;
    if (*state != NULL) c->release(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component component, fmi2FMUstate state, size_t *size) {
    instance *c = component;
    if (c == NULL || size == NULL) return fmi2Error;
    (void)state;
    *size = sizeof(fmu_state);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component component, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    instance *c = component;
    if (c == NULL) return fmi2Error;
    const fmu_state *copy = state;
    if (copy == NULL || copy->magic != STATE_MAGIC) return fail(c, "fmi2SerializeFMUstate: not a state of this FMU");
    if (size < sizeof *copy) return fail(c, "fmi2SerializeFMUstate: %zu bytes, %zu needed", size, sizeof *copy);
    memcpy(bytes, copy, sizeof *copy);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component component, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state) {
    instance *c = component;
    if (c == NULL || state == NULL) return fmi2Error;
    if (bytes == NULL || size != sizeof(fmu_state))
        return fail(c, "fmi2DeSerializeFMUstate: not a state of this FMU (%zu bytes, %zu expected)", size,
                    sizeof(fmu_state));
    fmu_state *copy = c->allocate(1, sizeof *copy); /* checked before it replaces anything */
    if (copy == NULL) return fail(c, "fmi2DeSerializeFMUstate: out of memory");
    memcpy(copy, bytes, sizeof *copy);
    const char *problem = state_problem(copy);
    if (problem != NULL) {
        c->release(copy);
        return fail(c, "fmi2DeSerializeFMUstate: not a state this FMU can be in: %s", problem);
    }
    if (*state != NULL) {
        memcpy(*state, copy, sizeof *copy);
        c->release(copy);
    } else {
        *state = copy;
    }
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component component, const fmi2ValueReference unknown[], size_t n_unknown,
                                        const fmi2ValueReference known[], size_t n_known, const fmi2Real dv_known[],
                                        fmi2Real dv_unknown[]) {
    (void)unknown, (void)n_unknown, (void)known, (void)n_known, (void)dv_known, (void)dv_unknown;
    return fail(component, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative = false)");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)n, (void)order, (void)value;
    return fail(component, "fmi2SetRealInputDerivatives: the inputs are held over a period (canInterpolateInputs = "
                           "false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component component, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)n, (void)order, (void)value;
    return fail(component, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder = 0)");
}

fmi2Status fmi2DoStep(fmi2Component component, fmi2Real t, fmi2Real h, fmi2Boolean no_set_prior) {
    instance *c = component;
    (void)no_set_prior;
    if (c == NULL) return fmi2Error;
    fmu_state *s = &c->s;
    if (s->phase == PHASE_ERROR) return fail(c, "fmi2DoStep: the FMU is in an error state: fmi2Reset or free it");
    if (s->phase != PHASE_STEP)
        return fail(c, "fmi2DoStep: only after fmi2ExitInitializationMode, before fmi2Terminate");
    const double T = s->period_s, at = now_time(s);
    if (!(isfinite(t) && fabs(t - at) <= TIME_TOLERANCE * T))
        return fail(c, "fmi2DoStep: the communication point %.17g s is not this FMU's time %.17g s (period %ld of "
                       "%g s)",
                    t, at, s->period, T);
    if (!(isfinite(h) && h >= T * (1 - TIME_TOLERANCE)))
        return fail(c, "fmi2DoStep: the communication step %.17g s is finer than the control period %g s "
                       "(control.rate_hz = %g): libmb steps once per period; use a step of %g s or a multiple",
                    h, T, 1 / T, T);
    const double periods = floor(h / T + 0.5);
    if (!(fabs(h - periods * T) <= TIME_TOLERANCE * T) || periods > 1e12)
        return fail(c, "fmi2DoStep: the communication step %.17g s is not a whole number of control periods of %g s",
                    h, T);
    for (long k = 0; k < (long)periods; ++k)
        if (advance(c) != fmi2OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component component) {
    return fail(component, "fmi2CancelStep: fmi2DoStep never returns fmi2Pending here");
}

fmi2Status fmi2GetStatus(fmi2Component component, const fmi2StatusKind kind, fmi2Status *value) {
    (void)kind, (void)value;
    return fail(component, "fmi2GetStatus: fmi2DoStep never returns fmi2Pending here");
}

fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind kind, fmi2Real *value) {
    instance *c = component;
    if (c == NULL || value == NULL) return fmi2Error;
    if (kind != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = now_time(&c->s);
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component component, const fmi2StatusKind kind, fmi2Integer *value) {
    (void)component, (void)kind, (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component component, const fmi2StatusKind kind, fmi2Boolean *value) {
    instance *c = component;
    if (c == NULL || value == NULL) return fmi2Error;
    if (kind != fmi2Terminated) return fmi2Discard;
    *value = fmi2False; /* the FMU never asks to end the simulation: a parked platform stays parked */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component component, const fmi2StatusKind kind, fmi2String *value) {
    (void)component, (void)kind, (void)value;
    return fmi2Discard;
}
