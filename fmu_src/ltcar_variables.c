/* The LT-CAR variables of modelDescription.xml (see ltcar_variables.h). */
#include <stdio.h>

#include "ltcar_variables.h"

/* Everything defined from here on is internal to the FMU binary (hidden), whatever flags an importer rebuilds
   the sources with; only the functions declared with FMI2_Export / FMI3_Export (default visibility) are
   exported. The system headers stay above this line. */
#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif

const ValueReference LTCAR_INPUT_VRS[LTCAR_NU] = {VR_delta, VR_kappa_front, VR_kappa_rear};

void ltcar_parameters(const double real[N_REAL_VARIABLES], const int integer[N_INTEGER_VARIABLES],
                      CarParameters *p)
{
    const double *r = real;
    p->m = r[VR_m]; p->a = r[VR_a]; p->b = r[VR_b]; p->h = r[VR_h];
    p->I_zz = r[VR_I_zz]; p->I_xz = r[VR_I_xz]; p->g = r[VR_g];
#define TIRE(dst, axle) \
    dst.d_x = r[VR_d_x_##axle]; dst.c_x = r[VR_c_x_##axle]; dst.b_x = r[VR_b_x_##axle]; dst.e_x = r[VR_e_x_##axle]; \
    dst.c_xbeta = r[VR_c_xbeta_##axle]; dst.r_bx1 = r[VR_r_bx1_##axle]; dst.r_bx2 = r[VR_r_bx2_##axle]; \
    dst.d_y = r[VR_d_y_##axle]; dst.c_y = r[VR_c_y_##axle]; dst.b_y = r[VR_b_y_##axle]; dst.e_y = r[VR_e_y_##axle]; \
    dst.c_ykappa = r[VR_c_ykappa_##axle]; dst.r_by1 = r[VR_r_by1_##axle]; dst.r_by2 = r[VR_r_by2_##axle];
    TIRE(p->front, front)
    TIRE(p->rear, rear)
#undef TIRE
    p->v_min = r[VR_v_min];
    p->det_tolerance = r[VR_det_tolerance];
    p->variant = (LtcarVariant)integer[VR_variant - FIRST_INTEGER_VR];
    p->loss_form = (LtcarLossForm)integer[VR_loss_function_form - FIRST_INTEGER_VR];
    p->derivatives_only = 0;
}

/* Which field of an evaluation holds each computed variable */
#define COMPUTED_VARIABLES(X)                                                              \
    X(VR_der_x, der[0]) X(VR_der_y, der[1]) X(VR_der_psi, der[2]) X(VR_der_v_x, der[3])     \
    X(VR_der_v_y, der[4]) X(VR_der_psi_dot, der[5]) X(VR_v, v) X(VR_beta, beta)             \
    X(VR_a_x, a_x) X(VR_a_y, a_y) X(VR_load_front, load_front) X(VR_load_rear, load_rear)   \
    X(VR_tire_force_front_x, tire_force_front_x) X(VR_tire_force_front_y, tire_force_front_y) \
    X(VR_tire_force_rear_x, tire_force_rear_x) X(VR_tire_force_rear_y, tire_force_rear_y)   \
    X(VR_beta_front, beta_front) X(VR_beta_rear, beta_rear) X(VR_mu_front_x, mu_front_x)    \
    X(VR_mu_front_y, mu_front_y) X(VR_mu_rear_x, mu_rear_x) X(VR_mu_rear_y, mu_rear_y)      \
    X(VR_mu_front_x_body, mu_front_x_body) X(VR_mu_front_y_body, mu_front_y_body)           \
    X(VR_det_extended_mass_matrix, det_extended_mass_matrix)

void ltcar_store_values(double real[N_REAL_VARIABLES], const CarValues *e)
{
#define X(ref, field) real[ref] = e->field;
    COMPUTED_VARIABLES(X)
#undef X
}

int ltcar_tangent(const CarEvaluation *e, unsigned vr, double *tangent)
{
    switch (vr) {
#define X(ref, field) case ref: *tangent = e->field.d; return 1;
    COMPUTED_VARIABLES(X)
#undef X
    default: return 0;
    }
}

int ltcar_is_computed(unsigned vr)
{
    switch (vr) {
#define X(ref, field) case ref: return 1;
    COMPUTED_VARIABLES(X)
#undef X
    default: return 0;
    }
}

const ad2 *ltcar_field2(const CarEvaluation2 *e, unsigned vr)
{
    switch (vr) {
#define X(ref, field) case ref: return &e->field;
    COMPUTED_VARIABLES(X)
#undef X
    default: return NULL;
    }
}

const ad2w *ltcar_field2w(const CarEvaluation2w *e, unsigned vr)
{
    switch (vr) {
#define X(ref, field) case ref: return &e->field;
    COMPUTED_VARIABLES(X)
#undef X
    default: return NULL;
    }
}

const adv *ltcar_field_v(const CarEvaluationV *e, unsigned vr)
{
    switch (vr) {
#define X(ref, field) case ref: return &e->field;
    COMPUTED_VARIABLES(X)
#undef X
    default: return NULL;
    }
}

adv *ltcar_parameter_field_v(CarParametersV *p, unsigned vr)
{
    switch (vr) {
    case VR_m: return &p->m;
    case VR_a: return &p->a;
    case VR_b: return &p->b;
    case VR_h: return &p->h;
    case VR_I_zz: return &p->I_zz;
    case VR_I_xz: return &p->I_xz;
    case VR_g: return &p->g;
#define TIRE(axle)                                                                                          \
    case VR_d_x_##axle: return &p->axle.d_x; case VR_c_x_##axle: return &p->axle.c_x;                      \
    case VR_b_x_##axle: return &p->axle.b_x; case VR_e_x_##axle: return &p->axle.e_x;                      \
    case VR_c_xbeta_##axle: return &p->axle.c_xbeta; case VR_r_bx1_##axle: return &p->axle.r_bx1;          \
    case VR_r_bx2_##axle: return &p->axle.r_bx2; case VR_d_y_##axle: return &p->axle.d_y;                  \
    case VR_c_y_##axle: return &p->axle.c_y; case VR_b_y_##axle: return &p->axle.b_y;                      \
    case VR_e_y_##axle: return &p->axle.e_y; case VR_c_ykappa_##axle: return &p->axle.c_ykappa;            \
    case VR_r_by1_##axle: return &p->axle.r_by1; case VR_r_by2_##axle: return &p->axle.r_by2;
    TIRE(front)
    TIRE(rear)
#undef TIRE
    default: return NULL;
    }
}

void ltcar_step_settings(const double real[N_REAL_VARIABLES], double *rel_tol, double *max_step)
{
    *rel_tol = real[VR_cs_rel_tol];
    *max_step = real[VR_cs_max_step];
}

void ltcar_describe_start(const double real[N_REAL_VARIABLES], char *buf, size_t n)
{
    snprintf(buf, n, "v_x = %g m/s, loads %g N front, %g N rear", real[VR_v_x], real[VR_load_front],
             real[VR_load_rear]);
}

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif
