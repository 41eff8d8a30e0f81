/* Vector forward-mode numbers: a value and ADV_N tangents (directions) carried at once.
 *
 * One evaluation of the model over these numbers gives the directional derivatives along up to ADV_N
 * seed directions: the value (and every sin, cos, atan, division of it) is computed once, the tangents
 * in one loop over the directions. In the copy of the model over adv the parameters are adv numbers
 * too, so a direction may move states, inputs and parameters together (the LT-CAR extension
 * ltcar_fmi2GetVectorDirectionalDerivative, docs/model.md). Unused directions carry zeros.
 */
#ifndef LTCAR_ADV_H
#define LTCAR_ADV_H

#include <math.h>

#define ADV_N 6 /* even: whole SSE2 pairs */
_Static_assert(ADV_N % 2 == 0, "ADV_N must be even (adv_is_finite sums pairs)");
#define ADV_INLINE static inline __attribute__((always_inline))
/* the loops are short (ADV_N, or the 5 rows of the mass matrix): unrolled, so they cost their arithmetic */
#if defined(__GNUC__) && !defined(__clang__)
#define ADV_UNROLL _Pragma("GCC unroll 8")
#else
#define ADV_UNROLL
#endif

/* tangents first and 16-byte aligned (whole SSE2 pairs), the value after them: 64 bytes */
typedef struct {
    _Alignas(16) double d[ADV_N]; /* tangents, one per direction */
    double v;                     /* value */
} adv;

ADV_INLINE adv adv_const(double v)
{
    adv r;
    r.v = v;
    ADV_UNROLL for (int i = 0; i < ADV_N; i++) r.d[i] = 0.0;
    return r;
}
ADV_INLINE adv adv_add(adv a, adv b)
{
    adv r;
    r.v = a.v + b.v;
    ADV_UNROLL for (int i = 0; i < ADV_N; i++) r.d[i] = a.d[i] + b.d[i];
    return r;
}
ADV_INLINE adv adv_sub(adv a, adv b)
{
    adv r;
    r.v = a.v - b.v;
    ADV_UNROLL for (int i = 0; i < ADV_N; i++) r.d[i] = a.d[i] - b.d[i];
    return r;
}
ADV_INLINE adv adv_neg(adv a)
{
    adv r;
    r.v = -a.v;
    ADV_UNROLL for (int i = 0; i < ADV_N; i++) r.d[i] = -a.d[i];
    return r;
}
ADV_INLINE adv adv_scale(double s, adv a)
{
    adv r;
    r.v = s * a.v;
    ADV_UNROLL for (int i = 0; i < ADV_N; i++) r.d[i] = s * a.d[i];
    return r;
}
ADV_INLINE adv adv_addc(adv a, double c)
{
    a.v += c;
    return a;
}
/* r = a' b + a b' */
ADV_INLINE adv adv_mul(adv a, adv b)
{
    adv r;
    r.v = a.v * b.v;
    ADV_UNROLL for (int i = 0; i < ADV_N; i++) r.d[i] = a.d[i] * b.v + a.v * b.d[i];
    return r;
}
/* the tangent of a function of one argument: r' = slope a' */
ADV_INLINE adv adv_chain(double value, double slope, adv a)
{
    adv r;
    r.v = value;
    ADV_UNROLL for (int i = 0; i < ADV_N; i++) r.d[i] = slope * a.d[i];
    return r;
}
ADV_INLINE adv adv_div(adv a, adv b)
{
    adv r;
    r.v = a.v / b.v;
    const double inv = 1.0 / b.v;
    ADV_UNROLL for (int i = 0; i < ADV_N; i++) r.d[i] = (a.d[i] - r.v * b.d[i]) * inv;
    return r;
}
ADV_INLINE adv adv_sq(adv a) { return adv_chain(a.v * a.v, 2.0 * a.v, a); }
ADV_INLINE adv adv_sqrt(adv a)
{
    const double s = sqrt(a.v);
    return adv_chain(s, s > 0.0 ? 0.5 / s : 0.0, a);
}
ADV_INLINE adv adv_sin(adv a) { return adv_chain(sin(a.v), cos(a.v), a); }
ADV_INLINE adv adv_cos(adv a) { return adv_chain(cos(a.v), -sin(a.v), a); }
ADV_INLINE adv adv_atan(adv a) { return adv_chain(atan(a.v), 1.0 / (1.0 + a.v * a.v), a); }
/* atan(y/x) for x > 0 */
ADV_INLINE adv adv_atan_ratio(adv y, adv x)
{
    adv r;
    const double n = x.v * x.v + y.v * y.v;
    r.v = atan(y.v / x.v);
    const double sx = x.v / n, sy = -y.v / n;
    ADV_UNROLL for (int i = 0; i < ADV_N; i++) r.d[i] = sx * y.d[i] + sy * x.d[i];
    return r;
}
ADV_INLINE adv adv_hypot(adv x, adv y)
{
    adv r;
    r.v = hypot(x.v, y.v);
    const double sx = r.v > 0.0 ? x.v / r.v : 0.0, sy = r.v > 0.0 ? y.v / r.v : 0.0;
    ADV_UNROLL for (int i = 0; i < ADV_N; i++) r.d[i] = sx * x.d[i] + sy * y.d[i];
    return r;
}
/* finite value and tangents: x * 0 is 0 for a finite x and NaN for an infinite or NaN one; summed in two
 * independent halves (one SSE2 register), not one long chain */
ADV_INLINE int adv_is_finite(adv a)
{
    double t[2] = {a.v * 0.0, 0.0};
    ADV_UNROLL for (int i = 0; i < ADV_N; i += 2) {
        t[0] += a.d[i] * 0.0;
        t[1] += a.d[i + 1] * 0.0;
    }
    return t[0] + t[1] == 0.0;
}
/* in messages: the first tangent that is not finite (else the largest) */
ADV_INLINE double adv_bad_tangent(adv a)
{
    double largest = 0.0;
    ADV_UNROLL for (int i = 0; i < ADV_N; i++) {
        if (!isfinite(a.d[i])) return a.d[i];
        if (fabs(a.d[i]) > fabs(largest)) largest = a.d[i];
    }
    return largest;
}

/* Solves A z = rhs (n <= 5) for adv numbers: Gaussian elimination with partial pivoting on the values
 * (the same operations, so the same values, as the generic solve of ltcar_model_body.h), then the
 * tangents of all directions at once by differentiating A z = rhs: A dz = drhs - dA z, solved with the
 * same elimination. The determinant's tangent (det_tangent != 0, else zero): d det = det tr(A^-1 dA).
 * Returns the determinant; a
 * zero pivot gives z = NaN and det = 0, like the generic solve. */
static inline adv adv_solve_linear_system(int n, adv A[5][5], adv rhs[5], adv z[5], int det_tangent)
{
    double a[5][5], b[5], f[5][5] = {{0.0}}, det = 1.0;
    int perm[5];
    ADV_UNROLL for (int i = 0; i < n; i++) {
        perm[i] = i;
        b[i] = rhs[i].v;
        ADV_UNROLL for (int j = 0; j < n; j++) a[i][j] = A[i][j].v;
    }
    ADV_UNROLL for (int k = 0; k < n; k++) {
        int piv = k;
        ADV_UNROLL for (int i = k + 1; i < n; i++)
            if (fabs(a[i][k]) > fabs(a[piv][k])) piv = i;
        if (piv != k) {
            ADV_UNROLL for (int j = 0; j < n; j++) { double t = a[k][j]; a[k][j] = a[piv][j]; a[piv][j] = t; }
            double t = b[k]; b[k] = b[piv]; b[piv] = t;
            int q = perm[k]; perm[k] = perm[piv]; perm[piv] = q;
            ADV_UNROLL for (int j = 0; j < k; j++) { t = f[k][j]; f[k][j] = f[piv][j]; f[piv][j] = t; } /* P A = L U */
            det = -det;
        }
        det = det * a[k][k];
        if (a[k][k] == 0.0) {
            ADV_UNROLL for (int i = 0; i < n; i++) z[i] = adv_const(NAN);
            return adv_const(0.0);
        }
        ADV_UNROLL for (int i = k + 1; i < n; i++) {
            f[i][k] = a[i][k] / a[k][k];
            ADV_UNROLL for (int j = k; j < n; j++) a[i][j] = a[i][j] - f[i][k] * a[k][j];
            b[i] = b[i] - f[i][k] * b[k];
        }
    }
    double zv[5], rdiag[5];
    ADV_UNROLL for (int i = 0; i < n; i++) rdiag[i] = 1.0 / a[i][i];
    ADV_UNROLL for (int i = n - 1; i >= 0; i--) {
        double s = b[i];
        ADV_UNROLL for (int j = i + 1; j < n; j++) s = s - a[i][j] * zv[j];
        zv[i] = s / a[i][i];
    }
    /* right-hand sides of the tangents drhs - dA z, rows in the pivot order (P), then L and U */
    double r[5][ADV_N];
    ADV_UNROLL for (int i = 0; i < n; i++) {
        const int o = perm[i];
        ADV_UNROLL for (int d = 0; d < ADV_N; d++) r[i][d] = rhs[o].d[d];
        ADV_UNROLL for (int j = 0; j < n; j++)
            ADV_UNROLL for (int d = 0; d < ADV_N; d++) r[i][d] -= A[o][j].d[d] * zv[j];
    }
    ADV_UNROLL for (int k = 0; k < n; k++) {
        ADV_UNROLL for (int i = k + 1; i < n; i++)
            ADV_UNROLL for (int d = 0; d < ADV_N; d++) r[i][d] -= f[i][k] * r[k][d];
    }
    ADV_UNROLL for (int i = n - 1; i >= 0; i--) {
        ADV_UNROLL for (int j = i + 1; j < n; j++)
            ADV_UNROLL for (int d = 0; d < ADV_N; d++) r[i][d] -= a[i][j] * r[j][d];
        ADV_UNROLL for (int d = 0; d < ADV_N; d++) r[i][d] *= rdiag[i];
    }
    ADV_UNROLL for (int i = 0; i < n; i++) {
        z[i].v = zv[i];
        ADV_UNROLL for (int d = 0; d < ADV_N; d++) z[i].d[d] = r[i][d];
    }
    adv D = adv_const(det);
    if (!det_tangent) return D;
    /* A^-1 on the values (columns: the unit vectors through the same elimination), for d det */
    double inv[5][5]; /* the columns side by side, so the loops over them are independent */
    ADV_UNROLL for (int i = 0; i < 5; i++)
        ADV_UNROLL for (int c = 0; c < 5; c++) inv[i][c] = i < n && perm[i] == c ? 1.0 : 0.0;
    ADV_UNROLL for (int k = 0; k < n; k++)
        ADV_UNROLL for (int i = k + 1; i < n; i++)
            ADV_UNROLL for (int c = 0; c < 5; c++) inv[i][c] -= f[i][k] * inv[k][c];
    ADV_UNROLL for (int i = n - 1; i >= 0; i--) {
        ADV_UNROLL for (int j = i + 1; j < n; j++)
            ADV_UNROLL for (int c = 0; c < 5; c++) inv[i][c] -= a[i][j] * inv[j][c];
        ADV_UNROLL for (int c = 0; c < 5; c++) inv[i][c] *= rdiag[i];
    }
    ADV_UNROLL for (int i = 0; i < n; i++)
        ADV_UNROLL for (int j = 0; j < n; j++) {
            const double w = det * inv[j][i];
            ADV_UNROLL for (int d = 0; d < ADV_N; d++) D.d[d] += w * A[i][j].d[d];
        }
    return D;
}

#endif
