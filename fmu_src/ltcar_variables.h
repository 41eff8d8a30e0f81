/* Which variable of modelDescription.xml is which quantity of the LT-CAR model.
 *
 * The instance core (instance.c) keeps every variable in one array indexed by
 * value reference; this file maps those arrays onto the structures of
 * ltcar_model.h: the parameters, the input vector, the computed variables
 * (outputs and state derivatives) of one evaluation and their tangents.
 */
#ifndef LTCAR_VARIABLES_H
#define LTCAR_VARIABLES_H

#include <stddef.h>

#include "config.h"
#include "ltcar_model.h"

_Static_assert(N_STATES == LTCAR_NX, "modelDescription.xml must declare the six states of LT-CAR");

/* The inputs, in the model's input order (delta, kappa_front, kappa_rear) */
extern const ValueReference LTCAR_INPUT_VRS[LTCAR_NU];

/* The model parameters held in the variable arrays */
void ltcar_parameters(const double real[N_REAL_VARIABLES], const int integer[N_INTEGER_VARIABLES],
                      CarParameters *p);

/* Copies every computed variable of a values-only evaluation into the variable array. */
void ltcar_store_values(double real[N_REAL_VARIABLES], const CarValues *e);

/* The tangent of variable vr in an evaluation; returns 0 if vr is not computed by the model. */
int ltcar_tangent(const CarEvaluation *e, unsigned vr, double *tangent);

/* 1 if the model computes variable vr (a derivative or an output) */
int ltcar_is_computed(unsigned vr);
/* The field of a second-order evaluation (full or windowed numbers) holding variable vr; NULL if none */
const ad2 *ltcar_field2(const CarEvaluation2 *e, unsigned vr);
const ad2w *ltcar_field2w(const CarEvaluation2w *e, unsigned vr);
/* The field of a vector evaluation (adv.h) holding variable vr; NULL if none */
const adv *ltcar_field_v(const CarEvaluationV *e, unsigned vr);
/* The field of the vector parameters holding parameter vr, for the parameters the model's equations use
 * (m ... r_by2_rear); NULL for any other variable (v_min and det_tolerance are thresholds of refusals,
 * cs_rel_tol and cs_max_step settings of the Co-Simulation integrator, neither has a derivative) */
adv *ltcar_parameter_field_v(CarParametersV *p, unsigned vr);

/* Relative tolerance and largest step of the Co-Simulation integrator */
void ltcar_step_settings(const double real[N_REAL_VARIABLES], double *rel_tol, double *max_step);

/* A one-line summary of the initial point (speed and axle loads) for the event log */
void ltcar_describe_start(const double real[N_REAL_VARIABLES], char *buf, size_t n);

#endif
