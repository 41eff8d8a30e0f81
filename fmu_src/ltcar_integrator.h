/* Adaptive Dormand-Prince 5(4) integrator for the Co-Simulation interface. */
#ifndef LTCAR_INTEGRATOR_H
#define LTCAR_INTEGRATOR_H

#include <stddef.h>

enum { INTEGRATOR_N = 6 };

/* Right-hand side: returns 0 on success, non-zero if the model refused. */
typedef int (*OdeRightHandSide)(void *context, double t, const double y[INTEGRATOR_N], double dy[INTEGRATOR_N]);

typedef struct {
    double h;                  /* step size carried from one call to the next (0: choose) */
    unsigned long accepted;    /* statistics */
    unsigned long rejected;
    unsigned long evaluations;
} IntegratorMemory;

typedef enum {
    INTEGRATOR_OK = 0,
    INTEGRATOR_MODEL_FAILED,   /* the right-hand side refused at the start point, or at the stage points of
                                  every step from *t_reached down to round-off (a refused stage otherwise only
                                  rejects the step, which is retried shorter); *t_reached is the last good time */
    INTEGRATOR_STEP_TOO_SMALL  /* the error control drove the step below round-off, or the steps
                                  attempted exceeded the work limit (see dopri5_advance) */
} IntegratorResult;

/* Advances y from t0 to exactly t1 with local error control
 * |err_i| <= rtol * (1 + max(|y_i(t)|, |y_i(t+h)|)). On failure y holds the
 * state at *t_reached. */
IntegratorResult dopri5_advance(OdeRightHandSide f, void *context, double t0, double t1,
                                double y[INTEGRATOR_N], double rtol, double h_max,
                                IntegratorMemory *mem, double *t_reached);

#endif
