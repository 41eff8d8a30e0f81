/* Dormand-Prince 5(4) with first-same-as-last and a standard step-size
 * controller (Hairer, Norsett, Wanner, Solving ODEs I, II.4). */
#include <math.h>
#include "ltcar_integrator.h"

/* Everything defined from here on is internal to the FMU binary (hidden), whatever flags an importer rebuilds
   the sources with; only the functions declared with FMI2_Export / FMI3_Export (default visibility) are
   exported. The system headers stay above this line. */
#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif

#define N INTEGRATOR_N

static const double C2 = 1.0 / 5, C3 = 3.0 / 10, C4 = 4.0 / 5, C5 = 8.0 / 9;
static const double A21 = 1.0 / 5;
static const double A31 = 3.0 / 40, A32 = 9.0 / 40;
static const double A41 = 44.0 / 45, A42 = -56.0 / 15, A43 = 32.0 / 9;
static const double A51 = 19372.0 / 6561, A52 = -25360.0 / 2187, A53 = 64448.0 / 6561, A54 = -212.0 / 729;
static const double A61 = 9017.0 / 3168, A62 = -355.0 / 33, A63 = 46732.0 / 5247, A64 = 49.0 / 176,
                    A65 = -5103.0 / 18656;
static const double B1 = 35.0 / 384, B3 = 500.0 / 1113, B4 = 125.0 / 192, B5 = -2187.0 / 6784, B6 = 11.0 / 84;
/* difference between the 5th and the embedded 4th order weights */
static const double E1 = 71.0 / 57600, E3 = -71.0 / 16695, E4 = 71.0 / 1920, E5 = -17253.0 / 339200,
                    E6 = 22.0 / 525, E7 = -1.0 / 40;

IntegratorResult dopri5_advance(OdeRightHandSide f, void *ctx, double t0, double t1,
                                double y[N], double rtol, double h_max,
                                IntegratorMemory *mem, double *t_reached)
{
    double k1[N], k2[N], k3[N], k4[N], k5[N], k6[N], k7[N], ys[N], y_new[N];
    double t = t0;
    *t_reached = t0;
    if (t1 <= t0) return INTEGRATOR_OK;
    double h = mem->h;
    if (!(h > 0.0)) h = 1e-3;
    if (h > h_max) h = h_max;

    if (f(ctx, t, y, k1)) return INTEGRATOR_MODEL_FAILED;
    mem->evaluations++;
    /* Work limit: a legal but absurd right-hand side (e.g. c_y_rear = 1e300) oscillates on every
     * scale and the controller would shrink the step to nanoseconds, so that one communication step
     * takes minutes. Give up as for a step-size underflow once the attempted steps exceed what
     * h_max forces by 10^5 per second of the interval plus 10^5. */
    const double budget = 1e5 * (1.0 + (t1 - t0)) + 2.0 * (t1 - t0) / h_max;
    double attempts = 0.0;
    int last = 0;
    /* A refused stage (an intermediate point of the step outside the model's domain, e.g. below v_min, while
     * the solution itself may stay inside) rejects the step like a too-large error estimate: the step is
     * shrunk and retried. Only when the steps from t underflow with the model still refusing does the call
     * fail as INTEGRATOR_MODEL_FAILED at t (the solution leaves the domain there). */
    int refused = 0;
    while (!last) {
        const IntegratorResult give_up = refused ? INTEGRATOR_MODEL_FAILED : INTEGRATOR_STEP_TOO_SMALL;
        if (++attempts > budget) return give_up;
        double h_step = h;
        if (t + h_step >= t1 || t + 1.01 * h_step >= t1) { h_step = t1 - t; last = 1; }
        if (h_step < 1e-14 * fmax(1.0, fabs(t))) return give_up;
        int i;
#define STAGE(tc, yc, k)                                          \
        do {                                                      \
            mem->evaluations++;                                   \
            if (f(ctx, (tc), (yc), (k))) goto stage_refused;      \
        } while (0)
        for (i = 0; i < N; i++) ys[i] = y[i] + h_step * A21 * k1[i];
        STAGE(t + C2 * h_step, ys, k2);
        for (i = 0; i < N; i++) ys[i] = y[i] + h_step * (A31 * k1[i] + A32 * k2[i]);
        STAGE(t + C3 * h_step, ys, k3);
        for (i = 0; i < N; i++) ys[i] = y[i] + h_step * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
        STAGE(t + C4 * h_step, ys, k4);
        for (i = 0; i < N; i++) ys[i] = y[i] + h_step * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
        STAGE(t + C5 * h_step, ys, k5);
        for (i = 0; i < N; i++)
            ys[i] = y[i] + h_step * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
        STAGE(t + h_step, ys, k6);
        for (i = 0; i < N; i++)
            y_new[i] = y[i] + h_step * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]);
        STAGE(t + h_step, y_new, k7);
#undef STAGE
        refused = 0;

        double err = 0.0;
        for (i = 0; i < N; i++) {
            double e = h_step * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            double sc = rtol * (1.0 + fmax(fabs(y[i]), fabs(y_new[i])));
            err += (e / sc) * (e / sc);
        }
        err = sqrt(err / N);
        double factor = (err > 0.0) ? 0.9 * pow(err, -0.2) : 5.0;
        if (factor > 5.0) factor = 5.0;
        if (factor < 0.2) factor = 0.2;
        if (err <= 1.0 && isfinite(err)) {
            t = last ? t1 : t + h_step;
            for (i = 0; i < N; i++) { y[i] = y_new[i]; k1[i] = k7[i]; }
            *t_reached = t;
            mem->accepted++;
            /* keep the controller's proposal, not the shortened last step */
            if (!last || h_step >= h) h = h_step * factor;
            if (h > h_max) h = h_max;
        } else {
            mem->rejected++;
            h = h_step * (isfinite(err) ? fmax(0.2, factor) : 0.2);
            last = 0;
        }
        continue;
    stage_refused:
        refused = 1;
        mem->rejected++;
        h = 0.2 * h_step;
        last = 0;
    }
    mem->h = h;
    return INTEGRATOR_OK;
}

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif
