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

typedef enum {
    LTCAR_VARIANT_LT_CAR = 1,  /* Pacejka tires, normal loads from the extended mass matrix */
    LTCAR_VARIANT_LT2_CAR = 2, /* linear decoupled tires, load transfer kept (Section II-A) */
    LTCAR_VARIANT_BICYCLE = 3  /* Pacejka tires, static normal loads (Appendix B) */
} LtcarVariant;

typedef enum {
    LTCAR_LOSS_STANDARD = 1, /* B = r1 / sqrt(1 + r2^2 s^2), the Magic Formula */
    LTCAR_LOSS_PRINTED = 2   /* B = r1 / (1 + r2^2 s^2), as printed in Appendix A */
} LtcarLossForm;

/* Appendix A: Magic Formula coefficients of one tire */
typedef struct {
    double d_x, c_x, b_x, e_x, c_xbeta, r_bx1, r_bx2;
    double d_y, c_y, b_y, e_y, c_ykappa, r_by1, r_by2;
} TireCoefficients;

typedef struct {
    double m, a, b, h, I_zz, I_xz, g;
    TireCoefficients front, rear;
    double v_min;         /* smallest admissible contact-point longitudinal speed */
    double det_tolerance; /* smallest admissible (a+b+h(mu_fx-mu_rx))/(a+b) */
    LtcarVariant variant;
    LtcarLossForm loss_form;
} CarParameters;

enum { LTCAR_NX = 6, LTCAR_NU = 3 };
/* state order: x, y, psi, v_x, v_y, psi_dot; input order: delta, kappa_front, kappa_rear */

/* Results of one evaluation, for a scalar type T (ad or double) */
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

#endif
