/* Robustness checks of the LT-CAR FMU through raw FMI 2.0 calls:
 *  3. NaN, +-inf and huge values for every input, parameter and start value
 *  4. randomized call sequences (seeded)
 *  7. extreme but legal operation (full lock, kappa +-1, 1..100 m/s,
 *     parameters approaching Theorem 2.5's singular extended mass matrix)
 * Rule everywhere: a call returns fmi2OK (or fmi2Warning) with finite
 * results, or fmi2Error with an error message through the logger; never
 * NaN with fmi2OK; after an error fmi2Reset gives a working instance.
 */
#define _POSIX_C_SOURCE 200809L
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "suite.h"

static int is_ok(fmi2Status s) { return s == fmi2OK || s == fmi2Warning; }

/* Outcome of one call: 0 fine, otherwise prints why and returns 1. */
static int judge(LogCapture *lc, unsigned long errors_before, fmi2Status s, const double *out, size_t n,
                 const char *call)
{
    if (is_ok(s)) {
        if (out && !all_finite(out, n)) { note("%s returned %s with a non-finite value", call, status_name(s)); return 1; }
        return 0;
    }
    if (s == fmi2Error) {
        if (lc->errors > errors_before) return 0;
        note("%s returned fmi2Error without an error message", call);
        return 1;
    }
    note("%s returned unexpected status %d", call, (int)s);
    return 1;
}

/* ------------------------------------------------ 3. NaN, inf, huge values */

typedef struct { long cases, accepted, refused_at_set, refused_later, failures, recoveries; } BadValueStats;

/* One case: set value v of variable vr in phase (1: initialization mode, 2: after initialization) of a
 * CS instance that was just reset, run 5 steps, judge every call; then fmi2Reset and a short run. */
static void bad_value_case(Suite *S, fmi2Component c, LogCapture *lc, const ModelVariable *var, double v, int phase,
                           fmi2Integer variant, BadValueStats *st)
{
    const Fmu *f = &S->fmu;
    double out[MAX_VARIABLES];
    char call[160];
    int fail = 0;
    st->cases++;
    f->SetupExperiment(c, fmi2False, 0, 0.0, fmi2False, 0);
    f->EnterInitializationMode(c);
    f->SetInteger(c, &S->vr_variant, 1, &variant);
    if (phase == 2) f->ExitInitializationMode(c);
    capture_clear(lc);
    fmi2Status s;
    if (var->type == VT_REAL) {
        s = f->SetReal(c, &var->vr, 1, &v);
    } else {
        fmi2Integer iv = (fmi2Integer)v;
        s = f->SetInteger(c, &var->vr, 1, &iv);
    }
    snprintf(call, sizeof call, "fmi2Set%s(%s = %g) %s initialization, variant %d",
             var->type == VT_REAL ? "Real" : "Integer", var->name, v, phase == 1 ? "during" : "after", (int)variant);
    if (s == fmi2Error) {
        if (!capture_has(lc, var->name) || lc->errors == 0) {
            note("%s: fmi2Error, but the message does not name %s: %s", call, var->name, lc->text);
            fail = 1;
        }
        st->refused_at_set++;
    } else if (!is_ok(s)) {
        note("%s: unexpected status %s", call, status_name(s));
        fail = 1;
    } else {
        int refused = 0;
        unsigned long e0 = lc->errors;
        if (phase == 1) {
            s = f->ExitInitializationMode(c);
            fail |= judge(lc, e0, s, NULL, 0, call);
            refused = s == fmi2Error;
        }
        double t = 0.0;
        for (int k = 0; k < 5 && !refused; k++) {
            e0 = lc->errors;
            s = f->DoStep(c, t, 0.01, fmi2True);
            fail |= judge(lc, e0, s, NULL, 0, "fmi2DoStep");
            if (s == fmi2Error) { refused = 1; break; }
            t += 0.01;
            e0 = lc->errors;
            s = f->GetReal(c, S->reals, (size_t)S->n_reals, out);
            fail |= judge(lc, e0, s, out, (size_t)S->n_reals, "fmi2GetReal(all reals)");
            if (s == fmi2Error) refused = 1;
        }
        if (refused) st->refused_later++; else st->accepted++;
    }
    if (fail) note("  in case %s; log: %s", call, lc->text);
    st->failures += fail;
    if (f->Reset(c) == fmi2OK && short_cs_run_works(f, &S->md, c)) st->recoveries++;
    else { note("fmi2Reset after %s did not give a working instance: %s", call, lc->text); st->failures++; }
    f->Reset(c);
}

void test_bad_values(Suite *S)
{
    printf("-- 3. NaN, +-inf, huge, zero and negative values for every input, real parameter and start value,\n"
           "      set during and after initialization, in each of the three model variants\n");
    const Fmu *f = &S->fmu;
    static const double bad[] = {NAN, INFINITY, -INFINITY, 1e300, -1e300, 1e160, 1e12, -1e12, 0.0, -1.0};
    const int nbad = (int)(sizeof bad / sizeof bad[0]);
    LogCapture lc;
    capture_init(&lc);
    fmi2Component c = fmu_instantiate(f, &S->md, fmi2CoSimulation, "bad-values", &lc);
    if (!check(c != NULL, "instantiate")) return;
    BadValueStats total = {0, 0, 0, 0, 0, 0};
    int n_vars = 0;
    for (int i = 0; i < S->md.n; i++) {
        const ModelVariable *var = &S->md.v[i];
        int settable = strcmp(var->causality, "input") == 0 || strcmp(var->causality, "parameter") == 0 ||
                       strcmp(var->initial, "exact") == 0;
        if (!settable) continue;
        n_vars++;
        BadValueStats st = {0, 0, 0, 0, 0, 0};
        /* in each model variant: LT-CAR, LT2-CAR, bicycle */
        for (fmi2Integer variant = 1; variant <= 3; variant++) {
            if (var->type == VT_REAL) {
                for (int k = 0; k < nbad; k++)
                    for (int phase = 1; phase <= 2; phase++) bad_value_case(S, c, &lc, var, bad[k], phase, variant, &st);
            } else {
                static const double ints[] = {0, 4, -1, 1000, (double)INT_MAX, (double)INT_MIN, 1, 2};
                for (size_t k = 0; k < sizeof ints / sizeof ints[0]; k++)
                    for (int phase = 1; phase <= 2; phase++) bad_value_case(S, c, &lc, var, ints[k], phase, variant, &st);
            }
        }
        check(st.failures == 0, "%-18s %3ld cases: %2ld accepted with finite results, %2ld refused by the set call "
              "naming it, %2ld refused later with a message; fmi2Reset recovered %ld/%ld", var->name, st.cases,
              st.accepted, st.refused_at_set, st.refused_later, st.recoveries, st.cases);
        total.cases += st.cases; total.accepted += st.accepted; total.refused_at_set += st.refused_at_set;
        total.refused_later += st.refused_later; total.failures += st.failures; total.recoveries += st.recoveries;
    }
    printf("     %d variables, %ld cases: %ld accepted, %ld refused at the set call, %ld refused later\n", n_vars,
           total.cases, total.accepted, total.refused_at_set, total.refused_later);
    f->FreeInstance(c);

    /* other entry points for non-finite numbers */
    fmi2Component m = fresh_instance(S, fmi2ModelExchange, &lc, 3, "bad-me");
    double x[6] = {0, 0, 0, 20, 0, 0};
    for (int i = 0; i < 6; i++) {
        double xs[6];
        memcpy(xs, x, sizeof xs);
        xs[i] = NAN;
        char what[120];
        const char *name = NULL;
        for (int j = 0; j < S->md.n; j++) if (S->md.v[j].vr == S->states[i]) name = S->md.v[j].name;
        snprintf(what, sizeof what, "ME fmi2SetContinuousStates with %s = NaN", name ? name : "?");
        expect_error(&lc, f->SetContinuousStates(m, xs, 6), name ? name : "?", what);
        f->Reset(m);
        fmu_initialize(f, m, 0.0);
        f->EnterContinuousTimeMode(m);
        capture_clear(&lc);
    }
    expect_error(&lc, f->SetTime(m, NAN), "fmi2SetTime", "ME fmi2SetTime(NaN)");
    f->Reset(m);
    fmu_initialize(f, m, 0.0);
    capture_clear(&lc);
    double seed = NAN, dv;
    expect_error(&lc, f->GetDirectionalDerivative(m, S->derivatives, 1, S->states, 1, &seed, &dv), "seed",
                 "fmi2GetDirectionalDerivative with a NaN seed");
    /* regression: a finite but huge seed overflowed the tangent of det_extended_mass_matrix, returned with fmi2OK */
    f->Reset(m);
    fmu_initialize(f, m, 0.0);
    capture_clear(&lc);
    seed = -1e300;
    expect_error(&lc, f->GetDirectionalDerivative(m, &S->vr_det, 1, &S->vr_kappa_front, 1, &seed, &dv),
                 "det_extended_mass_matrix", "fmi2GetDirectionalDerivative d det / d kappa_front with seed -1e300");
    /* regression: bicycle variant with m = 1e160 returned det_extended_mass_matrix = inf with fmi2OK */
    f->Reset(m);
    capture_clear(&lc);
    {
        fmi2Integer bicycle = 3;
        double huge_m = 1e160;
        f->SetupExperiment(m, fmi2False, 0, 0, fmi2False, 0);
        f->EnterInitializationMode(m);
        f->SetInteger(m, &S->vr_variant, 1, &bicycle);
        f->SetReal(m, &S->vr_m, 1, &huge_m);
        expect_error(&lc, f->ExitInitializationMode(m), "det_extended_mass_matrix",
                     "bicycle variant, m = 1e160: fmi2ExitInitializationMode");
    }
    f->FreeInstance(m);
    /* regression: a legal but absurd shape factor makes the right-hand side oscillate on every scale;
     * one 11 ms doStep took 70 s before the integrator got a work limit */
    c = fresh_instance(S, fmi2CoSimulation, &lc, 1, "work-limit");
    {
        fmi2ValueReference vr_cy = md_vr(&S->md, "c_y_rear");
        double cy = 1e300, delta = 0.46;
        f->SetReal(c, &vr_cy, 1, &cy);
        f->SetReal(c, &S->vr_delta, 1, &delta);
        fmi2Status s = f->ExitInitializationMode(c);
        double tw = wall_seconds(), t = 0.0, out[MAX_VARIABLES];
        for (int k = 0; k < 20 && s == fmi2OK; k++) {
            s = f->DoStep(c, t, 0.0111539, fmi2True);
            t += 0.0111539;
            if (s == fmi2OK) s = f->GetReal(c, S->reals, (size_t)S->n_reals, out);
            if (s == fmi2OK && !all_finite(out, (size_t)S->n_reals)) s = fmi2Fatal;
        }
        tw = wall_seconds() - tw;
        check(tw < 20.0 && (s == fmi2OK || (s == fmi2Error && capture_has(&lc, "underflow"))),
              "c_y_rear = 1e300, delta = 0.46: 20 doSteps of 11 ms end in %.1f s with %s%s", tw, status_name(s),
              s == fmi2Error ? " naming the integrator's step size underflow / work limit" : "");
    }
    f->FreeInstance(c);
    c = fresh_instance(S, fmi2CoSimulation, &lc, 2, "bad-input-derivative");
    fmi2Integer order = 1;
    double inf = INFINITY;
    expect_error(&lc, f->SetRealInputDerivatives(c, &S->vr_delta, 1, &order, &inf), "delta",
                 "fmi2SetRealInputDerivatives(der(delta) = +inf)");
    f->Reset(c);
    capture_clear(&lc);
    expect_error(&lc, f->SetupExperiment(c, fmi2False, 0, NAN, fmi2False, 0), "startTime",
                 "fmi2SetupExperiment(startTime = NaN)");
    f->Reset(c);
    capture_clear(&lc);
    expect_error(&lc, f->SetupExperiment(c, fmi2False, 0, 0.0, fmi2True, -INFINITY), "stopTime",
                 "fmi2SetupExperiment(stopTime = -inf)");
    f->FreeInstance(c);
}

/* --------------------------------------------- 4. randomized call sequences */

typedef struct {
    Suite *S;
    Rng rng;
    fmi2Component c;
    fmi2Type type;
    LogCapture *lc;
    double t;                 /* the importer's idea of the FMU's time */
    fmi2FMUstate held[4];     /* FMU states owned by the driver */
    long calls, ok_calls, error_calls, violations;
    fmi2Status last_status;
    char last_call[64];
    char detail[512];         /* arguments of the last call, printed with a violation */
    long slow_calls;          /* calls that took more than 1 s */
} Fuzz;

static const double SPECIALS[] = {NAN, INFINITY, -INFINITY, 1e300, -1e300, 0.0, -1.0, 1e-300, 5e-324};

/* A value for variable vr: mostly plausible, sometimes special. */
static double fuzz_value(Fuzz *z, fmi2ValueReference vr)
{
    const ModelVariable *var = NULL;
    for (int i = 0; i < z->S->md.n; i++) if (z->S->md.v[i].vr == vr) var = &z->S->md.v[i];
    unsigned pick = rng_below(&z->rng, 10);
    int integrator_setting = var && (strcmp(var->name, "cs_max_step") == 0 || strcmp(var->name, "cs_rel_tol") == 0);
    if (pick < 2 && !integrator_setting) return SPECIALS[rng_below(&z->rng, sizeof SPECIALS / sizeof SPECIALS[0])];
    if (pick < 2) return SPECIALS[rng_below(&z->rng, 5)] ; /* never a tiny positive integrator step or tolerance */
    if (var && (strcmp(var->name, "kappa_front") == 0 || strcmp(var->name, "kappa_rear") == 0))
        return rng_range(&z->rng, pick == 9 ? -1.5 : -0.2, pick == 9 ? 1.5 : 0.2);
    if (var && strcmp(var->name, "delta") == 0) return rng_range(&z->rng, -0.6, 0.6);
    if (integrator_setting) return var->start * (pick == 9 ? 10.0 : 1.0);
    double start = var && var->has_start ? var->start : 1.0;
    return start * (1.0 + 0.2 * rng_range(&z->rng, -1.0, 1.0)) + (pick == 8 ? rng_range(&z->rng, -30, 30) : 0.0);
}

static fmi2ValueReference fuzz_real_vr(Fuzz *z)
{
    if (rng_below(&z->rng, 25) == 0) return rng_below(&z->rng, 2) ? 9999u : (fmi2ValueReference)z->S->md.n;
    return z->S->reals[rng_below(&z->rng, (unsigned)z->S->n_reals)];
}

static double fuzz_step(Fuzz *z)
{
    switch (rng_below(&z->rng, 16)) {
    case 0: return 0.0;
    case 1: return -0.01;
    case 2: return NAN;
    case 3: return INFINITY;
    default: return rng_range(&z->rng, 1e-4, 0.03);
    }
}

/* Makes one random FMI call; judges the outcome. */
static void fuzz_call(Fuzz *z)
{
    Suite *S = z->S;
    const Fmu *f = &S->fmu;
    fmi2Component c = z->c;
    Rng *r = &z->rng;
    double out[MAX_VARIABLES + 8], in[MAX_VARIABLES + 8];
    fmi2ValueReference vrs[8];
    fmi2Integer ints[8];
    size_t nout = 0;
    int returns_reals = 0;
    fmi2Status s = fmi2OK;
    unsigned long e0 = z->lc->errors;
    int null_arg = rng_below(r, 30) == 0;
    unsigned n = 1 + rng_below(r, 4);
    for (unsigned i = 0; i < n; i++) vrs[i] = fuzz_real_vr(z);
    const char *name = "?";
    switch (rng_below(r, 34)) {
    case 0: name = "SetupExperiment";
        s = f->SetupExperiment(c, rng_below(r, 2), 1e-6, rng_below(r, 8) ? 0.0 : SPECIALS[rng_below(r, 4)],
                               rng_below(r, 2), rng_below(r, 4) ? 100.0 : -5.0);
        if (s == fmi2OK) z->t = 0.0;
        break;
    case 1: name = "EnterInitializationMode"; s = f->EnterInitializationMode(c); break;
    case 2: case 3: name = "ExitInitializationMode"; s = f->ExitInitializationMode(c); break;
    case 4: case 5: case 6: case 7: {
        name = "DoStep";
        double h = fuzz_step(z), t0 = rng_below(r, 20) ? z->t : z->t + 1.0;
        s = f->DoStep(c, t0, h, rng_below(r, 2));
        snprintf(z->detail, sizeof z->detail, "t = %.17g, h = %g -> %s", t0, h, status_name(s));
        if (s == fmi2OK) z->t = t0 + h;
        break; }
    case 8: case 9: name = "SetReal";
        for (unsigned i = 0; i < n; i++) in[i] = fuzz_value(z, vrs[i]);
        s = f->SetReal(c, null_arg ? NULL : vrs, n, in);
        break;
    case 10: name = "SetInteger";
        vrs[0] = rng_below(r, 10) ? S->vr_variant : 9999u;
        ints[0] = (fmi2Integer)rng_below(r, 5);
        s = f->SetInteger(c, vrs, 1, null_arg ? NULL : ints);
        break;
    case 11: case 12: case 13: name = "GetReal";
        if (rng_below(r, 3) == 0) {
            s = f->GetReal(c, S->reals, (size_t)S->n_reals, out);
            nout = (size_t)S->n_reals;
        } else {
            s = f->GetReal(c, vrs, n, null_arg ? NULL : out);
            nout = n;
        }
        returns_reals = 1;
        break;
    case 14: name = "GetInteger";
        vrs[0] = rng_below(r, 8) ? S->vr_variant : vrs[0];
        s = f->GetInteger(c, vrs, 1, ints);
        break;
    case 15: name = "Get/SetBoolean/String";
        switch (rng_below(r, 4)) {
        case 0: { fmi2Boolean b[2]; s = f->GetBoolean(c, vrs, rng_below(r, 2), b); } break;
        case 1: { fmi2String str[2]; s = f->GetString(c, vrs, rng_below(r, 2), str); } break;
        case 2: { fmi2Boolean b[2] = {fmi2True, fmi2False}; s = f->SetBoolean(c, vrs, rng_below(r, 2), b); } break;
        default: { fmi2String str[2] = {"x", "y"}; s = f->SetString(c, vrs, rng_below(r, 2), str); } break;
        }
        break;
    case 16: name = "SetTime";
        s = f->SetTime(c, rng_below(r, 10) ? z->t + rng_range(r, 0, 0.01) : NAN);
        break;
    case 17: case 18: { name = "SetContinuousStates";
        double x[8] = {0, 0, 0, 20, 0, 0, 0, 0};
        if (f->GetContinuousStates(c, x, 6) != fmi2OK) { x[3] = 20.0; }
        z->lc->errors = e0; /* a refused helper call is not what is judged here */
        for (int i = 0; i < 6; i++) x[i] += 0.01 * rng_range(r, -1, 1) * (1 + fabs(x[i]));
        if (rng_below(r, 8) == 0) x[rng_below(r, 6)] = SPECIALS[rng_below(r, 5)];
        s = f->SetContinuousStates(c, null_arg ? NULL : x, 5 + rng_below(r, 3) / 2 * 1 + (rng_below(r, 4) == 0));
        break; }
    case 19: case 20: name = "GetDerivatives";
        nout = rng_below(r, 10) ? 6 : 7;
        s = f->GetDerivatives(c, null_arg ? NULL : out, nout);
        returns_reals = 1;
        break;
    case 21: name = "GetContinuousStates/Nominals";
        nout = 6;
        s = rng_below(r, 2) ? f->GetContinuousStates(c, out, 6) : f->GetNominalsOfContinuousStates(c, out, 6);
        returns_reals = 1;
        break;
    case 22: { name = "EventMode/NewDiscreteStates/ContinuousTimeMode";
        fmi2EventInfo ei;
        fmi2Boolean a, b;
        switch (rng_below(r, 5)) {
        case 0: s = f->EnterEventMode(c); break;
        case 1: s = f->NewDiscreteStates(c, null_arg ? NULL : &ei); break;
        case 2: s = f->EnterContinuousTimeMode(c); break;
        case 3: s = f->CompletedIntegratorStep(c, fmi2True, &a, &b); break;
        default: s = f->GetEventIndicators(c, out, rng_below(r, 2)); break;
        }
        break; }
    case 23: case 24: { name = "GetDirectionalDerivative";
        fmi2ValueReference known[3], unknown[4];
        double seed[3];
        size_t nk = 1 + rng_below(r, 3), nu = 1 + rng_below(r, 4);
        for (size_t i = 0; i < nk; i++) {
            unsigned k = rng_below(r, 10);
            known[i] = k < 6 ? S->states[k] : k < 9 ? S->inputs[k - 6] : fuzz_real_vr(z);
            seed[i] = rng_below(r, 20) ? rng_range(r, -1, 1) : SPECIALS[rng_below(r, 5)];
        }
        for (size_t i = 0; i < nu; i++) unknown[i] = rng_below(r, 2) ? S->derivatives[rng_below(r, 6)] : fuzz_real_vr(z);
        s = f->GetDirectionalDerivative(c, unknown, nu, known, nk, seed, null_arg ? NULL : out);
        nout = nu;
        {
            int at = snprintf(z->detail, sizeof z->detail, "known");
            for (size_t i = 0; i < nk && at < 400; i++)
                at += snprintf(z->detail + at, sizeof z->detail - (size_t)at, " %u:%g", (unsigned)known[i], seed[i]);
            at += snprintf(z->detail + at, sizeof z->detail - (size_t)at, "; unknown");
            for (size_t i = 0; i < nu && at < 480; i++)
                at += snprintf(z->detail + at, sizeof z->detail - (size_t)at, " %u:%g", (unsigned)unknown[i],
                               s == fmi2OK ? out[i] : 0.0);
        }
        returns_reals = 1;
        break; }
    case 25: case 26: { name = "Get/Set/FreeFMUstate";
        unsigned k = rng_below(r, 4);
        switch (rng_below(r, 3)) {
        case 0: s = f->GetFMUstate(c, &z->held[k]); break;
        case 1: if (z->held[k]) s = f->SetFMUstate(c, z->held[k]); else s = f->SetFMUstate(c, NULL); break;
        default: s = f->FreeFMUstate(c, &z->held[k]); break;
        }
        break; }
    case 27: { name = "Serialize/DeSerializeFMUstate";
        unsigned k = rng_below(r, 4);
        size_t size = 0;
        if (!z->held[k]) { s = f->GetFMUstate(c, &z->held[k]); if (s != fmi2OK) break; }
        s = f->SerializedFMUstateSize(c, z->held[k], &size);
        if (s != fmi2OK || size == 0 || size > 4096) break;
        fmi2Byte *blob = calloc(1, size);
        if (!blob) break;
        s = f->SerializeFMUstate(c, z->held[k], blob, size);
        if (s == fmi2OK) {
            size_t use = size;
            switch (rng_below(r, 6)) {
            case 0: use = rng_below(r, (unsigned)size); break;
            case 1: blob[rng_below(r, (unsigned)size)] ^= (fmi2Byte)(1 + rng_below(r, 255)); break;
            case 2: blob[8] ^= 0x02; break;
            default: break;
            }
            fmi2FMUstate target = z->held[(k + 1) % 4];
            s = f->DeSerializeFMUstate(c, blob, use, &target);
            z->held[(k + 1) % 4] = target;
            if (s == fmi2OK && rng_below(r, 2)) s = f->SetFMUstate(c, target);
        }
        free(blob);
        break; }
    case 28: name = "Terminate"; s = f->Terminate(c); break;
    case 29: name = "Reset"; s = f->Reset(c); if (s == fmi2OK) z->t = 0.0; break;
    case 30: { name = "SetDebugLogging";
        fmi2String cats[2] = {"logEvents", rng_below(r, 4) ? "logCalls" : "noSuchCategory"};
        s = f->SetDebugLogging(c, fmi2False, rng_below(r, 3), cats);
        break; }
    case 31: { name = "Get*Status";
        fmi2Status st; fmi2Real rv; fmi2Integer iv; fmi2Boolean bv; fmi2String sv;
        fmi2StatusKind kind = (fmi2StatusKind)rng_below(r, 4);
        switch (rng_below(r, 5)) {
        case 0: s = f->GetStatus(c, kind, &st); break;
        case 1: s = f->GetRealStatus(c, kind, &rv); if (s == fmi2OK) { out[0] = rv; nout = 1; returns_reals = 1; } break;
        case 2: s = f->GetIntegerStatus(c, kind, &iv); break;
        case 3: s = f->GetBooleanStatus(c, kind, null_arg ? NULL : &bv); break;
        default: s = f->GetStringStatus(c, kind, &sv); break;
        }
        break; }
    case 32: { name = "SetRealInputDerivatives/GetRealOutputDerivatives";
        fmi2Integer order[2] = {1 + (fmi2Integer)(rng_below(r, 6) == 0), 1};
        double dv[2] = {rng_range(r, -1, 1), rng_below(r, 10) ? 0.5 : NAN};
        fmi2ValueReference iv[2] = {S->inputs[rng_below(r, 3)], rng_below(r, 5) ? S->inputs[rng_below(r, 3)] : vrs[0]};
        if (rng_below(r, 3)) s = f->SetRealInputDerivatives(c, iv, 1 + rng_below(r, 2), order, dv);
        else s = f->GetRealOutputDerivatives(c, iv, rng_below(r, 2), order, out);
        break; }
    default: name = "CancelStep"; s = f->CancelStep(c); break;
    }
    snprintf(z->last_call, sizeof z->last_call, "fmi2%s", name);
    if (strcmp(name, "GetDirectionalDerivative") != 0 && strcmp(name, "DoStep") != 0) z->detail[0] = '\0';
    z->last_status = s;
    z->calls++;
    if (is_ok(s)) z->ok_calls++;
    else z->error_calls++;
    if (c == NULL) {
        if (s != fmi2Error) { note("%s on a NULL instance returned %s", z->last_call, status_name(s)); z->violations++; }
        return;
    }
    if (judge(z->lc, e0, s, returns_reals && s == fmi2OK ? out : NULL, nout, z->last_call)) {
        z->violations++;
        note("  sequence call %ld; %s; log: %.300s", z->calls, z->detail, z->lc->text);
        if (c) {
            double all[MAX_VARIABLES];
            if (f->GetReal(c, S->reals, (size_t)S->n_reals, all) == fmi2OK) {
                char buf[2048];
                int at = 0;
                for (int i = 0; i < S->n_reals && at < 1900; i++)
                    at += snprintf(buf + at, sizeof buf - (size_t)at, " %u=%.17g", (unsigned)S->reals[i], all[i]);
                note("  instance values:%s", buf);
            }
        }
    }
    capture_clear(z->lc);
}

void test_random_sequences(Suite *S, int n_sequences, int calls_per_sequence, uint64_t seed)
{
    printf("-- 4. randomized FMI call sequences (seed %llu)\n", (unsigned long long)seed);
    const Fmu *f = &S->fmu;
    LogCapture lc;
    capture_init(&lc);
    Fuzz z;
    memset(&z, 0, sizeof z);
    z.S = S;
    z.rng.s = seed;
    z.lc = &lc;
    long recovered = 0, recover_tries = 0, null_instances = 0, max_sequence_calls = 0;
    double t0 = wall_seconds();
    for (int q = 0; q < n_sequences; q++) {
        z.type = rng_below(&z.rng, 2) ? fmi2CoSimulation : fmi2ModelExchange;
        capture_clear(&lc);
        if (rng_below(&z.rng, 100) == 0) {
            z.c = f->Instantiate("fuzz", z.type, "{wrong-guid}", "", &lc.cb, fmi2False, fmi2False);
            if (z.c) { note("instantiate with a wrong GUID did not return NULL"); z.violations++; f->FreeInstance(z.c); }
            z.c = NULL;
            null_instances++;
        } else {
            z.c = fmu_instantiate(f, &S->md, z.type, "fuzz", &lc);
            if (!z.c) { note("fmi2Instantiate failed"); z.violations++; continue; }
        }
        z.t = 0.0;
        long before = z.calls;
        /* start most sequences from a valid initialized instance, some from scratch */
        if (z.c && rng_below(&z.rng, 3)) {
            fmu_initialize(f, z.c, 0.0);
            if (z.type == fmi2ModelExchange && rng_below(&z.rng, 2)) f->EnterContinuousTimeMode(z.c);
        }
        for (int k = 0; k < calls_per_sequence; k++) {
            /* like an importer that recovers: after an error, often reset (and re-initialize) */
            if (z.c && z.last_status == fmi2Error && rng_below(&z.rng, 2)) {
                unsigned long e0 = lc.errors;
                fmi2Status s = f->Reset(z.c);
                z.calls++;
                if (s == fmi2OK) { z.ok_calls++; z.t = 0.0; } else { z.error_calls++; }
                if (judge(&lc, e0, s, NULL, 0, "fmi2Reset")) z.violations++;
                if (s == fmi2OK && rng_below(&z.rng, 2)) {
                    s = fmu_initialize(f, z.c, 0.0);
                    z.calls += 3;
                    if (s != fmi2OK) { note("fmu_initialize after fmi2Reset: %s", status_name(s)); z.violations++; }
                    else z.ok_calls += 3;
                }
                z.last_status = s;
                capture_clear(&lc);
                continue;
            }
            double tc = wall_seconds();
            fuzz_call(&z);
            tc = wall_seconds() - tc;
            if (tc > 1.0) {
                z.slow_calls++;
                note("slow call: %s took %.1f s (sequence %d); %s", z.last_call, tc, q, z.detail);
                double all[MAX_VARIABLES];
                if (z.c && f->GetReal(z.c, S->reals, (size_t)S->n_reals, all) == fmi2OK) {
                    char buf[2048];
                    int at = 0;
                    for (int i = 0; i < S->n_reals && at < 1900; i++)
                        at += snprintf(buf + at, sizeof buf - (size_t)at, " %s=%.9g", z.S->md.v[i].name, all[i]);
                    note("  instance values after it:%s", buf);
                }
            }
        }
        z.last_status = fmi2OK;
        if (z.calls - before > max_sequence_calls) max_sequence_calls = z.calls - before;
        if (z.c) {
            for (int k = 0; k < 4; k++)
                if (z.held[k]) f->FreeFMUstate(z.c, &z.held[k]);
            for (int k = 0; k < 4; k++) z.held[k] = NULL;
            /* after whatever happened: fmi2Reset gives a working instance */
            recover_tries++;
            f->SetDebugLogging(z.c, fmi2False, 0, NULL);
            int ok = f->Reset(z.c) == fmi2OK;
            if (ok && z.type == fmi2CoSimulation) ok = short_cs_run_works(f, &S->md, z.c);
            if (ok && z.type == fmi2ModelExchange) {
                double dx[6];
                ok = fmu_initialize(f, z.c, 0.0) == fmi2OK && f->EnterContinuousTimeMode(z.c) == fmi2OK &&
                     f->GetDerivatives(z.c, dx, 6) == fmi2OK && all_finite(dx, 6);
            }
            if (ok) recovered++;
            else note("sequence %d: fmi2Reset did not give a working instance: %.300s", q, lc.text);
            f->FreeInstance(z.c);
        }
    }
    double dt = wall_seconds() - t0;
    printf("     %d sequences, %ld calls (%ld fmi2OK/fmi2Warning, %ld fmi2Error), %ld sequences on a NULL instance "
           "(wrong GUID), %.1f s\n", n_sequences, z.calls, z.ok_calls, z.error_calls, null_instances, dt);
    check(z.violations == 0, "random sequences: %ld calls, no crash, every fmi2OK real result finite, every "
          "fmi2Error with a logged message (%ld violations)", z.calls, z.violations);
    check(recovered == recover_tries, "random sequences: fmi2Reset after each sequence gave a working instance "
          "(%ld/%ld)", recovered, recover_tries);
    check(z.ok_calls > z.calls / 10 && z.error_calls > z.calls / 10,
          "random sequences exercised both outcomes (%ld OK, %ld errors)", z.ok_calls, z.error_calls);
}

/* ------------------------------------------- 7. extreme but legal operation */

/* The condition a refusal names, or NULL if the message names none we know. */
static const char *condition_named(const LogCapture *lc)
{
    if (capture_has(lc, "below minimum speed")) return "minimum speed";
    if (capture_has(lc, "singular extended mass matrix")) return "singular mass matrix";
    if (capture_has(lc, "non-finite")) return "non-finite";
    if (capture_has(lc, "underflow")) return "step size underflow";
    return NULL;
}

typedef struct { long runs, completed, stopped, by_speed, by_singular, by_other, failures, me_ok, me_refused; } Extreme;

static void stopped_by(Extreme *e, const char *cond)
{
    e->stopped++;
    if (strcmp(cond, "minimum speed") == 0) e->by_speed++;
    else if (strcmp(cond, "singular mass matrix") == 0) e->by_singular++;
    else e->by_other++;
}

/* CS run for t_end seconds at constant inputs u from speed v0; ME derivatives at the start point. */
static void extreme_run(Suite *S, fmi2Component cs, fmi2Component me, LogCapture *lc, double v0, const double u[3],
                        double t_end, double step, Extreme *e)
{
    const Fmu *f = &S->fmu;
    double out[MAX_VARIABLES];
    fmi2ValueReference vx = S->states[3];
    e->runs++;
    capture_clear(lc);
    /* CS */
    fmi2Status s = f->SetupExperiment(cs, fmi2False, 0, 0.0, fmi2False, 0);
    if (s == fmi2OK) s = f->EnterInitializationMode(cs);
    if (s == fmi2OK) s = f->SetReal(cs, &vx, 1, &v0);
    if (s == fmi2OK) s = f->SetReal(cs, S->inputs, 3, u);
    if (s == fmi2OK) s = f->ExitInitializationMode(cs);
    double t = 0.0;
    int n = (int)(t_end / step + 0.5);
    for (int k = 0; k < n && is_ok(s); k++) {
        s = f->DoStep(cs, t, step, fmi2True);
        t += step;
        if (is_ok(s)) s = f->GetReal(cs, S->reals, (size_t)S->n_reals, out);
        if (is_ok(s) && !all_finite(out, (size_t)S->n_reals)) {
            note("v0 = %g, u = (%g, %g, %g): fmi2OK with a non-finite output at t = %g", v0, u[0], u[1], u[2], t);
            e->failures++;
            break;
        }
    }
    if (is_ok(s)) {
        e->completed++;
    } else {
        const char *cond = condition_named(lc);
        if (s != fmi2Error || !cond) {
            note("v0 = %g, u = (%g, %g, %g): %s with message %s", v0, u[0], u[1], u[2], status_name(s), lc->text);
            e->failures++;
        } else {
            stopped_by(e, cond);
        }
    }
    if (f->Reset(cs) != fmi2OK || !short_cs_run_works(f, &S->md, cs)) { note("reset failed"); e->failures++; }
    f->Reset(cs);
    /* ME: derivatives and a directional derivative at the start point */
    capture_clear(lc);
    double x[6] = {0, 0, 0, v0, 0, 0}, dx[6], seed = 1.0, dd[6];
    s = fmu_initialize(f, me, 0.0);
    if (s == fmi2OK) s = f->EnterContinuousTimeMode(me);
    if (s == fmi2OK) s = f->SetContinuousStates(me, x, 6);
    if (s == fmi2OK) s = f->SetReal(me, S->inputs, 3, u);
    if (s == fmi2OK) s = f->GetDerivatives(me, dx, 6);
    if (s == fmi2OK) s = f->GetDirectionalDerivative(me, S->derivatives, 6, &S->vr_delta, 1, &seed, dd);
    if (s == fmi2OK) {
        if (!all_finite(dx, 6) || !all_finite(dd, 6)) { note("ME fmi2OK with non-finite derivatives"); e->failures++; }
        else e->me_ok++;
    } else if (s == fmi2Error && condition_named(lc)) {
        e->me_refused++;
    } else {
        note("ME at v0 = %g, u = (%g, %g, %g): %s, message %s", v0, u[0], u[1], u[2], status_name(s), lc->text);
        e->failures++;
    }
    f->Reset(me);
}

/* ME at (v_x = 20, inputs u) with parameter h: fmi2OK and the outputs, or fmi2Error. */
static fmi2Status me_point(Suite *S, fmi2Component me, LogCapture *lc, double h, double tol, const double u[3],
                           double out[5])
{
    const Fmu *f = &S->fmu;
    fmi2ValueReference vr_tol = md_vr(&S->md, "det_tolerance");
    fmi2ValueReference ov[5] = {S->vr_det, md_vr(&S->md, "mu_front_x_body"), md_vr(&S->md, "mu_rear_x"),
                                S->vr_load_front, S->vr_load_rear};
    f->Reset(me);
    capture_clear(lc);
    fmi2Status s = f->SetupExperiment(me, fmi2False, 0, 0.0, fmi2False, 0);
    if (s == fmi2OK) s = f->EnterInitializationMode(me);
    if (s == fmi2OK) s = f->SetReal(me, &S->vr_h, 1, &h);
    if (s == fmi2OK) s = f->SetReal(me, &vr_tol, 1, &tol);
    if (s == fmi2OK) s = f->SetReal(me, S->inputs, 3, u);
    if (s == fmi2OK) s = f->ExitInitializationMode(me);
    if (s == fmi2OK) s = f->GetReal(me, ov, 5, out);
    return s;
}

static void test_singularity(Suite *S)
{
    const Fmu *f = &S->fmu;
    LogCapture lc;
    capture_init(&lc);
    fmi2Component me = fmu_instantiate(f, &S->md, fmi2ModelExchange, "theorem-2.5", &lc);
    double out[5];
    /* the parameters as modelDescription.xml states their start values */
    const double m = md_find(&S->md, "m")->start, Izz = md_find(&S->md, "I_zz")->start;
    const double L = md_find(&S->md, "a")->start + md_find(&S->md, "b")->start;
    static const double kr[] = {0.05, 0.1, 1.0};
    static const double frac[] = {0.5, 0.9, 0.99, 0.998, 0.9995, 0.99999, 1.00001, 1.001, 1.1, 2.0};
    for (size_t q = 0; q < sizeof kr / sizeof kr[0]; q++) {
        double u[3] = {0.0, q == 2 ? -1.0 : 0.0, kr[q]};
        /* the tire coefficients do not depend on h: read them where the matrix is regular */
        fmi2Status s = me_point(S, me, &lc, 0.0, 1e-3, u, out);
        double mu_f = out[1], mu_r = out[2];
        if (!check(s == fmi2OK && mu_r - mu_f > 0.1, "Theorem 2.5, kappa_front = %g, kappa_rear = %g: mu_fx (body) = "
                   "%.6g, mu_rx = %.6g at h = 0", u[1], u[2], mu_f, mu_r)) continue;
        double h_sing = L / (mu_r - mu_f);
        int ok_ok = 0, refused_ok = 0, bad = 0;
        double worst_det = 0.0;
        for (size_t k = 0; k < sizeof frac / sizeof frac[0]; k++) {
            double h = frac[k] * h_sing, ratio = (L + h * (mu_f - mu_r)) / L;
            s = me_point(S, me, &lc, h, 1e-3, u, out);
            if (s == fmi2OK) {
                double det_theorem = m * m * Izz * (L + h * (mu_f - mu_r));
                double e = fabs(out[0] - det_theorem) / fabs(det_theorem);
                if (e > worst_det) worst_det = e;
                if (ratio < 1e-3 || !all_finite(out, 5) || e > 1e-9 / ratio) {
                    bad++;
                    note("h = %.9g (ratio %.3g): fmi2OK, det %.9g vs theorem %.9g, loads %g %g", h, ratio, out[0],
                         det_theorem, out[3], out[4]);
                } else ok_ok++;
            } else if (s == fmi2Error && capture_has(&lc, "singular extended mass matrix") && ratio < 1e-3) {
                refused_ok++;
            } else {
                bad++;
                note("h = %.9g (ratio %.3g): %s, log %s", h, ratio, status_name(s), lc.text);
            }
        }
        check(bad == 0, "Theorem 2.5 approached by h (singular at h = %.6g m): %d points with (a+b+h(mu_fx-mu_rx))"
              "/(a+b) >= 1e-3 gave fmi2OK, finite loads and det = m^2 I_zz (a+b+h(mu_fx-mu_rx)) (worst rel. %.1e); "
              "%d below gave fmi2Error naming the singular extended mass matrix", h_sing, ok_ok, worst_det, refused_ok);
        /* det_tolerance = 0: as close as the arithmetic allows */
        int bad0 = 0, ok0 = 0, ref0 = 0;
        static const double eps[] = {-1e-6, -1e-9, -1e-12, 0.0, 1e-12, 1e-9, 1e-6};
        for (size_t k = 0; k < sizeof eps / sizeof eps[0]; k++) {
            s = me_point(S, me, &lc, h_sing * (1.0 + eps[k]), 0.0, u, out);
            double dx[6];
            if (s == fmi2OK) s = f->EnterContinuousTimeMode(me);
            if (s == fmi2OK) s = f->GetDerivatives(me, dx, 6);
            if (s == fmi2OK) { if (all_finite(dx, 6) && all_finite(out, 5)) ok0++; else bad0++; }
            else if (s == fmi2Error && condition_named(&lc)) ref0++;
            else { bad0++; note("h = h_sing (1 %+g), det_tolerance 0: %s, %s", eps[k], status_name(s), lc.text); }
        }
        check(bad0 == 0, "  det_tolerance = 0, h = h_sing (1 +- 1e-6 .. 1e-12): %d fmi2OK with finite results, %d "
              "fmi2Error naming the condition, never NaN with fmi2OK", ok0, ref0);
    }
    f->FreeInstance(me);

    /* CS run into the singularity: large h, rear drive slip ramping up */
    fmi2Component cs = fmu_instantiate(f, &S->md, fmi2CoSimulation, "towards-singular", &lc);
    double h = 1.9, t = 0.0, values[MAX_VARIABLES];
    fmi2Status s = f->SetupExperiment(cs, fmi2False, 0, 0.0, fmi2False, 0);
    if (s == fmi2OK) s = f->EnterInitializationMode(cs);
    if (s == fmi2OK) s = f->SetReal(cs, &S->vr_h, 1, &h);
    if (s == fmi2OK) s = f->ExitInitializationMode(cs);
    int nan_ok = 0;
    for (int k = 0; k < 300 && s == fmi2OK; k++) {
        double kr_t = 0.15 * k / 300.0;
        s = f->SetReal(cs, &S->vr_kappa_rear, 1, &kr_t);
        if (s == fmi2OK) s = f->DoStep(cs, t, 0.01, fmi2True);
        t += 0.01;
        if (s == fmi2OK) s = f->GetReal(cs, S->reals, (size_t)S->n_reals, values);
        if (s == fmi2OK && !all_finite(values, (size_t)S->n_reals)) nan_ok++;
    }
    check(nan_ok == 0 && s == fmi2Error && capture_has(&lc, "singular extended mass matrix"),
          "CS run with h = 1.9 m and kappa_rear ramping to 0.15: stopped at t = %.2f s by fmi2Error naming the "
          "singular extended mass matrix, finite outputs before", t);
    f->FreeInstance(cs);
}

void test_extreme_operation(Suite *S)
{
    printf("-- 7. extreme but legal operation\n");
    const Fmu *f = &S->fmu;
    LogCapture lc;
    capture_init(&lc);
    fmi2Component cs = fmu_instantiate(f, &S->md, fmi2CoSimulation, "extreme-cs", &lc);
    fmi2Component me = fmu_instantiate(f, &S->md, fmi2ModelExchange, "extreme-me", &lc);
    static const double speeds[] = {1.0, 2.0, 5.0, 20.0, 50.0, 100.0};
    static const double deltas[] = {-0.6, -0.3, 0.0, 0.3, 0.6};
    static const double kappas[] = {-1.0, 0.0, 1.0};
    double t0 = wall_seconds();
    for (size_t iv = 0; iv < sizeof speeds / sizeof speeds[0]; iv++) {
        Extreme e;
        memset(&e, 0, sizeof e);
        for (size_t id = 0; id < 5; id++)
            for (size_t kf = 0; kf < 3; kf++)
                for (size_t kr = 0; kr < 3; kr++) {
                    double u[3] = {deltas[id], kappas[kf], kappas[kr]};
                    extreme_run(S, cs, me, &lc, speeds[iv], u, 1.0, 0.02, &e);
                }
        check(e.failures == 0, "v0 = %5.1f m/s, delta in {0, +-0.3, +-0.6}, kappa_front/rear in {0, +-1}: %ld CS runs "
              "of 1 s: %ld completed with finite outputs, %ld stopped by fmi2Error (%ld minimum speed, %ld singular, "
              "%ld other named); ME start point %ld fmi2OK finite, %ld refused", speeds[iv], e.runs, e.completed,
              e.stopped, e.by_speed, e.by_singular, e.by_other, e.me_ok, e.me_refused);
    }
    printf("     grid of %d CS runs took %.1f s\n", 6 * 5 * 3 * 3, wall_seconds() - t0);
    f->FreeInstance(cs);
    f->FreeInstance(me);
    test_singularity(S);
}
