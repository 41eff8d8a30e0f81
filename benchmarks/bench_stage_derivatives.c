/* C micro-benchmark of the LT-CAR FMU: the derivatives PRONTO needs at one RK4 stage point.
 *
 *   bench_stage_derivatives <path to ltcar.so> [repetitions] [variant 1|2|3]
 *
 * At each point (64 points in the driving range, some at large slips), through the FMU binary (dlopen),
 * with the 6 states and 2 controlled inputs (delta, kappa_rear) as PRONTO's harness/pronto/_fmi_kernels.c
 * asks for them:
 *   first_order   the first-order kernel's work: fmi2SetContinuousStates + fmi2SetReal of the inputs +
 *                 fmi2GetDerivatives + 8 fmi2GetDirectionalDerivative (one per state or input, 6 unknowns)
 *                 -- the baseline;
 *   second_order  one ltcar_fmi2GetSecondDirectionalDerivative with 8 unit seeds at the point, the 6
 *                 state derivatives as unknowns: f, f' and f'' at once;
 *   vector_first  f and f' by the FMU's vector entry point (ltcar_fmi2GetVectorDirectionalDerivative, two
 *                 calls of 4 unit seeds each): the cheapest first-order evaluation this FMU offers, so that
 *                 second_order - vector_first bounds what the second derivatives add to a linearization.
 * Every figure is the best (smallest) of the repetitions, in ns per point, CPU time of this thread. The
 * last line is JSON with the ratio second_order / first_order.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "bench_fmi_common.h"
#include "fmi2FunctionTypes.h"
#include "ltcar_model.h"
#include "model_variables.h"

#define N_POINTS 64
#define NZ 8

typedef fmi2Status vector_fn(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[], size_t,
                             const fmi2Real[], const fmi2ValueReference[], size_t, const fmi2Real[],
                             const fmi2ValueReference[], size_t, fmi2Real[], fmi2Real[]);
typedef fmi2Status second_fn(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[], size_t,
                             const fmi2Real[], const fmi2Real[], const fmi2ValueReference[], size_t, fmi2Real[],
                             fmi2Real[], fmi2Real[]);


/* points from mild to large slips (rear slip angle up to ~0.15 rad, kappa_rear up to 0.12) */
static void make_points(double z[N_POINTS][NZ])
{
    for (int i = 0; i < N_POINTS; i++) {
        double s = (double)i / N_POINTS;
        z[i][0] = 10.0 * s; z[i][1] = -5.0 * s; z[i][2] = 6.0 * s - 3.0;
        z[i][3] = 8.0 + 20.0 * s; z[i][4] = 1.5 * sin(7.0 * s); z[i][5] = 0.6 * cos(5.0 * s);
        z[i][6] = 0.08 * sin(3.0 * s); z[i][7] = 0.12 * cos(4.0 * s);
    }
}

int main(int argc, char **argv)
{
    if (argc < 2) { fprintf(stderr, "usage: %s <ltcar.so> [repetitions] [variant]\n", argv[0]); return 2; }
    const int reps = argc > 2 ? atoi(argv[2]) : 5;
    const int variant = argc > 3 ? atoi(argv[3]) : 1;
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen %s: %s\n", argv[1], dlerror()); return 2; }
    LOAD_MODEL_EXCHANGE(lib)
    LOAD(lib, fmi2SetIntegerTYPE *, fmi2SetInteger)
    LOAD(lib, second_fn *, ltcar_fmi2GetSecondDirectionalDerivative)
    LOAD(lib, vector_fn *, ltcar_fmi2GetVectorDirectionalDerivative)

    static double z[N_POINTS][NZ];
    make_points(z);
    fmi2CallbackFunctions cb = {logger, alloc_memory, free, NULL, NULL};
    fmi2Component me = fmi2Instantiate("bench-stage", fmi2ModelExchange, MODEL_GUID, NULL, &cb, fmi2False, fmi2False);
    if (!me) { fprintf(stderr, "fmi2Instantiate failed\n"); return 1; }
    const fmi2ValueReference vr_variant[1] = {VR_variant};
    const fmi2Integer v_variant[1] = {variant};
    if (fmi2SetupExperiment(me, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(me) != fmi2OK || fmi2SetInteger(me, vr_variant, 1, v_variant) != fmi2OK ||
        fmi2ExitInitializationMode(me) != fmi2OK || fmi2EnterContinuousTimeMode(me) != fmi2OK) {
        fprintf(stderr, "initialization failed (variant %d)\n", variant);
        return 1;
    }
    const fmi2ValueReference vr_u[2] = {VR_delta, VR_kappa_rear};
    fmi2ValueReference known[NZ];
    for (int i = 0; i < LTCAR_NX; i++) known[i] = STATE_VRS[i];
    known[6] = VR_delta;
    known[7] = VR_kappa_rear;
    double seed[NZ * NZ];
    memset(seed, 0, sizeof seed);
    for (int a = 0; a < NZ; a++) seed[a * NZ + a] = 1.0;

    const long n = 20000;
    double best_first = INFINITY, best_second = INFINITY, best_vector = INFINITY, checksum = 0.0, max_diff = 0.0;
    double seed4[NZ * 4]; /* unit seeds of directions 0..3 and (seed4b) 4..7, known-major */
    double seed4b[NZ * 4];
    memset(seed4, 0, sizeof seed4);
    memset(seed4b, 0, sizeof seed4b);
    for (int a = 0; a < 4; a++) { seed4[a * 4 + a] = 1.0; seed4b[(a + 4) * 4 + a] = 1.0; }
    for (int r = 0; r < reps; r++) {
        double f[LTCAR_NX], df[NZ][LTCAR_NX];
        double t0 = now();
        for (long i = 0; i < n; i++) {
            const double *p = z[i % N_POINTS];
            if (fmi2SetContinuousStates(me, p, LTCAR_NX) != fmi2OK || fmi2SetReal(me, vr_u, 2, p + 6) != fmi2OK ||
                fmi2GetDerivatives(me, f, LTCAR_NX) != fmi2OK)
                return 1;
            for (int a = 0; a < NZ; a++) {
                const double one[1] = {1.0};
                if (fmi2GetDirectionalDerivative(me, DERIVATIVE_VRS, LTCAR_NX, known + a, 1, one, df[a]) != fmi2OK)
                    return 1;
            }
            checksum += f[4] + df[3][5];
        }
        double dt = (now() - t0) / (double)n;
        if (dt < best_first) best_first = dt;

        double v[LTCAR_NX], dv[LTCAR_NX * NZ], d2v[LTCAR_NX * NZ * (NZ + 1) / 2];
        t0 = now();
        for (long i = 0; i < n; i++) {
            const double *p = z[i % N_POINTS];
            if (ltcar_fmi2GetSecondDirectionalDerivative(me, known, NZ, p, NZ, seed, NULL, DERIVATIVE_VRS, LTCAR_NX, v,
                                                         dv, d2v) != fmi2OK)
                return 1;
            checksum += v[4] + d2v[7];
        }
        dt = (now() - t0) / (double)n;
        if (dt < best_second) best_second = dt;
        double vv[LTCAR_NX], dvv[LTCAR_NX * 4];
        t0 = now();
        for (long i = 0; i < n; i++) {
            const double *p = z[i % N_POINTS];
            if (ltcar_fmi2GetVectorDirectionalDerivative(me, known, NZ, p, 4, seed4, NULL, 0, NULL, DERIVATIVE_VRS,
                                                         LTCAR_NX, vv, dvv) != fmi2OK ||
                ltcar_fmi2GetVectorDirectionalDerivative(me, known, NZ, p, 4, seed4b, NULL, 0, NULL, DERIVATIVE_VRS,
                                                         LTCAR_NX, vv, dvv) != fmi2OK)
                return 1;
            checksum += vv[4] + dvv[7];
        }
        dt = (now() - t0) / (double)n;
        if (dt < best_vector) best_vector = dt;
        /* the two agree on f and f' at the last point */
        for (int k = 0; k < LTCAR_NX; k++) {
            max_diff = fmax(max_diff, fabs(v[k] - f[k]));
            for (int a = 0; a < NZ; a++) max_diff = fmax(max_diff, fabs(dv[k * NZ + a] - df[a][k]));
        }
    }
    fmi2FreeInstance(me);
    (void)LOG_CATEGORY_NAMES;
    printf("first_order   %9.1f ns per point (set point, f, 8 fmi2GetDirectionalDerivative)\n", 1e9 * best_first);
    printf("second_order  %9.1f ns per point (one ltcar_fmi2GetSecondDirectionalDerivative: f, f', f'')\n",
           1e9 * best_second);
    printf("vector_first  %9.1f ns per point (two ltcar_fmi2GetVectorDirectionalDerivative: f, f')\n",
           1e9 * best_vector);
    printf("ratio second_order / first_order %.3f, second_order / vector_first %.3f; largest difference of f, f' between them %.3g; checksum %.17g\n",
           best_second / best_first, best_second / best_vector, max_diff, checksum);
    printf("{\"first_order_ns\": %.3f, \"second_order_ns\": %.3f, \"vector_first_ns\": %.3f, \"ratio\": %.4f, "
           "\"ratio_vector\": %.4f, \"variant\": %d, \"repetitions\": %d}\n", 1e9 * best_first, 1e9 * best_second,
           1e9 * best_vector, best_second / best_first, best_second / best_vector, variant, reps);
    dlclose(lib);
    return max_diff > 1e-9 ? 1 : 0;
}
