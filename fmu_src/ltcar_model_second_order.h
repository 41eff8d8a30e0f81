/* One second-order copy of ltcar_model_body.h, included by ltcar_model.c once per kind of second-order
 * numbers (ad2.h):
 *   AD2_KIND    ad2 or ad2w
 *   EVALUATE    the copy's function, EVALUATION its result structure
 * When only state derivatives are asked (p->derivatives_only) the copy skips the outputs and solves the
 * extended mass matrix's system on the values, its derivatives from the same factors (KIND_solve_linear_system);
 * the tires' coefficients come from their own two slips, lifted by the chain rule (tire_force_coefficients_lifted_KIND). */
#define LTCAR_CAT_(a, b) a##b
#define LTCAR_CAT(a, b) LTCAR_CAT_(a, b)
#define SCALAR AD2_KIND
#define S(op) LTCAR_CAT(AD2_KIND, _##op)
#define FN(name) LTCAR_CAT(name##_, AD2_KIND)
#define VAL(x) ((x).s[AD2_V])
#define TAN(x) LTCAR_CAT(AD2_KIND, _largest_derivative)(&(x)) /* in messages: the derivative that is not finite */
#include "ltcar_model_double_parameters.h"
#define DERIVATIVES_ONLY (p->derivatives_only)
#define LINEAR_SOLVE(n, A, rhs, z)                                                            \
    (DERIVATIVES_ONLY ? LTCAR_CAT(AD2_KIND, _solve_linear_system)((n), (A), (rhs), (z))      \
                      : FN(solve_linear_system)((n), (A), (rhs), (z)))
#define TIRE_COEFFICIENTS LTCAR_CAT(tire_force_coefficients_lifted_, AD2_KIND)
#include "ltcar_model_body.h"
#undef TIRE_COEFFICIENTS
#undef LINEAR_SOLVE
#undef DERIVATIVES_ONLY
#include "ltcar_model_parameters_undef.h"
#undef SCALAR
#undef S
#undef FN
#undef VAL
#undef TAN
#undef LTCAR_CAT
#undef LTCAR_CAT_
