/* One kind of second-order forward numbers (see ad2.h, which includes this file once per kind):
 *   AD2_T        the type's name
 *   AD2_F(name)  its functions' names
 *   AD2_W        how many parameters a number may depend on (its window)
 * A number stores its value, its range [lo, hi) of parameters (hi - lo <= AD2_W) and the derivatives
 * inside the range, relative to lo: s[AD2_G + i - lo] = dv/dp_i, s[AD2_HOFF + pair(i - lo, j - lo)] =
 * d2v/dp_i dp_j (pairs of the window's packed triangle). The derivatives outside the range are zero
 * and not stored. A result whose range would exceed the window is marked as overflowed (lo = hi = -1):
 * its value is right, its derivatives are unknown (ad2.h: the caller then uses the wider kind). */

#define AD2_WH (AD2_W * (AD2_W + 1) / 2)
#define AD2_HOFF (AD2_G + AD2_W)                /* where the second derivatives start */
#define AD2_SZ (AD2_G + AD2_W + AD2_WH)
#define AD2_ROW(w, q) (AD2_HOFF + AD2_PAIR((w), (q), (q)) - (q)) /* s[AD2_ROW(w, q) + c] is (q, c) */

typedef struct {
    double s[AD2_SZ];
} AD2_T;

static inline double AD2_F(value)(const AD2_T *a) { return a->s[AD2_V]; }
static inline int AD2_F(overflowed)(const AD2_T *a) { return a->s[AD2_LO] < 0.0; }

/* d a / d p_i and d2 a / d p_i d p_j (either order); NaN if overflowed */
static inline double AD2_F(grad)(const AD2_T *a, int i)
{
    const int lo = (int)a->s[AD2_LO], hi = (int)a->s[AD2_HI];
    if (lo < 0) return NAN;
    return (i >= lo && i < hi) ? a->s[AD2_G + i - lo] : 0.0;
}
static inline double AD2_F(hess)(const AD2_T *a, int i, int j)
{
    const int lo = (int)a->s[AD2_LO], hi = (int)a->s[AD2_HI];
    if (j < i) { int t = i; i = j; j = t; }
    if (lo < 0) return NAN;
    return (i >= lo && j < hi) ? a->s[AD2_ROW(AD2_W, i - lo) + j - lo] : 0.0;
}

/* the derivatives with respect to p_0..p_{n-1} into g[0..n) and h (packed n x n triangle) that are zero on
 * entry: the stored ones are written, the others stay zero; NaN everywhere if overflowed */
static inline void AD2_F(derivatives_into_zeros)(const AD2_T *a, int n, double *g, double *h)
{
    const int lo = (int)a->s[AD2_LO], hi = (int)a->s[AD2_HI];
    if (lo < 0) {
        for (int i = 0; i < n; i++) g[i] = NAN;
        for (int q = 0; q < n * (n + 1) / 2; q++) h[q] = NAN;
        return;
    }
    const int top = hi < n ? hi : n;
    for (int i = lo; i < top; i++) {
        g[i] = a->s[AD2_G + i - lo];
        double *hr = h + AD2_PAIR(n, i, i) - i;                    /* hr[j] = (i, j) */
        const double *ar = a->s + AD2_ROW(AD2_W, i - lo) - lo;     /* ar[j] = (i, j) */
        for (int j = i; j < top; j++) hr[j] = ar[j];
    }
}

/* the stored derivative of largest magnitude, a non-finite one first (for messages) */
static inline double AD2_F(largest_derivative)(const AD2_T *a)
{
    const int n = (int)a->s[AD2_HI] - (int)a->s[AD2_LO];
    double best = 0.0;
    for (int q = AD2_G; q < AD2_G + n; q++)
        if (!isfinite(a->s[q]) || fabs(a->s[q]) > fabs(best)) { best = a->s[q]; if (!isfinite(best)) return best; }
    for (int i = 0; i < n; i++)
        for (int j = i; j < n; j++) {
            const double d = a->s[AD2_ROW(AD2_W, i) + j];
            if (!isfinite(d)) return d;
            if (fabs(d) > fabs(best)) best = d;
        }
    return best;
}

static inline AD2_T AD2_F(const)(double v)
{
    AD2_T r;
    r.s[AD2_V] = v;
    r.s[AD2_LO] = r.s[AD2_HI] = 0.0;
    return r;
}

/* the number of value v with first derivatives g[0..n) and second derivatives h (packed n x n
 * triangle, or NULL for zero) with respect to p_0..p_{n-1}, n <= AD2_N; 0 if its range fits the
 * window, else -1 */
static inline int AD2_F(seeded)(double v, int n, const double *g, const double *h, AD2_T *r)
{
    int lo = n, hi = 0;
    for (int i = 0; i < n; i++) {
        int nz = g[i] != 0.0;
        for (int j = i; j < n && h; j++)
            if (h[AD2_PAIR(n, i, j)] != 0.0) {
                nz = 1;
                if (j + 1 > hi) hi = j + 1;
            }
        if (nz) {
            if (i < lo) lo = i;
            if (i + 1 > hi) hi = i + 1;
        }
    }
    if (lo >= hi) lo = hi = 0;
    r->s[AD2_V] = v;
    r->s[AD2_LO] = lo;
    r->s[AD2_HI] = hi;
    if (hi - lo > AD2_W) return -1;
    for (int i = lo; i < hi; i++) {
        r->s[AD2_G + i - lo] = g[i];
        for (int j = i; j < hi; j++) r->s[AD2_ROW(AD2_W, i - lo) + j - lo] = h ? h[AD2_PAIR(n, i, j)] : 0.0;
    }
    return 0;
}

/* r = phi(a) given phi(a.v), phi'(a.v), phi''(a.v):  r' = phi' a',  r'' = phi' a'' + phi'' a' a'^T */
static inline void AD2_F(unary_to)(AD2_T *r, const double *a, double f, double f1, double f2)
{
    const int lo = (int)a[AD2_LO], hi = (int)a[AD2_HI]; /* overflowed: -1, -1, stays so */
    r->s[AD2_V] = f;
    r->s[AD2_LO] = a[AD2_LO];
    r->s[AD2_HI] = a[AD2_HI];
    for (int i = 0; i < hi - lo; i++) {
        const int q0 = AD2_ROW(AD2_W, i);
        const double ci = f2 * a[AD2_G + i];
        for (int j = i; j < hi - lo; j++) r->s[q0 + j] = f1 * a[q0 + j] + ci * a[AD2_G + j];
        r->s[AD2_G + i] = f1 * a[AD2_G + i];
    }
}

/* r = phi(a, b) given phi, its first (fa, fb) and second (faa, fab, fbb) partial derivatives:
 * r' = fa a' + fb b',  r'' = fa a'' + fb b'' + faa a' a'^T + fab (a' b'^T + b' a'^T) + fbb b' b'^T */
static inline void AD2_F(binary_to)(AD2_T *r, const double *a, const double *b, double f, double fa, double fb,
                                    double faa, double fab, double fbb)
{
    int la = (int)a[AD2_LO], ha = (int)a[AD2_HI], lb = (int)b[AD2_LO], hb = (int)b[AD2_HI];
    /* an operand whose derivatives have zero coefficients does not enter (e.g. 0 * b, 0 / b): results
     * that are constants stay constants, and ranges stay small (the zeros of the mass matrix) */
    const int a_some = la != ha || la < 0, b_some = lb != hb || lb < 0; /* derivatives, or overflowed */
    const int a_enters = a_some && (fa != 0.0 || faa != 0.0 || (fab != 0.0 && b_some));
    const int b_enters = b_some && (fb != 0.0 || fbb != 0.0 || (fab != 0.0 && a_some));
    r->s[AD2_V] = f;
    if ((a_enters && la < 0) || (b_enters && lb < 0)) {
        r->s[AD2_LO] = r->s[AD2_HI] = -1.0;
        return;
    }
    if (!a_enters && !b_enters) { /* a constant */
        r->s[AD2_LO] = r->s[AD2_HI] = 0.0;
        return;
    }
    if (!b_enters) { /* r'' = fa a'' + faa a' a'^T */
        AD2_F(unary_to)(r, a, f, fa, faa);
        return;
    }
    if (!a_enters) {
        AD2_F(unary_to)(r, b, f, fb, fbb);
        return;
    }
    if (la == lb && ha == hb) { /* the same range: no offsets */
        const int n = ha - la;
        r->s[AD2_LO] = la;
        r->s[AD2_HI] = ha;
        for (int i = 0; i < n; i++) {
            const int q0 = AD2_ROW(AD2_W, i);
            const double ai = a[AD2_G + i], bi = b[AD2_G + i];
            const double ca = faa * ai + fab * bi, cb = fab * ai + fbb * bi;
            for (int j = i; j < n; j++)
                r->s[q0 + j] = fa * a[q0 + j] + fb * b[q0 + j] + ca * a[AD2_G + j] + cb * b[AD2_G + j];
            r->s[AD2_G + i] = fa * ai + fb * bi;
        }
        return;
    }
    int lo, hi;
    if (la == ha) { lo = lb; hi = hb; }
    else if (lb == hb) { lo = la; hi = ha; }
    else { lo = la < lb ? la : lb; hi = ha > hb ? ha : hb; }
    if (hi - lo > AD2_W) {
        r->s[AD2_LO] = r->s[AD2_HI] = -1.0;
        return;
    }
    r->s[AD2_LO] = lo;
    r->s[AD2_HI] = hi;
    const int n = hi - lo, oa = la - lo, ob = lb - lo; /* the operands' ranges start at oa, ob in r's */
    double ga[AD2_W], gb[AD2_W];
    for (int i = 0; i < n; i++) {
        ga[i] = (i >= oa && i < oa + ha - la) ? a[AD2_G + i - oa] : 0.0;
        gb[i] = (i >= ob && i < ob + hb - lb) ? b[AD2_G + i - ob] : 0.0;
    }
    for (int i = 0; i < n; i++) {
        const int q0 = AD2_ROW(AD2_W, i);
        const double ca = faa * ga[i] + fab * gb[i], cb = fab * ga[i] + fbb * gb[i];
        for (int j = i; j < n; j++) r->s[q0 + j] = ca * ga[j] + cb * gb[j];
        if (i >= oa && i < oa + ha - la) { /* + fa a'' over a's range */
            const double *ar = a + AD2_ROW(AD2_W, i - oa) - oa;
            for (int j = i; j < oa + ha - la; j++) r->s[q0 + j] += fa * ar[j];
        }
        if (i >= ob && i < ob + hb - lb) {
            const double *br = b + AD2_ROW(AD2_W, i - ob) - ob;
            for (int j = i; j < ob + hb - lb; j++) r->s[q0 + j] += fb * br[j];
        }
        r->s[AD2_G + i] = fa * ga[i] + fb * gb[i];
    }
}

static inline AD2_T AD2_F(unary_p)(const double *a, double f, double f1, double f2)
{
    AD2_T r;
    AD2_F(unary_to)(&r, a, f, f1, f2);
    return r;
}
static inline AD2_T AD2_F(binary_p)(const double *a, const double *b, double f, double fa, double fb, double faa,
                                    double fab, double fbb)
{
    AD2_T r;
    AD2_F(binary_to)(&r, a, b, f, fa, fb, faa, fab, fbb);
    return r;
}

/* ------------------------------------------------------------ the operations of the model */

static inline AD2_T AD2_F(add_p)(const double *a, const double *b)
{
    return AD2_F(binary_p)(a, b, a[AD2_V] + b[AD2_V], 1.0, 1.0, 0.0, 0.0, 0.0);
}
static inline AD2_T AD2_F(sub_p)(const double *a, const double *b)
{
    return AD2_F(binary_p)(a, b, a[AD2_V] - b[AD2_V], 1.0, -1.0, 0.0, 0.0, 0.0);
}
static inline AD2_T AD2_F(scale_p)(double c, const double *a) { return AD2_F(unary_p)(a, c * a[AD2_V], c, 0.0); }
static inline AD2_T AD2_F(neg_p)(const double *a) { return AD2_F(unary_p)(a, -a[AD2_V], -1.0, 0.0); }
static inline AD2_T AD2_F(addc_p)(const double *a, double c)
{
    AD2_T r;
    const int n = (int)a[AD2_HI] - (int)a[AD2_LO];
    memcpy(r.s, a, sizeof(double) * (n > 0 ? AD2_SZ : AD2_G));
    r.s[AD2_V] += c;
    return r;
}
/* (a b)'' = a'' b + a b'' + a' b'^T + b' a'^T */
static inline AD2_T AD2_F(mul_p)(const double *a, const double *b)
{
    return AD2_F(binary_p)(a, b, a[AD2_V] * b[AD2_V], b[AD2_V], a[AD2_V], 0.0, 1.0, 0.0);
}
/* r = a / b: dr/da = 1/b, dr/db = -r/b, d2r/da db = -1/b^2, d2r/db2 = 2 r/b^2 */
static inline AD2_T AD2_F(div_p)(const double *a, const double *b)
{
    const double ib = 1.0 / b[AD2_V], r = a[AD2_V] / b[AD2_V];
    return AD2_F(binary_p)(a, b, r, ib, -r * ib, 0.0, -ib * ib, 2.0 * r * ib * ib);
}
static inline AD2_T AD2_F(sq_p)(const double *a)
{
    return AD2_F(unary_p)(a, a[AD2_V] * a[AD2_V], 2.0 * a[AD2_V], 2.0);
}
/* like ad_sqrt: zero derivatives at a zero argument (where the model never evaluates it) */
static inline AD2_T AD2_F(sqrt_p)(const double *a)
{
    const double s = sqrt(a[AD2_V]);
    if (!(s > 0.0)) return AD2_F(const)(s);
    return AD2_F(unary_p)(a, s, 0.5 / s, -0.25 / (s * a[AD2_V]));
}
static inline AD2_T AD2_F(sin_p)(const double *a)
{
    const double s = sin(a[AD2_V]), c = cos(a[AD2_V]);
    return AD2_F(unary_p)(a, s, c, -s);
}
static inline AD2_T AD2_F(cos_p)(const double *a)
{
    const double s = sin(a[AD2_V]), c = cos(a[AD2_V]);
    return AD2_F(unary_p)(a, c, -s, -c);
}
static inline AD2_T AD2_F(atan_p)(const double *a)
{
    const double v = a[AD2_V], q = 1.0 / (1.0 + v * v);
    return AD2_F(unary_p)(a, atan(v), q, -2.0 * v * q * q);
}
/* atan(y/x) for x > 0: with n = x^2 + y^2, d/dy = x/n, d/dx = -y/n,
 * d2/dy2 = -2xy/n^2, d2/dx2 = 2xy/n^2, d2/dxdy = (y^2 - x^2)/n^2 */
static inline AD2_T AD2_F(atan_ratio_p)(const double *y, const double *x)
{
    const double yv = y[AD2_V], xv = x[AD2_V], n = xv * xv + yv * yv, n2 = n * n;
    return AD2_F(binary_p)(y, x, atan(yv / xv), xv / n, -yv / n, -2.0 * xv * yv / n2, (yv * yv - xv * xv) / n2,
                           2.0 * xv * yv / n2);
}
/* rho = hypot(x, y): d/dx = x/rho, d2/dx2 = y^2/rho^3, d2/dxdy = -xy/rho^3, d2/dy2 = x^2/rho^3 */
static inline AD2_T AD2_F(hypot_p)(const double *x, const double *y)
{
    const double xv = x[AD2_V], yv = y[AD2_V], rho = hypot(xv, yv);
    if (!(rho > 0.0)) return AD2_F(const)(rho);
    const double r3 = rho * rho * rho;
    return AD2_F(binary_p)(x, y, rho, xv / rho, yv / rho, yv * yv / r3, -xv * yv / r3, xv * xv / r3);
}
/* value and stored derivatives finite (an overflowed number's derivatives are judged by the wider kind) */
static inline int AD2_F(is_finite_p)(const double *a)
{
    if (!isfinite(a[AD2_V])) return 0;
    const int n = (int)a[AD2_HI] - (int)a[AD2_LO];
    double t = 0.0; /* x * 0 is 0 for a finite x, NaN otherwise: one sum checks them all */
    for (int i = 0; i < n; i++) t += a[AD2_G + i] * 0.0;
    for (int i = 0; i < n; i++)
        for (int j = i; j < n; j++) t += a[AD2_ROW(AD2_W, i) + j] * 0.0;
    return t == 0.0;
}

/* ------------------------------------------------------------ the extended mass matrix's system */

/* Solves A z = rhs (n <= 5): the values by Gaussian elimination with partial pivoting on the values (the
 * operations of the generic solve in ltcar_model_body.h, so the same values), the derivatives by
 * differentiating A z = rhs with the same factors (equation (12) solved once per derivative, not in
 * second-order arithmetic):
 *     A z_a = rhs_a - A_a z,     A z_ab = rhs_ab - A_ab z - A_a z_b - A_b z_a.
 * The results depend on the union of the ranges of A and rhs (overflowed if wider than the window, or if
 * an entry is). Returns the determinant as a constant: for evaluations that want the state derivatives
 * alone (its derivatives are not computed). */
static inline AD2_T AD2_F(solve_linear_system)(int n, AD2_T A[5][5], AD2_T rhs[5], AD2_T z[5])
{
    double a[5][5], b[5], f[5][5] = {{0.0}}, det = 1.0, zv[5], rdiag[5];
    int perm[5];
    for (int i = 0; i < n; i++) {
        perm[i] = i;
        b[i] = rhs[i].s[AD2_V];
        for (int j = 0; j < n; j++) a[i][j] = A[i][j].s[AD2_V];
    }
    for (int k = 0; k < n; k++) {
        int piv = k;
        for (int i = k + 1; i < n; i++)
            if (fabs(a[i][k]) > fabs(a[piv][k])) piv = i;
        if (piv != k) {
            for (int j = 0; j < n; j++) { double t = a[k][j]; a[k][j] = a[piv][j]; a[piv][j] = t; }
            double t = b[k]; b[k] = b[piv]; b[piv] = t;
            int q = perm[k]; perm[k] = perm[piv]; perm[piv] = q;
            for (int j = 0; j < k; j++) { t = f[k][j]; f[k][j] = f[piv][j]; f[piv][j] = t; } /* P A = L U */
            det = -det;
        }
        det = det * a[k][k];
        if (a[k][k] == 0.0) {
            for (int i = 0; i < n; i++) z[i] = AD2_F(const)(NAN);
            return AD2_F(const)(0.0);
        }
        for (int i = k + 1; i < n; i++) {
            f[i][k] = a[i][k] / a[k][k];
            for (int j = k; j < n; j++) a[i][j] = a[i][j] - f[i][k] * a[k][j];
            b[i] = b[i] - f[i][k] * b[k];
        }
    }
    for (int i = n - 1; i >= 0; i--) {
        double s = b[i];
        for (int j = i + 1; j < n; j++) s = s - a[i][j] * zv[j];
        zv[i] = s / a[i][i];
        rdiag[i] = 1.0 / a[i][i];
    }
    /* the union of the ranges */
    int lo = AD2_N, hi = 0, over = 0;
    for (int i = 0; i < n; i++)
        for (int j = 0; j <= n; j++) {
            const double *e = j < n ? A[i][j].s : rhs[i].s;
            const int el = (int)e[AD2_LO], eh = (int)e[AD2_HI];
            if (el < 0) over = 1;
            else if (el < eh) { if (el < lo) lo = el; if (eh > hi) hi = eh; }
        }
    const AD2_T D = AD2_F(const)(det);
    if (over || hi - lo > AD2_W) {
        for (int i = 0; i < n; i++) { z[i].s[AD2_V] = zv[i]; z[i].s[AD2_LO] = z[i].s[AD2_HI] = -1.0; }
        return D;
    }
    if (lo >= hi) {
        for (int i = 0; i < n; i++) z[i] = AD2_F(const)(zv[i]);
        return D;
    }
    const int w = hi - lo, np = w * (w + 1) / 2;
    int pair[AD2_W][AD2_W]; /* (p, q) -> its place in the packed triangle, either order */
    for (int p = 0, q0 = 0; p < w; p++)
        for (int q = p; q < w; q++, q0++) pair[p][q] = pair[q][p] = q0;
    /* right-hand sides by rows of A: r1[i][g] first derivatives (g < w), r2[i][pair] second ones */
    double r1[5][AD2_W] = {{0.0}}, r2[5][AD2_WH] = {{0.0}};
    for (int i = 0; i < n; i++) {
        const double *e = rhs[i].s;
        const int o = (int)e[AD2_LO] - lo, m = (int)e[AD2_HI] - (int)e[AD2_LO];
        for (int p = 0; p < m; p++) {
            r1[i][o + p] = e[AD2_G + p];
            for (int q = p; q < m; q++) r2[i][pair[o + p][o + q]] = e[AD2_ROW(AD2_W, p) + q];
        }
    }
    /* - A_a z */
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            const double *e = A[i][j].s;
            const int o = (int)e[AD2_LO] - lo, m = (int)e[AD2_HI] - (int)e[AD2_LO];
            for (int p = 0; p < m; p++) r1[i][o + p] -= e[AD2_G + p] * zv[j];
        }
    /* the first derivatives z_a = U^-1 L^-1 P r_a, all a at once */
    double zg[5][AD2_W];
    ad2_lu_solve_columns(n, perm, f, a, rdiag, w, &r1[0][0], AD2_W, &zg[0][0]);
    /* - A_ab z - A_a z_b - A_b z_a */
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            const double *e = A[i][j].s;
            const int o = (int)e[AD2_LO] - lo, m = (int)e[AD2_HI] - (int)e[AD2_LO];
            for (int p = 0; p < m; p++) {
                const int pa = o + p;
                const double ga = e[AD2_G + p];
                for (int q = 0; q < w; q++) /* A_a z_b over the pairs (pa, q): twice on the diagonal */
                    r2[i][pair[pa][q]] -= ga * zg[j][q] * (pa == q ? 2.0 : 1.0);
                for (int q = p; q < m; q++) r2[i][pair[pa][o + q]] -= e[AD2_ROW(AD2_W, p) + q] * zv[j];
            }
        }
    double zh[5][AD2_WH];
    ad2_lu_solve_columns(n, perm, f, a, rdiag, np, &r2[0][0], AD2_WH, &zh[0][0]);
    for (int i = 0; i < n; i++) {
        z[i].s[AD2_V] = zv[i];
        z[i].s[AD2_LO] = lo;
        z[i].s[AD2_HI] = hi;
        for (int p = 0; p < w; p++) {
            z[i].s[AD2_G + p] = zg[i][p];
            for (int q = p; q < w; q++) z[i].s[AD2_ROW(AD2_W, p) + q] = zh[i][pair[p][q]];
        }
    }
    return D;
}

#undef AD2_WH
#undef AD2_HOFF
#undef AD2_SZ
#undef AD2_ROW
