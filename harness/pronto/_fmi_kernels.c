/* Inner loops of PRONTO over a time grid, evaluated through the FMI 2.0
 * Model Exchange API of any FMU (the FMU stays the only implementation of
 * the model): the closed-loop projection (19), the one-step map of the
 * explicit RK4 discretization and its first derivatives (chain rule through
 * the stages with fmi2GetDirectionalDerivative), and the costate-weighted
 * second derivatives of that map: exact when the FMU exports the LT-CAR
 * extension ltcar_fmi2GetSecondDirectionalDerivative (the model's first and
 * second derivatives at the four stage points, chained through the stages),
 * otherwise differences of exact first derivatives. Forward sensitivities of
 * the map with respect to parameters: exact when the FMU exports the LT-CAR
 * extension ltcar_fmi2GetVectorDirectionalDerivative (one call per RK4 stage
 * for all parameters), otherwise F_x S exact and F_p by differences of the
 * one-step map against instances with one parameter perturbed.
 *
 * The discretization: x_{k+1} = F(x_k, u_k; h_k), one classical RK4 step
 * with the input held constant over [t_k, t_{k+1}). The calibration's entry
 * points (pk_step_all, pk_simulate, pk_sensitivities, pk_sensitivities_exact)
 * take an optional second input array U1: the input at the step's end, the
 * input then ramping linearly from U[k] to U1[k] over the step (the FMU's
 * Co-Simulation with fmi2SetRealInputDerivatives), so the stages see
 * U[k], (U[k] + U1[k]) / 2, the same, U1[k]; NULL holds U[k] (PRONTO's use).
 *
 * Every entry point returns 0 on success, or 1 + k where k is the grid index
 * at which the FMU refused an evaluation (status > fmi2Warning) or gave a
 * non-finite number. No allocation beyond small stack buffers; nx, nu <= 32.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

typedef int (*set_states_fn)(void *, const double *, size_t);
typedef int (*set_real_fn)(void *, const unsigned int *, size_t, const double *);
typedef int (*get_derivatives_fn)(void *, double *, size_t);
typedef int (*get_dir_der_fn)(void *, const unsigned int *, size_t, const unsigned int *, size_t,
                              const double *, double *);
/* ltcar_fmi2GetSecondDirectionalDerivative (docs/model.md): component, knowns (vr, n, values), nSeeds,
 * first- and second-order seeds, unknowns (vr, n), their values, first and second derivatives */
typedef int (*get_second_dir_der_fn)(void *, const unsigned int *, size_t, const double *, size_t, const double *,
                                     const double *, const unsigned int *, size_t, double *, double *, double *);
/* ltcar_fmi2GetVectorDirectionalDerivative (docs/model.md): component, knowns (vr, n, values), nSeeds, their
 * seeds, parameters (vr, n, seeds), unknowns (vr, n), their values and derivatives */
typedef int (*get_vector_dir_der_fn)(void *, const unsigned int *, size_t, const double *, size_t, const double *,
                                     const unsigned int *, size_t, const double *, const unsigned int *, size_t,
                                     double *, double *);

#define PK_MAX 32
#define PK_MAXZ (2 * PK_MAX)

typedef struct {
    void *component;
    set_states_fn set_states;
    set_real_fn set_real;
    get_derivatives_fn get_derivatives;
    get_dir_der_fn get_dir_der;
    int nx, nu;
    const unsigned int *vr_u;     /* nu input value references */
    const unsigned int *vr_der;   /* nx derivative value references */
    const unsigned int *vr_known; /* nx state then nu input value references */
    const double *zlo, *zhi;      /* nx + nu bounds (min/max of the variables, +-inf if none) */
    get_second_dir_der_fn get_dd2; /* NULL unless the FMU exports ltcar_fmi2GetSecondDirectionalDerivative */
    get_vector_dir_der_fn get_vdd; /* NULL unless the FMU exports ltcar_fmi2GetVectorDirectionalDerivative */
} pk_ctx;

#define PK_VDD_MAXK 6 /* seed directions the vector entry point takes at most (docs/model.md: 0..6) */

#define PK_DD2_MAXZ 9 /* seed directions the second-derivative entry point takes at most */

static int finite_all(const double *v, int n)
{
    for (int i = 0; i < n; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

static int set_point(const pk_ctx *c, const double *x, const double *u)
{
    if (c->set_states(c->component, x, (size_t)c->nx) > 1) return -1;
    if (c->nu > 0 && c->set_real(c->component, c->vr_u, (size_t)c->nu, u) > 1) return -1;
    return 0;
}

/* f(x, u) */
static int eval_f(const pk_ctx *c, const double *x, const double *u, double *f)
{
    if (set_point(c, x, u)) return -1;
    if (c->get_derivatives(c->component, f, (size_t)c->nx) > 1) return -1;
    return finite_all(f, c->nx) ? 0 : -1;
}

/* f_z(x, u) . seed, at the point set by the last set_point */
static int eval_df(const pk_ctx *c, const double *seed, double *df)
{
    int nz = c->nx + c->nu;
    if (c->get_dir_der(c->component, c->vr_der, (size_t)c->nx, c->vr_known, (size_t)nz, seed, df) > 1) return -1;
    return finite_all(df, c->nx) ? 0 : -1;
}

/* f_x(x, u) . seed (states only: the inputs are measured, without tangent), at the last set_point */
static int eval_dfx(const pk_ctx *c, const double *seed, double *df)
{
    if (c->get_dir_der(c->component, c->vr_der, (size_t)c->nx, c->vr_known, (size_t)c->nx, seed, df) > 1) return -1;
    return finite_all(df, c->nx) ? 0 : -1;
}

/* The input of RK4 stage s of a step from u0 (its start) to u1 (its end; NULL: u0 held): u0, the
 * midpoint (twice), u1. Returns u0, u1 or mid (filled). */
static const double *stage_input(int nu, const double *u0, const double *u1, int s, double *mid)
{
    if (!u1 || s == 0) return u0;
    if (s == 3) return u1;
    for (int j = 0; j < nu; j++) mid[j] = 0.5 * (u0[j] + u1[j]);
    return mid;
}

/* One RK4 step, the input ramping from u0 to u1 (NULL: held); the stage points are kept in xs (4 x nx)
 * for derivatives. */
static int rk4_step_ramp(const pk_ctx *c, const double *x, const double *u0, const double *u1, double h, double *xn,
                         double *xs, double *ks)
{
    int nx = c->nx;
    static const double frac[4] = {0.0, 0.5, 0.5, 1.0};
    double mid[PK_MAX];
    for (int s = 0; s < 4; s++) {
        double *xp = xs + s * nx;
        for (int i = 0; i < nx; i++) xp[i] = x[i] + (s ? frac[s] * h * ks[(s - 1) * nx + i] : 0.0);
        if (eval_f(c, xp, stage_input(c->nu, u0, u1, s, mid), ks + s * nx)) return -1;
    }
    for (int i = 0; i < nx; i++)
        xn[i] = x[i] + h / 6.0 * (ks[i] + 2.0 * ks[nx + i] + 2.0 * ks[2 * nx + i] + ks[3 * nx + i]);
    return finite_all(xn, nx) ? 0 : -1;
}

/* One RK4 step with the input held; the stage points are kept in xs (4 x nx) for derivatives. */
static int rk4_step(const pk_ctx *c, const double *x, const double *u, double h, double *xn, double *xs, double *ks)
{
    return rk4_step_ramp(c, x, u, NULL, h, xn, xs, ks);
}

/* The stage derivatives k_s and their tangents dk (stage, column, row) of one RK4 step through the FMU's
 * vector entry point (c->get_vdd): at each stage point f and f_z . seed for up to PK_VDD_MAXK columns per
 * call, seed column j = (e_j^x + frac_s h dk_{s-1,j}, e_j^u). */
static int rk4_stage_tangents_vector(const pk_ctx *c, const double *x, const double *u, double h, double *ks,
                                     double *dk)
{
    const int nx = c->nx, nu = c->nu, nz = nx + nu;
    static const double frac[4] = {0.0, 0.5, 0.5, 1.0};
    double z[PK_MAXZ], seed[PK_MAXZ * PK_VDD_MAXK], out[PK_MAX * PK_VDD_MAXK];
    for (int j = 0; j < nu; j++) z[nx + j] = u[j];
    for (int s = 0; s < 4; s++) {
        for (int i = 0; i < nx; i++) z[i] = x[i] + (s ? frac[s] * h * ks[(s - 1) * nx + i] : 0.0);
        for (int j0 = 0; j0 < nz; j0 += PK_VDD_MAXK) {
            const int K = nz - j0 < PK_VDD_MAXK ? nz - j0 : PK_VDD_MAXK;
            for (int i = 0; i < nz; i++)
                for (int a = 0; a < K; a++) {
                    const int j = j0 + a;
                    seed[i * K + a] = (i == j ? 1.0 : 0.0)
                                      + (s && i < nx ? frac[s] * h * dk[((s - 1) * nz + j) * nx + i] : 0.0);
                }
            if (c->get_vdd(c->component, c->vr_known, (size_t)nz, z, (size_t)K, seed, NULL, 0, NULL, c->vr_der,
                           (size_t)nx, ks + s * nx, out) > 1)
                return -1;
            for (int i = 0; i < nx; i++)
                for (int a = 0; a < K; a++) dk[(s * nz + j0 + a) * nx + i] = out[i * K + a];
        }
        if (!finite_all(ks + s * nx, nx) || !finite_all(dk + s * nz * nx, nz * nx)) return -1;
    }
    return 0;
}

/* RK4 step and its Jacobian Fz (nx x nz, row major) by forward-mode chain
 * rule through the stages: for column j, the tangent of stage s is
 * f_z(stage point s) . (e_j^x + frac_s h dk_{s-1,j}, e_j^u). Through the FMU's vector entry point where it
 * has one (all columns of a stage in one or two calls), else fmi2GetDirectionalDerivative column by column. */
static int rk4_step_jac(const pk_ctx *c, const double *x, const double *u, double h, double *xn, double *Fz)
{
    int nx = c->nx, nu = c->nu, nz = nx + nu;
    static const double frac[4] = {0.0, 0.5, 0.5, 1.0};
    double xs[4 * PK_MAX], ks[4 * PK_MAX], seed[PK_MAXZ];
    double dk[4 * PK_MAXZ * PK_MAX]; /* (stage, column, row) */
    if (c->get_vdd) {
        if (rk4_stage_tangents_vector(c, x, u, h, ks, dk)) return -1;
        for (int i = 0; i < nx; i++)
            xn[i] = x[i] + h / 6.0 * (ks[i] + 2.0 * ks[nx + i] + 2.0 * ks[2 * nx + i] + ks[3 * nx + i]);
        if (!finite_all(xn, nx)) return -1;
    } else {
        if (rk4_step(c, x, u, h, xn, xs, ks)) return -1;
        for (int s = 0; s < 4; s++) {
            if (set_point(c, xs + s * nx, u)) return -1;
            for (int j = 0; j < nz; j++) {
                const double *prev = s ? dk + ((s - 1) * nz + j) * nx : NULL;
                for (int i = 0; i < nx; i++) seed[i] = (i == j ? 1.0 : 0.0) + (prev ? frac[s] * h * prev[i] : 0.0);
                for (int i = 0; i < nu; i++) seed[nx + i] = (nx + i == j) ? 1.0 : 0.0;
                if (eval_df(c, seed, dk + (s * nz + j) * nx)) return -1;
            }
        }
    }
    for (int j = 0; j < nz; j++)
        for (int i = 0; i < nx; i++)
            Fz[i * nz + j] = (i == j ? 1.0 : 0.0)
                             + h / 6.0 * (dk[j * nx + i] + 2.0 * dk[(nz + j) * nx + i]
                                          + 2.0 * dk[(2 * nz + j) * nx + i] + dk[(3 * nz + j) * nx + i]);
    return 0;
}

/* Fz^T lam at (x, u) */
static int rk4_vjp(const pk_ctx *c, const double *x, const double *u, double h, const double *lam, double *g)
{
    int nx = c->nx, nz = nx + c->nu;
    double xn[PK_MAX], Fz[PK_MAX * PK_MAXZ];
    if (rk4_step_jac(c, x, u, h, xn, Fz)) return -1;
    for (int j = 0; j < nz; j++) {
        double s = 0.0;
        for (int i = 0; i < nx; i++) s += lam[i] * Fz[i * nz + j];
        g[j] = s;
    }
    return 0;
}

/* ---------------------------------------------------------------- batched */

/* Xn[k] = F(X[k], U[k]; h[k]), k < n; with U1 (non-NULL) the input ramps from U[k] to U1[k] over step k */
int pk_step_all(const pk_ctx *c, int n, const double *h, const double *X, const double *U, const double *U1,
                double *Xn)
{
    double xs[4 * PK_MAX], ks[4 * PK_MAX];
    for (int k = 0; k < n; k++)
        if (rk4_step_ramp(c, X + k * c->nx, U + k * c->nu, U1 ? U1 + k * c->nu : NULL, h[k], Xn + k * c->nx, xs, ks))
            return 1 + k;
    return 0;
}

/* D[k] = F(X[k], U[k]; h[k]) - X[k], summed without adding X[k] (no rounding to the size of the
 * state: differences of D in a parameter keep their digits), k < n */
int pk_increment_all(const pk_ctx *c, int n, const double *h, const double *X, const double *U, double *D)
{
    int nx = c->nx;
    double xs[4 * PK_MAX], ks[4 * PK_MAX], xn[PK_MAX];
    for (int k = 0; k < n; k++) {
        if (rk4_step(c, X + k * nx, U + k * c->nu, h[k], xn, xs, ks)) return 1 + k;
        for (int i = 0; i < nx; i++)
            D[k * nx + i] = h[k] / 6.0 * (ks[i] + 2.0 * ks[nx + i] + 2.0 * ks[2 * nx + i] + ks[3 * nx + i]);
    }
    return 0;
}

/* Fz[k] (nx x nz) and Xn[k] along the grid, k < n */
int pk_linearize(const pk_ctx *c, int n, const double *h, const double *X, const double *U, double *Xn, double *Fz)
{
    int nx = c->nx, nz = nx + c->nu;
    for (int k = 0; k < n; k++)
        if (rk4_step_jac(c, X + k * nx, U + k * c->nu, h[k], Xn + k * nx, Fz + (size_t)k * nx * nz)) return 1 + k;
    return 0;
}

/* Forward sensitivities of an RK4 trajectory with respect to npar parameters, in one pass:
 *   S_{k+1} = F_x(x_k, u_k) S_k + F_p(x_k, u_k),  S_0 = 0,  k < n,
 * S (n + 1, nx, npar) row major, X the n + 1 points the map is linearized along (inputs U[k] held, or with
 * U1 non-NULL ramping from U[k] to U1[k] over step k: the stages see the ramp's values, rk4_step_ramp).
 * F_x S_k is the chain rule through the four stages with fmi2GetDirectionalDerivative seeded by the
 * npar columns of S_k (tangent of stage s: S_k + c_s h dk_{s-1}), so each stage point costs one f and
 * npar directional derivatives, not nx + nu. F_p is a difference of the RK4 increment F - x (summed
 * without x, so it keeps its digits) between instances whose parameter a is perturbed: forward
 * (central == 0): (D(pc[a]) - D(c)) / dp[a], the base increment D(c) coming from the same stages;
 * central: (D(pc[2a]) - D(pc[2a + 1])) / (2 dp[a]), pc[2a] at p + dp, pc[2a + 1] at p - dp.
 * Returns 0, or 1 + k at a refusal at grid index k (by the base or a perturbed instance). */
int pk_sensitivities(const pk_ctx *c, const pk_ctx *pc, int npar, int central, const double *dp, int n,
                     const double *h, const double *X, const double *U, const double *U1, double *S)
{
    int nx = c->nx;
    double mid[PK_MAX];
    static const double frac[4] = {0.0, 0.5, 0.5, 1.0};
    static const double w[4] = {1.0, 2.0, 2.0, 1.0};
    double y[PK_MAX], ks[4 * PK_MAX], seed[PK_MAX], xs[4 * PK_MAX], kp[4 * PK_MAX], xn[PK_MAX];
    double dk[4 * PK_MAX * PK_MAX]; /* (stage, parameter, row) */
    double dplus[PK_MAX], dminus[PK_MAX];
    if (npar < 1 || npar > PK_MAX || nx > PK_MAX) return -1;
    memset(S, 0, sizeof(double) * (size_t)nx * (size_t)npar);
    for (int k = 0; k < n; k++) {
        const double *x = X + (size_t)k * nx, *u = U + (size_t)k * c->nu, *Sk = S + (size_t)k * nx * npar;
        const double *u1 = U1 ? U1 + (size_t)k * c->nu : NULL;
        double *Sn = S + (size_t)(k + 1) * nx * npar, hk = h[k];
        for (int s = 0; s < 4; s++) {
            for (int i = 0; i < nx; i++) y[i] = x[i] + (s ? frac[s] * hk * ks[(s - 1) * nx + i] : 0.0);
            /* leaves the stage point set */
            if (eval_f(c, y, stage_input(c->nu, u, u1, s, mid), ks + s * nx)) return 1 + k;
            for (int a = 0; a < npar; a++) {
                const double *prev = s ? dk + ((s - 1) * npar + a) * nx : NULL;
                for (int i = 0; i < nx; i++) seed[i] = Sk[i * npar + a] + (prev ? frac[s] * hk * prev[i] : 0.0);
                if (eval_dfx(c, seed, dk + (s * npar + a) * nx)) return 1 + k;
            }
        }
        for (int a = 0; a < npar; a++) {
            const pk_ctx *cp = central ? pc + 2 * a : pc + a;
            if (rk4_step_ramp(cp, x, u, u1, hk, xn, xs, kp)) return 1 + k;
            for (int i = 0; i < nx; i++)
                dplus[i] = hk / 6.0 * (kp[i] + 2.0 * kp[nx + i] + 2.0 * kp[2 * nx + i] + kp[3 * nx + i]);
            if (central) {
                if (rk4_step_ramp(pc + 2 * a + 1, x, u, u1, hk, xn, xs, kp)) return 1 + k;
                for (int i = 0; i < nx; i++)
                    dminus[i] = hk / 6.0 * (kp[i] + 2.0 * kp[nx + i] + 2.0 * kp[2 * nx + i] + kp[3 * nx + i]);
            } else {
                for (int i = 0; i < nx; i++)
                    dminus[i] = hk / 6.0 * (ks[i] + 2.0 * ks[nx + i] + 2.0 * ks[2 * nx + i] + ks[3 * nx + i]);
            }
            double step = central ? 2.0 * dp[a] : dp[a];
            for (int i = 0; i < nx; i++) {
                double t = 0.0;
                for (int s = 0; s < 4; s++) t += w[s] * dk[(s * npar + a) * nx + i];
                Sn[i * npar + a] = Sk[i * npar + a] + hk / 6.0 * t + (dplus[i] - dminus[i]) / step;
            }
        }
    }
    return 0;
}

/* The same sensitivities, exactly, through the FMU's vector entry point (c->get_vdd, seeds on parameters):
 * direction a moves parameter vr_p[a] by 1 and the stage point by its tangent, so one call per stage gives
 *   dk_s[:, a] = f_x(y_s, u) (S_k[:, a] + c_s h dk_{s-1}[:, a]) + f_p(y_s, u)[:, a],
 * and S_{k+1} = S_k + h/6 sum_s w_s dk_s is F_x S_k + F_p to round-off (the derivative of the very RK4 map
 * that is iterated). Inputs U[k] held over step k, or with U1 non-NULL ramping from U[k] to U1[k] (the stages
 * at U[k], the midpoint, U1[k]; the inputs carry no tangent). Up to PK_VDD_MAXK parameters per call; more are
 * taken in chunks. Returns 0, -1 on bad
 * sizes or a missing entry point, or 1 + k at a refusal at grid index k. */
int pk_sensitivities_exact(const pk_ctx *c, int npar, const unsigned int *vr_p, int n, const double *h,
                           const double *X, const double *U, const double *U1, double *S)
{
    const int nx = c->nx, nu = c->nu, nz = nx + nu;
    static const double frac[4] = {0.0, 0.5, 0.5, 1.0};
    static const double w[4] = {1.0, 2.0, 2.0, 1.0};
    double z[PK_MAXZ], ks[4 * PK_MAX], seed[PK_MAXZ * PK_VDD_MAXK], pseed[PK_VDD_MAXK * PK_VDD_MAXK];
    double dk[4 * PK_MAX * PK_VDD_MAXK]; /* (stage, row, direction) */
    if (!c->get_vdd || npar < 1 || npar > PK_MAX || nx > PK_MAX || nz > PK_MAXZ) return -1;
    memset(S, 0, sizeof(double) * (size_t)nx * (size_t)npar);
    for (int k = 0; k < n; k++) {
        const double *x = X + (size_t)k * nx, *u = U + (size_t)k * nu, *Sk = S + (size_t)k * nx * npar;
        const double *u1 = U1 ? U1 + (size_t)k * nu : NULL;
        double *Sn = S + (size_t)(k + 1) * nx * npar, hk = h[k];
        for (int a0 = 0; a0 < npar; a0 += PK_VDD_MAXK) {
            const int K = npar - a0 < PK_VDD_MAXK ? npar - a0 : PK_VDD_MAXK;
            for (int a = 0; a < K; a++)
                for (int b = 0; b < K; b++) pseed[a * K + b] = a == b ? 1.0 : 0.0;
            for (int j = 0; j < nu; j++) {
                z[nx + j] = u[j];
                for (int a = 0; a < K; a++) seed[(nx + j) * K + a] = 0.0;
            }
            for (int s = 0; s < 4; s++) {
                const double *kprev = s ? ks + (s - 1) * nx : NULL, *dprev = s ? dk + (s - 1) * nx * K : NULL;
                if (u1 && s != 2) /* the stage's input: u at s = 0, the midpoint at s = 1 (and 2), u1 at s = 3 */
                    for (int j = 0; j < nu; j++) z[nx + j] = s == 0 ? u[j] : s == 1 ? 0.5 * (u[j] + u1[j]) : u1[j];
                for (int i = 0; i < nx; i++) {
                    z[i] = x[i] + (s ? frac[s] * hk * kprev[i] : 0.0);
                    for (int a = 0; a < K; a++)
                        seed[i * K + a] = Sk[i * npar + a0 + a] + (s ? frac[s] * hk * dprev[i * K + a] : 0.0);
                }
                if (c->get_vdd(c->component, c->vr_known, (size_t)nz, z, (size_t)K, seed, vr_p + a0, (size_t)K, pseed,
                               c->vr_der, (size_t)nx, ks + s * nx, dk + s * nx * K) > 1)
                    return 1 + k;
                if (!finite_all(ks + s * nx, nx) || !finite_all(dk + s * nx * K, nx * K)) return 1 + k;
            }
            for (int i = 0; i < nx; i++)
                for (int a = 0; a < K; a++) {
                    double t = 0.0;
                    for (int s = 0; s < 4; s++) t += w[s] * dk[(s * nx + i) * K + a];
                    Sn[i * npar + a0 + a] = Sk[i * npar + a0 + a] + hk / 6.0 * t;
                }
        }
    }
    return 0;
}

/* Outputs and their parameter sensitivities at n points, exactly (c->get_vdd): Y[k] (nout) the outputs
 * vr_out at (X[k], U[k]) and dY[k] (nout, npar) = g_x S[k] + g_p, S (n, nx, npar) the state sensitivities.
 * Returns 0, -1 on bad sizes or a missing entry point, or 1 + k at a refusal at point k. */
int pk_output_sensitivities(const pk_ctx *c, int npar, const unsigned int *vr_p, int nout, const unsigned int *vr_out,
                            int n, const double *X, const double *U, const double *S, double *Y, double *dY)
{
    const int nx = c->nx, nu = c->nu, nz = nx + nu;
    double z[PK_MAXZ], seed[PK_MAXZ * PK_VDD_MAXK], pseed[PK_VDD_MAXK * PK_VDD_MAXK];
    double dy[PK_MAX * PK_VDD_MAXK];
    if (!c->get_vdd || npar < 1 || npar > PK_MAX || nx > PK_MAX || nz > PK_MAXZ || nout < 1 || nout > PK_MAX)
        return -1;
    for (int k = 0; k < n; k++) {
        const double *Sk = S + (size_t)k * nx * npar;
        double *dYk = dY + (size_t)k * nout * npar;
        for (int i = 0; i < nx; i++) z[i] = X[(size_t)k * nx + i];
        for (int j = 0; j < nu; j++) z[nx + j] = U[(size_t)k * nu + j];
        for (int a0 = 0; a0 < npar; a0 += PK_VDD_MAXK) {
            const int K = npar - a0 < PK_VDD_MAXK ? npar - a0 : PK_VDD_MAXK;
            for (int a = 0; a < K; a++)
                for (int b = 0; b < K; b++) pseed[a * K + b] = a == b ? 1.0 : 0.0;
            for (int i = 0; i < nz; i++)
                for (int a = 0; a < K; a++) seed[i * K + a] = i < nx ? Sk[i * npar + a0 + a] : 0.0;
            if (c->get_vdd(c->component, c->vr_known, (size_t)nz, z, (size_t)K, seed, vr_p + a0, (size_t)K, pseed,
                           vr_out, (size_t)nout, Y + (size_t)k * nout, dy) > 1)
                return 1 + k;
            if (!finite_all(Y + (size_t)k * nout, nout) || !finite_all(dy, nout * K)) return 1 + k;
            for (int o = 0; o < nout; o++)
                for (int a = 0; a < K; a++) dYk[o * npar + a0 + a] = dy[o * K + a];
        }
    }
    return 0;
}

/* sum_i lam_i d^2 F_i / dz^2 of one RK4 step, exactly. With the stages
 *   y_s = x + c_s h k_{s-1},  k_s = f(y_s, u),  F = x + h/6 sum_s w_s k_s  (c = 0, 1/2, 1/2, 1; w = 1, 2, 2, 1),
 * the second-order chain rule through the stages (linear combinations have no second derivatives) gives
 *   H = sum_s Y_s^T (sum_i mu_s,i f_i''(y_s, u)) Y_s,
 * with Y_s = d(y_s, u)/dz the stage tangents, forward: Y_1 = I, dk_s/dz = f'(y_s, u) Y_s,
 * Y_{s+1} = I + c_{s+1} h dk_s/dz (state rows), and mu_s = dF.lam/dk_s the stage adjoints, backward:
 *   mu_4 = w_4 h/6 lam,  mu_s = w_s h/6 lam + c_{s+1} h f_x(y_{s+1}, u)^T mu_{s+1}.
 * f, f' and f'' (with respect to the FMU's states and the controlled inputs, unit seeds) come from one
 * call of the FMU's second-order entry point per stage. */
enum { PK_DD2_NP = PK_DD2_MAXZ * (PK_DD2_MAXZ + 1) / 2 };

/* f, f' (J, nx x nz) and f'' (Hf, nx x np packed) at the four RK4 stage points of (x, u), one call of the
 * FMU's second-order entry point per stage; kv the stage derivatives k_s. Stage s's J and Hf are stored at
 * J + s * nx * nz and Hf + s * nx * np. */
static int rk4_stage_derivatives(const pk_ctx *c, const double *x, const double *u, double h, double *kv,
                                 double *J, double *Hf)
{
    static const double frac[4] = {0.0, 0.5, 0.5, 1.0};
    const int nx = c->nx, nu = c->nu, nz = nx + nu, np = nz * (nz + 1) / 2;
    double zs[PK_DD2_MAXZ], seed[PK_DD2_MAXZ * PK_DD2_MAXZ];
    memset(seed, 0, sizeof(double) * nz * nz);
    for (int a = 0; a < nz; a++) seed[a * nz + a] = 1.0;
    for (int j = 0; j < nu; j++) zs[nx + j] = u[j];
    for (int s = 0; s < 4; s++) {
        for (int i = 0; i < nx; i++) zs[i] = x[i] + (s ? frac[s] * h * kv[(s - 1) * nx + i] : 0.0);
        if (c->get_dd2(c->component, c->vr_known, (size_t)nz, zs, (size_t)nz, seed, NULL, c->vr_der, (size_t)nx,
                       kv + s * nx, J + s * nx * nz, Hf + s * nx * np) > 1)
            return -1;
    }
    return 0;
}

/* The stage tangents Y[s] (nz x nz: state rows e_i + c_s h dk_{s-1}/dz, input rows e_{nx+j}) from the stage
 * Jacobians, and (Fz != NULL) the step's Jacobian Fz = [I 0] + h/6 sum_s w_s dk_s/dz (nx x nz). */
static void rk4_stage_tangents(int nx, int nu, const double *J, double h, double *Y, double *Fz)
{
    static const double frac[4] = {0.0, 0.5, 0.5, 1.0}, weight[4] = {1.0, 2.0, 2.0, 1.0};
    const int nz = nx + nu;
    double dk[PK_DD2_MAXZ * PK_DD2_MAXZ];
    if (Fz)
        for (int i = 0; i < nx; i++)
            for (int a = 0; a < nz; a++) Fz[i * nz + a] = (i == a ? 1.0 : 0.0);
    for (int s = 0; s < 4; s++) {
        double *Ys = Y + s * nz * nz;
        const double *Js = J + s * nx * nz;
        const double c = frac[s] * h;
        for (int i = 0; i < nz; i++)
            for (int a = 0; a < nz; a++) Ys[i * nz + a] = (i == a ? 1.0 : 0.0) + (s && i < nx ? c * dk[i * nz + a] : 0.0);
        /* dk_s = J_s Y_s = J_s + c J_s,x dk_{s-1} (the input rows of Y_s are the identity's; Y_0 = I) */
        double dn[PK_DD2_MAXZ * PK_DD2_MAXZ];
        for (int i = 0; i < nx; i++)
            for (int a = 0; a < nz; a++) {
                double v = Js[i * nz + a];
                if (s)
                    for (int q = 0; q < nx; q++) v += c * Js[i * nz + q] * dk[q * nz + a];
                dn[i * nz + a] = v;
                if (Fz) Fz[i * nz + a] += h / 6.0 * weight[s] * v;
            }
        memcpy(dk, dn, sizeof(double) * (size_t)(nx * nz));
    }
}

/* H = sum_s Y_s^T W_s Y_s, W_s = sum_i mu_s,i f_i''(stage s), from the stage derivatives (J, Hf) and the
 * stage tangents Y (rk4_stage_tangents) */
static void rk4_weighted_hessian_from_stages(int nx, int nu, const double *J, const double *Hf, const double *Y,
                                             double h, const double *lam, double *Hk)
{
    static const double frac[4] = {0.0, 0.5, 0.5, 1.0}, weight[4] = {1.0, 2.0, 2.0, 1.0};
    const int nz = nx + nu, np = nz * (nz + 1) / 2;
    double mu[4][PK_DD2_MAXZ], W[PK_DD2_MAXZ * PK_DD2_MAXZ], Wp[PK_DD2_NP];
    double WY[PK_DD2_MAXZ * PK_DD2_MAXZ];
    /* stage adjoints */
    for (int i = 0; i < nx; i++) mu[3][i] = weight[3] * h / 6.0 * lam[i];
    for (int s = 2; s >= 0; s--)
        for (int i = 0; i < nx; i++) {
            double v = 0.0;
            for (int q = 0; q < nx; q++) v += J[(s + 1) * nx * nz + q * nz + i] * mu[s + 1][q];
            mu[s][i] = weight[s] * h / 6.0 * lam[i] + frac[s + 1] * h * v;
        }
    memset(Hk, 0, sizeof(double) * nz * nz);
    for (int s = 0; s < 4; s++) {
        const double *Ys = Y + s * nz * nz, *Hs = Hf + s * nx * np;
        for (int q = 0; q < np; q++) Wp[q] = mu[s][0] * Hs[q];
        for (int i = 1; i < nx; i++)
            for (int q = 0; q < np; q++) Wp[q] += mu[s][i] * Hs[i * np + q];
        for (int a = 0, q = 0; a < nz; a++)
            for (int b = a; b < nz; b++, q++) W[a * nz + b] = W[b * nz + a] = Wp[q];
        int act[PK_DD2_MAXZ], m = 0; /* the variables f'' involves here (the positions, e.g., enter nothing) */
        for (int a = 0; a < nz; a++) {
            int nonzero = 0;
            for (int b = 0; b < nz; b++) nonzero |= W[a * nz + b] != 0.0;
            if (nonzero) act[m++] = a;
        }
        if (s == 0) { /* Y_0 = I */
            for (int a = 0; a < nz; a++)
                for (int b = a; b < nz; b++) Hk[a * nz + b] += W[a * nz + b];
            continue;
        }
        for (int i = 0; i < m; i++) /* WY = W Y_s on the rows and columns of W that are not zero */
            for (int b = 0; b < nz; b++) {
                double v = 0.0;
                for (int j = 0; j < m; j++) v += W[act[i] * nz + act[j]] * Ys[act[j] * nz + b];
                WY[i * nz + b] = v;
            }
        for (int a = 0; a < nz; a++)
            for (int b = a; b < nz; b++) {
                double v = 0.0;
                for (int i = 0; i < m; i++) v += Ys[act[i] * nz + a] * WY[i * nz + b];
                Hk[a * nz + b] += v;
            }
    }
    for (int a = 0; a < nz; a++)
        for (int b = 0; b < a; b++) Hk[a * nz + b] = Hk[b * nz + a];
}

static int rk4_weighted_hessian_exact(const pk_ctx *c, const double *x, const double *u, double h,
                                      const double *lam, double *Hk)
{
    double kv[4 * PK_DD2_MAXZ], J[4 * PK_DD2_MAXZ * PK_DD2_MAXZ], Hf[4 * PK_DD2_MAXZ * PK_DD2_NP];
    double Y[4 * PK_DD2_MAXZ * PK_DD2_MAXZ];
    if (rk4_stage_derivatives(c, x, u, h, kv, J, Hf)) return -1;
    rk4_stage_tangents(c->nx, c->nu, J, h, Y, NULL);
    rk4_weighted_hessian_from_stages(c->nx, c->nu, J, Hf, Y, h, lam, Hk);
    return 0; /* f, f', f'' are finite (the entry point refuses otherwise); lam is the caller's */
}

/* Doubles per grid point that pk_linearize_stages keeps for pk_weighted_hessians_stages (the stage
 * Jacobians, packed stage Hessians and stage tangents), 0 if the FMU gives no second derivatives for this nz. */
int pk_stage_size(const pk_ctx *c)
{
    int nx = c->nx, nz = nx + c->nu;
    if (!c->get_dd2 || nz > PK_DD2_MAXZ) return 0;
    return 4 * nx * (nz + nz * (nz + 1) / 2) + 4 * nz * nz;
}

/* pk_linearize from the FMU's second-order entry point: Xn[k], Fz[k] and, in S (n x pk_stage_size
 * doubles), the stage derivatives the exact second derivatives at the same points are then made of
 * (pk_weighted_hessians_stages: no further FMU call). Needs c->get_dd2 (returns -1 otherwise). */
int pk_linearize_stages(const pk_ctx *c, int n, const double *h, const double *X, const double *U, double *Xn,
                        double *Fz, double *S)
{
    const int nx = c->nx, nu = c->nu, nz = nx + nu, m = pk_stage_size(c);
    double kv[4 * PK_DD2_MAXZ];
    if (m == 0) return -1;
    for (int k = 0; k < n; k++) {
        const double *x = X + k * nx;
        double *J = S + (size_t)k * m, *Hf = J + 4 * nx * nz, *Y = Hf + 4 * nx * (nz * (nz + 1) / 2);
        double *xn = Xn + k * nx;
        if (rk4_stage_derivatives(c, x, U + k * nu, h[k], kv, J, Hf)) return 1 + k;
        for (int i = 0; i < nx; i++)
            xn[i] = x[i] + h[k] / 6.0 * (kv[i] + 2.0 * kv[nx + i] + 2.0 * kv[2 * nx + i] + kv[3 * nx + i]);
        if (!finite_all(xn, nx)) return 1 + k;
        rk4_stage_tangents(nx, nu, J, h[k], Y, Fz + (size_t)k * nx * nz);
    }
    return 0;
}

/* H[k] = sum_i Lam[k]_i d^2 F_i / dz^2 from the stage derivatives S of pk_linearize_stages at the same
 * grid points */
void pk_weighted_hessians_stages(const pk_ctx *c, int n, const double *h, const double *Lam, const double *S,
                                 double *H)
{
    const int nx = c->nx, nz = nx + c->nu, m = pk_stage_size(c);
    for (int k = 0; k < n; k++) {
        const double *J = S + (size_t)k * m, *Hf = J + 4 * nx * nz, *Y = Hf + 4 * nx * (nz * (nz + 1) / 2);
        rk4_weighted_hessian_from_stages(nx, c->nu, J, Hf, Y, h[k], Lam + k * nx, H + (size_t)k * nz * nz);
    }
}

/* Hk = sum_i Lam[k]_i d^2 F_i / dz^2 (nz x nz, symmetric). Exact (rk4_weighted_hessian_exact) when
 * the FMU provides second derivatives (c->get_dd2) and nz <= PK_DD2_MAXZ; rel and central are then
 * unused. Otherwise by differences of the exact
 * Fz^T Lam[k]; step eps_j = rel * max(1, |z_j|); central differences if central != 0,
 * otherwise forward differences (half the cost). Steps stay inside [zlo, zhi] (a variable's
 * min/max): a forward step that would cross the upper bound is taken backwards, a central pair
 * that would cross a bound is shifted inside. */
int pk_weighted_hessians(const pk_ctx *c, int n, const double *h, const double *X, const double *U,
                         const double *Lam, double rel, int central, double *H)
{
    int nx = c->nx, nu = c->nu, nz = nx + nu;
    double z[PK_MAXZ], zp[PK_MAXZ], g0[PK_MAXZ], g0p[PK_MAXZ], g1[PK_MAXZ], Hk[PK_MAXZ * PK_MAXZ];
    if (c->get_dd2 && nz <= PK_DD2_MAXZ) {
        for (int k = 0; k < n; k++)
            if (rk4_weighted_hessian_exact(c, X + k * nx, U + k * nu, h[k], Lam + k * nx, H + (size_t)k * nz * nz))
                return 1 + k;
        return 0;
    }
    for (int k = 0; k < n; k++) {
        const double *lam = Lam + k * nx;
        memcpy(z, X + k * nx, sizeof(double) * nx);
        memcpy(z + nx, U + k * nu, sizeof(double) * nu);
        if (!central && rk4_vjp(c, z, z + nx, h[k], lam, g0)) return 1 + k;
        for (int j = 0; j < nz; j++) {
            double eps = rel * fmax(1.0, fabs(z[j]));
            double lo = z[j], hi = z[j] + eps;       /* forward: from z to z + eps ... */
            if (central) {
                lo = z[j] - eps;
                if (lo < c->zlo[j]) { lo = c->zlo[j]; hi = lo + 2.0 * eps; }
                if (hi > c->zhi[j]) { hi = c->zhi[j]; lo = hi - 2.0 * eps; }
            } else if (hi > c->zhi[j]) {
                hi = z[j]; lo = z[j] - eps;          /* ... or backwards at the upper bound */
            }
            memcpy(zp, z, sizeof(double) * nz);
            if (central || lo != z[j]) {
                zp[j] = lo;
                if (rk4_vjp(c, zp, zp + nx, h[k], lam, g0p)) return 1 + k;
            }
            const double *ga = (central || lo != z[j]) ? g0p : g0;
            zp[j] = hi;
            double step = hi - lo; /* the step actually taken */
            if (hi == z[j]) memcpy(g1, g0, sizeof(double) * nz);
            else if (rk4_vjp(c, zp, zp + nx, h[k], lam, g1)) return 1 + k;
            for (int i = 0; i < nz; i++) Hk[i * nz + j] = (g1[i] - ga[i]) / step;
        }
        double *Ho = H + (size_t)k * nz * nz;
        for (int i = 0; i < nz; i++)
            for (int j = 0; j < nz; j++) Ho[i * nz + j] = 0.5 * (Hk[i * nz + j] + Hk[j * nz + i]);
    }
    return 0;
}

/* Open-loop simulation x_{k+1} = F(x_k, u_k), k < n, x_0 given in X[0] (fills X[1..n]). An input held over
 * several steps (the same U[k] as U[k-1]) is set once: the FMU keeps an input until it is set again. With U1
 * non-NULL the input ramps from U[k] to U1[k] over step k (each stage's input set, rk4_step_ramp). */
int pk_simulate(const pk_ctx *c, int n, const double *h, const double *U, const double *U1, double *X)
{
    const int nx = c->nx, nu = c->nu;
    static const double frac[4] = {0.0, 0.5, 0.5, 1.0};
    double y[PK_MAX], ks[4 * PK_MAX], xs[4 * PK_MAX];
    if (U1) {
        for (int k = 0; k < n; k++)
            if (rk4_step_ramp(c, X + (size_t)k * nx, U + (size_t)k * nu, U1 + (size_t)k * nu, h[k],
                              X + (size_t)(k + 1) * nx, xs, ks))
                return 1 + k;
        return 0;
    }
    for (int k = 0; k < n; k++) {
        const double *x = X + (size_t)k * nx, *u = U + (size_t)k * nu;
        if (nu > 0 && (k == 0 || memcmp(u, u - nu, sizeof(double) * (size_t)nu) != 0) &&
            c->set_real(c->component, c->vr_u, (size_t)nu, u) > 1)
            return 1 + k;
        for (int s = 0; s < 4; s++) {
            for (int i = 0; i < nx; i++) y[i] = x[i] + (s ? frac[s] * h[k] * ks[(s - 1) * nx + i] : 0.0);
            if (c->set_states(c->component, y, (size_t)nx) > 1 ||
                c->get_derivatives(c->component, ks + s * nx, (size_t)nx) > 1 || !finite_all(ks + s * nx, nx))
                return 1 + k;
        }
        double *xn = X + (size_t)(k + 1) * nx;
        for (int i = 0; i < nx; i++)
            xn[i] = x[i] + h[k] / 6.0 * (ks[i] + 2.0 * ks[nx + i] + 2.0 * ks[2 * nx + i] + ks[3 * nx + i]);
        if (!finite_all(xn, nx)) return 1 + k;
    }
    return 0;
}

/* The projection's input (19) at one grid point: u = mu + K (alpha - x), K (nu, nx) row major, clipped to
 * [ulo, uhi] where they are given (non-NULL) */
static void feedback_input(int nx, int nu, const double *mu, const double *K, const double *alpha, const double *x,
                           const double *ulo, const double *uhi, double *u)
{
    for (int i = 0; i < nu; i++) {
        double s = mu[i];
        for (int j = 0; j < nx; j++) s += K[i * nx + j] * (alpha[j] - x[j]);
        u[i] = ulo ? fmin(fmax(s, ulo[i]), uhi[i]) : s;
    }
}

/* Projection (19): x_{k+1} = F(x_k, u_k), u_k = mu_k + K_k (alpha_k - x_k),
 * x_0 given in X[0]. K is (n, nu, nx) row major. Fills X[1..n], U[0..n-1]. */
int pk_project(const pk_ctx *c, int n, const double *h, const double *alpha, const double *mu,
               const double *K, double *X, double *U)
{
    int nx = c->nx, nu = c->nu;
    double xs[4 * PK_MAX], ks[4 * PK_MAX];
    for (int k = 0; k < n; k++) {
        const double *x = X + k * nx, *a = alpha + k * nx, *Kk = K + (size_t)k * nu * nx;
        double *u = U + k * nu;
        feedback_input(nx, nu, mu + k * nu, Kk, a, x, NULL, NULL, u);
        if (!finite_all(u, nu)) return 1 + k;
        if (rk4_step(c, x, u, h[k], X + (k + 1) * nx, xs, ks)) return 1 + k;
    }
    return 0;
}

/* -------------------------------------------------------- Riccati sweeps */

/* small dense helpers, row major */
static void matmul(int m, int n, int p, const double *A, const double *B, double *C) /* C = A B */
{
    for (int i = 0; i < m; i++)
        for (int j = 0; j < p; j++) {
            double s = 0.0;
            for (int k = 0; k < n; k++) s += A[i * n + k] * B[k * p + j];
            C[i * p + j] = s;
        }
}

static void matTmul(int n, int m, int p, const double *A, const double *B, double *C) /* C = A^T B, A n x m */
{
    for (int i = 0; i < m; i++)
        for (int j = 0; j < p; j++) {
            double s = 0.0;
            for (int k = 0; k < n; k++) s += A[k * m + i] * B[k * p + j];
            C[i * p + j] = s;
        }
}

/* Cholesky of S (m x m) in place (lower); 0 if positive definite */
static int cholesky(int m, double *S)
{
    for (int j = 0; j < m; j++) {
        double d = S[j * m + j];
        for (int k = 0; k < j; k++) d -= S[j * m + k] * S[j * m + k];
        if (!(d > 0.0)) return -1;
        d = sqrt(d);
        S[j * m + j] = d;
        for (int i = j + 1; i < m; i++) {
            double s = S[i * m + j];
            for (int k = 0; k < j; k++) s -= S[i * m + k] * S[j * m + k];
            S[i * m + j] = s / d;
        }
    }
    return 0;
}

/* solves L L^T X = B for p right-hand sides (B m x p, overwritten) */
static void chol_solve(int m, int p, const double *L, double *B)
{
    for (int c = 0; c < p; c++) {
        for (int i = 0; i < m; i++) {
            double s = B[i * p + c];
            for (int k = 0; k < i; k++) s -= L[i * m + k] * B[k * p + c];
            B[i * p + c] = s / L[i * m + i];
        }
        for (int i = m - 1; i >= 0; i--) {
            double s = B[i * p + c];
            for (int k = i + 1; k < m; k++) s -= L[k * m + i] * B[k * p + c];
            B[i * p + c] = s / L[i * m + i];
        }
    }
}

/* One stage of the backward Riccati sweep with stage Hessian Wk: from (P, p) at k+1 to (P, p, G, g)
 * at k. Returns 0, -1 if the input block Huu is not positive definite, -2 on a non-finite result. */
static int lq_stage(int nx, int nu, const double *F, const double *Wk, const double *qk, const double *rk,
                    const double *Pn, const double *pn, double *Pk, double *pk, double *Gk, double *gk)
{
    int nz = nx + nu;
    double A[PK_MAX * PK_MAX] = {0}, B[PK_MAX * PK_MAX] = {0}, PA[PK_MAX * PK_MAX], PB[PK_MAX * PK_MAX];
    double Hxx[PK_MAX * PK_MAX], Huu[PK_MAX * PK_MAX], Hux[PK_MAX * PK_MAX], tmp[PK_MAX * PK_MAX];
    double gx[PK_MAX], gu[PK_MAX];
    for (int i = 0; i < nx; i++) {
        for (int j = 0; j < nx; j++) A[i * nx + j] = F[i * nz + j];
        for (int j = 0; j < nu; j++) B[i * nu + j] = F[i * nz + nx + j];
    }
    matmul(nx, nx, nx, Pn, A, PA);
    matmul(nx, nx, nu, Pn, B, PB);
    matTmul(nx, nx, nx, A, PA, Hxx);
    matTmul(nx, nu, nu, B, PB, Huu);
    matTmul(nx, nu, nx, B, PA, Hux);
    for (int i = 0; i < nx; i++)
        for (int j = 0; j < nx; j++) Hxx[i * nx + j] += Wk[i * nz + j];
    for (int i = 0; i < nu; i++) {
        for (int j = 0; j < nu; j++) Huu[i * nu + j] += Wk[(nx + i) * nz + nx + j];
        for (int j = 0; j < nx; j++) Hux[i * nx + j] += Wk[(nx + i) * nz + j];
    }
    matTmul(nx, nx, 1, A, pn, gx);
    matTmul(nx, nu, 1, B, pn, gu);
    for (int i = 0; i < nx; i++) gx[i] += qk[i];
    for (int i = 0; i < nu; i++) gu[i] += rk[i];
    /* symmetrize Huu before factoring */
    for (int i = 0; i < nu; i++)
        for (int j = 0; j < i; j++) Huu[i * nu + j] = Huu[j * nu + i] = 0.5 * (Huu[i * nu + j] + Huu[j * nu + i]);
    if (cholesky(nu, Huu)) return -1;
    memcpy(Gk, Hux, sizeof(double) * nu * nx);
    chol_solve(nu, nx, Huu, Gk);
    memcpy(gk, gu, sizeof(double) * nu);
    chol_solve(nu, 1, Huu, gk);
    /* P_k = Hxx - Hux^T G, p_k = gx - Hux^T g */
    matTmul(nu, nx, nx, Hux, Gk, tmp);
    for (int i = 0; i < nx; i++)
        for (int j = 0; j < nx; j++) Pk[i * nx + j] = Hxx[i * nx + j] - 0.5 * (tmp[i * nx + j] + tmp[j * nx + i]);
    matTmul(nu, nx, 1, Hux, gk, tmp);
    for (int i = 0; i < nx; i++) pk[i] = gx[i] - tmp[i];
    for (int i = 0; i < nx; i++)
        for (int j = 0; j < i; j++) Pk[i * nx + j] = Pk[j * nx + i] = 0.5 * (Pk[i * nx + j] + Pk[j * nx + i]);
    if (!finite_all(Pk, nx * nx) || !finite_all(pk, nx)) return -2;
    return 0;
}

/* Backward Riccati sweep of the LQ problem
 *   min sum_k q_k.z_k + r_k.v_k + 1/2 [z;v]^T W_k [z;v] + q_N.z_N + 1/2 z_N^T PN z_N,
 *   z_{k+1} = A_k z_k + B_k v_k,
 * with W (n, nz, nz), Fz = [A B] (n, nx, nz). Optimal v_k = -G_k z_k - g_k.
 * Returns 0, or 1 + k where the input Hessian block is not positive definite.
 * P (n+1, nx, nx) and p (n+1, nx) hold the value function. With q, r, W
 * zero-order terms absent this is the regulator Riccati equation.
 * If W1 is not NULL, a stage whose Huu is not positive definite with W_k is redone
 * with W1_k (mode[k] = 1; else mode[k] = 0); it fails only if that fails too. */
int pk_lq_backward2(int nx, int nu, int n, const double *Fz, const double *W, const double *W1, const double *q,
                    const double *r, const double *PN, const double *qN, double *P, double *p, double *G,
                    double *g, int *mode)
{
    int nz = nx + nu;
    memcpy(P + (size_t)n * nx * nx, PN, sizeof(double) * nx * nx);
    memcpy(p + (size_t)n * nx, qN, sizeof(double) * nx);
    for (int k = n - 1; k >= 0; k--) {
        const double *F = Fz + (size_t)k * nx * nz;
        const double *Pn = P + (size_t)(k + 1) * nx * nx, *pn = p + (size_t)(k + 1) * nx;
        double *Pk = P + (size_t)k * nx * nx, *pk = p + (size_t)k * nx;
        double *Gk = G + (size_t)k * nu * nx, *gk = g + (size_t)k * nu;
        int rc = lq_stage(nx, nu, F, W + (size_t)k * nz * nz, q + k * nx, r + k * nu, Pn, pn, Pk, pk, Gk, gk);
        if (mode) mode[k] = 0;
        if (rc == -1 && W1) {
            rc = lq_stage(nx, nu, F, W1 + (size_t)k * nz * nz, q + k * nx, r + k * nu, Pn, pn, Pk, pk, Gk, gk);
            if (mode) mode[k] = 1;
        }
        if (rc) return 1 + k;
    }
    return 0;
}

int pk_lq_backward(int nx, int nu, int n, const double *Fz, const double *W, const double *q, const double *r,
                   const double *PN, const double *qN, double *P, double *p, double *G, double *g)
{
    return pk_lq_backward2(nx, nu, n, Fz, W, NULL, q, r, PN, qN, P, p, G, g, NULL);
}

/* Forward pass of the LQ solution: z_0 = 0, v_k = -G_k z_k - g_k. */
void pk_lq_forward(int nx, int nu, int n, const double *Fz, const double *G, const double *g, double *Z, double *V)
{
    int nz = nx + nu;
    memset(Z, 0, sizeof(double) * nx);
    for (int k = 0; k < n; k++) {
        const double *F = Fz + (size_t)k * nx * nz, *Gk = G + (size_t)k * nu * nx;
        const double *z = Z + k * nx;
        double *v = V + k * nu, *zn = Z + (k + 1) * nx;
        for (int i = 0; i < nu; i++) {
            double s = -g[k * nu + i];
            for (int j = 0; j < nx; j++) s -= Gk[i * nx + j] * z[j];
            v[i] = s;
        }
        for (int i = 0; i < nx; i++) {
            double s = 0.0;
            for (int j = 0; j < nx; j++) s += F[i * nz + j] * z[j];
            for (int j = 0; j < nu; j++) s += F[i * nz + nx + j] * v[j];
            zn[i] = s;
        }
    }
}

/* Closed-loop costate of the projection (discrete form of the adjoint of
 * (19)): lam_N = qN, lam_k = (A_k - B_k K_k)^T lam_{k+1} + q_k - K_k^T r_k. */
void pk_costate(int nx, int nu, int n, const double *Fz, const double *K, const double *q, const double *r,
                const double *qN, double *Lam)
{
    int nz = nx + nu;
    memcpy(Lam + (size_t)n * nx, qN, sizeof(double) * nx);
    for (int k = n - 1; k >= 0; k--) {
        const double *F = Fz + (size_t)k * nx * nz, *Kk = K + (size_t)k * nu * nx;
        const double *ln = Lam + (k + 1) * nx;
        double bl[PK_MAX];
        for (int j = 0; j < nu; j++) {
            double s = r[k * nu + j];
            for (int i = 0; i < nx; i++) s += F[i * nz + nx + j] * ln[i];
            bl[j] = s; /* B^T lam + r */
        }
        for (int j = 0; j < nx; j++) {
            double s = q[k * nx + j];
            for (int i = 0; i < nx; i++) s += F[i * nz + j] * ln[i];
            for (int i = 0; i < nu; i++) s -= Kk[i * nx + j] * bl[i];
            Lam[k * nx + j] = s;
        }
    }
}

/* ------------------------------------------- projection inside constraints */

/* guard row g (6 numbers: ia, i, i2, i3, lever, bound) at z = (x, u): ia < 0: z[i] - bound;
 * else the speed along a wheel steered by z[ia]: cos z[ia] z[i] + sin z[ia] (z[i2] + lever z[i3]) - bound */
static double guard_value(const double *g, const double *x, const double *u, int nx)
{
    int ia = (int)g[0], i = (int)g[1], i2 = (int)g[2], i3 = (int)g[3];
#define PK_Z(j) ((j) < nx ? x[(j)] : u[(j) - nx])
    if (ia < 0) return PK_Z(i) - g[5];
    double a = PK_Z(ia);
    return cos(a) * PK_Z(i) + sin(a) * (PK_Z(i2) + g[4] * PK_Z(i3)) - g[5];
#undef PK_Z
}

/* Projection (19) with the saturated tracking law u_k = min(max(mu_k + K_k (alpha_k - x_k), ulo), uhi)
 * and ng guards checked at every RK4 stage point before the FMU is evaluated there. Returns 0, 1 + k
 * if the FMU refused at grid index k, or -(1 + k) if a guard failed there (the FMU was not called). */
int pk_project_constrained(const pk_ctx *c, int n, const double *h, const double *alpha, const double *mu,
                           const double *K, const double *ulo, const double *uhi, int ng, const double *guards,
                           double *X, double *U)
{
    int nx = c->nx, nu = c->nu;
    static const double frac[4] = {0.0, 0.5, 0.5, 1.0};
    double xs[PK_MAX], ks[4 * PK_MAX];
    for (int k = 0; k < n; k++) {
        const double *x = X + k * nx, *a = alpha + k * nx, *Kk = K + (size_t)k * nu * nx;
        double *u = U + k * nu;
        feedback_input(nx, nu, mu + k * nu, Kk, a, x, ulo, uhi, u);
        if (!finite_all(u, nu)) return 1 + k;
        for (int s = 0; s < 4; s++) {
            for (int i = 0; i < nx; i++) xs[i] = x[i] + (s ? frac[s] * h[k] * ks[(s - 1) * nx + i] : 0.0);
            for (int j = 0; j < ng; j++)
                if (!(guard_value(guards + 6 * j, xs, u, nx) >= 0.0)) return -(1 + k);
            if (eval_f(c, xs, u, ks + s * nx)) return 1 + k;
        }
        double *xn = X + (k + 1) * nx;
        for (int i = 0; i < nx; i++)
            xn[i] = x[i] + h[k] / 6.0 * (ks[i] + 2.0 * ks[nx + i] + 2.0 * ks[2 * nx + i] + ks[3 * nx + i]);
        if (!finite_all(xn, nx)) return 1 + k;
    }
    return 0;
}
