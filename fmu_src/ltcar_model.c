/* LT-CAR model: parameter checks, and the five compiled copies of the
 * equations in ltcar_model_body.h (see docs/model.md), with a sixth copy of
 * its tire functions for the second-order copies.
 */
#include <math.h>
#include <stdio.h>
#include "ltcar_model.h"

/* Everything defined from here on is internal to the FMU binary (hidden), whatever flags an importer rebuilds
   the sources with; only the functions declared with FMI2_Export / FMI3_Export (default visibility) are
   exported. The system headers stay above this line. */
#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif

static int positive_finite(double x) { return isfinite(x) && x > 0.0; }

int ltcar_check_parameters(const CarParameters *p, char *msg, size_t msglen)
{
#define REQUIRE(cond, name, what) \
    do { if (!(cond)) { snprintf(msg, msglen, "parameter %s = %g is invalid: %s", #name, (double)(p->name), what); return -1; } } while (0)
    REQUIRE(positive_finite(p->m), m, "the mass must be positive and finite");
    REQUIRE(positive_finite(p->a), a, "the centre of mass to front contact distance must be positive and finite");
    REQUIRE(positive_finite(p->b), b, "the rear contact to centre of mass distance must be positive and finite");
    REQUIRE(isfinite(p->h) && p->h >= 0.0, h, "the centre of mass height must be non-negative and finite");
    REQUIRE(positive_finite(p->I_zz), I_zz, "the yaw inertia must be positive and finite");
    REQUIRE(isfinite(p->I_xz), I_xz, "must be finite");
    REQUIRE(isfinite(p->g) && p->g >= 0.0, g, "gravity must be non-negative and finite");
    REQUIRE(positive_finite(p->v_min), v_min, "the minimum speed must be positive and finite");
    REQUIRE(isfinite(p->det_tolerance) && p->det_tolerance >= 0.0, det_tolerance, "must be non-negative and finite");
#undef REQUIRE
    const TireCoefficients *tires[2] = {&p->front, &p->rear};
    const char *axle[2] = {"front", "rear"};
    static const char *const names[14] = {"d_x", "c_x", "b_x", "e_x", "c_xbeta", "r_bx1", "r_bx2",
                                          "d_y", "c_y", "b_y", "e_y", "c_ykappa", "r_by1", "r_by2"};
    for (int k = 0; k < 2; k++) {
        const double *c = &tires[k]->d_x;
        for (int i = 0; i < 14; i++) {
            if (!isfinite(c[i])) {
                snprintf(msg, msglen, "parameter %s_%s = %g is invalid: tire coefficients must be finite",
                         names[i], axle[k], c[i]);
                return -1;
            }
        }
    }
    if (p->variant < LTCAR_VARIANT_LT_CAR || p->variant > LTCAR_VARIANT_BICYCLE) {
        snprintf(msg, msglen, "parameter variant = %d is invalid: 1 (LT-CAR), 2 (LT2-CAR) or 3 (bicycle)", (int)p->variant);
        return -1;
    }
    if (p->loss_form < LTCAR_LOSS_STANDARD || p->loss_form > LTCAR_LOSS_PRINTED) {
        snprintf(msg, msglen, "parameter loss_function_form = %d is invalid: 1 (standard) or 2 (printed)", (int)p->loss_form);
        return -1;
    }
    return 0;
}


/* Exact directional derivatives: scalar = (value, tangent) */
#define SCALAR ad
#define S(op) ad_##op
#define FN(name) name##_ad
#define VAL(x) ((x).v)
#define TAN(x) ((x).d)
#define EVALUATE ltcar_evaluate
#include "ltcar_model_double_parameters.h"
#define EVALUATION CarEvaluation
#include "ltcar_model_body.h"
#undef SCALAR
#undef S
#undef FN
#undef VAL
#undef TAN
#undef EVALUATE
#undef EVALUATION
#include "ltcar_model_parameters_undef.h"

/* Values only */
#define SCALAR double
#define S(op) re_##op
#define FN(name) name##_re
#define VAL(x) (x)
#define TAN(x) ((void)(x), 0.0)
#define EVALUATE ltcar_evaluate_values
#include "ltcar_model_double_parameters.h"
#define EVALUATION CarValues
#include "ltcar_model_body.h"
#undef SCALAR
#undef S
#undef FN
#undef VAL
#undef TAN
#undef EVALUATE
#undef EVALUATION
#include "ltcar_model_parameters_undef.h"

/* The tire functions alone over two-parameter second-order numbers (ad2.h, ad2t): a tire's coefficients
 * mu_x(kappa, beta), mu_y(kappa, beta) with their gradients and Hessians in its own two slips */
#define SCALAR ad2t
#define S(op) ad2t_##op
#define FN(name) name##_ad2t
#define LTCAR_TIRES_ONLY
#include "ltcar_model_double_parameters.h"
#include "ltcar_model_body.h"
#undef LTCAR_TIRES_ONLY
#undef SCALAR
#undef S
#undef FN
#include "ltcar_model_parameters_undef.h"

/* A tire's coefficients over a second-order kind K (ad2 or ad2w): evaluated in the tire's own slips (ad2t),
 * then lifted to the model's parameters by the chain rule for a function of two numbers (K_binary_to):
 *     mu'' = mu_k kappa'' + mu_b beta'' + mu_kk kappa' kappa'^T + mu_kb (kappa' beta'^T + beta' kappa'^T)
 *            + mu_bb beta' beta'^T
 * The same values and, to round-off, the same derivatives as the generic copy; far fewer operations on
 * wide numbers. */
#define LTCAR_LIFTED_TIRE_COEFFICIENTS(K)                                                                       \
    static void tire_force_coefficients_lifted_##K(const TireCoefficients *t, LtcarVariant variant,          \
                                                   LtcarLossForm form, K kappa, K beta, K *mu_x, K *mu_y)     \
    {                                                                                                          \
        ad2t mx, my;                                                                                           \
        tire_force_coefficients_ad2t(t, variant, form, ad2t_parameter(kappa.s[AD2_V], 0),                      \
                                     ad2t_parameter(beta.s[AD2_V], 1), &mx, &my);                              \
        K##_binary_to(mu_x, kappa.s, beta.s, mx.v, mx.g[0], mx.g[1], mx.h[0], mx.h[1], mx.h[2]);               \
        K##_binary_to(mu_y, kappa.s, beta.s, my.v, my.g[0], my.g[1], my.h[0], my.h[1], my.h[2]);               \
    }
LTCAR_LIFTED_TIRE_COEFFICIENTS(ad2)
LTCAR_LIFTED_TIRE_COEFFICIENTS(ad2w)
#undef LTCAR_LIFTED_TIRE_COEFFICIENTS

/* Exact second derivatives: scalar = (value, gradient, Hessian) in up to AD2_N parameters */
#define AD2_KIND ad2
#define EVALUATE ltcar_evaluate_second_order
#define EVALUATION CarEvaluation2
#include "ltcar_model_second_order.h"
#undef AD2_KIND
#undef EVALUATE
#undef EVALUATION

/* The same over windowed second-order numbers (smaller, faster; results marked where they do not fit) */
#define AD2_KIND ad2w
#define EVALUATE ltcar_evaluate_second_order_windowed
#define EVALUATION CarEvaluation2w
#include "ltcar_model_second_order.h"
#undef AD2_KIND
#undef EVALUATE
#undef EVALUATION

/* Vector forward mode (adv.h): ADV_N directions at once, the parameters differentiable too */
#define SCALAR adv
#define S(op) adv_##op
#define FN(name) name##_adv
#define VAL(x) ((x).v)
#define TAN(x) adv_bad_tangent(x)
#define EVALUATE ltcar_evaluate_vector
#define EVALUATION CarEvaluationV
#define PSCALAR adv
#define PARAMS CarParametersV
#define TIRES TireCoefficientsV
#define P(op) adv_##op
#define PS(q, x) adv_mul((q), (x))
#define PC(q) (q)
#define PADDC(x, q) adv_add((x), (q))
#define PVAL(q) ((q).v)
/* the state derivatives alone when asked (p->derivatives_only): no outputs, no tangent of the determinant */
#define DERIVATIVES_ONLY (p->derivatives_only)
/* values as the generic solve, tangents by A dz = drhs - dA z */
#define LINEAR_SOLVE(n, A, rhs, z) adv_solve_linear_system((n), (A), (rhs), (z), !DERIVATIVES_ONLY)
#include "ltcar_model_body.h"
#undef LINEAR_SOLVE
#undef DERIVATIVES_ONLY

void ltcar_parameters_vector(const CarParameters *p, CarParametersV *pv)
{
    pv->m = adv_const(p->m); pv->a = adv_const(p->a); pv->b = adv_const(p->b); pv->h = adv_const(p->h);
    pv->I_zz = adv_const(p->I_zz); pv->I_xz = adv_const(p->I_xz); pv->g = adv_const(p->g);
    const double *t[2] = {&p->front.d_x, &p->rear.d_x};
    adv *tv[2] = {&pv->front.d_x, &pv->rear.d_x};
    for (int k = 0; k < 2; k++)
        for (int i = 0; i < LTCAR_TIRE_COEFFICIENTS; i++) tv[k][i] = adv_const(t[k][i]);
    pv->v_min = p->v_min;
    pv->det_tolerance = p->det_tolerance;
    pv->variant = p->variant;
    pv->loss_form = p->loss_form;
    pv->derivatives_only = p->derivatives_only;
}

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif
