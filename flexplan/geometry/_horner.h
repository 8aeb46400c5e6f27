/* Horner's scheme of a polynomial mold (``polynomial._Horner``) for the compiled kernels
 * (``_cpoly.c``, ``../drape/_cdrape.c``): the operations of ``_Horner.scalar`` (and of
 * ``_Horner.evaluate``, which takes the same ones on arrays) in the same order, so the
 * same values to the last bit. A scheme is its number of rows (powers of y, highest
 * first), each row's number of coefficients (its polynomial in x, highest power first;
 * 0: no term in that power of y) and the coefficients of all rows in order
 * (``_Horner.rows`` flattened). Include after <Python.h>; the including file sets
 * FP_CONTRACT off (no fused multiply-adds: numpy rounds every product). */
#ifndef FLEXPLAN_HORNER_H
#define FLEXPLAN_HORNER_H

/* _Horner._scalar_in_x: sum coef[k] x^(len-1-k) */
static inline double horner_in_x(const double *coef, long long len, double x)
{
    if (len == 1)
        return coef[0];
    double out = x * coef[0];
    for (long long k = 1; k < len - 1; ++k) {
        if (coef[k] != 0.0)
            out += coef[k];
        out *= x;
    }
    if (coef[len - 1] != 0.0)
        out += coef[len - 1];
    return out;
}

/* _Horner.scalar: ``n_rows`` rows of ``lengths[r]`` coefficients each */
static inline double horner(long long n_rows, const long long *lengths, const double *coef,
                            double x, double y)
{
    if (n_rows == 0)
        return 0.0;
    double out = horner_in_x(coef, lengths[0], x);
    coef += lengths[0];
    for (long long r = 1; r < n_rows; ++r) {
        long long len = lengths[r];
        out *= y;
        if (len == 0)
            continue;
        if (len == 1) {
            if (coef[0] != 0.0)
                out += coef[0];
        } else {
            out += horner_in_x(coef, len, x);
        }
        coef += len;
    }
    return out;
}

#endif
