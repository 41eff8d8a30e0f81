/* Parameters as plain doubles, for the copies of ltcar_model_body.h whose parameters are constants (the
 * values-only, one-tangent and second-order copies): every parameter operation is the double operation
 * the body was written with, so these copies compile to the same code as before parameters could carry
 * tangents. Included by ltcar_model.c before the body; ltcar_model_parameters_undef.h undoes it.
 *   PSCALAR  the parameters' type         PARAMS, TIRES  their structures
 *   P(op)    an operation of parameters   PS(q, x)  parameter q times model quantity x
 *   PC(q)    parameter q as a quantity    PADDC(x, q)  x + q   PVAL(q)  its value */
#define PSCALAR double
#define PARAMS CarParameters
#define TIRES TireCoefficients
#define P(op) re_##op
#define PS(q, x) S(scale)((q), (x))
#define PC(q) S(const)(q)
#define PADDC(x, q) S(addc)((x), (q))
#define PVAL(q) (q)
