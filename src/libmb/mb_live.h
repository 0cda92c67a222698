/* mb_live: the live runner of motionbase, plain C over libmb (docs/live.md).
 *
 * One control period at a time, on absolute real-time deadlines (a POSIX thread sleeping with
 * clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)) or in virtual time (no sleeping, for replay):
 *
 *   events   -> the stream's inputs, stream loss, the end of the session
 *   cueing   -> either the washout: the cueing filters (motionbase.studies.washout) advanced exactly per
 *               period, an input held at grid points, linear between them, so the command is
 *               continuous to its acceleration whatever the packets' timing;
 *               or the MPC (docs/live.md, "MPC cueing"): a jerk per axis and MPC step, computed
 *               one step ahead by another thread from the step records this runner publishes and
 *               integrated exactly per period; a jerk that is missing at its step (late) or not
 *               finite is replaced by a braking law computed here
 *   loop     -> mb_loop_step (governor, controller, supervisor) against the simulated plant
 *   records  -> deadline statistics (a fixed histogram), a decimated trace in a ring buffer
 *
 * The producer of events (Python's receive loop) and the consumer of the trace each own one end
 * of a single-producer single-consumer ring; nothing allocates or locks per period.
 */
#ifndef MB_LIVE_H
#define MB_LIVE_H

#include <pthread.h>

#include "mb_runtime.h"

#ifdef __cplusplus
extern "C" {
#endif

#define MB_LIVE_INPUTS 5      /* the washout's channels: heave, roll, pitch, tilt pitch, tilt roll */
#define MB_LIVE_MAX_STATES 64 /* washout states at most */
#define MB_LIVE_QUEUE 4096    /* events in flight (a power of two) */
#define MB_LIVE_RING 65536    /* trace rows and applied-event records buffered (a power of two) */
#define MB_LIVE_BINS 20000    /* lateness and compute-time histograms: 1 us bins, the last one open */
#define MB_LIVE_STEPS 1024    /* MPC jerks and step records in flight (a power of two): 51 s at 20 Hz */
#define MB_LIVE_AXES 3        /* the MPC's axes: heave, roll, pitch */

/* the cueing */
enum { MB_LIVE_WASHOUT = 0, MB_LIVE_MPC = 1 };

/* the kinds of events */
enum { MB_LIVE_INPUT = 1, MB_LIVE_LOSS = 2, MB_LIVE_END = 3 };

typedef struct {
    long period; /* virtual time: the period at which it applies; live: ignored (applied at once) */
    int kind;
    long seq;
    double u[MB_LIVE_INPUTS]; /* the washout's inputs, or the MPC's: f_x, f_y, f_z + g, p, q (m/s², rad/s) */
} mb_live_event;

/* MPC: the jerks (3) of the step that starts at `period`, pushed by the MPC's thread */
typedef struct {
    long period;
    double jerk[MB_LIVE_AXES];
} mb_live_jerks;

/* what the runner applied at an MPC step boundary */
enum {
    MB_LIVE_STEP_MPC = 0,      /* the MPC's jerks, in time */
    MB_LIVE_STEP_LATE = 1,     /* none in the queue at the boundary: the braking law (the jerks, if they come, are stale) */
    MB_LIVE_STEP_REJECTED = 2, /* not finite: the braking law */
    MB_LIVE_STEP_BRAKE = 3,    /* no MPC (the stream lost, the end): the braking law; no step record */
    MB_LIVE_STEP_START = 4     /* the MPC's start, at rest at neutral: jerk 0 */
};

/* MPC: the record of one step boundary, published by the runner for the MPC's thread */
typedef struct {
    long period; /* the boundary */
    int source;  /* MB_LIVE_STEP_* */
    double jerk[MB_LIVE_AXES];      /* applied from this boundary */
    double inputs[MB_LIVE_INPUTS];  /* the step just ended: the mean of the input sampled every sample_every periods */
} mb_live_step;

/* one trace row */
enum {
    MB_LIVE_ROW_PERIOD = 0,
    MB_LIVE_ROW_STATUS = 1,
    MB_LIVE_ROW_FLAGS = 2,     /* bit 0: stream lost, 1: resume pending, 2: ending, 3: MPC step braking (not the MPC's) */
    MB_LIVE_ROW_RAMP = 3,      /* the resume ramp's factor */
    MB_LIVE_ROW_RAW = 4,       /* 9: the cued (raw) command x, xd, xdd (x: heave, roll, pitch) */
    MB_LIVE_ROW_GOVERNED = 13, /* 9: the governed command */
    MB_LIVE_ROW_STATE = 22,    /* MB_STATE_SIZE: the plant before the period */
    MB_LIVE_ROW_VOLTAGE = 31,  /* 3 */
    MB_LIVE_ROW_LENGTHS = 34,  /* 3: what the controller was given */
    MB_LIVE_ROW_FORCE = 37,    /* 3: F_a at the period's start */
    MB_LIVE_ROW_WIDTH = 40
};

typedef struct {
    /* the loop */
    double p[MB_N_PARAMS], plant_p[MB_N_PARAMS];
    double plant_state[MB_STATE_SIZE]; /* the plant at the start */
    int substeps, controller, use_filter, stop_mask, hold_after_stop;
    /* the washout: n states, `every` control periods per grid step h; propagators over h and
     * over j control periods (j = 0 .. every - 1; row-major, j-th block at offset j * n * n or
     * j * n * MB_LIVE_INPUTS); outputs [C; C A; C A^2] (3 * MB_LIVE_INPUTS rows) */
    int n, every;
    double h;
    const double *phi, *f1, *f2, *phi_j, *f1_j, *f2_j, *outputs;
    double low[3], high[3], knee; /* the smooth limiter of the pose */
    double tilt_step; /* the tilt inputs (3, 4) move at most this much a grid step (Washout.limit_tilt_rate); 0: free */
    long washout_periods;         /* after a stream loss: the washout to neutral before the park */
    long ramp_periods;            /* the ramp of the input at the start and on resume */
    long end_periods;             /* after the end: the longest wait for a verified park */
    int decimate;                 /* a trace row every `decimate` periods */
    int drive_fd;                 /* a connected UDP socket for the drive datagram (docs/live.md), or -1 */
    /* the cueing: MB_LIVE_WASHOUT (the fields above) or MB_LIVE_MPC (these, and the ramp's and loss's periods) */
    int cueing;
    long step_periods;                      /* control periods per MPC step */
    long sample_every;                      /* the input sampled every so many periods (divides step_periods) */
    double brake_rate;                      /* rad/s: the braking law's triple pole (mb_brake_jerk) */
    double jerk_bound[MB_LIVE_AXES];        /* the braking law's jerk within these */
    double acceleration_bound[MB_LIVE_AXES]; /* and the acceleration at the next boundary */
} mb_live_config;

/* The drive datagram, sent every period to drive_fd: 104 bytes, little-endian, packed. */
#define MB_LIVE_DRIVE_MAGIC 0x5244424Du /* "MBDR" */
#define MB_LIVE_DRIVE_VERSION 1
#define MB_LIVE_DRIVE_SIZE 104

typedef struct {
    long periods, late, overflow_rows, drive_sent, drive_errors;
    long steps, steps_late, steps_rejected, steps_braked, jerks_stale, overflow_steps; /* MPC: boundaries by source */
    double worst_lateness, worst_compute; /* s */
    double sum_compute;                   /* s */
    long lateness[MB_LIVE_BINS], compute[MB_LIVE_BINS];
} mb_live_stats;

typedef struct {
    mb_live_config cfg;
    double *matrices; /* owned copies of the propagators and outputs */
    mb_loop loop;
    mb_plant plant;
    /* the washout */
    double w[MB_LIVE_MAX_STATES];
    double u_now[MB_LIVE_INPUTS], u_next[MB_LIVE_INPUTS]; /* at the grid points either side */
    double u_latest[MB_LIVE_INPUTS], u_pending[MB_LIVE_INPUTS];
    double ramp; /* the factor of the last grid input */
    /* the MPC */
    int mpc_starting, mpc_active;       /* start at the next period; the MPC's jerks are applied */
    long step_start, next_boundary;     /* the current step's first period, the next boundary */
    int step_source;                    /* MB_LIVE_STEP_* of the current step */
    double axis[MB_LIVE_AXES][3];       /* pose, rate, acceleration at the current step's start */
    double jerk[MB_LIVE_AXES];          /* the current step's jerk */
    double input_sum[MB_LIVE_INPUTS];   /* the samples of the current step */
    mb_live_jerks jerks[MB_LIVE_STEPS]; /* SPSC: the MPC's thread -> the runner */
    long jerks_head, jerks_tail;
    mb_live_step steps[MB_LIVE_STEPS];  /* SPSC: the runner -> the MPC's thread */
    long steps_head, steps_tail;
    /* the session */
    long period;
    int lost, resume_pending, ending, done, failed;
    long park_at, ramp_start, end_at;
    /* single-producer single-consumer rings (indices only grow; __atomic loads and stores) */
    mb_live_event queue[MB_LIVE_QUEUE];
    long queue_head, queue_tail;
    double *rows; /* MB_LIVE_RING * MB_LIVE_ROW_WIDTH */
    long rows_head, rows_tail;
    long applied[MB_LIVE_RING][2]; /* seq, period */
    long applied_head, applied_tail;
    /* real time */
    mb_live_stats stats;
    int stop_requested, running, realtime_policy;
    long long start_ns; /* CLOCK_MONOTONIC of period 0's deadline */
    pthread_t thread;
} mb_live;

/* Set up a session (allocates; mb_live_free releases). Returns MB_OK or an mb_loop_init error,
 * or MB_ERROR_ARGUMENT on a bad configuration. */
int mb_live_init(mb_live *live, const mb_live_config *cfg);
void mb_live_free(mb_live *live);

/* Python's side: queue an event (0, or -1 when the queue is full: counted by the caller). */
int mb_live_push(mb_live *live, const mb_live_event *event);
/* Trace rows and applied events ready to read: copy up to `max` of them out, return how many. */
long mb_live_drain_rows(mb_live *live, double *out, long max);
long mb_live_drain_applied(mb_live *live, long *out, long max);
/* MPC: the MPC's thread queues the jerks of the step at `period` (0, or -1 when full); drains step records. */
int mb_live_push_jerks(mb_live *live, long period, const double jerk[MB_LIVE_AXES]);
long mb_live_drain_steps(mb_live *live, mb_live_step *out, long max);
/* The consumer's side: how many trace rows, applied events or step records are ready now. The producer
 * only adds to them, so a drain of that many right after copies exactly that many: a reader can
 * size its buffer to what is there instead of to the ring. */
long mb_live_rows_ready(const mb_live *live);
long mb_live_applied_ready(const mb_live *live);
long mb_live_steps_ready(const mb_live *live);

/* Virtual time: run periods until `period` (exclusive), the end, or a failure; events apply at
 * their own periods. Returns the periods run. */
long mb_live_run_until(mb_live *live, long period);

/* Real time: start the thread (0, or an errno); stop it (after the end, or at once). */
int mb_live_start(mb_live *live);
void mb_live_stop(mb_live *live);

/* A percentile of a histogram, in s (the upper edge of its bin). */
double mb_live_percentile(const long *histogram, double share);

#ifdef __cplusplus
}
#endif

#endif /* MB_LIVE_H */
