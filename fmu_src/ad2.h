/* Second-order forward-mode automatic differentiation: the scalar types of the
 * third and fourth compiled copies of the model (ltcar_model.c), used for exact
 * second directional derivatives (ltcar_fmi2GetSecondDirectionalDerivative).
 *
 * A number is a truncated Taylor expansion in up to AD2_N parameters p:
 *     value v, gradient dv/dp_a, Hessian d2v/dp_a dp_b (a <= b, packed by rows of
 * its upper triangle: (0,0), (0,1), ..., (0,N-1), (1,1), ...; AD2_PAIR gives the
 * position). It is the multi-directional form of hyper-dual numbers (value, d1,
 * d2, d12): with the seeds of two directions in p_0, p_1, d2v/dp_0 dp_1 is the
 * hyper-dual d12 part. One evaluation gives all second derivatives at once, and
 * the transcendental functions are called once for all of them.
 *
 * Every operation applies the second-order chain rule: for r = phi(a),
 *     r' = phi' a',   r'' = phi' a'' + phi'' a' a'^T,
 * and for r = phi(a, b)
 *     r' = fa a' + fb b',  r'' = fa a'' + fb b'' + faa a' a'^T + fab (a' b'^T + b' a'^T) + fbb b' b'^T.
 * The seeds of the inputs may carry their own second derivatives (a point that
 * is itself a function of p), so that evaluations compose.
 *
 * Sparsity: a number depends on a range [lo, hi) of the parameters (lo = hi: a
 * constant); only the derivatives inside the range are stored and computed. With
 * unit seeds (derivatives with respect to the model's own variables) most of the
 * model's quantities depend on a few variables, and none depends on more than six
 * (the positions enter nothing, the yaw angle only the position rates). Two kinds:
 *   ad2   room for all AD2_N parameters: any seeds;
 *   ad2w  room for a window of AD2_WINDOW consecutive parameters: smaller numbers,
 *         so faster; a result that does not fit is marked overflowed (ad2w_overflowed)
 *         and the caller evaluates again with ad2.
 *   ad2t  exactly two parameters, no ranges, by value: a tire's coefficients as
 *         functions of its own two slips (kappa, beta), evaluated on these small
 *         numbers and then lifted to the model's parameters by the second-order
 *         chain rule (binary_to): the Magic Formula's many operations then cost 5
 *         derivatives each, not up to 27 (preaccumulation; ltcar_model.c).
 *
 * Cost: a number is a few hundred bytes, so the operations are macros that pass
 * their operands by address (the member array s of a struct returned by a
 * function is an object of temporary lifetime, C11 6.2.4p8), not by value.
 * Outside the operations use the accessors (value, grad, hess, seeded).
 */
#ifndef LTCAR_AD2_H
#define LTCAR_AD2_H

#include <math.h>
#include <string.h>

#define AD2_N 9       /* parameters: the model's 6 states and 3 inputs */
#define AD2_WINDOW 6  /* parameters of one ad2w number */
/* position of (a, b), a <= b < n, in a packed upper triangle of an n x n matrix */
#define AD2_PAIR(n, a, b) ((a) * (2 * (n) - (a) + 1) / 2 + (b) - (a))
/* layout of s: value, range, first derivatives, then the second derivatives */
enum { AD2_V = 0, AD2_LO = 1, AD2_HI = 2, AD2_G = 3 };

/* X = U^-1 L^-1 P R for m right-hand-side columns at once (the column index innermost): the factors of
 * P A = L U from an elimination on the values (f below the diagonal of L, a the upper triangle of U,
 * rdiag = 1 / diag(U), perm the row order), rows of R and X of stride ld (the kinds' solves, ad2_impl.h) */
static inline void ad2_lu_solve_columns(int n, const int perm[5], double f[5][5], double a[5][5],
                                        const double rdiag[5], int m, const double *R, int ld, double *X)
{
    for (int i = 0; i < n; i++) {
        double *xi = X + i * ld;
        for (int q = 0; q < m; q++) xi[q] = R[perm[i] * ld + q];
        for (int k = 0; k < i; k++)
            for (int q = 0; q < m; q++) xi[q] -= f[i][k] * X[k * ld + q];
    }
    for (int i = n - 1; i >= 0; i--) {
        double *xi = X + i * ld;
        for (int j = i + 1; j < n; j++)
            for (int q = 0; q < m; q++) xi[q] -= a[i][j] * X[j * ld + q];
        for (int q = 0; q < m; q++) xi[q] *= rdiag[i];
    }
}

#define AD2_T ad2
#define AD2_F(name) ad2_##name
#define AD2_W AD2_N
#include "ad2_impl.h"
#undef AD2_T
#undef AD2_F
#undef AD2_W

#define AD2_T ad2w
#define AD2_F(name) ad2w_##name
#define AD2_W AD2_WINDOW
#include "ad2_impl.h"
#undef AD2_T
#undef AD2_F
#undef AD2_W

/* ad2t: exactly two parameters, every derivative stored (no ranges), passed by value */
typedef struct {
    double v, g[2], h[3]; /* value, d/dp_0, d/dp_1, d2/dp_0^2, d2/dp_0 dp_1, d2/dp_1^2 */
} ad2t;

static inline ad2t ad2t_const(double v) { return (ad2t){v, {0.0, 0.0}, {0.0, 0.0, 0.0}}; }
/* p_i itself, at value v */
static inline ad2t ad2t_parameter(double v, int i) { return (ad2t){v, {i == 0, i == 1}, {0.0, 0.0, 0.0}}; }
/* r = phi(a): r' = f1 a', r'' = f1 a'' + f2 a' a'^T */
static inline ad2t ad2t_unary(ad2t a, double f, double f1, double f2)
{
    return (ad2t){f, {f1 * a.g[0], f1 * a.g[1]},
                  {f1 * a.h[0] + f2 * a.g[0] * a.g[0], f1 * a.h[1] + f2 * a.g[0] * a.g[1],
                   f1 * a.h[2] + f2 * a.g[1] * a.g[1]}};
}
/* r = phi(a, b), the second-order chain rule of ad2_impl.h's binary_to */
static inline ad2t ad2t_binary(ad2t a, ad2t b, double f, double fa, double fb, double faa, double fab, double fbb)
{
    ad2t r = {f, {fa * a.g[0] + fb * b.g[0], fa * a.g[1] + fb * b.g[1]}, {0.0, 0.0, 0.0}};
    static const int I[3] = {0, 0, 1}, J[3] = {0, 1, 1};
    for (int q = 0; q < 3; q++) {
        const int i = I[q], j = J[q];
        r.h[q] = fa * a.h[q] + fb * b.h[q] + faa * a.g[i] * a.g[j] + fab * (a.g[i] * b.g[j] + b.g[i] * a.g[j])
                 + fbb * b.g[i] * b.g[j];
    }
    return r;
}
static inline ad2t ad2t_add(ad2t a, ad2t b) { return ad2t_binary(a, b, a.v + b.v, 1.0, 1.0, 0.0, 0.0, 0.0); }
static inline ad2t ad2t_sub(ad2t a, ad2t b) { return ad2t_binary(a, b, a.v - b.v, 1.0, -1.0, 0.0, 0.0, 0.0); }
static inline ad2t ad2t_scale(double c, ad2t a) { return ad2t_unary(a, c * a.v, c, 0.0); }
static inline ad2t ad2t_neg(ad2t a) { return ad2t_unary(a, -a.v, -1.0, 0.0); }
static inline ad2t ad2t_addc(ad2t a, double c) { a.v += c; return a; }
static inline ad2t ad2t_mul(ad2t a, ad2t b) { return ad2t_binary(a, b, a.v * b.v, b.v, a.v, 0.0, 1.0, 0.0); }
static inline ad2t ad2t_div(ad2t a, ad2t b)
{
    const double ib = 1.0 / b.v, r = a.v / b.v;
    return ad2t_binary(a, b, r, ib, -r * ib, 0.0, -ib * ib, 2.0 * r * ib * ib);
}
static inline ad2t ad2t_sq(ad2t a) { return ad2t_unary(a, a.v * a.v, 2.0 * a.v, 2.0); }
static inline ad2t ad2t_sqrt(ad2t a)
{
    const double s = sqrt(a.v);
    if (!(s > 0.0)) return ad2t_const(s);
    return ad2t_unary(a, s, 0.5 / s, -0.25 / (s * a.v));
}
static inline ad2t ad2t_sin(ad2t a) { const double s = sin(a.v), c = cos(a.v); return ad2t_unary(a, s, c, -s); }
static inline ad2t ad2t_cos(ad2t a) { const double s = sin(a.v), c = cos(a.v); return ad2t_unary(a, c, -s, -c); }
static inline ad2t ad2t_atan(ad2t a)
{
    const double q = 1.0 / (1.0 + a.v * a.v);
    return ad2t_unary(a, atan(a.v), q, -2.0 * a.v * q * q);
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

#define ad2w_add(a, b) ad2w_add_p((a).s, (b).s)
#define ad2w_sub(a, b) ad2w_sub_p((a).s, (b).s)
#define ad2w_scale(c, a) ad2w_scale_p((c), (a).s)
#define ad2w_neg(a) ad2w_neg_p((a).s)
#define ad2w_addc(a, c) ad2w_addc_p((a).s, (c))
#define ad2w_mul(a, b) ad2w_mul_p((a).s, (b).s)
#define ad2w_div(a, b) ad2w_div_p((a).s, (b).s)
#define ad2w_sq(a) ad2w_sq_p((a).s)
#define ad2w_sqrt(a) ad2w_sqrt_p((a).s)
#define ad2w_sin(a) ad2w_sin_p((a).s)
#define ad2w_cos(a) ad2w_cos_p((a).s)
#define ad2w_atan(a) ad2w_atan_p((a).s)
#define ad2w_atan_ratio(y, x) ad2w_atan_ratio_p((y).s, (x).s)
#define ad2w_hypot(x, y) ad2w_hypot_p((x).s, (y).s)
#define ad2w_is_finite(a) ad2w_is_finite_p((a).s)

#endif
