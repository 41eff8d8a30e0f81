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
 *     r.g = phi' a.g,   r.h = phi' a.h + phi'' a.g a.g^T,
 * and for r = phi(a, b) the same with the mixed terms. The seeds of the
 * inputs may carry their own second derivatives (a point that is itself a
 * function of p), so that evaluations compose (e.g. the stages of a
 * Runge-Kutta step).
 */
#ifndef LTCAR_AD2_H
#define LTCAR_AD2_H

#include <math.h>
#include <string.h>

#define AD2_N 9                              /* parameters: the model's 6 states and 3 inputs */
#define AD2_NH (AD2_N * (AD2_N + 1) / 2)     /* packed second derivatives */
/* position of (a, b), a <= b < n, in a packed upper triangle of an n x n matrix */
#define AD2_PAIR(n, a, b) ((a) * (2 * (n) - (a) + 1) / 2 + (b) - (a))

typedef struct {
    double v;          /* value */
    double g[AD2_N];   /* first derivatives */
    double h[AD2_NH];  /* second derivatives, packed */
} ad2;

static inline ad2 ad2_const(double v)
{
    ad2 r;
    memset(&r, 0, sizeof r);
    r.v = v;
    return r;
}

/* r = phi(a) given phi(a.v), phi'(a.v), phi''(a.v) */
static inline ad2 ad2_chain1(ad2 a, double f, double f1, double f2)
{
    ad2 r;
    r.v = f;
    for (int i = 0; i < AD2_N; i++) r.g[i] = f1 * a.g[i];
    int k = 0;
    for (int i = 0; i < AD2_N; i++) {
        const double ci = f2 * a.g[i];
        for (int j = i; j < AD2_N; j++, k++) r.h[k] = f1 * a.h[k] + ci * a.g[j];
    }
    return r;
}

/* r = phi(a, b) given phi and its first (fa, fb) and second (faa, fab, fbb) partial derivatives */
static inline ad2 ad2_chain2(ad2 a, ad2 b, double f, double fa, double fb, double faa, double fab, double fbb)
{
    ad2 r;
    r.v = f;
    for (int i = 0; i < AD2_N; i++) r.g[i] = fa * a.g[i] + fb * b.g[i];
    int k = 0;
    for (int i = 0; i < AD2_N; i++) {
        const double ai = a.g[i], bi = b.g[i];
        const double ca = faa * ai + fab * bi, cb = fab * ai + fbb * bi;
        for (int j = i; j < AD2_N; j++, k++) r.h[k] = fa * a.h[k] + fb * b.h[k] + ca * a.g[j] + cb * b.g[j];
    }
    return r;
}

static inline ad2 ad2_add(ad2 a, ad2 b)
{
    ad2 r;
    r.v = a.v + b.v;
    for (int i = 0; i < AD2_N; i++) r.g[i] = a.g[i] + b.g[i];
    for (int k = 0; k < AD2_NH; k++) r.h[k] = a.h[k] + b.h[k];
    return r;
}
static inline ad2 ad2_sub(ad2 a, ad2 b)
{
    ad2 r;
    r.v = a.v - b.v;
    for (int i = 0; i < AD2_N; i++) r.g[i] = a.g[i] - b.g[i];
    for (int k = 0; k < AD2_NH; k++) r.h[k] = a.h[k] - b.h[k];
    return r;
}
static inline ad2 ad2_scale(double s, ad2 a)
{
    ad2 r;
    r.v = s * a.v;
    for (int i = 0; i < AD2_N; i++) r.g[i] = s * a.g[i];
    for (int k = 0; k < AD2_NH; k++) r.h[k] = s * a.h[k];
    return r;
}
static inline ad2 ad2_neg(ad2 a) { return ad2_scale(-1.0, a); }
static inline ad2 ad2_addc(ad2 a, double c) { a.v += c; return a; }

/* (a b)'' = a'' b + a b'' + a' b'^T + b' a'^T */
static inline ad2 ad2_mul(ad2 a, ad2 b)
{
    ad2 r;
    r.v = a.v * b.v;
    for (int i = 0; i < AD2_N; i++) r.g[i] = a.g[i] * b.v + a.v * b.g[i];
    int k = 0;
    for (int i = 0; i < AD2_N; i++) {
        const double ai = a.g[i], bi = b.g[i];
        for (int j = i; j < AD2_N; j++, k++) r.h[k] = a.h[k] * b.v + a.v * b.h[k] + ai * b.g[j] + bi * a.g[j];
    }
    return r;
}

/* r = a / b from a = r b: r' = (a' - r b') / b, r'' = (a'' - r b'' - r' b'^T - b' r'^T) / b */
static inline ad2 ad2_div(ad2 a, ad2 b)
{
    ad2 r;
    const double ib = 1.0 / b.v;
    r.v = a.v / b.v;
    for (int i = 0; i < AD2_N; i++) r.g[i] = (a.g[i] - r.v * b.g[i]) * ib;
    int k = 0;
    for (int i = 0; i < AD2_N; i++) {
        const double ri = r.g[i], bi = b.g[i];
        for (int j = i; j < AD2_N; j++, k++)
            r.h[k] = (a.h[k] - r.v * b.h[k] - ri * b.g[j] - bi * r.g[j]) * ib;
    }
    return r;
}

static inline ad2 ad2_sq(ad2 a) { return ad2_chain1(a, a.v * a.v, 2.0 * a.v, 2.0); }

/* like ad_sqrt: zero derivatives at a zero argument (where the model never evaluates it) */
static inline ad2 ad2_sqrt(ad2 a)
{
    const double s = sqrt(a.v);
    if (!(s > 0.0)) return ad2_const(s);
    return ad2_chain1(a, s, 0.5 / s, -0.25 / (s * a.v));
}
static inline ad2 ad2_sin(ad2 a)
{
    const double s = sin(a.v), c = cos(a.v);
    return ad2_chain1(a, s, c, -s);
}
static inline ad2 ad2_cos(ad2 a)
{
    const double s = sin(a.v), c = cos(a.v);
    return ad2_chain1(a, c, -s, -c);
}
static inline ad2 ad2_atan(ad2 a)
{
    const double q = 1.0 / (1.0 + a.v * a.v);
    return ad2_chain1(a, atan(a.v), q, -2.0 * a.v * q * q);
}

/* atan(y/x) for x > 0: with n = x^2 + y^2, d/dy = x/n, d/dx = -y/n,
 * d2/dy2 = -2xy/n^2, d2/dx2 = 2xy/n^2, d2/dxdy = (y^2 - x^2)/n^2 */
static inline ad2 ad2_atan_ratio(ad2 y, ad2 x)
{
    const double n = x.v * x.v + y.v * y.v, n2 = n * n;
    return ad2_chain2(y, x, atan(y.v / x.v), x.v / n, -y.v / n, -2.0 * x.v * y.v / n2,
                      (y.v * y.v - x.v * x.v) / n2, 2.0 * x.v * y.v / n2);
}

/* rho = hypot(x, y): d/dx = x/rho, d2/dx2 = y^2/rho^3, d2/dxdy = -xy/rho^3, d2/dy2 = x^2/rho^3 */
static inline ad2 ad2_hypot(ad2 x, ad2 y)
{
    const double rho = hypot(x.v, y.v);
    if (!(rho > 0.0)) return ad2_const(rho);
    const double r3 = rho * rho * rho;
    return ad2_chain2(x, y, rho, x.v / rho, y.v / rho, y.v * y.v / r3, -x.v * y.v / r3, x.v * x.v / r3);
}

static inline int ad2_is_finite(ad2 a)
{
    if (!isfinite(a.v)) return 0;
    for (int i = 0; i < AD2_N; i++)
        if (!isfinite(a.g[i])) return 0;
    for (int k = 0; k < AD2_NH; k++)
        if (!isfinite(a.h[k])) return 0;
    return 1;
}

#endif
