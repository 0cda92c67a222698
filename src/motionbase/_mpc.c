/* motionbase._mpc: the CPython binding of the model-predictive cueing (src/libmb/mb_mpc.c).
 *
 * Thin. `solve` checks the QP's arrays (float64, C-contiguous, shapes), then runs one mb_mpc_solve
 * without the GIL and returns its status, iterations, residuals and the solve's own time in C
 * (CLOCK_MONOTONIC around mb_mpc_solve alone: wall, with any preemption; and the thread's CPU time).
 * `Stepper` is the whole receding-horizon step (mb_mpc_step): built once from the three axis models'
 * arrays (checked, and referenced so their memory lives as long as it), its work memory allocated
 * once; `step` converts its inputs, then runs the whole C step with the GIL released, so a Python
 * thread beside it (the live session's) runs meanwhile. The per-step records grow by doubling,
 * with the GIL held, before the step. The QP's arrays are read from the Python dict of
 * motionbase.studies.mpc (AxisModel.qp) in one place, `qp_from`.
 */
#define _POSIX_C_SOURCE 199309L
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <stddef.h>
#include <string.h>
#include <time.h>

#include "mb_mpc.h"

static int check(PyArrayObject *a, const char *name, npy_intp rows, npy_intp cols, int writable) {
    if (PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_IS_C_CONTIGUOUS(a)) {
        PyErr_Format(PyExc_TypeError, "%s: a C-contiguous float64 array is needed", name);
        return 0;
    }
    if (writable && !PyArray_ISWRITEABLE(a)) {
        PyErr_Format(PyExc_ValueError, "%s: must be writable", name);
        return 0;
    }
    npy_intp size = cols < 0 ? rows : rows * cols;
    if (PyArray_SIZE(a) != size) {
        PyErr_Format(PyExc_ValueError, "%s: %zd elements, expected %zd", name, (Py_ssize_t)PyArray_SIZE(a),
                     (Py_ssize_t)size);
        return 0;
    }
    return 1;
}

/* the array obj checked (rows x cols; cols < 0: a vector) and appended to keep, which holds it for as long as
 * its data pointer is used; NULL with an exception set otherwise */
static const double *kept(PyObject *obj, const char *name, npy_intp rows, npy_intp cols, PyObject *keep) {
    if (obj == NULL) {
        if (!PyErr_Occurred()) PyErr_Format(PyExc_KeyError, "%s is missing", name);
        return NULL;
    }
    if (!PyArray_Check(obj)) {
        PyErr_Format(PyExc_TypeError, "%s: a numpy array is needed", name);
        return NULL;
    }
    if (!check((PyArrayObject *)obj, name, rows, cols, 0) || PyList_Append(keep, obj) < 0) return NULL;
    return PyArray_DATA((PyArrayObject *)obj);
}

static PyObject *item(PyObject *dict, const char *key) {
    if (!PyDict_Check(dict)) {
        PyErr_Format(PyExc_TypeError, "%s: a dict is needed", key);
        return NULL;
    }
    return PyDict_GetItemString(dict, key);
}

/* The QP (mb_mpc.h) of an AxisModel.qp dict, for a model of ns states and a reference of nr entries: its
 * arrays checked and kept; the solver's settings are the caller's. The one place that reads the dict. */
static int qp_from(PyObject *qp_dict, int ns, int nr, PyObject *keep, mb_mpc_qp *qp) {
    PyObject *H = item(qp_dict, "H"), *rho = item(qp_dict, "rho"), *b = item(qp_dict, "b");
    if (H == NULL || rho == NULL || b == NULL || !PyArray_Check(H) || !PyArray_Check(rho) || !PyArray_Check(b) ||
        PyArray_NDIM((PyArrayObject *)H) != 2) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "qp: H (n x n), b (nx) and rho (m) arrays are needed");
        return 0;
    }
    const npy_intp n = PyArray_DIM((PyArrayObject *)H, 0), m = PyArray_SIZE((PyArrayObject *)rho);
    const npy_intp nx = PyArray_SIZE((PyArrayObject *)b), nout = n > 0 ? m / n - 1 : 0;
    if (nx < 1 || nx > MB_MPC_MAX_STATE) {
        PyErr_Format(PyExc_ValueError, "b: the recursion's state has %zd entries, 1 to %d are supported", (Py_ssize_t)nx,
                     MB_MPC_MAX_STATE);
        return 0;
    }
    if (n < 1 || m != (nout + 1) * n || nout < 1 || nout > nx) {
        PyErr_SetString(PyExc_ValueError, "rho: (nout + 1) n constraint rows are needed, 1 <= nout <= nx (the "
                                          "recursion's first states, then the jerks)");
        return 0;
    }
    qp->n = (int)n, qp->m = (int)m, qp->ns = ns, qp->nr = nr, qp->nx = (int)nx, qp->nout = (int)nout;
    return (qp->Minv = kept(item(qp_dict, "Minv"), "Minv", n, n, keep)) && (qp->H = kept(H, "H", n, n, keep)) &&
           (qp->A = kept(item(qp_dict, "A"), "A", nx, nx, keep)) && (qp->b = kept(b, "b", nx, -1, keep)) &&
           (qp->Fx = kept(item(qp_dict, "Fx"), "Fx", n, ns, keep)) &&
           (qp->Fr = kept(item(qp_dict, "Fr"), "Fr", n, nr, keep)) &&
           (qp->Gx = kept(item(qp_dict, "Gx"), "Gx", m, ns, keep)) &&
           (qp->lo = kept(item(qp_dict, "lo"), "lo", m, -1, keep)) &&
           (qp->hi = kept(item(qp_dict, "hi"), "hi", m, -1, keep)) && (qp->rho = kept(rho, "rho", m, -1, keep));
}

static double elapsed(const struct timespec *a, const struct timespec *b) {
    return (double)(b->tv_sec - a->tv_sec) + 1e-9 * (double)(b->tv_nsec - a->tv_nsec);
}

static PyObject *solve(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *qp_dict;
    PyArrayObject *s, *r, *u, *z, *y, *work;
    mb_mpc_qp qp;
    if (!PyArg_ParseTuple(args, "OO!O!O!O!O!O!dddidiii", &qp_dict, &PyArray_Type, &s, &PyArray_Type, &r, &PyArray_Type,
                          &u, &PyArray_Type, &z, &PyArray_Type, &y, &PyArray_Type, &work, &qp.sigma, &qp.alpha, &qp.eps,
                          &qp.max_iter, &qp.accept, &qp.block, &qp.checked, &qp.hard))
        return NULL;
    PyObject *keep = PyList_New(0);
    if (keep == NULL) return NULL;
    if (!qp_from(qp_dict, (int)PyArray_SIZE(s), (int)PyArray_SIZE(r), keep, &qp) ||
        !check(s, "s", qp.ns, -1, 0) || !check(r, "r", qp.nr, -1, 0) || !check(u, "u", qp.n, -1, 1) ||
        !check(z, "z", qp.m, -1, 1) || !check(y, "y", qp.m, -1, 1) || !check(work, "work", 2 * qp.n + 2 * qp.m, -1, 1)) {
        Py_DECREF(keep);
        return NULL;
    }
    if (qp.max_iter < 1) {
        Py_DECREF(keep);
        PyErr_SetString(PyExc_ValueError, "max_iter must be >= 1");
        return NULL;
    }
    mb_mpc_info info;
    struct timespec t0, t1, c0, c1;
    Py_BEGIN_ALLOW_THREADS;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
    clock_gettime(CLOCK_MONOTONIC, &t0);
    mb_mpc_solve(&qp, PyArray_DATA(s), PyArray_DATA(r), PyArray_DATA(u), PyArray_DATA(z), PyArray_DATA(y),
                 PyArray_DATA(work), &info);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
    Py_END_ALLOW_THREADS;
    Py_DECREF(keep);
    return Py_BuildValue("iiddddd", info.status, info.iterations, info.primal, info.dual, info.violation,
                         elapsed(&t0, &t1), elapsed(&c0, &c1));
}

/* -- the stepper ------------------------------------------------------------------------------------------------ */

typedef struct {
    PyObject_HEAD
    mb_mpc_stepper st;
    double *work;           /* mb_mpc_stepper_work doubles */
    mb_mpc_record *records; /* one per step */
    Py_ssize_t steps, capacity;
    int busy;               /* a step runs (without the GIL): no other call may touch the state meanwhile */
    PyObject *keep;         /* the models' arrays */
} Stepper;

/* the axis model's arrays of an axis dict (motionbase.studies.mpc.MpcStepper builds it) into ax */
static int axis_from(PyObject *d, int N, PyObject *keep, mb_mpc_axis *ax) {
    PyObject *Ad = item(d, "Ad"), *vehicle = item(d, "vehicle"), *hold = item(d, "hold"), *bound = item(d, "bound");
    PyObject *jerk_scale = item(d, "jerk_scale");
    if (Ad == NULL || vehicle == NULL || hold == NULL || bound == NULL || jerk_scale == NULL) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_KeyError, "an axis needs Ad, Bd, jerk_scale, bound, vehicle, hold, qp");
        return 0;
    }
    if (!PyArray_Check(Ad) || PyArray_NDIM((PyArrayObject *)Ad) != 2 || PyArray_DIM((PyArrayObject *)Ad, 0) < 3) {
        PyErr_SetString(PyExc_ValueError, "Ad: an (ns, ns) array is needed, ns >= 3 (pose, rate, acceleration first)");
        return 0;
    }
    ax->ns = (int)PyArray_DIM((PyArrayObject *)Ad, 0);
    if (!PyTuple_Check(vehicle) || !PyTuple_Check(hold) || PyTuple_GET_SIZE(vehicle) != PyTuple_GET_SIZE(hold) ||
        PyTuple_GET_SIZE(vehicle) < 1 || PyTuple_GET_SIZE(vehicle) > MB_MPC_CHANNELS) {
        PyErr_SetString(PyExc_ValueError, "vehicle, hold: tuples of 1 or 2 channels' (ad, bd) and (hold_x, hold_u)");
        return 0;
    }
    ax->channels = (int)PyTuple_GET_SIZE(vehicle);
    for (int ch = 0; ch < ax->channels; ++ch) {
        PyObject *v = PyTuple_GET_ITEM(vehicle, ch), *h = PyTuple_GET_ITEM(hold, ch);
        if (!PyTuple_Check(v) || PyTuple_GET_SIZE(v) != 2 || !PyTuple_Check(h) || PyTuple_GET_SIZE(h) != 2 ||
            !PyArray_Check(PyTuple_GET_ITEM(v, 1))) {
            PyErr_SetString(PyExc_ValueError, "a channel: (ad, bd) and (hold_x, hold_u)");
            return 0;
        }
        mb_mpc_channel *c = &ax->vehicle[ch];
        c->n = (int)PyArray_SIZE((PyArrayObject *)PyTuple_GET_ITEM(v, 1));
        if (!(c->ad = kept(PyTuple_GET_ITEM(v, 0), "vehicle ad", c->n, c->n, keep)) ||
            !(c->bd = kept(PyTuple_GET_ITEM(v, 1), "vehicle bd", c->n, -1, keep)) ||
            !(c->hold_x = kept(PyTuple_GET_ITEM(h, 0), "hold_x", N, c->n, keep)) ||
            !(c->hold_u = kept(PyTuple_GET_ITEM(h, 1), "hold_u", N, -1, keep)))
            return 0;
    }
    const double *b = kept(bound, "bound", 4, -1, keep);
    if (b == NULL) return 0;
    memcpy(ax->bound, b, sizeof(ax->bound));
    ax->jerk_scale = PyFloat_AsDouble(jerk_scale);
    if (PyErr_Occurred()) return 0;
    if (!(ax->Ad = kept(Ad, "Ad", ax->ns, ax->ns, keep)) || !(ax->Bd = kept(item(d, "Bd"), "Bd", ax->ns, -1, keep)))
        return 0;
    if (!qp_from(item(d, "qp"), ax->ns, ax->channels * N, keep, &ax->qp)) return 0;
    if (ax->qp.n != N) {
        PyErr_Format(PyExc_ValueError, "qp: a horizon of %d steps, the stepper's is %d", ax->qp.n, N);
        return 0;
    }
    return 1;
}

static int Stepper_init(Stepper *self, PyObject *args, PyObject *kwargs) {
    static char *names[] = {"axes",     "forced",      "f0",         "start",      "vehicle_start", "dt",
                            "head",     "gravity",     "brake_rate", "drop_gain",  "sigma",         "alpha",
                            "eps",      "max_iter",    "accept",     "checked",    "hard",          "warm_start",
                            "tilt_drop", "fail",      NULL};
    PyObject *axes, *forced, *start, *vehicle_start, *head;
    mb_mpc_stepper *st = &self->st;
    double f0, sigma, alpha, eps, accept;
    int max_iter, checked, hard;
    if (self->keep != NULL) {
        PyErr_SetString(PyExc_RuntimeError, "a Stepper is initialised once");
        return -1;
    }
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "OOdOO$dOddddddidiippp", names, &axes, &forced, &f0, &start,
                                     &vehicle_start, &st->dt, &head, &st->gravity, &st->brake_rate, &st->drop_gain,
                                     &sigma, &alpha, &eps, &max_iter, &accept, &checked, &hard, &st->warm_start,
                                     &st->tilt_drop, &st->fail))
        return -1;
    if (max_iter < 1) {
        PyErr_SetString(PyExc_ValueError, "max_iter must be >= 1");
        return -1;
    }
    if (!PyTuple_Check(axes) || PyTuple_GET_SIZE(axes) != MB_MPC_AXES || !PyArray_Check(forced) ||
        PyArray_NDIM((PyArrayObject *)forced) != 2) {
        PyErr_SetString(PyExc_ValueError, "axes: a tuple of the 3 axes' dicts (heave, roll, pitch); forced: (N, N)");
        return -1;
    }
    self->keep = PyList_New(0);
    if (self->keep == NULL) return -1;
    const int N = (int)PyArray_DIM((PyArrayObject *)forced, 0);
    long ns_total = 0, nv_total = 0;
    for (int a = 0; a < MB_MPC_AXES; ++a) {
        mb_mpc_axis *ax = &st->axis[a];
        if (!axis_from(PyTuple_GET_ITEM(axes, a), N, self->keep, ax)) return -1;
        ax->qp.sigma = sigma, ax->qp.alpha = alpha, ax->qp.eps = eps, ax->qp.max_iter = max_iter;
        ax->qp.accept = accept, ax->qp.block = N, ax->qp.checked = checked, ax->qp.hard = hard;
        ns_total += ax->ns;
        for (int ch = 0; ch < ax->channels; ++ch) nv_total += ax->vehicle[ch].n;
    }
    const double *h, *s0, *v0;
    if (!(st->forced = kept(forced, "forced", N, N, self->keep)) || !(h = kept(head, "head", 3, -1, self->keep)) ||
        !(s0 = kept(start, "start", ns_total, -1, self->keep)) ||
        !(v0 = kept(vehicle_start, "vehicle_start", nv_total, -1, self->keep)))
        return -1;
    memcpy(st->head, h, sizeof(st->head));
    self->work = PyMem_Calloc((size_t)mb_mpc_stepper_work(st), sizeof(double));
    if (self->work == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    mb_mpc_stepper_init(st, self->work);
    mb_mpc_stepper_start(st, f0, s0, v0);
    return 0;
}

static void Stepper_dealloc(Stepper *self) {
    PyMem_Free(self->work);
    PyMem_Free(self->records);
    Py_XDECREF(self->keep);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int ready(Stepper *self) {
    if (self->keep == NULL || self->work == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "the Stepper is not initialised");
        return 0;
    }
    if (self->busy) {
        PyErr_SetString(PyExc_RuntimeError, "the Stepper is stepping in another thread");
        return 0;
    }
    return 1;
}

/* a (rows, cols) float64 array of obj (converted if need be: a new reference), its size checked */
static PyArrayObject *doubles(PyObject *obj, const char *name, npy_intp rows, npy_intp cols, npy_intp depth) {
    PyArrayObject *a = (PyArrayObject *)PyArray_FROMANY(obj, NPY_DOUBLE, 0, 0, NPY_ARRAY_IN_ARRAY);
    if (a == NULL) return NULL;
    if (PyArray_SIZE(a) != rows * cols * depth) {
        PyErr_Format(PyExc_ValueError, "%s: %zd elements, expected %zd x %zd x %zd", name, (Py_ssize_t)PyArray_SIZE(a),
                     (Py_ssize_t)rows, (Py_ssize_t)cols, (Py_ssize_t)depth);
        Py_DECREF(a);
        return NULL;
    }
    return a;
}

static PyObject *Stepper_step(Stepper *self, PyObject *args) {
    PyObject *inputs_obj, *future_obj = Py_None;
    if (!ready(self) || !PyArg_ParseTuple(args, "O|O", &inputs_obj, &future_obj)) return NULL;
    const int N = self->st.axis[0].qp.n;
    PyArrayObject *inputs = doubles(inputs_obj, "inputs (3, 2)", MB_MPC_AXES, MB_MPC_CHANNELS, 1), *future = NULL;
    if (inputs == NULL) return NULL;
    if (future_obj != Py_None &&
        (future = doubles(future_obj, "future (N, 3, 2)", N, MB_MPC_AXES, MB_MPC_CHANNELS)) == NULL) {
        Py_DECREF(inputs);
        return NULL;
    }
    npy_intp three = MB_MPC_AXES;
    PyArrayObject *jerks = (PyArrayObject *)PyArray_SimpleNew(1, &three, NPY_DOUBLE);
    if (jerks != NULL && self->steps == self->capacity) {
        const Py_ssize_t capacity = self->capacity ? 2 * self->capacity : 1024;
        mb_mpc_record *grown = PyMem_Realloc(self->records, (size_t)capacity * sizeof(mb_mpc_record));
        if (grown == NULL) {
            Py_CLEAR(jerks);
            PyErr_NoMemory();
        } else {
            self->records = grown, self->capacity = capacity;
        }
    }
    if (jerks == NULL) {
        Py_DECREF(inputs);
        Py_XDECREF(future);
        return NULL;
    }
    mb_mpc_record *record = &self->records[self->steps];
    const double *in = PyArray_DATA(inputs), *ahead = future ? PyArray_DATA(future) : NULL;
    double *out = PyArray_DATA(jerks);
    self->busy = 1;
    Py_BEGIN_ALLOW_THREADS;
    mb_mpc_step(&self->st, in, ahead, out, record);
    Py_END_ALLOW_THREADS;
    self->busy = 0;
    ++self->steps;
    Py_DECREF(inputs);
    Py_XDECREF(future);
    return (PyObject *)jerks;
}

static PyObject *Stepper_applied(Stepper *self, PyObject *arg) {
    if (!ready(self)) return NULL;
    PyArrayObject *jerks = doubles(arg, "jerks (3,)", MB_MPC_AXES, 1, 1);
    if (jerks == NULL) return NULL;
    mb_mpc_applied(&self->st, PyArray_DATA(jerks));
    Py_DECREF(jerks);
    Py_RETURN_NONE;
}

static PyObject *Stepper_state(Stepper *self, void *closure) {
    (void)closure;
    if (!ready(self)) return NULL;
    npy_intp dims[2] = {MB_MPC_AXES, 3};
    PyArrayObject *out = (PyArrayObject *)PyArray_SimpleNew(2, dims, NPY_DOUBLE);
    if (out == NULL) return NULL;
    for (int a = 0; a < MB_MPC_AXES; ++a) memcpy((double *)PyArray_DATA(out) + 3 * a, self->st.s[a], 3 * sizeof(double));
    return (PyObject *)out;
}

static PyObject *Stepper_drop_state(Stepper *self, void *closure) {
    (void)closure;
    if (!ready(self)) return NULL;
    npy_intp n = self->st.axis[MB_MPC_HEAVE].vehicle[0].n;
    PyArrayObject *out = (PyArrayObject *)PyArray_SimpleNew(1, &n, NPY_DOUBLE);
    if (out != NULL) memcpy(PyArray_DATA(out), self->st.drop_state, (size_t)n * sizeof(double));
    return (PyObject *)out;
}

/* one (steps, axes) column of the records, of type NPY_INT64, NPY_BOOL or NPY_DOUBLE, at a field's offset */
static PyObject *column(const Stepper *self, int type, size_t offset, int axes) {
    npy_intp dims[2] = {self->steps, axes};
    PyArrayObject *out = (PyArrayObject *)PyArray_SimpleNew(axes > 1 ? 2 : 1, dims, type);
    if (out == NULL) return NULL;
    for (Py_ssize_t k = 0; k < self->steps; ++k)
        for (int a = 0; a < axes; ++a) {
            const char *field = (const char *)&self->records[k] + offset;
            const Py_ssize_t at = k * axes + a;
            if (type == NPY_DOUBLE)
                ((double *)PyArray_DATA(out))[at] = ((const double *)field)[a];
            else if (type == NPY_BOOL)
                ((npy_bool *)PyArray_DATA(out))[at] = ((const int *)field)[a] != 0;
            else
                ((npy_int64 *)PyArray_DATA(out))[at] = ((const int *)field)[a];
        }
    return (PyObject *)out;
}

static PyObject *Stepper_records(Stepper *self, PyObject *noargs) {
    (void)noargs;
    if (!ready(self)) return NULL;
    return Py_BuildValue("{sNsNsNsNsNsNsN}", "status", column(self, NPY_INT64, offsetof(mb_mpc_record, status), 3),
                         "iterations", column(self, NPY_INT64, offsetof(mb_mpc_record, iterations), 3), "fallback",
                         column(self, NPY_BOOL, offsetof(mb_mpc_record, fallback), 3), "seconds",
                         column(self, NPY_DOUBLE, offsetof(mb_mpc_record, seconds), 3), "cpu_seconds",
                         column(self, NPY_DOUBLE, offsetof(mb_mpc_record, cpu_seconds), 3), "step_seconds",
                         column(self, NPY_DOUBLE, offsetof(mb_mpc_record, step_seconds), 1), "step_cpu_seconds",
                         column(self, NPY_DOUBLE, offsetof(mb_mpc_record, step_cpu_seconds), 1));
}

static PyMethodDef Stepper_methods[] = {
    {"step", (PyCFunction)Stepper_step, METH_VARARGS,
     "step(inputs, future=None) -> jerks (3,): one receding-horizon step (mb_mpc_step) without the GIL; inputs "
     "(3, 2) per axis the vehicle's [force, rate] over the step before, future (N, 3, 2) its perceived signals "
     "over the horizon or None (held)"},
    {"applied", (PyCFunction)Stepper_applied, METH_O,
     "applied(jerks): the platform applied these jerks (3,) over the last step (mb_mpc_applied)"},
    {"records", (PyCFunction)Stepper_records, METH_NOARGS,
     "records() -> dict: per step and axis status, iterations, fallback, the solve's seconds and cpu_seconds; "
     "per step the whole step's step_seconds and step_cpu_seconds"},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef Stepper_getset[] = {
    {"state", (getter)Stepper_state, NULL, "(3, 3): per axis pose, rate, acceleration now", NULL},
    {"drop_state", (getter)Stepper_drop_state, NULL, "the heave's otolith on the tilts' f_z drop", NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

static PyTypeObject StepperType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "motionbase._mpc.Stepper",
    .tp_basicsize = sizeof(Stepper),
    .tp_dealloc = (destructor)Stepper_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "The MPC's receding-horizon step in C (mb_mpc_step): Stepper(axes, forced, f0, start, vehicle_start, "
              "*, dt, head, gravity, brake_rate, drop_gain, sigma, alpha, eps, max_iter, accept, checked, hard, "
              "warm_start, tilt_drop, fail)",
    .tp_methods = Stepper_methods,
    .tp_getset = Stepper_getset,
    .tp_init = (initproc)Stepper_init,
    .tp_new = PyType_GenericNew,
};

static PyMethodDef methods[] = {
    {"solve", solve, METH_VARARGS,
     "solve(qp, s, r, u, z, y, work, sigma, alpha, eps, max_iter, accept, block, checked, hard)"
     " -> (status, iterations, primal, dual, violation, seconds, cpu_seconds): one QP of the MPC (mb_mpc_solve) of "
     "an AxisModel.qp dict, warm started from u, z, y and writing them back; status 0 solved, 1 inaccurate but "
     "within accept (over the rows i % block < checked; block 0: all; of the outputs the first hard and the jerks), "
     "2 failed"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_mpc", "The model-predictive cueing in C (mb_mpc): its QP solver and its step.", -1,
    methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__mpc(void) {
    import_array();
    if (PyType_Ready(&StepperType) < 0) return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) return NULL;
    Py_INCREF(&StepperType);
    if (PyModule_AddObject(m, "Stepper", (PyObject *)&StepperType) < 0) {
        Py_DECREF(&StepperType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
