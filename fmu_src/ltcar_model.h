/* LT-CAR: single-track rigid car with load transfer (Rucco, Notarstefano,
 * Hauser, "Optimal control based dynamics exploration of a rigid car with
 * load transfer"), Section II, with its LT2-CAR and bicycle variants.
 *
 * This is the only implementation of the model's equations in the project.
 * It knows nothing about FMI: ltcar_variables.c maps the variables of
 * modelDescription.xml to the structures below.
 */
#ifndef LTCAR_MODEL_H
#define LTCAR_MODEL_H

#include <stddef.h>
#include "ad.h"
#include "ad2.h"
#include "adv.h"

typedef enum {
    LTCAR_VARIANT_LT_CAR = 1,  /* Pacejka tires, normal loads from the extended mass matrix */
    LTCAR_VARIANT_LT2_CAR = 2, /* linear decoupled tires, load transfer kept (Section II-A) */
    LTCAR_VARIANT_BICYCLE = 3  /* Pacejka tires, static normal loads (Appendix B) */
} LtcarVariant;

typedef enum {
    LTCAR_LOSS_STANDARD = 1, /* B = r1 / sqrt(1 + r2^2 s^2), the Magic Formula */
    LTCAR_LOSS_PRINTED = 2   /* B = r1 / (1 + r2^2 s^2), as printed in Appendix A */
} LtcarLossForm;

/* Appendix A: Magic Formula coefficients of one tire, for a scalar type T (double, or adv for parameters
 * that carry tangents) */
#define LTCAR_TIRE_FIELDS(T)                         \
    T d_x, c_x, b_x, e_x, c_xbeta, r_bx1, r_bx2;      \
    T d_y, c_y, b_y, e_y, c_ykappa, r_by1, r_by2;
enum { LTCAR_TIRE_COEFFICIENTS = 14 };

#define LTCAR_PARAMETER_FIELDS(T, TIRES)                                                     \
    T m, a, b, h, I_zz, I_xz, g;                                                             \
    TIRES front, rear;                                                                       \
    double v_min;         /* smallest admissible contact-point longitudinal speed */         \
    double det_tolerance; /* smallest admissible (a+b+h(mu_fx-mu_rx))/(a+b) */               \
    LtcarVariant variant;                                                                    \
    LtcarLossForm loss_form;                                                                 \
    int derivatives_only; /* 1: the state derivatives alone, no outputs (the vector and second-order copies) */

typedef struct { LTCAR_TIRE_FIELDS(double) } TireCoefficients;
typedef struct { LTCAR_PARAMETER_FIELDS(double, TireCoefficients) } CarParameters;
/* the same parameters as vector forward-mode numbers (adv.h): derivatives with respect to them */
typedef struct { LTCAR_TIRE_FIELDS(adv) } TireCoefficientsV;
typedef struct { LTCAR_PARAMETER_FIELDS(adv, TireCoefficientsV) } CarParametersV;

enum { LTCAR_NX = 6, LTCAR_NU = 3 };
/* state order: x, y, psi, v_x, v_y, psi_dot; input order: delta, kappa_front, kappa_rear */

/* Results of one evaluation, for a scalar type T (ad, double, ad2, ad2w or adv) */
#define LTCAR_EVALUATION_FIELDS(T)                                                  \
    T der[LTCAR_NX];                                                                \
    T v, beta, a_x, a_y;                                                            \
    T load_front, load_rear;             /* positive axle loads, -f_fz and -f_rz */ \
    T tire_force_front_x, tire_force_front_y, tire_force_rear_x, tire_force_rear_y; \
    T beta_front, beta_rear;             /* tire slip angles */                     \
    T mu_front_x, mu_front_y, mu_rear_x, mu_rear_y; /* tire-frame coefficients */   \
    T mu_front_x_body, mu_front_y_body;  /* front coefficients in the body frame */ \
    T det_extended_mass_matrix;                                                     \
    int axle_lifted;                     /* 1 if a computed axle load is negative */

typedef struct { LTCAR_EVALUATION_FIELDS(ad) } CarEvaluation; /* values and tangents */
typedef struct { LTCAR_EVALUATION_FIELDS(double) } CarValues; /* values only */
typedef struct { LTCAR_EVALUATION_FIELDS(ad2) } CarEvaluation2; /* values, first and second derivatives */
typedef struct { LTCAR_EVALUATION_FIELDS(ad2w) } CarEvaluation2w; /* the same, windowed numbers (ad2.h) */
typedef struct { LTCAR_EVALUATION_FIELDS(adv) } CarEvaluationV; /* values and ADV_N tangents (adv.h) */
_Static_assert(AD2_N == LTCAR_NX + LTCAR_NU, "second-order numbers carry one parameter per state and input");

typedef enum {
    LTCAR_OK = 0,
    LTCAR_BELOW_MINIMUM_SPEED,
    LTCAR_SINGULAR_EXTENDED_MASS_MATRIX,
    LTCAR_NOT_FINITE
} LtcarResult;

/* Checks the physical parameters; returns 0 if valid, otherwise writes a
 * message naming the offending parameter into msg and returns -1. */
int ltcar_check_parameters(const CarParameters *p, char *msg, size_t msglen);

/* Evaluates the model at (state, input). Tangents of state and input give
 * the direction of the directional derivative carried in the results. Every
 * result (derivatives and outputs, and their tangents) is checked to be
 * finite. On failure writes a message naming the problem into msg. No
 * allocation, no global state. */
LtcarResult ltcar_evaluate(const CarParameters *p, const ad state[LTCAR_NX],
                           const ad input[LTCAR_NU], CarEvaluation *out,
                           char *msg, size_t msglen);

/* The same model, values only (no tangents): identical values, less work. */
LtcarResult ltcar_evaluate_values(const CarParameters *p, const double state[LTCAR_NX],
                                  const double input[LTCAR_NU], CarValues *out,
                                  char *msg, size_t msglen);

/* The same model over second-order numbers (ad2.h): the gradients and packed
 * Hessians of state and input with respect to up to AD2_N parameters give
 * those of every result (exact to round-off). Same refusals and messages. */
LtcarResult ltcar_evaluate_second_order(const CarParameters *p, const ad2 state[LTCAR_NX],
                                        const ad2 input[LTCAR_NU], CarEvaluation2 *out,
                                        char *msg, size_t msglen);

/* The same over windowed numbers (ad2.h): identical values and refusals; a result whose derivatives
 * do not fit the window is marked (ad2w_overflowed) and must be taken from ltcar_evaluate_second_order. */
LtcarResult ltcar_evaluate_second_order_windowed(const CarParameters *p, const ad2w state[LTCAR_NX],
                                                 const ad2w input[LTCAR_NU], CarEvaluation2w *out,
                                                 char *msg, size_t msglen);

/* The same model over vector forward-mode numbers (adv.h) with the parameters as such numbers too: the
 * tangents of the results are the derivatives along ADV_N directions in (state, input, parameters)
 * at once (exact to round-off). Same values, refusals and messages. */
LtcarResult ltcar_evaluate_vector(const CarParametersV *p, const adv state[LTCAR_NX], const adv input[LTCAR_NU],
                                  CarEvaluationV *out, char *msg, size_t msglen);

/* The parameters p as vector numbers without tangents (seed them afterwards), all outputs wanted */
void ltcar_parameters_vector(const CarParameters *p, CarParametersV *pv);

#endif
