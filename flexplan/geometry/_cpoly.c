/* The mold polynomial's compiled kernel: partial derivatives of z = sum c x^p y^q by
 * Horner's scheme (``polynomial._Horner``), at n points in one call.
 *
 * ``_Horner.evaluate`` (numpy, in place on (n,) arrays) and ``_Horner.scalar`` (Python
 * floats) take the same operations in the same order; so does ``horner`` here, point by
 * point: the same values to the last bit (``tests/geometry/test_polynomial.py``). What it
 * saves is numpy's per-call overhead: a derivative of a quartic is ~15 in-place
 * operations, each ~1 us of overhead on the few hundred samples of one ply evaluation.
 *
 * A scheme is given as its number of rows (powers of y, highest first), each row's
 * number of coefficients (its polynomial in x, highest power first; 0: no term in that
 * power of y) and the coefficients of all rows in order (``_Horner.rows`` flattened).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif

typedef long long i64;

#include "_horner.h"

static int get(PyObject *obj, Py_buffer *view, int writable, Py_ssize_t item, const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0)
        return 0;
    if (view->itemsize != item) {
        PyErr_Format(PyExc_TypeError, "%s: expected %zd-byte items", name, item);
        PyBuffer_Release(view);
        return 0;
    }
    return 1;
}

/* The four arguments of a call (ints, coef, xy, out; out written), 8-byte items each;
 * 0 with a Python error set and no buffer held */
static int get_four(PyObject *args, Py_buffer view[4])
{
    PyObject *obj[4];
    static const char *names[4] = {"ints", "coef", "xy", "out"};
    if (!PyArg_ParseTuple(args, "OOOO", &obj[0], &obj[1], &obj[2], &obj[3]))
        return 0;
    for (int got = 0; got < 4; ++got)
        if (!get(obj[got], &view[got], got == 3, 8, names[got])) {
            for (int i = 0; i < got; ++i)
                PyBuffer_Release(&view[i]);
            return 0;
        }
    return 1;
}

static void release_four(Py_buffer view[4])
{
    for (int i = 0; i < 4; ++i)
        PyBuffer_Release(&view[i]);
}

/* derivatives(ints, coef, xy, out): out (n, k) of k schemes at the points xy (n, 2);
 * ints: per scheme its number of rows, then each row's length; coef: the schemes'
 * coefficients in order */
static PyObject *py_derivatives(PyObject *self, PyObject *args)
{
    Py_buffer view[4];
    if (!get_four(args, view))
        return NULL;
    const i64 *ints = view[0].buf;
    const double *coef = view[1].buf, *xy = view[2].buf;
    double *out = view[3].buf;
    Py_ssize_t n_int = view[0].len / 8, n_coef = view[1].len / 8, n = view[2].len / 16;
    /* walk the schemes once to check them against the arrays' sizes */
    Py_ssize_t k = 0, at = 0, used = 0;
    int ok = view[2].len % 16 == 0;
    while (ok && at < n_int) {
        i64 rows = ints[at];
        if (rows < 0 || at + 1 + rows > n_int) {
            ok = 0;
            break;
        }
        for (i64 r = 0; r < rows; ++r) {
            if (ints[at + 1 + r] < 0)
                ok = 0;
            used += ints[at + 1 + r];
        }
        at += 1 + rows;
        ++k;
    }
    ok = ok && used == n_coef && view[3].len == 8 * n * k;
    if (ok) {
        Py_BEGIN_ALLOW_THREADS
        const i64 *sch = ints;
        const double *c = coef;
        for (Py_ssize_t s = 0; s < k; ++s) {
            i64 rows = sch[0];
            for (Py_ssize_t i = 0; i < n; ++i)
                out[i * k + s] = horner(rows, sch + 1, c, xy[2 * i], xy[2 * i + 1]);
            for (i64 r = 0; r < rows; ++r)
                c += sch[1 + r];
            sch += 1 + rows;
        }
        Py_END_ALLOW_THREADS
    } else {
        PyErr_SetString(PyExc_ValueError,
                        "derivatives: schemes, coefficients and points do not match");
    }
    release_four(view);
    if (!ok)
        return NULL;
    Py_RETURN_NONE;
}

/* normals(ints, coef, xy, out): the upward unit normals (n, 3) of ``Surface.normal`` at
 * xy (n, 2) from the two gradient schemes (d/dx, d/dy) in ints / coef: with length =
 * sqrt(gx gx + gy gy + 1), (gx / -length, gy / -length, 1 / length), numpy's order */
static PyObject *py_normals(PyObject *self, PyObject *args)
{
    Py_buffer view[4];
    if (!get_four(args, view))
        return NULL;
    const i64 *ints = view[0].buf;
    const double *coef = view[1].buf, *xy = view[2].buf;
    double *out = view[3].buf;
    Py_ssize_t n_int = view[0].len / 8, n_coef = view[1].len / 8, n = view[2].len / 16;
    /* two schemes: [rows_x, lens..., rows_y, lens...] */
    int ok = view[2].len % 16 == 0 && view[3].len == 24 * n && n_int >= 2;
    i64 rx = ok ? ints[0] : 0, ry = 0;
    Py_ssize_t used = 0;
    ok = ok && rx >= 0 && 1 + rx < n_int;
    if (ok) {
        ry = ints[1 + rx];
        ok = ry >= 0 && 2 + rx + ry == n_int;
    }
    for (Py_ssize_t k = 1; ok && k < n_int; ++k)
        if (k != 1 + rx) {
            if (ints[k] < 0)
                ok = 0;
            used += ints[k];
        }
    ok = ok && used == n_coef;
    if (ok) {
        const i64 *lx = ints + 1, *ly = ints + 2 + rx;
        Py_ssize_t cx = 0;
        for (i64 r = 0; r < rx; ++r)
            cx += lx[r];
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < n; ++i) {
            const double x = xy[2 * i], y = xy[2 * i + 1];
            const double gx = horner(rx, lx, coef, x, y), gy = horner(ry, ly, coef + cx, x, y);
            const double length = sqrt(gx * gx + gy * gy + 1.0);
            out[3 * i] = gx / -length;
            out[3 * i + 1] = gy / -length;
            out[3 * i + 2] = 1.0 / length;
        }
        Py_END_ALLOW_THREADS
    } else {
        PyErr_SetString(PyExc_ValueError,
                        "normals: schemes, coefficients and points do not match");
    }
    release_four(view);
    if (!ok)
        return NULL;
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"normals", py_normals, METH_VARARGS,
     "normals(ints, coef, xy, out)\n\nThe upward unit normals (n, 3) of Surface.normal at "
     "xy (n, 2) from the d/dx and d/dy schemes packed as for derivatives."},
    {"derivatives", py_derivatives, METH_VARARGS,
     "derivatives(ints, coef, xy, out)\n\nk partial derivatives of a polynomial by Horner's "
     "scheme (polynomial._Horner) at n points xy (n, 2) float64 into out (n, k): ints "
     "(int64) per scheme its number of rows and each row's length, coef (float64) the "
     "schemes' coefficients in order."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_cpoly",
    "Compiled kernel of the mold polynomial (polynomial.py): Horner's scheme at many points.",
    -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__cpoly(void) { return PyModule_Create(&module); }
