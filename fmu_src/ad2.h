/* Second-order forward-mode automatic differentiation: the scalar type of the
 * third compiled copy of the model (ltcar_model.c), used for exact second
 * directional derivatives (ltcar_fmi2GetSecondDirectionalDerivative).
 *
 * A number is a truncated Taylor expansion in AD2_N parameters p:
 *     value v, gradient g[a] = dv/dp_a, Hessian h[(a,b)] = d2v/dp_a dp_b (a <= b),
 * the Hessian packed by rows of its upper triangle: (0,0), (0,1), ..., (0,N-1),
 * (1,1), (1,2), ... (AD2_PAIR gives the position). It is the multi-directional
 * form of hyper-dual numbers (value, d1, d2, d12): with the seeds of two
 * directions in g[0], g[1], h[(0,1)] is the hyper-dual d12 part. One evaluation
 * gives all AD2_N (AD2_N + 1) / 2 second derivatives at once, and the
 * transcendental functions are called once for all of them.
 *
 * Every operation applies the second-order chain rule: for r = phi(a),
 *     r' = phi' a',   r'' = phi' a'' + phi'' a' a'^T,
 * and for r = phi(a, b)
 *     r' = fa a' + fb b',  r'' = fa a'' + fb b'' + faa a' a'^T + fab (a' b'^T + b' a'^T) + fbb b' b'^T.
 * The seeds of the inputs may carry their own second derivatives (a point that
 * is itself a function of p), so that evaluations compose.
 *
 * Sparsity: a number depends on a range [lo, hi) of the parameters (lo = hi: a
 * constant); only the derivatives inside the range are stored and computed, the
 * others are zero by definition and their memory is never read. With unit seeds
 * (derivatives with respect to the model's own variables) most intermediate
 * quantities depend on a few variables only.
 *
 * Cost: a number is ~460 bytes, so the operations are macros that pass their
 * operands by address (the member array s of a struct returned by a function
 * is an object of temporary lifetime, C11 6.2.4p8), not by value; each result
 * is written once. Use the accessors below outside the operations.
 */
#ifndef LTCAR_AD2_H
#define LTCAR_AD2_H

#include <math.h>
#include <string.h>

#define AD2_N 9                              /* parameters: the model's 6 states and 3 inputs */
#define AD2_NH (AD2_N * (AD2_N + 1) / 2)     /* packed second derivatives */
/* position of (a, b), a <= b < n, in a packed upper triangle of an n x n matrix */
#define AD2_PAIR(n, a, b) ((a) * (2 * (n) - (a) + 1) / 2 + (b) - (a))

/* layout of s: value, range, gradient, packed Hessian */
enum { AD2_V = 0, AD2_LO = 1, AD2_HI = 2, AD2_G = 3, AD2_H = 3 + AD2_N, AD2_SIZE = 3 + AD2_N + AD2_NH };
typedef struct {
    double s[AD2_SIZE];
} ad2;

/* ------------------------------------------------------------ accessors */

static inline double ad2_value(const ad2 *a) { return a->s[AD2_V]; }
/* d a / d p_i and d2 a / d p_i d p_j (either order) */
static inline double ad2_grad(const ad2 *a, int i)
{
    return (i >= (int)a->s[AD2_LO] && i < (int)a->s[AD2_HI]) ? a->s[AD2_G + i] : 0.0;
}
static inline double ad2_hess(const ad2 *a, int i, int j)
{
    if (j < i) { int t = i; i = j; j = t; }
    return (i >= (int)a->s[AD2_LO] && j < (int)a->s[AD2_HI]) ? a->s[AD2_H + AD2_PAIR(AD2_N, i, j)] : 0.0;
}

/* An independent variable at value v with every derivative stored and zero, for seeding: set them
 * with ad2_seed_grad / ad2_seed_hess, then call ad2_set_range. */
static inline ad2 ad2_variable(double v)
{
    ad2 r;
    memset(&r, 0, sizeof r);
    r.s[AD2_V] = v;
    r.s[AD2_HI] = AD2_N;
    return r;
}
static inline void ad2_seed_grad(ad2 *a, int i, double d) { a->s[AD2_G + i] = d; }
static inline void ad2_seed_hess(ad2 *a, int i, int j, double d) { a->s[AD2_H + AD2_PAIR(AD2_N, i, j)] = d; }

/* shrinks the range of a fully stored number to its non-zero derivatives */
static inline void ad2_set_range(ad2 *a)
{
    int lo = AD2_N, hi = 0;
    for (int i = 0, k = 0; i < AD2_N; i++) {
        int nz = a->s[AD2_G + i] != 0.0;
        for (int j = i; j < AD2_N; j++, k++)
            if (a->s[AD2_H + k] != 0.0) {
                nz = 1;
                if (j + 1 > hi) hi = j + 1;
            }
        if (nz) {
            if (i < lo) lo = i;
            if (i + 1 > hi) hi = i + 1;
        }
    }
    a->s[AD2_LO] = lo < hi ? lo : 0;
    a->s[AD2_HI] = lo < hi ? hi : 0;
}

/* ------------------------------------------------------------ the two chain rules */

static inline ad2 ad2_const(double v)
{
    ad2 r;
    r.s[AD2_V] = v;
    r.s[AD2_LO] = r.s[AD2_HI] = 0.0;
    return r;
}

/* r = phi(a) given phi(a.v), phi'(a.v), phi''(a.v) */
static inline void ad2_unary_to(ad2 *rp, const double *a, double f, double f1, double f2)
{
#define r (*rp)
    const int lo = (int)a[AD2_LO], hi = (int)a[AD2_HI];
    r.s[AD2_V] = f;
    r.s[AD2_LO] = a[AD2_LO];
    r.s[AD2_HI] = a[AD2_HI];
    for (int i = lo; i < hi; i++) {
        const int q0 = AD2_H + AD2_PAIR(AD2_N, i, i) - i; /* s[q0 + j] is h(i, j) */
        const double ci = f2 * a[AD2_G + i];
        r.s[AD2_G + i] = f1 * a[AD2_G + i];
        for (int j = i; j < hi; j++) r.s[q0 + j] = f1 * a[q0 + j] + ci * a[AD2_G + j];
    }
#undef r
}
static inline ad2 ad2_unary_p(const double *a, double f, double f1, double f2)
{
    ad2 r;
    ad2_unary_to(&r, a, f, f1, f2);
    return r;
}

/* r = phi(a, b) given phi, its first (fa, fb) and second (faa, fab, fbb) partial derivatives */
static inline void ad2_binary_to(ad2 *rp, const double *a, const double *b, double f, double fa, double fb, double faa,
                          double fab, double fbb)
{
#define r (*rp)
    int la = (int)a[AD2_LO], ha = (int)a[AD2_HI], lb = (int)b[AD2_LO], hb = (int)b[AD2_HI];
    /* an operand whose derivatives have zero coefficients does not enter (e.g. 0 * b, 0 / b): results
     * that are constants stay constants, and ranges stay small (the zeros of the mass matrix) */
    const int a_enters = la < ha && (fa != 0.0 || faa != 0.0 || (fab != 0.0 && lb < hb));
    const int b_enters = lb < hb && (fb != 0.0 || fbb != 0.0 || (fab != 0.0 && la < ha));
    if (!a_enters) la = ha = 0;
    if (!b_enters) lb = hb = 0;
    int lo, hi;
    if (la == ha) { lo = lb; hi = hb; }
    else if (lb == hb) { lo = la; hi = ha; }
    else { lo = la < lb ? la : lb; hi = ha > hb ? ha : hb; }
    double ga[AD2_N], gb[AD2_N]; /* the gradients over [lo, hi) */
    for (int i = lo; i < hi; i++) {
        ga[i] = (i >= la && i < ha) ? a[AD2_G + i] : 0.0;
        gb[i] = (i >= lb && i < hb) ? b[AD2_G + i] : 0.0;
    }
    r.s[AD2_V] = f;
    r.s[AD2_LO] = lo;
    r.s[AD2_HI] = hi;
    for (int i = lo; i < hi; i++) {
        const int q0 = AD2_H + AD2_PAIR(AD2_N, i, i) - i; /* s[q0 + j] is h(i, j) */
        const double ca = faa * ga[i] + fab * gb[i], cb = fab * ga[i] + fbb * gb[i];
        r.s[AD2_G + i] = fa * ga[i] + fb * gb[i];
        const int ja = i >= la && i < ha ? ha : i, jb = i >= lb && i < hb ? hb : i; /* a'', b'' stored up to */
        for (int j = i; j < hi; j++) {
            double v = ca * ga[j] + cb * gb[j];
            if (j < ja) v += fa * a[q0 + j];
            if (j < jb) v += fb * b[q0 + j];
            r.s[q0 + j] = v;
        }
    }
#undef r
}
static inline ad2 ad2_binary_p(const double *a, const double *b, double f, double fa, double fb, double faa,
                               double fab, double fbb)
{
    ad2 r;
    ad2_binary_to(&r, a, b, f, fa, fb, faa, fab, fbb);
    return r;
}

/* ------------------------------------------------------------ the operations of the model */

static inline ad2 ad2_add_p(const double *a, const double *b)
{
    return ad2_binary_p(a, b, a[AD2_V] + b[AD2_V], 1.0, 1.0, 0.0, 0.0, 0.0);
}
static inline ad2 ad2_sub_p(const double *a, const double *b)
{
    return ad2_binary_p(a, b, a[AD2_V] - b[AD2_V], 1.0, -1.0, 0.0, 0.0, 0.0);
}
static inline ad2 ad2_scale_p(double s, const double *a) { return ad2_unary_p(a, s * a[AD2_V], s, 0.0); }
static inline ad2 ad2_neg_p(const double *a) { return ad2_unary_p(a, -a[AD2_V], -1.0, 0.0); }
static inline ad2 ad2_addc_p(const double *a, double c)
{
    ad2 r;
    const int hi = (int)a[AD2_HI];
    memcpy(r.s, a, sizeof(double) * (hi > 0 ? AD2_SIZE : AD2_G));
    r.s[AD2_V] += c;
    return r;
}
/* (a b)'' = a'' b + a b'' + a' b'^T + b' a'^T */
static inline ad2 ad2_mul_p(const double *a, const double *b)
{
    return ad2_binary_p(a, b, a[AD2_V] * b[AD2_V], b[AD2_V], a[AD2_V], 0.0, 1.0, 0.0);
}
/* r = a / b: dr/da = 1/b, dr/db = -r/b, d2r/da db = -1/b^2, d2r/db2 = 2 r/b^2 */
static inline ad2 ad2_div_p(const double *a, const double *b)
{
    const double ib = 1.0 / b[AD2_V], r = a[AD2_V] / b[AD2_V];
    return ad2_binary_p(a, b, r, ib, -r * ib, 0.0, -ib * ib, 2.0 * r * ib * ib);
}
static inline ad2 ad2_sq_p(const double *a)
{
    return ad2_unary_p(a, a[AD2_V] * a[AD2_V], 2.0 * a[AD2_V], 2.0);
}
/* like ad_sqrt: zero derivatives at a zero argument (where the model never evaluates it) */
static inline ad2 ad2_sqrt_p(const double *a)
{
    const double s = sqrt(a[AD2_V]);
    if (!(s > 0.0)) return ad2_const(s);
    return ad2_unary_p(a, s, 0.5 / s, -0.25 / (s * a[AD2_V]));
}
static inline ad2 ad2_sin_p(const double *a)
{
    const double s = sin(a[AD2_V]), c = cos(a[AD2_V]);
    return ad2_unary_p(a, s, c, -s);
}
static inline ad2 ad2_cos_p(const double *a)
{
    const double s = sin(a[AD2_V]), c = cos(a[AD2_V]);
    return ad2_unary_p(a, c, -s, -c);
}
static inline ad2 ad2_atan_p(const double *a)
{
    const double v = a[AD2_V], q = 1.0 / (1.0 + v * v);
    return ad2_unary_p(a, atan(v), q, -2.0 * v * q * q);
}
/* atan(y/x) for x > 0: with n = x^2 + y^2, d/dy = x/n, d/dx = -y/n,
 * d2/dy2 = -2xy/n^2, d2/dx2 = 2xy/n^2, d2/dxdy = (y^2 - x^2)/n^2 */
static inline ad2 ad2_atan_ratio_p(const double *y, const double *x)
{
    const double yv = y[AD2_V], xv = x[AD2_V], n = xv * xv + yv * yv, n2 = n * n;
    return ad2_binary_p(y, x, atan(yv / xv), xv / n, -yv / n, -2.0 * xv * yv / n2, (yv * yv - xv * xv) / n2,
                        2.0 * xv * yv / n2);
}
/* rho = hypot(x, y): d/dx = x/rho, d2/dx2 = y^2/rho^3, d2/dxdy = -xy/rho^3, d2/dy2 = x^2/rho^3 */
static inline ad2 ad2_hypot_p(const double *x, const double *y)
{
    const double xv = x[AD2_V], yv = y[AD2_V], rho = hypot(xv, yv);
    if (!(rho > 0.0)) return ad2_const(rho);
    const double r3 = rho * rho * rho;
    return ad2_binary_p(x, y, rho, xv / rho, yv / rho, yv * yv / r3, -xv * yv / r3, xv * xv / r3);
}
static inline int ad2_is_finite_p(const double *a)
{
    if (!isfinite(a[AD2_V])) return 0;
    const int lo = (int)a[AD2_LO], hi = (int)a[AD2_HI];
    for (int i = lo; i < hi; i++) {
        if (!isfinite(a[AD2_G + i])) return 0;
        for (int j = i; j < hi; j++)
            if (!isfinite(a[AD2_H + AD2_PAIR(AD2_N, i, j)])) return 0;
    }
    return 1;
}

/* S(op) of the model body: the operands by address (lvalues or temporaries alike) */
#define ad2_add(a, b) ad2_add_p((a).s, (b).s)
#define ad2_sub(a, b) ad2_sub_p((a).s, (b).s)
#define ad2_scale(c, a) ad2_scale_p((c), (a).s)
#define ad2_neg(a) ad2_neg_p((a).s)
#define ad2_addc(a, c) ad2_addc_p((a).s, (c))
#define ad2_mul(a, b) ad2_mul_p((a).s, (b).s)
#define ad2_div(a, b) ad2_div_p((a).s, (b).s)
#define ad2_sq(a) ad2_sq_p((a).s)
#define ad2_sqrt(a) ad2_sqrt_p((a).s)
#define ad2_sin(a) ad2_sin_p((a).s)
#define ad2_cos(a) ad2_cos_p((a).s)
#define ad2_atan(a) ad2_atan_p((a).s)
#define ad2_atan_ratio(y, x) ad2_atan_ratio_p((y).s, (x).s)
#define ad2_hypot(x, y) ad2_hypot_p((x).s, (y).s)
#define ad2_is_finite(a) ad2_is_finite_p((a).s)

#endif
