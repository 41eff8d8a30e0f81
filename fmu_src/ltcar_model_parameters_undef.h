/* Undoes the parameter macros of one copy of ltcar_model_body.h (ltcar_model_double_parameters.h, or the
 * vector copy's in ltcar_model.c). */
#undef PSCALAR
#undef PARAMS
#undef TIRES
#undef P
#undef PS
#undef PC
#undef PADDC
#undef PVAL
