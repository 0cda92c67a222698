/* motionbase._kernels: the CPython binding of the generated kernels (generated/), of the
 * supervised loop (src/libmb/) and of the motion laws libmb's loops share (src/libmb/mb_motion.h).
 *
 * Hand-written and deliberately thin: argument checks and arrays only. A `Model` holds one
 * parameter vector and the work buffers of every kernel; each method checks its arrays once
 * (type, shape, finiteness), then calls the CasADi-generated function per row, writing into
 * preallocated outputs. Inputs are vectors of fixed length, given alone (n,) or as a batch
 * (N, n). `Model.simulate` runs libmb's loop on the simulated plant without the GIL. The motion
 * laws are NumPy ufuncs (broadcasting, casting to float64, out=, the GIL released by NumPy): each
 * element through libmb's one implementation, so Python and the C loops agree by construction.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#include <numpy/ufuncobject.h>

#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "mb_kernels.h"
#include "mb_layout.h"
#include "mb_motion.h"
#include "mb_runtime.h"

#define MAX_IO (MB_MAX_SZ_ARG > MB_MAX_SZ_RES ? MB_MAX_SZ_ARG : MB_MAX_SZ_RES) /* slots of any kernel */

typedef int (*work_fn)(casadi_int *, casadi_int *, casadi_int *, casadi_int *);
typedef const casadi_int *(*sparsity_fn)(casadi_int);
typedef casadi_int (*count_fn)(void);
typedef const char *(*name_fn)(casadi_int);

typedef struct {
    const char *name;
    work_fn work;
    sparsity_fn sparsity_in, sparsity_out;
    count_fn n_in, n_out;
    name_fn name_in, name_out;
    int check_outputs; /* 0 where an output reports failure itself (forward kinematics) */
} kernel_def;

#define KERNEL_DEF(n, check, signature)                                                             \
    {#n, mb_##n##_work, mb_##n##_sparsity_in, mb_##n##_sparsity_out, mb_##n##_n_in, mb_##n##_n_out, \
     mb_##n##_name_in, mb_##n##_name_out, check},
/* the kernels' metadata, in MB_KERNEL_<name> order; their code is mb_kernels()[k] (the build in use) */
static const kernel_def KERNELS[MB_N_KERNELS] = {MB_KERNELS(KERNEL_DEF)};

/* Shape of a kernel argument: rows x cols of the CasADi sparsity (always dense here). */
static void io_shape(sparsity_fn sp, casadi_int i, npy_intp *rows, npy_intp *cols) {
    const casadi_int *s = sp(i);
    *rows = (npy_intp)s[0];
    *cols = (npy_intp)s[1];
}

typedef struct {
    PyObject_HEAD
    double p[MB_N_PARAMS];
    casadi_real *w;
    casadi_int *iw;
} ModelObject;

static casadi_int max_work(casadi_int *sz_iw) {
    casadi_int w = 0, iw = 0;
    for (int k = 0; k < MB_N_KERNELS; ++k) {
        casadi_int a, r, i, d;
        KERNELS[k].work(&a, &r, &i, &d);
        if (d > w) w = d;
        if (i > iw) iw = i;
    }
    *sz_iw = iw;
    return w;
}

/* The work buffers every kernel fits in, allocated once per object (kept on re-init). */
static int work_buffers(casadi_real **w, casadi_int **iw) {
    if (*w != NULL) return 0;
    casadi_int sz_iw, sz_w = max_work(&sz_iw);
    *w = PyMem_Calloc((size_t)sz_w + 1, sizeof(casadi_real));
    *iw = PyMem_Calloc((size_t)sz_iw + 1, sizeof(casadi_int));
    if (*w == NULL || *iw == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    return 0;
}

static int all_finite(const double *v, npy_intp n) {
    for (npy_intp k = 0; k < n; ++k)
        if (!isfinite(v[k])) return 0;
    return 1;
}

/* A C-contiguous native-endian float64 view of `obj`, converting lists, other byte orders and
 * other real dtypes exactly; NULL with a TypeError naming the argument when it cannot be read as
 * real numbers, or not without loss (float128). */
static PyArrayObject *as_float64(PyObject *obj, const char *kernel, const char *arg) {
    if (obj == Py_None) {
        PyErr_Format(PyExc_TypeError, "%s: %s must be an array of real numbers, got None", kernel, arg);
        return NULL;
    }
    PyArrayObject *a = (PyArrayObject *)obj;
    if (PyArray_Check(obj)) {
        /* a big-endian '>f8' is NPY_DOUBLE too: read as it lies in memory it would be garbage */
        if (PyArray_TYPE(a) == NPY_DOUBLE && PyArray_ISNOTSWAPPED(a) && PyArray_IS_C_CONTIGUOUS(a) &&
            PyArray_ISALIGNED(a)) {
            Py_INCREF(obj);
            return a;
        }
        Py_INCREF(obj);
    } else if ((a = (PyArrayObject *)PyArray_FROM_O(obj)) == NULL) { /* lists, scalars */
        PyErr_Clear();
        PyErr_Format(PyExc_TypeError, "%s: %s must be an array of real numbers, got %.100s", kernel, arg,
                     Py_TYPE(obj)->tp_name);
        return NULL;
    }
    if (!PyArray_ISNUMBER(a) && !PyArray_ISBOOL(a)) {
        PyErr_Format(PyExc_TypeError, "%s: %s must be real numbers, got %.100s of dtype %R", kernel, arg,
                     Py_TYPE(obj)->tp_name, (PyObject *)PyArray_DESCR(a));
        Py_DECREF(a);
        return NULL;
    }
    if (PyArray_ISCOMPLEX(a)) {
        PyErr_Format(PyExc_TypeError, "%s: %s must be real numbers, got complex values", kernel, arg);
        Py_DECREF(a);
        return NULL;
    }
    PyArray_Descr *native = PyArray_DescrFromType(NPY_DOUBLE);
    int exact = PyArray_CanCastTypeTo(PyArray_DESCR(a), native, NPY_SAFE_CASTING);
    Py_DECREF(native);
    if (!exact) {
        PyErr_Format(PyExc_TypeError,
                     "%s: %s must be float64 or a dtype that converts to it exactly, got %R "
                     "(convert it with .astype(numpy.float64) if the precision may be lost)",
                     kernel, arg, (PyObject *)PyArray_DESCR(a));
        Py_DECREF(a);
        return NULL;
    }
    PyArrayObject *converted = (PyArrayObject *)PyArray_FromArray(a, PyArray_DescrFromType(NPY_DOUBLE),
                                                                   NPY_ARRAY_C_CONTIGUOUS | NPY_ARRAY_ALIGNED);
    Py_DECREF(a);
    return converted;
}

/* Check that `a` holds one (n,) or a batch (N, n) of length-n vectors; returns N (-1 alone). */
static int batch_of(PyArrayObject *a, npy_intp n, const char *kernel, const char *arg, npy_intp *batch) {
    int nd = PyArray_NDIM(a);
    npy_intp *dims = PyArray_DIMS(a);
    if ((nd == 1 && dims[0] == n) || (nd == 0 && n == 1)) {
        *batch = -1;
        return 0;
    }
    if (nd == 2 && dims[1] == n) {
        *batch = dims[0];
        return 0;
    }
    PyObject *shape = PyObject_GetAttrString((PyObject *)a, "shape");
    PyErr_Format(PyExc_ValueError, "%s: %s must have shape (%zd,) or (N, %zd), got %R", kernel, arg,
                 (Py_ssize_t)n, (Py_ssize_t)n, shape);
    Py_XDECREF(shape);
    return -1;
}

static int check_finite(PyArrayObject *a, const char *kernel, const char *arg) {
    if (all_finite((const double *)PyArray_DATA(a), PyArray_SIZE(a))) return 0;
    PyErr_Format(PyExc_ValueError, "%s: %s contains NaN or inf", kernel, arg);
    return -1;
}

/* An array the kernels may write doubles into as they lie in memory: a '>f8' one would get garbage. */
static int writable_float64(PyObject *obj) {
    if (!PyArray_Check(obj)) return 0;
    PyArrayObject *a = (PyArrayObject *)obj;
    return PyArray_TYPE(a) == NPY_DOUBLE && PyArray_ISNOTSWAPPED(a) && PyArray_ISALIGNED(a) &&
           PyArray_IS_C_CONTIGUOUS(a) && PyArray_ISWRITEABLE(a);
}

/* Whether two C-contiguous arrays share bytes: an output written while another output or an input
 * is still read gives wrong numbers without an error. */
static int overlap(PyArrayObject *a, PyArrayObject *b) {
    const char *a0 = PyArray_BYTES(a), *b0 = PyArray_BYTES(b);
    return PyArray_NBYTES(a) > 0 && PyArray_NBYTES(b) > 0 && a0 < b0 + PyArray_NBYTES(b) &&
           b0 < a0 + PyArray_NBYTES(a);
}

/* The output array k of a kernel: given in `out` (checked) or newly allocated. */
static PyArrayObject *output_array(PyObject *given, const kernel_def *kd, casadi_int k, npy_intp batch) {
    npy_intp rows, cols, dims[3];
    int nd = 0;
    io_shape(kd->sparsity_out, k, &rows, &cols);
    if (batch >= 0) dims[nd++] = batch;
    if (cols == 1) {
        dims[nd++] = rows;
    } else { /* matrices are emitted transposed: row-major in memory */
        dims[nd++] = cols;
        dims[nd++] = rows;
    }
    if (given == NULL || given == Py_None) return (PyArrayObject *)PyArray_SimpleNew(nd, dims, NPY_DOUBLE);
    const char *name = kd->name_out(k);
    if (!writable_float64(given)) {
        PyErr_Format(PyExc_TypeError,
                     "%s: out (%s) must be a writeable, aligned, C-contiguous float64 array in native byte order",
                     kd->name, name);
        return NULL;
    }
    PyArrayObject *a = (PyArrayObject *)given;
    int ok = PyArray_NDIM(a) == nd;
    for (int d = 0; ok && d < nd; ++d) ok = PyArray_DIMS(a)[d] == dims[d];
    if (!ok) {
        PyObject *shape = PyObject_GetAttrString(given, "shape");
        PyErr_Format(PyExc_ValueError, "%s: out (%s) has shape %R, expected %zd dimension(s) ending in %zd",
                     kd->name, name, shape, (Py_ssize_t)nd, (Py_ssize_t)dims[nd - 1]);
        Py_XDECREF(shape);
        return NULL;
    }
    Py_INCREF(given);
    return a;
}

/* Evaluate kernel `k` on the positional arrays (the parameter vector is the model's). */
static PyObject *call_kernel(ModelObject *self, int k, PyObject *const *args, Py_ssize_t nargs,
                             PyObject *kwnames) {
    const kernel_def *kd = &KERNELS[k];
    const casadi_int n_in = kd->n_in() - 1, n_out = kd->n_out();
    PyObject *out = NULL;
    if (kwnames != NULL) {
        for (Py_ssize_t j = 0; j < PyTuple_GET_SIZE(kwnames); ++j) {
            PyObject *key = PyTuple_GET_ITEM(kwnames, j);
            if (PyUnicode_CompareWithASCIIString(key, "out") != 0) {
                PyErr_Format(PyExc_TypeError, "%s: unexpected keyword argument %R", kd->name, key);
                return NULL;
            }
            out = args[nargs + j];
        }
    }
    if (nargs != n_in) {
        PyErr_Format(PyExc_TypeError, "%s takes %d array argument(s), got %zd", kd->name, (int)n_in, nargs);
        return NULL;
    }
    if (out != NULL && out != Py_None && n_out > 1 && (!PyTuple_Check(out) || PyTuple_GET_SIZE(out) != n_out)) {
        PyErr_Format(PyExc_TypeError, "%s: out must be a tuple of %d arrays", kd->name, (int)n_out);
        return NULL;
    }

    PyArrayObject *in[MAX_IO] = {NULL}, *res[MAX_IO] = {NULL};
    npy_intp in_size[MAX_IO], out_size[MAX_IO], in_batch[MAX_IO], batch = -1;
    PyObject *result = NULL;
    for (casadi_int i = 0; i < n_in; ++i) {
        npy_intp rows, cols;
        const char *arg = kd->name_in(i);
        io_shape(kd->sparsity_in, i, &rows, &cols);
        in_size[i] = rows * cols;
        if ((in[i] = as_float64(args[i], kd->name, arg)) == NULL) goto done;
        if (batch_of(in[i], in_size[i], kd->name, arg, &in_batch[i]) < 0) goto done;
        if (in_batch[i] >= 0) {
            if (batch >= 0 && in_batch[i] != batch) {
                PyErr_Format(PyExc_ValueError, "%s: batch sizes differ (%zd rows in %s, %zd before)", kd->name,
                             (Py_ssize_t)in_batch[i], arg, (Py_ssize_t)batch);
                goto done;
            }
            batch = in_batch[i];
        }
        if (check_finite(in[i], kd->name, arg) < 0) goto done;
    }
    for (casadi_int j = 0; j < n_out; ++j) {
        npy_intp rows, cols;
        io_shape(kd->sparsity_out, j, &rows, &cols);
        out_size[j] = rows * cols;
        PyObject *given = (out == NULL || out == Py_None) ? NULL : (n_out > 1 ? PyTuple_GET_ITEM(out, j) : out);
        if ((res[j] = output_array(given, kd, j, batch)) == NULL) goto done;
        for (casadi_int m = 0; m < j; ++m)
            if (overlap(res[j], res[m])) {
                PyErr_Format(PyExc_ValueError, "%s: out (%s) shares memory with out (%s): give each its own array",
                             kd->name, kd->name_out(j), kd->name_out(m));
                goto done;
            }
        for (casadi_int i = 0; i < n_in; ++i)
            if (overlap(res[j], in[i])) {
                PyErr_Format(PyExc_ValueError, "%s: out (%s) shares memory with the input %s", kd->name,
                             kd->name_out(j), kd->name_in(i));
                goto done;
            }
    }

    const npy_intp rows = batch < 0 ? 1 : batch;
    const casadi_real *arg_ptr[MAX_IO];
    casadi_real *res_ptr[MAX_IO];
    arg_ptr[n_in] = self->p;
    for (npy_intp r = 0; r < rows; ++r) {
        for (casadi_int i = 0; i < n_in; ++i)
            arg_ptr[i] = (const double *)PyArray_DATA(in[i]) + (in_batch[i] < 0 ? 0 : r * in_size[i]);
        for (casadi_int j = 0; j < n_out; ++j) res_ptr[j] = (double *)PyArray_DATA(res[j]) + r * out_size[j];
        if (mb_kernels()[k](arg_ptr, res_ptr, self->iw, self->w, 0) != 0) {
            PyErr_Format(PyExc_RuntimeError, "%s failed", kd->name);
            goto done;
        }
        if (kd->check_outputs) {
            for (casadi_int j = 0; j < n_out; ++j) {
                if (!all_finite(res_ptr[j], out_size[j])) {
                    PyErr_Format(PyExc_ValueError,
                                 "%s: non-finite %s%s (a singular pose, a rotation faster than the step "
                                 "resolves, or an input far out of range)",
                                 kd->name, kd->name_out(j), batch < 0 ? "" : " in a batch row");
                    goto done;
                }
            }
        }
    }
    if (n_out == 1) {
        result = (PyObject *)res[0];
        res[0] = NULL;
    } else {
        result = PyTuple_New(n_out);
        if (result != NULL)
            for (casadi_int j = 0; j < n_out; ++j) {
                PyTuple_SET_ITEM(result, j, (PyObject *)res[j]);
                res[j] = NULL;
            }
    }
done:
    for (int i = 0; i < MAX_IO; ++i) {
        Py_XDECREF(in[i]);
        Py_XDECREF(res[i]);
    }
    return result;
}

#define METHOD(name, check, signature)                                                              \
    static PyObject *model_##name(PyObject *self, PyObject *const *args, Py_ssize_t nargs,          \
                                  PyObject *kwnames) {                                             \
        return call_kernel((ModelObject *)self, MB_KERNEL_##name, args, nargs, kwnames);           \
    }
MB_KERNELS(METHOD)

static int model_init(PyObject *self_obj, PyObject *args, PyObject *kwargs) {
    ModelObject *self = (ModelObject *)self_obj;
    static char *keywords[] = {"p", NULL};
    PyObject *p_obj;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "O:Model", keywords, &p_obj)) return -1;
    PyArrayObject *p = as_float64(p_obj, "Model", "p");
    if (p == NULL) return -1;
    if (PyArray_NDIM(p) != 1 || PyArray_DIMS(p)[0] != MB_N_PARAMS) {
        PyErr_Format(PyExc_ValueError, "Model: p must have shape (%d,), the layout of generated/mb_layout.h",
                     MB_N_PARAMS);
        Py_DECREF(p);
        return -1;
    }
    const double *v = (const double *)PyArray_DATA(p);
    for (int k = 0; k < MB_N_PARAMS; ++k) {
        if (isnan(v[k])) { /* ±inf is allowed: an absent limit */
            PyErr_Format(PyExc_ValueError, "Model: p[%d] is NaN", k);
            Py_DECREF(p);
            return -1;
        }
    }
    memcpy(self->p, v, sizeof self->p);
    Py_DECREF(p);
    return work_buffers(&self->w, &self->iw);
}

static void model_dealloc(PyObject *self_obj) {
    ModelObject *self = (ModelObject *)self_obj;
    PyMem_Free(self->w);
    PyMem_Free(self->iw);
    Py_TYPE(self_obj)->tp_free(self_obj);
}

static PyObject *model_params(PyObject *self_obj, void *closure) {
    (void)closure;
    npy_intp n = MB_N_PARAMS;
    PyObject *a = PyArray_SimpleNew(1, &n, NPY_DOUBLE);
    if (a != NULL) memcpy(PyArray_DATA((PyArrayObject *)a), ((ModelObject *)self_obj)->p, sizeof(double) * n);
    return a;
}

static PyTypeObject ModelType;

static PyObject *copy_vector(const double *values, npy_intp n) {
    PyObject *a = PyArray_SimpleNew(1, &n, NPY_DOUBLE);
    if (a != NULL) memcpy(PyArray_DATA((PyArrayObject *)a), values, sizeof(double) * (size_t)n);
    return a;
}


/* -- the closed loop: libmb's supervised loop on the simulated plant ----------------------- */

static const char *const CONTROLLER_NAMES[] = {"operational", "joint", "pd", NULL}; /* mb_controller_kind */

static int controller_kind(const char *name, const char *who) {
    for (int c = 0; CONTROLLER_NAMES[c] != NULL; ++c)
        if (strcmp(name, CONTROLLER_NAMES[c]) == 0) return c;
    PyErr_Format(PyExc_ValueError, "%s: controller must be 'operational', 'joint' or 'pd', got '%s'", who, name);
    return -1;
}

static PyArrayObject *vector_argument(PyObject *obj, npy_intp n, const char *who, const char *arg) {
    PyArrayObject *a = as_float64(obj, who, arg);
    if (a == NULL) return NULL;
    if (PyArray_NDIM(a) != 1 || PyArray_DIMS(a)[0] != n || check_finite(a, who, arg) < 0) {
        if (!PyErr_Occurred()) PyErr_Format(PyExc_ValueError, "%s: %s must have shape (%zd,)", who, arg, (Py_ssize_t)n);
        Py_DECREF(a);
        return NULL;
    }
    return a;
}

/* rows (n, width) of float64, C-contiguous: the commands and the sensor faults */
static PyArrayObject *rows_argument(PyObject *obj, npy_intp width, const char *arg, npy_intp *n) {
    PyArrayObject *a = as_float64(obj, "simulate", arg);
    if (a == NULL) return NULL;
    if (PyArray_NDIM(a) != 2 || PyArray_DIMS(a)[1] != width || (*n >= 0 && PyArray_DIMS(a)[0] != *n)) {
        PyErr_Format(PyExc_ValueError, "simulate: %s must have shape (N, %zd)%s", arg, (Py_ssize_t)width,
                     *n >= 0 ? " with N the commands' rows" : "");
        Py_DECREF(a);
        return NULL;
    }
    *n = PyArray_DIMS(a)[0];
    return a;
}

static const char *const LOOP_ERRORS[] = {"", "an unknown controller", "the initial sensor readings have no pose",
                                          "the governor's start is not finite, or outside the workspace on a start on it",
                                          "the parameters are no platform's"};

/* mb_loop_init's refusal as a ValueError: what is wrong, and for the parameters which value and why */
static void loop_error(const mb_loop *L, int error, const char *who) {
    char message[512] = "";
    if (error == MB_ERROR_PARAMS) mb_params_describe(&L->params_check, message, sizeof message);
    PyErr_Format(PyExc_ValueError, "%s: %s%s%s", who, LOOP_ERRORS[-error], message[0] ? ": " : "", message);
}

/* Run and Loop both start with the loop they drive: the getters of its state are shared. */
typedef struct {
    PyObject_HEAD
    mb_loop *loop;
} LoopHolder;

static const mb_loop *held_loop(PyObject *self) {
    const mb_loop *L = ((LoopHolder *)self)->loop;
    if (L == NULL) PyErr_Format(PyExc_RuntimeError, "%s: not initialised", Py_TYPE(self)->tp_name);
    return L;
}

#define LOOP_GETTER(name, expression)                                                              \
    static PyObject *loop_get_##name(PyObject *self_obj, void *closure) {                          \
        (void)closure;                                                                             \
        const mb_loop *L = held_loop(self_obj);                                                    \
        return L == NULL ? NULL : (expression);                                                    \
    }
LOOP_GETTER(state, copy_vector(L->cstate, MB_CONTROLLER_STATE_SIZE))
LOOP_GETTER(info, copy_vector(L->info, MB_INFO_SIZE))
LOOP_GETTER(status, PyLong_FromLong(L->status))
LOOP_GETTER(mode, PyLong_FromLong(L->mode))
LOOP_GETTER(fault, PyLong_FromLong(L->fault))
LOOP_GETTER(stop_trusted, PyBool_FromLong(L->stop_trusted))
LOOP_GETTER(period, PyLong_FromLong(L->period))
LOOP_GETTER(fault_period, PyLong_FromLong(L->mode == MB_MODE_RUN && L->fault == 0 ? -1 : L->fault_period))
LOOP_GETTER(parked_period, PyLong_FromLong(L->parked_period))

#define LOOP_GETSETS                                                                               \
    {"status", loop_get_status, NULL, "the last period's status bits", NULL},                      \
        {"mode", loop_get_mode, NULL, "the supervisor's mode (an index into MODES)", NULL},        \
        {"fault", loop_get_fault, NULL, "the status that started the stop (0: none, or a requested park)", NULL}, \
        {"fault_period", loop_get_fault_period, NULL, "the period the stop started (-1: none)", NULL},  \
        {"parked_period", loop_get_parked_period, NULL, "the first period verified parked (-1: none)", NULL}, \
        {"stop_trusted", loop_get_stop_trusted, NULL, "every period of the stop on trusted readings", NULL}, \
        {"period", loop_get_period, NULL, "periods run so far", NULL}

/* A run of the closed loop: libmb's loop and the simulated plant, advanced chunk by chunk (the
 * caller evaluates each chunk's commands, and Ctrl-C is honoured between chunks). */
typedef struct {
    PyObject_HEAD
    mb_loop *loop;
    mb_plant *plant;
} RunObject;

static int run_init(PyObject *self_obj, PyObject *args, PyObject *kwargs) {
    RunObject *self = (RunObject *)self_obj;
    static char *keywords[] = {"model", "controller", "state", "governor", "use_filter", "substeps", "plant",
                               "stop_mask", "on_trajectory", "hold_after_stop", "ungoverned", NULL};
    PyObject *model_obj, *state_obj, *governor_obj, *plant_obj = NULL;
    const char *controller_name;
    int use_filter, substeps, stop_mask = 0, on_trajectory = 0, hold = 0, ungoverned = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "O!sOOpi|O!ippp:Run", keywords, &ModelType, &model_obj,
                                     &controller_name, &state_obj, &governor_obj, &use_filter, &substeps, &ModelType,
                                     &plant_obj, &stop_mask, &on_trajectory, &hold, &ungoverned))
        return -1;
    int controller = controller_kind(controller_name, "Run");
    if (controller < 0) return -1;
    if (substeps < 1) {
        PyErr_SetString(PyExc_ValueError, "Run: substeps must be >= 1");
        return -1;
    }
    PyArrayObject *state0 = NULL, *governor = NULL;
    int result = -1;
    if ((state0 = vector_argument(state_obj, MB_STATE_SIZE, "Run", "state")) == NULL) goto done;
    if (governor_obj != Py_None && (governor = vector_argument(governor_obj, 9, "Run", "governor")) == NULL) goto done;
    if (self->loop == NULL) self->loop = PyMem_RawMalloc(sizeof *self->loop);
    if (self->plant == NULL) self->plant = PyMem_RawMalloc(sizeof *self->plant);
    if (self->loop == NULL || self->plant == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    const double *p = ((ModelObject *)model_obj)->p;
    mb_plant *plant = self->plant;
    memcpy(plant->p, plant_obj == NULL ? p : ((ModelObject *)plant_obj)->p, sizeof plant->p); /* may differ */
    memcpy(plant->state, PyArray_DATA(state0), sizeof plant->state);
    plant->substeps = substeps;
    double l[3], ld[3];
    mb_plant_sensors(plant, l, ld);
    int error = mb_loop_init(self->loop, p, controller, use_filter, stop_mask, l, ld,
                             governor == NULL ? NULL : PyArray_DATA(governor), on_trajectory);
    if (error != MB_OK) {
        loop_error(self->loop, error, "simulate");
        goto done;
    }
    self->loop->hold_after_stop = hold;
    self->loop->ungoverned = ungoverned;
    result = 0;
done:
    Py_XDECREF(state0);
    Py_XDECREF(governor);
    return result;
}

static void run_dealloc(PyObject *self_obj) {
    RunObject *self = (RunObject *)self_obj;
    PyMem_RawFree(self->loop);
    PyMem_RawFree(self->plant);
    Py_TYPE(self_obj)->tp_free(self_obj);
}

static const char *const RECORD_NAMES[] = {"state", "voltage", "force", "lengths", "rates",
                                           "info",  "command", "raw",   "t"};
static const npy_intp RECORD_WIDTHS[] = {MB_STATE_SIZE, 3, 3, 3, 3, MB_INFO_SIZE, 9, 3, 1};
#define N_RECORDS (int)(sizeof RECORD_WIDTHS / sizeof RECORD_WIDTHS[0])

/* The caller's record arrays (`into`, a dict of the names above) from row `row` on, with room for
 * `capacity` rows: new references to each, or NULL with an exception naming what is wrong. */
static int record_into(PyObject *into, npy_intp row, npy_intp capacity, PyArrayObject *arrays[N_RECORDS]) {
    if (!PyDict_Check(into)) {
        PyErr_SetString(PyExc_TypeError, "advance: into must be a dict of record arrays");
        return -1;
    }
    for (int k = 0; k < N_RECORDS; ++k) {
        PyObject *a = PyDict_GetItemString(into, RECORD_NAMES[k]); /* borrowed */
        if (a == NULL || !writable_float64(a) || PyArray_NDIM((PyArrayObject *)a) != 2 ||
            PyArray_DIM((PyArrayObject *)a, 1) != RECORD_WIDTHS[k]) {
            PyErr_Format(PyExc_ValueError, "advance: into['%s'] must be a writable C-contiguous float64 (N, %zd) array",
                         RECORD_NAMES[k], (Py_ssize_t)RECORD_WIDTHS[k]);
            return -1;
        }
        if (row < 0 || PyArray_DIM((PyArrayObject *)a, 0) - row < capacity) {
            PyErr_Format(PyExc_ValueError, "advance: into['%s'] has no room for %zd rows from row %zd", RECORD_NAMES[k],
                         (Py_ssize_t)capacity, (Py_ssize_t)row);
            return -1;
        }
        Py_INCREF(a);
        arrays[k] = (PyArrayObject *)a;
    }
    return 0;
}

/* advance(commands, into, periods=None, sensor_faults=None, park_at=-1, every=1, until_settled=False, row=0) */
static PyObject *run_advance(PyObject *self_obj, PyObject *args, PyObject *kwargs) {
    RunObject *self = (RunObject *)self_obj;
    static char *keywords[] = {"commands", "into", "periods", "sensor_faults", "park_at", "every", "until_settled",
                               "row", NULL};
    PyObject *commands_obj, *into, *periods_obj = Py_None, *faults_obj = Py_None;
    Py_ssize_t park_at = -1, every = 1, row = 0;
    int until_settled = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "OO|OOnnpn:advance", keywords, &commands_obj, &into, &periods_obj,
                                     &faults_obj, &park_at, &every, &until_settled, &row))
        return NULL;
    if (self->loop == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "Run: not initialised");
        return NULL;
    }
    if (every < 1) {
        PyErr_SetString(PyExc_ValueError, "advance: every must be >= 1");
        return NULL;
    }
    PyArrayObject *commands = NULL, *faults = NULL, *arrays[N_RECORDS] = {NULL};
    PyObject *result = NULL;
    npy_intp rows = -1, n;
    if ((commands = rows_argument(commands_obj, 9, "commands", &rows)) == NULL) goto done;
    if (rows < 1) {
        PyErr_SetString(PyExc_ValueError, "advance: commands must have at least one row");
        goto done;
    }
    n = rows;
    if (periods_obj != Py_None) {
        n = PyLong_AsSsize_t(periods_obj);
        if (n < 0) {
            if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "advance: periods must be >= 0");
            goto done;
        }
    }
    if (faults_obj != Py_None) { /* offsets added to l, ld per period; NaN is a lost reading */
        npy_intp fault_rows = n;
        if ((faults = rows_argument(faults_obj, 6, "sensor_faults", &fault_rows)) == NULL) goto done;
    }
    const npy_intp capacity = n / every + 1;
    /* straight into the caller's arrays: no copy, no fresh pages per chunk */
    if (record_into(into, row, capacity, arrays) < 0) goto done;
    for (int k = 0; k < N_RECORDS; ++k) { /* written while the others and the inputs are read */
        int shared = overlap(arrays[k], commands) || (faults != NULL && overlap(arrays[k], faults));
        for (int j = 0; j < k && !shared; ++j) shared = overlap(arrays[k], arrays[j]);
        if (shared) {
            PyErr_Format(PyExc_ValueError, "advance: into['%s'] shares memory with another array", RECORD_NAMES[k]);
            goto done;
        }
    }
    double *at[N_RECORDS];
    for (int k = 0; k < N_RECORDS; ++k) at[k] = (double *)PyArray_DATA(arrays[k]) + row * RECORD_WIDTHS[k];
    mb_trace trace = {at[0], at[1], at[2], at[3], at[4], at[5], at[6], at[7], at[8]};
    long ran, recorded = 0, first = self->loop->period;
    const double *cmd = PyArray_DATA(commands), *sf = faults == NULL ? NULL : PyArray_DATA(faults);
    Py_BEGIN_ALLOW_THREADS
    ran = mb_run(self->loop, self->plant, (long)n, cmd, (long)rows, sf, (long)park_at, until_settled, (long)every,
                 trace, &recorded);
    Py_END_ALLOW_THREADS
    if (ran < 0) {
        PyErr_Format(PyExc_FloatingPointError, "simulate: the closed loop diverged (non-finite state) at period %ld",
                     first - 1 - ran);
        goto done;
    }
    result = Py_BuildValue("{snsn}", "recorded", (Py_ssize_t)recorded, "periods", (Py_ssize_t)ran);
done:
    Py_XDECREF(commands);
    Py_XDECREF(faults);
    for (int k = 0; k < N_RECORDS; ++k) Py_XDECREF(arrays[k]);
    return result;
}

static PyMethodDef run_methods[] = {
    {"advance", (PyCFunction)(void (*)(void))run_advance, METH_VARARGS | METH_KEYWORDS,
     "advance(commands, into, periods=None, sensor_faults=None, park_at=-1, every=1, until_settled=False,\n"
     "row=0) -> dict\n"
     "Run `periods` (default: the commands' rows; the last row repeats) without the GIL (mb_run); every\n"
     "`every`-th period recorded into `into` (a dict of arrays named as RECORD_WIDTHS) from `row` on.\n"
     "park_at: the period of this call at which to park. Returns the counts `recorded` and `periods`."},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef run_getset[] = {
    LOOP_GETSETS,
    {NULL, NULL, NULL, NULL, NULL},
};

static PyTypeObject RunType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "motionbase._kernels.Run",
    .tp_basicsize = sizeof(RunObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Run(model, controller, state, governor, use_filter, substeps, plant=None, stop_mask=0,\n"
              "    on_trajectory=False, hold_after_stop=False, ungoverned=False): libmb's loop on the plant,\n"
              "started from the plant's sensors at `state`; `governor`: the governed command's start or None.",
    .tp_new = PyType_GenericNew,
    .tp_init = run_init,
    .tp_dealloc = run_dealloc,
    .tp_methods = run_methods,
    .tp_getset = run_getset,
};

#define METHOD_DEF(name, check, signature)                                                        \
    {#name, (PyCFunction)(void (*)(void))model_##name, METH_FASTCALL | METH_KEYWORDS, signature},
static PyMethodDef model_methods[] = {
    MB_KERNELS(METHOD_DEF)
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef model_getset[] = {
    {"p", model_params, NULL, "a copy of the parameter vector", NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

static PyTypeObject ModelType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "motionbase._kernels.Model",
    .tp_basicsize = sizeof(ModelObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Model(p): the generated kernels bound to one parameter vector p.",
    .tp_new = PyType_GenericNew,
    .tp_init = model_init,
    .tp_dealloc = model_dealloc,
    .tp_methods = model_methods,
    .tp_getset = model_getset,
};


/* -- the supervised loop, one period at a time: libmb's mb_loop as a Python object ----------- */

typedef struct {
    PyObject_HEAD
    mb_loop *loop;
} LoopObject;

static int loop_init(PyObject *self_obj, PyObject *args, PyObject *kwargs) {
    LoopObject *self = (LoopObject *)self_obj;
    static char *keywords[] = {"model", "controller", "l", "ld", "command", "use_filter", "stop_mask",
                               "on_trajectory", "hold_after_stop", NULL};
    PyObject *model_obj, *l_obj, *ld_obj, *command_obj = Py_None;
    const char *name;
    int use_filter = 1, stop_mask = MB_STATUS_FAULTS, on_trajectory = 0, hold = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "O!sOO|Opipp:Loop", keywords, &ModelType, &model_obj, &name,
                                     &l_obj, &ld_obj, &command_obj, &use_filter, &stop_mask, &on_trajectory, &hold))
        return -1;
    int kind = controller_kind(name, "Loop");
    if (kind < 0) return -1;
    PyArrayObject *l = NULL, *ld = NULL, *command = NULL;
    int result = -1;
    if ((l = vector_argument(l_obj, 3, "Loop", "l")) == NULL || (ld = vector_argument(ld_obj, 3, "Loop", "ld")) == NULL)
        goto done;
    if (command_obj != Py_None && (command = vector_argument(command_obj, 9, "Loop", "command")) == NULL) goto done;
    if (self->loop == NULL && (self->loop = PyMem_Malloc(sizeof *self->loop)) == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    int error = mb_loop_init(self->loop, ((ModelObject *)model_obj)->p, kind, use_filter, stop_mask, PyArray_DATA(l),
                             PyArray_DATA(ld), command == NULL ? NULL : PyArray_DATA(command), on_trajectory);
    if (error != MB_OK) {
        loop_error(self->loop, error, "Loop");
        goto done;
    }
    self->loop->hold_after_stop = hold;
    result = 0;
done:
    Py_XDECREF(l);
    Py_XDECREF(ld);
    Py_XDECREF(command);
    return result;
}

static void loop_dealloc(PyObject *self_obj) {
    PyMem_Free(((LoopObject *)self_obj)->loop);
    Py_TYPE(self_obj)->tp_free(self_obj);
}

/* step(l, ld, command, out=None) -> v: one supervised period; l, ld may hold NaN (a lost reading),
 * the command anything */
static PyObject *loop_step(PyObject *self_obj, PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames) {
    LoopObject *self = (LoopObject *)self_obj;
    static const char *const names[] = {"l", "ld", "command"};
    static const npy_intp sizes[] = {3, 3, 9};
    PyObject *out = NULL;
    if (held_loop(self_obj) == NULL) return NULL;
    if (kwnames != NULL) {
        for (Py_ssize_t j = 0; j < PyTuple_GET_SIZE(kwnames); ++j) {
            if (PyUnicode_CompareWithASCIIString(PyTuple_GET_ITEM(kwnames, j), "out") != 0) {
                PyErr_Format(PyExc_TypeError, "step: unexpected keyword argument %R", PyTuple_GET_ITEM(kwnames, j));
                return NULL;
            }
            out = args[nargs + j];
        }
    }
    if (nargs != 3) {
        PyErr_Format(PyExc_TypeError, "step takes 3 arrays (l, ld, command), got %zd", nargs);
        return NULL;
    }
    PyArrayObject *in[3] = {NULL, NULL, NULL}, *v = NULL;
    PyObject *result = NULL;
    for (int i = 0; i < 3; ++i) {
        if ((in[i] = as_float64(args[i], "step", names[i])) == NULL) goto done;
        if (PyArray_NDIM(in[i]) != 1 || PyArray_DIMS(in[i])[0] != sizes[i]) {
            PyErr_Format(PyExc_ValueError, "step: %s must have shape (%zd,)", names[i], (Py_ssize_t)sizes[i]);
            goto done;
        }
    }
    if (out == NULL || out == Py_None) {
        npy_intp three = 3;
        v = (PyArrayObject *)PyArray_SimpleNew(1, &three, NPY_DOUBLE);
    } else if (writable_float64(out) && PyArray_SIZE((PyArrayObject *)out) == 3 &&
               PyArray_NDIM((PyArrayObject *)out) == 1 && !overlap((PyArrayObject *)out, in[0]) &&
               !overlap((PyArrayObject *)out, in[1]) && !overlap((PyArrayObject *)out, in[2])) {
        Py_INCREF(out);
        v = (PyArrayObject *)out;
    } else {
        PyErr_SetString(PyExc_TypeError, "step: out must be a writeable, aligned, C-contiguous native float64 array "
                                         "of shape (3,), sharing no memory with l, ld or command");
    }
    if (v == NULL) goto done;
    mb_loop_step(self->loop, PyArray_DATA(in[0]), PyArray_DATA(in[1]), PyArray_DATA(in[2]), PyArray_DATA(v));
    result = (PyObject *)v;
    v = NULL;
done:
    for (int i = 0; i < 3; ++i) Py_XDECREF(in[i]);
    Py_XDECREF(v);
    return result;
}

static PyObject *loop_park(PyObject *self_obj, PyObject *unused) {
    (void)unused;
    if (held_loop(self_obj) == NULL) return NULL;
    mb_loop_park(((LoopObject *)self_obj)->loop);
    Py_RETURN_NONE;
}

static PyObject *loop_get_command(PyObject *self_obj, void *closure) {
    (void)closure;
    if (held_loop(self_obj) == NULL) return NULL;
    double command[9];
    mb_loop_command(((LoopObject *)self_obj)->loop, command);
    return copy_vector(command, 9);
}

static PyGetSetDef loop_getset[] = {
    {"state", loop_get_state, NULL, "a copy of the controller state", NULL},
    {"info", loop_get_info, NULL, "the last step's [x_hat, xd_hat, i*, FK residual, status]", NULL},
    {"command", loop_get_command, NULL, "the governed command [x, xd, xdd] of the last step", NULL},
    LOOP_GETSETS,
    {NULL, NULL, NULL, NULL, NULL},
};

static PyObject *loop_copy(PyObject *self, PyObject *unused) {
    (void)self, (void)unused;
    PyErr_SetString(PyExc_TypeError, "Loop: a loop drives one platform and cannot be copied");
    return NULL;
}

static PyMethodDef loop_methods[] = {
    {"step", (PyCFunction)(void (*)(void))loop_step, METH_FASTCALL | METH_KEYWORDS,
     "step(l, ld, command, out=None) -> v: one supervised period (mb_loop_step)"},
    {"park", loop_park, METH_NOARGS, "park(): brake to rest and park (mb_loop_park)"},
    {"__copy__", loop_copy, METH_NOARGS, NULL},
    {"__deepcopy__", loop_copy, METH_O, NULL},
    {"__reduce__", loop_copy, METH_NOARGS, NULL},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject LoopType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "motionbase._kernels.Loop",
    .tp_basicsize = sizeof(LoopObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Loop(model, controller, l, ld, command=None, use_filter=True, stop_mask=FAULTS, on_trajectory=False,\n"
              "     hold_after_stop=False): libmb's supervised loop, started from the sensors l, ld.",
    .tp_new = PyType_GenericNew,
    .tp_init = loop_init,
    .tp_dealloc = loop_dealloc,
    .tp_methods = loop_methods,
    .tp_getset = loop_getset,
};

/* Kernel signatures for the tests: {name: ((input names and shapes), (output names and shapes))}. */
static PyObject *signature_list(const kernel_def *kd, int outputs) {
    casadi_int n = outputs ? kd->n_out() : kd->n_in();
    PyObject *list = PyList_New(0);
    for (casadi_int i = 0; list != NULL && i < n; ++i) {
        npy_intp rows, cols;
        io_shape(outputs ? kd->sparsity_out : kd->sparsity_in, i, &rows, &cols);
        PyObject *item = Py_BuildValue("(snn)", outputs ? kd->name_out(i) : kd->name_in(i), rows, cols);
        if (item == NULL || PyList_Append(list, item) < 0) Py_CLEAR(list);
        Py_XDECREF(item);
    }
    return list;
}

static PyObject *build_signatures(void) {
    PyObject *d = PyDict_New();
    for (int k = 0; d != NULL && k < MB_N_KERNELS; ++k) {
        PyObject *value = Py_BuildValue("(NN)", signature_list(&KERNELS[k], 0), signature_list(&KERNELS[k], 1));
        if (value == NULL || PyDict_SetItemString(d, KERNELS[k].name, value) < 0) Py_CLEAR(d);
        Py_XDECREF(value);
    }
    return d;
}

static PyObject *build_layout(void) {
    PyObject *t = PyTuple_New(MB_N_PARAM_ENTRIES);
    for (int k = 0; t != NULL && k < MB_N_PARAM_ENTRIES; ++k) {
        PyObject *item = Py_BuildValue("(sii)", mb_param_layout[k].key, mb_param_layout[k].rows,
                                       mb_param_layout[k].cols);
        if (item == NULL) Py_CLEAR(t);
        else PyTuple_SET_ITEM(t, k, item);
    }
    return t;
}

/* The generated contract (generated/mb_layout.h) as Python objects: STATUS_BITS {name: bit} and one
 * STATUS_<NAME> constant per bit, MODES, and the offsets of the controller state and info parts. */
static int add_contract(PyObject *m) {
    PyObject *bits = PyDict_New(), *cstate = PyDict_New(), *info = PyDict_New();
    int ok = bits != NULL && cstate != NULL && info != NULL;
#define ADD_BIT(NAME, name, bit)                                                                   \
    ok = ok && PyModule_AddIntConstant(m, "STATUS_" #NAME, bit) == 0;                               \
    if (ok) {                                                                                        \
        PyObject *value = PyLong_FromLong(bit);                                                      \
        ok = value != NULL && PyDict_SetItemString(bits, #name, value) == 0;                         \
        Py_XDECREF(value);                                                                           \
    }
    MB_STATUS_BITS(ADD_BIT)
#undef ADD_BIT
#define ADD_PART(dict)                                                                              \
    if (ok) {                                                                                        \
        PyObject *value = Py_BuildValue("(ii)", offset, size);                                       \
        ok = value != NULL && PyDict_SetItemString(dict, name, value) == 0;                          \
        Py_XDECREF(value);                                                                           \
    }
#define CSTATE_PART(n, o, z) { const char *name = #n; int offset = o, size = z; ADD_PART(cstate) }
#define INFO_PART(n, o, z) { const char *name = #n; int offset = o, size = z; ADD_PART(info) }
    MB_CSTATE_PARTS(CSTATE_PART)
    MB_INFO_PARTS(INFO_PART)
#undef CSTATE_PART
#undef INFO_PART
#undef ADD_PART
#define MODE_NAME(NAME, name) #name,
    static const char *const mode_names[] = {MB_MODES(MODE_NAME)};
#undef MODE_NAME
    const Py_ssize_t n_modes = (Py_ssize_t)(sizeof mode_names / sizeof mode_names[0]);
    PyObject *modes = PyTuple_New(n_modes);
    ok = ok && modes != NULL;
    for (Py_ssize_t k = 0; ok && k < n_modes; ++k) {
        PyObject *name = PyUnicode_FromString(mode_names[k]);
        ok = name != NULL;
        if (ok) PyTuple_SET_ITEM(modes, k, name);
    }
    ok = ok && PyModule_AddObject(m, "STATUS_BITS", bits) == 0;
    if (ok) bits = NULL;
    ok = ok && PyModule_AddObject(m, "CONTROLLER_STATE_OFFSETS", cstate) == 0;
    if (ok) cstate = NULL;
    ok = ok && PyModule_AddObject(m, "INFO_OFFSETS", info) == 0;
    if (ok) info = NULL;
    ok = ok && PyModule_AddObject(m, "MODES", modes) == 0;
    if (ok) modes = NULL;
    PyObject *records = PyDict_New(); /* what Run.advance records per row: {name: width} */
    ok = ok && records != NULL;
    for (int k = 0; ok && k < N_RECORDS; ++k) {
        PyObject *width = PyLong_FromSsize_t((Py_ssize_t)RECORD_WIDTHS[k]);
        ok = width != NULL && PyDict_SetItemString(records, RECORD_NAMES[k], width) == 0;
        Py_XDECREF(width);
    }
    ok = ok && PyModule_AddObject(m, "RECORD_WIDTHS", records) == 0;
    if (ok) records = NULL;
    Py_XDECREF(records);
    Py_XDECREF(bits);
    Py_XDECREF(cstate);
    Py_XDECREF(info);
    Py_XDECREF(modes);
    return ok ? 0 : -1;
}

/* -- the motion laws (mb_motion.h) as ufuncs ----------------------------------------------------------------- */

/* A ufunc's loop over n elements: its arguments (the inputs, then the outputs) each advanced by its stride, the
 * law applied to one element at a time (ARG(k): the k-th argument's element, a double). */
#define LAW_LOOP(name, n_args, ...)                                                                           \
    static void name##_loop(char **args, const npy_intp *dimensions, const npy_intp *steps, void *unused) {  \
        (void)unused;                                                                                          \
        char *at[n_args];                                                                                      \
        memcpy(at, args, sizeof at);                                                                           \
        for (npy_intp i = 0; i < dimensions[0]; ++i) {                                                         \
            __VA_ARGS__;                                                                                       \
            for (int k = 0; k < (n_args); ++k) at[k] += steps[k];                                              \
        }                                                                                                      \
    }
#define ARG(k) (*(double *)at[k])

LAW_LOOP(soft_limit, 7, mb_soft_limit(ARG(0), ARG(1), ARG(2), ARG(3), &ARG(4), &ARG(5), &ARG(6)))
LAW_LOOP(soft_limit_motion, 9, double out[3]; mb_soft_limit_motion(ARG(0), ARG(1), ARG(2), ARG(3), ARG(4), ARG(5), out);
         ARG(6) = out[0]; ARG(7) = out[1]; ARG(8) = out[2])
LAW_LOOP(constant_jerk, 8, double x = ARG(0); double v = ARG(1); double a = ARG(2);
         mb_constant_jerk(&x, &v, &a, ARG(3), ARG(4)); ARG(5) = x; ARG(6) = v; ARG(7) = a)
LAW_LOOP(ramp, 2, ARG(1) = mb_ramp(ARG(0)))
#undef ARG
#undef LAW_LOOP

typedef struct {
    const char *name;
    PyUFuncGenericFunction loop[1];
    int nin, nout;
    const char *doc;
} law_def;

static law_def LAWS[] = {
    {"soft_limit", {soft_limit_loop}, 4, 3,
     "soft_limit(x, low, high, knee) -> (y, slope, curvature): the smooth limiter s(x), s'(x), s''(x) (mb_soft_limit)"},
    {"soft_limit_motion", {soft_limit_motion_loop}, 6, 3,
     "soft_limit_motion(x, xd, xdd, low, high, knee) -> (y, yd, ydd): a pose's motion through the limiter, s(x),\n"
     "s'(x) xd, s''(x) xd^2 + s'(x) xdd (mb_soft_limit_motion)"},
    {"constant_jerk", {constant_jerk_loop}, 5, 3,
     "constant_jerk(x, v, a, jerk, tau) -> (x, v, a): pose, rate and acceleration after tau at a constant jerk,\n"
     "the exact cubic (mb_constant_jerk)"},
    {"ramp", {ramp_loop}, 1, 1, "ramp(s) -> r: the smooth ramp 3 s^2 - 2 s^3, 0 at s <= 0, 1 at s >= 1 (mb_ramp)"},
};

static char DOUBLES[9] = {NPY_DOUBLE, NPY_DOUBLE, NPY_DOUBLE, NPY_DOUBLE, NPY_DOUBLE,
                          NPY_DOUBLE, NPY_DOUBLE, NPY_DOUBLE, NPY_DOUBLE}; /* every law's arguments: float64 */
static void *NO_DATA[1] = {NULL};

static int add_laws(PyObject *m) {
    for (size_t k = 0; k < sizeof LAWS / sizeof LAWS[0]; ++k) {
        const law_def *law = &LAWS[k];
        PyObject *f = PyUFunc_FromFuncAndData((PyUFuncGenericFunction *)law->loop, NO_DATA, DOUBLES, 1, law->nin,
                                              law->nout, PyUFunc_None, law->name, law->doc, 0);
        if (f == NULL || PyModule_AddObject(m, law->name, f) < 0) {
            Py_XDECREF(f);
            return -1;
        }
    }
    return 0;
}

/* -- the parameter check: libmb's, for motionbase.core.params ---------------------------------------- */

static const char *const PROBLEM_NAMES[MB_N_PARAM_PROBLEMS] = {
#define PROBLEM_NAME(NAME, name, code) #name,
    MB_PARAM_PROBLEMS(PROBLEM_NAME)
#undef PROBLEM_NAME
};

static PyObject *details(const mb_param_report *r) {
    PyObject *t = PyTuple_New(8);
    for (int k = 0; t != NULL && k < 8; ++k) {
        PyObject *value = PyFloat_FromDouble(r->detail[k]);
        if (value == NULL) Py_CLEAR(t);
        else PyTuple_SET_ITEM(t, k, value);
    }
    return t;
}

/* check_entry(kind, values) -> None, or (problem, element, details): mb_param_entry_check */
static PyObject *check_entry(PyObject *self, PyObject *args) {
    (void)self;
    const char *name;
    PyObject *values_obj;
    if (!PyArg_ParseTuple(args, "sO:check_entry", &name, &values_obj)) return NULL;
    int kind = -1;
    for (int k = 0; k < MB_N_PARAM_KINDS; ++k)
        if (strcmp(name, mb_param_kinds[k].name) == 0) kind = k;
    if (kind < 0) {
        PyErr_Format(PyExc_ValueError, "check_entry: no kind '%s' is checked by libmb", name);
        return NULL;
    }
    PyArrayObject *values = as_float64(values_obj, "check_entry", "values");
    if (values == NULL) return NULL;
    if (PyArray_NDIM(values) != 1 || PyArray_SIZE(values) > 9) {
        PyErr_SetString(PyExc_ValueError, "check_entry: values must be one entry's, at most 9 numbers in one row");
        Py_DECREF(values);
        return NULL;
    }
    mb_param_report r;
    mb_param_entry_check(kind, PyArray_DATA(values), (int)PyArray_SIZE(values), &r);
    Py_DECREF(values);
    if (r.problem == MB_PARAM_OK) Py_RETURN_NONE;
    return Py_BuildValue("(siN)", PROBLEM_NAMES[r.problem], r.element, details(&r));
}

/* check_params(p) -> None, or (problem, key, element, details, message): mb_params_check */
static PyObject *check_params(PyObject *self, PyObject *p_obj) {
    (void)self;
    PyArrayObject *p = as_float64(p_obj, "check_params", "p");
    if (p == NULL) return NULL;
    if (PyArray_NDIM(p) != 1 || PyArray_DIMS(p)[0] != MB_N_PARAMS) {
        PyErr_Format(PyExc_ValueError, "check_params: p must have shape (%d,)", MB_N_PARAMS);
        Py_DECREF(p);
        return NULL;
    }
    mb_param_report r;
    char message[512];
    mb_params_check(PyArray_DATA(p), &r);
    Py_DECREF(p);
    if (r.problem == MB_PARAM_OK) Py_RETURN_NONE;
    mb_params_describe(&r, message, sizeof message);
    return Py_BuildValue("(ssiNs)", PROBLEM_NAMES[r.problem], mb_param_layout[r.entry].key, r.element, details(&r),
                         message);
}

static PyMethodDef module_methods[] = {
    {"check_entry", check_entry, METH_VARARGS,
     "check_entry(kind, values) -> None or (problem, element, details): libmb's check of one entry of a kind"},
    {"check_params", check_params, METH_O,
     "check_params(p) -> None or (problem, key, element, details, message): libmb's check of the parameter vector"},
    {NULL, NULL, 0, NULL},
};

static PyObject *name_tuple(const char *const *names, int n) {
    PyObject *t = PyTuple_New(n);
    for (int k = 0; t != NULL && k < n; ++k) {
        PyObject *name = PyUnicode_FromString(names[k]);
        if (name == NULL) Py_CLEAR(t);
        else PyTuple_SET_ITEM(t, k, name);
    }
    return t;
}

static PyObject *kind_names(void) {
    const char *names[MB_N_PARAM_KINDS];
    for (int k = 0; k < MB_N_PARAM_KINDS; ++k) names[k] = mb_param_kinds[k].name;
    return name_tuple(names, MB_N_PARAM_KINDS);
}

static struct PyModuleDef kernels_module = {
    PyModuleDef_HEAD_INIT, "_kernels", "The generated C kernels of motionbase.", -1, module_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__kernels(void) {
    import_array();
    import_umath();
    const char *build = getenv("MB_KERNEL_BUILD"); /* read by mb_kernels_v3.c at load */
    if (build != NULL && build[0] != '\0' && strcmp(build, "baseline") != 0) {
        PyErr_Format(PyExc_ImportError,
                     "MB_KERNEL_BUILD=%s: the only choice is 'baseline' (unset: the fastest the CPU runs)", build);
        return NULL;
    }
    if (PyType_Ready(&ModelType) < 0 || PyType_Ready(&LoopType) < 0 || PyType_Ready(&RunType) < 0) return NULL;
    for (int k = 0; k < MB_N_KERNELS; ++k) {
        casadi_int sz_arg, sz_res, sz_iw, sz_w;
        KERNELS[k].work(&sz_arg, &sz_res, &sz_iw, &sz_w);
        if (sz_arg > MAX_IO || sz_res > MAX_IO) {
            PyErr_Format(PyExc_ImportError, "%s needs more than %d argument slots", KERNELS[k].name, MAX_IO);
            return NULL;
        }
    }
    PyObject *m = PyModule_Create(&kernels_module);
    if (m == NULL) return NULL;
    Py_INCREF(&ModelType);
    Py_INCREF(&LoopType);
    Py_INCREF(&RunType);
    if (PyModule_AddObject(m, "Model", (PyObject *)&ModelType) < 0 ||
        PyModule_AddObject(m, "Loop", (PyObject *)&LoopType) < 0 ||
        PyModule_AddObject(m, "Run", (PyObject *)&RunType) < 0 ||
        PyModule_AddIntConstant(m, "STATUS_FAULTS", MB_STATUS_FAULTS) < 0 ||
        PyModule_AddStringConstant(m, "KERNEL_BUILD", mb_kernels_build()) < 0 ||
        PyModule_AddObject(m, "PARAM_LAYOUT", build_layout()) < 0 ||
        PyModule_AddObject(m, "PARAM_PROBLEMS", name_tuple(PROBLEM_NAMES, MB_N_PARAM_PROBLEMS)) < 0 ||
        PyModule_AddObject(m, "PARAM_KINDS", kind_names()) < 0 ||
        PyModule_AddObject(m, "SIGNATURES", build_signatures()) < 0 ||
        PyModule_AddIntConstant(m, "N_PARAMS", MB_N_PARAMS) < 0 ||
        PyModule_AddIntConstant(m, "STATE_SIZE", MB_STATE_SIZE) < 0 ||
        PyModule_AddIntConstant(m, "CONTROLLER_STATE_SIZE", MB_CONTROLLER_STATE_SIZE) < 0 ||
        PyModule_AddIntConstant(m, "INFO_SIZE", MB_INFO_SIZE) < 0 ||
        add_contract(m) < 0 || add_laws(m) < 0 ||
        PyModule_AddObject(m, "FK_TOLERANCE", PyFloat_FromDouble(MB_FK_TOLERANCE)) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
