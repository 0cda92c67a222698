/* motionbase._live: the Python binding of the live runner src/libmb/mb_live.{c,h}.
 *
 * A thin binding: Python checks and builds the configuration (motionbase/apps/live.py), hands the
 * matrices over once, pushes events (and, with the MPC's cueing, jerks) and drains the trace and the
 * MPC's step records; no Python runs per control period.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "mb_live.h"

typedef struct {
    PyObject_HEAD mb_live *live;
    int started, stopped;
} Runner;

/* the runner's state, or NULL with a RuntimeError: a Runner made by Runner.__new__ alone has none,
 * and every method would dereference it */
static mb_live *live_of(Runner *self) {
    if (self->live == NULL)
        PyErr_SetString(PyExc_RuntimeError, "this Runner was not initialised: make it with Runner(config)");
    return self->live;
}

static int get_doubles(PyObject *dict, const char *key, double *out, Py_ssize_t n) {
    PyObject *item = PyDict_GetItemString(dict, key);
    if (item == NULL) {
        PyErr_Format(PyExc_KeyError, "missing %s", key);
        return -1;
    }
    Py_buffer view;
    if (PyObject_GetBuffer(item, &view, PyBUF_C_CONTIGUOUS) < 0) return -1;
    if (view.len != n * (Py_ssize_t)sizeof(double)) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd float64 values, got %zd bytes", key, n, view.len);
        PyBuffer_Release(&view);
        return -1;
    }
    memcpy(out, view.buf, (size_t)view.len);
    PyBuffer_Release(&view);
    return 0;
}

static long get_long(PyObject *dict, const char *key, int *error) {
    PyObject *item = PyDict_GetItemString(dict, key);
    if (item == NULL) {
        PyErr_Format(PyExc_KeyError, "missing %s", key);
        *error = 1;
        return 0;
    }
    long value = PyLong_AsLong(item);
    if (value == -1 && PyErr_Occurred()) *error = 1;
    return value;
}

static int Runner_init(Runner *self, PyObject *args, PyObject *kwargs) {
    PyObject *cfg_dict;
    (void)kwargs;
    if (!PyArg_ParseTuple(args, "O!", &PyDict_Type, &cfg_dict)) return -1;
    if (self->live != NULL) { /* a second __init__ would orphan the first one's state and its thread */
        PyErr_SetString(PyExc_RuntimeError, "this Runner is initialised already: make a new one");
        return -1;
    }
    mb_live_config cfg;
    memset(&cfg, 0, sizeof cfg);
    int error = 0;
    cfg.n = (int)get_long(cfg_dict, "n", &error);
    cfg.every = (int)get_long(cfg_dict, "every", &error);
    cfg.substeps = (int)get_long(cfg_dict, "substeps", &error);
    cfg.controller = (int)get_long(cfg_dict, "controller", &error);
    cfg.use_filter = (int)get_long(cfg_dict, "use_filter", &error);
    cfg.stop_mask = (int)get_long(cfg_dict, "stop_mask", &error);
    cfg.hold_after_stop = (int)get_long(cfg_dict, "hold_after_stop", &error);
    cfg.washout_periods = get_long(cfg_dict, "washout_periods", &error);
    cfg.ramp_periods = get_long(cfg_dict, "ramp_periods", &error);
    cfg.end_periods = get_long(cfg_dict, "end_periods", &error);
    cfg.decimate = (int)get_long(cfg_dict, "decimate", &error);
    cfg.drive_fd = (int)get_long(cfg_dict, "drive_fd", &error);
    cfg.cueing = (int)get_long(cfg_dict, "cueing", &error);
    cfg.step_periods = get_long(cfg_dict, "step_periods", &error);
    cfg.sample_every = get_long(cfg_dict, "sample_every", &error);
    if (error) return -1;
    if (cfg.n < 1 || cfg.n > MB_LIVE_MAX_STATES || cfg.every < 1) {
        PyErr_SetString(PyExc_ValueError, "washout: bad state count or grid");
        return -1;
    }
    const Py_ssize_t n = cfg.n, m = MB_LIVE_INPUTS, every = cfg.every;
    double scalars[4];
    double *big = PyMem_Malloc(sizeof(double) * (size_t)(n * n + 2 * n * m + every * (n * n + 2 * n * m) + 3 * m * n));
    if (big == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    double *phi = big, *f1 = phi + n * n, *f2 = f1 + n * m, *phi_j = f2 + n * m, *f1_j = phi_j + every * n * n,
           *f2_j = f1_j + every * n * m, *outputs = f2_j + every * n * m;
    int bad = get_doubles(cfg_dict, "p", cfg.p, MB_N_PARAMS) || get_doubles(cfg_dict, "plant_p", cfg.plant_p, MB_N_PARAMS) ||
              get_doubles(cfg_dict, "plant_state", cfg.plant_state, MB_STATE_SIZE) ||
              get_doubles(cfg_dict, "phi", phi, n * n) || get_doubles(cfg_dict, "f1", f1, n * m) ||
              get_doubles(cfg_dict, "f2", f2, n * m) || get_doubles(cfg_dict, "phi_j", phi_j, every * n * n) ||
              get_doubles(cfg_dict, "f1_j", f1_j, every * n * m) || get_doubles(cfg_dict, "f2_j", f2_j, every * n * m) ||
              get_doubles(cfg_dict, "outputs", outputs, 3 * m * n) || get_doubles(cfg_dict, "low", cfg.low, 3) ||
              get_doubles(cfg_dict, "high", cfg.high, 3) || get_doubles(cfg_dict, "scalars", scalars, 3) ||
              get_doubles(cfg_dict, "brake_rate", &cfg.brake_rate, 1) ||
              get_doubles(cfg_dict, "jerk_bound", cfg.jerk_bound, MB_LIVE_AXES) ||
              get_doubles(cfg_dict, "acceleration_bound", cfg.acceleration_bound, MB_LIVE_AXES);
    if (bad) {
        PyMem_Free(big);
        return -1;
    }
    cfg.h = scalars[0];
    cfg.knee = scalars[1];
    cfg.tilt_step = scalars[2];
    cfg.phi = phi, cfg.f1 = f1, cfg.f2 = f2, cfg.phi_j = phi_j, cfg.f1_j = f1_j, cfg.f2_j = f2_j, cfg.outputs = outputs;
    self->live = PyMem_Calloc(1, sizeof(mb_live));
    if (self->live == NULL) {
        PyMem_Free(big);
        PyErr_NoMemory();
        return -1;
    }
    int status = mb_live_init(self->live, &cfg);
    PyMem_Free(big);
    if (status != MB_OK) {
        PyMem_Free(self->live);
        self->live = NULL;
        PyErr_Format(PyExc_ValueError,
                     "the live runner could not start (error %d: readings, command, arguments or parameters)", status);
        return -1;
    }
    return 0;
}

static void Runner_dealloc(Runner *self) {
    if (self->live != NULL) {
        if (self->started && !self->stopped) {
            Py_BEGIN_ALLOW_THREADS mb_live_stop(self->live);
            Py_END_ALLOW_THREADS
        }
        mb_live_free(self->live);
        PyMem_Free(self->live);
    }
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyObject *Runner_push(Runner *self, PyObject *args) {
    int kind;
    long seq, period;
    double u[MB_LIVE_INPUTS];
    mb_live *L = live_of(self);
    if (L == NULL || !PyArg_ParseTuple(args, "illddddd", &kind, &seq, &period, &u[0], &u[1], &u[2], &u[3], &u[4]))
        return NULL;
    mb_live_event e = {period, kind, seq, {u[0], u[1], u[2], u[3], u[4]}};
    return PyBool_FromLong(mb_live_push(L, &e) == 0);
}

static PyObject *Runner_push_jerks(Runner *self, PyObject *args) {
    long period;
    double j[MB_LIVE_AXES];
    mb_live *L = live_of(self);
    if (L == NULL || !PyArg_ParseTuple(args, "lddd", &period, &j[0], &j[1], &j[2])) return NULL;
    return PyBool_FromLong(mb_live_push_jerks(L, period, j) == 0);
}

enum { STEP_WIDTH = 2 + MB_LIVE_AXES + MB_LIVE_INPUTS }; /* period, source, jerks, inputs */

static PyObject *Runner_drain_steps(Runner *self, PyObject *Py_UNUSED(ignored)) {
    /* the MPC's step records as bytes of float64 rows (period, source, jerks (3), inputs (5)): the
     * ones ready, converted one at a time, so a poll (every MPC_POLL near a boundary) allocates
     * its records' bytes only, not a buffer for the ring's MB_LIVE_STEPS */
    mb_live *L = live_of(self);
    if (L == NULL) return NULL;
    const long n = mb_live_steps_ready(L);
    PyObject *out = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)n * STEP_WIDTH * (Py_ssize_t)sizeof(double));
    if (out == NULL) return NULL;
    double *at = (double *)PyBytes_AS_STRING(out);
    mb_live_step record;
    for (long k = 0; k < n; ++k, at += STEP_WIDTH) {
        mb_live_drain_steps(L, &record, 1); /* one of the n ready: only this thread takes them */
        at[0] = (double)record.period;
        at[1] = (double)record.source;
        memcpy(at + 2, record.jerk, sizeof record.jerk);
        memcpy(at + 2 + MB_LIVE_AXES, record.inputs, sizeof record.inputs);
    }
    return out;
}

static PyObject *Runner_drain(Runner *self, PyObject *Py_UNUSED(ignored)) {
    /* (rows as bytes of float64, applied as bytes of int64 pairs): the ones ready, so a pass
     * allocates what it drains (a few rows at the session's pace), not the ring's MB_LIVE_RING
     * rows (21 MB); both allocated before either drains, so a failure loses no record */
    mb_live *L = live_of(self);
    if (L == NULL) return NULL;
    const long n_applied = mb_live_applied_ready(L), n_rows = mb_live_rows_ready(L);
    PyObject *applied = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)n_applied * 2 * (Py_ssize_t)sizeof(long));
    PyObject *rows =
        PyBytes_FromStringAndSize(NULL, (Py_ssize_t)n_rows * MB_LIVE_ROW_WIDTH * (Py_ssize_t)sizeof(double));
    if (rows == NULL || applied == NULL) {
        Py_XDECREF(rows);
        Py_XDECREF(applied);
        return NULL;
    }
    mb_live_drain_applied(L, (long *)PyBytes_AS_STRING(applied), n_applied);
    mb_live_drain_rows(L, (double *)PyBytes_AS_STRING(rows), n_rows);
    return Py_BuildValue("(NN)", rows, applied);
}

static PyObject *Runner_run_until(Runner *self, PyObject *args) {
    long period, ran;
    mb_live *L = live_of(self);
    if (L == NULL || !PyArg_ParseTuple(args, "l", &period)) return NULL;
    if (self->started) {
        PyErr_SetString(PyExc_RuntimeError, "run_until is for virtual time; this runner runs in real time");
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS ran = mb_live_run_until(L, period);
    Py_END_ALLOW_THREADS return PyLong_FromLong(ran);
}

static PyObject *Runner_start(Runner *self, PyObject *Py_UNUSED(ignored)) {
    mb_live *L = live_of(self);
    if (L == NULL) return NULL;
    if (self->started) {
        PyErr_SetString(PyExc_RuntimeError, "already started");
        return NULL;
    }
    int error = mb_live_start(L);
    if (error != 0) {
        errno = error;
        return PyErr_SetFromErrno(PyExc_OSError);
    }
    self->started = 1;
    Py_RETURN_NONE;
}

static PyObject *Runner_stop(Runner *self, PyObject *Py_UNUSED(ignored)) {
    if (self->started && !self->stopped) {
        Py_BEGIN_ALLOW_THREADS mb_live_stop(self->live);
        Py_END_ALLOW_THREADS self->stopped = 1;
    }
    Py_RETURN_NONE;
}

static PyObject *histogram_list(const long *h) {
    /* the non-empty bins as {microseconds: count} */
    PyObject *d = PyDict_New();
    for (int k = 0; d != NULL && k < MB_LIVE_BINS; ++k)
        if (h[k] != 0) {
            PyObject *key = PyLong_FromLong(k), *value = PyLong_FromLong(h[k]);
            if (key == NULL || value == NULL || PyDict_SetItem(d, key, value) < 0) {
                Py_XDECREF(key);
                Py_XDECREF(value);
                Py_DECREF(d);
                return NULL;
            }
            Py_DECREF(key);
            Py_DECREF(value);
        }
    return d;
}

static PyObject *Runner_stats(Runner *self, PyObject *Py_UNUSED(ignored)) {
    const mb_live *L = live_of(self);
    if (L == NULL) return NULL;
    const mb_live_stats *s = &L->stats;
    return Py_BuildValue(
        "{s:l,s:l,s:l,s:l,s:l,s:d,s:d,s:d,s:d,s:d,s:d,s:d,s:i,s:L,s:N,s:N,s:l,s:l,s:l,s:l,s:l,s:l}", "periods",
        s->periods, "late", s->late,
        "overflow_rows", s->overflow_rows, "drive_sent", s->drive_sent, "drive_errors", s->drive_errors, "worst_lateness", s->worst_lateness, "worst_compute", s->worst_compute,
        "mean_compute", s->periods ? s->sum_compute / (double)s->periods : 0.0, "p999_lateness",
        mb_live_percentile(s->lateness, 0.999), "p999_compute", mb_live_percentile(s->compute, 0.999),
        "p50_lateness", mb_live_percentile(s->lateness, 0.5), "period_s", L->loop.period_s, "realtime_policy",
        L->realtime_policy, "start_ns", (long long)L->start_ns, "lateness_us", histogram_list(s->lateness),
        "compute_us", histogram_list(s->compute), "steps", s->steps, "steps_late", s->steps_late, "steps_rejected",
        s->steps_rejected, "steps_braked", s->steps_braked, "jerks_stale", s->jerks_stale, "overflow_steps",
        s->overflow_steps);
}

static PyObject *Runner_get_period(Runner *self, void *Py_UNUSED(closure)) {
    const mb_live *L = live_of(self);
    return L == NULL ? NULL : PyLong_FromLong(__atomic_load_n(&L->period, __ATOMIC_ACQUIRE));
}
static PyObject *Runner_get_done(Runner *self, void *Py_UNUSED(closure)) {
    const mb_live *L = live_of(self);
    return L == NULL ? NULL
                     : PyBool_FromLong(__atomic_load_n(&L->done, __ATOMIC_ACQUIRE) ||
                                       (self->started && !__atomic_load_n(&L->running, __ATOMIC_ACQUIRE)));
}
static PyObject *Runner_get_failed(Runner *self, void *Py_UNUSED(closure)) {
    const mb_live *L = live_of(self);
    return L == NULL ? NULL : PyBool_FromLong(L->failed);
}
static PyObject *Runner_get_mode(Runner *self, void *Py_UNUSED(closure)) {
    const mb_live *L = live_of(self);
    return L == NULL ? NULL : PyLong_FromLong(L->loop.mode);
}
static PyObject *Runner_get_start_ns(Runner *self, void *Py_UNUSED(closure)) {
    const mb_live *L = live_of(self);
    return L == NULL ? NULL : PyLong_FromLongLong(__atomic_load_n(&L->start_ns, __ATOMIC_ACQUIRE));
}

static PyMethodDef Runner_methods[] = {
    {"push", (PyCFunction)Runner_push, METH_VARARGS, "push(kind, seq, period, u0..u4) -> queued"},
    {"drain", (PyCFunction)Runner_drain, METH_NOARGS, "drain() -> (trace rows bytes, applied (seq, period) bytes), the ones ready"},
    {"push_jerks", (PyCFunction)Runner_push_jerks, METH_VARARGS, "push_jerks(period, j0, j1, j2) -> queued"},
    {"drain_steps", (PyCFunction)Runner_drain_steps, METH_NOARGS, "drain_steps() -> MPC step records, float64 bytes"},
    {"run_until", (PyCFunction)Runner_run_until, METH_VARARGS, "virtual time: run until a period (exclusive)"},
    {"start", (PyCFunction)Runner_start, METH_NOARGS, "start the real-time thread"},
    {"stop", (PyCFunction)Runner_stop, METH_NOARGS, "stop and join the real-time thread"},
    {"stats", (PyCFunction)Runner_stats, METH_NOARGS, "deadline statistics"},
    {NULL, NULL, 0, NULL}};

static PyGetSetDef Runner_getset[] = {{"period", (getter)Runner_get_period, NULL, "periods run", NULL},
                                      {"done", (getter)Runner_get_done, NULL, "the session ended", NULL},
                                      {"failed", (getter)Runner_get_failed, NULL, "the plant went non-finite", NULL},
                                      {"mode", (getter)Runner_get_mode, NULL, "the supervisor's mode", NULL},
                                      {"start_ns", (getter)Runner_get_start_ns, NULL, "CLOCK_MONOTONIC of period 0",
                                       NULL},
                                      {NULL, NULL, NULL, NULL, NULL}};

static PyTypeObject RunnerType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "motionbase._live.Runner",
    .tp_basicsize = sizeof(Runner),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "The live runner: washout, supervised loop and plant per control period (mb_live.h).",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Runner_init,
    .tp_dealloc = (destructor)Runner_dealloc,
    .tp_methods = Runner_methods,
    .tp_getset = Runner_getset,
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, .m_name = "motionbase._live", .m_doc = "The live runner (mb_live.h).", .m_size = -1};

PyMODINIT_FUNC PyInit__live(void) {
    if (PyType_Ready(&RunnerType) < 0) return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) return NULL;
    Py_INCREF(&RunnerType);
    if (PyModule_AddObject(m, "Runner", (PyObject *)&RunnerType) < 0 ||
        PyModule_AddIntConstant(m, "ROW_WIDTH", MB_LIVE_ROW_WIDTH) < 0 ||
        PyModule_AddIntConstant(m, "INPUT", MB_LIVE_INPUT) < 0 || PyModule_AddIntConstant(m, "LOSS", MB_LIVE_LOSS) < 0 ||
        PyModule_AddIntConstant(m, "END", MB_LIVE_END) < 0 || PyModule_AddIntConstant(m, "QUEUE", MB_LIVE_QUEUE) < 0 ||
        PyModule_AddIntConstant(m, "WASHOUT", MB_LIVE_WASHOUT) < 0 || PyModule_AddIntConstant(m, "MPC", MB_LIVE_MPC) < 0 ||
        PyModule_AddIntConstant(m, "STEP_WIDTH", STEP_WIDTH) < 0 || PyModule_AddIntConstant(m, "STEPS", MB_LIVE_STEPS) < 0 ||
        PyModule_AddIntConstant(m, "STEP_MPC", MB_LIVE_STEP_MPC) < 0 ||
        PyModule_AddIntConstant(m, "STEP_LATE", MB_LIVE_STEP_LATE) < 0 ||
        PyModule_AddIntConstant(m, "STEP_REJECTED", MB_LIVE_STEP_REJECTED) < 0 ||
        PyModule_AddIntConstant(m, "STEP_BRAKE", MB_LIVE_STEP_BRAKE) < 0 ||
        PyModule_AddIntConstant(m, "STEP_START", MB_LIVE_STEP_START) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
