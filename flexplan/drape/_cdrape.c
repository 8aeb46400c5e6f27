/* The drape's compiled kernel: the values of constraints (a)-(d), the L_tol ball, the
 * landing guard and the floor, and each row's derivatives by its own gripper's
 * coordinates, at one design vector (``ConstraintSet._values``); and the objective's
 * clearance rule per ply sample, with its derivatives by the sample's gap and point
 * (``_Drape.clearance_shortfall`` / ``_clearance_gradient``; the sums stay numpy's).
 *
 * The same arithmetic as the numpy families of ``constraints.py``, operation for
 * operation and in the same order (three-term sums left to right, as numpy reduces a
 * row of three; products and quotients grouped as the Python expressions group them;
 * ``np.maximum``'s NaN passed on), and the mold height and slopes by the Horner scheme
 * of ``polynomial._Horner.scalar``: the same values to the last bit
 * (``tests/drape/test_cdrape.py``), so a plan's waypoints do not depend on whether the
 * kernel is built. What it saves is numpy's per-call overhead and temporaries: an SLSQP
 * subproblem of a 3x2 ply asks for the constraints of a handful of grippers tens of
 * times, ~60 numpy calls each, and for the objective, whose clearance rule measures
 * every sample's distance to every front (Example 2: ~400 x 13, 108 us a call in numpy).
 *
 * ``ConstraintSet._kernel`` packs everything fixed for the iteration into one float64
 * and one int64 array (the layout is that function's docstring). Units as there: [m],
 * [m^2] for the inclination rows, slopes [-].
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

/* np.maximum(a, b) for a possibly NaN, b not */
static double np_max(double a, double b)
{
    return (isnan(a) || a >= b) ? a : b;
}

#include "../geometry/_horner.h"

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

static PyObject *py_constraint_values(PyObject *self, PyObject *args)
{
    PyObject *obj[5];
    Py_buffer view[5];
    static const char *names[5] = {"fplan", "iplan", "x", "val", "der"};
    static const Py_ssize_t items[5] = {8, 8, 8, 8, 8};
    if (!PyArg_ParseTuple(args, "OOOOO", &obj[0], &obj[1], &obj[2], &obj[3], &obj[4]))
        return NULL;
    int got = 0;
    for (; got < 5; ++got)
        if (!get(obj[got], &view[got], got >= 3, items[got], names[got]))
            break;
    if (got < 5) {
        for (int i = 0; i < got; ++i)
            PyBuffer_Release(&view[i]);
        return NULL;
    }
    const double *F = view[0].buf, *x = view[2].buf;
    const i64 *I = view[1].buf;
    double *val = view[3].buf, *der = view[4].buf;
    const i64 N = I[0], nf = I[1], n = I[2], nc = I[3], ns = I[4], nr = I[5], nb = I[6],
              ng = I[7], m = I[8];
    int ok = view[2].len == n * 8 && view[3].len == m * 8 && view[4].len == 3 * m * 8 &&
             nf <= 4096 && N <= 65536;
    if (!ok) {
        for (int i = 0; i < 5; ++i)
            PyBuffer_Release(&view[i]);
        PyErr_SetString(PyExc_ValueError, "constraint_values: sizes do not match the plan");
        return NULL;
    }
    const i64 *flat = I + 9, *freeg = flat + n, *keep = freeg + nf, *cone = keep + nf,
              *seg_ga = cone + nc, *seg_gb = seg_ga + ns, *row_seg = seg_gb + ns,
              *row_kind = row_seg + nr, *ball = row_kind + nr, *guard = ball + nb,
              *hz = guard + ng;
    const double c_dist = F[0], c_sat = F[1], tb = F[2], tg2 = F[3], eps2 = F[4],
                 ball_const = F[5], c_land = F[6], land_radius = F[7];
    const double *base = F + 8, *near = base + 3 * N, *targ = near + 3 * nf,
                 *seg_point = targ + 3 * nf, *seg_len = seg_point + 3 * ns,
                 *seg_cmax = seg_len + ns, *seg_cmin = seg_cmax + ns, *hc = seg_cmin + ns;
    /* the three Horner schemes: height, d/dx, d/dy */
    const i64 *hl[3];
    const double *hcoef[3];
    i64 hn[3];
    {
        const i64 *p = hz;
        const double *c = hc;
        for (int k = 0; k < 3; ++k) {
            hn[k] = p[0];
            hl[k] = p + 1;
            hcoef[k] = c;
            for (i64 r = 0; r < hn[k]; ++r)
                c += hl[k][r];
            p += 1 + hn[k];
        }
    }
    double *P = PyMem_Malloc(sizeof(double) * (size_t)(3 * N + 3 * nf + 4 * nf + 1));
    if (P == NULL) {
        for (int i = 0; i < 5; ++i)
            PyBuffer_Release(&view[i]);
        return PyErr_NoMemory();
    }
    double *Pf = P + 3 * N, *above = Pf + 3 * nf, *up = above + nf;
    i64 row = 0;
    Py_BEGIN_ALLOW_THREADS
    /* _free_geometry: the positions, the free grippers', their height above the mold and
     * (-dh/dx, -dh/dy, 1) */
    for (i64 k = 0; k < 3 * N; ++k)
        P[k] = base[k];
    for (i64 k = 0; k < n; ++k)
        P[flat[k]] = x[k];
    for (i64 i = 0; i < nf; ++i) {
        const double *p = P + 3 * freeg[i];
        double *q = Pf + 3 * i;
        q[0] = p[0];
        q[1] = p[1];
        q[2] = p[2];
        double h = horner(hn[0], hl[0], hcoef[0], q[0], q[1]);
        double gx = horner(hn[1], hl[1], hcoef[1], q[0], q[1]);
        double gy = horner(hn[2], hl[2], hcoef[2], q[0], q[1]);
        above[i] = q[2] - h;
        up[3 * i] = -gx;
        up[3 * i + 1] = -gy;
        up[3 * i + 2] = 1.0;
    }
    /* (a) height above the mold */
    for (i64 i = 0; i < nf; ++i, ++row) {
        const double *q = Pf + 3 * i, *f = near + 3 * i;
        double d0 = q[0] - f[0], d1 = q[1] - f[1], d2 = q[2] - f[2];
        double dist = sqrt((d0 * d0 + d1 * d1) + d2 * d2);
        double reach = c_dist * dist;
        int sat = reach >= c_sat;
        double dmin = keep[i] ? (sat ? c_sat : reach) : 0.0;
        val[row] = above[i] - dmin;
        double *g = der + 3 * row;
        if (keep[i] && !sat) {
            double mx = np_max(dist, 1e-12);
            g[0] = up[3 * i] - (c_dist * d0) / mx;
            g[1] = up[3 * i + 1] - (c_dist * d1) / mx;
            g[2] = up[3 * i + 2] - (c_dist * d2) / mx;
        } else {
            g[0] = up[3 * i] - 0.0;
            g[1] = up[3 * i + 1] - 0.0;
            g[2] = up[3 * i + 2] - 0.0;
        }
    }
    /* (b) the target cone */
    for (i64 k = 0; k < nc; ++k, ++row) {
        i64 i = cone[k];
        const double *q = Pf + 3 * i, *t = targ + 3 * i;
        double dx = q[0] - t[0], dy = q[1] - t[1];
        double r = sqrt((dx * dx + dy * dy) + eps2);
        val[row] = (q[2] - t[2]) * tb - r;
        double *g = der + 3 * row;
        g[0] = -(dx / r);
        g[1] = -(dy / r);
        g[2] = tb;
    }
    /* (c) segment lengths, (d) inclination: per row its segment and family */
    for (i64 k = 0; k < nr; ++k, ++row) {
        i64 sg = row_seg[k];
        const double *pa = P + 3 * seg_ga[sg];
        const double *pb = seg_gb[sg] >= 0 ? P + 3 * seg_gb[sg] : seg_point + 3 * sg;
        double d0 = pa[0] - pb[0], d1 = pa[1] - pb[1], d2 = pa[2] - pb[2];
        double dist = sqrt((d0 * d0 + d1 * d1) + d2 * d2);
        double mx = np_max(dist, 1e-12);
        double u0 = d0 / mx, u1 = d1 / mx, u2 = d2 / mx;
        double *g = der + 3 * row;
        switch (row_kind[k]) {
        case 0:
            val[row] = seg_cmax[sg] * seg_len[sg] - dist;
            g[0] = -u0;
            g[1] = -u1;
            g[2] = -u2;
            break;
        case 1:
            val[row] = dist - seg_cmin[sg] * seg_len[sg];
            g[0] = u0;
            g[1] = u1;
            g[2] = u2;
            break;
        default:
            val[row] = tg2 * (d0 * d0 + d1 * d1) - d2 * d2;
            g[0] = (2.0 * tg2) * d0;
            g[1] = (2.0 * tg2) * d1;
            g[2] = -2.0 * d2;
        }
    }
    /* the L_tol ball */
    for (i64 k = 0; k < nb; ++k, ++row) {
        i64 i = ball[k];
        const double *q = Pf + 3 * i, *t = targ + 3 * i;
        double d0 = q[0] - t[0], d1 = q[1] - t[1], d2 = q[2] - t[2];
        double dist = sqrt(((d0 * d0 + d1 * d1) + d2 * d2) + eps2);
        val[row] = ball_const - dist;
        double *g = der + 3 * row;
        g[0] = -(d0 / dist);
        g[1] = -(d1 / dist);
        g[2] = -(d2 / dist);
    }
    /* the landing guard */
    for (i64 k = 0; k < ng; ++k, ++row) {
        i64 i = guard[k];
        const double *q = Pf + 3 * i, *t = targ + 3 * i;
        double dx = q[0] - t[0], dy = q[1] - t[1];
        double r = sqrt((dx * dx + dy * dy) + eps2);
        val[row] = above[i] - c_land * (r - land_radius);
        double *g = der + 3 * row;
        g[0] = up[3 * i] - (c_land * dx) / r;
        g[1] = up[3 * i + 1] - (c_land * dy) / r;
        g[2] = 1.0;
    }
    /* the floor */
    for (i64 i = 0; i < nf; ++i, ++row) {
        val[row] = above[i];
        double *g = der + 3 * row;
        g[0] = up[3 * i];
        g[1] = up[3 * i + 1];
        g[2] = up[3 * i + 2];
    }
    Py_END_ALLOW_THREADS
    PyMem_Free(P);
    for (int i = 0; i < 5; ++i)
        PyBuffer_Release(&view[i]);
    if (row != m) {
        PyErr_SetString(PyExc_ValueError, "constraint_values: row count differs from the plan");
        return NULL;
    }
    Py_RETURN_NONE;
}

/* The squared distance of sample k to its nearest front and that front (np.min's value,
 * np.argmin's index: the first of equal ones, the first NaN if any) */
static double nearest(const double *pts, const double *fronts, i64 nfr, i64 k, i64 *at)
{
    const double *p = pts + 3 * k;
    double best = 0.0;
    i64 where = -1;
    for (i64 f = 0; f < nfr; ++f) {
        const double *q = fronts + 3 * f;
        double d0 = p[0] - q[0], d1 = p[1] - q[1], d2 = p[2] - q[2];
        double s2 = (d0 * d0 + d1 * d1) + d2 * d2;
        if (isnan(s2)) {
            best = s2;
            where = f;
            break;
        }
        if (where < 0 || s2 < best) {
            best = s2;
            where = f;
        }
    }
    *at = where;
    return best;
}

/* ``_hinge``: max(x, 0) made C1 over [0, delta] (two_delta = 2 delta, half = delta / 2) */
static double hinge(double x, double delta, double two_delta, double half)
{
    return x <= 0.0 ? 0.0 : (x < delta ? x * x / two_delta : x - half);
}

static double hinge_slope(double x, double delta)
{
    return x <= 0.0 ? 0.0 : (x < delta ? x / delta : 1.0);
}

/* The clearance rule's height for sample k: min(c_dist (d - L_tol)^+, cap) with d its
 * distance to the nearest front (written, with c_dist (d - L_tol)^+ and that front) */
static double clearance_need(const double *pts, const double *fronts, i64 F, i64 k,
                             double cap, double c_dist, double L_tol, double *d, double *raw,
                             i64 *at)
{
    *d = sqrt(nearest(pts, fronts, F, k, at));
    *raw = c_dist * np_max(*d - L_tol, 0.0);
    return (isnan(*raw) || *raw <= cap) ? *raw : cap; /* np.minimum */
}

/* The clearance rule's slopes at sample k (``_clearance_gradient``'s numpy, per sample):
 * returns w h'(need - gap) / m, the derivative by the gap (with the sign the caller
 * subtracts), and writes the derivative by the sample's point (3) */
static double clearance_slope(const double *pts, const double *gap, const double *fronts,
                              const double *cap, i64 F, i64 k, double c_dist, double L_tol,
                              double delta, double w, double m, double *gp)
{
    i64 at;
    double d, raw, need = clearance_need(pts, fronts, F, k, cap[k], c_dist, L_tol, &d, &raw,
                                         &at);
    double h = w * hinge_slope(need - gap[k], delta) / m;
    double slope = (d > L_tol && raw < cap[k]) ? c_dist : 0.0;
    double dd = d > 0.0 ? d : INFINITY, hs = h * slope;
    const double *p = pts + 3 * k, *q = fronts + 3 * (at < 0 ? 0 : at);
    for (int c = 0; c < 3; ++c)
        gp[c] = at < 0 ? NAN : hs * ((p[c] - q[c]) / dd);
    return h;
}

/* Buffers of the clearance calls: points (K, 3), gap (K,), fronts (F, 3), cap (K,), then
 * the outputs */
static int clearance_buffers(PyObject *args, const char *name, int n_out, double *par,
                             Py_buffer *view, i64 *K, i64 *F)
{
    PyObject *obj[6];
    int n_in = 4, nb = n_in + n_out;
    if (n_out == 1) {
        if (!PyArg_ParseTuple(args, "OOOOOddd", &obj[0], &obj[1], &obj[2], &obj[3], &obj[4],
                              &par[0], &par[1], &par[2]))
            return 0;
    } else if (!PyArg_ParseTuple(args, "OOOOOOddddd", &obj[0], &obj[1], &obj[2], &obj[3],
                                 &obj[4], &obj[5], &par[0], &par[1], &par[2], &par[3],
                                 &par[4])) {
        return 0;
    }
    int got = 0;
    for (; got < nb; ++got)
        if (!get(obj[got], &view[got], got >= n_in, 8, name))
            break;
    if (got == nb) {
        *K = view[1].len / 8;
        *F = view[2].len / 24;
        Py_ssize_t want[6] = {3 * *K, *K, 3 * *F, *K, *K, 3 * *K};
        for (int i = 0; i < nb; ++i)
            if (view[i].len != want[i] * 8) {
                PyErr_Format(PyExc_ValueError, "%s: sizes do not match", name);
                break;
            }
        if (!PyErr_Occurred())
            return 1;
    }
    for (int i = 0; i < got; ++i)
        PyBuffer_Release(&view[i]);
    return 0;
}

static PyObject *py_clearance_terms(PyObject *self, PyObject *args)
{
    Py_buffer view[5];
    double par[3];
    i64 K, F;
    if (!clearance_buffers(args, "clearance_terms", 1, par, view, &K, &F))
        return NULL;
    const double *pts = view[0].buf, *gap = view[1].buf, *fronts = view[2].buf,
                 *cap = view[3].buf;
    double *out = view[4].buf;
    const double c_dist = par[0], L_tol = par[1], delta = par[2];
    const double two_delta = 2 * delta, half = 0.5 * delta;
    Py_BEGIN_ALLOW_THREADS
    for (i64 k = 0; k < K; ++k) {
        i64 at;
        double d, raw, need = clearance_need(pts, fronts, F, k, cap[k], c_dist, L_tol, &d, &raw,
                                             &at);
        out[k] = hinge(need - gap[k], delta, two_delta, half);
    }
    Py_END_ALLOW_THREADS
    for (int i = 0; i < 5; ++i)
        PyBuffer_Release(&view[i]);
    Py_RETURN_NONE;
}

static PyObject *py_clearance_slopes(PyObject *self, PyObject *args)
{
    Py_buffer view[6];
    double par[5];
    i64 K, F;
    if (!clearance_buffers(args, "clearance_slopes", 2, par, view, &K, &F))
        return NULL;
    const double *pts = view[0].buf, *gap = view[1].buf, *fronts = view[2].buf,
                 *cap = view[3].buf;
    double *h_out = view[4].buf, *gp = view[5].buf;
    const double c_dist = par[0], L_tol = par[1], delta = par[2], w = par[3], m = par[4];
    Py_BEGIN_ALLOW_THREADS
    for (i64 k = 0; k < K; ++k)
        h_out[k] = clearance_slope(pts, gap, fronts, cap, F, k, c_dist, L_tol, delta, w, m,
                                   gp + 3 * k);
    Py_END_ALLOW_THREADS
    for (int i = 0; i < 6; ++i)
        PyBuffer_Release(&view[i]);
    Py_RETURN_NONE;
}

/* hinges(x, out, shift, sign, delta, slope): out[k] = the smoothed hinge of
 * shift + sign * x[k] (``incremental._hinge``), or its slope (``_hinge_slope``) where
 * slope is true; sign -1 and shift c give c - x[k] exactly (IEEE a + (-b) is a - b). */
static PyObject *py_hinges(PyObject *self, PyObject *args)
{
    PyObject *xo, *oo;
    double shift, sign, delta;
    int slope;
    if (!PyArg_ParseTuple(args, "OOdddp", &xo, &oo, &shift, &sign, &delta, &slope))
        return NULL;
    Py_buffer xv, ov;
    if (!get(xo, &xv, 0, sizeof(double), "x"))
        return NULL;
    if (!get(oo, &ov, 1, sizeof(double), "out")) {
        PyBuffer_Release(&xv);
        return NULL;
    }
    i64 n = xv.len / (i64)sizeof(double);
    if (ov.len != xv.len) {
        PyBuffer_Release(&xv);
        PyBuffer_Release(&ov);
        PyErr_SetString(PyExc_ValueError, "hinges: x and out differ in size");
        return NULL;
    }
    const double *x = xv.buf;
    double *out = ov.buf;
    const double two_delta = 2 * delta, half = 0.5 * delta;
    for (i64 k = 0; k < n; ++k) {
        double v = shift + sign * x[k];
        out[k] = slope ? hinge_slope(v, delta) : hinge(v, delta, two_delta, half);
    }
    PyBuffer_Release(&xv);
    PyBuffer_Release(&ov);
    Py_RETURN_NONE;
}

/* numpy's sum of a contiguous float64 row (``np.add.reduce``: pairwise, eight
 * accumulators in blocks of up to 128, from 0.0 below 8 items) */
static double pairwise_sum(const double *a, i64 n)
{
    if (n < 8) {
        double res = 0.0;
        for (i64 i = 0; i < n; ++i)
            res += a[i];
        return res;
    }
    if (n <= 128) {
        double r[8];
        for (int j = 0; j < 8; ++j)
            r[j] = a[j];
        i64 i = 8;
        for (; i < n - (n % 8); i += 8)
            for (int j = 0; j < 8; ++j)
                r[j] += a[i + j];
        double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; ++i)
            res += a[i];
        return res;
    }
    i64 n2 = n / 2;
    n2 -= n2 % 8;
    return pairwise_sum(a, n2) + pairwise_sum(a + n2, n - n2);
}

/* linear_value(arrays, par, flags) -> f: ``_LinearDrapeObjective.value`` after its point
 * (``_point``): the penetration, clearance, angle, compression, target and diagonal-sag
 * terms in its order, each sum numpy's pairwise sum, with the front-alignment term
 * (computed by the caller) added where it comes. arrays: (gap (K,), pts (K, 3), fronts
 * (F, 3), cap (K,), angles (na,), compressed y (nc,), P (N, 3), free (nf,) int64, T_free
 * (nf, 3), w (nf,), cross (ncr,)); par: (w_penetration, w_clearance, m, c_dist_mold,
 * L_tol, smooth_length, smooth_angle^2, smooth_angle, w_compression, alignment term,
 * w_diag_sag, c_diag_sag); flags: (clearance, compression, alignment, diagonals). */
static PyObject *py_linear_value(PyObject *self, PyObject *args)
{
    PyObject *arr, *flg;
    double par[12];
    if (!PyArg_ParseTuple(args, "O!(dddddddddddd)O!", &PyTuple_Type, &arr, &par[0], &par[1],
                          &par[2], &par[3], &par[4], &par[5], &par[6], &par[7], &par[8],
                          &par[9], &par[10], &par[11], &PyTuple_Type, &flg))
        return NULL;
    if (PyTuple_GET_SIZE(arr) != 11 || PyTuple_GET_SIZE(flg) != 4) {
        PyErr_SetString(PyExc_ValueError, "linear_value: 11 arrays and 4 flags");
        return NULL;
    }
    int fl[4];
    for (int j = 0; j < 4; ++j) {
        fl[j] = PyObject_IsTrue(PyTuple_GET_ITEM(flg, j));
        if (fl[j] < 0)
            return NULL;
    }
    static const char *names[11] = {"gap", "pts", "fronts", "cap", "angles", "compressed",
                                    "P", "free", "T_free", "w", "cross"};
    Py_buffer v[11];
    int got = 0;
    for (; got < 11; ++got)
        if (!get(PyTuple_GET_ITEM(arr, got), &v[got], 0, 8, names[got]))
            break;
    i64 K = got == 11 ? v[0].len / 8 : 0, F = got == 11 ? v[2].len / 24 : 0;
    i64 na = got == 11 ? v[4].len / 8 : 0, nc = got == 11 ? v[5].len / 8 : 0;
    i64 N = got == 11 ? v[6].len / 24 : 0, nf = got == 11 ? v[7].len / 8 : 0;
    i64 ncr = got == 11 ? v[10].len / 8 : 0;
    int ok = got == 11 && v[2].len % 24 == 0 && v[6].len % 24 == 0 && v[8].len == 24 * nf
             && v[9].len == 8 * nf && (!fl[0] || (v[1].len == 24 * K && v[3].len == 8 * K));
    const i64 *free = ok ? v[7].buf : NULL;
    for (i64 i = 0; ok && i < nf; ++i)
        if (free[i] < 0 || free[i] >= N)
            ok = 0;
    if (!ok) {
        for (int i = 0; i < got; ++i)
            PyBuffer_Release(&v[i]);
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "linear_value: sizes do not match");
        return NULL;
    }
    const double *gap = v[0].buf, *pts = v[1].buf, *fronts = v[2].buf, *cap = v[3].buf;
    const double *angles = v[4].buf, *comp = v[5].buf, *P = v[6].buf, *T = v[8].buf;
    const double *w = v[9].buf, *cross = v[10].buf;
    i64 nmax = K > na ? K : na;
    nmax = nmax > nc ? nmax : nc;
    nmax = nmax > nf ? nmax : nf;
    nmax = nmax > ncr ? nmax : ncr;
    double *t = PyMem_Malloc((size_t)(nmax + 1) * sizeof(double));
    if (t == NULL) {
        for (int i = 0; i < 11; ++i)
            PyBuffer_Release(&v[i]);
        return PyErr_NoMemory();
    }
    const double delta = par[5], two_delta = 2 * delta, half = 0.5 * delta;
    double f;
    Py_BEGIN_ALLOW_THREADS
    for (i64 k = 0; k < K; ++k)
        t[k] = hinge(0.0 + -1.0 * gap[k], delta, two_delta, half);
    f = par[0] * pairwise_sum(t, K);
    if (fl[0]) {
        for (i64 k = 0; k < K; ++k) {
            i64 at;
            double d, raw, need = clearance_need(pts, fronts, F, k, cap[k], par[3], par[4], &d,
                                                 &raw, &at);
            t[k] = hinge(need - gap[k], delta, two_delta, half);
        }
        f += par[1] * (pairwise_sum(t, K) / par[2]);
    }
    for (i64 k = 0; k < na; ++k)
        t[k] = sqrt(angles[k] * angles[k] + par[6]) - par[7];
    f += pairwise_sum(t, na);
    if (fl[1]) {
        for (i64 k = 0; k < nc; ++k)
            t[k] = np_max(-comp[k], 0.0);
        f += par[8] * pairwise_sum(t, nc);
    }
    if (fl[2])
        f += par[9];
    for (i64 i = 0; i < nf; ++i) {
        const double *p = P + 3 * free[i], *q = T + 3 * i;
        double r0 = p[0] - q[0], r1 = p[1] - q[1], r2 = p[2] - q[2];
        t[i] = w[i] * sqrt((r0 * r0 + r1 * r1) + r2 * r2);
    }
    f += pairwise_sum(t, nf);
    if (fl[3]) {
        i64 kept = 0;
        for (i64 k = 0; k < ncr; ++k)
            if (isfinite(cross[k]))
                t[kept++] = hinge(par[11] + -1.0 * cross[k], delta, two_delta, half);
        f += par[10] * pairwise_sum(t, kept);
    }
    Py_END_ALLOW_THREADS
    PyMem_Free(t);
    for (int i = 0; i < 11; ++i)
        PyBuffer_Release(&v[i]);
    return PyFloat_FromDouble(f);
}

/* linear_grad(arrays, index, par, flags): ``_LinearDrapeObjective.grad``'s derivatives
 * by the model's outputs and by the positions, before the pull-back: gy (ny,) written
 * (zeros, then the penetration and clearance slopes at the gaps, the clearance slopes at
 * the points, the angle, compression and diagonal-sag slopes), the targets' term added
 * to gP (N, 3) (which holds the alignment term already), numpy's arithmetic. arrays:
 * (gap, pts, fronts, cap, angles, compressed y, cross, P, T_free, w, gy, gP); index:
 * (gap rows, point rows (3 K), compressed rows, free grippers) int64; par: (w_penetration,
 * smooth_length, c_dist_mold, L_tol, w_clearance, m, smooth_angle^2, -w_compression,
 * -w_diag_sag, c_diag_sag, angle start, cross start); flags: (clearance, compression,
 * diagonals). */
static PyObject *py_linear_grad(PyObject *self, PyObject *args)
{
    PyObject *arr, *idx, *flg;
    double par[12];
    if (!PyArg_ParseTuple(args, "O!O!(dddddddddddd)O!", &PyTuple_Type, &arr, &PyTuple_Type,
                          &idx, &par[0], &par[1], &par[2], &par[3], &par[4], &par[5], &par[6],
                          &par[7], &par[8], &par[9], &par[10], &par[11], &PyTuple_Type, &flg))
        return NULL;
    if (PyTuple_GET_SIZE(arr) != 12 || PyTuple_GET_SIZE(idx) != 4
            || PyTuple_GET_SIZE(flg) != 3) {
        PyErr_SetString(PyExc_ValueError, "linear_grad: 12 arrays, 4 index arrays, 3 flags");
        return NULL;
    }
    int fl[3];
    for (int j = 0; j < 3; ++j) {
        fl[j] = PyObject_IsTrue(PyTuple_GET_ITEM(flg, j));
        if (fl[j] < 0)
            return NULL;
    }
    Py_buffer v[16];
    int got = 0;
    for (; got < 16; ++got) {
        PyObject *o = got < 12 ? PyTuple_GET_ITEM(arr, got) : PyTuple_GET_ITEM(idx, got - 12);
        if (!get(o, &v[got], got == 10 || got == 11, 8, "linear_grad"))
            break;
    }
    i64 K = 0, F = 0, na = 0, nc = 0, ncr = 0, N = 0, nf = 0, ny = 0;
    int ok = got == 16;
    if (ok) {
        K = v[0].len / 8, F = v[2].len / 24, na = v[4].len / 8, nc = v[5].len / 8;
        ncr = v[6].len / 8, N = v[7].len / 24, nf = v[15].len / 8, ny = v[10].len / 8;
        i64 a0 = (i64)par[10], c0 = (i64)par[11];
        ok = v[2].len % 24 == 0 && v[7].len % 24 == 0 && v[8].len == 24 * nf
             && v[9].len == 8 * nf && v[11].len == 24 * N && v[12].len == 8 * K
             && v[14].len == 8 * nc && a0 >= 0 && a0 + na <= ny && c0 >= 0 && c0 + ncr <= ny
             && (!fl[0] || (v[1].len == 24 * K && v[3].len == 8 * K && v[13].len == 24 * K));
        const i64 *rows[4] = {v[12].buf, v[13].buf, v[14].buf, v[15].buf};
        i64 lens[4] = {K, fl[0] ? 3 * K : 0, nc, nf}, lims[4] = {ny, ny, ny, N};
        for (int j = 0; ok && j < 4; ++j)
            for (i64 i = 0; i < lens[j]; ++i)
                if (rows[j][i] < 0 || rows[j][i] >= lims[j]) {
                    ok = 0;
                    break;
                }
    }
    if (!ok) {
        for (int i = 0; i < got; ++i)
            PyBuffer_Release(&v[i]);
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "linear_grad: sizes do not match");
        return NULL;
    }
    const double *gap = v[0].buf, *pts = v[1].buf, *fronts = v[2].buf, *cap = v[3].buf;
    const double *angles = v[4].buf, *comp = v[5].buf, *cross = v[6].buf, *P = v[7].buf;
    const double *T = v[8].buf, *w = v[9].buf;
    double *gy = v[10].buf, *gP = v[11].buf;
    const i64 *gi = v[12].buf, *pi = v[13].buf, *ci = v[14].buf, *free = v[15].buf;
    const double delta = par[1];
    const i64 a0 = (i64)par[10], c0 = (i64)par[11];
    Py_BEGIN_ALLOW_THREADS
    for (i64 j = 0; j < ny; ++j)
        gy[j] = 0.0;
    for (i64 k = 0; k < K; ++k)
        gy[gi[k]] -= par[0] * hinge_slope(0.0 + -1.0 * gap[k], delta);
    if (fl[0])
        for (i64 k = 0; k < K; ++k) {
            double dp[3];
            gy[gi[k]] -= clearance_slope(pts, gap, fronts, cap, F, k, par[2], par[3], delta,
                                         par[4], par[5], dp);
            for (int c = 0; c < 3; ++c)
                gy[pi[3 * k + c]] += dp[c];
        }
    for (i64 k = 0; k < na; ++k)
        gy[a0 + k] = angles[k] / sqrt(angles[k] * angles[k] + par[6]);
    if (fl[1])
        for (i64 k = 0; k < nc; ++k)
            gy[ci[k]] = comp[k] < 0.0 ? par[7] : 0.0;
    for (i64 i = 0; i < nf; ++i) {
        const double *p = P + 3 * free[i], *q = T + 3 * i;
        double r[3] = {p[0] - q[0], p[1] - q[1], p[2] - q[2]};
        double nr = sqrt((r[0] * r[0] + r[1] * r[1]) + r[2] * r[2]);
        double coef = w[i] / (nr > 0.0 ? nr : INFINITY);
        for (int c = 0; c < 3; ++c)
            gP[3 * free[i] + c] += coef * r[c];
    }
    if (fl[2])
        for (i64 k = 0; k < ncr; ++k)
            gy[c0 + k] = isfinite(cross[k])
                             ? par[8] * hinge_slope(par[9] + -1.0 * cross[k], delta) : 0.0;
    Py_END_ALLOW_THREADS
    for (int i = 0; i < 16; ++i)
        PyBuffer_Release(&v[i]);
    Py_RETURN_NONE;
}

/* constraint_rows(val, der, scale, lower, factor, own, two, other, axes, val_out,
 * jac_out): ``ConstraintSet.scaled`` from ``constraint_values``' val (m,) and der (m, 3):
 * val_out = val / scale (- lower where lower has m items), and the Jacobian (m, n) as
 * ``evaluate`` scatters it (each row's derivatives by the axes ``axes`` at its own
 * gripper's columns ``own`` (m, na), minus them at the columns ``other`` (k, na) of the
 * rows ``two`` (k,): 0.0 - d, as numpy's -= on zeros), times factor (m,) per row. */
static PyObject *py_constraint_rows(PyObject *self, PyObject *args)
{
    PyObject *obj[11];
    Py_buffer v[11];
    static const char *names[11] = {"val", "der", "scale", "lower", "factor", "own", "two",
                                    "other", "axes", "val_out", "jac_out"};
    if (!PyArg_ParseTuple(args, "OOOOOOOOOOO", &obj[0], &obj[1], &obj[2], &obj[3], &obj[4],
                          &obj[5], &obj[6], &obj[7], &obj[8], &obj[9], &obj[10]))
        return NULL;
    int got = 0;
    for (; got < 11; ++got)
        if (!get(obj[got], &v[got], got >= 9, 8, names[got]))
            break;
    if (got < 11) {
        for (int i = 0; i < got; ++i)
            PyBuffer_Release(&v[i]);
        return NULL;
    }
    const i64 m = v[0].len / 8, na = v[8].len / 8, k = v[6].len / 8;
    const i64 n = m > 0 ? v[10].len / 8 / m : 0;
    const i64 *own = v[5].buf, *two = v[6].buf, *other = v[7].buf, *axes = v[8].buf;
    int ok = v[1].len == 3 * m * 8 && v[2].len == m * 8 && (v[3].len == 0 || v[3].len == m * 8)
             && v[4].len == m * 8 && v[5].len == m * na * 8 && v[7].len == k * na * 8
             && v[9].len == m * 8 && v[10].len == m * n * 8 && na >= 1 && na <= 3;
    for (i64 a = 0; ok && a < na; ++a)
        ok = axes[a] >= 0 && axes[a] < 3;
    for (i64 e = 0; ok && e < m * na; ++e)
        ok = own[e] >= 0 && own[e] < n;
    for (i64 t = 0; ok && t < k; ++t)
        ok = two[t] >= 0 && two[t] < m;
    for (i64 e = 0; ok && e < k * na; ++e)
        ok = other[e] >= 0 && other[e] < n;
    if (!ok) {
        for (int i = 0; i < 11; ++i)
            PyBuffer_Release(&v[i]);
        PyErr_SetString(PyExc_ValueError, "constraint_rows: sizes or indices do not match");
        return NULL;
    }
    const double *val = v[0].buf, *der = v[1].buf, *scale = v[2].buf, *lower = v[3].buf,
                 *factor = v[4].buf;
    double *vo = v[9].buf, *jo = v[10].buf;
    const int has_lower = v[3].len > 0;
    for (i64 r = 0; r < m; ++r) {
        double q = val[r] / scale[r];
        vo[r] = has_lower ? q - lower[r] : q;
    }
    for (i64 e = 0; e < m * n; ++e)
        jo[e] = 0.0;
    for (i64 r = 0; r < m; ++r)
        for (i64 a = 0; a < na; ++a)
            jo[r * n + own[r * na + a]] = der[3 * r + axes[a]];
    for (i64 t = 0; t < k; ++t) {
        i64 r = two[t];
        for (i64 a = 0; a < na; ++a) {
            double *e = jo + r * n + other[t * na + a];
            *e = *e - der[3 * r + axes[a]];
        }
    }
    for (i64 r = 0; r < m; ++r)
        for (i64 c = 0; c < n; ++c)
            jo[r * n + c] = jo[r * n + c] * factor[r];
    for (int i = 0; i < 11; ++i)
        PyBuffer_Release(&v[i]);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"linear_grad", py_linear_grad, METH_VARARGS,
     "linear_grad(arrays, index, par, flags)\n\n_LinearDrapeObjective.grad's derivatives "
     "by the model's outputs (gy, written) and the targets' term added to gP, before the "
     "pull-back."},
    {"linear_value", py_linear_value, METH_VARARGS,
     "linear_value(arrays, par, flags) -> f\n\n_LinearDrapeObjective.value after its point: "
     "arrays (gap, pts, fronts, cap, angles, compressed y, P, free, T_free, w, cross), par "
     "(w_penetration, w_clearance, m, c_dist_mold, L_tol, smooth_length, smooth_angle^2, "
     "smooth_angle, w_compression, alignment term, w_diag_sag, c_diag_sag), flags "
     "(clearance, compression, alignment, diagonals)."},
    {"clearance_terms", py_clearance_terms, METH_VARARGS,
     "clearance_terms(points, gap, fronts, cap, out, c_dist, L_tol, delta): per sample the "
     "smoothed shortfall of the clearance rule (a), into out."},
    {"clearance_slopes", py_clearance_slopes, METH_VARARGS,
     "clearance_slopes(points, gap, fronts, cap, h, dpoints, c_dist, L_tol, delta, w, m): "
     "per sample w / m times the shortfall's slope by its gap (h) and h times the rule's "
     "slope times the unit vector from its nearest front (dpoints)."},
    {"hinges", py_hinges, METH_VARARGS,
     "hinges(x, out, shift, sign, delta, slope): the smoothed hinge of shift + sign * x "
     "(or its slope), element by element, into out."},
    {"constraint_rows", py_constraint_rows, METH_VARARGS,
     "constraint_rows(val, der, scale, lower, factor, own, two, other, axes, val_out, "
     "jac_out): the constraint values divided by their scale (minus lower) and the "
     "Jacobian scattered from the rows' derivatives, times factor per row."},
    {"constraint_values", py_constraint_values, METH_VARARGS,
     "constraint_values(fplan, iplan, x, val, der): the constraint values (m,) and each "
     "row's derivatives (m, 3) at design vector x, into val and der."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_cdrape",
                                    "The drape constraints' compiled kernel.", -1, methods};

PyMODINIT_FUNC PyInit__cdrape(void) { return PyModule_Create(&module); }
