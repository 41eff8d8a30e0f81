/* C test of ltcar_fmi2GetVectorDirectionalDerivative, through the FMU binary (dlopen), for every variant
 * and both loss-function forms:
 *
 *   - its values equal fmi2GetDerivatives and fmi2GetReal (derivatives and outputs), and the state
 *     derivatives asked alone equal those asked with the outputs, bit for bit;
 *   - with seeds on states and inputs only, each direction's derivative equals fmi2GetDirectionalDerivative;
 *   - with seeds on parameters too (random parameters of the equations, dense random seeds), each
 *     direction's derivative equals central differences of the values along the direction, the
 *     parameters moved on separate instances (set before initialization, as an importer does), to their
 *     truncation error: the error falls like h^2 (about 100x for 10x smaller h) until round-off;
 *   - bad input (too many seeds, a parameter that the equations do not use or that is not a parameter,
 *     a parameter given twice, NaN seeds or values, v_x below v_min, a call before initialization) is
 *     refused with fmi2Error and a logged message naming the problem.
 *
 *   vector_derivative_test LIB.so modelDescription.xml
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "importer.h"

typedef fmi2Status vector_fn(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[], size_t,
                             const fmi2Real[], const fmi2ValueReference[], size_t, const fmi2Real[],
                             const fmi2ValueReference[], size_t, fmi2Real[], fmi2Real[]);

enum { NX = 6, NU = 3, NZ = NX + NU, K = 6, NP = 6, NPAR = 35, NOUT = 6, NUNK = NX + NOUT };
_Static_assert(NZ == 9, "random_model_point fills the 6 states and 3 inputs");

/* the parameters of the model's equations (every real parameter but thresholds and solver settings) */
static const char *const PARAMETERS[NPAR] = {
    "m", "a", "b", "h", "I_zz", "I_xz", "g",
    "d_x_front", "c_x_front", "b_x_front", "e_x_front", "c_xbeta_front", "r_bx1_front", "r_bx2_front",
    "d_y_front", "c_y_front", "b_y_front", "e_y_front", "c_ykappa_front", "r_by1_front", "r_by2_front",
    "d_x_rear", "c_x_rear", "b_x_rear", "e_x_rear", "c_xbeta_rear", "r_bx1_rear", "r_bx2_rear",
    "d_y_rear", "c_y_rear", "b_y_rear", "e_y_rear", "c_ykappa_rear", "r_by1_rear", "r_by2_rear"};
static const char *const OUTPUTS[NOUT] = {"load_front", "load_rear", "a_y", "tire_force_front_y", "beta_front",
                                          "det_extended_mass_matrix"};

typedef struct {
    Fmu fmu;
    ModelDescription md;
    vector_fn *vector;
    fmi2ValueReference known[NZ], unknown[NUNK], par[NPAR];
    double par_start[NPAR];
} T;

/* An ME instance of the variant and loss form, with np parameters set to values (before initialization) */
static fmi2Component me_instance(T *t, LogCapture *lc, int variant, int loss, int initialize,
                                 const fmi2ValueReference *pvr, const double *pval, size_t np)
{
    fmi2Component c = fmu_instantiate(&t->fmu, &t->md, fmi2ModelExchange, "vector", lc);
    if (!c) return NULL;
    fmi2ValueReference vr[2] = {md_vr(&t->md, "variant"), md_vr(&t->md, "loss_function_form")};
    fmi2Integer val[2] = {variant, loss};
    if (t->fmu.SetInteger(c, vr, 2, val) != fmi2OK || (np && t->fmu.SetReal(c, pvr, np, pval) != fmi2OK)) {
        t->fmu.FreeInstance(c);
        return NULL;
    }
    if (initialize && (fmu_initialize(&t->fmu, c, 0.0) != fmi2OK || t->fmu.EnterContinuousTimeMode(c) != fmi2OK)) {
        t->fmu.FreeInstance(c);
        return NULL;
    }
    return c;
}

/* derivatives and outputs (the unknowns) at z through the standard FMI functions */
static int values_at(T *t, fmi2Component c, const double z[NZ], double y[NUNK])
{
    if (t->fmu.SetContinuousStates(c, z, NX) != fmi2OK) return -1;
    if (t->fmu.SetReal(c, t->known + NX, NU, z + NX) != fmi2OK) return -1;
    return t->fmu.GetReal(c, t->unknown, NUNK, y) == fmi2OK ? 0 : -1;
}

static void test_accuracy(T *t, int variant, int loss, int n_points)
{
    LogCapture lc;
    capture_init(&lc);
    fmi2Component c = me_instance(t, &lc, variant, loss, 1, NULL, NULL, 0);
    if (!check(c != NULL, "variant %d, loss form %d: instance initialized", variant, loss)) return;
    Rng r = {0x7ec70000u + 10u * (unsigned)variant + (unsigned)loss};
    static const double steps[3] = {1e-2, 1e-3, 1e-4};
    double worst_val = 0, worst_dd = 0, worst_ratio = 0, worst_final = 0;
    int failures = 0, compared = 0;
    for (int q = 0; q < n_points; q++) {
        double z[NZ], s[NZ * K], y[NUNK], dy[NUNK * K], y0[NUNK];
        random_model_point(&r, z);
        random_model_seeds(&r, s, K);
        /* values, and states/inputs only: GetDerivatives, GetReal and GetDirectionalDerivative */
        if (t->vector(c, t->known, NZ, z, K, s, NULL, 0, NULL, t->unknown, NUNK, y, dy) != fmi2OK ||
            values_at(t, c, z, y0)) {
            failures++;
            note("point %d refused: %s", q, lc.text);
            capture_clear(&lc);
            continue;
        }
        double e_val = 0, e_dd = 0;
        for (int i = 0; i < NUNK; i++) e_val = fmax(e_val, fabs(y[i] - y0[i]) / fmax(1.0, fabs(y0[i])));
        for (int a = 0; a < K; a++) {
            double sa[NZ], d[NUNK];
            for (int i = 0; i < NZ; i++) sa[i] = s[i * K + a];
            if (t->fmu.GetDirectionalDerivative(c, t->unknown, NUNK, t->known, NZ, sa, d) != fmi2OK) { failures++; break; }
            for (int i = 0; i < NUNK; i++) e_dd = fmax(e_dd, fabs(dy[i * K + a] - d[i]) / fmax(1.0, fabs(d[i])));
        }
        worst_val = fmax(worst_val, e_val);
        worst_dd = fmax(worst_dd, e_dd);
        if (e_val > 1e-15 || e_dd > 1e-12) {
            failures++;
            note("point %d: value differs by %.2e, state/input derivative by %.2e", q, e_val, e_dd);
        }
        /* NP random parameters of the equations, dense random seeds (up to 10 % of the start value) */
        fmi2ValueReference pvr[NP];
        double pseed[NP * K], pstart[NP];
        for (int k = 0; k < NP; k++) {
            int pick, dup;
            do {
                pick = (int)rng_below(&r, NPAR);
                dup = 0;
                for (int j = 0; j < k; j++) dup |= pvr[j] == t->par[pick];
            } while (dup);
            pvr[k] = t->par[pick];
            pstart[k] = t->par_start[pick];
            const double scale = 0.1 * fmax(fabs(pstart[k]), 0.1);
            for (int a = 0; a < K; a++) pseed[k * K + a] = scale * rng_range(&r, -1.0, 1.0);
        }
        if (t->vector(c, t->known, NZ, z, K, s, pvr, NP, pseed, t->unknown, NUNK, y, dy) != fmi2OK) {
            failures++;
            note("point %d with parameter seeds refused: %s", q, lc.text);
            capture_clear(&lc);
            continue;
        }
        /* the state derivatives alone (the model then skips its outputs): the same numbers */
        double yd[NX], dyd[NX * K];
        if (t->vector(c, t->known, NZ, z, K, s, pvr, NP, pseed, t->unknown, NX, yd, dyd) != fmi2OK ||
            !bits_equal(yd, y, NX) || !bits_equal(dyd, dy, NX * K)) {
            failures++;
            note("point %d: the derivatives asked alone differ from those asked with the outputs", q);
        }
        /* central differences along each direction: z +- h s_a on instances with p +- h q_a */
        /* each unknown on its own scale: its largest derivative, at least 1e-6 of its value (a derivative
         * far below the value's size only measures the differences' round-off) */
        double err[3] = {0, 0, 0}, dscale[NUNK];
        int worst_i = 0;
        for (int i = 0; i < NUNK; i++) {
            dscale[i] = fmax(1e-6 * fabs(y[i]), 1e-300);
            for (int a = 0; a < K; a++) dscale[i] = fmax(dscale[i], fabs(dy[i * K + a]));
        }
        int ok = 1;
        for (int m = 0; m < 3 && ok; m++)
            for (int a = 0; a < K && ok; a++) {
                double yp[NUNK], ym[NUNK], zp[NZ], zm[NZ], pp[NP], pm[NP];
                for (int i = 0; i < NZ; i++) { zp[i] = z[i] + steps[m] * s[i * K + a]; zm[i] = z[i] - steps[m] * s[i * K + a]; }
                for (int k = 0; k < NP; k++) { pp[k] = pstart[k] + steps[m] * pseed[k * K + a]; pm[k] = pstart[k] - steps[m] * pseed[k * K + a]; }
                LogCapture lp, lm;
                capture_init(&lp);
                capture_init(&lm);
                fmi2Component cp = me_instance(t, &lp, variant, loss, 1, pvr, pp, NP);
                fmi2Component cm = me_instance(t, &lm, variant, loss, 1, pvr, pm, NP);
                ok = cp && cm && !values_at(t, cp, zp, yp) && !values_at(t, cm, zm, ym);
                if (!ok) note("point %d: a perturbed instance refused: %s %s", q, lp.text, lm.text);
                for (int i = 0; ok && i < NUNK; i++) {
                    const double e = fabs((yp[i] - ym[i]) / (2.0 * steps[m]) - dy[i * K + a]) / dscale[i];
                    if (e > err[m]) { err[m] = e; worst_i = i; }
                }
                if (cp) t->fmu.FreeInstance(cp);
                if (cm) t->fmu.FreeInstance(cm);
            }
        if (!ok) { failures++; continue; }
        compared++;
        /* O(h^2): 10x smaller step, ~100x smaller error, until round-off */
        const double ratio = err[1] / fmax(err[0], 1e-300);
        const int shrinks = err[1] <= 0.03 * err[0] || err[1] < 1e-8;
        worst_ratio = fmax(worst_ratio, err[1] < 1e-8 ? 0.0 : ratio);
        worst_final = fmax(worst_final, fmin(err[1], err[2]));
        if (!shrinks || fmin(err[1], err[2]) > 1e-6) {
            failures++;
            note("point %d: rel. errors %.2e (h=1e-2) %.2e (h=1e-3) %.2e (h=1e-4), worst unknown %d", q, err[0],
                 err[1], err[2], worst_i);
        }
    }
    check(failures == 0 && compared == n_points,
          "variant %d, loss form %d, %d random points x %d directions (states, inputs and %d random parameters "
          "of the equations): values = GetDerivatives/GetReal (%.1e), state/input derivatives = "
          "GetDirectionalDerivative (%.1e), with parameter seeds vs central differences: error ratio "
          "h=1e-3/h=1e-2 <= %.4f (O(h^2): 0.01), best error %.1e", variant, loss, compared, K, NP, worst_val,
          worst_dd, worst_ratio, worst_final);
    t->fmu.FreeInstance(c);
}

/* A unit seed on parameter m alone: d f / d m, against a central difference in m */
static void test_unit_parameter_seed(T *t)
{
    LogCapture lc;
    capture_init(&lc);
    fmi2Component c = me_instance(t, &lc, 1, 1, 1, NULL, NULL, 0);
    if (!check(c != NULL, "unit parameter seed: instance initialized")) return;
    const double z[NZ] = {0, 0, 0.3, 20, 0.4, 0.3, 0.05, 0.02, 0.03}, zero[NZ] = {0}, one = 1.0;
    const fmi2ValueReference vm = md_vr(&t->md, "m"), vx = md_vr(&t->md, "x");
    double y[NUNK], dy[NUNK], yp[NUNK], ym[NUNK];
    fmi2Status st = t->vector(c, t->known, NZ, z, 1, zero, &vm, 1, &one, t->unknown, NUNK, y, dy);
    const double m0 = md_find(&t->md, "m")->start;
    double mp = m0 + 1e-3, mm = m0 - 1e-3, e = 0;
    fmi2ValueReference mvr = vm;
    LogCapture l1, l2;
    capture_init(&l1);
    capture_init(&l2);
    fmi2Component cp = me_instance(t, &l1, 1, 1, 1, &mvr, &mp, 1), cm = me_instance(t, &l2, 1, 1, 1, &mvr, &mm, 1);
    int ok = st == fmi2OK && cp && cm && !values_at(t, cp, z, yp) && !values_at(t, cm, z, ym);
    for (int i = 0; ok && i < NUNK; i++) e = fmax(e, fabs((yp[i] - ym[i]) / 2e-3 - dy[i]) / fmax(1e-6, fabs(dy[i])));
    /* the rates of x and y do not depend on the mass: exactly zero */
    check(ok && e < 1e-6 && dy[0] == 0.0 && dy[1] == 0.0,
          "d/dm of derivatives and outputs at m = %g kg: central difference agrees to %.1e, der(x), der(y) "
          "exactly 0", m0, e);
    /* unknowns that are a state and an input: their seeds come back */
    const fmi2ValueReference sv[2] = {vx, t->known[6]};
    const double seed[NZ] = {0.5, 0, 0, 0, 0, 0, 0.25, 0, 0};
    double v[2], dv[2];
    st = t->vector(c, t->known, NZ, z, 1, seed, NULL, 0, NULL, sv, 2, v, dv);
    check(st == fmi2OK && v[0] == z[0] && v[1] == z[6] && dv[0] == 0.5 && dv[1] == 0.25,
          "a state and an input as unknowns: their values and seeds (%g %g, %g %g)", v[0], v[1], dv[0], dv[1]);
    if (cp) t->fmu.FreeInstance(cp);
    if (cm) t->fmu.FreeInstance(cm);
    t->fmu.FreeInstance(c);
}

typedef struct {
    const double *z;
    size_t n_seeds;
    const double *s;
    const fmi2ValueReference *pvr;
    size_t np;
    const double *ps;
    const fmi2ValueReference *known;
} Call;

static void expect_refusal(T *t, const char *what, const char *needle, int initialize, Call k)
{
    LogCapture lc;
    capture_init(&lc);
    fmi2Component c = me_instance(t, &lc, 1, 1, initialize, NULL, NULL, 0);
    if (!c) { check(0, "%s: instance: %s", what, lc.text); return; }
    capture_clear(&lc);
    double y[NUNK], dy[NUNK * 8];
    fmi2Status st = t->vector(c, k.known ? k.known : t->known, NZ, k.z, k.n_seeds, k.s, k.pvr, k.np, k.ps, t->unknown,
                              NUNK, y, dy);
    check(st == fmi2Error && lc.errors > 0 && capture_has(&lc, needle) &&
          capture_has(&lc, "ltcar_fmi2GetVectorDirectionalDerivative"),
          "%s: %s, logged \"%s\"", what, status_name(st), lc.text);
    t->fmu.FreeInstance(c);
}

static void test_refusals(T *t)
{
    double z[NZ] = {0, 0, 0, 20, 0, 0, 0, 0, 0}, s[NZ * 8] = {0}, ps[2 * 8] = {0};
    for (int i = 0; i < NZ * 8; i++) s[i] = 0.1 * (i % 5);
    double zslow[NZ], zbad[NZ], snan[NZ * 8], psnan[2 * 8];
    memcpy(zslow, z, sizeof z); zslow[3] = 0.5;
    memcpy(zbad, z, sizeof z); zbad[4] = NAN;
    memcpy(snan, s, sizeof s); snan[7] = NAN;
    memcpy(psnan, ps, sizeof ps); psnan[1] = NAN;
    fmi2ValueReference m_only[1] = {md_vr(&t->md, "m")};
    fmi2ValueReference twice[2] = {md_vr(&t->md, "b_y_front"), md_vr(&t->md, "b_y_front")};
    fmi2ValueReference vmin[1] = {md_vr(&t->md, "v_min")};
    fmi2ValueReference tol[1] = {md_vr(&t->md, "cs_rel_tol")};
    fmi2ValueReference state[1] = {md_vr(&t->md, "v_x")};
    fmi2ValueReference bogus[1] = {9999};
    expect_refusal(t, "nSeeds = 7", "nSeeds = 7: at most 6 seed directions", 1, (Call){z, 7, s, NULL, 0, NULL, NULL});
    expect_refusal(t, "v_x = 0.5 m/s < v_min", "below minimum speed", 1, (Call){zslow, 2, s, m_only, 1, ps, NULL});
    expect_refusal(t, "NaN state seed", "seed dvKnown[7]", 1, (Call){z, 2, snan, NULL, 0, NULL, NULL});
    expect_refusal(t, "NaN parameter seed", "seed dvParameter[1] (m, direction 1) is not finite", 1,
                   (Call){z, 2, s, m_only, 1, psnan, NULL});
    expect_refusal(t, "NaN v_y", "known v_y = nan is not a finite number", 1, (Call){zbad, 2, s, NULL, 0, NULL, NULL});
    expect_refusal(t, "b_y_front given twice", "parameter b_y_front is given twice", 1,
                   (Call){z, 2, s, twice, 2, ps, NULL});
    expect_refusal(t, "v_min as parameter", "(v_min) is not a parameter of the model's equations", 1,
                   (Call){z, 2, s, vmin, 1, ps, NULL});
    expect_refusal(t, "cs_rel_tol as parameter", "(cs_rel_tol) is not a parameter of the model's equations", 1,
                   (Call){z, 2, s, tol, 1, ps, NULL});
    expect_refusal(t, "a state as parameter", "(v_x) is not a parameter of the model's equations", 1,
                   (Call){z, 2, s, state, 1, ps, NULL});
    expect_refusal(t, "value reference 9999 as parameter", "vParameter_ref[0] = 9999 is not a value reference", 1,
                   (Call){z, 2, s, bogus, 1, ps, NULL});
    expect_refusal(t, "NULL parameter seeds", "argument dvParameter must not be NULL", 1,
                   (Call){z, 2, s, m_only, 1, NULL, NULL});
    fmi2ValueReference known[NZ];
    memcpy(known, t->known, sizeof known);
    known[4] = md_vr(&t->md, "m");
    expect_refusal(t, "a parameter as known", "is not a continuous state or an input", 1,
                   (Call){z, 2, s, NULL, 0, NULL, known});
    expect_refusal(t, "before initialization", "must not be called when the instance is in instantiated", 0,
                   (Call){z, 2, s, NULL, 0, NULL, NULL});
}

int main(int argc, char **argv)
{
    T *t = calloc(1, sizeof *t);
    void *sym = NULL;
    const int opened = t ? open_extension(argc, argv, &t->md, &t->fmu, "ltcar_fmi2GetVectorDirectionalDerivative", &sym) : 2;
    if (opened) { free(t); return opened; }
    if (!sym) return check_summary();
    memcpy(&t->vector, &sym, sizeof sym);
    model_vrs(&t->md, t->known, t->unknown);   /* the unknowns: the state derivatives, then the outputs */
    for (int i = 0; i < NOUT; i++) t->unknown[NX + i] = md_vr(&t->md, OUTPUTS[i]);
    for (int i = 0; i < NPAR; i++) {
        const ModelVariable *v = md_find(&t->md, PARAMETERS[i]);
        if (!v || !v->has_start) { fprintf(stderr, "parameter %s missing\n", PARAMETERS[i]); return 2; }
        t->par[i] = v->vr;
        t->par_start[i] = v->start;
    }
    printf("C test of the vector directional derivatives with parameter seeds: %s\n", argv[1]);
    for (int variant = 1; variant <= 3; variant++)
        for (int loss = 1; loss <= 2; loss++) test_accuracy(t, variant, loss, 8);
    test_unit_parameter_seed(t);
    test_refusals(t);
    int rc = check_summary();
    fmu_unload(&t->fmu);
    free(t);
    return rc;
}
