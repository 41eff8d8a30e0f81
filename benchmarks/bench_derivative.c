/* C micro-benchmark of the LT-CAR FMU: the cost of one derivative evaluation.
 *
 *   bench_derivative <path to ltcar.so> [repetitions]
 *
 * Times, in a C loop (no Python anywhere):
 *   model_eval      ltcar_evaluate() of fmu_src/ltcar_model.c, compiled into this program from the same
 *                   sources as the FMU, with the FMU's default (sports car) parameters;
 *   get_derivatives fmi2SetContinuousStates + fmi2GetDerivatives through the FMU binary (dlopen);
 *   directional     fmi2GetDirectionalDerivative, 6 derivatives along one state direction;
 *   trivial_call    fmi2GetReal of one up-to-date variable: the baseline cost of an FMI call;
 *   cs_step         fmi2SetReal of the 3 inputs + fmi2DoStep of 10 ms, 600 s simulated (a sinusoidal
 *                   steering run), giving the real-time factor of Co-Simulation driven from C.
 * Every figure is the best (smallest) of the repetitions, in ns per call, measured in CPU time of this
 * thread (CLOCK_THREAD_CPUTIME_ID), so that time the machine gives to other processes does not count;
 * the real-time factor of Co-Simulation is also given by wall-clock time. The last line is JSON.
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

static double wall(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}


static void default_parameters(CarParameters *p)
{
#define START(vr) VARIABLE_INFO[vr].start
    p->m = START(VR_m); p->a = START(VR_a); p->b = START(VR_b); p->h = START(VR_h);
    p->I_zz = START(VR_I_zz); p->I_xz = START(VR_I_xz); p->g = START(VR_g);
#define TIRE(dst, axle) \
    dst.d_x = START(VR_d_x_##axle); dst.c_x = START(VR_c_x_##axle); dst.b_x = START(VR_b_x_##axle); \
    dst.e_x = START(VR_e_x_##axle); dst.c_xbeta = START(VR_c_xbeta_##axle); dst.r_bx1 = START(VR_r_bx1_##axle); \
    dst.r_bx2 = START(VR_r_bx2_##axle); dst.d_y = START(VR_d_y_##axle); dst.c_y = START(VR_c_y_##axle); \
    dst.b_y = START(VR_b_y_##axle); dst.e_y = START(VR_e_y_##axle); dst.c_ykappa = START(VR_c_ykappa_##axle); \
    dst.r_by1 = START(VR_r_by1_##axle); dst.r_by2 = START(VR_r_by2_##axle);
    TIRE(p->front, front)
    TIRE(p->rear, rear)
    p->v_min = START(VR_v_min);
    p->det_tolerance = START(VR_det_tolerance);
    p->variant = (LtcarVariant)START(VR_variant);
    p->loss_form = (LtcarLossForm)START(VR_loss_function_form);
    p->derivatives_only = 0;
#undef TIRE
#undef START
}

/* points in the usual driving range: slip angles up to ~0.1 rad, moderate slips */
static void make_points(double x[N_POINTS][LTCAR_NX], double u[N_POINTS][LTCAR_NU])
{
    for (int i = 0; i < N_POINTS; i++) {
        double s = (double)i / N_POINTS;
        x[i][0] = 10.0 * s; x[i][1] = -5.0 * s; x[i][2] = 6.0 * s - 3.0;
        x[i][3] = 10.0 + 25.0 * s; x[i][4] = 0.8 * sin(7.0 * s); x[i][5] = 0.3 * cos(5.0 * s);
        u[i][0] = 0.05 * sin(3.0 * s); u[i][1] = -0.03 * s; u[i][2] = 0.04 * cos(4.0 * s);
    }
}

int main(int argc, char **argv)
{
    if (argc < 2) { fprintf(stderr, "usage: %s <ltcar.so> [repetitions]\n", argv[0]); return 2; }
    const int reps = argc > 2 ? atoi(argv[2]) : 5;
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen %s: %s\n", argv[1], dlerror()); return 2; }
    LOAD_MODEL_EXCHANGE(lib)
    LOAD(lib, fmi2GetRealTYPE *, fmi2GetReal)
    LOAD(lib, fmi2DoStepTYPE *, fmi2DoStep)

    static double x[N_POINTS][LTCAR_NX], u[N_POINTS][LTCAR_NU];
    make_points(x, u);
    double checksum = 0.0;

    /* 1. the model function itself */
    CarParameters p;
    default_parameters(&p);
    char message[512];
    double best_model = INFINITY;
    const long n_model = 400000;
    for (int r = 0; r < reps; r++) {
        double t0 = now();
        for (long i = 0; i < n_model; i++) {
            const int k = (int)(i % N_POINTS);
            ad s[LTCAR_NX], in[LTCAR_NU];
            for (int j = 0; j < LTCAR_NX; j++) s[j] = ad_const(x[k][j]);
            for (int j = 0; j < LTCAR_NU; j++) in[j] = ad_const(u[k][j]);
            CarEvaluation e;
            if (ltcar_evaluate(&p, s, in, &e, message, sizeof message) != LTCAR_OK) {
                fprintf(stderr, "ltcar_evaluate refused point %d: %s\n", k, message);
                return 1;
            }
            checksum += e.der[3].v;
        }
        double dt = (now() - t0) / (double)n_model;
        if (dt < best_model) best_model = dt;
    }

    /* 2.-4. through the FMU binary, Model Exchange */
    fmi2CallbackFunctions cb = {logger, alloc_memory, free, NULL, NULL};
    fmi2Component me = fmi2Instantiate("bench-me", fmi2ModelExchange, MODEL_GUID, NULL, &cb, fmi2False, fmi2False);
    if (!me) { fprintf(stderr, "fmi2Instantiate failed\n"); return 1; }
    if (fmi2SetupExperiment(me, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(me) != fmi2OK || fmi2ExitInitializationMode(me) != fmi2OK ||
        fmi2EnterContinuousTimeMode(me) != fmi2OK) return 1;
    const fmi2ValueReference input_vr[LTCAR_NU] = {VR_delta, VR_kappa_front, VR_kappa_rear};
    const long n_fmi = 400000;
    double best_der = INFINITY, best_dir = INFINITY, best_trivial = INFINITY;
    for (int r = 0; r < reps; r++) {
        double dx[LTCAR_NX];
        double t0 = now();
        for (long i = 0; i < n_fmi; i++) {
            const int k = (int)(i % N_POINTS);
            if (fmi2SetContinuousStates(me, x[k], LTCAR_NX) != fmi2OK || fmi2GetDerivatives(me, dx, LTCAR_NX) != fmi2OK)
                return 1;
            checksum += dx[4];
        }
        double dt = (now() - t0) / (double)n_fmi;
        if (dt < best_der) best_der = dt;

        const fmi2ValueReference known[1] = {VR_v_y};
        const fmi2Real seed[1] = {1.0};
        t0 = now();
        for (long i = 0; i < n_fmi; i++) {
            const int k = (int)(i % N_POINTS);
            if (fmi2SetContinuousStates(me, x[k], LTCAR_NX) != fmi2OK ||
                fmi2GetDirectionalDerivative(me, DERIVATIVE_VRS, LTCAR_NX, known, 1, seed, dx) != fmi2OK)
                return 1;
            checksum += dx[5];
        }
        dt = (now() - t0) / (double)n_fmi;
        if (dt < best_dir) best_dir = dt;

        const fmi2ValueReference one[1] = {STATE_VRS[3]};
        fmi2Real value;
        t0 = now();
        for (long i = 0; i < n_fmi; i++) {
            if (fmi2GetReal(me, one, 1, &value) != fmi2OK) return 1;
            checksum += value;
        }
        dt = (now() - t0) / (double)n_fmi;
        if (dt < best_trivial) best_trivial = dt;
    }
    fmi2FreeInstance(me);

    /* 5. Co-Simulation from C: 600 s at 10 ms communication steps */
    const double h = 0.01, t_end = 600.0;
    const long n_steps = (long)(t_end / h + 0.5);
    double best_step = INFINITY, best_step_wall = INFINITY;
    for (int r = 0; r < reps; r++) {
        fmi2Component cs = fmi2Instantiate("bench-cs", fmi2CoSimulation, MODEL_GUID, NULL, &cb, fmi2False, fmi2False);
        if (!cs || fmi2SetupExperiment(cs, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
            fmi2EnterInitializationMode(cs) != fmi2OK || fmi2ExitInitializationMode(cs) != fmi2OK) return 1;
        double t0 = now(), w0 = wall();
        for (long i = 0; i < n_steps; i++) {
            const double t = (double)i * h;
            const fmi2Real in[LTCAR_NU] = {0.03 * sin(0.5 * t), 0.0, 0.004};
            if (fmi2SetReal(cs, input_vr, LTCAR_NU, in) != fmi2OK || fmi2DoStep(cs, t, h, fmi2True) != fmi2OK) {
                fprintf(stderr, "Co-Simulation failed at t = %g\n", t);
                return 1;
            }
        }
        double dt = (now() - t0) / (double)n_steps, dw = (wall() - w0) / (double)n_steps;
        if (dt < best_step) best_step = dt;
        if (dw < best_step_wall) best_step_wall = dw;
        fmi2Real v;
        const fmi2ValueReference vr_vx[1] = {VR_v_x};
        fmi2GetReal(cs, vr_vx, 1, &v);
        checksum += v;
        fmi2FreeInstance(cs);
    }
    (void)LOG_CATEGORY_NAMES;

    printf("model_eval       %10.1f ns  (ltcar_evaluate, one derivative evaluation with its AD tangents)\n",
           1e9 * best_model);
    printf("get_derivatives  %10.1f ns  (fmi2SetContinuousStates + fmi2GetDerivatives)\n", 1e9 * best_der);
    printf("directional      %10.1f ns  (fmi2SetContinuousStates + fmi2GetDirectionalDerivative, 6 unknowns)\n",
           1e9 * best_dir);
    printf("trivial_call     %10.1f ns  (fmi2GetReal of one up-to-date variable)\n", 1e9 * best_trivial);
    printf("cs_step          %10.1f ns  (fmi2SetReal 3 inputs + fmi2DoStep 10 ms) -> real-time factor %.0f "
           "(%.0f by wall clock)\n", 1e9 * best_step, h / best_step, h / best_step_wall);
    printf("checksum %.17g\n", checksum);
    printf("{\"model_eval_ns\": %.3f, \"get_derivatives_ns\": %.3f, \"directional_ns\": %.3f, \"trivial_call_ns\": %.3f, "
           "\"cs_step_ns\": %.3f, \"cs_rtf_c\": %.1f, \"cs_rtf_c_wall\": %.1f, \"repetitions\": %d}\n",
           1e9 * best_model, 1e9 * best_der, 1e9 * best_dir, 1e9 * best_trivial, 1e9 * best_step, h / best_step,
           h / best_step_wall, reps);
    dlclose(lib);
    return 0;
}
