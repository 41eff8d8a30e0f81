/* The LT-CAR model equations, written once for a generic scalar type.
 *
 * ltcar_model.c includes this file once per scalar type: SCALAR = ad (value and
 * tangent, for exact directional derivatives), double (values only, the fast
 * path of Co-Simulation and Model Exchange derivatives), the second-order kinds
 * ad2 and ad2w (ltcar_model_second_order.h), adv (several tangents, parameters
 * differentiable), and ad2t for the tire functions alone (LTCAR_TIRES_ONLY).
 * S(op) names the scalar operation (ad_op, re_op, ...), FN(name) gives each copy
 * of a function its own name, VAL(x) is the value of x, TAN(x) its tangent (0 in
 * the values-only copy). A copy may replace two parts: LINEAR_SOLVE (the system
 * of (12)) and TIRE_COEFFICIENTS (a tire's mu_x, mu_y).
 *
 * Frames (paper, Section II): body frame at the rear contact point, axes
 * forward-right-down; spatial frame north-east-down. Positive yaw rate,
 * steering and lateral acceleration mean a right turn. The centre of mass is
 * at body coordinates (b, 0, -h), the front contact point at (a + b, 0, 0).
 */
/* Appendix A, pure slip: d sin{c atan[B s - e (B s - atan(B s))]} */
static inline SCALAR FN(magic_formula_pure)(PSCALAR d, PSCALAR c, PSCALAR B, PSCALAR e, SCALAR s)
{
    SCALAR Bs = PS(B, s);
    SCALAR inner = S(sub)(Bs, PS(e, S(sub)(Bs, S(atan)(Bs))));
    return PS(d, S(sin)(PS(c, S(atan)(inner))));
}

/* Appendix A, combined-slip loss function: cos[c atan(s B)] with
 * B = r1 / sqrt(1 + r2^2 o^2) (standard Magic Formula, docs/paper-errata.md E10)
 * or B = r1 / (1 + r2^2 o^2) (the printed form). s is the slip of the other
 * direction, o the slip of the force's own direction. */
static inline SCALAR FN(combined_slip_loss)(PSCALAR c, PSCALAR r1, PSCALAR r2, SCALAR s, SCALAR o, LtcarLossForm form)
{
    SCALAR q = S(addc)(PS(P(mul)(r2, r2), S(sq)(o)), 1.0);
    SCALAR B = (form == LTCAR_LOSS_PRINTED) ? S(div)(PC(r1), q)
                                        : S(div)(PC(r1), S(sqrt)(q));
    return S(cos)(PS(c, S(atan)(S(mul)(s, B))));
}

/* Force coefficients mu_x, mu_y of one tire in its own frame, so that
 * f_x = -f_z mu_x, f_y = -f_z mu_y (Section II-A). The lateral force opposes
 * the lateral slip (docs/paper-errata.md E9): mu_y = -f_y0(beta) g_y(kappa, beta). */
static inline void FN(tire_force_coefficients)(const TIRES *t, LtcarVariant variant,
                                    LtcarLossForm form, SCALAR kappa, SCALAR beta, SCALAR *mu_x, SCALAR *mu_y)
{
    SCALAR fx0 = FN(magic_formula_pure)(t->d_x, t->c_x, t->b_x, t->e_x, kappa);
    if (variant == LTCAR_VARIANT_LT2_CAR) {
        /* LT2-CAR (Section II-A): lateral force linear in the slip angle with
         * the Magic Formula's slope at zero, longitudinal force the pure-slip
         * curve f_x0(kappa) (Fig. 2a has no linear approximation), and the two
         * decoupled (no combined-slip loss functions). */
        *mu_x = fx0;
        *mu_y = PS(P(mul)(P(mul)(P(neg)(t->d_y), t->c_y), t->b_y), beta);
        return;
    }
    SCALAR fy0 = FN(magic_formula_pure)(t->d_y, t->c_y, t->b_y, t->e_y, beta);
    SCALAR gx = FN(combined_slip_loss)(t->c_xbeta, t->r_bx1, t->r_bx2, beta, kappa, form);
    SCALAR gy = FN(combined_slip_loss)(t->c_ykappa, t->r_by1, t->r_by2, kappa, beta, form);
    *mu_x = S(mul)(fx0, gx);
    *mu_y = S(neg)(S(mul)(fy0, gy));
}

#ifndef LTCAR_TIRES_ONLY /* a copy of the tire functions alone (ltcar_model.c: preaccumulated second derivatives) */
#ifndef TIRE_COEFFICIENTS
#define TIRE_COEFFICIENTS FN(tire_force_coefficients)
#define TIRE_COEFFICIENTS_GENERIC
#endif

/* The refusal of a computed variable x that is not finite: its value, or (with tangents) its tangent. */
static LtcarResult FN(not_finite)(const char *name, SCALAR x, char *msg, size_t msglen)
{
    if (!isfinite(VAL(x)))
        snprintf(msg, msglen, "model evaluation gave a non-finite %s = %g (parameters or states outside the "
                 "model's numeric range)", name, VAL(x));
    else
        snprintf(msg, msglen, "model evaluation gave a non-finite directional derivative of %s (%g): the seed is "
                 "too large for this point", name, TAN(x));
    return LTCAR_NOT_FINITE;
}

/* Solves A z = rhs (n <= 5) by Gaussian elimination with partial pivoting
 * on the values; the tangents follow exactly. Returns the determinant. A copy
 * may define LINEAR_SOLVE to solve its own way (values the same), and call
 * this one where it must. */
static inline SCALAR FN(solve_linear_system)(int n, SCALAR A[5][5], SCALAR rhs[5], SCALAR z[5])
{
    SCALAR det = S(const)(1.0);
    for (int k = 0; k < n; k++) {
        int piv = k;
        for (int i = k + 1; i < n; i++)
            if (fabs(VAL(A[i][k])) > fabs(VAL(A[piv][k]))) piv = i;
        if (piv != k) {
            for (int j = 0; j < n; j++) { SCALAR t = A[k][j]; A[k][j] = A[piv][j]; A[piv][j] = t; }
            SCALAR t = rhs[k]; rhs[k] = rhs[piv]; rhs[piv] = t;
            det = S(neg)(det);
        }
        det = S(mul)(det, A[k][k]);
        if (VAL(A[k][k]) == 0.0) {
            for (int i = 0; i < n; i++) z[i] = S(const)(NAN);
            return S(const)(0.0);
        }
        for (int i = k + 1; i < n; i++) {
            SCALAR f = S(div)(A[i][k], A[k][k]);
            for (int j = k; j < n; j++) A[i][j] = S(sub)(A[i][j], S(mul)(f, A[k][j]));
            rhs[i] = S(sub)(rhs[i], S(mul)(f, rhs[k]));
        }
    }
    for (int i = n - 1; i >= 0; i--) {
        SCALAR s = rhs[i];
        for (int j = i + 1; j < n; j++) s = S(sub)(s, S(mul)(A[i][j], z[j]));
        z[i] = S(div)(s, A[i][i]);
    }
    return det;
}
#ifndef LINEAR_SOLVE
#define LINEAR_SOLVE FN(solve_linear_system)
#define LINEAR_SOLVE_GENERIC
#endif

LtcarResult EVALUATE(const PARAMS *p, const SCALAR state[LTCAR_NX],
                           const SCALAR input[LTCAR_NU], EVALUATION *out,
                           char *msg, size_t msglen)
{
    const PSCALAR m = p->m, a = p->a, b = p->b, h = p->h, L = P(add)(p->a, p->b);
    const SCALAR psi = state[2], v_x = state[3], v_y = state[4], yaw_rate = state[5];
    const SCALAR delta = input[0], kappa_front = input[1], kappa_rear = input[2];

    /* Slips are undefined at standstill: refuse below v_min */
    if (!(VAL(v_x) >= p->v_min)) {
        snprintf(msg, msglen, "below minimum speed: rear contact-point longitudinal speed v_x = %g m/s < v_min = %g m/s "
                 "(tire slips undefined)", VAL(v_x), p->v_min);
        return LTCAR_BELOW_MINIMUM_SPEED;
    }
    /* Front contact-point velocity: body frame (v_x, v_y + L psi_dot), then in the steered wheel frame */
    const SCALAR c_d = S(cos)(delta), s_d = S(sin)(delta);
    const SCALAR v_fy_body = S(add)(v_y, PS(L, yaw_rate));
    const SCALAR v_fx_wheel = S(add)(S(mul)(c_d, v_x), S(mul)(s_d, v_fy_body));
    const SCALAR v_fy_wheel = S(sub)(S(mul)(c_d, v_fy_body), S(mul)(s_d, v_x));
    if (!(VAL(v_fx_wheel) >= p->v_min)) {
        snprintf(msg, msglen, "below minimum speed: front contact-point speed along the steered wheel = %g m/s < v_min = %g m/s "
                 "(tire slips undefined)", VAL(v_fx_wheel), p->v_min);
        return LTCAR_BELOW_MINIMUM_SPEED;
    }
    const SCALAR beta_rear = S(atan_ratio)(v_y, v_x);            /* tan beta = v_cy / v_cx */
    const SCALAR beta_front = S(atan_ratio)(v_fy_wheel, v_fx_wheel);

    SCALAR mu_fx, mu_fy, mu_rx, mu_ry;
    TIRE_COEFFICIENTS(&p->front, p->variant, p->loss_form, kappa_front, beta_front, &mu_fx, &mu_fy);
    TIRE_COEFFICIENTS(&p->rear, p->variant, p->loss_form, kappa_rear, beta_rear, &mu_rx, &mu_ry);
    /* front coefficients rotated into the body frame by delta (the paper's tilde mu) */
    const SCALAR mu_fx_b = S(sub)(S(mul)(mu_fx, c_d), S(mul)(mu_fy, s_d));
    const SCALAR mu_fy_b = S(add)(S(mul)(mu_fx, s_d), S(mul)(mu_fy, c_d));

    /* Equation (12): extended mass matrix times (v_x', v_y', psi'', f_fz, f_rz)
     * plus Coriolis plus gravity equals zero. Rows: longitudinal and lateral
     * force balance, yaw and pitch moments about the rear contact point, and
     * vertical force balance (the holonomic contact constraints). */
    const SCALAR yaw_rate_sq = S(sq)(yaw_rate);
    SCALAR A[5][5], rhs[5], z[5];
    A[0][0] = PC(m); A[0][1] = S(const)(0); A[0][2] = S(const)(0); A[0][3] = mu_fx_b; A[0][4] = mu_rx;
    A[1][0] = S(const)(0); A[1][1] = PC(m); A[1][2] = PC(P(mul)(m, b)); A[1][3] = mu_fy_b; A[1][4] = mu_ry;
    A[2][0] = S(const)(0); A[2][1] = PC(P(mul)(m, b)); A[2][2] = PC(P(add)(p->I_zz, P(mul)(P(mul)(m, b), b)));
    A[2][3] = PS(L, mu_fy_b); A[2][4] = S(const)(0);
    rhs[0] = S(add)(PS(P(mul)(m, b), yaw_rate_sq), PS(m, S(mul)(v_y, yaw_rate))); /* -(-m b psi'^2 - m v_y psi') */
    rhs[1] = PS(P(neg)(m), S(mul)(v_x, yaw_rate));                                    /* -(m v_x psi') */
    rhs[2] = PS(P(mul)(P(neg)(m), b), S(mul)(v_x, yaw_rate));                                /* -(m b v_x psi') */
    if (p->variant == LTCAR_VARIANT_BICYCLE) {
        /* Appendix B: first three rows of (12) with the static normal loads */
        for (int j = 0; j < 5; j++) { A[3][j] = S(const)(j == 3); A[4][j] = S(const)(j == 4); }
        rhs[3] = PC(P(div)(P(mul)(P(mul)(P(neg)(m), p->g), b), L));
        rhs[4] = PC(P(div)(P(mul)(P(mul)(P(neg)(m), p->g), a), L));
    } else {
        A[3][0] = S(const)(0); A[3][1] = S(const)(0); A[3][2] = S(const)(0); A[3][3] = S(const)(-1); A[3][4] = S(const)(-1);
        A[4][0] = PC(P(mul)(P(neg)(m), h)); A[4][1] = S(const)(0); A[4][2] = S(const)(0); A[4][3] = PC(L); A[4][4] = S(const)(0);
        rhs[3] = PC(P(mul)(m, p->g));                                        /* -(-m g) */
        /* -((I_xz + m h b) psi'^2 + m h v_y psi' + m g b) */
        rhs[4] = S(neg)(PADDC(S(add)(PS(P(add)(p->I_xz, P(mul)(P(mul)(m, h), b)), yaw_rate_sq),
                                     PS(P(mul)(m, h), S(mul)(v_y, yaw_rate))), P(mul)(P(mul)(m, p->g), b)));
    }
    const SCALAR det = LINEAR_SOLVE(5, A, rhs, z);

    /* Theorem 2.5: det = m^2 I_zz (a + b + h (mu_fx - mu_rx)); refuse near zero */
    if (p->variant != LTCAR_VARIANT_BICYCLE) {
        const double det_relative = VAL(det) / (PVAL(m) * PVAL(m) * PVAL(p->I_zz) * PVAL(L));
        if (!(det_relative >= p->det_tolerance) || !isfinite(VAL(det))) {
            snprintf(msg, msglen, "singular extended mass matrix (Theorem 2.5): (a+b+h(mu_fx-mu_rx))/(a+b) = %g "
                     "is below det_tolerance = %g (mu_fx = %g, mu_rx = %g, body frame)",
                     det_relative, p->det_tolerance, VAL(mu_fx_b), VAL(mu_rx));
            return LTCAR_SINGULAR_EXTENDED_MASS_MATRIX;
        }
    }

    const SCALAR c_psi = S(cos)(psi), s_psi = S(sin)(psi);
    out->der[0] = S(sub)(S(mul)(c_psi, v_x), S(mul)(s_psi, v_y)); /* x' = R_z(psi) (v_x, v_y) */
    out->der[1] = S(add)(S(mul)(s_psi, v_x), S(mul)(c_psi, v_y));
    out->der[2] = yaw_rate;
    out->der[3] = z[0];
    out->der[4] = z[1];
    out->der[5] = z[2];
#ifdef DERIVATIVES_ONLY
    /* a copy that can be asked for the state derivatives alone (the vector copy for sensitivities, the
     * second-order copies for PRONTO): the outputs are neither computed nor checked (their fields are left
     * unset) */
    if (DERIVATIVES_ONLY) {
        static const char *const der_names[LTCAR_NX] = {"der(x)", "der(y)", "der(psi)", "der(v_x)", "der(v_y)",
                                                        "der(psi_dot)"};
        for (int i = 0; i < LTCAR_NX; i++)
            if (!S(is_finite)(out->der[i])) return FN(not_finite)(der_names[i], out->der[i], msg, msglen);
        return LTCAR_OK;
    }
#endif
    out->v = S(hypot)(v_x, v_y);
    out->beta = beta_rear;
    out->a_x = S(sub)(z[0], S(mul)(v_y, yaw_rate)); /* a_x = v_x' - v_y psi' */
    out->a_y = S(add)(z[1], S(mul)(v_x, yaw_rate)); /* a_y = v_y' + v_x psi' */
    out->load_front = S(neg)(z[3]);
    out->load_rear = S(neg)(z[4]);
    out->tire_force_front_x = S(mul)(out->load_front, mu_fx); /* f_x = -f_z mu_x */
    out->tire_force_front_y = S(mul)(out->load_front, mu_fy);
    out->tire_force_rear_x = S(mul)(out->load_rear, mu_rx);
    out->tire_force_rear_y = S(mul)(out->load_rear, mu_ry);
    out->beta_front = beta_front;
    out->beta_rear = beta_rear;
    out->mu_front_x = mu_fx;
    out->mu_front_y = mu_fy;
    out->mu_rear_x = mu_rx;
    out->mu_rear_y = mu_ry;
    out->mu_front_x_body = mu_fx_b;
    out->mu_front_y_body = mu_fy_b;
    out->det_extended_mass_matrix = det;
    out->axle_lifted = (VAL(out->load_front) < 0.0) || (VAL(out->load_rear) < 0.0);

    /* Every computed variable (and, with tangents, its directional derivative) must be a finite number:
     * parameters or states far outside the model's range overflow. Names as in modelDescription.xml. */
#define REQUIRE_FINITE(x, name) if (!S(is_finite)(x)) return FN(not_finite)(name, x, msg, msglen)
    static const char *const derivative_names[LTCAR_NX] = {"der(x)", "der(y)", "der(psi)", "der(v_x)", "der(v_y)",
                                                           "der(psi_dot)"};
    for (int i = 0; i < LTCAR_NX; i++) REQUIRE_FINITE(out->der[i], derivative_names[i]);
    REQUIRE_FINITE(out->v, "v");
    REQUIRE_FINITE(out->beta, "beta");
    REQUIRE_FINITE(out->a_x, "a_x");
    REQUIRE_FINITE(out->a_y, "a_y");
    REQUIRE_FINITE(out->load_front, "load_front");
    REQUIRE_FINITE(out->load_rear, "load_rear");
    REQUIRE_FINITE(out->tire_force_front_x, "tire_force_front_x");
    REQUIRE_FINITE(out->tire_force_front_y, "tire_force_front_y");
    REQUIRE_FINITE(out->tire_force_rear_x, "tire_force_rear_x");
    REQUIRE_FINITE(out->tire_force_rear_y, "tire_force_rear_y");
    REQUIRE_FINITE(out->beta_front, "beta_front");
    REQUIRE_FINITE(out->beta_rear, "beta_rear");
    REQUIRE_FINITE(out->mu_front_x, "mu_front_x");
    REQUIRE_FINITE(out->mu_front_y, "mu_front_y");
    REQUIRE_FINITE(out->mu_rear_x, "mu_rear_x");
    REQUIRE_FINITE(out->mu_rear_y, "mu_rear_y");
    REQUIRE_FINITE(out->mu_front_x_body, "mu_front_x_body");
    REQUIRE_FINITE(out->mu_front_y_body, "mu_front_y_body");
    REQUIRE_FINITE(out->det_extended_mass_matrix, "det_extended_mass_matrix");
#undef REQUIRE_FINITE
    return LTCAR_OK;
}
#ifdef LINEAR_SOLVE_GENERIC
#undef LINEAR_SOLVE
#undef LINEAR_SOLVE_GENERIC
#endif
#ifdef TIRE_COEFFICIENTS_GENERIC
#undef TIRE_COEFFICIENTS
#undef TIRE_COEFFICIENTS_GENERIC
#endif
#endif /* LTCAR_TIRES_ONLY */
