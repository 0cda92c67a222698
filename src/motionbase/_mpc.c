/* motionbase._mpc: the CPython binding of the model-predictive cueing's QP solver (src/libmb/mb_mpc.c).
 *
 * Thin: `solve` checks its arrays (float64, C-contiguous, shapes), then runs one mb_mpc_solve
 * without the GIL and returns its status, iterations, residuals and the solve's own time in C
 * (CLOCK_MONOTONIC around mb_mpc_solve alone: wall, with any preemption; and the thread's CPU time). Every buffer is the caller's: nothing is
 * allocated per solve.
 */
#define _POSIX_C_SOURCE 199309L
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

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

static PyObject *solve(PyObject *self, PyObject *args) {
    (void)self;
    PyArrayObject *Minv, *H, *A, *b, *Fx, *Fr, *Gx, *lo, *hi, *rho, *s, *r, *u, *z, *y, *work;
    double sigma, alpha, eps, accept;
    int max_iter, block, checked, hard;
    if (!PyArg_ParseTuple(args, "O!O!O!O!O!O!O!O!O!O!O!O!O!O!O!O!dddidiii", &PyArray_Type, &Minv, &PyArray_Type, &H,
                          &PyArray_Type, &A, &PyArray_Type, &b, &PyArray_Type, &Fx, &PyArray_Type, &Fr, &PyArray_Type, &Gx,
                          &PyArray_Type, &lo, &PyArray_Type, &hi, &PyArray_Type, &rho, &PyArray_Type, &s, &PyArray_Type, &r,
                          &PyArray_Type, &u, &PyArray_Type, &z, &PyArray_Type, &y, &PyArray_Type, &work,
                          &sigma, &alpha, &eps, &max_iter, &accept, &block, &checked, &hard))
        return NULL;
    npy_intp n = PyArray_SIZE(u), m = PyArray_SIZE(z), ns = PyArray_SIZE(s), nr = PyArray_SIZE(r), nx = PyArray_SIZE(b);
    if (nx < 1 || nx > MB_MPC_MAX_STATE) {
        PyErr_Format(PyExc_ValueError, "b: the recursion's state has %zd entries, 1 to %d are supported", (Py_ssize_t)nx,
                     MB_MPC_MAX_STATE);
        return NULL;
    }
    npy_intp nout = n > 0 ? m / n - 1 : 0;
    if (n < 1 || m != (nout + 1) * n || nout < 1 || nout > nx) {
        PyErr_SetString(PyExc_ValueError,
                        "z: (nout + 1) n constraint rows are needed, 1 <= nout <= nx (the recursion's first states, then the jerks)");
        return NULL;
    }
    if (!check(Minv, "Minv", n, n, 0) || !check(H, "H", n, n, 0) || !check(A, "A", nx, nx, 0) ||
        !check(Fx, "Fx", n, ns, 0) || !check(Fr, "Fr", n, nr, 0) || !check(Gx, "Gx", m, ns, 0) ||
        !check(lo, "lo", m, -1, 0) || !check(hi, "hi", m, -1, 0) || !check(rho, "rho", m, -1, 0) || !check(s, "s", ns, -1, 0) ||
        !check(r, "r", nr, -1, 0) || !check(u, "u", n, -1, 1) || !check(z, "z", m, -1, 1) ||
        !check(y, "y", m, -1, 1) || !check(work, "work", 2 * n + 2 * m, -1, 1))
        return NULL;
    if (max_iter < 1) {
        PyErr_SetString(PyExc_ValueError, "max_iter must be >= 1");
        return NULL;
    }
    mb_mpc_qp qp = {.n = (int)n,
                    .m = (int)m,
                    .ns = (int)ns,
                    .nr = (int)nr,
                    .Minv = PyArray_DATA(Minv),
                    .H = PyArray_DATA(H),
                    .nx = (int)nx,
                    .nout = (int)nout,
                    .A = PyArray_DATA(A),
                    .b = PyArray_DATA(b),
                    .Fx = PyArray_DATA(Fx),
                    .Fr = PyArray_DATA(Fr),
                    .Gx = PyArray_DATA(Gx),
                    .lo = PyArray_DATA(lo),
                    .hi = PyArray_DATA(hi),
                    .rho = PyArray_DATA(rho),
                    .sigma = sigma,
                    .alpha = alpha,
                    .eps = eps,
                    .max_iter = max_iter,
                    .accept = accept,
                    .block = block,
                    .checked = checked,
                    .hard = hard};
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
    double seconds = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    double cpu = (double)(c1.tv_sec - c0.tv_sec) + 1e-9 * (double)(c1.tv_nsec - c0.tv_nsec);
    return Py_BuildValue("iiddddd", info.status, info.iterations, info.primal, info.dual, info.violation, seconds, cpu);
}

static PyMethodDef methods[] = {
    {"solve", solve, METH_VARARGS,
     "solve(Minv, H, A, b, Fx, Fr, Gx, lo, hi, rho, s, r, u, z, y, work, sigma, alpha, eps, max_iter, accept, block, checked, hard)"
     " -> (status, iterations, primal, dual, violation, seconds, cpu_seconds): one QP of the MPC (mb_mpc_solve), warm "
     "started from u, z, y and writing them back; status 0 solved, 1 inaccurate but within accept (over the rows "
     "i % block < checked; block 0: all; of the outputs the first hard and the jerks), 2 failed"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_mpc", "The model-predictive cueing's QP solver in C (mb_mpc).", -1, methods, NULL,
    NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__mpc(void) {
    import_array();
    return PyModule_Create(&module);
}
