/* LT-CAR model: parameter checks, and the two compiled copies of the
 * equations in ltcar_model_body.h (see docs/model.md).
 */
#include <math.h>
#include <stdio.h>
#include "ltcar_model.h"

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
#define EVALUATION CarEvaluation
#include "ltcar_model_body.h"
#undef SCALAR
#undef S
#undef FN
#undef VAL
#undef TAN
#undef EVALUATE
#undef EVALUATION

/* Values only */
#define SCALAR double
#define S(op) re_##op
#define FN(name) name##_re
#define VAL(x) (x)
#define TAN(x) ((void)(x), 0.0)
#define EVALUATE ltcar_evaluate_values
#define EVALUATION CarValues
#include "ltcar_model_body.h"
