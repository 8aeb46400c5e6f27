/* The cable model's compiled kernel: per cable of Eq. (1), its arc length, end moments
 * and their derivatives, without a CableShape.
 *
 * The same closed form as the general path of ``beam.py`` (its module docstring): per
 * cable the regime by lambda a^2 (series, compression, tension), the end values of the
 * regime's basis, the 2x2 end system by Cramer's rule (NaN on a critical load), and the
 * composite 10-point Gauss-Legendre length quadrature of ``CableShape.length`` on the
 * cable's own grid (uniform panels from the curvature bound, end panels halved down to a
 * tension boundary layer). Outside tension the derivatives are complex steps, as numpy's
 * general path takes them: every quantity is a complex number, H + i h with h = 1e-20
 * (|H| + EI/L^2), or a slope + i 1e-20. In tension (lambda a^2 > 1) real arithmetic with
 * the derivatives in closed form, numpy's all-tension formulas cable by cable
 * (``tension_values``; session 27: the 14-cable joint Newton batch 27 us against 236 us
 * in numpy, the 252-cable one 412 against 447 us).
 *
 * ``length_and_derivative``: length and d length / dH (the Newton of ``solve_length``).
 * ``joint_values``: length, end moments and the nine ``ShapeSensitivities`` rows (a step
 * of the ply model's joint Newton, and ``CableShape.sensitivity_rows``).
 * ``newton_loop``: the length solve's safeguarded Newton. ``joint_residual`` and
 * ``joint_jacobian``: a step of the ply model's joint Newton from the end slopes to the
 * stacked residual and Jacobian (``ply_model._JointKernel``, session 28: numpy's
 * assembly of it, the same values); ``joint_update`` the step after the solve;
 * ``joint_solve`` the whole joint Newton without held grippers, each copy's system by
 * numpy's own dgesv (``set_dgesv``; session 30: the same steps bit for bit).
 * ``beam.USE_COMPILED`` says whether Python calls them: wherever the kernel is built and
 * switched on.
 *
 * Only the grid differs from numpy's: numpy lets cables of a batch share the batch's
 * grid (the largest need, ``_SHARED_PANELS``), here each cable has its own. Both are
 * within the rule's accuracy (relative ~1e-13, ``tests/cable/test_cbeam.py``).
 *
 * Units as in beam.py: span, rise [m], q [N/m], EI [N m^2], H [N], slopes [-].
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <complex.h>
#include <math.h>
#include <stdint.h>

#define SERIES 0
#define COMPRESSION 1
#define TENSION 2
#define SERIES_KA2 1.0          /* beam._SERIES_KA ** 2 */
#define SERIES_TERMS 9          /* beam._SERIES_TERMS */
#define GAUSS_POINTS 10         /* beam._GAUSS_POINTS */
#define PANEL_CURVATURE 1.5     /* beam._PANEL_CURVATURE */
#define MIN_PANELS 2            /* beam._MIN_PANELS */
#define LAYER_WIDTH 0.5         /* beam._LAYER_WIDTH */
#define MAX_PANELS 1024.0       /* beam._MAX_PANELS */
#define COMPLEX_STEP 1e-20      /* beam._COMPLEX_STEP */
#define CRITICAL_LOAD_RTOL 1e-12 /* constants.CRITICAL_LOAD_RTOL */
#define LENGTH_RTOL 1e-9        /* constants.LENGTH_RTOL */
#define LENGTH_SOLVE_RTOL 1e-12 /* constants.LENGTH_SOLVE_RTOL */
#define BRANCH_MARGIN 1e-3      /* constants.BRANCH_MARGIN */
#define TAUT_GUESS 1e28         /* beam._TAUT_GUESS (0.01 TAUT_H) */
#define WARM_NEWTON 12          /* beam._WARM_NEWTON */

typedef double complex cplx;

static double S3[SERIES_TERMS], S4[SERIES_TERMS]; /* 1 / (2i+3)!, 1 / (2i+4)! */
static double GX[GAUSS_POINTS], GW[GAUSS_POINTS]; /* Gauss-Legendre on [0, 1] */

/* P_n(x) by the three-term recurrence, and P_n'(x) */
static double legendre(int n, double x)
{
    double p0 = 1.0, p1 = x;
    for (int k = 2; k <= n; ++k) {
        double p2 = ((2 * k - 1) * x * p1 - (k - 1) * p0) / k;
        p0 = p1;
        p1 = p2;
    }
    return p1;
}

static double legendre_slope(int n, double x)
{
    return n * (x * legendre(n, x) - legendre(n - 1, x)) / (x * x - 1.0);
}

static void init_tables(void)
{
    for (int i = 0; i < SERIES_TERMS; ++i) {
        double f3 = 1.0, f4;
        for (int j = 2; j <= 2 * i + 3; ++j)
            f3 *= j; /* exact: every i! up to 21! is a double */
        f4 = f3 * (2 * i + 4);
        S3[i] = 1.0 / f3;
        S4[i] = 1.0 / f4;
    }
    /* Legendre roots by Newton from the Chebyshev guesses (Golub-Welsch would do too) */
    const int n = GAUSS_POINTS;
    for (int i = 0; i < (n + 1) / 2; ++i) {
        double x = cos(M_PI * (i + 0.75) / (n + 0.5)), dp = legendre_slope(n, x);
        for (int it = 0; it < 100; ++it) {
            double dx = legendre(n, x) / dp;
            x -= dx;
            dp = legendre_slope(n, x);
            if (fabs(dx) < 1e-16)
                break;
        }
        double w = 2.0 / ((1.0 - x * x) * dp * dp);
        GX[i] = 0.5 * (1.0 - x); /* ascending on [0, 1] */
        GX[n - 1 - i] = 0.5 * (1.0 + x);
        GW[i] = GW[n - 1 - i] = 0.5 * w;
    }
}

/* phi0..phi4 at u for lambda (beam._phis) */
static void phis(cplx lam, double u, cplx ph[5])
{
    double u2 = u * u;
    cplx w = lam * u2, s3 = S3[SERIES_TERMS - 1], s4 = S4[SERIES_TERMS - 1];
    for (int i = SERIES_TERMS - 2; i >= 0; --i) {
        s3 = s3 * w + S3[i];
        s4 = s4 * w + S4[i];
    }
    ph[3] = u2 * u * s3;
    ph[4] = u2 * u2 * s4;
    ph[2] = 0.5 * u2 + lam * ph[4];
    ph[1] = u + lam * ph[3];
    ph[0] = 1.0 + lam * ph[2];
}

typedef struct {
    int regime;
    double span, a, p; /* p = q / EI */
    cplx lam, k, B, c1, c2, P;
} shape_t;

/* beam._solve for one cable; returns 0 on a critical load (NaN shape) */
static int solve_shape(double span, double rise, double q, double EI, cplx H, cplx s0,
                       cplx s1, int f0, int f1, shape_t *sh)
{
    double a = 0.5 * span;
    cplx lam = H / EI;
    double x = creal(lam) * a * a;
    int reg = x > SERIES_KA2 ? TENSION : (x < -SERIES_KA2 ? COMPRESSION : SERIES);
    cplx k = csqrt(creal(lam) < 0.0 ? -lam : lam);
    /* the end values the end system reads (beam._ENDS; E(a) and r(a) are not needed) */
    cplx E1, E2, O, Oh1, O2, r1, r2;
    if (reg == SERIES) {
        double p = q / EI, ia2 = 1.0 / (a * a), ia3 = ia2 / a;
        cplx ph[5];
        phis(lam, a, ph);
        E1 = ph[1] * ia2, E2 = ph[0] * ia2;
        O = ph[3] * ia3, Oh1 = (ph[2] - ph[3] / a) * ia3, O2 = ph[1] * ia3;
        r1 = -p * ph[3], r2 = -p * ph[2];
    } else {
        cplx pp = q / (2.0 * H), k2 = k * k;
        if (reg == COMPRESSION) {
            cplx c = ccos(k * a), sn = csin(k * a);
            E1 = -k * sn, E2 = -k2 * c;
            O = sn, Oh1 = k * c - sn / a, O2 = -k2 * sn;
        } else {
            cplx e = cexp(-2.0 * k * a), ep = 0.5 * (1.0 + e), em = 0.5 * (1.0 - e);
            E1 = k * em, E2 = k2 * ep;
            O = em, Oh1 = k * ep - em / a, O2 = k2 * em;
        }
        r1 = 2.0 * pp * a, r2 = 2.0 * pp;
    }
    double chord_slope = rise / span;
    cplx m00 = f0 ? E2 : -E1, m01 = f0 ? -O2 : Oh1;
    cplx b0 = f0 ? -r2 : s0 + r1 - chord_slope;
    cplx m10 = f1 ? E2 : E1, m11 = f1 ? O2 : Oh1;
    cplx b1 = f1 ? -r2 : s1 - r1 - chord_slope;
    cplx det = m00 * m11 - m01 * m10;
    if (reg == COMPRESSION) { /* the only regime with critical loads (beam._end_system) */
        double scale = fmax(cabs(m00), cabs(m01)) * fmax(cabs(m10), cabs(m11));
        if (!(fabs(creal(det)) > CRITICAL_LOAD_RTOL * scale))
            return 0;
    }
    cplx inv = 1.0 / det;
    cplx C = (b0 * m11 - m01 * b1) * inv, D = (m00 * b1 - m10 * b0) * inv;
    sh->regime = reg;
    sh->span = span;
    sh->a = a;
    sh->p = q / EI;
    sh->lam = lam;
    sh->k = k;
    sh->B = (0.5 * rise - O * D) / a;
    if (reg == SERIES) {
        sh->c1 = C / (a * a), sh->c2 = D / (a * a * a), sh->P = 0.0;
    } else {
        if (reg == COMPRESSION)
            sh->c1 = C, sh->c2 = D;
        else
            sh->c1 = 0.5 * (C - D), sh->c2 = 0.5 * (C + D);
        sh->P = 0.5 * r2;
    }
    return 1;
}

/* uniform panels (the curvature bound, capped) and the end halvings (beam._panel_needs,
 * _length_on_grid, _end_halvings) */
static void panels(const shape_t *sh, int *m_out, int *j_out)
{
    double need, layer = 0.0;
    if (sh->regime == SERIES) {
        double a = sh->a;
        double curv = 1.55 * cabs(sh->c1) + 1.18 * a * cabs(sh->c2) + 0.55 * fabs(sh->p) * a * a;
        need = 2.0 * a * curv;
    } else if (sh->regime == COMPRESSION) {
        double kr = creal(sh->k);
        need = (kr * kr * (cabs(sh->c1) + cabs(sh->c2)) + 2.0 * cabs(sh->P)) * sh->span;
    } else {
        double kr = creal(sh->k);
        double jump = kr * fmax(cabs(sh->c1), cabs(sh->c2));
        double c_l = log(1.0 / fmax(jump, 1e-300));
        c_l = LAYER_WIDTH + (c_l < 0.0 ? 0.0 : (c_l > 30.0 ? 30.0 : c_l));
        need = 2.0 * cabs(sh->P) * sh->span;
        layer = jump > 0.0 ? kr * sh->span / c_l : 0.0;
    }
    double m = need * (1.0 / PANEL_CURVATURE);
    m = m >= 0.0 ? fmin(m, MAX_PANELS) : 0.0; /* NaN -> 0 */
    int mi = (int)ceil(m);
    if (mi < MIN_PANELS)
        mi = MIN_PANELS;
    double worst = layer / mi;
    *m_out = mi;
    *j_out = (worst > 1.0 && worst < 1e18) ? (int)ceil(log2(worst)) : 0;
}

/* z'(L tau) of the closed form */
static cplx slope_at(const shape_t *sh, double tau)
{
    double L = sh->span;
    if (sh->regime == SERIES) {
        cplx ph[5];
        phis(sh->lam, L * tau - sh->a, ph);
        return sh->B + sh->c1 * ph[1] + sh->c2 * ph[2] - sh->p * ph[3];
    }
    cplx al = sh->B - sh->P * L, be = 2.0 * sh->P * L, kl = sh->k * L;
    cplx ga = sh->k * sh->c2, de = sh->k * sh->c1;
    if (sh->regime == COMPRESSION) {
        cplx th = kl * (tau - 0.5);
        return al + be * tau + ga * ccos(th) - de * csin(th);
    }
    return al + be * tau + ga * cexp(kl * (tau - 1.0)) - de * cexp(-kl * tau);
}

/* z'' at x = 0 and x = L (beam._eval12_*, order 2) */
static void curvature_at_ends(const shape_t *sh, cplx *z0, cplx *zL)
{
    double a = sh->a;
    if (sh->regime == SERIES) {
        cplx ph[5];
        phis(sh->lam, -a, ph);
        *z0 = sh->c1 * ph[0] + sh->c2 * ph[1] - sh->p * ph[2];
        phis(sh->lam, a, ph);
        *zL = sh->c1 * ph[0] + sh->c2 * ph[1] - sh->p * ph[2];
        return;
    }
    cplx k2 = sh->k * sh->k;
    if (sh->regime == COMPRESSION) {
        cplx c = ccos(sh->k * a), sn = csin(sh->k * a); /* cos(-ka) = c, sin(-ka) = -sn */
        *z0 = 2.0 * sh->P + k2 * (-sh->c1 * c + sh->c2 * sn);
        *zL = 2.0 * sh->P + k2 * (-sh->c1 * c - sh->c2 * sn);
        return;
    }
    cplx e = cexp(-sh->k * sh->span);
    *z0 = 2.0 * sh->P + k2 * (sh->c2 * e + sh->c1);
    *zL = 2.0 * sh->P + k2 * (sh->c2 + sh->c1 * e);
}

/* break b (1 .. nb - 1) of the composite grid of m uniform panels of width h with j
 * halvings of each end panel: h/2^j, ..., h/2, h, 2h, ..., (m-1)h, 1 - h/2, ..., 1 */
static double grid_break(int b, int m, int j, int nb, double h)
{
    if (b <= j)
        return h * ldexp(1.0, b - j - 1);
    if (b < j + m)
        return h * (b - j);
    if (b < nb - 1)
        return 1.0 - h * ldexp(1.0, -(b - j - m + 1));
    return 1.0;
}

/* the arc lengths of ``ns`` shapes on the grid of the first (the shapes of one cable
 * under complex steps: their real parts, which set the grid, are the same) */
static void lengths_of(const shape_t *sh, int ns, cplx *out)
{
    int m, j;
    panels(sh, &m, &j);
    double h = 1.0 / m;
    cplx sum[3] = {0.0, 0.0, 0.0};
    /* breaks: 0, h/2^j, ..., h/2, h, 2h, ..., (m-1)h, 1 - h/2, ..., 1 - h/2^j, 1 */
    int nb = m + 2 * j + 1;
    double lo = 0.0;
    for (int b = 1; b < nb; ++b) {
        double hi = grid_break(b, m, j, nb, h), width = hi - lo;
        for (int g = 0; g < GAUSS_POINTS; ++g) {
            double tau = lo + width * GX[g], w = width * GW[g];
            for (int d = 0; d < ns; ++d) {
                cplx zp = slope_at(&sh[d], tau);
                sum[d] += w * csqrt(1.0 + zp * zp);
            }
        }
        lo = hi;
    }
    for (int d = 0; d < ns; ++d)
        out[d] = sh->span * sum[d];
}

static cplx length_of(const shape_t *sh)
{
    cplx out;
    lengths_of(sh, 1, &out);
    return out;
}

/* The tension regime in real arithmetic, with the derivatives in closed form (beam.py's
 * all-tension path: _fit_tension, _tension_moments, _tension_dcd_dlnh, _tension_length_dH,
 * _tension_sensitivities, _tension_end_values), cable by cable on the cable's own grid
 * (``panels``): the same formulas, a few times cheaper than the general closed form under
 * three complex steps. A cable with a zero-moment end takes the 2x2 end system; one with
 * two prescribed slopes its decoupled form (numpy decides per batch; the two agree to
 * round-off). Writes the length [m], H d length / dH [m], and when ``S`` is given the end
 * moments [N m] and the nine sensitivities (``ShapeSensitivities`` order). */
static void tension_values(double span, double rise, double q, double EI, double H,
                           double s0, double s1, int f0, int f1, double *L, double *HdL,
                           double M[2], double *S, Py_ssize_t stride)
{
    const double inv_a = 2.0 / span, lam = H / EI, k = sqrt(lam), kl = k * span;
    const double e = exp(-kl), he = 0.5 * e, em = 0.5 - he, ep = 0.5 + he;
    const double P = 0.5 * q / H, PL = P * span, kem = k * em, h = k * ep - em * inv_a;
    const double kem2 = kem + kem, h2 = h + h, chord_slope = rise / span;
    const double s_rel0 = s0 - chord_slope, s_rel1 = s1 - chord_slope;
    const int system = f0 || f1;
    double m00 = 0.0, m01 = 0.0, m10 = 0.0, m11 = 0.0, inv = 0.0, r_free = 0.0, C, D;
    if (system) {
        double r0 = s_rel0 + PL, r1 = s_rel1 - PL;
        m00 = -kem, m01 = h, m10 = kem, m11 = h;
        r_free = -q / (H * lam);
        if (f0)
            m00 = ep, m01 = -em, r0 = r_free;
        if (f1)
            m10 = ep, m11 = em, r1 = r_free;
        inv = 1.0 / (m00 * m11 - m01 * m10);
        C = (r0 * m11 - m01 * r1) * inv;
        D = (m00 * r1 - m10 * r0) * inv;
    } else {
        C = ((s1 - s0) - PL - PL) / kem2;
        D = (s_rel0 + s_rel1) / h2;
    }
    const double B = (0.5 * rise - D * em) * inv_a, hk = 0.5 * k;
    /* z'(L tau) = alpha + beta tau + gamma exp(k L (tau - 1)) + mdelta exp(-k L tau) */
    const double alpha = B - PL, beta = PL + PL, gamma = hk * (C + D), mdelta = hk * (D - C);
    shape_t sh; /* for the grid only */
    sh.regime = TENSION;
    sh.span = span;
    sh.a = 0.5 * span;
    sh.p = q / EI;
    sh.lam = lam;
    sh.k = k;
    sh.B = B;
    sh.c1 = 0.5 * (C - D);
    sh.c2 = 0.5 * (C + D);
    sh.P = P;
    int m, j;
    panels(&sh, &m, &j);
    double hw = 1.0 / m, lo = 0.0, len = 0.0, g[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    int nb = m + 2 * j + 1;
    for (int b = 1; b < nb; ++b) {
        double hi = grid_break(b, m, j, nb, hw), width = hi - lo;
        for (int gp = 0; gp < GAUSS_POINTS; ++gp) {
            double tau = lo + width * GX[gp], w = width * GW[gp];
            double eg = exp(kl * (tau - 1.0)), ef = exp(-kl * tau);
            double zp = alpha + beta * tau + gamma * eg + mdelta * ef;
            double sq = sqrt(1.0 + zp * zp), wr = w * (zp / sq);
            len += w * sq;
            g[0] += wr;
            g[1] += wr * tau;
            g[2] += wr * eg;
            g[3] += wr * (tau - 1.0) * eg;
            g[4] += wr * ef;
            g[5] += wr * tau * ef;
        }
        lo = hi;
    }
    *L = span * len;
    /* H dC/dH and H dD/dH */
    const double ke4 = 0.25 * kl * e;
    const double x1 = PL - k * (0.5 * em + ke4) * C;
    const double x2 = (0.5 * k * ep - ke4 * (k + inv_a)) * D;
    double dC, dD;
    if (!system) {
        dC = (x1 + x1) / kem2;
        dD = -(x2 + x2) / h2;
    } else {
        double r0 = -x1 - x2, r1 = x1 - x2;
        double y = ke4 * C - 2.0 * r_free, z = ke4 * D;
        if (f0)
            r0 = y + z;
        if (f1)
            r1 = y - z;
        dC = (r0 * m11 - m01 * r1) * inv;
        dD = (m00 * r1 - m10 * r0) * inv;
    }
    const double gC = span * (hk * (g[2] - g[4]));
    const double gD = span * (hk * (g[2] + g[4]) - em * inv_a * g[0]);
    const double rest = g[0] * (PL - D * ke4 * inv_a) - beta * g[1] +
                        0.5 * (gamma * g[2] + mdelta * g[4] + kl * (gamma * g[3] - mdelta * g[5]));
    *HdL = dC * gC + dD * gD + span * rest;
    if (S == NULL)
        return;
    /* end curvatures z'' at 0 and L, the moments and the sensitivities */
    const double odd_c = lam * (D * em), even_c = P + P + lam * (C * ep);
    const double curv0 = even_c - odd_c, curv1 = even_c + odd_c;
    M[0] = EI * curv0;
    M[1] = EI * curv1;
    const double ei_h = EI / H, p4 = 2.0 * (P + P);
    const double odd = dD * em + D * ke4, even = dC * ep - C * ke4;
    S[0] = *HdL / H;
    S[3 * stride] = (curv0 - p4 + lam * (even - odd)) * ei_h;
    S[6 * stride] = (curv1 - p4 + lam * (even + odd)) * ei_h;
    const double eik2 = EI * lam;
    if (!system) {
        double c = 1.0 / kem2, d = 1.0 / h2, lc = c * gC, ld = d * gD;
        S[1 * stride] = ld - lc;
        S[2 * stride] = ld + lc;
        double x = eik2 * ep * c, yv = eik2 * em * d;
        S[4 * stride] = -(x + yv);
        S[5 * stride] = x - yv;
        S[7 * stride] = yv - x;
        S[8 * stride] = x + yv;
        return;
    }
    const double q0 = f0 ? 0.0 : inv, q1 = f1 ? 0.0 : inv;
    const double dc0 = m11 * q0, dd0 = -m10 * q0, dc1 = -m01 * q1, dd1 = m00 * q1;
    S[1 * stride] = dc0 * gC + dd0 * gD;
    S[2 * stride] = dc1 * gC + dd1 * gD;
    const double e_ep = eik2 * ep, e_em = eik2 * em;
    double x = dc0 * e_ep, yv = dd0 * e_em;
    S[4 * stride] = x - yv;
    S[7 * stride] = x + yv;
    x = dc1 * e_ep, yv = dd1 * e_em;
    S[5 * stride] = x - yv;
    S[8 * stride] = x + yv;
}

static int in_tension(double span, double EI, double H)
{
    double a = 0.5 * span;
    return H / EI * (a * a) > SERIES_KA2;
}

static void length_and_derivative(double span, double rise, double q, double EI, double H,
                                  double s0, double s1, int f0, int f1, double *L, double *dL)
{
    if (in_tension(span, EI, H)) {
        double HdL;
        tension_values(span, rise, q, EI, H, s0, s1, f0, f1, L, &HdL, NULL, NULL, 0);
        *dL = HdL / H;
        return;
    }
    shape_t sh;
    double h = COMPLEX_STEP * (fabs(H) + EI / (span * span));
    if (!solve_shape(span, rise, q, EI, H + I * h, s0, s1, f0, f1, &sh)) {
        *L = *dL = NAN;
        return;
    }
    cplx len = length_of(&sh);
    *L = creal(len);
    *dL = cimag(len) / h;
}

/* length [m], end moments EI z'' [N m] and their derivatives by H, slope0 and slope1 in
 * ``ShapeSensitivities`` order (rows: length, moment0, moment1; each by H, slope0,
 * slope1), each by a complex step of its own */
static void joint_values(double span, double rise, double q, double EI, double H, double s0,
                         double s1, int f0, int f1, double *L, double M[2], double *S,
                         Py_ssize_t stride)
{
    if (in_tension(span, EI, H)) {
        double HdL;
        tension_values(span, rise, q, EI, H, s0, s1, f0, f1, L, &HdL, M, S, stride);
        return;
    }
    shape_t sh[3];
    double hH = COMPLEX_STEP * (fabs(H) + EI / (span * span)), hs = COMPLEX_STEP;
    int ok = solve_shape(span, rise, q, EI, H + I * hH, s0, s1, f0, f1, &sh[0]);
    ok &= solve_shape(span, rise, q, EI, H, s0 + I * hs, s1, f0, f1, &sh[1]);
    ok &= solve_shape(span, rise, q, EI, H, s0, s1 + I * hs, f0, f1, &sh[2]);
    if (!ok) {
        *L = M[0] = M[1] = NAN;
        for (int r = 0; r < 9; ++r)
            S[r * stride] = NAN;
        return;
    }
    cplx len[3], z0[3], zL[3];
    lengths_of(sh, 3, len);
    for (int d = 0; d < 3; ++d)
        curvature_at_ends(&sh[d], &z0[d], &zL[d]);
    *L = creal(len[0]);
    M[0] = EI * creal(z0[0]);
    M[1] = EI * creal(zL[0]);
    double step[3] = {hH, hs, hs};
    for (int d = 0; d < 3; ++d) {
        S[d * stride] = cimag(len[d]) / step[d];
        S[(3 + d) * stride] = EI * cimag(z0[d]) / step[d];
        S[(6 + d) * stride] = EI * cimag(zL[d]) / step[d];
    }
}

/* ``obj``'s C-contiguous buffer into ``v``, of ``kind`` ('d' float64, 'i' int64, 'b'
 * bool) items: ``n`` of them (n < 0: any number, written to *n_out). On failure the
 * buffer is released and a Python error set. */
static int buffer_of(PyObject *obj, Py_buffer *v, char kind, Py_ssize_t n, int writable,
                     const char *name, Py_ssize_t *n_out)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, v, flags) < 0)
        return 0;
    const char *f = v->format ? v->format : "B";
    if (*f == '=' || *f == '<' || *f == '@')
        ++f;
    int ok = kind == 'd'   ? (*f == 'd' && v->itemsize == 8)
             : kind == 'i' ? ((*f == 'l' || *f == 'q') && v->itemsize == 8)
                           : (*f == '?' && v->itemsize == 1);
    if (!ok) {
        PyErr_Format(PyExc_TypeError, "%s: expected %s", name,
                     kind == 'd' ? "float64" : kind == 'i' ? "int64" : "bool");
        PyBuffer_Release(v);
        return 0;
    }
    Py_ssize_t count = v->len / v->itemsize;
    if (n >= 0 && count != n) {
        PyErr_Format(PyExc_ValueError, "%s: %zd items, expected %zd", name, count, n);
        PyBuffer_Release(v);
        return 0;
    }
    if (n_out)
        *n_out = count;
    return 1;
}

/* The buffers of a call's array arguments. ``spec`` per argument: 'f' float64 (n,), 'b'
 * bool (n,), 'i' int64 (n,), 'F' float64 (n, 2), 'S' float64 (9, n); ``out_from``: the
 * arguments from there on are written. n is the length of the first (float64) argument.
 * Returns how many buffers were acquired: all of them on
 * success (the caller releases as many, ``release``), fewer with a Python error set. */
static int get_all(PyObject *const *obj, Py_buffer *view, int nb, const char *const *names,
                   const char *spec, int out_from, Py_ssize_t *n_out)
{
    Py_buffer first;
    if (PyObject_GetBuffer(obj[0], &first, PyBUF_SIMPLE | PyBUF_C_CONTIGUOUS) < 0)
        return 0;
    Py_ssize_t n = first.len / (Py_ssize_t)sizeof(double);
    PyBuffer_Release(&first);
    *n_out = n;
    int got = 0;
    for (; got < nb; ++got) {
        char c = spec[got];
        char kind = c == 'b' ? 'b' : (c == 'i' ? 'i' : 'd');
        Py_ssize_t count = c == 'F' ? 2 * n : (c == 'S' ? 9 * n : n);
        if (!buffer_of(obj[got], &view[got], kind, count, got >= out_from, names[got], NULL))
            break;
    }
    return got;
}

static void release(Py_buffer *view, int got)
{
    for (int i = 0; i < got; ++i)
        PyBuffer_Release(&view[i]);
}

/* The nine cable arguments (span .. free1) of a call, from their buffers */
typedef struct {
    const double *span, *rise, *q, *EI, *H, *s0, *s1;
    const unsigned char *f0, *f1;
} cables_t;

static cables_t cables_of(const Py_buffer *view)
{
    cables_t c = {view[0].buf, view[1].buf, view[2].buf, view[3].buf, view[4].buf,
                  view[5].buf, view[6].buf, view[7].buf, view[8].buf};
    return c;
}

static PyObject *py_length_and_derivative(PyObject *self, PyObject *args)
{
    static const char *names[11] = {"span", "rise", "q", "EI", "H", "slope0", "slope1",
                                    "free0", "free1", "length", "dlength"};
    PyObject *obj[11];
    Py_buffer view[11];
    if (!PyArg_ParseTuple(args, "OOOOOOOOOOO", &obj[0], &obj[1], &obj[2], &obj[3], &obj[4],
                          &obj[5], &obj[6], &obj[7], &obj[8], &obj[9], &obj[10]))
        return NULL;
    Py_ssize_t n;
    int got = get_all(obj, view, 11, names, "fffffffbbff", 9, &n);
    if (got == 11) {
        cables_t c = cables_of(view);
        double *L = view[9].buf, *dL = view[10].buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < n; ++i)
            length_and_derivative(c.span[i], c.rise[i], c.q[i], c.EI[i], c.H[i], c.s0[i],
                                  c.s1[i], c.f0[i], c.f1[i], &L[i], &dL[i]);
        Py_END_ALLOW_THREADS
    }
    release(view, got);
    if (got < 11)
        return NULL;
    Py_RETURN_NONE;
}

static PyObject *py_joint_values(PyObject *self, PyObject *args)
{
    static const char *names[12] = {"span", "rise", "q", "EI", "H", "slope0", "slope1",
                                    "free0", "free1", "length", "moments", "sensitivities"};
    PyObject *obj[12];
    Py_buffer view[12];
    if (!PyArg_ParseTuple(args, "OOOOOOOOOOOO", &obj[0], &obj[1], &obj[2], &obj[3], &obj[4],
                          &obj[5], &obj[6], &obj[7], &obj[8], &obj[9], &obj[10], &obj[11]))
        return NULL;
    Py_ssize_t n;
    int got = get_all(obj, view, 12, names, "fffffffbbfFS", 9, &n);
    if (got == 12) {
        cables_t c = cables_of(view);
        double *L = view[9].buf, *M = view[10].buf, *S = view[11].buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < n; ++i)
            joint_values(c.span[i], c.rise[i], c.q[i], c.EI[i], c.H[i], c.s0[i], c.s1[i],
                         c.f0[i], c.f1[i], &L[i], &M[2 * i], &S[i], n);
        Py_END_ALLOW_THREADS
    }
    release(view, got);
    if (got < 12)
        return NULL;
    Py_RETURN_NONE;
}

/* beam._newton_loop for one cable: the safeguarded Newton on w = log(H - pole) inside
 * (w_lo, w_hi), on log((length - chord) / excess); the same arithmetic, step by step.
 * Updates w, w_lo, w_hi and ok in place, writes H and the iterations. Returns 1 when
 * ``give_up_low`` is 1 and a step of a cable not yet longer than its fabric leaves the
 * bracket at its lower end (the caller then fails every cable), else 0; with
 * ``give_up_low`` 2 such a step is taken as with 0 and the return is 2 if one was met
 * (whether a run with 1 would have stopped). */
static int newton_loop(double span, double rise, double q, double EI, double fabric,
                       double s0, double s1, int f0, int f1, double chord, double excess,
                       double pole, double *w, double *w_lo, double *w_hi, unsigned char *ok,
                       double *H, long long *its, int max_iter, int give_up_low, double rtol)
{
    const double w_lo0 = *w_lo;
    int done = !*ok, met = 0;
    *H = pole + exp(*w);
    *its = 0;
    for (int it = 0; it < max_iter && !done; ++it) {
        double wa = *w, ha = pole + exp(wa), la, dla;
        length_and_derivative(span, rise, q, EI, ha, s0, s1, f0, f1, &la, &dla);
        *its += 1;
        *H = ha;
        double f = la - fabric;
        int conv = fabs(f) <= rtol * fabric;
        double lo = f > 0.0 ? wa : *w_lo, hi = f < 0.0 ? wa : *w_hi;
        *w_lo = lo;
        *w_hi = hi;
        double r = log((la - chord) / excess), dr = dla * exp(wa) / (la - chord);
        double step = -r / dr;
        if (!isnan(step)) /* np.minimum / np.maximum: NaN stays NaN */
            step = step < -10.0 ? -10.0 : (step > 10.0 ? 10.0 : step);
        double w_new = wa + step;
        if (give_up_low && lo <= w_lo0 && !(w_new > lo)) {
            if (give_up_low == 1)
                return 1;
            met = 2;
        }
        if (!isfinite(w_new) || w_new <= lo || w_new >= hi)
            w_new = isfinite(hi) ? 0.5 * (lo + hi) : (wa > lo ? wa : lo) + 2.0;
        int stalled = (hi - lo) <= 1e-15 * (fabs(wa) > 1.0 ? fabs(wa) : 1.0);
        *w = w_new;
        if (conv || stalled || !isfinite(f)) {
            *ok = (unsigned char)conv;
            done = 1;
        }
    }
    *ok = (unsigned char)(*ok && done && isfinite(*H));
    return met;
}

static PyObject *py_newton_loop(PyObject *self, PyObject *args)
{
    enum { NB = 18 };
    static const char *names[NB] = {"span", "rise", "q", "EI", "fabric", "slope0", "slope1",
                                    "free0", "free1", "chord", "excess", "pole", "w", "w_lo",
                                    "w_hi", "ok", "H", "its"};
    PyObject *obj[NB];
    Py_buffer view[NB];
    int max_iter, give_up_low;
    double rtol;
    if (!PyArg_ParseTuple(args, "OOOOOOOOOOOOOOOOOOiid", &obj[0], &obj[1], &obj[2], &obj[3],
                          &obj[4], &obj[5], &obj[6], &obj[7], &obj[8], &obj[9], &obj[10],
                          &obj[11], &obj[12], &obj[13], &obj[14], &obj[15], &obj[16],
                          &obj[17], &max_iter, &give_up_low, &rtol))
        return NULL;
    if (give_up_low < 0 || give_up_low > 2) {
        PyErr_SetString(PyExc_ValueError, "newton_loop: give_up_low is 0, 1 or 2");
        return NULL;
    }
    Py_ssize_t n;
    int got = get_all(obj, view, NB, names, "fffffffbbffffffbfi", 12, &n);
    int gave_up = 0, met = 0;
    if (got == NB) {
        const double *d[12]; /* the float64 inputs (free0 and free1 are bool: not here) */
        for (int k = 0; k < 12; ++k)
            d[k] = k == 7 || k == 8 ? NULL : view[k].buf;
        const unsigned char *f0 = view[7].buf, *f1 = view[8].buf;
        double *w = view[12].buf, *w_lo = view[13].buf, *w_hi = view[14].buf;
        unsigned char *ok = view[15].buf;
        double *H = view[16].buf;
        long long *its = view[17].buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < n && !gave_up; ++i) {
            int r = newton_loop(d[0][i], d[1][i], d[2][i], d[3][i], d[4][i], d[5][i],
                                d[6][i], f0[i], f1[i], d[9][i], d[10][i], d[11][i], &w[i],
                                &w_lo[i], &w_hi[i], &ok[i], &H[i], &its[i], max_iter,
                                give_up_low, rtol);
            gave_up = r == 1;
            met |= r == 2;
        }
        Py_END_ALLOW_THREADS
    }
    release(view, got);
    if (got < NB)
        return NULL;
    return PyBool_FromLong(gave_up || met);
}

/* ---- numpy's own elementwise loops (set_loops) ----
 *
 * numpy's float64 exp and log (its SIMD versions where the CPU has them, e.g. AVX-512)
 * differ from libm's in the last bit of some values (exp: 4,626 of 100,000 random
 * arguments on an AVX-512 machine). A kernel that replaces numpy code calling np.exp or
 * np.log calls numpy's own inner loops through these pointers (ply_model reads them from
 * the ufuncs and checks them against np.exp / np.log), so its values are numpy's bit for
 * bit and the optimizer's paths stay those of the numpy code. */
typedef void (*loop_t)(char **args, const Py_ssize_t *dims, const Py_ssize_t *steps,
                       void *data);
static loop_t np_exp_fn = NULL, np_log_fn = NULL, np_cos_fn = NULL, np_sin_fn = NULL;
static void *np_exp_data = NULL, *np_log_data = NULL, *np_cos_data = NULL, *np_sin_data = NULL;

static void np_loop(loop_t f, void *data, const double *x, double *out, Py_ssize_t n)
{
    char *args[2] = {(char *)x, (char *)out};
    Py_ssize_t dims[1] = {n}, steps[2] = {sizeof(double), sizeof(double)};
    f(args, dims, steps, data);
}

/* ---- the joint Newton's system (ply_model.PlyModel._solve_joint) ----
 *
 * One step's residual and Jacobian of the stacked joint systems, from the pattern arrays
 * of ``_joint_pattern``: numpy's operations (``_slopes``, ``joint_values``, the log
 * length rows, ``_joint_residual``, ``_one_span_rows``, the sensitivities to the log
 * variables, ``_joint_jacobian``, the empty tilt rows) in their order, one call each
 * instead of some sixty numpy calls on arrays of a few rows. The sums of ``bincount``
 * are taken in its order (entry by entry from 0.0). */

typedef struct {
    Py_buffer v[48];
    int got;
} bufs_t;

/* ``buffer_of`` into the next of ``b``'s buffers; its data pointer to ``*ptr`` */
static int take(bufs_t *b, PyObject *obj, char kind, Py_ssize_t n, int writable,
                const char *name, void *ptr, Py_ssize_t *n_out)
{
    Py_buffer *v = &b->v[b->got];
    if (!buffer_of(obj, v, kind, n, writable, name, n_out))
        return 0;
    b->got++;
    *(void **)ptr = v->buf;
    return 1;
}

static void release_all(bufs_t *b)
{
    release(b->v, b->got);
    b->got = 0;
}

/* every index in [lo, hi) */
static int indices_in(const long long *idx, Py_ssize_t n, long long lo, long long hi,
                      const char *name)
{
    for (Py_ssize_t k = 0; k < n; ++k)
        if (idx[k] < lo || idx[k] >= hi) {
            PyErr_Format(PyExc_IndexError, "%s: index %lld outside [%lld, %lld)", name,
                         idx[k], lo, hi);
            return 0;
        }
    return 1;
}

/* the factor table of ``_joint_factors``: (1, d_0[, d_1]) per span */
static inline double factor(const double *d, int dim, long long j)
{
    long long s = j / (dim + 1), c = j % (dim + 1);
    return c == 0 ? 1.0 : d[s * dim + c - 1];
}

/* np.maximum.reduce's NaN rule: a NaN stays */
static inline double nan_max(double acc, double a)
{
    if (isnan(acc))
        return acc;
    return (isnan(a) || a > acc) ? a : acc;
}

/* The fixed arrays of ``joint_residual`` (``_JointKernel.fixed_r``): span .. one_grip */
typedef struct {
    const double *span, *rise, *q, *fabric, *chord, *log_excess, *dir, *d, *r_sign;
    const unsigned char *fe0, *fe1, *taut, *is_fixed;
    const long long *grip, *r_index, *r_moment, *r_dir, *rows, *one_row, *one_span,
        *one_grip;
    Py_ssize_t ns, nd, nr, no;
    int dim;
} res_fixed_t;

static int take_res_fixed(bufs_t *b, PyObject *fx, res_fixed_t *f)
{
    if (!PyTuple_Check(fx) || PyTuple_GET_SIZE(fx) != 21) {
        PyErr_SetString(PyExc_ValueError, "joint_residual: 21 fixed arrays expected");
        return 0;
    }
#define FX(k) PyTuple_GET_ITEM(fx, k)
    Py_ssize_t ns;
    int ok = take(b, FX(0), 'd', -1, 0, "span", &f->span, &ns)
             && take(b, FX(1), 'd', ns, 0, "rise", &f->rise, NULL)
             && take(b, FX(2), 'd', ns, 0, "q", &f->q, NULL)
             && take(b, FX(3), 'b', ns, 0, "free0", &f->fe0, NULL)
             && take(b, FX(4), 'b', ns, 0, "free1", &f->fe1, NULL)
             && take(b, FX(5), 'd', ns, 0, "fabric", &f->fabric, NULL)
             && take(b, FX(6), 'd', ns, 0, "chord", &f->chord, NULL)
             && take(b, FX(7), 'b', ns, 0, "taut", &f->taut, NULL)
             && take(b, FX(8), 'd', ns, 0, "log_excess", &f->log_excess, NULL)
             && take(b, FX(9), 'i', 2 * ns, 0, "grip", &f->grip, NULL)
             && take(b, FX(10), 'b', 2 * ns, 0, "is_fixed", &f->is_fixed, NULL)
             && take(b, FX(11), 'd', 2 * ns, 0, "direction", &f->dir, NULL)
             && take(b, FX(12), 'd', -1, 0, "d", &f->d, &f->nd)
             && take(b, FX(13), 'i', -1, 0, "r_index", &f->r_index, &f->nr)
             && take(b, FX(14), 'i', f->nr, 0, "r_moment", &f->r_moment, NULL)
             && take(b, FX(15), 'd', f->nr, 0, "r_sign", &f->r_sign, NULL)
             && take(b, FX(16), 'i', f->nr, 0, "r_dir", &f->r_dir, NULL)
             && take(b, FX(17), 'i', ns, 0, "rows", &f->rows, NULL)
             && take(b, FX(18), 'i', -1, 0, "one_row", &f->one_row, &f->no)
             && take(b, FX(19), 'i', f->no, 0, "one_span", &f->one_span, NULL)
             && take(b, FX(20), 'i', f->no, 0, "one_grip", &f->one_grip, NULL);
#undef FX
    f->ns = ok ? ns : 0;
    f->dim = ok && ns > 0 ? (int)(f->nd / ns) : 1;
    return ok;
}

/* sizes and indices of ``f`` against B copies of m unknowns and nt tilt entries */
static int check_res(const res_fixed_t *f, Py_ssize_t B, Py_ssize_t m, Py_ssize_t nt)
{
    Py_ssize_t ns = f->ns;
    int dim = f->dim;
    if (B < 1 || ns % B != 0 || f->nd != (Py_ssize_t)dim * ns || dim < 1 || dim > 2
        || nt % 2 != 0 || (f->no > 0 && dim != 2)) {
        PyErr_SetString(PyExc_ValueError, "joint_residual: inconsistent sizes");
        return 0;
    }
    return indices_in(f->grip, 2 * ns, 0, nt / 2, "grip")
           && indices_in(f->r_index, f->nr, 0, B * m, "r_index")
           && indices_in(f->r_moment, f->nr, 0, 2 * ns, "r_moment")
           && indices_in(f->r_dir, f->nr, 0, ns * (dim + 1), "r_dir")
           && indices_in(f->rows, ns, 0, B * m, "rows")
           && indices_in(f->one_row, f->no, 0, B * m - 1, "one_row")
           && indices_in(f->one_span, f->no, 0, ns, "one_span")
           && indices_in(f->one_grip, f->no, 0, nt / 2, "one_grip");
}

/* One step's residual: end slopes, joint_values, the stacked residual R (B*m,) with
 * the one-span rows, per copy whether a value is not finite and the largest relative
 * length residual. Work arrays: slopes (2 ns), L (ns), M (2 ns); S (9 ns) is kept for
 * the Jacobian. */
static void residual_core(const res_fixed_t *f, double EI, double scale, Py_ssize_t B,
                          Py_ssize_t m, const double *H, const double *tilt, double *slopes,
                          double *L, double *M, double *S, double *r_len, double *oc,
                          double *R, unsigned char *bad, double *rel)
{
    Py_ssize_t ns = f->ns, n1 = ns / B;
    int dim = f->dim;
    for (Py_ssize_t i = 0; i < ns; ++i) {
        for (int e = 0; e < 2; ++e) {
            const double *t = tilt + 2 * f->grip[2 * i + e];
            slopes[2 * i + e] = f->is_fixed[2 * i + e]
                                    ? 0.0
                                    : t[0] * f->dir[2 * i] + t[1] * f->dir[2 * i + 1];
        }
        joint_values(f->span[i], f->rise[i], f->q[i], EI, H[i], slopes[2 * i],
                     slopes[2 * i + 1], f->fe0[i], f->fe1[i], &L[i], &M[2 * i], &S[i], ns);
    }
    for (Py_ssize_t k = 0; k < B; ++k) {
        bad[k] = 0;
        rel[k] = -INFINITY;
    }
    for (Py_ssize_t k = 0; k < B * m; ++k)
        R[k] = 0.0;
    for (Py_ssize_t i = 0; i < ns; ++i) { /* a taut span: no length row, no moments */
        int t = f->taut[i];
        r_len[i] = t ? 0.0 : L[i] - f->fabric[i];
        oc[i] = L[i] - f->chord[i];
        double r_log = t ? 0.0 : log(oc[i]) - f->log_excess[i];
        if (t)
            M[2 * i] = M[2 * i + 1] = 0.0; /* (the moments R reads, in place) */
        Py_ssize_t c = i / n1;
        if (!(isfinite(r_log) && isfinite(M[2 * i]) && isfinite(M[2 * i + 1])))
            bad[c] = 1;
        rel[c] = nan_max(rel[c], fabs(r_len[i] / f->fabric[i]));
    }
    for (Py_ssize_t k = 0; k < f->nr; ++k)
        R[f->r_index[k]] += (M[f->r_moment[k]] * f->r_sign[k]) * factor(f->d, dim, f->r_dir[k]);
    for (Py_ssize_t i = 0; i < ns; ++i)
        R[f->rows[i]] = f->taut[i] ? 0.0 : log(oc[i]) - f->log_excess[i];
    for (Py_ssize_t k = 0; k < f->no; ++k) {
        long long rx = f->one_row[k], ry = rx + 1;
        double ex = f->d[2 * f->one_span[k]], ey = f->d[2 * f->one_span[k] + 1];
        const double *g = tilt + 2 * f->one_grip[k];
        R[rx] = ex * R[rx] + ey * R[ry];
        R[ry] = scale * (ex * g[1] - ey * g[0]);
    }
}

static PyObject *py_joint_residual(PyObject *self, PyObject *args)
{
    PyObject *fx, *o[11];
    double EI, scale;
    Py_ssize_t B, m;
    if (!PyArg_ParseTuple(args, "O!ddnnOOOOOOOOOOO", &PyTuple_Type, &fx, &EI, &scale, &B, &m,
                          &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6], &o[7], &o[8],
                          &o[9], &o[10]))
        return NULL;
    bufs_t b = {.got = 0};
    res_fixed_t f;
    const double *H, *tilt;
    double *slopes, *L, *M, *S, *r_len, *oc, *R, *rel;
    unsigned char *bad;
    Py_ssize_t nt;
    int ok = take_res_fixed(&b, fx, &f);
    Py_ssize_t ns = f.ns;
    ok = ok && take(&b, o[0], 'd', ns, 0, "H", &H, NULL)
         && take(&b, o[1], 'd', -1, 0, "tilt", &tilt, &nt)
         && take(&b, o[2], 'd', 2 * ns, 1, "slopes", &slopes, NULL)
         && take(&b, o[3], 'd', ns, 1, "length", &L, NULL)
         && take(&b, o[4], 'd', 2 * ns, 1, "moments", &M, NULL)
         && take(&b, o[5], 'd', 9 * ns, 1, "sensitivities", &S, NULL)
         && take(&b, o[6], 'd', ns, 1, "r_len", &r_len, NULL)
         && take(&b, o[7], 'd', ns, 1, "over_chord", &oc, NULL)
         && take(&b, o[8], 'd', B * m, 1, "R", &R, NULL)
         && take(&b, o[9], 'b', B, 1, "bad", &bad, NULL)
         && take(&b, o[10], 'd', B, 1, "rel", &rel, NULL) && check_res(&f, B, m, nt);
    if (!ok) {
        release_all(&b);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS
    residual_core(&f, EI, scale, B, m, H, tilt, slopes, L, M, S, r_len, oc, R, bad, rel);
    Py_END_ALLOW_THREADS
    release_all(&b);
    Py_RETURN_NONE;
}

/* The fixed arrays of ``joint_jacobian`` (``_JointKernel.fixed_j``): pole .. one_span */
typedef struct {
    const double *pole, *d, *j_sign;
    const unsigned char *taut;
    const long long *j_index, *j_sens, *j_a, *j_b, *diag, *one_row, *one_col, *one_span;
    Py_ssize_t ns, nd, nj, no;
    int dim;
} jac_fixed_t;

static int take_jac_fixed(bufs_t *b, PyObject *fx, jac_fixed_t *f)
{
    if (!PyTuple_Check(fx) || PyTuple_GET_SIZE(fx) != 12) {
        PyErr_SetString(PyExc_ValueError, "joint_jacobian: 12 fixed arrays expected");
        return 0;
    }
#define FX(k) PyTuple_GET_ITEM(fx, k)
    Py_ssize_t ns;
    int ok = take(b, FX(0), 'd', -1, 0, "pole", &f->pole, &ns)
             && take(b, FX(1), 'b', ns, 0, "taut", &f->taut, NULL)
             && take(b, FX(2), 'd', -1, 0, "d", &f->d, &f->nd)
             && take(b, FX(3), 'i', -1, 0, "j_index", &f->j_index, &f->nj)
             && take(b, FX(4), 'i', f->nj, 0, "j_sens", &f->j_sens, NULL)
             && take(b, FX(5), 'd', f->nj, 0, "j_sign", &f->j_sign, NULL)
             && take(b, FX(6), 'i', f->nj, 0, "j_a", &f->j_a, NULL)
             && take(b, FX(7), 'i', f->nj, 0, "j_b", &f->j_b, NULL)
             && take(b, FX(8), 'i', ns, 0, "diag", &f->diag, NULL)
             && take(b, FX(9), 'i', -1, 0, "one_row", &f->one_row, &f->no)
             && take(b, FX(10), 'i', f->no, 0, "one_col", &f->one_col, NULL)
             && take(b, FX(11), 'i', f->no, 0, "one_span", &f->one_span, NULL);
#undef FX
    f->ns = ok ? ns : 0;
    f->dim = ok && ns > 0 ? (int)(f->nd / ns) : 1;
    return ok;
}

static int check_jac(const jac_fixed_t *f, Py_ssize_t B, Py_ssize_t m, Py_ssize_t n1)
{
    Py_ssize_t ns = f->ns;
    int dim = f->dim;
    if (B < 1 || f->nd != (Py_ssize_t)dim * ns || dim < 1 || dim > 2 || n1 < 0 || n1 > m
        || (f->no > 0 && dim != 2)) {
        PyErr_SetString(PyExc_ValueError, "joint_jacobian: inconsistent sizes");
        return 0;
    }
    return indices_in(f->j_index, f->nj, 0, B * m * m, "j_index")
           && indices_in(f->j_sens, f->nj, 0, 9 * ns, "j_sens")
           && indices_in(f->j_a, f->nj, 0, ns * (dim + 1), "j_a")
           && indices_in(f->j_b, f->nj, 0, ns * (dim + 1), "j_b")
           && indices_in(f->diag, ns, 0, B * m * m, "diag")
           && indices_in(f->one_row, f->no, 0, B * m - 1, "one_row")
           && indices_in(f->one_col, f->no, 0, m - 1, "one_col")
           && indices_in(f->one_span, f->no, 0, ns, "one_span");
}

/* The stacked Jacobian J (B*m*m,) of the step whose residual gave ``oc`` and ``S``: the
 * sensitivities scaled to the log variables in place, scattered, the one-span rows, the
 * empty tilt rows. */
static void jacobian_core(const jac_fixed_t *f, double scale, Py_ssize_t B, Py_ssize_t m,
                          Py_ssize_t n1, const double *H, const double *oc, double *S,
                          double *J)
{
    Py_ssize_t ns = f->ns;
    int dim = f->dim;
    /* to the log variables: d/dw = (H - H_pole) d/dH, length rows / (length - chord) */
    for (Py_ssize_t i = 0; i < ns; ++i) {
        int t = f->taut[i];
        double h_pole = t ? 1.0 : H[i] - f->pole[i];
        double inv_oc = t ? 1.0 : 1.0 / oc[i];
        S[i] *= h_pole * inv_oc;
        S[ns + i] *= inv_oc;
        S[2 * ns + i] *= inv_oc;
        S[3 * ns + i] *= h_pole;
        S[6 * ns + i] *= h_pole;
    }
    for (Py_ssize_t k = 0; k < B * m * m; ++k)
        J[k] = 0.0;
    for (Py_ssize_t k = 0; k < f->nj; ++k)
        J[f->j_index[k]] += ((S[f->j_sens[k]] * f->j_sign[k]) * factor(f->d, dim, f->j_a[k]))
                            * factor(f->d, dim, f->j_b[k]);
    for (Py_ssize_t i = 0; i < ns; ++i)
        J[f->diag[i]] = f->taut[i] ? 1.0 : S[i];
    for (Py_ssize_t k = 0; k < f->no; ++k) { /* ``_one_span_rows`` */
        double *Jx = J + f->one_row[k] * m, *Jy = Jx + m;
        double ex = f->d[2 * f->one_span[k]], ey = f->d[2 * f->one_span[k] + 1];
        for (Py_ssize_t c = 0; c < m; ++c)
            Jx[c] = ex * Jx[c] + ey * Jy[c];
        for (Py_ssize_t c = 0; c < m; ++c)
            Jy[c] = 0.0;
        Jy[f->one_col[k]] = -scale * ey;
        Jy[f->one_col[k] + 1] = scale * ex;
    }
    /* a gripper whose edge spans are all taut carries no moment: its tilt stays */
    for (Py_ssize_t c = 0; c < B; ++c)
        for (Py_ssize_t r = n1; r < m; ++r) {
            double *row = J + (c * m + r) * m;
            Py_ssize_t j = 0;
            while (j < m && row[j] == 0.0)
                ++j;
            if (j == m)
                row[r] = 1.0;
        }
}

static PyObject *py_joint_jacobian(PyObject *self, PyObject *args)
{
    PyObject *fx, *o[4];
    double scale;
    Py_ssize_t B, m, n1;
    if (!PyArg_ParseTuple(args, "O!dnnnOOOO", &PyTuple_Type, &fx, &scale, &B, &m, &n1, &o[0],
                          &o[1], &o[2], &o[3]))
        return NULL;
    bufs_t b = {.got = 0};
    jac_fixed_t f;
    const double *H, *oc;
    double *S, *J;
    int ok = take_jac_fixed(&b, fx, &f);
    Py_ssize_t ns = f.ns;
    ok = ok && take(&b, o[0], 'd', ns, 0, "H", &H, NULL)
         && take(&b, o[1], 'd', ns, 0, "over_chord", &oc, NULL)
         && take(&b, o[2], 'd', 9 * ns, 1, "sensitivities", &S, NULL)
         && take(&b, o[3], 'd', B * m * m, 1, "J", &J, NULL) && check_jac(&f, B, m, n1);
    if (!ok) {
        release_all(&b);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS
    jacobian_core(&f, scale, B, m, n1, H, oc, S, J);
    Py_END_ALLOW_THREADS
    release_all(&b);
    Py_RETURN_NONE;
}

/* The fixed arrays of ``joint_update`` (``_JointKernel.fixed_u``) and its sizes */
typedef struct {
    const double *pole, *span;
    const unsigned char *slack, *fresh;
    const long long *all_grips, *free_grips;
    Py_ssize_t ns, nf, B, m, n1, nc, N1;
    int dim;
    double EI, max_slope, max_log, max_tilt, accept;
} upd_fixed_t;

/* pole, span, slack, fresh, all_grips, free_grips of ``fx`` (the fixed tuple) for B copies */
static int take_upd_fixed(bufs_t *b, PyObject *const *fx, upd_fixed_t *f)
{
    Py_ssize_t ns = f->B * f->n1;
    return take(b, fx[0], 'd', ns, 0, "pole", &f->pole, NULL)
           && take(b, fx[1], 'd', ns, 0, "span", &f->span, NULL)
           && take(b, fx[2], 'b', ns, 0, "slack", &f->slack, NULL)
           && take(b, fx[3], 'b', ns, 0, "fresh", &f->fresh, NULL)
           && take(b, fx[4], 'i', f->B * f->nc, 0, "all_grips", &f->all_grips, NULL)
           && take(b, fx[5], 'i', -1, 0, "free_grips", &f->free_grips, &f->nf);
}

static int check_upd(upd_fixed_t *f, Py_ssize_t ns, Py_ssize_t nt, Py_ssize_t ng)
{
    f->ns = ns;
    f->dim = f->nc > 0 ? (int)((f->m - f->n1) / f->nc) : 1;
    if (f->n1 < 1 || f->N1 < 1 || ns != f->B * f->n1 || nt != 2 * ng || ng != f->B * f->N1
        || f->dim < 1 || f->dim > 2 || f->n1 + f->nc * f->dim != f->m) {
        PyErr_SetString(PyExc_ValueError, "joint_update: inconsistent sizes");
        return 0;
    }
    return indices_in(f->all_grips, f->B * f->nc, 0, ng, "all_grips")
           && indices_in(f->free_grips, f->nf, 0, ng, "free_grips");
}

/* After the stacked solve: the step of the copies ``act`` (``na`` of them, their steps
 * ``step`` (na, m)); ``hit`` (B,) zeroed work. counts: moving copies, H steps too long,
 * tilt steps too long, copies over the tilt limit. */
static void update_core(const upd_fixed_t *f, const double *step, const long long *act,
                        Py_ssize_t na, unsigned char *alive, const double *H, double *H_new,
                        double *tilt_new, unsigned char *went_over, unsigned char *small,
                        unsigned char *hit, long long counts[4], double *numpy_exp)
{
    Py_ssize_t B = f->B, m = f->m, n1 = f->n1, nc = f->nc;
    int dim = f->dim;
    const double *pole = f->pole, *span = f->span;
    const unsigned char *slack = f->slack, *fresh = f->fresh;
    long long moving = 0, h_far = 0, t_far = 0, n_over = 0;
    for (Py_ssize_t c = 0; c < B; ++c)
        small[c] = 0;
    /* steps too long: their copies are left to the nested solve */
    for (Py_ssize_t a = 0; a < na; ++a) {
        long long c = act[a];
        const double *row = step + a * m;
        int zero = !alive[c]; /* a copy dead by a singular solve steps by zero */
        double mw = 0.0, mt = 0.0;
        for (Py_ssize_t i = 0; i < n1; ++i) {
            Py_ssize_t sp = c * n1 + i;
            double dw = (zero || !slack[sp]) ? 0.0 : row[i];
            mw = nan_max(mw, fabs(fresh[sp] ? 0.0 : dw));
        }
        for (Py_ssize_t j = n1; j < m; ++j)
            mt = nan_max(mt, fabs(zero ? 0.0 : row[j]));
        int far_H = mw > f->max_log, far_t = mt > f->max_tilt;
        h_far += far_H && alive[c];
        t_far += far_t && !far_H && alive[c];
        if (far_H || far_t)
            alive[c] = 0;
        moving += alive[c];
    }
    if (moving > 0) {
        /* with ``numpy_exp`` (B n1 doubles of scratch) the exponentials are numpy's
         * (``_joint_update_numpy``, the loop's update where grippers are held), else the
         * C library's (``joint_update``, the loop's update without held grippers) */
        Py_ssize_t ne = 0;
        if (numpy_exp != NULL) {
            for (Py_ssize_t a = 0; a < na; ++a) {
                long long c = act[a];
                if (!alive[c])
                    continue;
                for (Py_ssize_t i = 0; i < n1; ++i)
                    if (slack[c * n1 + i])
                        numpy_exp[ne++] = step[a * m + i];
            }
            np_loop(np_exp_fn, np_exp_data, numpy_exp, numpy_exp, ne);
            ne = 0;
        }
        for (Py_ssize_t a = 0; a < na; ++a) {
            long long c = act[a];
            if (!alive[c])
                continue;
            const double *row = step + a * m;
            for (Py_ssize_t i = 0; i < n1; ++i) {
                Py_ssize_t sp = c * n1 + i;
                if (slack[sp])
                    H_new[sp] = pole[sp] + (H[sp] - pole[sp])
                                               * (numpy_exp ? numpy_exp[ne++] : exp(row[i]));
            }
            for (Py_ssize_t j = 0; j < nc; ++j) {
                double *t = tilt_new + 2 * f->all_grips[c * nc + j];
                for (int k = 0; k < dim; ++k)
                    t[k] += row[n1 + j * dim + k];
            }
        }
        /* a free gripper over the tilt limit ends its copy */
        for (Py_ssize_t g = 0; g < f->nf; ++g) {
            const double *t = tilt_new + 2 * f->free_grips[g];
            if (sqrt(t[0] * t[0] + t[1] * t[1]) > f->max_slope) {
                long long c = f->free_grips[g] / f->N1;
                went_over[f->free_grips[g]] |= alive[c];
                hit[c] = 1;
            }
        }
        for (Py_ssize_t c = 0; c < B; ++c)
            if (hit[c]) {
                n_over += alive[c];
                alive[c] = 0;
            }
        /* small steps: converged (Newton's residuals are of the order of their square) */
        for (Py_ssize_t a = 0; a < na; ++a) {
            long long c = act[a];
            const double *row = step + a * m;
            double mh = -INFINITY, mt = 0.0;
            for (Py_ssize_t i = 0; i < n1; ++i) {
                Py_ssize_t sp = c * n1 + i;
                double scale_H = fabs(H_new[sp]) + f->EI / (span[sp] * span[sp]);
                mh = nan_max(mh, slack[sp] ? fabs(H_new[sp] - H[sp]) / scale_H : 0.0);
            }
            for (Py_ssize_t j = n1; j < m; ++j)
                mt = nan_max(mt, fabs(row[j]));
            small[c] = mh < f->accept && mt < f->accept && alive[c];
        }
    }
    counts[0] = moving;
    counts[1] = h_far;
    counts[2] = t_far;
    counts[3] = n_over;
}

/* After the stacked solve: ``_solve_joint``'s step of the copies ``act`` (their steps
 * ``step`` (len(act), m)): a copy whose step is too long ends, H and the tilts of the
 * others move (the log variables: H = pole + (H - pole) exp(dw)), a free gripper over
 * the tilt limit ends its copy, and a moving copy whose step was below ``accept`` is
 * ``small``. numpy's operations in its order, with its NaN rules (a NaN step is not
 * "too long"). The moved H and tilts go to ``H_new`` / ``tilt_new`` (copies of the
 * step's start), written only when some copy moves. Returns (moving copies, H steps
 * too long, tilt steps too long, copies over the tilt limit). */
static PyObject *py_joint_update(PyObject *self, PyObject *args)
{
    PyObject *o[14];
    upd_fixed_t f;
    if (!PyArg_ParseTuple(args, "OOOOOOOOOOOOOOnnnnddddd", &o[0], &o[1], &o[2], &o[3],
                          &o[4], &o[5], &o[6], &o[7], &o[8], &o[9], &o[10], &o[11], &o[12],
                          &o[13], &f.m, &f.n1, &f.nc, &f.N1, &f.EI, &f.max_slope,
                          &f.max_log, &f.max_tilt, &f.accept))
        return NULL;
    bufs_t b = {.got = 0};
    const double *step, *H;
    const long long *act;
    unsigned char *alive, *went_over, *small;
    double *H_new, *tilt_new;
    Py_ssize_t na, nstep, ns, nt, ng;
    int ok = take(&b, o[0], 'd', -1, 0, "step", &step, &nstep)
             && take(&b, o[1], 'i', -1, 0, "act", &act, &na)
             && take(&b, o[2], 'b', -1, 1, "alive", &alive, &f.B)
             && take(&b, o[3], 'd', -1, 0, "H", &H, &ns);
    if (ok && (f.n1 < 1 || ns != f.B * f.n1)) {
        PyErr_SetString(PyExc_ValueError, "joint_update: inconsistent sizes");
        ok = 0;
    }
    ok = ok && take_upd_fixed(&b, o + 4, &f)
         && take(&b, o[10], 'd', ns, 1, "H_new", &H_new, NULL)
         && take(&b, o[11], 'd', -1, 1, "tilt_new", &tilt_new, &nt)
         && take(&b, o[12], 'b', -1, 1, "went_over", &went_over, &ng)
         && take(&b, o[13], 'b', f.B, 1, "small", &small, NULL) && check_upd(&f, ns, nt, ng);
    if (ok && nstep != na * f.m) {
        PyErr_SetString(PyExc_ValueError, "joint_update: inconsistent sizes");
        ok = 0;
    }
    ok = ok && indices_in(act, na, 0, f.B, "act");
    unsigned char *hit = ok ? PyMem_Calloc(f.B > 0 ? f.B : 1, 1) : NULL;
    if (ok && hit == NULL) {
        PyErr_NoMemory();
        ok = 0;
    }
    if (!ok) {
        release_all(&b);
        return NULL;
    }
    long long counts[4];
    Py_BEGIN_ALLOW_THREADS
    update_core(&f, step, act, na, alive, H, H_new, tilt_new, went_over, small, hit, counts,
                NULL);
    Py_END_ALLOW_THREADS
    PyMem_Free(hit);
    release_all(&b);
    return Py_BuildValue("LLLL", counts[0], counts[1], counts[2], counts[3]);
}

/* LAPACK's dgesv with 64-bit integers (ILP64), the one numpy's own ``linalg.solve``
 * calls: set by ``set_dgesv`` from its address in numpy's bundled OpenBLAS. Called with
 * the system in column-major order, as numpy hands it over, it gives numpy's answers bit
 * for bit, so the joint Newton here takes the Python loop's steps exactly. */
typedef void (*dgesv_t)(long long *n, long long *nrhs, double *a, long long *lda,
                        long long *ipiv, double *b, long long *ldb, long long *info);
static dgesv_t dgesv_fn = NULL;

static PyObject *py_set_dgesv(PyObject *self, PyObject *args)
{
    unsigned long long address;
    if (!PyArg_ParseTuple(args, "K", &address))
        return NULL;
    dgesv_fn = (dgesv_t)(uintptr_t)address;
    Py_RETURN_NONE;
}

/* x = A^-1 b for one n x n system given row-major in ``A``, by ``dgesv_fn`` on its
 * column-major copy ``work`` (n * n); b is overwritten by x. Returns 0 where LAPACK finds
 * an exactly zero pivot (numpy's LinAlgError "Singular matrix"). */
static int dgesv_solve(const double *A, double *b, Py_ssize_t n, double *work,
                       long long *ipiv)
{
    for (Py_ssize_t i = 0; i < n; ++i)
        for (Py_ssize_t j = 0; j < n; ++j)
            work[j * n + i] = A[i * n + j];
    long long nn = n, one = 1, info = 0;
    dgesv_fn(&nn, &one, work, &nn, ipiv, b, &nn, &info);
    return info == 0;
}

/* ``PlyModel._releases`` for copy c: would a full Newton step of its system (``J_full``
 * and ``R_full`` (m, m) and (m,), the held grippers' balance included) bring one of its
 * held grippers (local columns ``held``, nh of them, dim per gripper) back inside the
 * tilt limit? A singular system counts as a release, as there. ``x`` (m) and ``A``
 * (m * m) are work, ``ipiv`` (m). */
static int releases(const upd_fixed_t *u, const double *J_full, const double *R_full,
                    long long c, const double *tilt, const long long *held, Py_ssize_t nh,
                    double *x, double *A, long long *ipiv)
{
    Py_ssize_t m = u->m, n1 = u->n1;
    int dim = u->dim;
    for (Py_ssize_t j = 0; j < m; ++j)
        x[j] = -R_full[j];
    if (!dgesv_solve(J_full, x, m, A, ipiv))
        return 1;
    int out = 0;
    double limit = u->max_slope * (1 - 1e-9);
    for (Py_ssize_t k = 0; k < nh; k += dim) {
        long long h = held[k];
        long long g = u->all_grips[c * u->nc + (h - n1) / dim];
        double v0 = tilt[2 * g] + x[h];
        double sq = v0 * v0;
        if (dim == 2) {
            double v1 = tilt[2 * g + 1] + x[h + 1];
            sq = sq + v1 * v1;
        }
        if (sqrt(sq) < limit)
            out = 1;
    }
    return out;
}

/* The joint Newton of ``PlyModel._solve_joint``, whole: per step the residual, the
 * convergence test (|length - fabric| / fabric < 1e-11 and every moment below
 * ``tol_m``), the Jacobian, each unfinished copy's solve and the update, up to
 * ``newton`` steps; the order, the rules and the arithmetic of the numpy loop, step for
 * step (each copy's system by numpy's dgesv; a copy whose solve meets an exactly zero
 * pivot ends, as there per copy). With held grippers (their local columns ``held``):
 * their residual rows are zero and their Jacobian rows identity (their tilts stay), no
 * early exit before the Jacobian, and a copy that converges, or whose step is small,
 * ends "hold released" where the full system's step (``releases``) would bring a held
 * gripper back inside the limit. H (ns,) and the tilts (N, 2) are updated in place to
 * the last step's, ``alive``, ``done`` (B,) and ``went_over`` (N,) too. Returns the
 * exits (not finite, H step too long, tilt step too long, over the tilt limit,
 * singular, hold released). */
static PyObject *py_joint_solve(PyObject *self, PyObject *args)
{
    PyObject *fxr, *fxj, *fxu, *o[6];
    double scale, tol_m;
    int newton;
    upd_fixed_t u;
    if (!PyArg_ParseTuple(args, "O!O!O!ddnnnnddddidOOOOOO", &PyTuple_Type, &fxr, &PyTuple_Type,
                          &fxj, &PyTuple_Type, &fxu, &u.EI, &scale, &u.B, &u.m, &u.nc, &u.N1,
                          &u.max_slope, &u.max_log, &u.max_tilt, &u.accept, &newton, &tol_m,
                          &o[0], &o[1], &o[2], &o[3], &o[4], &o[5]))
        return NULL;
    if (PyTuple_GET_SIZE(fxu) != 6) {
        PyErr_SetString(PyExc_ValueError, "joint_solve: 6 fixed update arrays expected");
        return NULL;
    }
    if (dgesv_fn == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "joint_solve: no dgesv (set_dgesv)");
        return NULL;
    }
    bufs_t b = {.got = 0};
    res_fixed_t fr;
    jac_fixed_t fj;
    double *H, *tilt;
    unsigned char *alive, *done, *went_over;
    const long long *held;
    Py_ssize_t nt, ng, nh, B = u.B, m = u.m;
    int ok = take_res_fixed(&b, fxr, &fr) && take_jac_fixed(&b, fxj, &fj);
    Py_ssize_t ns = fr.ns;
    u.n1 = B > 0 ? ns / B : 0;
    Py_ssize_t n1 = u.n1;
    PyObject *fu[6];
    for (int k = 0; k < 6; ++k)
        fu[k] = PyTuple_GET_ITEM(fxu, k);
    ok = ok && fj.ns == ns && B >= 1 && take_upd_fixed(&b, fu, &u)
         && take(&b, o[0], 'd', ns, 1, "H", &H, NULL)
         && take(&b, o[1], 'd', -1, 1, "tilt", &tilt, &nt)
         && take(&b, o[2], 'b', B, 1, "alive", &alive, NULL)
         && take(&b, o[3], 'b', B, 1, "done", &done, NULL)
         && take(&b, o[4], 'b', -1, 1, "went_over", &went_over, &ng)
         && take(&b, o[5], 'i', -1, 0, "held", &held, &nh)
         && check_res(&fr, B, m, nt) && check_jac(&fj, B, m, n1) && check_upd(&u, ns, nt, ng)
         && indices_in(held, nh, n1, m, "held") && nh % u.dim == 0;
    if (ok && nh && np_exp_fn == NULL) { /* held grippers' update: numpy's exp */
        PyErr_SetString(PyExc_RuntimeError, "joint_solve: held grippers need set_loops");
        ok = 0;
    }
    if (!ok) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "joint_solve: inconsistent sizes");
        release_all(&b);
        return NULL;
    }
    /* work: slopes, L, M, S, r_len, oc, H_new | R, step, rel | J, A (the column-major
     * copy dgesv factors) | tilt_new | with held grippers R_full, J_full, x (the release
     * test's step) */
    Py_ssize_t nd_work = 2 * ns + ns + 2 * ns + 9 * ns + ns + ns + ns + 2 * B * m + B
                         + B * m * m + m * m + nt + (nh ? B * m + B * m * m + m + ns : 0);
    double *work = PyMem_Malloc((size_t)(nd_work > 0 ? nd_work : 1) * sizeof(double));
    unsigned char *flags = PyMem_Malloc((size_t)(4 * B));
    long long *act = PyMem_Malloc((size_t)(B + m) * sizeof(long long)), *ipiv = act + B;
    if (work == NULL || flags == NULL || act == NULL) {
        PyMem_Free(work);
        PyMem_Free(flags);
        PyMem_Free(act);
        release_all(&b);
        return PyErr_NoMemory();
    }
    double *slopes = work, *L = slopes + 2 * ns, *M = L + ns, *S = M + 2 * ns,
           *r_len = S + 9 * ns, *oc = r_len + ns, *H_new = oc + ns, *R = H_new + ns,
           *step = R + B * m, *rel = step + B * m, *J = rel + B, *A = J + B * m * m,
           *tilt_new = A + m * m, *R_full = tilt_new + nt, *J_full = R_full + B * m,
           *xr = J_full + B * m * m, *ex = xr + m;
    unsigned char *bad = flags, *conv = flags + B, *small = flags + 2 * B,
                  *hit = flags + 3 * B;
    long long exits[6] = {0, 0, 0, 0, 0, 0}, counts[4];
    Py_BEGIN_ALLOW_THREADS
    for (int it = 0; it < newton; ++it) {
        residual_core(&fr, u.EI, scale, B, m, H, tilt, slopes, L, M, S, r_len, oc, R, bad,
                      rel);
        int left = 0;
        if (nh) { /* a held gripper's balance is no equation: its rows are identity */
            memcpy(R_full, R, (size_t)(B * m) * sizeof(double));
            for (Py_ssize_t c = 0; c < B; ++c)
                for (Py_ssize_t k = 0; k < nh; ++k)
                    R[c * m + held[k]] = 0.0;
        }
        for (Py_ssize_t c = 0; c < B; ++c) {
            exits[0] += bad[c] && alive[c];
            if (bad[c])
                alive[c] = 0;
            double mom = 0.0;
            for (Py_ssize_t j = n1; j < m; ++j)
                mom = nan_max(mom, fabs(R[c * m + j]));
            conv[c] = alive[c] && !done[c] && rel[c] < 1e-11 && mom < tol_m;
            left |= alive[c] && !done[c] && !conv[c];
        }
        if (!left && !nh) {
            for (Py_ssize_t c = 0; c < B; ++c)
                done[c] |= conv[c];
            break; /* nothing left to step: the Jacobian is not needed */
        }
        jacobian_core(&fj, scale, B, m, n1, H, oc, S, J);
        if (nh) {
            memcpy(J_full, J, (size_t)(B * m * m) * sizeof(double));
            for (Py_ssize_t c = 0; c < B; ++c)
                for (Py_ssize_t k = 0; k < nh; ++k) {
                    double *row = J + (c * m + held[k]) * m;
                    for (Py_ssize_t j = 0; j < m; ++j)
                        row[j] = 0.0;
                    row[held[k]] = 1.0;
                }
            for (Py_ssize_t c = 0; c < B; ++c)
                if (conv[c] && releases(&u, J_full + c * m * m, R_full + c * m, c, tilt, held,
                                        nh, xr, A, ipiv)) {
                    conv[c] = 0;
                    alive[c] = 0;
                    exits[5] += 1;
                }
        }
        Py_ssize_t na = 0;
        for (Py_ssize_t c = 0; c < B; ++c) {
            done[c] |= conv[c];
            if (alive[c] && !done[c])
                act[na++] = c;
        }
        if (na == 0)
            break;
        for (Py_ssize_t a = 0; a < na; ++a) {
            long long c = act[a];
            double *x = step + a * m;
            for (Py_ssize_t j = 0; j < m; ++j)
                x[j] = -R[c * m + j];
            if (!dgesv_solve(J + c * m * m, x, m, A, ipiv)) {
                exits[4] += 1;
                alive[c] = 0;
                for (Py_ssize_t j = 0; j < m; ++j)
                    x[j] = 0.0;
            }
        }
        memcpy(H_new, H, (size_t)ns * sizeof(double));
        memcpy(tilt_new, tilt, (size_t)nt * sizeof(double));
        memset(hit, 0, (size_t)B);
        update_core(&u, step, act, na, alive, H, H_new, tilt_new, went_over, small, hit,
                    counts, nh ? ex : NULL);
        exits[1] += counts[1];
        exits[2] += counts[2];
        exits[3] += counts[3];
        if (counts[0] == 0)
            break;
        memcpy(H, H_new, (size_t)ns * sizeof(double));
        memcpy(tilt, tilt_new, (size_t)nt * sizeof(double));
        if (nh) /* a small step's hold checked again, at the new tilts */
            for (Py_ssize_t c = 0; c < B; ++c)
                if (small[c] && releases(&u, J_full + c * m * m, R_full + c * m, c, tilt, held,
                                         nh, xr, A, ipiv)) {
                    alive[c] = 0;
                    small[c] = 0;
                    exits[5] += 1;
                }
        for (Py_ssize_t c = 0; c < B; ++c)
            done[c] |= small[c];
    }
    Py_END_ALLOW_THREADS
    PyMem_Free(work);
    PyMem_Free(flags);
    PyMem_Free(act);
    release_all(&b);
    return Py_BuildValue("LLLLLL", exits[0], exits[1], exits[2], exits[3], exits[4],
                         exits[5]);
}

static PyObject *py_set_loops(PyObject *self, PyObject *args)
{
    unsigned long long e, ed, l, ld, c, cd, sn, sd;
    if (!PyArg_ParseTuple(args, "KKKKKKKK", &e, &ed, &l, &ld, &c, &cd, &sn, &sd))
        return NULL;
    np_exp_fn = (loop_t)(uintptr_t)e, np_exp_data = (void *)(uintptr_t)ed;
    np_log_fn = (loop_t)(uintptr_t)l, np_log_data = (void *)(uintptr_t)ld;
    np_cos_fn = (loop_t)(uintptr_t)c, np_cos_data = (void *)(uintptr_t)cd;
    np_sin_fn = (loop_t)(uintptr_t)sn, np_sin_data = (void *)(uintptr_t)sd;
    Py_RETURN_NONE;
}

/* numpy_loop(which, x, out): out = exp(x), log(x), cos(x) or sin(x) (which 0..3) by the
 * loops set */
static PyObject *py_numpy_loop(PyObject *self, PyObject *args)
{
    int which;
    PyObject *ox, *oo;
    if (!PyArg_ParseTuple(args, "iOO", &which, &ox, &oo))
        return NULL;
    if (which < 0 || which > 3) {
        PyErr_SetString(PyExc_ValueError, "numpy_loop: which is 0 (exp) .. 3 (sin)");
        return NULL;
    }
    loop_t fns[4] = {np_exp_fn, np_log_fn, np_cos_fn, np_sin_fn};
    void *datas[4] = {np_exp_data, np_log_data, np_cos_data, np_sin_data};
    loop_t f = fns[which];
    if (f == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "numpy_loop: no loops (set_loops)");
        return NULL;
    }
    Py_buffer vx, vo;
    Py_ssize_t n;
    if (!buffer_of(ox, &vx, 'd', -1, 0, "x", &n))
        return NULL;
    if (!buffer_of(oo, &vo, 'd', n, 1, "out", NULL)) {
        PyBuffer_Release(&vx);
        return NULL;
    }
    np_loop(f, datas[which], vx.buf, vo.buf, n);
    PyBuffer_Release(&vx);
    PyBuffer_Release(&vo);
    Py_RETURN_NONE;
}

/* np.maximum's NaN rule for two values */
static inline double np_max(double a, double b)
{
    return (isnan(a) || a >= b) ? a : b;
}

/* ---- all-tension shapes from their H: fit, end values, samples ----
 *
 * numpy's all-tension path (``beam._TensionBatch``, ``_fit_tension``, ``_tension_shape``,
 * ``_tension_end_values``, ``CableShape.end_shears``, ``_tension_z``) and the ply
 * model's samples (``PlyModel._hang``, ``_arc_coordinates``), span by span in its
 * arithmetic, for the kernels below. */

/* One span's fit under H (lam = H / EI) with e = exp(-k L) (numpy's): its z
 * coefficients ``co`` (A, B, P, c1, c2, k), z' at both ends and the end shears.
 * ``system``: the batch has a zero-moment end somewhere (``any_free0 or any_free1``). */
static void tension_fit(double L, double rise, double q, double EI, double H, double s0,
                        double s1, int f0, int f1, int system, double e, double co[6],
                        double slopes[2], double shears[2])
{
    const double lam = H / EI, k = sqrt(lam);
    const double inv_a = 2.0 / L, rise_half = 0.5 * rise, a = 0.5 * L;
    const double chord_slope = rise / L;
    const double s_rel0 = s0 - chord_slope, s_rel1 = s1 - chord_slope;
    const double he = 0.5 * e, em = 0.5 - he, ep = 0.5 + he;
    const double P = 0.5 * q / H, PL = P * L, kem = k * em;
    const double hh = k * ep - em * inv_a, kem2 = kem + kem, h2 = hh + hh;
    double C, D;
    if (system) {
        double r0 = s_rel0 + PL, r1 = s_rel1 - PL;
        double m00 = -kem, m01 = hh, m10 = kem, m11 = hh;
        const double r_free = -q / (H * lam);
        if (f0)
            m00 = ep, m01 = -em, r0 = r_free;
        if (f1)
            m10 = ep, m11 = em, r1 = r_free;
        const double inv = 1.0 / (m00 * m11 - m01 * m10);
        C = (r0 * m11 - m01 * r1) * inv;
        D = (m00 * r1 - m10 * r0) * inv;
    } else {
        C = (s1 - s0 - PL - PL) / kem2;
        D = (s_rel0 + s_rel1) / h2;
    }
    const double B = (rise_half - D * em) * inv_a;
    const double odd = PL + 0.5 * kem2 * C, even = B + (k * D) * ep;
    slopes[0] = even - odd, slopes[1] = even + odd;
    const double f_mid = H * B, hw = 0.5 * q * L;
    shears[0] = hw - f_mid, shears[1] = hw + f_mid;
    co[0] = rise_half - (P * (a * a) + C * ep), co[1] = B, co[2] = P;
    co[3] = 0.5 * (C - D), co[4] = 0.5 * (C + D), co[5] = k;
}

/* The arguments of z's two exponentials at the ``m`` samples t_j L of a span:
 * t -k and t k - k L (``_tension_z``) */
static void z_arguments(const double *tt, Py_ssize_t m, double L, double k, double kl,
                        double *ex)
{
    for (Py_ssize_t j = 0; j < m; ++j) {
        const double t = tt[j] * L;
        ex[j] = t * -k;
        ex[m + j] = t * k - kl;
    }
}

/* ``_arc_coordinates`` of one span's samples ``pt`` (m, 3), plus its ``s0``: the fabric
 * coordinates ``sv`` (m,) from end A, scaled to ``fabric`` */
static void arc_coordinates(const double *pt, Py_ssize_t m, double s0, double fabric,
                            double *sv)
{
    sv[0] = 0.0;
    for (Py_ssize_t j = 1; j < m; ++j) {
        const double dx = pt[3 * j] - pt[3 * j - 3], dy = pt[3 * j + 1] - pt[3 * j - 2];
        const double dz = pt[3 * j + 2] - pt[3 * j - 1];
        const double seg = sqrt((dx * dx + dy * dy) + dz * dz);
        sv[j] = j == 1 ? seg : sv[j - 1] + seg;
    }
    const double total = np_max(sv[m - 1], 1e-300);
    for (Py_ssize_t j = 0; j < m; ++j)
        sv[j] = s0 + sv[j] / total * fabric;
}

/* A span's samples ``pt`` (m, 3) from end A ``e0`` along ``dir`` (2,) and its fabric
 * coordinates ``sv`` (m,) from ``s0``, scaled to ``fabric``; ``g`` (2 m): numpy's exp
 * of ``z_arguments`` */
static void span_samples(const double *tt, Py_ssize_t m, double L, const double co[6],
                         const double *g, const double *e0, const double *dir, double s0,
                         double fabric, double *pt, double *sv)
{
    const double *f = g + m;
    for (Py_ssize_t j = 0; j < m; ++j) {
        const double t = tt[j] * L, u = t - 0.5 * L;
        double z = co[3] * g[j];
        z += co[4] * f[j];
        z += co[0] + u * (co[1] + co[2] * u);
        pt[3 * j] = e0[0] + t * dir[0];
        pt[3 * j + 1] = e0[1] + t * dir[1];
        pt[3 * j + 2] = e0[2] + z;
    }
    arc_coordinates(pt, m, s0, fabric, sv);
}

/* The all-tension fits of ``n`` spans under H (``tension_fit``, pinned ends ``fe`` (n, 2),
 * ``system`` as there, ``efit`` = exp(-k L) and ``kl`` = k L per span), then their ``m``
 * samples ``pts`` (n, m, 3) from end A of ``ends`` (n, 2, 3) along ``dir`` (n, 2) and
 * fabric coordinates ``s`` (n, m) from ``s0``, scaled to ``fabric``; z's exponentials by
 * numpy's loop over the scratch ``ex`` / ``eo`` (2 m n each), the coefficients into
 * ``coef`` (6 n), end slopes and shears (n, 2). */
static void fit_and_sample(Py_ssize_t n, Py_ssize_t m, const double *tt, const double *span,
                           const double *rise, const double *q, double EI, const double *H,
                           const double *sl, const unsigned char *fe, int system,
                           const double *efit, const double *kl, const double *ends,
                           const double *dir, const double *s0, const double *fabric,
                           double *coef, double *ex, double *eo, double *slopes,
                           double *shears, double *pts, double *s)
{
    for (Py_ssize_t i = 0; i < n; ++i) {
        tension_fit(span[i], rise[i], q[i], EI, H[i], sl[2 * i], sl[2 * i + 1], fe[2 * i],
                    fe[2 * i + 1], system, efit[i], coef + 6 * i, slopes + 2 * i,
                    shears + 2 * i);
        z_arguments(tt, m, span[i], coef[6 * i + 5], kl[i], ex + 2 * m * i);
    }
    np_loop(np_exp_fn, np_exp_data, ex, eo, 2 * m * n);
    for (Py_ssize_t i = 0; i < n; ++i)
        span_samples(tt, m, span[i], coef + 6 * i, eo + 2 * m * i, ends + 6 * i, dir + 2 * i,
                     s0[i], fabric[i], pts + 3 * m * i, s + m * i);
}

/* The span samples of a joint Newton's answer (``PlyModel._hang`` with the shape
 * ``PlyModel._shape`` would build), when every span is in tension there: the shapes
 * at H and the tilts (taut spans weightless chords at TAUT_H, as in ``_shape``), their
 * samples, fabric coordinates from each span's s0, end slopes and end shears. Returns
 * False, writing nothing the caller reads, where numpy would take another path
 * (``_ready_cables`` refusing, a span out of tension). */
static PyObject *py_tension_hang(PyObject *self, PyObject *args)
{
    enum { NI = 11, NO = 4 };
    PyObject *in[NI], *out[NO];
    double mg, EI;
    if (!PyArg_ParseTuple(args, "(OOOOOOOOOOO)(OOOO)dd", &in[0], &in[1], &in[2], &in[3],
                          &in[4], &in[5], &in[6], &in[7], &in[8], &in[9], &in[10], &out[0],
                          &out[1], &out[2], &out[3], &mg, &EI))
        return NULL;
    if (np_exp_fn == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "tension_hang: no loops (set_loops)");
        return NULL;
    }
    bufs_t b = {.got = 0};
    const double *ends, *span, *dir, *H, *tilt, *s0, *fabric, *tt;
    const long long *grip;
    const unsigned char *fixed, *taut;
    double *pts, *s_abs, *slopes, *shears;
    Py_ssize_t n, m, nt;
    int ok = take(&b, in[1], 'd', -1, 0, "span", &span, &n) &&
             take(&b, in[10], 'd', -1, 0, "t", &tt, &m) &&
             take(&b, in[4], 'd', -1, 0, "tilt", &tilt, &nt) &&
             take(&b, in[0], 'd', 6 * n, 0, "ends", &ends, NULL) &&
             take(&b, in[2], 'd', 2 * n, 0, "direction", &dir, NULL) &&
             take(&b, in[3], 'd', n, 0, "H", &H, NULL) &&
             take(&b, in[5], 'i', 2 * n, 0, "grip", &grip, NULL) &&
             take(&b, in[6], 'b', 2 * n, 0, "is_fixed", &fixed, NULL) &&
             take(&b, in[7], 'b', n, 0, "taut", &taut, NULL) &&
             take(&b, in[8], 'd', n, 0, "s0", &s0, NULL) &&
             take(&b, in[9], 'd', n, 0, "fabric", &fabric, NULL) &&
             take(&b, out[0], 'd', 3 * m * n, 1, "points", &pts, NULL) &&
             take(&b, out[1], 'd', m * n, 1, "s", &s_abs, NULL) &&
             take(&b, out[2], 'd', 2 * n, 1, "end_slopes", &slopes, NULL) &&
             take(&b, out[3], 'd', 2 * n, 1, "end_shears", &shears, NULL);
    if (ok && (m < 2 || nt % 2)) {
        PyErr_SetString(PyExc_ValueError, "tension_hang: inconsistent sizes");
        ok = 0;
    }
    ok = ok && indices_in(grip, 2 * n, 0, nt / 2, "grip");
    if (!ok) {
        release_all(&b);
        return NULL;
    }
    /* per span: rise, q, slopes (2), e = exp(-k L), its argument and k L, the
     * coefficients (6); z's exponentials' arguments and values (2 m each); the pinned
     * ends (2 bytes) */
    double *work = PyMem_Malloc((size_t)(n * (13 + 4 * m) + 1) * sizeof(double) + 2 * n);
    if (work == NULL) {
        release_all(&b);
        return PyErr_NoMemory();
    }
    double *rise = work, *q = rise + n, *sl = q + n, *efit = sl + 2 * n, *arg = efit + n;
    double *kl = arg + n, *coef = kl + n, *ex = coef + 6 * n, *eo = ex + 2 * m * n;
    unsigned char *fe = (unsigned char *)(eo + 2 * m * n);
    int handled = 1, system = 0;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < n && handled; ++i) {
        const double L = span[i];
        if (!(L > 0.0 && L < INFINITY)) /* _ready_cables: the general input handling */
            handled = 0;
        rise[i] = ends[6 * i + 5] - ends[6 * i + 2];
        q[i] = taut[i] ? 0.0 : mg * hypot(L, rise[i]) / np_max(L, 1e-12);
        for (int e = 0; e < 2; ++e) {
            const double *tg = tilt + 2 * grip[2 * i + e];
            sl[2 * i + e] = fixed[2 * i + e] ? 0.0 : tg[0] * dir[2 * i] + tg[1] * dir[2 * i + 1];
            fe[2 * i + e] = fixed[2 * i + e] | taut[i];
            system |= fe[2 * i + e];
        }
        const double a = 0.5 * L;
        if (!(H[i] / EI * (a * a) > SERIES_KA2)) /* out of tension: the general closed form */
            handled = 0;
        kl[i] = sqrt(H[i] / EI) * L;
        arg[i] = -kl[i];
    }
    if (handled) {
        np_loop(np_exp_fn, np_exp_data, arg, efit, n);
        fit_and_sample(n, m, tt, span, rise, q, EI, H, sl, fe, system, efit, kl, ends, dir,
                       s0, fabric, coef, ex, eo, slopes, shears, pts, s_abs);
    }
    Py_END_ALLOW_THREADS
    PyMem_Free(work);
    release_all(&b);
    return PyBool_FromLong(handled);
}

/* ``PlyModel._span_geometry``: each span's end points (its grippers' positions, or its
 * fixed points where pinned), fabric length (s1, or its cable's length where s1 is NaN,
 * minus s0), horizontal span, unit direction and rise, in numpy's arithmetic. */
static PyObject *py_span_geometry(PyObject *self, PyObject *args)
{
    PyObject *in[8], *out[5];
    if (!PyArg_ParseTuple(args, "(OOOOOOOO)(OOOOO)", &in[0], &in[1], &in[2], &in[3], &in[4],
                          &in[5], &in[6], &in[7], &out[0], &out[1], &out[2], &out[3],
                          &out[4]))
        return NULL;
    bufs_t b = {.got = 0};
    const double *fixed, *P, *s0, *s1, *lengths;
    const long long *grip, *cable;
    const unsigned char *is_fixed;
    double *ends, *fabric, *span, *dir, *rise;
    Py_ssize_t n, nP, nc;
    int ok = take(&b, in[4], 'd', -1, 0, "s0", &s0, &n) &&
             take(&b, in[3], 'd', -1, 0, "positions", &P, &nP) &&
             take(&b, in[7], 'd', -1, 0, "lengths", &lengths, &nc) &&
             take(&b, in[0], 'd', 6 * n, 0, "fixed", &fixed, NULL) &&
             take(&b, in[1], 'b', 2 * n, 0, "is_fixed", &is_fixed, NULL) &&
             take(&b, in[2], 'i', 2 * n, 0, "grip", &grip, NULL) &&
             take(&b, in[5], 'd', n, 0, "s1", &s1, NULL) &&
             take(&b, in[6], 'i', n, 0, "cable", &cable, NULL) &&
             take(&b, out[0], 'd', 6 * n, 1, "ends", &ends, NULL) &&
             take(&b, out[1], 'd', n, 1, "fabric", &fabric, NULL) &&
             take(&b, out[2], 'd', n, 1, "span", &span, NULL) &&
             take(&b, out[3], 'd', 2 * n, 1, "direction", &dir, NULL) &&
             take(&b, out[4], 'd', n, 1, "rise", &rise, NULL);
    const Py_ssize_t N = nP / 3;
    if (ok && nP % 3) {
        PyErr_SetString(PyExc_ValueError, "span_geometry: positions are not (N, 3)");
        ok = 0;
    }
    for (Py_ssize_t i = 0; ok && i < n; ++i) {
        for (int e = 0; e < 2; ++e)
            if (!is_fixed[2 * i + e] && (grip[2 * i + e] < -N || grip[2 * i + e] >= N)) {
                PyErr_SetString(PyExc_IndexError, "span_geometry: gripper index");
                ok = 0;
            }
        if (ok && isnan(s1[i]) && (cable[i] < -nc || cable[i] >= nc)) {
            PyErr_SetString(PyExc_IndexError, "span_geometry: cable index");
            ok = 0;
        }
    }
    if (!ok) {
        release_all(&b);
        return NULL;
    }
    for (Py_ssize_t i = 0; i < n; ++i) {
        double *en = ends + 6 * i;
        for (int e = 0; e < 2; ++e) {
            const double *src = fixed + 6 * i + 3 * e;
            if (!is_fixed[2 * i + e]) {
                long long g = grip[2 * i + e];
                src = P + 3 * (g < 0 ? g + N : g);
            }
            en[3 * e] = src[0], en[3 * e + 1] = src[1], en[3 * e + 2] = src[2];
        }
        long long c = cable[i];
        const double end_s = isnan(s1[i]) ? lengths[c < 0 ? c + nc : c] : s1[i];
        fabric[i] = end_s - s0[i];
        const double dx = en[3] - en[0], dy = en[4] - en[1];
        span[i] = sqrt(dx * dx + dy * dy);
        const double den = np_max(span[i], 1e-12);
        dir[2 * i] = dx / den, dir[2 * i + 1] = dy / den;
        rise[i] = en[5] - en[2];
    }
    release_all(&b);
    Py_RETURN_NONE;
}

/* ---- shapes of any regime from their coefficients: end values and samples ----
 *
 * ``CableShape._end_values`` (``_eval12_series / _compression / _tension``) and
 * ``CableShape.z`` (``dz(t, 0)``: ``_eval_*``) of shapes solved by the general closed
 * form (no all-tension fit), real, in numpy's arithmetic: the series regime's phi
 * functions by ``_horner_pair``'s Horner sums (the table of ``beam._SERIES_COEF``), the
 * other regimes' cos, sin and exp by numpy's loops. Then, for the samples, the points
 * and fabric coordinates as ``span_samples`` takes them and the end shears of
 * ``CableShape.end_shears``. */
typedef struct {
    const long long *regime;
    const double *span, *H, *EI, *q, *k, *A, *B, *c1, *c2, *P, *table;
    Py_ssize_t terms;
} gshape_t;

/* phi0..phi3 (and phi4) of ``_phis`` at u for lam */
static void phis_real(const gshape_t *g, double lam, double u, double ph[5])
{
    const double u2 = u * u, w = lam * u2, *t3 = g->table, *t4 = g->table + g->terms;
    double s3 = t3[g->terms - 1], s4 = t4[g->terms - 1]; /* coef[:, -1] * ones */
    for (Py_ssize_t i = g->terms - 2; i >= 0; --i) {
        s3 = s3 * w + t3[i];
        s4 = s4 * w + t4[i];
    }
    ph[3] = u2 * u * s3;
    ph[4] = u2 * u2 * s4;
    ph[2] = 0.5 * u2 + lam * ph[4];
    ph[1] = u + lam * ph[3];
    ph[0] = 1.0 + lam * ph[2];
}

/* the numpy-loop arguments a cable needs at the local x ``t`` (two per point: cos and
 * sin of k u in compression, exp(-k t) and exp(-k (L - t)) in tension, none in series) */
static void trig_arguments(const gshape_t *g, Py_ssize_t i, double t, double *x0, double *x1)
{
    const double k = g->k[i], L = g->span[i];
    if (g->regime[i] == 1) {
        *x0 = *x1 = k * (t - 0.5 * L);
    } else {
        *x0 = -k * t;
        *x1 = -k * (L - t);
    }
}

/* z', z'' (``_eval12_*``) of cable i at t, with v0, v1 numpy's values of its two
 * arguments (cos, sin or the two exponentials) */
static void eval12(const gshape_t *g, Py_ssize_t i, double t, double v0, double v1,
                   double *d1, double *d2)
{
    const double k = g->k[i], L = g->span[i], c1 = g->c1[i], c2 = g->c2[i];
    const double B = g->B[i], P = g->P[i];
    if (g->regime[i] == 0) {
        double ph[5];
        const double lam = g->H[i] / g->EI[i], p = g->q[i] / g->EI[i];
        phis_real(g, lam, t - 0.5 * L, ph);
        *d1 = B + c1 * ph[1] + c2 * ph[2] - p * ph[3];
        *d2 = c1 * ph[0] + c2 * ph[1] - p * ph[2];
        return;
    }
    const double u = t - 0.5 * L, poly1 = B + 2.0 * P * u, poly2 = 2.0 * P + 0.0 * u;
    if (g->regime[i] == 1) {
        const double hom1 = c2 * v0 + (-c1) * v1, hom2 = (-c1) * v0 + (-c2) * v1;
        *d1 = poly1 + k * hom1;
        *d2 = poly2 + k * k * hom2;
    } else { /* v0 = f = exp(-k t), v1 = g = exp(-k (L - t)) */
        *d1 = poly1 + k * (c2 * v1 + (-c1) * v0);
        *d2 = poly2 + k * k * (c2 * v1 + c1 * v0);
    }
}

/* z (``_eval_*``, order 0) of cable i at t, v0, v1 as for ``eval12`` */
static double eval0(const gshape_t *g, Py_ssize_t i, double t, double v0, double v1)
{
    const double L = g->span[i], c1 = g->c1[i], c2 = g->c2[i];
    const double A = g->A[i], B = g->B[i], P = g->P[i];
    if (g->regime[i] == 0) {
        double ph[5];
        const double a = 0.5 * L, lam = g->H[i] / g->EI[i], p = g->q[i] / g->EI[i];
        phis_real(g, lam, t - a, ph);
        return A + B * (t - a) + c1 * ph[2] + c2 * ph[3] - p * ph[4];
    }
    const double u = t - 0.5 * L, poly = A + u * (B + P * u);
    if (g->regime[i] == 1)
        return poly + (c1 * v0 + c2 * v1);
    return poly + (c2 * v1 + c1 * v0);
}

/* general_values(shape, ends_out[, samples]): shape = (regime, span, H, EI, q, k, A, B,
 * c1, c2, P, series table (2, terms)); ends_out (2, 2, n): z' and z'' at x = 0 and L
 * (``_end_values``' layout); samples, optional: (t (m,), ends (n, 2, 3), direction
 * (n, 2), s0, fabric, points (n, m, 3), s (n, m), end_shears (n, 2)) */
static PyObject *py_general_values(PyObject *self, PyObject *args)
{
    PyObject *sh, *o_end, *smp = NULL;
    if (!PyArg_ParseTuple(args, "O!O|O!", &PyTuple_Type, &sh, &o_end, &PyTuple_Type, &smp))
        return NULL;
    if (PyTuple_GET_SIZE(sh) != 12 || (smp != NULL && PyTuple_GET_SIZE(smp) != 8)) {
        PyErr_SetString(PyExc_ValueError, "general_values: 12 shape and 8 sample arrays");
        return NULL;
    }
    if (np_exp_fn == NULL || np_cos_fn == NULL || np_sin_fn == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "general_values: no loops (set_loops)");
        return NULL;
    }
    static const char *names[11] = {"span", "H", "EI", "q", "k", "A", "B", "c1", "c2", "P",
                                    "table"};
    bufs_t b = {.got = 0};
    gshape_t g;
    Py_ssize_t n, nt;
    const double **dst[10] = {&g.span, &g.H, &g.EI, &g.q, &g.k, &g.A, &g.B, &g.c1, &g.c2,
                              &g.P};
    double *endv;
    int ok = take(&b, PyTuple_GET_ITEM(sh, 0), 'i', -1, 0, "regime", &g.regime, &n);
    for (int j = 0; ok && j < 10; ++j)
        ok = take(&b, PyTuple_GET_ITEM(sh, j + 1), 'd', n, 0, names[j], dst[j], NULL);
    ok = ok && take(&b, PyTuple_GET_ITEM(sh, 11), 'd', -1, 0, "table", &g.table, &nt) &&
         take(&b, o_end, 'd', 4 * n, 1, "end_values", &endv, NULL);
    if (ok && (nt < 2 || nt % 2)) {
        PyErr_SetString(PyExc_ValueError, "general_values: table is not (2, terms)");
        ok = 0;
    }
    g.terms = nt / 2;
    for (Py_ssize_t i = 0; ok && i < n; ++i)
        if (g.regime[i] < 0 || g.regime[i] > 2) {
            PyErr_SetString(PyExc_ValueError, "general_values: regime is 0, 1 or 2");
            ok = 0;
        }
    const double *tt = NULL, *ends = NULL, *dir = NULL, *s0 = NULL, *fabric = NULL;
    double *pts = NULL, *s_out = NULL, *shears = NULL;
    Py_ssize_t m = 0;
    if (ok && smp != NULL)
        ok = take(&b, PyTuple_GET_ITEM(smp, 0), 'd', -1, 0, "t", &tt, &m) && m >= 2 &&
             take(&b, PyTuple_GET_ITEM(smp, 1), 'd', 6 * n, 0, "ends", &ends, NULL) &&
             take(&b, PyTuple_GET_ITEM(smp, 2), 'd', 2 * n, 0, "direction", &dir, NULL) &&
             take(&b, PyTuple_GET_ITEM(smp, 3), 'd', n, 0, "s0", &s0, NULL) &&
             take(&b, PyTuple_GET_ITEM(smp, 4), 'd', n, 0, "fabric", &fabric, NULL) &&
             take(&b, PyTuple_GET_ITEM(smp, 5), 'd', 3 * m * n, 1, "points", &pts, NULL) &&
             take(&b, PyTuple_GET_ITEM(smp, 6), 'd', m * n, 1, "s", &s_out, NULL) &&
             take(&b, PyTuple_GET_ITEM(smp, 7), 'd', 2 * n, 1, "end_shears", &shears, NULL);
    if (!ok) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "general_values: t needs 2 samples or more");
        release_all(&b);
        return NULL;
    }
    /* numpy-loop arguments: 2 per end (4 per cable), then 2 per sample (2 m per cable) */
    const Py_ssize_t per = 4 + 2 * m, total = n * per;
    double *work = PyMem_Malloc((size_t)(3 * total + 1) * sizeof(double));
    if (work == NULL) {
        release_all(&b);
        return PyErr_NoMemory();
    }
    double *x = work, *vc = x + total, *vs = vc + total; /* cos / exp and sin values */
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < n; ++i) {
        double *xi = x + per * i;
        const double L = g.span[i];
        trig_arguments(&g, i, L * 0.0, &xi[0], &xi[1]);
        trig_arguments(&g, i, L * 1.0, &xi[2], &xi[3]);
        for (Py_ssize_t j = 0; j < m; ++j)
            trig_arguments(&g, i, tt[j] * L, &xi[4 + 2 * j], &xi[5 + 2 * j]);
    }
    /* the exponentials (tension) and the cosines and sines (compression) of all of them,
     * each by numpy's loop; a cable reads the values its regime asks for */
    np_loop(np_exp_fn, np_exp_data, x, vc, total);
    np_loop(np_cos_fn, np_cos_data, x, vs, total);
    for (Py_ssize_t i = 0; i < n; ++i)
        if (g.regime[i] == 1)
            for (Py_ssize_t j = 0; j < per; j += 2)
                vc[per * i + j] = vs[per * i + j];
    np_loop(np_sin_fn, np_sin_data, x, vs, total);
    for (Py_ssize_t i = 0; i < n; ++i) {
        const double *c = vc + per * i, *sn = vs + per * i, L = g.span[i];
        const int comp = g.regime[i] == 1;
        double d1a, d2a, d1b, d2b;
        eval12(&g, i, L * 0.0, c[0], comp ? sn[1] : c[1], &d1a, &d2a);
        eval12(&g, i, L * 1.0, c[2], comp ? sn[3] : c[3], &d1b, &d2b);
        endv[i] = d1a, endv[n + i] = d1b, endv[2 * n + i] = d2a, endv[3 * n + i] = d2b;
        if (pts == NULL)
            continue;
        double *pt = pts + 3 * m * i, *sv = s_out + m * i;
        const double *e0 = ends + 6 * i;
        for (Py_ssize_t j = 0; j < m; ++j) {
            const double t = tt[j] * L;
            const double v1 = comp ? sn[5 + 2 * j] : c[5 + 2 * j];
            const double z = eval0(&g, i, t, c[4 + 2 * j], v1);
            pt[3 * j] = e0[0] + t * dir[2 * i];
            pt[3 * j + 1] = e0[1] + t * dir[2 * i + 1];
            pt[3 * j + 2] = e0[2] + z;
        }
        arc_coordinates(pt, m, s0[i], fabric[i], sv);
        double f_mid = g.H[i] * g.B[i];
        if (g.regime[i] == 0)
            f_mid = f_mid - g.EI[i] * g.c2[i];
        const double hw = 0.5 * g.q[i] * L;
        shears[2 * i] = hw - f_mid, shears[2 * i + 1] = hw + f_mid;
    }
    Py_END_ALLOW_THREADS
    PyMem_Free(work);
    release_all(&b);
    Py_RETURN_NONE;
}

/* general_shape(inputs, outputs, any_compression, rtol) -> ok: ``beam._solve``'s general
 * closed form for real cables whose regimes are given (``_regimes``): k, the end values
 * of each regime (``_ends_series / _compression / _tension``, numpy's cos, sin and exp by
 * its loops, the series by ``_phis``), P, the end system (``_end_system``: the critical
 * load test on every cable where some cable is in compression), A, B and the
 * coefficients (``_COEF``), numpy's expressions in its order. inputs: (regime, span,
 * rise, q, EI, H, slope0, slope1, free0, free1, series table); outputs: (k, A, B, c1, c2,
 * P). */
static PyObject *py_general_shape(PyObject *self, PyObject *args)
{
    PyObject *in, *outs;
    int any_comp;
    double rtol;
    if (!PyArg_ParseTuple(args, "O!O!pd", &PyTuple_Type, &in, &PyTuple_Type, &outs,
                          &any_comp, &rtol))
        return NULL;
    if (PyTuple_GET_SIZE(in) != 11 || PyTuple_GET_SIZE(outs) != 6) {
        PyErr_SetString(PyExc_ValueError, "general_shape: 11 input and 6 output arrays");
        return NULL;
    }
    if (np_exp_fn == NULL || np_cos_fn == NULL || np_sin_fn == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "general_shape: no loops (set_loops)");
        return NULL;
    }
    static const char *in_names[7] = {"span", "rise", "q", "EI", "H", "slope0", "slope1"};
    static const char *out_names[6] = {"k", "A", "B", "c1", "c2", "P"};
    bufs_t b = {.got = 0};
    const long long *regime;
    const double *v[7], *table;
    const unsigned char *f0, *f1;
    double *o[6];
    Py_ssize_t n, nt;
    int ok = take(&b, PyTuple_GET_ITEM(in, 0), 'i', -1, 0, "regime", &regime, &n);
    for (int j = 0; ok && j < 7; ++j)
        ok = take(&b, PyTuple_GET_ITEM(in, j + 1), 'd', n, 0, in_names[j], &v[j], NULL);
    ok = ok && take(&b, PyTuple_GET_ITEM(in, 8), 'b', n, 0, "free0", &f0, NULL) &&
         take(&b, PyTuple_GET_ITEM(in, 9), 'b', n, 0, "free1", &f1, NULL) &&
         take(&b, PyTuple_GET_ITEM(in, 10), 'd', -1, 0, "table", &table, &nt);
    for (int j = 0; ok && j < 6; ++j)
        ok = take(&b, PyTuple_GET_ITEM(outs, j), 'd', n, 1, out_names[j], &o[j], NULL);
    if (ok && (nt < 2 || nt % 2)) {
        PyErr_SetString(PyExc_ValueError, "general_shape: table is not (2, terms)");
        ok = 0;
    }
    for (Py_ssize_t i = 0; ok && i < n; ++i)
        if (regime[i] < 0 || regime[i] > 2) {
            PyErr_SetString(PyExc_ValueError, "general_shape: regime is 0, 1 or 2");
            ok = 0;
        }
    if (!ok) {
        release_all(&b);
        return NULL;
    }
    const double *span = v[0], *rise = v[1], *q = v[2], *EI = v[3], *H = v[4], *s0 = v[5];
    const double *s1 = v[6];
    double *k = o[0], *A = o[1], *B = o[2], *c1 = o[3], *c2 = o[4], *P = o[5];
    gshape_t g = {.table = table, .terms = nt / 2};
    double *work = PyMem_Malloc((size_t)(4 * n + 1) * sizeof(double));
    if (work == NULL) {
        release_all(&b);
        return PyErr_NoMemory();
    }
    double *x = work, *vc = x + n, *vs = vc + n, *ve = vs + n;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < n; ++i) {
        const double lam = H[i] / EI[i], a = 0.5 * span[i];
        k[i] = sqrt(lam < 0.0 ? -lam : lam);
        x[i] = regime[i] == 2 ? -2.0 * k[i] * a : k[i] * a;
    }
    np_loop(np_cos_fn, np_cos_data, x, vc, n);
    np_loop(np_sin_fn, np_sin_data, x, vs, n);
    np_loop(np_exp_fn, np_exp_data, x, ve, n);
    for (Py_ssize_t i = 0; i < n; ++i) {
        const double a = 0.5 * span[i], lam = H[i] / EI[i], kk = k[i];
        double E, E1, E2, O, Oh1, O2, r, r1, r2;
        if (regime[i] == 0) {
            double ph[5];
            const double p = q[i] / EI[i];
            phis_real(&g, lam, a, ph);
            const double ia2 = 1.0 / (a * a), ia3 = ia2 / a;
            E = ph[2] * ia2, E1 = ph[1] * ia2, E2 = ph[0] * ia2;
            O = ph[3] * ia3, Oh1 = (ph[2] - ph[3] / a) * ia3, O2 = ph[1] * ia3;
            r = -p * ph[4], r1 = -p * ph[3], r2 = -p * ph[2];
            P[i] = 0.0;
        } else {
            const double pp = q[i] / (2.0 * H[i]), k2 = kk * kk;
            if (regime[i] == 1) {
                const double c = vc[i], sn = vs[i];
                E = c, E1 = -kk * sn, E2 = -k2 * c;
                O = sn, Oh1 = kk * c - sn / a, O2 = -k2 * sn;
            } else {
                const double e = ve[i], ep = 0.5 * (1.0 + e), em = 0.5 * (1.0 - e);
                E = ep, E1 = kk * em, E2 = k2 * ep;
                O = em, Oh1 = kk * ep - em / a, O2 = k2 * em;
            }
            r = pp * a * a, r1 = 2.0 * pp * a, r2 = 2.0 * pp;
            P[i] = r2 * 0.5;
        }
        const double chord_slope = rise[i] / span[i];
        const double m00 = f0[i] ? E2 : -E1, m01 = f0[i] ? -O2 : Oh1;
        const double b0 = f0[i] ? -r2 : s0[i] + r1 - chord_slope;
        const double m10 = f1[i] ? E2 : E1, m11 = f1[i] ? O2 : Oh1;
        const double b1 = f1[i] ? -r2 : s1[i] - r1 - chord_slope;
        double det = m00 * m11 - m01 * m10;
        if (any_comp) {
            const double scale = np_max(fabs(m00), fabs(m01)) * np_max(fabs(m10), fabs(m11));
            if (!(fabs(det) > rtol * scale))
                det = NAN;
        }
        const double inv = 1.0 / det;
        const double C = (b0 * m11 - m01 * b1) * inv, D = (m00 * b1 - m10 * b0) * inv;
        A[i] = 0.5 * rise[i] - r - E * C;
        B[i] = (0.5 * rise[i] - O * D) / a;
        if (regime[i] == 0)
            c1[i] = C / (a * a), c2[i] = D / (a * a * a);
        else if (regime[i] == 1)
            c1[i] = C, c2[i] = D;
        else
            c1[i] = 0.5 * (C - D), c2[i] = 0.5 * (C + D);
    }
    Py_END_ALLOW_THREADS
    PyMem_Free(work);
    release_all(&b);
    Py_RETURN_NONE;
}

/* fit_samples((A, B, P, c1, c2, k, kl, span, t, ends, direction, s0, fabric), (points,
 * s)): ``PlyModel._hang``'s samples and fabric coordinates of an all-tension shape from
 * its own coefficients (``_tension_z``: numpy's exp by its loop), as ``span_samples``
 * takes them. */
static PyObject *py_fit_samples(PyObject *self, PyObject *args)
{
    PyObject *in, *outs;
    if (!PyArg_ParseTuple(args, "O!O!", &PyTuple_Type, &in, &PyTuple_Type, &outs))
        return NULL;
    if (PyTuple_GET_SIZE(in) != 13 || PyTuple_GET_SIZE(outs) != 2) {
        PyErr_SetString(PyExc_ValueError, "fit_samples: 13 input and 2 output arrays");
        return NULL;
    }
    if (np_exp_fn == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "fit_samples: no loops (set_loops)");
        return NULL;
    }
    static const char *names[8] = {"A", "B", "P", "c1", "c2", "k", "kl", "span"};
    bufs_t b = {.got = 0};
    const double *c[8], *tt, *ends, *dir, *s0, *fabric;
    double *pts, *sv;
    Py_ssize_t n, m;
    int ok = take(&b, PyTuple_GET_ITEM(in, 0), 'd', -1, 0, names[0], &c[0], &n);
    for (int j = 1; ok && j < 8; ++j)
        ok = take(&b, PyTuple_GET_ITEM(in, j), 'd', n, 0, names[j], &c[j], NULL);
    ok = ok && take(&b, PyTuple_GET_ITEM(in, 8), 'd', -1, 0, "t", &tt, &m) && m >= 2 &&
         take(&b, PyTuple_GET_ITEM(in, 9), 'd', 6 * n, 0, "ends", &ends, NULL) &&
         take(&b, PyTuple_GET_ITEM(in, 10), 'd', 2 * n, 0, "direction", &dir, NULL) &&
         take(&b, PyTuple_GET_ITEM(in, 11), 'd', n, 0, "s0", &s0, NULL) &&
         take(&b, PyTuple_GET_ITEM(in, 12), 'd', n, 0, "fabric", &fabric, NULL) &&
         take(&b, PyTuple_GET_ITEM(outs, 0), 'd', 3 * m * n, 1, "points", &pts, NULL) &&
         take(&b, PyTuple_GET_ITEM(outs, 1), 'd', m * n, 1, "s", &sv, NULL);
    if (!ok) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "fit_samples: t needs 2 samples or more");
        release_all(&b);
        return NULL;
    }
    double *work = PyMem_Malloc((size_t)(4 * m * n + 1) * sizeof(double));
    if (work == NULL) {
        release_all(&b);
        return PyErr_NoMemory();
    }
    double *ex = work, *eo = ex + 2 * m * n;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < n; ++i)
        z_arguments(tt, m, c[7][i], c[5][i], c[6][i], ex + 2 * m * i);
    np_loop(np_exp_fn, np_exp_data, ex, eo, 2 * m * n);
    for (Py_ssize_t i = 0; i < n; ++i) {
        const double co[6] = {c[0][i], c[1][i], c[2][i], c[3][i], c[4][i], c[5][i]};
        span_samples(tt, m, c[7][i], co, eo + 2 * m * i, ends + 6 * i, dir + 2 * i, s0[i],
                     fabric[i], pts + 3 * m * i, sv + m * i);
    }
    Py_END_ALLOW_THREADS
    PyMem_Free(work);
    release_all(&b);
    Py_RETURN_NONE;
}

/* ---- the diagonals' post-processing of one evaluation (Fig. 11) ----
 *
 * ``PlyModel._postprocess_diagonals`` from its span samples to the re-hung halves, when
 * the halves' length solve takes ``beam.solve_length``'s warm path (every half slack, its
 * guess on branch 1, the lean Newton converged in tension): the midpoints of both
 * diagonals (``_points_at``), the lower diagonal's two halves (ends, grippers, pinned
 * ends, fabric, end slopes), ``_solve_spans`` (``_solve_length_warm``, the Newton by
 * ``newton_loop``, ``_fit_tension``), the samples (``_tension_z``), their fabric
 * coordinates (``_arc_coordinates``), end slopes and end shears: numpy's operations in
 * its order, np.exp and np.log by numpy's loops. Returns False, writing nothing the
 * caller reads, where numpy would leave the warm path (the caller then runs the numpy
 * code, which takes the general one). */
static PyObject *py_diagonal_halves(PyObject *self, PyObject *args)
{
    enum { NI = 12, NO = 14 };
    PyObject *in[NI], *out[NO];
    double mg, EI, kl2[3];
    if (!PyArg_ParseTuple(args, "(OOOOOOOOOOOO)(OOOOOOOOOOOOOO)ddddd", &in[0], &in[1],
                          &in[2], &in[3], &in[4], &in[5], &in[6], &in[7], &in[8], &in[9],
                          &in[10], &in[11], &out[0], &out[1], &out[2], &out[3], &out[4],
                          &out[5], &out[6], &out[7], &out[8], &out[9], &out[10], &out[11],
                          &out[12], &out[13], &mg, &EI, &kl2[0], &kl2[1], &kl2[2]))
        return NULL;
    if (np_exp_fn == NULL || np_log_fn == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "diagonal_halves: no loops (set_loops)");
        return NULL;
    }
    bufs_t b = {.got = 0};
    const double *pts, *s_abs, *fabric, *P, *tilt, *guess, *tt;
    const long long *i02, *i13, *grip, *cable;
    const unsigned char *fixed;
    long long *lo_out, *hgrip, *hcable;
    unsigned char *hfixed;
    double *mid, *ends, *half, *hs0, *hs1, *H, *hp, *hs, *slopes_out, *shears;
    Py_ssize_t n_s, m, n_c, nP, nt;
    int ok = take(&b, in[2], 'd', -1, 0, "fabric", &fabric, &n_s) &&
             take(&b, in[11], 'd', -1, 0, "t", &tt, &m) &&
             take(&b, in[3], 'i', -1, 0, "i02", &i02, &n_c) &&
             take(&b, in[5], 'd', -1, 0, "P", &P, &nP) &&
             take(&b, in[6], 'd', -1, 0, "tilt", &tilt, &nt) && m >= 2 &&
             take(&b, in[0], 'd', n_s * m * 3, 0, "points", &pts, NULL) &&
             take(&b, in[1], 'd', n_s * m, 0, "s", &s_abs, NULL) &&
             take(&b, in[4], 'i', n_c, 0, "i13", &i13, NULL) &&
             take(&b, in[7], 'i', 2 * n_s, 0, "grip", &grip, NULL) &&
             take(&b, in[8], 'b', 2 * n_s, 0, "is_fixed", &fixed, NULL) &&
             take(&b, in[9], 'i', n_s, 0, "cable", &cable, NULL) &&
             take(&b, in[10], 'd', 2 * n_c, 0, "guess", &guess, NULL);
    const Py_ssize_t n_add = 2 * n_c, N = nP / 3;
    ok = ok && take(&b, out[0], 'i', n_c, 1, "lo", &lo_out, NULL) &&
         take(&b, out[1], 'd', 3 * n_c, 1, "mid", &mid, NULL) &&
         take(&b, out[2], 'd', 6 * n_add, 1, "ends", &ends, NULL) &&
         take(&b, out[3], 'i', 2 * n_add, 1, "grip", &hgrip, NULL) &&
         take(&b, out[4], 'b', 2 * n_add, 1, "fixed", &hfixed, NULL) &&
         take(&b, out[5], 'i', n_add, 1, "cable", &hcable, NULL) &&
         take(&b, out[6], 'd', n_add, 1, "fabric", &half, NULL) &&
         take(&b, out[7], 'd', n_add, 1, "s0", &hs0, NULL) &&
         take(&b, out[8], 'd', n_add, 1, "s1", &hs1, NULL) &&
         take(&b, out[9], 'd', n_add, 1, "H", &H, NULL) &&
         take(&b, out[10], 'd', n_add * m * 3, 1, "points", &hp, NULL) &&
         take(&b, out[11], 'd', n_add * m, 1, "s", &hs, NULL) &&
         take(&b, out[12], 'd', 2 * n_add, 1, "end_slopes", &slopes_out, NULL) &&
         take(&b, out[13], 'd', 2 * n_add, 1, "end_shears", &shears, NULL);
    if (ok && (m < 2 || nt != 2 * N || nP != 3 * N)) {
        PyErr_SetString(PyExc_ValueError, "diagonal_halves: inconsistent sizes");
        ok = 0;
    }
    ok = ok && indices_in(i02, n_c, 0, n_s, "i02") && indices_in(i13, n_c, 0, n_s, "i13");
    if (ok)
        for (Py_ssize_t c = 0; c < n_c && ok; ++c)
            for (int e = 0; e < 2; ++e) {
                long long g0 = grip[2 * i02[c] + e], g1 = grip[2 * i13[c] + e];
                if (g0 < -N || g0 >= N || g1 < -N || g1 >= N) {
                    PyErr_SetString(PyExc_IndexError, "diagonal_halves: gripper index");
                    ok = 0;
                    break;
                }
            }
    if (!ok) {
        release_all(&b);
        return NULL;
    }
    /* per half: span, rise, q, chord, pole, w, w_lo, scratch, k L, exp(-k L) (n_add
     * each), direction and end slopes (2 n_add each), the shape coefficients (6 n_add),
     * both diagonals' midpoints (3 n_add), z's exponentials' arguments and values (2 m
     * n_add each) */
    const Py_ssize_t nw = n_add * (10 + 4 + 6 + 3 + 4 * m);
    double *work = PyMem_Malloc((size_t)(nw > 0 ? nw : 1) * sizeof(double));
    if (work == NULL) {
        release_all(&b);
        return PyErr_NoMemory();
    }
    double *span = work, *rise = span + n_add, *q = rise + n_add, *chord = q + n_add;
    double *pole = chord + n_add, *w = pole + n_add, *w_lo = w + n_add, *tmp = w_lo + n_add;
    double *kl = tmp + n_add, *efit = kl + n_add, *dir = efit + n_add, *sl = dir + 2 * n_add;
    double *coef = sl + 2 * n_add, *mids = coef + 6 * n_add, *ex = mids + 3 * n_add;
    double *eo = ex + 2 * m * n_add;
    int handled = 1;
    Py_BEGIN_ALLOW_THREADS
    /* _points_at of both diagonals of every cell at half their fabric */
    for (Py_ssize_t r = 0; r < 2 * n_c; ++r) {
        long long sp = r < n_c ? i02[r] : i13[r - n_c];
        const double *pp = pts + sp * m * 3, *ss = s_abs + sp * m, base = ss[0];
        double target = 0.5 * fabric[sp];
        Py_ssize_t cnt = 0;
        for (Py_ssize_t j = 0; j < m; ++j)
            cnt += (ss[j] - base) <= target;
        Py_ssize_t j = cnt - 1 < 0 ? 0 : (cnt - 1 > m - 2 ? m - 2 : cnt - 1);
        double x0 = ss[j] - base, x1 = ss[j + 1] - base;
        double first = ss[0] - base, last = ss[m - 1] - base;
        for (int c = 0; c < 3; ++c) {
            double f0 = pp[3 * j + c], f1 = pp[3 * (j + 1) + c];
            double v = (f1 - f0) / (x1 - x0) * (target - x0) + f0;
            if (target == x0)
                v = f0;
            if (target <= first)
                v = pp[c];
            if (target >= last)
                v = pp[3 * (m - 1) + c];
            mids[3 * r + c] = v;
        }
    }
    /* the lower diagonal of each cell, as two halves from its grippers to the midpoint
     * of the higher one */
    for (Py_ssize_t c = 0; c < n_c; ++c) {
        int first = mids[3 * c + 2] >= mids[3 * (n_c + c) + 2];
        long long lo = first ? i13[c] : i02[c];
        const double *mm = mids + 3 * (first ? c : n_c + c);
        long long a = grip[2 * lo], bb = grip[2 * lo + 1];
        long long ia = a < 0 ? a + N : a, ib = bb < 0 ? bb + N : bb;
        double L = fabric[lo], hL = 0.5 * L;
        lo_out[c] = lo;
        for (int k = 0; k < 3; ++k) {
            mid[3 * c + k] = mm[k];
            ends[12 * c + k] = P[3 * ia + k];     /* half 0, end A: gripper a */
            ends[12 * c + 3 + k] = mm[k];         /* half 0, end B: the midpoint */
            ends[12 * c + 6 + k] = mm[k];         /* half 1, end A: the midpoint */
            ends[12 * c + 9 + k] = P[3 * ib + k]; /* half 1, end B: gripper b */
        }
        hgrip[4 * c] = a, hgrip[4 * c + 1] = -1, hgrip[4 * c + 2] = -1, hgrip[4 * c + 3] = bb;
        hfixed[4 * c] = fixed[2 * lo], hfixed[4 * c + 1] = 1;
        hfixed[4 * c + 2] = 1, hfixed[4 * c + 3] = fixed[2 * lo + 1];
        hcable[2 * c] = hcable[2 * c + 1] = cable[lo];
        half[2 * c] = half[2 * c + 1] = hL;
        hs0[2 * c] = 0.0, hs0[2 * c + 1] = hL;
        hs1[2 * c] = hL, hs1[2 * c + 1] = L;
        for (int h = 0; h < 2; ++h) {
            Py_ssize_t i = 2 * c + h;
            const double *e0 = ends + 6 * i, *e1 = e0 + 3;
            double dx = e1[0] - e0[0], dy = e1[1] - e0[1];
            span[i] = sqrt(dx * dx + dy * dy);
            double den = np_max(span[i], 1e-12);
            dir[2 * i] = dx / den, dir[2 * i + 1] = dy / den;
            rise[i] = e1[2] - e0[2];
            const double *tg = tilt + 2 * (h == 0 ? ia : ib);
            double s = tg[0] * dir[2 * i] + tg[1] * dir[2 * i + 1];
            sl[2 * i] = h == 0 ? s : 0.0;
            sl[2 * i + 1] = h == 0 ? 0.0 : s;
        }
    }
    /* _solve_spans -> solve_length's checks and _solve_length_warm */
    for (Py_ssize_t i = 0; i < n_add && handled; ++i) {
        q[i] = mg * sqrt(span[i] * span[i] + rise[i] * rise[i]) / np_max(span[i], 1e-12);
        if (!(span[i] > 0.0 && span[i] < INFINITY && half[i] > 0.0 && half[i] < INFINITY))
            handled = 0; /* _ready_cables: the general input handling */
    }
    for (Py_ssize_t i = 0; i < n_add && handled; ++i) {
        chord[i] = hypot(span[i], rise[i]);
        if (chord[i] >= half[i] * (1.0 - LENGTH_RTOL)) /* a taut half */
            handled = 0;
    }
    for (Py_ssize_t i = 0; i < n_add && handled; ++i)
        if (!(guess[i] < TAUT_GUESS))
            handled = 0;
    if (handled) {
        for (Py_ssize_t i = 0; i < n_add; ++i) {
            int n_fixed = !hfixed[2 * i] + !hfixed[2 * i + 1];
            pole[i] = -kl2[n_fixed] * (EI / (span[i] * span[i]));
            tmp[i] = fabs(pole[i]) * BRANCH_MARGIN;
        }
        np_loop(np_log_fn, np_log_data, tmp, w_lo, n_add);
        for (Py_ssize_t i = 0; i < n_add; ++i) {
            tmp[i] = guess[i] - pole[i];
            if (!(tmp[i] > 0.0))
                handled = 0;
        }
    }
    if (handled) {
        np_loop(np_log_fn, np_log_data, tmp, w, n_add);
        for (Py_ssize_t i = 0; i < n_add; ++i)
            if (!(w[i] - w_lo[i] > 0.0))
                handled = 0;
    }
    for (Py_ssize_t i = 0; i < n_add && handled; ++i) {
        w[i] = np_max(w[i], w_lo[i] + 1e-3);
        double lo_i = w_lo[i], hi_i = INFINITY;
        unsigned char ok_i = 1;
        long long its;
        newton_loop(span[i], rise[i], q[i], EI, half[i], sl[2 * i], sl[2 * i + 1],
                    hfixed[2 * i], hfixed[2 * i + 1], chord[i], half[i] - chord[i], pole[i],
                    &w[i], &lo_i, &hi_i, &ok_i, &H[i], &its, WARM_NEWTON, 0,
                    LENGTH_SOLVE_RTOL);
        if (!ok_i)
            handled = 0; /* _WARM_NEWTON steps, LENGTH_SOLVE_RTOL */
    }
    for (Py_ssize_t i = 0; i < n_add && handled; ++i) {
        double a = 0.5 * span[i];
        if (!(H[i] / EI * (a * a) > SERIES_KA2)) /* out of tension */
            handled = 0;
    }
    if (handled) { /* _fit_tension and _tension_shape's coefficients */
        int any_free = 0;
        for (Py_ssize_t i = 0; i < 2 * n_add; ++i)
            any_free |= hfixed[i];
        for (Py_ssize_t i = 0; i < n_add; ++i) {
            kl[i] = sqrt(H[i] / EI) * span[i];
            tmp[i] = -kl[i];
        }
        np_loop(np_exp_fn, np_exp_data, tmp, efit, n_add);
        fit_and_sample(n_add, m, tt, span, rise, q, EI, H, sl, hfixed, any_free, efit, kl,
                       ends, dir, hs0, half, coef, ex, eo, slopes_out, shears, hp, hs);
    }
    Py_END_ALLOW_THREADS
    PyMem_Free(work);
    release_all(&b);
    return PyBool_FromLong(handled);
}

static PyMethodDef methods[] = {
    {"set_loops", py_set_loops, METH_VARARGS,
     "set_loops(exp, exp_data, log, log_data)\n\nThe addresses of numpy's own float64 inner "
     "loops of np.exp and np.log and their data pointers (ply_model reads them from the "
     "ufuncs and checks their answers), which diagonal_halves calls."},
    {"numpy_loop", py_numpy_loop, METH_VARARGS,
     "numpy_loop(which, x, out)\n\nout = exp(x) (which 0) or log(x) (1) by the loops of "
     "set_loops (their check)."},
    {"fit_samples", py_fit_samples, METH_VARARGS,
     "fit_samples((A, B, P, c1, c2, k, kl, span, t, ends, direction, s0, fabric), (points, "
     "s))\n\nPlyModel._hang's samples and fabric coordinates of all-tension shapes from "
     "their coefficients (_tension_z, numpy's exp)."},
    {"general_shape", py_general_shape, METH_VARARGS,
     "general_shape(inputs, outputs, any_compression, rtol)\n\nbeam._solve's general closed "
     "form of real cables of given regimes: inputs (regime, span, rise, q, EI, H, slope0, "
     "slope1, free0, free1, series table), outputs (k, A, B, c1, c2, P) written."},
    {"general_values", py_general_values, METH_VARARGS,
     "general_values(shape, end_values[, samples])\n\nCableShape._end_values (into "
     "end_values (2, 2, n)) of real shapes solved by the general closed form, and with "
     "samples (t, ends, direction, s0, fabric, points, s, end_shears) PlyModel._hang's "
     "samples, fabric coordinates and end shears of them. shape: (regime, span, H, EI, q, "
     "k, A, B, c1, c2, P, series table)."},
    {"span_geometry", py_span_geometry, METH_VARARGS,
     "span_geometry((fixed, is_fixed, grip, positions, s0, s1, cable, lengths), (ends, "
     "fabric, span, direction, rise))\n\nPlyModel._span_geometry: the spans' end points "
     "[m], fabric lengths [m], horizontal spans [m], unit directions and rises [m]."},
    {"tension_hang", py_tension_hang, METH_VARARGS,
     "tension_hang(inputs, outputs, mg, EI) -> handled\n\nPlyModel._hang's span samples "
     "of a joint Newton's answer when every span is in tension: inputs (ends, span, "
     "direction, H, tilt, slope grip, is_fixed, taut, s0, fabric, t), outputs (points, s, "
     "end_slopes, end_shears) written; False (nothing read) where numpy takes another "
     "path."},
    {"diagonal_halves", py_diagonal_halves, METH_VARARGS,
     "diagonal_halves(inputs, outputs, mg, EI, kl2_0, kl2_1, kl2_2) -> handled\n\n"
     "PlyModel._postprocess_diagonals after the span samples, where the halves' length "
     "solve takes solve_length's warm path: inputs (points, s, fabric, i02, i13, P, tilt, "
     "grip, is_fixed, cable, guess, t), outputs (lo, mid, ends, grip, fixed, cable, "
     "fabric, s0, s1, H, points, s, end_slopes, end_shears) written; False (nothing read) "
     "where numpy leaves the warm path."},
    {"set_dgesv", py_set_dgesv, METH_VARARGS,
     "set_dgesv(address)\n\nThe address of the ILP64 LAPACK dgesv joint_solve calls (numpy's "
     "own: ply_model finds it in numpy's bundled OpenBLAS and checks its answers)."},
    {"joint_solve", py_joint_solve, METH_VARARGS,
     "joint_solve(fixed_r, fixed_j, fixed_u, EI, scale, B, m, nc, N1, max_slope, "
     "max_log_step, max_tilt_step, accept_step, newton, tol_m, H, tilt, alive, done, "
     "went_over, held) -> (not finite, H far, tilt far, over, singular, released)\n\n"
     "The joint Newton of PlyModel._solve_joint, whole, held grippers (local columns "
     "held) included (joint_residual, the "
     "convergence test, joint_jacobian, each copy's solve by numpy's dgesv (set_dgesv), "
     "joint_update, up to newton steps): H, tilt, alive, done and went_over updated in "
     "place."},
    {"joint_update", py_joint_update, METH_VARARGS,
     "joint_update(step, act, alive, H, pole, span, slack, fresh, all_grips, free_grips, "
     "H_new, tilt_new, went_over, small, m, n1, nc, N1, EI, max_slope, max_log_step, "
     "max_tilt_step, accept_step) -> (moving, H_far, tilt_far, over)\n\nThe step after "
     "the joint Newton's stacked solve (PlyModel._solve_joint): alive, H_new, tilt_new, "
     "went_over and small updated in place."},
    {"joint_residual", py_joint_residual, METH_VARARGS,
     "joint_residual(fixed, EI, scale, B, m, H, tilt, slopes, length, moments, "
     "sensitivities, r_len, over_chord, R, bad, rel)\n\nOne step of the ply model's "
     "joint Newton (PlyModel._solve_joint): end slopes, joint_values, the stacked "
     "residual R (B*m,) with the one-span rows, per copy whether a value is not finite "
     "(bad) and the largest |length - fabric| / fabric (rel). fixed: the 21 arrays of "
     "the call (span .. one_grip, ply_model._JointKernel)."},
    {"joint_jacobian", py_joint_jacobian, METH_VARARGS,
     "joint_jacobian(fixed, scale, B, m, n1, H, over_chord, sensitivities, J)\n\nThe "
     "stacked Jacobian J (B*m*m,) of joint_residual's step: the sensitivities scaled to "
     "the log variables in place, scattered, the one-span rows, the empty tilt rows. "
     "fixed: the 12 arrays (pole .. one_span, ply_model._JointKernel)."},
    {"joint_values", py_joint_values, METH_VARARGS,
     "joint_values(span, rise, q, EI, H, slope0, slope1, free0, free1, length, moments, "
     "sensitivities)\n\nArc length [m] (n,), end moments [N m] (n, 2) and their "
     "derivatives (9, n) by H, slope0, slope1 (ShapeSensitivities order) of n cables into "
     "the last three float64 arrays."},
    {"newton_loop", py_newton_loop, METH_VARARGS,
     "newton_loop(span, rise, q, EI, fabric, slope0, slope1, free0, free1, chord, excess, "
     "pole, w, w_lo, w_hi, ok, H, its, max_iter, give_up_low, rtol) -> gave_up\n\n"
     "beam._newton_loop per cable: w, w_lo, w_hi (float64) and ok (bool) updated in place, "
     "H [N] and its (int64) written; True when give_up_low (1) stopped it, or (2) would "
     "have stopped it (the loop then runs as with 0)."},
    {"length_and_derivative", py_length_and_derivative, METH_VARARGS,
     "length_and_derivative(span, rise, q, EI, H, slope0, slope1, free0, free1, length, "
     "dlength)\n\nArc length [m] and d length / dH [m/N] of n cables into the last two "
     "(n,) float64 arrays; the others are C-contiguous (n,) float64, free0/free1 bool."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_cbeam",
    "Compiled kernel of the cable model (beam.py): lengths, end moments, derivatives.", -1,
    methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__cbeam(void)
{
    init_tables();
    return PyModule_Create(&module);
}
