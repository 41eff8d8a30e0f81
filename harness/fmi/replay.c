/* Open-loop replay of an input table through an FMI 2.0 Co-Simulation FMU,
 * the whole time grid in one call (harness/fmi_replay_kernel.py loads it).
 *
 * The caller (harness/cosim.py CoSimulator.open_loop) has instantiated and
 * initialized the FMU; this loop makes exactly the calls of the Python loop
 * there, with the same arguments, so the outputs are bitwise the same:
 *
 *   getReal(outputs)                                     -> row 0 (when sample_first)
 *   for k = 0 .. n-2, h = t[k+1] - t[k]:
 *       setRealInputDerivatives(order 1, (u[k+1] - u[k]) / h)   (when interpolate)
 *       doStep(t[k], h, noSetFMUStatePriorToCurrentPoint = fmi2True)
 *       setReal(inputs, u[k+1])
 *       getReal(outputs)                                 -> row k+1
 *
 * A status above fmi2Warning stops the loop: the return value is the index
 * of the last row sampled (n - 1 when the whole grid ran) and *failed names
 * the refused call (FR_OK when none). The FMU logged the reason through the
 * caller's logger callback. The rows after the returned index are untouched
 * except the one being read when fmi2GetReal refused.
 *
 * No allocation, no global state. Plain C11.
 */
#include <stddef.h>

typedef void *fr_component;
typedef int (*fr_set_real_fn)(fr_component, const unsigned int *, size_t, const double *);
typedef int (*fr_get_real_fn)(fr_component, const unsigned int *, size_t, double *);
typedef int (*fr_do_step_fn)(fr_component, double, double, int);
typedef int (*fr_set_der_fn)(fr_component, const unsigned int *, size_t, const int *, const double *);

#define FR_N_INPUTS 3
#define FR_WARNING 1 /* fmi2Warning: the highest status that lets the run go on */

/* what refused (the codes fmi_replay_kernel.py maps to the FMI function names) */
enum {
    FR_OK = 0,
    FR_SET_REAL_INPUT_DERIVATIVES = 1,
    FR_DO_STEP = 2,
    FR_SET_REAL = 3,
    FR_GET_REAL = 4,
    FR_BAD_ARGUMENT = 5
};

typedef struct {
    fr_component component;
    fr_set_real_fn set_real;
    fr_get_real_fn get_real;
    fr_do_step_fn do_step;
    fr_set_der_fn set_real_input_derivatives; /* may be NULL when interpolate == 0 */
    const unsigned int *vr_inputs;            /* FR_N_INPUTS: delta, kappa_front, kappa_rear */
    const unsigned int *vr_outputs;           /* n_outputs */
    long n_outputs;
} fr_fmu;

__attribute__((visibility("default")))
long fr_replay(const fr_fmu *f, long n, const double *time, const double *inputs, int interpolate,
               int sample_first, double *out, int *failed)
{
    static const int order[FR_N_INPUTS] = {1, 1, 1};
    const size_t n_out = (size_t)f->n_outputs;
    double slope[FR_N_INPUTS];

    *failed = FR_OK;
    if (n < 1 || f->n_outputs < 1 || (interpolate && f->set_real_input_derivatives == NULL)) {
        *failed = FR_BAD_ARGUMENT;
        return 0;
    }
    if (sample_first && f->get_real(f->component, f->vr_outputs, n_out, out) > FR_WARNING) {
        *failed = FR_GET_REAL;
        return 0;
    }
    for (long k = 0; k + 1 < n; k++) {
        const double h = time[k + 1] - time[k];
        const double *u0 = inputs + FR_N_INPUTS * k;
        const double *u1 = u0 + FR_N_INPUTS;
        if (interpolate) {
            for (int i = 0; i < FR_N_INPUTS; i++) slope[i] = (u1[i] - u0[i]) / h;
            if (f->set_real_input_derivatives(f->component, f->vr_inputs, FR_N_INPUTS, order, slope) > FR_WARNING) {
                *failed = FR_SET_REAL_INPUT_DERIVATIVES;
                return k;
            }
        }
        if (f->do_step(f->component, time[k], h, 1) > FR_WARNING) {
            *failed = FR_DO_STEP;
            return k;
        }
        if (f->set_real(f->component, f->vr_inputs, FR_N_INPUTS, u1) > FR_WARNING) {
            *failed = FR_SET_REAL;
            return k;
        }
        if (f->get_real(f->component, f->vr_outputs, n_out, out + n_out * (size_t)(k + 1)) > FR_WARNING) {
            *failed = FR_GET_REAL;
            return k;
        }
    }
    return n - 1;
}
