/* motionbase._kernels: the CPython binding of the generated C kernels (generated/).
 *
 * Hand-written and deliberately thin. A `Model` holds one parameter vector and the work
 * buffers of every kernel; each method checks its arrays once (type, shape, finiteness),
 * then calls the CasADi-generated function per row, writing into preallocated outputs.
 * Inputs are vectors of fixed length, given alone (n,) or as a batch (N, n).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <limits.h>
#include <math.h>
#include <string.h>

#include "mb_kernels.h"
#include "mb_layout.h"

#define MAX_IO 16 /* bound on any kernel's argument and result slots, checked at import */

typedef int (*kernel_fn)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int);
typedef int (*work_fn)(casadi_int *, casadi_int *, casadi_int *, casadi_int *);
typedef const casadi_int *(*sparsity_fn)(casadi_int);
typedef casadi_int (*count_fn)(void);
typedef const char *(*name_fn)(casadi_int);

typedef struct {
    const char *name;
    kernel_fn fn;
    work_fn work;
    sparsity_fn sparsity_in, sparsity_out;
    count_fn n_in, n_out;
    name_fn name_in, name_out;
    int check_outputs; /* 0 where an output reports failure itself (forward kinematics) */
} kernel_def;

#define KERNEL(n, check)                                                                        \
    {#n, mb_##n, mb_##n##_work, mb_##n##_sparsity_in, mb_##n##_sparsity_out, mb_##n##_n_in,     \
     mb_##n##_n_out, mb_##n##_name_in, mb_##n##_name_out, check}

enum {
    K_LEG_LENGTHS, K_JACOBIAN, K_JACOBIAN_RATE, K_FORWARD_KINEMATICS, K_MASS_MATRIX, K_BIAS,
    K_LEG_FORCES, K_MOTOR_INVERSE_DYNAMICS, K_PLANT_RHS, K_PLANT_STEP, K_PLANT_OUTPUTS,
    K_LEG_SENSORS, K_CONTROLLER_STEP, K_CONTROLLER_STEP_JOINT, K_CONTROLLER_STEP_PD, N_KERNELS
};

static const kernel_def KERNELS[N_KERNELS] = {
    KERNEL(leg_lengths, 1),          KERNEL(jacobian, 1),          KERNEL(jacobian_rate, 1),
    KERNEL(forward_kinematics, 0),   KERNEL(mass_matrix, 1),       KERNEL(bias, 1),
    KERNEL(leg_forces, 1),           KERNEL(motor_inverse_dynamics, 1),
    KERNEL(plant_rhs, 1),            KERNEL(plant_step, 1),        KERNEL(plant_outputs, 1),
    KERNEL(leg_sensors, 1),          KERNEL(controller_step, 1),   KERNEL(controller_step_joint, 1),
    KERNEL(controller_step_pd, 1),
};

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
    for (int k = 0; k < N_KERNELS; ++k) {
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

/* A C-contiguous float64 view of `obj`, converting lists and other real dtypes; NULL with a
 * TypeError naming the argument when it cannot be read as real numbers. */
static PyArrayObject *as_float64(PyObject *obj, const char *kernel, const char *arg) {
    if (obj == Py_None) {
        PyErr_Format(PyExc_TypeError, "%s: %s must be an array of real numbers, got None", kernel, arg);
        return NULL;
    }
    PyArrayObject *a = (PyArrayObject *)obj;
    if (PyArray_Check(obj)) {
        if (PyArray_TYPE(a) == NPY_DOUBLE && PyArray_IS_C_CONTIGUOUS(a) && PyArray_ISALIGNED(a)) {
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
    if (!PyArray_Check(given) || PyArray_TYPE((PyArrayObject *)given) != NPY_DOUBLE ||
        !PyArray_IS_C_CONTIGUOUS((PyArrayObject *)given) || !PyArray_ISWRITEABLE((PyArrayObject *)given)) {
        PyErr_Format(PyExc_TypeError, "%s: out (%s) must be a writeable C-contiguous float64 array", kd->name,
                     name);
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
    }

    const npy_intp rows = batch < 0 ? 1 : batch;
    const casadi_real *arg_ptr[MAX_IO];
    casadi_real *res_ptr[MAX_IO];
    arg_ptr[n_in] = self->p;
    for (npy_intp r = 0; r < rows; ++r) {
        for (casadi_int i = 0; i < n_in; ++i)
            arg_ptr[i] = (const double *)PyArray_DATA(in[i]) + (in_batch[i] < 0 ? 0 : r * in_size[i]);
        for (casadi_int j = 0; j < n_out; ++j) res_ptr[j] = (double *)PyArray_DATA(res[j]) + r * out_size[j];
        if (kd->fn(arg_ptr, res_ptr, self->iw, self->w, 0) != 0) {
            PyErr_Format(PyExc_RuntimeError, "%s failed", kd->name);
            goto done;
        }
        if (kd->check_outputs) {
            for (casadi_int j = 0; j < n_out; ++j) {
                if (!all_finite(res_ptr[j], out_size[j])) {
                    PyErr_Format(PyExc_ValueError,
                                 "%s: non-finite %s%s (a singular pose, or an input far out of range)", kd->name,
                                 kd->name_out(j), batch < 0 ? "" : " in a batch row");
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

#define METHOD(name, index)                                                                         \
    static PyObject *model_##name(PyObject *self, PyObject *const *args, Py_ssize_t nargs,          \
                                  PyObject *kwnames) {                                             \
        return call_kernel((ModelObject *)self, index, args, nargs, kwnames);                       \
    }
METHOD(leg_lengths, K_LEG_LENGTHS)
METHOD(jacobian, K_JACOBIAN)
METHOD(jacobian_rate, K_JACOBIAN_RATE)
METHOD(forward_kinematics, K_FORWARD_KINEMATICS)
METHOD(mass_matrix, K_MASS_MATRIX)
METHOD(bias, K_BIAS)
METHOD(leg_forces, K_LEG_FORCES)
METHOD(motor_inverse_dynamics, K_MOTOR_INVERSE_DYNAMICS)
METHOD(plant_rhs, K_PLANT_RHS)
METHOD(plant_step, K_PLANT_STEP)
METHOD(plant_outputs, K_PLANT_OUTPUTS)
METHOD(leg_sensors, K_LEG_SENSORS)
METHOD(controller_step, K_CONTROLLER_STEP)
METHOD(controller_step_joint, K_CONTROLLER_STEP_JOINT)
METHOD(controller_step_pd, K_CONTROLLER_STEP_PD)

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


/* -- the closed loop ---------------------------------------------------------------------- */

static const int CONTROLLERS[] = {K_CONTROLLER_STEP, K_CONTROLLER_STEP_JOINT, K_CONTROLLER_STEP_PD};
static const char *const CONTROLLER_NAMES[] = {"operational", "joint", "pd", NULL};

/* Offset of a scalar parameter in p, by its TOML key; -1 if absent. */
static int param_offset(const char *key) {
    int offset = 0;
    for (int k = 0; k < MB_N_PARAM_ENTRIES; ++k) {
        if (strcmp(mb_param_layout[k].key, key) == 0) return offset;
        offset += mb_param_layout[k].rows * mb_param_layout[k].cols;
    }
    return -1;
}

/* Call kernel k. CasADi functions use the argument and result slots past their own inputs and
 * outputs as scratch (mb_plant_step calls mb_plant_rhs): hand them MAX_IO slots of each. */
static int call(int k, const double **arg, double **res, casadi_int *iw, double *w) {
    const double *arg_slots[MAX_IO] = {NULL};
    double *res_slots[MAX_IO] = {NULL};
    memcpy(arg_slots, arg, sizeof(*arg) * (size_t)KERNELS[k].n_in());
    memcpy(res_slots, res, sizeof(*res) * (size_t)KERNELS[k].n_out());
    return KERNELS[k].fn(arg_slots, res_slots, iw, w, 0);
}

/* status bits the closed loop adds to the controller's */
#define STATUS_SENSOR_FAULT 16     /* a non-finite sensor, replaced by the last good one extrapolated */
#define STATUS_SATURATION_FAULT 32 /* drive saturation for longer than the allowed time */

/* The rows recorded at each control period k, before the plant advances. */
typedef struct {
    double *state, *voltage, *force, *lengths, *rates, *info;
} trace;

/* What carries over from one stretch of the loop to the next. */
typedef struct {
    double state[MB_STATE_SIZE], cstate[MB_CONTROLLER_STATE_SIZE];
    double last_l[3], last_ld[3]; /* the last finite sensor readings */
    long saturated;               /* consecutive periods in saturation */
} loop_state;

/* Run control periods k0..n-1: sensors (plus `sensor_faults`, may be NULL), controller (zero-order
 * hold), `substeps` RK4 steps of the plant. Stops after the first period whose status meets
 * `stop_mask` (returns k + 1, *fault = status) or whose state went non-finite (returns -1 - k). */
static npy_intp closed_loop(const double *p, const double *plant_p, int controller, int substeps, npy_intp k0,
                            npy_intp n, const double *commands, const double *sensor_faults, double use_filter,
                            int stop_mask, long saturation_periods, loop_state *ls, trace out, int *fault,
                            casadi_int *iw, double *w) {
    const double period = 1.0 / p[param_offset("control.rate_hz")], h = period / substeps;
    double l[3], ld[3], v[3], info[MB_INFO_SIZE], next[MB_CONTROLLER_STATE_SIZE], stepped[MB_STATE_SIZE];
    *fault = 0;
    for (npy_intp k = k0; k < n; ++k) {
        const double *sensor_arg[] = {ls->state, plant_p};
        double *sensor_res[] = {l, ld};
        call(K_LEG_SENSORS, sensor_arg, sensor_res, iw, w);
        if (sensor_faults != NULL)
            for (int j = 0; j < 3; ++j) {
                l[j] += sensor_faults[6 * k + j];
                ld[j] += sensor_faults[6 * k + 3 + j];
            }
        int status = 0;
        for (int j = 0; j < 3; ++j) { /* never hand a NaN to the controller: a lost leg's last good */
            if (!isfinite(l[j]) || !isfinite(ld[j])) { /* reading, extrapolated */
                l[j] = ls->last_l[j] + period * ls->last_ld[j];
                ld[j] = ls->last_ld[j];
                status |= STATUS_SENSOR_FAULT;
            }
        }
        const double *ctrl_arg[] = {l, ld, commands + 9 * k, &use_filter, ls->cstate, p};
        double *ctrl_res[] = {v, next, info};
        call(controller, ctrl_arg, ctrl_res, iw, w);
        if ((int)info[MB_INFO_SIZE - 1] & MB_STATUS_FK_FAILED) {
            /* the warm start lost the pose: full Newton iterations from the prediction */
            double guess[3], pose[3], residual;
            for (int j = 0; j < 3; ++j) guess[j] = ls->cstate[j] + period * ls->cstate[3 + j];
            const double *fk_arg[] = {l, guess, p};
            double *fk_res[] = {pose, &residual};
            call(K_FORWARD_KINEMATICS, fk_arg, fk_res, iw, w);
            if (status == 0 && residual <= MB_FK_TOLERANCE) { /* found: restart the estimate there */
                for (int j = 0; j < 3; ++j) ls->cstate[j] = pose[j] - period * ls->cstate[3 + j];
            } else { /* readings no pose has: treat them as lost, and use the last good ones */
                for (int j = 0; j < 3; ++j) {
                    l[j] = ls->last_l[j] + period * ls->last_ld[j];
                    ld[j] = ls->last_ld[j];
                }
                status |= STATUS_SENSOR_FAULT | MB_STATUS_FK_FAILED;
            }
            call(controller, ctrl_arg, ctrl_res, iw, w); /* the period again */
        }
        memcpy(ls->last_l, l, sizeof l); /* good readings, or their substitutes */
        memcpy(ls->last_ld, ld, sizeof ld);
        memcpy(ls->cstate, next, sizeof next);
        status |= (int)info[MB_INFO_SIZE - 1];
        ls->saturated = (status & (MB_STATUS_VOLTAGE_LIMITED | MB_STATUS_CURRENT_LIMITED)) ? ls->saturated + 1 : 0;
        if (ls->saturated > saturation_periods) status |= STATUS_SATURATION_FAULT;
        info[MB_INFO_SIZE - 1] = status;
        memcpy(out.state + MB_STATE_SIZE * k, ls->state, sizeof stepped);
        memcpy(out.voltage + 3 * k, v, sizeof v);
        memcpy(out.lengths + 3 * k, l, sizeof l);
        memcpy(out.rates + 3 * k, ld, sizeof ld);
        memcpy(out.info + MB_INFO_SIZE * k, info, sizeof info);
        for (int s = 0; s < substeps; ++s) {
            const double *step_arg[] = {ls->state, v, &h, plant_p};
            double force[3];
            double *step_res[] = {stepped, s == 0 ? out.force + 3 * k : force}; /* F_a at the period's start */
            call(K_PLANT_STEP, step_arg, step_res, iw, w);
            memcpy(ls->state, stepped, sizeof stepped);
        }
        if (!all_finite(ls->state, MB_STATE_SIZE) || !all_finite(v, 3)) return -1 - k;
        if (status & stop_mask) {
            *fault = status;
            return k + 1;
        }
    }
    return n;
}

static PyArrayObject *vector_argument(PyObject *obj, npy_intp n, const char *arg) {
    PyArrayObject *a = as_float64(obj, "simulate", arg);
    if (a == NULL) return NULL;
    if (PyArray_NDIM(a) != 1 || PyArray_DIMS(a)[0] != n || check_finite(a, "simulate", arg) < 0) {
        if (!PyErr_Occurred())
            PyErr_Format(PyExc_ValueError, "simulate: %s must have shape (%zd,)", arg, (Py_ssize_t)n);
        Py_DECREF(a);
        return NULL;
    }
    return a;
}

static PyObject *model_simulate(PyObject *self_obj, PyObject *args, PyObject *kwargs) {
    static char *keywords[] = {"controller", "state", "controller_state", "commands", "use_filter", "substeps",
                               "plant", "sensor_faults", "stop_mask", "saturation_periods", "start", "loop", NULL};
    const char *controller_name;
    PyObject *state_obj, *cstate_obj, *commands_obj, *plant_obj = NULL, *faults_obj = Py_None, *loop_obj = Py_None;
    int use_filter, substeps, stop_mask = 0;
    long saturation_periods = LONG_MAX;
    Py_ssize_t start = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "sOOOpi|O!OilnO:simulate", keywords, &controller_name, &state_obj,
                                     &cstate_obj, &commands_obj, &use_filter, &substeps, &ModelType, &plant_obj,
                                     &faults_obj, &stop_mask, &saturation_periods, &start, &loop_obj))
        return NULL;
    int controller = -1;
    for (int c = 0; CONTROLLER_NAMES[c] != NULL; ++c)
        if (strcmp(controller_name, CONTROLLER_NAMES[c]) == 0) controller = CONTROLLERS[c];
    if (controller < 0) {
        PyErr_Format(PyExc_ValueError, "simulate: controller must be 'operational', 'joint' or 'pd', got %R",
                     PyTuple_GET_ITEM(args, 0));
        return NULL;
    }
    if (substeps < 1 || saturation_periods < 0) {
        PyErr_SetString(PyExc_ValueError, "simulate: substeps must be >= 1 and saturation_periods >= 0");
        return NULL;
    }
    PyArrayObject *state0 = NULL, *cstate0 = NULL, *commands = NULL, *faults = NULL;
    PyObject *result = NULL, *arrays_obj = NULL;
    PyArrayObject *arrays[6] = {NULL};
    double *w = NULL;
    casadi_int *iw = NULL;
    if ((state0 = vector_argument(state_obj, MB_STATE_SIZE, "state")) == NULL) goto done;
    if ((cstate0 = vector_argument(cstate_obj, MB_CONTROLLER_STATE_SIZE, "controller_state")) == NULL) goto done;
    if ((commands = as_float64(commands_obj, "simulate", "commands")) == NULL) goto done;
    if (PyArray_NDIM(commands) != 2 || PyArray_DIMS(commands)[1] != 9) {
        PyErr_SetString(PyExc_ValueError, "simulate: commands must have shape (N, 9): x_c, xd_c, xdd_c per period");
        goto done;
    }
    if (check_finite(commands, "simulate", "commands") < 0) goto done;
    const npy_intp n = PyArray_DIMS(commands)[0];
    if (start < 0 || start > n) {
        PyErr_SetString(PyExc_ValueError, "simulate: start must lie within the commands");
        goto done;
    }
    if (faults_obj != Py_None) { /* NaN allowed: that is the fault */
        if ((faults = as_float64(faults_obj, "simulate", "sensor_faults")) == NULL) goto done;
        if (PyArray_NDIM(faults) != 2 || PyArray_DIMS(faults)[0] != n || PyArray_DIMS(faults)[1] != 6) {
            PyErr_SetString(PyExc_ValueError, "simulate: sensor_faults must have shape (N, 6): added to l, ld");
            goto done;
        }
    }
    /* the recording: new arrays, or those of an earlier stretch of the same run (`loop`) */
    static const char *const names[6] = {"state", "voltage", "force", "lengths", "rates", "info"};
    const npy_intp widths[6] = {MB_STATE_SIZE, 3, 3, 3, 3, MB_INFO_SIZE};
    for (int a = 0; a < 6; ++a) {
        if (loop_obj != Py_None) {
            PyObject *given = PyDict_Check(loop_obj) ? PyDict_GetItemString(loop_obj, names[a]) : NULL;
            if (given == NULL || !PyArray_Check(given) || PyArray_TYPE((PyArrayObject *)given) != NPY_DOUBLE ||
                PyArray_NDIM((PyArrayObject *)given) != 2 || PyArray_DIMS((PyArrayObject *)given)[0] != n ||
                PyArray_DIMS((PyArrayObject *)given)[1] != widths[a] ||
                !PyArray_IS_C_CONTIGUOUS((PyArrayObject *)given)) {
                PyErr_Format(PyExc_ValueError, "simulate: loop must be the dict an earlier call returned (%s)",
                             names[a]);
                goto done;
            }
            Py_INCREF(given);
            arrays[a] = (PyArrayObject *)given;
        } else {
            npy_intp dims[2] = {n, widths[a]};
            if ((arrays[a] = (PyArrayObject *)PyArray_SimpleNew(2, dims, NPY_DOUBLE)) == NULL) goto done;
        }
    }
    casadi_int sz_iw, sz_w = max_work(&sz_iw);
    w = PyMem_RawCalloc((size_t)sz_w + 1, sizeof(double)); /* own buffers: runs may share a Model across threads */
    iw = PyMem_RawCalloc((size_t)sz_iw + 1, sizeof(casadi_int));
    if (w == NULL || iw == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    loop_state ls = {.saturated = 0};
    memcpy(ls.state, PyArray_DATA(state0), sizeof ls.state);
    memcpy(ls.cstate, PyArray_DATA(cstate0), sizeof ls.cstate);
    {
        const double *sensor_arg[] = {ls.state, plant_obj == NULL ? ((ModelObject *)self_obj)->p
                                                                  : ((ModelObject *)plant_obj)->p};
        double *sensor_res[] = {ls.last_l, ls.last_ld};
        call(K_LEG_SENSORS, sensor_arg, sensor_res, iw, w);
    }
    trace out = {PyArray_DATA(arrays[0]), PyArray_DATA(arrays[1]), PyArray_DATA(arrays[2]),
                 PyArray_DATA(arrays[3]), PyArray_DATA(arrays[4]), PyArray_DATA(arrays[5])};
    npy_intp reached;
    int fault;
    const double *cmd = PyArray_DATA(commands);
    const double *sf = faults == NULL ? NULL : PyArray_DATA(faults);
    const double *p = ((ModelObject *)self_obj)->p;
    const double *plant_p = plant_obj == NULL ? p : ((ModelObject *)plant_obj)->p; /* the plant may differ */
    Py_BEGIN_ALLOW_THREADS
    reached = closed_loop(p, plant_p, controller, substeps, start, n, cmd, sf, use_filter ? 1.0 : 0.0, stop_mask,
                          saturation_periods, &ls, out, &fault, iw, w);
    Py_END_ALLOW_THREADS
    if (reached < 0) {
        PyErr_Format(PyExc_FloatingPointError, "simulate: the closed loop diverged (non-finite state) at period %zd",
                     (Py_ssize_t)(-1 - reached));
        goto done;
    }
    arrays_obj = Py_BuildValue("{sOsOsOsOsOsO}", "state", arrays[0], "voltage", arrays[1], "force", arrays[2],
                               "lengths", arrays[3], "rates", arrays[4], "info", arrays[5]);
    if (arrays_obj == NULL) goto done;
    PyObject *final_state = copy_vector(ls.state, MB_STATE_SIZE);
    PyObject *final_cstate = copy_vector(ls.cstate, MB_CONTROLLER_STATE_SIZE);
    result = Py_BuildValue("{sOsnsisNsN}", "arrays", arrays_obj, "periods", (Py_ssize_t)reached, "fault", fault,
                           "state", final_state, "controller_state", final_cstate);
done:
    Py_XDECREF(arrays_obj);
    PyMem_RawFree(w);
    PyMem_RawFree(iw);
    Py_XDECREF(state0);
    Py_XDECREF(cstate0);
    Py_XDECREF(commands);
    Py_XDECREF(faults);
    for (int a = 0; a < 6; ++a) Py_XDECREF(arrays[a]);
    return result;
}

#define DOC(name, text) {#name, (PyCFunction)(void (*)(void))model_##name, METH_FASTCALL | METH_KEYWORDS, text}
static PyMethodDef model_methods[] = {
    DOC(leg_lengths, "leg_lengths(x, out=None) -> l"),
    DOC(jacobian, "jacobian(x, out=None) -> J = dl/dx, row-major"),
    DOC(jacobian_rate, "jacobian_rate(x, xd, out=None) -> Jdot xd"),
    DOC(forward_kinematics, "forward_kinematics(l, guess, out=None) -> (x, residual); residual unchecked"),
    DOC(mass_matrix, "mass_matrix(x, out=None) -> M (controller model, no motors)"),
    DOC(bias, "bias(x, xd, out=None) -> V + G + F_fr (controller model, no motors)"),
    DOC(leg_forces, "leg_forces(x, xd, xdd, out=None) -> F_a"),
    DOC(motor_inverse_dynamics, "motor_inverse_dynamics(x, xd, xdd, out=None) -> (i, v)"),
    DOC(plant_rhs, "plant_rhs(state, v, out=None) -> d(state)/dt of the complete plant"),
    DOC(plant_step, "plant_step(state, v, h, out=None) -> (state after one RK4 step of length h, F_a at the start)"),
    DOC(plant_outputs, "plant_outputs(state, v, out=None) -> (l, ld, F_a)"),
    DOC(leg_sensors, "leg_sensors(state, out=None) -> (l, ld)"),
    DOC(controller_step, "controller_step(l, ld, command, use_filter, controller_state) -> (v, state, info)"),
    DOC(controller_step_joint, "controller_step_joint(...): the joint-space variant (Fig. 2b)"),
    DOC(controller_step_pd, "controller_step_pd(...): the PD baseline designed at neutral"),
    {"simulate", (PyCFunction)(void (*)(void))model_simulate, METH_VARARGS | METH_KEYWORDS,
     "simulate(controller, state, controller_state, commands, use_filter, substeps, plant=None, sensor_faults=None,\n"
     "         stop_mask=0, saturation_periods=inf, start=0, loop=None) -> dict\n"
     "The closed loop in C, without the GIL: per control period, sensors, the controller step\n"
     "('operational', 'joint' or 'pd'), then `substeps` RK4 steps of the plant, voltage held.\n"
     "`plant` (a Model) simulates a plant whose parameters differ from the controller's."},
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


/* -- a controller object: the fused controller step with its state kept in C -------------- */

typedef struct {
    PyObject_HEAD
    double p[MB_N_PARAMS];
    double state[MB_CONTROLLER_STATE_SIZE];
    double info[MB_INFO_SIZE];
    double use_filter;
    int kernel;
    casadi_real *w;
    casadi_int *iw;
} ControllerObject;

static int controller_init(PyObject *self_obj, PyObject *args, PyObject *kwargs) {
    ControllerObject *self = (ControllerObject *)self_obj;
    static char *keywords[] = {"model", "controller", "state", "use_filter", NULL};
    PyObject *model_obj, *state_obj;
    const char *name;
    int use_filter;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "O!sOp:Controller", keywords, &ModelType, &model_obj, &name,
                                     &state_obj, &use_filter))
        return -1;
    self->kernel = -1;
    for (int c = 0; CONTROLLER_NAMES[c] != NULL; ++c)
        if (strcmp(name, CONTROLLER_NAMES[c]) == 0) self->kernel = CONTROLLERS[c];
    if (self->kernel < 0) {
        PyErr_Format(PyExc_ValueError, "Controller: controller must be 'operational', 'joint' or 'pd', got '%s'", name);
        return -1;
    }
    PyArrayObject *state = vector_argument(state_obj, MB_CONTROLLER_STATE_SIZE, "state");
    if (state == NULL) return -1;
    memcpy(self->state, PyArray_DATA(state), sizeof self->state);
    Py_DECREF(state);
    memcpy(self->p, ((ModelObject *)model_obj)->p, sizeof self->p);
    memset(self->info, 0, sizeof self->info);
    self->use_filter = use_filter ? 1.0 : 0.0;
    return work_buffers(&self->w, &self->iw);
}

static void controller_dealloc(PyObject *self_obj) {
    ControllerObject *self = (ControllerObject *)self_obj;
    PyMem_Free(self->w);
    PyMem_Free(self->iw);
    Py_TYPE(self_obj)->tp_free(self_obj);
}

/* step(l, ld, command, out=None) -> v: one control period. */
static PyObject *controller_step(PyObject *self_obj, PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames) {
    ControllerObject *self = (ControllerObject *)self_obj;
    static const char *const names[] = {"l", "ld", "command"};
    static const npy_intp sizes[] = {3, 3, 9};
    PyObject *out = NULL;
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
        if ((in[i] = vector_argument(args[i], sizes[i], names[i])) == NULL) goto done;
    }
    if (out == NULL || out == Py_None) {
        npy_intp three = 3;
        v = (PyArrayObject *)PyArray_SimpleNew(1, &three, NPY_DOUBLE);
    } else if (PyArray_Check(out) && PyArray_TYPE((PyArrayObject *)out) == NPY_DOUBLE &&
               PyArray_IS_C_CONTIGUOUS((PyArrayObject *)out) && PyArray_ISWRITEABLE((PyArrayObject *)out) &&
               PyArray_SIZE((PyArrayObject *)out) == 3 && PyArray_NDIM((PyArrayObject *)out) == 1) {
        Py_INCREF(out);
        v = (PyArrayObject *)out;
    } else {
        PyErr_SetString(PyExc_TypeError, "step: out must be a writeable C-contiguous float64 array of shape (3,)");
    }
    if (v == NULL) goto done;
    double next[MB_CONTROLLER_STATE_SIZE];
    const double *arg[] = {PyArray_DATA(in[0]), PyArray_DATA(in[1]), PyArray_DATA(in[2]), &self->use_filter,
                           self->state, self->p};
    double *res[] = {PyArray_DATA(v), next, self->info};
    call(self->kernel, arg, res, self->iw, self->w);
    memcpy(self->state, next, sizeof next);
    result = (PyObject *)v;
    v = NULL;
done:
    for (int i = 0; i < 3; ++i) Py_XDECREF(in[i]);
    Py_XDECREF(v);
    return result;
}

static PyObject *controller_get_state(PyObject *self, void *closure) {
    (void)closure;
    return copy_vector(((ControllerObject *)self)->state, MB_CONTROLLER_STATE_SIZE);
}

static PyObject *controller_get_info(PyObject *self, void *closure) {
    (void)closure;
    return copy_vector(((ControllerObject *)self)->info, MB_INFO_SIZE);
}

static PyMethodDef controller_methods[] = {
    {"step", (PyCFunction)(void (*)(void))controller_step, METH_FASTCALL | METH_KEYWORDS,
     "step(l, ld, command, out=None) -> v: one control period (sensors and command in, voltages out)"},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef controller_getset[] = {
    {"state", controller_get_state, NULL, "a copy of the controller state", NULL},
    {"info", controller_get_info, NULL, "the last step's diagnostics [x_hat, xd_hat, i*, FK residual, status]", NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

static PyTypeObject ControllerType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "motionbase._kernels.Controller",
    .tp_basicsize = sizeof(ControllerObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Controller(model, controller, state, use_filter): a controller step with its state in C.",
    .tp_new = PyType_GenericNew,
    .tp_init = controller_init,
    .tp_dealloc = controller_dealloc,
    .tp_methods = controller_methods,
    .tp_getset = controller_getset,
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
    for (int k = 0; d != NULL && k < N_KERNELS; ++k) {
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

static struct PyModuleDef kernels_module = {
    PyModuleDef_HEAD_INIT, "_kernels", "The generated C kernels of motionbase.", -1, NULL, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__kernels(void) {
    import_array();
    if (PyType_Ready(&ModelType) < 0 || PyType_Ready(&ControllerType) < 0) return NULL;
    for (int k = 0; k < N_KERNELS; ++k) {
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
    Py_INCREF(&ControllerType);
    if (PyModule_AddObject(m, "Model", (PyObject *)&ModelType) < 0 ||
        PyModule_AddObject(m, "Controller", (PyObject *)&ControllerType) < 0 ||
        PyModule_AddObject(m, "PARAM_LAYOUT", build_layout()) < 0 ||
        PyModule_AddObject(m, "SIGNATURES", build_signatures()) < 0 ||
        PyModule_AddIntConstant(m, "N_PARAMS", MB_N_PARAMS) < 0 ||
        PyModule_AddIntConstant(m, "STATE_SIZE", MB_STATE_SIZE) < 0 ||
        PyModule_AddIntConstant(m, "CONTROLLER_STATE_SIZE", MB_CONTROLLER_STATE_SIZE) < 0 ||
        PyModule_AddIntConstant(m, "INFO_SIZE", MB_INFO_SIZE) < 0 ||
        PyModule_AddIntConstant(m, "STATUS_COMMAND_LIMITED", MB_STATUS_COMMAND_LIMITED) < 0 ||
        PyModule_AddIntConstant(m, "STATUS_FK_FAILED", MB_STATUS_FK_FAILED) < 0 ||
        PyModule_AddIntConstant(m, "STATUS_VOLTAGE_LIMITED", MB_STATUS_VOLTAGE_LIMITED) < 0 ||
        PyModule_AddIntConstant(m, "STATUS_CURRENT_LIMITED", MB_STATUS_CURRENT_LIMITED) < 0 ||
        PyModule_AddIntConstant(m, "STATUS_SENSOR_FAULT", STATUS_SENSOR_FAULT) < 0 ||
        PyModule_AddIntConstant(m, "STATUS_SATURATION_FAULT", STATUS_SATURATION_FAULT) < 0 ||
        PyModule_AddObject(m, "FK_TOLERANCE", PyFloat_FromDouble(MB_FK_TOLERANCE)) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
