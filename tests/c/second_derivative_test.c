/* C test of ltcar_fmi2GetSecondDirectionalDerivative, through the FMU binary (dlopen), for every
 * variant and both loss-function forms:
 *
 *   - its values and first derivatives equal fmi2GetDerivatives and fmi2GetDirectionalDerivative;
 *   - its second derivatives f''[s_a, s_b] along random seed directions equal central differences,
 *     along s_b, of the exact first derivatives f' s_a (fmi2GetDirectionalDerivative) to their
 *     truncation error: the error falls like h^2 (about 100x for 10x smaller h) until round-off;
 *   - second-order seeds compose: with seeds S_ab the result is f''[s_a, s_b] + f' S_ab;
 *   - bad input (v_x below v_min, a singular extended mass matrix, NaN seeds or values, an input out of
 *     range, too many seeds, a known that is not a state or input, a call before initialization) is
 *     refused with fmi2Error and a logged message naming the problem.
 *
 *   second_derivative_test LIB.so modelDescription.xml
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "importer.h"

typedef fmi2Status second_fn(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[], size_t,
                             const fmi2Real[], const fmi2Real[], const fmi2ValueReference[], size_t, fmi2Real[],
                             fmi2Real[], fmi2Real[]);

enum { NX = 6, NU = 3, NZ = NX + NU, K = 3, P = K * (K + 1) / 2 };
_Static_assert(NZ == 9, "random_model_point fills the 6 states and 3 inputs");
#define PAIR(n, a, b) ((a) * (2 * (n) - (a) + 1) / 2 + (b) - (a))

typedef struct {
    Fmu fmu;
    ModelDescription md;
    second_fn *second;
    fmi2ValueReference known[NZ], der[NX], load_front, det;
} T;

static fmi2Component me_instance(T *t, LogCapture *lc, int variant, int loss, int initialize)
{
    fmi2Component c = fmu_instantiate(&t->fmu, &t->md, fmi2ModelExchange, "second", lc);
    if (!c) return NULL;
    fmi2ValueReference vr[2] = {md_vr(&t->md, "variant"), md_vr(&t->md, "loss_function_form")};
    fmi2Integer val[2] = {variant, loss};
    if (t->fmu.SetInteger(c, vr, 2, val) != fmi2OK) { t->fmu.FreeInstance(c); return NULL; }
    if (initialize && (fmu_initialize(&t->fmu, c, 0.0) != fmi2OK || t->fmu.EnterContinuousTimeMode(c) != fmi2OK)) {
        t->fmu.FreeInstance(c);
        return NULL;
    }
    return c;
}

/* f and J s (6 derivatives) at z through the standard FMI functions */
static int first_order(T *t, fmi2Component c, const double z[NZ], const double s[NZ], double f[NX], double df[NX])
{
    if (t->fmu.SetContinuousStates(c, z, NX) != fmi2OK) return -1;
    if (t->fmu.SetReal(c, t->known + NX, NU, z + NX) != fmi2OK) return -1;
    if (f && t->fmu.GetDerivatives(c, f, NX) != fmi2OK) return -1;
    return t->fmu.GetDirectionalDerivative(c, t->der, NX, t->known, NZ, s, df) == fmi2OK ? 0 : -1;
}

static void test_accuracy(T *t, int variant, int loss, int n_points)
{
    LogCapture lc;
    capture_init(&lc);
    fmi2Component c = me_instance(t, &lc, variant, loss, 1);
    if (!check(c != NULL, "variant %d, loss form %d: instance initialized", variant, loss)) return;
    Rng r = {0x5eed0000u + 10u * (unsigned)variant + (unsigned)loss};
    static const double steps[3] = {1e-2, 1e-3, 1e-4};
    double worst_val = 0, worst_first = 0, worst_comp = 0, worst_ratio = 0, worst_final = 0, worst_unit = 0;
    double worst_paths = 0;
    int failures = 0;
    for (int q = 0; q < n_points; q++) {
        double z[NZ], s[NZ * K], S2[NZ * P], f[NX], df[NX * K], d2f[NX * P];
        random_model_point(&r, z);
        random_model_seeds(&r, s, K);
        if (t->second(c, t->known, NZ, z, K, s, NULL, t->der, NX, f, df, d2f) != fmi2OK) {
            failures++;
            note("point %d refused: %s", q, lc.text);
            continue;
        }
        /* values and first derivatives against the standard functions */
        double f0[NX], sa[NZ], dfa[NX];
        double fscale = 1e-300, dscale = 1e-300, e_val = 0, e_first = 0;
        for (int a = 0; a < K; a++) {
            for (int i = 0; i < NZ; i++) sa[i] = s[i * K + a];
            if (first_order(t, c, z, sa, f0, dfa)) { failures++; break; }
            for (int i = 0; i < NX; i++) {
                fscale = fmax(fscale, fabs(f0[i]));
                dscale = fmax(dscale, fabs(dfa[i]));
                e_val = fmax(e_val, fabs(f[i] - f0[i]));
                e_first = fmax(e_first, fabs(df[i * K + a] - dfa[i]));
            }
        }
        worst_val = fmax(worst_val, e_val / fscale);
        worst_first = fmax(worst_first, e_first / dscale);
        /* second derivatives against central differences of exact first derivatives */
        double err[3] = {0, 0, 0}, d2scale = 1e-300;
        for (int k = 0; k < NX * P; k++) d2scale = fmax(d2scale, fabs(d2f[k]));
        for (int m = 0; m < 3; m++) {
            for (int b = 0; b < K; b++) {
                double zp[NZ], zm[NZ], dp[NX], dm[NX];
                for (int i = 0; i < NZ; i++) { zp[i] = z[i] + steps[m] * s[i * K + b]; zm[i] = z[i] - steps[m] * s[i * K + b]; }
                for (int a = 0; a < K; a++) {
                    for (int i = 0; i < NZ; i++) sa[i] = s[i * K + a];
                    if (first_order(t, c, zp, sa, NULL, dp) || first_order(t, c, zm, sa, NULL, dm)) { failures++; continue; }
                    int ab = a <= b ? PAIR(K, a, b) : PAIR(K, b, a);
                    for (int i = 0; i < NX; i++)
                        err[m] = fmax(err[m], fabs((dp[i] - dm[i]) / (2.0 * steps[m]) - d2f[i * P + ab]));
                }
            }
            err[m] /= d2scale;
        }
        /* truncation error O(h^2): 10x smaller step, ~100x smaller error, until round-off (~1e-10 here) */
        double ratio = err[1] / fmax(err[0], 1e-300);
        int shrinks = err[1] <= 0.03 * err[0] || err[1] < 1e-9;
        worst_ratio = fmax(worst_ratio, err[1] < 1e-9 ? 0.0 : ratio);
        worst_final = fmax(worst_final, fmin(err[1], err[2]));
        if (!shrinks || fmin(err[1], err[2]) > 1e-6 || e_val > 1e-14 * fscale || e_first > 1e-12 * dscale) {
            failures++;
            note("point %d: rel. errors %.2e (h=1e-2) %.2e (h=1e-3) %.2e (h=1e-4), value %.1e, first %.1e", q,
                 err[0], err[1], err[2], e_val / fscale, e_first / dscale);
        }
        /* composition: second-order seeds S add f' S_ab */
        Rng r2 = {(uint64_t)q + 99u};
        for (int k = 0; k < NZ * P; k++) S2[k] = 0.1 * rng_range(&r2, -1.0, 1.0);
        double f2[NX], df2[NX * K], d2f2[NX * P];
        if (t->second(c, t->known, NZ, z, K, s, S2, t->der, NX, f2, df2, d2f2) != fmi2OK) { failures++; continue; }
        double e_comp = 0;
        for (int ab = 0; ab < P; ab++) {
            double sab[NZ], dsab[NX];
            for (int i = 0; i < NZ; i++) sab[i] = S2[i * P + ab];
            if (first_order(t, c, z, sab, NULL, dsab)) { failures++; break; }
            for (int i = 0; i < NX; i++)
                e_comp = fmax(e_comp, fabs(d2f2[i * P + ab] - d2f[i * P + ab] - dsab[i]) / fmax(d2scale, fabs(dsab[i])));
        }
        worst_comp = fmax(worst_comp, e_comp);
        if (e_comp > 1e-12) { failures++; note("point %d: composition error %.2e", q, e_comp); }
        /* unit seeds (the sparse path: most quantities depend on few variables) give the full Hessian,
         * which contracted with the seeds is the result along them */
        double I9[NZ * NZ] = {0}, fI[NX], dfI[NX * NZ], HI[NX * NZ * (NZ + 1) / 2], e_unit = 0;
        for (int i = 0; i < NZ; i++) I9[i * NZ + i] = 1.0;
        if (t->second(c, t->known, NZ, z, NZ, I9, NULL, t->der, NX, fI, dfI, HI) != fmi2OK) { failures++; continue; }
        for (int o = 0; o < NX; o++)
            for (int a = 0; a < K; a++)
                for (int b = a; b < K; b++) {
                    double v = 0;
                    for (int i = 0; i < NZ; i++)
                        for (int j = 0; j < NZ; j++) {
                            int ij = i <= j ? PAIR(NZ, i, j) : PAIR(NZ, j, i);
                            v += HI[o * NZ * (NZ + 1) / 2 + ij] * s[i * K + a] * s[j * K + b];
                        }
                    e_unit = fmax(e_unit, fabs(v - d2f[o * P + PAIR(K, a, b)]) / d2scale);
                }
        /* nine dense seed directions: every quantity depends on all nine, more than the fast windowed
         * numbers hold, so the FMU evaluates with the full ones; the same Hessian */
        double S9[NZ * NZ], f9[NX], df9[NX * NZ], H9[NX * NZ * (NZ + 1) / 2];
        for (int k = 0; k < NZ * NZ; k++) S9[k] = rng_range(&r2, -1.0, 1.0);
        if (t->second(c, t->known, NZ, z, NZ, S9, NULL, t->der, NX, f9, df9, H9) != fmi2OK) { failures++; continue; }
        for (int o = 0; o < NX; o++)
            for (int a = 0; a < NZ; a++)
                for (int b = a; b < NZ; b++) {
                    double v = 0, h9 = H9[o * NZ * (NZ + 1) / 2 + PAIR(NZ, a, b)];
                    for (int i = 0; i < NZ; i++)
                        for (int j = 0; j < NZ; j++) {
                            int ij = i <= j ? PAIR(NZ, i, j) : PAIR(NZ, j, i);
                            v += HI[o * NZ * (NZ + 1) / 2 + ij] * S9[i * NZ + a] * S9[j * NZ + b];
                        }
                    e_unit = fmax(e_unit, fabs(v - h9) / fmax(1.0, fabs(v)));
                }
        worst_unit = fmax(worst_unit, e_unit);
        if (e_unit > 1e-12) { failures++; note("point %d: unit-seed Hessian contracted differs by %.2e", q, e_unit); }
        /* the state derivatives alone are solved from the values' factors (ad2.h); with an output among the
         * unknowns the whole model runs in second-order arithmetic: the same state derivatives */
        fmi2ValueReference with_outputs[NX + 2];
        for (int i = 0; i < NX; i++) with_outputs[i] = t->der[i];
        with_outputs[NX] = t->load_front;
        with_outputs[NX + 1] = t->det;
        double fo[NX + 2], dfo[(NX + 2) * NZ], Ho[(NX + 2) * NZ * (NZ + 1) / 2], e_paths = 0, hscale = 1e-300;
        if (t->second(c, t->known, NZ, z, NZ, I9, NULL, with_outputs, NX + 2, fo, dfo, Ho) != fmi2OK) {
            failures++;
            note("point %d with outputs refused: %s", q, lc.text);
            continue;
        }
        for (int k = 0; k < NX * NZ * (NZ + 1) / 2; k++) hscale = fmax(hscale, fabs(HI[k]));
        for (int k = 0; k < NX; k++) e_paths = fmax(e_paths, fabs(fo[k] - fI[k]) / fmax(1.0, fabs(fI[k])));
        for (int k = 0; k < NX * NZ; k++) e_paths = fmax(e_paths, fabs(dfo[k] - dfI[k]) / fmax(1.0, fabs(dfI[k])));
        for (int k = 0; k < NX * NZ * (NZ + 1) / 2; k++) e_paths = fmax(e_paths, fabs(Ho[k] - HI[k]) / hscale);
        worst_paths = fmax(worst_paths, e_paths);
        if (e_paths > 1e-12) { failures++; note("point %d: state derivatives with outputs differ by %.2e", q, e_paths); }
    }
    check(failures == 0, "variant %d, loss form %d, %d random points x %d seed directions: value = GetDerivatives "
          "(%.1e), first = GetDirectionalDerivative (%.1e), second vs central differences of exact first: error "
          "ratio h=1e-3/h=1e-2 <= %.4f (O(h^2): 0.01), best error %.1e; second-order seeds compose (%.1e); unit "
          "seeds and nine dense seeds give the same Hessian (%.1e); with outputs asked, the same state "
          "derivatives (%.1e)", variant, loss, n_points, K, worst_val, worst_first, worst_ratio,
          worst_final, worst_comp, worst_unit, worst_paths);
    t->fmu.FreeInstance(c);
}

/* A full 9 x 9 Hessian (identity seeds): symmetric by construction, x and y do not enter f */
static void test_full_hessian(T *t)
{
    LogCapture lc;
    capture_init(&lc);
    fmi2Component c = me_instance(t, &lc, 1, 1, 1);
    if (!check(c != NULL, "full Hessian: instance initialized")) return;
    double z[NZ] = {0, 0, 0.3, 20, 0.4, 0.3, 0.05, 0.02, 0.03}, s[NZ * NZ] = {0};
    for (int i = 0; i < NZ; i++) s[i * NZ + i] = 1.0;
    double f[NX], df[NX * NZ], d2f[NX * NZ * (NZ + 1) / 2];
    fmi2Status st = t->second(c, t->known, NZ, z, NZ, s, NULL, t->der, NX, f, df, d2f);
    double xy = 0, other = 0;
    for (int i = 0; i < NX; i++)
        for (int a = 0; a < NZ; a++)
            for (int b = a; b < NZ; b++) {
                double v = fabs(d2f[i * NZ * (NZ + 1) / 2 + PAIR(NZ, a, b)]);
                if (a < 2) xy = fmax(xy, v); else other = fmax(other, v);
            }
    check(st == fmi2OK && xy == 0.0 && other > 0.0, "nSeeds = 9 (identity): full Hessian of the 6 derivatives, "
          "rows of x and y exactly zero (%g), others not (max %g)", xy, other);
    t->fmu.FreeInstance(c);
}

static void expect_refusal(T *t, const char *what, const char *needle, int initialize, const double z[NZ],
                           size_t n_seeds, const double *s, const double *s2, const fmi2ValueReference *known,
                           double h_cog)
{
    LogCapture lc;
    capture_init(&lc);
    fmi2Component c = me_instance(t, &lc, 1, 1, 0);
    if (!c) { check(0, "%s: instance", what); return; }
    if (h_cog > 0) {
        fmi2ValueReference vr = md_vr(&t->md, "h");
        t->fmu.SetReal(c, &vr, 1, &h_cog);
    }
    if (initialize && (fmu_initialize(&t->fmu, c, 0.0) != fmi2OK || t->fmu.EnterContinuousTimeMode(c) != fmi2OK)) {
        check(0, "%s: initialization: %s", what, lc.text);
        t->fmu.FreeInstance(c);
        return;
    }
    capture_clear(&lc);
    double f[NX], df[NX * NZ], d2f[NX * NZ * (NZ + 1) / 2];
    fmi2Status st = t->second(c, known ? known : t->known, NZ, z, n_seeds, s, s2, t->der, NX, f, df, d2f);
    check(st == fmi2Error && lc.errors > 0 && capture_has(&lc, needle) &&
          capture_has(&lc, "ltcar_fmi2GetSecondDirectionalDerivative"),
          "%s: %s, logged \"%s\"", what, status_name(st), lc.text);
    t->fmu.FreeInstance(c);
}

static void test_refusals(T *t)
{
    double z[NZ] = {0, 0, 0, 20, 0, 0, 0, 0, 0}, s[NZ * K], s2[NZ * P] = {0};
    for (int i = 0; i < NZ * K; i++) s[i] = 0.1 * (i % 5);
    double zslow[NZ], zbad[NZ], zrange[NZ], snan[NZ * K], s2nan[NZ * P];
    memcpy(zslow, z, sizeof z); zslow[3] = 0.5;
    memcpy(zbad, z, sizeof z); zbad[4] = NAN;
    memcpy(zrange, z, sizeof z); zrange[8] = -1.078;
    memcpy(snan, s, sizeof s); snan[7] = NAN;
    memcpy(s2nan, s2, sizeof s2); s2nan[5] = NAN;
    expect_refusal(t, "v_x = 0.5 m/s < v_min", "below minimum speed", 1, zslow, K, s, NULL, NULL, 0);
    expect_refusal(t, "NaN first-order seed", "seed dvKnown[7]", 1, z, K, snan, NULL, NULL, 0);
    expect_refusal(t, "NaN second-order seed", "seed d2vKnown[5]", 1, z, K, s, s2nan, NULL, 0);
    expect_refusal(t, "NaN v_y", "known v_y = nan is not a finite number", 1, zbad, K, s, NULL, NULL, 0);
    expect_refusal(t, "kappa_rear = -1.078", "kappa_rear = -1.0780000000000001 is outside its range [-1, 1]", 1,
                   zrange, K, s, NULL, NULL, 0);
    expect_refusal(t, "nSeeds = 10", "nSeeds = 10", 1, z, 10, s, NULL, NULL, 0);
    expect_refusal(t, "before initialization", "must not be called when the instance is in instantiated", 0, z, K, s,
                   NULL, NULL, 0);
    fmi2ValueReference known[NZ];
    memcpy(known, t->known, sizeof known);
    known[4] = md_vr(&t->md, "m");
    expect_refusal(t, "a parameter as known", "is not a continuous state or an input", 1, z, K, s, NULL, known, 0);
    known[4] = t->known[3];
    expect_refusal(t, "v_x given twice", "known v_x is given twice", 1, z, K, s, NULL, known, 0);
    double zsing[NZ] = {0, 0, 0, 20, 0, 0, 0, -1.0, 1.0};
    expect_refusal(t, "centre of mass height 20 m, full braking front, traction rear", "singular extended mass matrix",
                   1, zsing, K, s, NULL, NULL, 20.0);
    double zfront[NZ] = {0, 0, 0, 5, 0, 0, 1.45, 0, 0}; /* steered almost across the direction of travel */
    expect_refusal(t, "front contact point slower than v_min", "front contact-point speed", 1, zfront, K, s, NULL,
                   NULL, 0);
}

int main(int argc, char **argv)
{
    T *t = calloc(1, sizeof *t);
    void *sym = NULL;
    const int opened = t ? open_extension(argc, argv, &t->md, &t->fmu, "ltcar_fmi2GetSecondDirectionalDerivative", &sym) : 2;
    if (opened) { free(t); return opened; }
    if (!sym) return check_summary();
    memcpy(&t->second, &sym, sizeof sym);
    model_vrs(&t->md, t->known, t->der);
    t->load_front = md_vr(&t->md, "load_front");
    t->det = md_vr(&t->md, "det_extended_mass_matrix");
    printf("C test of the second directional derivatives: %s\n", argv[1]);
    for (int variant = 1; variant <= 3; variant++)
        for (int loss = 1; loss <= 2; loss++) test_accuracy(t, variant, loss, 8);
    test_full_hessian(t);
    test_refusals(t);
    int rc = check_summary();
    fmu_unload(&t->fmu);
    free(t);
    return rc;
}
