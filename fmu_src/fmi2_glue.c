/* FMI 2.0 Model Exchange and Co-Simulation interface of the LT-CAR model.
 *
 * The model equations live in ltcar_model.c; this file only maps FMI calls
 * onto them: it keeps every variable in one array indexed by value
 * reference (the enum generated from modelDescription.xml), checks each
 * call against the FMI 2.0 state machine, validates every value it is
 * given, and reports every refusal through the logger with the offending
 * variable's name. No global mutable state: each instance owns its data.
 *
 * Co-Simulation inputs between communication points: held constant at the
 * value set before fmi2DoStep, or extrapolated linearly over that one step
 * when fmi2SetRealInputDerivatives (order 1) was called before it. The
 * derivatives apply to the next fmi2DoStep only.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "config.h"
#include "fmi2Functions.h"
#include "ltcar_integrator.h"
#include "ltcar_model.h"

typedef enum {
    MODE_INSTANTIATED = 1u << 0,
    MODE_INITIALIZATION = 1u << 1,
    MODE_EVENT = 1u << 2,
    MODE_CONTINUOUS_TIME = 1u << 3,
    MODE_STEP_COMPLETE = 1u << 4,
    MODE_STEP_FAILED = 1u << 5,
    MODE_TERMINATED = 1u << 6,
    MODE_ERROR = 1u << 7,
    MODE_FATAL = 1u << 8
} Mode;

#define ANY_LIVE_MODE (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | \
                       MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED | MODE_ERROR)
#define INITIALIZED_MODES (MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP_COMPLETE | MODE_STEP_FAILED)
#define READABLE_MODES (MODE_INITIALIZATION | INITIALIZED_MODES | MODE_TERMINATED | MODE_ERROR)

/* Everything that determines the continuation of a run (fmi2GetFMUstate). */
typedef struct {
    Mode mode;
    double time;
    double real[N_REAL_VARIABLES];
    fmi2Integer integer[N_INTEGER_VARIABLES];
    double input_derivative[LTCAR_NU];
    IntegratorMemory integrator;
    int lifted_warned;
} Snapshot;

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    fmi2Type type;
    fmi2Boolean logging_on;
    fmi2Boolean category_on[N_LOG_CATEGORIES];
    Snapshot s;
    int values_valid;     /* outputs and derivatives in s.real match the states and inputs */
    double stop_time;
    int stop_time_defined;
    char message[MESSAGE_BUFFER_SIZE];
} Instance;

static const ValueReference INPUT_VRS[LTCAR_NU] = {VR_delta, VR_kappa_front, VR_kappa_rear};

_Static_assert(N_STATES == LTCAR_NX, "modelDescription.xml must declare the six states of LT-CAR");

/* ------------------------------------------------------------------ logging */

static void log_message(Instance *c, fmi2Status status, LogCategory category, const char *fmt, ...)
{
    if (!c->cb.logger) return;
    if (status < fmi2Error && !(c->logging_on && c->category_on[category])) return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(c->message, sizeof c->message, fmt, ap);
    va_end(ap);
    /* the logger may treat the message as a printf format: keep it literal */
    for (char *p = c->message; *p; p++)
        if (*p == '%') *p = '#';
    c->cb.logger(c->cb.componentEnvironment, c->name, status, LOG_CATEGORY_NAMES[category], c->message);
}

#define LOG_ERROR(c, ...) log_message((c), fmi2Error, LOG_logStatusError, __VA_ARGS__)

static fmi2Status fail(Instance *c, const char *fmt_function, const char *detail)
{
    LOG_ERROR(c, "%s: %s", fmt_function, detail);
    c->s.mode = MODE_ERROR;
    return fmi2Error;
}

static const char *mode_name(Mode m)
{
    switch (m) {
    case MODE_INSTANTIATED: return "instantiated";
    case MODE_INITIALIZATION: return "initialization mode";
    case MODE_EVENT: return "event mode";
    case MODE_CONTINUOUS_TIME: return "continuous-time mode";
    case MODE_STEP_COMPLETE: return "step complete";
    case MODE_STEP_FAILED: return "step failed";
    case MODE_TERMINATED: return "terminated";
    case MODE_ERROR: return "error (call fmi2Reset or fmi2SetFMUstate)";
    case MODE_FATAL: return "fatal";
    }
    return "unknown";
}

/* Checks that function fn may be called now; logs and enters error mode otherwise. */
static int allowed(Instance *c, const char *fn, unsigned mask, int for_type)
{
    if (c->logging_on && c->category_on[LOG_logCalls])
        log_message(c, fmi2OK, LOG_logCalls, "%s (in %s, t = %.17g)", fn, mode_name(c->s.mode), c->s.time);
    if (for_type >= 0 && (fmi2Type)for_type != c->type) {
        LOG_ERROR(c, "%s is a %s function, but this instance was instantiated for %s", fn,
                  for_type == fmi2ModelExchange ? "Model Exchange" : "Co-Simulation",
                  c->type == fmi2ModelExchange ? "Model Exchange" : "Co-Simulation");
        c->s.mode = MODE_ERROR;
        return 0;
    }
    if (c->s.mode & mask) return 1;
    LOG_ERROR(c, "%s must not be called when the instance is in %s", fn, mode_name(c->s.mode));
    if (c->s.mode != MODE_FATAL) c->s.mode = MODE_ERROR;
    return 0;
}

#define CHECK(c, fn, mask, type) \
    do { if (!(c)) return fmi2Error; if (!allowed((c), (fn), (mask), (type))) return fmi2Error; } while (0)
#define CHECK_NOT_NULL(c, fn, p) \
    do { if (!(p)) return fail((c), (fn), "argument " #p " must not be NULL"); } while (0)

/* ------------------------------------------------------------- model glue */

static void car_parameters(const Instance *c, CarParameters *p)
{
    const double *r = c->s.real;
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
    p->variant = (LtcarVariant)c->s.integer[VR_variant - FIRST_INTEGER_VR];
    p->loss_form = (LtcarLossForm)c->s.integer[VR_loss_function_form - FIRST_INTEGER_VR];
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

/* The tangent of variable vr in an evaluation; 0 if vr is not computed there. */
static int evaluation_tangent(const CarEvaluation *e, fmi2ValueReference vr, double *tangent)
{
    switch (vr) {
#define X(ref, field) case ref: *tangent = e->field.d; return 1;
    COMPUTED_VARIABLES(X)
#undef X
    default: return 0;
    }
}

/* Copies every computed variable of a values-only evaluation into the variable array. */
static void store_values(double *real, const CarValues *e)
{
#define X(ref, field) real[ref] = e->field;
    COMPUTED_VARIABLES(X)
#undef X
}

/* The name of the first computed variable that is not finite (its value in *value), or NULL. */
static const char *first_non_finite_value(const CarValues *e, double *value)
{
#define X(ref, field) if (!isfinite(e->field)) { *value = e->field; return VARIABLE_INFO[ref].name; }
    COMPUTED_VARIABLES(X)
#undef X
    return NULL;
}

static int state_index(fmi2ValueReference vr)
{
    for (int i = 0; i < N_STATES; i++) if (STATE_VRS[i] == vr) return i;
    return -1;
}

static int input_index(fmi2ValueReference vr)
{
    for (int i = 0; i < LTCAR_NU; i++) if (INPUT_VRS[i] == vr) return i;
    return -1;
}

/* Evaluates the model at (y, u) with tangents (dy, du); dy/du may be NULL. */
static LtcarResult evaluate_at(Instance *c, const double y[LTCAR_NX], const double u[LTCAR_NU],
                               const double *dy, const double *du, CarEvaluation *e)
{
    CarParameters p;
    ad state[LTCAR_NX], input[LTCAR_NU];
    car_parameters(c, &p);
    for (int i = 0; i < LTCAR_NX; i++) state[i] = ad_var(y[i], dy ? dy[i] : 0.0);
    for (int i = 0; i < LTCAR_NU; i++) input[i] = ad_var(u[i], du ? du[i] : 0.0);
    return ltcar_evaluate(&p, state, input, e, c->message, sizeof c->message);
}

static void current_state_and_input(const Instance *c, double y[LTCAR_NX], double u[LTCAR_NU])
{
    for (int i = 0; i < LTCAR_NX; i++) y[i] = c->s.real[STATE_VRS[i]];
    for (int i = 0; i < LTCAR_NU; i++) u[i] = c->s.real[INPUT_VRS[i]];
}

static fmi2Status report_model_failure(Instance *c, const char *fn)
{
    char detail[MESSAGE_BUFFER_SIZE];
    snprintf(detail, sizeof detail, "%.900s (t = %.17g)", c->message, c->s.time);
    return fail(c, fn, detail);
}

/* Brings outputs and derivatives up to date with the states and inputs. */
static fmi2Status update_values(Instance *c, const char *fn)
{
    if (c->values_valid) return fmi2OK;
    double y[LTCAR_NX], u[LTCAR_NU];
    CarParameters p;
    CarValues e;
    current_state_and_input(c, y, u);
    car_parameters(c, &p);
    if (ltcar_evaluate_values(&p, y, u, &e, c->message, sizeof c->message) != LTCAR_OK)
        return report_model_failure(c, fn);
    /* Fix (found by tests/c, bad values): the model checks only the derivatives for finiteness, so
     * another output could overflow and be returned with fmi2OK, e.g. det_extended_mass_matrix = inf
     * in the bicycle variant with m = 1e160. Refuse instead, naming the output. */
    double bad_value = 0.0;
    const char *bad = first_non_finite_value(&e, &bad_value);
    if (bad) {
        snprintf(c->message, sizeof c->message, "output %s = %g is not a finite number (parameters or states "
                 "outside the model's numeric range)", bad, bad_value);
        return report_model_failure(c, fn);
    }
    store_values(c->s.real, &e);
    c->values_valid = 1;
    if (e.axle_lifted && !c->s.lifted_warned) {
        c->s.lifted_warned = 1;
        log_message(c, fmi2Warning, LOG_logStatusWarning,
                    "%s: negative axle load (front %g N, rear %g N) at t = %g: a wheel would lift, outside the model's "
                    "contact assumption (reported once per run)", fn, e.load_front, e.load_rear, c->s.time);
    }
    return fmi2OK;
}

static void set_start_values(Instance *c)
{
    memset(&c->s, 0, sizeof c->s);
    for (int vr = 0; vr < N_REAL_VARIABLES; vr++) c->s.real[vr] = VARIABLE_INFO[vr].start;
    for (int i = 0; i < N_INTEGER_VARIABLES; i++)
        c->s.integer[i] = (fmi2Integer)VARIABLE_INFO[FIRST_INTEGER_VR + i].start;
    c->s.mode = MODE_INSTANTIATED;
    c->values_valid = 0;
    c->stop_time_defined = 0;
}

static fmi2Status check_parameters(Instance *c, const char *fn)
{
    CarParameters p;
    car_parameters(c, &p);
    if (ltcar_check_parameters(&p, c->message, sizeof c->message) != 0) {
        char detail[MESSAGE_BUFFER_SIZE];
        snprintf(detail, sizeof detail, "%s", c->message);
        return fail(c, fn, detail);
    }
    return fmi2OK;
}

/* ------------------------------------------------------ common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component instance, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2SetDebugLogging", ANY_LIVE_MODE, -1);
    if (nCategories > 0) CHECK_NOT_NULL(c, "fmi2SetDebugLogging", categories);
    for (size_t i = 0; i < nCategories; i++) {
        int found = -1;
        for (int k = 0; k < N_LOG_CATEGORIES; k++)
            if (categories[i] && strcmp(categories[i], LOG_CATEGORY_NAMES[k]) == 0) found = k;
        if (found < 0) {
            LOG_ERROR(c, "fmi2SetDebugLogging: unknown log category \"%s\" (known: logEvents, logStatusWarning, "
                      "logStatusDiscard, logStatusError, logStatusFatal, logCalls)", categories[i] ? categories[i] : "(null)");
            c->s.mode = MODE_ERROR;
            return fmi2Error;
        }
    }
    /* FMI 2.0: loggingOn with no categories outputs all debug messages; with
     * categories, only those; loggingOn = false switches debug logging off.
     * Errors are reported through the logger regardless. */
    c->logging_on = loggingOn;
    for (int k = 0; k < N_LOG_CATEGORIES; k++) c->category_on[k] = (loggingOn && nCategories == 0);
    for (size_t i = 0; loggingOn && i < nCategories; i++)
        for (int k = 0; k < N_LOG_CATEGORIES; k++)
            if (strcmp(categories[i], LOG_CATEGORY_NAMES[k]) == 0) c->category_on[k] = fmi2True;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    const char *name = (instanceName && instanceName[0]) ? instanceName : NULL;
#define EARLY_ERROR(msg) \
    do { if (functions->logger) functions->logger(functions->componentEnvironment, name ? name : "?", fmi2Error, \
                                                  "logStatusError", msg); return NULL; } while (0)
    if (!name) EARLY_ERROR("fmi2Instantiate: instanceName must be a non-empty string");
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation)
        EARLY_ERROR("fmi2Instantiate: fmuType must be fmi2ModelExchange or fmi2CoSimulation");
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0)
        EARLY_ERROR("fmi2Instantiate: the GUID does not match this FMU's modelDescription.xml (" MODEL_GUID ")");
#undef EARLY_ERROR
    Instance *c = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (!c) return NULL;
    size_t len = strlen(name) + 1;
    c->name = (char *)functions->allocateMemory(len, 1);
    if (!c->name) { functions->freeMemory(c); return NULL; }
    memcpy(c->name, name, len);
    c->cb = *functions;
    c->type = fmuType;
    c->logging_on = loggingOn;
    for (int k = 0; k < N_LOG_CATEGORIES; k++) c->category_on[k] = loggingOn;
    set_start_values(c);
    log_message(c, fmi2OK, LOG_logEvents, "fmi2Instantiate: %s instance \"%s\" created",
                fmuType == fmi2ModelExchange ? "Model Exchange" : "Co-Simulation", c->name);
    return c;
}

void fmi2FreeInstance(fmi2Component instance)
{
    Instance *c = (Instance *)instance;
    if (!c) return;
    fmi2CallbackFreeMemory release = c->cb.freeMemory;
    release(c->name);
    release(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component instance, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2SetupExperiment", MODE_INSTANTIATED, -1);
    (void)toleranceDefined;
    (void)tolerance;
    if (!isfinite(startTime)) return fail(c, "fmi2SetupExperiment", "startTime must be finite");
    if (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime))
        return fail(c, "fmi2SetupExperiment", "stopTime must be finite and not before startTime");
    c->s.time = startTime;
    c->stop_time = stopTime;
    c->stop_time_defined = stopTimeDefined ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component instance)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2EnterInitializationMode", MODE_INSTANTIATED, -1);
    c->s.mode = MODE_INITIALIZATION;
    c->values_valid = 0;
    log_message(c, fmi2OK, LOG_logEvents, "fmi2EnterInitializationMode at t = %g", c->s.time);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component instance)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2ExitInitializationMode", MODE_INITIALIZATION, -1);
    if (check_parameters(c, "fmi2ExitInitializationMode") != fmi2OK) return fmi2Error;
    c->values_valid = 0;
    if (update_values(c, "fmi2ExitInitializationMode") != fmi2OK) return fmi2Error;
    c->s.mode = (c->type == fmi2ModelExchange) ? MODE_EVENT : MODE_STEP_COMPLETE;
    log_message(c, fmi2OK, LOG_logEvents, "fmi2ExitInitializationMode: v_x = %g m/s, loads %g N front, %g N rear",
                c->s.real[VR_v_x], c->s.real[VR_load_front], c->s.real[VR_load_rear]);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component instance)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2Terminate", INITIALIZED_MODES, -1);
    c->s.mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component instance)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2Reset", ANY_LIVE_MODE, -1);
    set_start_values(c);
    log_message(c, fmi2OK, LOG_logEvents, "fmi2Reset: start values restored");
    return fmi2OK;
}

/* ---------------------------------------------------------- get and set */

static fmi2Status check_vr(Instance *c, const char *fn, fmi2ValueReference vr, int want_integer)
{
    int is_real = vr < N_REAL_VARIABLES;
    int is_int = vr >= FIRST_INTEGER_VR && vr < FIRST_INTEGER_VR + N_INTEGER_VARIABLES;
    char detail[160];
    if (!is_real && !is_int) {
        snprintf(detail, sizeof detail, "unknown value reference %u", (unsigned)vr);
        return fail(c, fn, detail);
    }
    if (want_integer != is_int) {
        snprintf(detail, sizeof detail, "value reference %u (%s) is not of type %s", (unsigned)vr,
                 VARIABLE_INFO[vr].name, want_integer ? "Integer/Enumeration" : "Real");
        return fail(c, fn, detail);
    }
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2GetReal", READABLE_MODES, -1);
    if (nvr == 0) return fmi2OK;
    CHECK_NOT_NULL(c, "fmi2GetReal", vr);
    CHECK_NOT_NULL(c, "fmi2GetReal", value);
    for (size_t i = 0; i < nvr; i++)
        if (check_vr(c, "fmi2GetReal", vr[i], 0) != fmi2OK) return fmi2Error;
    if (c->s.mode != MODE_ERROR && update_values(c, "fmi2GetReal") != fmi2OK) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) value[i] = c->s.real[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2GetInteger", READABLE_MODES, -1);
    if (nvr == 0) return fmi2OK;
    CHECK_NOT_NULL(c, "fmi2GetInteger", vr);
    CHECK_NOT_NULL(c, "fmi2GetInteger", value);
    for (size_t i = 0; i < nvr; i++) {
        if (check_vr(c, "fmi2GetInteger", vr[i], 1) != fmi2OK) return fmi2Error;
        value[i] = c->s.integer[vr[i] - FIRST_INTEGER_VR];
    }
    return fmi2OK;
}

static fmi2Status no_such_variables(Instance *c, const char *fn, size_t nvr, const fmi2ValueReference vr[])
{
    if (nvr == 0) return fmi2OK;
    char detail[160];
    snprintf(detail, sizeof detail, "this FMU has no variables of that type (value reference %u)",
             vr ? (unsigned)vr[0] : 0u);
    return fail(c, fn, detail);
}

fmi2Status fmi2GetBoolean(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2GetBoolean", READABLE_MODES, -1);
    (void)value;
    return no_such_variables(c, "fmi2GetBoolean", nvr, vr);
}

fmi2Status fmi2GetString(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2GetString", READABLE_MODES, -1);
    (void)value;
    return no_such_variables(c, "fmi2GetString", nvr, vr);
}

/* May variable vr be set in the current mode? */
static int settable_now(const Instance *c, fmi2ValueReference vr)
{
    const VariableInfo *info = &VARIABLE_INFO[vr];
    const unsigned before_init = MODE_INSTANTIATED | MODE_INITIALIZATION;
    unsigned mask = 0;
    if (info->causality == CAUSALITY_INPUT)
        mask = before_init | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP_COMPLETE;
    else if (info->causality == CAUSALITY_PARAMETER && info->variability == VARIABILITY_TUNABLE)
        mask = before_init | MODE_EVENT | MODE_STEP_COMPLETE;
    else if (info->causality == CAUSALITY_PARAMETER)
        mask = before_init;
    else if (info->initial == INITIAL_EXACT || info->initial == INITIAL_APPROX)
        mask = before_init; /* start values of the states */
    return (c->s.mode & mask) != 0;
}

static fmi2Status refuse_set(Instance *c, const char *fn, fmi2ValueReference vr, const char *why, double value)
{
    char detail[MESSAGE_BUFFER_SIZE];
    snprintf(detail, sizeof detail, "variable %s (value reference %u) = %.17g: %s", VARIABLE_INFO[vr].name,
             (unsigned)vr, value, why);
    return fail(c, fn, detail);
}

static fmi2Status set_value(Instance *c, const char *fn, fmi2ValueReference vr, double value)
{
    const VariableInfo *info = &VARIABLE_INFO[vr];
    char why[200];
    if (!settable_now(c, vr)) {
        snprintf(why, sizeof why, "cannot be set in %s (causality %s, variability %s)", mode_name(c->s.mode),
                 info->causality == CAUSALITY_PARAMETER ? "parameter" : info->causality == CAUSALITY_INPUT ? "input" :
                 info->causality == CAUSALITY_OUTPUT ? "output" : "local",
                 info->variability == VARIABILITY_FIXED ? "fixed" : info->variability == VARIABILITY_TUNABLE ? "tunable" :
                 "continuous");
        return refuse_set(c, fn, vr, why, value);
    }
    if (!isfinite(value)) return refuse_set(c, fn, vr, "not a finite number", value);
    if (value < info->min || value > info->max) {
        snprintf(why, sizeof why, "outside its range [%g, %g]", info->min, info->max);
        return refuse_set(c, fn, vr, why, value);
    }
    if (vr < N_REAL_VARIABLES) {
        double old = c->s.real[vr];
        c->s.real[vr] = value;
        if (info->causality == CAUSALITY_PARAMETER && check_parameters(c, fn) != fmi2OK) {
            c->s.real[vr] = old;
            return fmi2Error;
        }
    } else {
        fmi2Integer *slot = &c->s.integer[vr - FIRST_INTEGER_VR];
        fmi2Integer old = *slot;
        *slot = (fmi2Integer)value;
        if (check_parameters(c, fn) != fmi2OK) { *slot = old; return fmi2Error; }
    }
    c->values_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2SetReal", ANY_LIVE_MODE & ~MODE_ERROR, -1);
    if (nvr == 0) return fmi2OK;
    CHECK_NOT_NULL(c, "fmi2SetReal", vr);
    CHECK_NOT_NULL(c, "fmi2SetReal", value);
    for (size_t i = 0; i < nvr; i++) {
        if (check_vr(c, "fmi2SetReal", vr[i], 0) != fmi2OK) return fmi2Error;
        if (set_value(c, "fmi2SetReal", vr[i], value[i]) != fmi2OK) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2SetInteger", ANY_LIVE_MODE & ~MODE_ERROR, -1);
    if (nvr == 0) return fmi2OK;
    CHECK_NOT_NULL(c, "fmi2SetInteger", vr);
    CHECK_NOT_NULL(c, "fmi2SetInteger", value);
    for (size_t i = 0; i < nvr; i++) {
        if (check_vr(c, "fmi2SetInteger", vr[i], 1) != fmi2OK) return fmi2Error;
        if (set_value(c, "fmi2SetInteger", vr[i], (double)value[i]) != fmi2OK) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2SetBoolean", ANY_LIVE_MODE & ~MODE_ERROR, -1);
    (void)value;
    return no_such_variables(c, "fmi2SetBoolean", nvr, vr);
}

fmi2Status fmi2SetString(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2SetString", ANY_LIVE_MODE & ~MODE_ERROR, -1);
    (void)value;
    return no_such_variables(c, "fmi2SetString", nvr, vr);
}

/* ------------------------------------------------------------ FMU state */

#define STATE_MODES (ANY_LIVE_MODE)

fmi2Status fmi2GetFMUstate(fmi2Component instance, fmi2FMUstate *FMUstate)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2GetFMUstate", STATE_MODES & ~MODE_ERROR, -1);
    CHECK_NOT_NULL(c, "fmi2GetFMUstate", FMUstate);
    Snapshot *snap = (Snapshot *)*FMUstate;
    if (!snap) {
        snap = (Snapshot *)c->cb.allocateMemory(1, sizeof(Snapshot));
        if (!snap) return fail(c, "fmi2GetFMUstate", "out of memory");
        *FMUstate = snap;
    }
    *snap = c->s;
    log_message(c, fmi2OK, LOG_logEvents, "fmi2GetFMUstate at t = %.17g", c->s.time);
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component instance, fmi2FMUstate FMUstate)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2SetFMUstate", STATE_MODES, -1);
    CHECK_NOT_NULL(c, "fmi2SetFMUstate", FMUstate);
    c->s = *(const Snapshot *)FMUstate;
    c->values_valid = 0;
    log_message(c, fmi2OK, LOG_logEvents, "fmi2SetFMUstate: restored t = %.17g", c->s.time);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component instance, fmi2FMUstate *FMUstate)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2FreeFMUstate", STATE_MODES, -1);
    CHECK_NOT_NULL(c, "fmi2FreeFMUstate", FMUstate);
    if (*FMUstate) c->cb.freeMemory(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

/* Serialized layout (native byte order), SERIALIZATION_VERSION 1:
 *   magic[8] | u32 version | u32 total size | u32 GUID hash | u32 n_real | u32 n_integer | u32 fmu type
 *   | u32 mode | u32 lifted_warned | f64 time | f64 real[n_real] | i32 integer[n_integer]
 *   | f64 input_derivative[3] | f64 integrator h | u64 accepted, rejected, evaluations
 *   | u64 FNV-1a checksum of everything before it */
#define SERIALIZED_SIZE (8 + 8 * 4 + 8 + 8 * N_REAL_VARIABLES + 4 * N_INTEGER_VARIABLES + 8 * LTCAR_NU + 8 + 3 * 8 + 8)

static uint64_t fnv1a(const unsigned char *p, size_t n)
{
    uint64_t h = 1469598103934665603ull;
    for (size_t i = 0; i < n; i++) { h ^= p[i]; h *= 1099511628211ull; }
    return h;
}

static uint32_t guid_hash(void)
{
    return (uint32_t)fnv1a((const unsigned char *)MODEL_GUID, strlen(MODEL_GUID));
}

typedef struct { unsigned char *p; size_t at; } Writer;
static void put(Writer *w, const void *src, size_t n) { memcpy(w->p + w->at, src, n); w->at += n; }
typedef struct { const unsigned char *p; size_t at; } Reader;
static void take(Reader *r, void *dst, size_t n) { memcpy(dst, r->p + r->at, n); r->at += n; }

fmi2Status fmi2SerializedFMUstateSize(fmi2Component instance, fmi2FMUstate FMUstate, size_t *size)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2SerializedFMUstateSize", STATE_MODES, -1);
    CHECK_NOT_NULL(c, "fmi2SerializedFMUstateSize", FMUstate);
    CHECK_NOT_NULL(c, "fmi2SerializedFMUstateSize", size);
    *size = SERIALIZED_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component instance, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2SerializeFMUstate", STATE_MODES, -1);
    CHECK_NOT_NULL(c, "fmi2SerializeFMUstate", FMUstate);
    CHECK_NOT_NULL(c, "fmi2SerializeFMUstate", serializedState);
    if (size < SERIALIZED_SIZE) return fail(c, "fmi2SerializeFMUstate", "buffer smaller than fmi2SerializedFMUstateSize");
    const Snapshot *s = (const Snapshot *)FMUstate;
    Writer w = {(unsigned char *)serializedState, 0};
    uint32_t u32[8] = {SERIALIZATION_VERSION, (uint32_t)SERIALIZED_SIZE, guid_hash(), N_REAL_VARIABLES,
                       N_INTEGER_VARIABLES, (uint32_t)c->type, (uint32_t)s->mode, (uint32_t)s->lifted_warned};
    put(&w, SERIALIZATION_MAGIC, 8);
    put(&w, u32, sizeof u32);
    put(&w, &s->time, 8);
    put(&w, s->real, sizeof s->real);
    for (int i = 0; i < N_INTEGER_VARIABLES; i++) { int32_t v = (int32_t)s->integer[i]; put(&w, &v, 4); }
    put(&w, s->input_derivative, sizeof s->input_derivative);
    put(&w, &s->integrator.h, 8);
    uint64_t counters[3] = {s->integrator.accepted, s->integrator.rejected, s->integrator.evaluations};
    put(&w, counters, sizeof counters);
    uint64_t checksum = fnv1a(w.p, w.at);
    put(&w, &checksum, 8);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component instance, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    Instance *c = (Instance *)instance;
    const char *fn = "fmi2DeSerializeFMUstate";
    char detail[300];
    CHECK(c, fn, STATE_MODES, -1);
    CHECK_NOT_NULL(c, fn, serializedState);
    CHECK_NOT_NULL(c, fn, FMUstate);
    if (size < 8 + 8 || memcmp(serializedState, SERIALIZATION_MAGIC, 8) != 0)
        return fail(c, fn, "not an LT-CAR FMU state (magic bytes missing)");
    Reader r = {(const unsigned char *)serializedState, 8};
    uint32_t u32[8];
    if (size < 8 + sizeof u32) return fail(c, fn, "truncated FMU state (header incomplete)");
    take(&r, u32, sizeof u32);
    if (u32[0] != SERIALIZATION_VERSION) {
        snprintf(detail, sizeof detail, "FMU state of serialization version %u; this FMU reads version %u only",
                 (unsigned)u32[0], SERIALIZATION_VERSION);
        return fail(c, fn, detail);
    }
    if (size != SERIALIZED_SIZE || u32[1] != SERIALIZED_SIZE) {
        snprintf(detail, sizeof detail, "truncated or padded FMU state: %zu bytes given, header says %u, expected %u",
                 size, (unsigned)u32[1], (unsigned)SERIALIZED_SIZE);
        return fail(c, fn, detail);
    }
    if (u32[2] != guid_hash() || u32[3] != N_REAL_VARIABLES || u32[4] != N_INTEGER_VARIABLES)
        return fail(c, fn, "FMU state written by an FMU with another model description (GUID or variables differ)");
    if (u32[5] != (uint32_t)c->type)
        return fail(c, fn, "FMU state of the other interface type (Model Exchange vs Co-Simulation)");
    uint64_t checksum;
    memcpy(&checksum, serializedState + SERIALIZED_SIZE - 8, 8);
    if (checksum != fnv1a((const unsigned char *)serializedState, SERIALIZED_SIZE - 8))
        return fail(c, fn, "FMU state is corrupted (checksum mismatch)");
    Snapshot s;
    memset(&s, 0, sizeof s);
    s.mode = (Mode)u32[6];
    if (!(s.mode & (ANY_LIVE_MODE & ~MODE_ERROR))) return fail(c, fn, "FMU state holds an invalid instance mode");
    s.lifted_warned = (int)u32[7];
    take(&r, &s.time, 8);
    take(&r, s.real, sizeof s.real);
    for (int i = 0; i < N_INTEGER_VARIABLES; i++) { int32_t v; take(&r, &v, 4); s.integer[i] = (fmi2Integer)v; }
    take(&r, s.input_derivative, sizeof s.input_derivative);
    take(&r, &s.integrator.h, 8);
    uint64_t counters[3];
    take(&r, counters, sizeof counters);
    s.integrator.accepted = (unsigned long)counters[0];
    s.integrator.rejected = (unsigned long)counters[1];
    s.integrator.evaluations = (unsigned long)counters[2];
    /* The checksum catches corruption, not a crafted blob: check the payload as fmi2SetReal would. */
    if (!isfinite(s.time) || !isfinite(s.integrator.h) || s.integrator.h < 0.0)
        return fail(c, fn, "FMU state holds a non-finite time or integrator step size");
    for (int i = 0; i < LTCAR_NU; i++)
        if (!isfinite(s.input_derivative[i])) return fail(c, fn, "FMU state holds a non-finite input derivative");
    for (int vr = 0; vr < N_REAL_VARIABLES + N_INTEGER_VARIABLES; vr++) {
        const VariableInfo *info = &VARIABLE_INFO[vr];
        double v = vr < N_REAL_VARIABLES ? s.real[vr] : (double)s.integer[vr - FIRST_INTEGER_VR];
        int bounded = info->causality == CAUSALITY_PARAMETER || info->causality == CAUSALITY_INPUT;
        if (!isfinite(v) || (bounded && (v < info->min || v > info->max))) {
            snprintf(detail, sizeof detail, "FMU state holds an invalid value of %s (%g)", info->name, v);
            return fail(c, fn, detail);
        }
    }
    {
        Instance probe = *c;
        CarParameters p;
        probe.s = s;
        car_parameters(&probe, &p);
        if (ltcar_check_parameters(&p, c->message, sizeof c->message) != 0) {
            snprintf(detail, sizeof detail, "FMU state holds invalid parameters: %.200s", c->message);
            return fail(c, fn, detail);
        }
    }
    Snapshot *snap = (Snapshot *)*FMUstate;
    if (!snap) {
        snap = (Snapshot *)c->cb.allocateMemory(1, sizeof(Snapshot));
        if (!snap) return fail(c, fn, "out of memory");
        *FMUstate = snap;
    }
    *snap = s;
    return fmi2OK;
}

/* ------------------------------------------------- directional derivatives */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component instance, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    Instance *c = (Instance *)instance;
    const char *fn = "fmi2GetDirectionalDerivative";
    char detail[200];
    CHECK(c, fn, MODE_INITIALIZATION | INITIALIZED_MODES | MODE_TERMINATED, -1);
    if (nUnknown == 0) return fmi2OK;
    CHECK_NOT_NULL(c, fn, vUnknown_ref);
    CHECK_NOT_NULL(c, fn, dvUnknown);
    if (nKnown > 0) { CHECK_NOT_NULL(c, fn, vKnown_ref); CHECK_NOT_NULL(c, fn, dvKnown); }
    double y[LTCAR_NX], u[LTCAR_NU], dy[LTCAR_NX] = {0}, du[LTCAR_NU] = {0};
    for (size_t k = 0; k < nKnown; k++) {
        int i = state_index(vKnown_ref[k]), j = input_index(vKnown_ref[k]);
        if (!isfinite(dvKnown[k])) {
            snprintf(detail, sizeof detail, "seed dvKnown[%zu] is not finite", k);
            return fail(c, fn, detail);
        }
        if (i >= 0) dy[i] += dvKnown[k];
        else if (j >= 0) du[j] += dvKnown[k];
        else {
            snprintf(detail, sizeof detail, "known value reference %u is not a continuous state or an input",
                     (unsigned)vKnown_ref[k]);
            return fail(c, fn, detail);
        }
    }
    current_state_and_input(c, y, u);
    CarEvaluation e;
    if (evaluate_at(c, y, u, dy, du, &e) != LTCAR_OK) return report_model_failure(c, fn);
    for (size_t k = 0; k < nUnknown; k++) {
        fmi2ValueReference vr = vUnknown_ref[k];
        int i = state_index(vr), j = input_index(vr);
        if (evaluation_tangent(&e, vr, &dvUnknown[k])) { /* computed variable: tangent stored */ }
        else if (i >= 0) dvUnknown[k] = dy[i];
        else if (j >= 0) dvUnknown[k] = du[j];
        else {
            snprintf(detail, sizeof detail, "unknown value reference %u is not a state, derivative or output",
                     (unsigned)vr);
            return fail(c, fn, detail);
        }
        /* Fix (found by tests/c, random sequences): finite but huge seeds (e.g. 1e300) overflow the
         * tangents of outputs the model does not check, e.g. d det_extended_mass_matrix = -inf with
         * fmi2OK. Refuse instead, naming the variable. */
        if (!isfinite(dvUnknown[k])) {
            snprintf(detail, sizeof detail, "the directional derivative of %s is not finite (%g): seed too large",
                     VARIABLE_INFO[vr].name, dvUnknown[k]);
            return fail(c, fn, detail);
        }
    }
    return fmi2OK;
}

/* ===================================================================================================
 * BEGIN second directional derivatives: ltcar_fmi2GetSecondDirectionalDerivative (an LT-CAR extension
 * beside the FMI 2.0 functions, not part of the standard; docs/model.md, "Second derivatives").
 * Self-contained: uses only the glue's helpers above (CHECK, fail, car_parameters, state_index,
 * input_index, current_state_and_input, report_model_failure, COMPUTED_VARIABLES) and
 * ltcar_evaluate_second_order(_windowed).
 * =================================================================================================== */

/* Exported from the FMI 2.0 binary only: the FMI 3.0 adapter compiles this file with hidden visibility
 * and without fmi2Functions.h, where FMI2_Export is not defined. */
#ifndef FMI2_Export
#define FMI2_Export
#endif

/* Which field of a second-order evaluation (of either kind) holds each computed variable; NULL if none */
static const ad2 *evaluation2_field(const CarEvaluation2 *e, fmi2ValueReference vr)
{
    switch (vr) {
#define X(ref, field) case ref: return &e->field;
    COMPUTED_VARIABLES(X)
#undef X
    default: return NULL;
    }
}
static const ad2w *evaluation2w_field(const CarEvaluation2w *e, fmi2ValueReference vr)
{
    switch (vr) {
#define X(ref, field) case ref: return &e->field;
    COMPUTED_VARIABLES(X)
#undef X
    default: return NULL;
    }
}
static int is_computed(fmi2ValueReference vr)
{
    switch (vr) {
#define X(ref, field) case ref: return 1;
    COMPUTED_VARIABLES(X)
#undef X
    default: return 0;
    }
}

/* Second-order directional derivatives at an explicit point, with the instance's current parameters.
 *
 *   vKnown_ref[nKnown], vKnown[nKnown]   states and/or inputs and their values at the point (the other
 *                                        states and inputs keep the instance's current values); each at
 *                                        most once, finite and inside the variable's [min, max]
 *   nSeeds = K (0..9)                    number of seed directions (parameters p_0..p_{K-1})
 *   dvKnown[k * K + a]                   d known_k / d p_a
 *   d2vKnown[k * P + pair(a, b)]         d2 known_k / d p_a d p_b, a <= b, P = K (K + 1) / 2, pairs in
 *                                        the order (0,0), (0,1), ..., (0,K-1), (1,1), ...; NULL = zero
 *   vUnknown_ref[nUnknown]               derivatives (der(x) ...), outputs, states or inputs
 *   vUnknown[k], dvUnknown[k * K + a], d2vUnknown[k * P + pair(a, b)]
 *                                        value, first and second derivatives of unknown k with respect
 *                                        to p (exact, by second-order forward AD): with zero second
 *                                        seeds, d2vUnknown is f''[s_a, s_b]; with second seeds it also
 *                                        holds f' . s_ab, so calls compose through a chain of functions.
 *
 * The instance's states, inputs and values are not changed. Refusals, logged like those of
 * fmi2GetDirectionalDerivative (fmi2Error, the instance enters its error state): wrong mode, NULL
 * arrays, a known that is not a state or input (or given twice), a point value or seed that is not
 * finite or out of range, nSeeds > 9, the model's own refusals (below v_min, singular extended mass
 * matrix, non-finite), and a non-finite result. */
FMI2_Export fmi2Status ltcar_fmi2GetSecondDirectionalDerivative(
    fmi2Component instance, const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real vKnown[],
    size_t nSeeds, const fmi2Real dvKnown[], const fmi2Real d2vKnown[], const fmi2ValueReference vUnknown_ref[],
    size_t nUnknown, fmi2Real vUnknown[], fmi2Real dvUnknown[], fmi2Real d2vUnknown[])
{
    Instance *c = (Instance *)instance;
    const char *fn = "ltcar_fmi2GetSecondDirectionalDerivative";
    char detail[300];
    CHECK(c, fn, MODE_INITIALIZATION | INITIALIZED_MODES | MODE_TERMINATED, -1);
    if (nSeeds > AD2_N) {
        snprintf(detail, sizeof detail, "nSeeds = %zu: at most %d seed directions", nSeeds, AD2_N);
        return fail(c, fn, detail);
    }
    const size_t K = nSeeds, P = nSeeds * (nSeeds + 1) / 2;
    if (nKnown > 0) {
        CHECK_NOT_NULL(c, fn, vKnown_ref);
        CHECK_NOT_NULL(c, fn, vKnown);
        if (K > 0) CHECK_NOT_NULL(c, fn, dvKnown);
    }
    if (nUnknown > 0) {
        CHECK_NOT_NULL(c, fn, vUnknown_ref);
        CHECK_NOT_NULL(c, fn, vUnknown);
        if (K > 0) { CHECK_NOT_NULL(c, fn, dvUnknown); CHECK_NOT_NULL(c, fn, d2vUnknown); }
    }
    for (size_t k = 0; k < nUnknown; k++) {
        const fmi2ValueReference vr = vUnknown_ref[k];
        if (!is_computed(vr) && state_index(vr) < 0 && input_index(vr) < 0) {
            snprintf(detail, sizeof detail, "unknown value reference %u is not a state, derivative or output",
                     (unsigned)vr);
            return fail(c, fn, detail);
        }
    }
    double y[LTCAR_NX], u[LTCAR_NU];
    current_state_and_input(c, y, u);
    /* the point as windowed numbers (fast), and as full ones (any seeds) where needed */
    ad2w state_w[LTCAR_NX], input_w[LTCAR_NU];
    double seed_g[LTCAR_NX + LTCAR_NU][AD2_N], seed_h[LTCAR_NX + LTCAR_NU][AD2_N * (AD2_N + 1) / 2];
    double value[LTCAR_NX + LTCAR_NU];
    for (int i = 0; i < LTCAR_NX; i++) { state_w[i] = ad2w_const(y[i]); value[i] = y[i]; }
    for (int i = 0; i < LTCAR_NU; i++) { input_w[i] = ad2w_const(u[i]); value[LTCAR_NX + i] = u[i]; }
    int given[LTCAR_NX + LTCAR_NU] = {0}, fits = 1;
    for (size_t k = 0; k < nKnown; k++) {
        const fmi2ValueReference vr = vKnown_ref[k];
        const int i = state_index(vr), j = input_index(vr);
        if (i < 0 && j < 0) {
            snprintf(detail, sizeof detail, "known value reference %u is not a continuous state or an input",
                     (unsigned)vr);
            return fail(c, fn, detail);
        }
        const int slot = i >= 0 ? i : LTCAR_NX + j;
        const VariableInfo *info = &VARIABLE_INFO[vr];
        if (given[slot]) {
            snprintf(detail, sizeof detail, "known %s is given twice (vKnown_ref[%zu])", info->name, k);
            return fail(c, fn, detail);
        }
        given[slot] = 1;
        if (!isfinite(vKnown[k])) {
            snprintf(detail, sizeof detail, "known %s = %g is not a finite number", info->name, vKnown[k]);
            return fail(c, fn, detail);
        }
        if (vKnown[k] < info->min || vKnown[k] > info->max) {
            snprintf(detail, sizeof detail, "known %s = %.17g is outside its range [%g, %g]", info->name, vKnown[k],
                     info->min, info->max);
            return fail(c, fn, detail);
        }
        double *g = seed_g[slot], *h = seed_h[slot];
        for (size_t a = 0; a < K; a++) {
            g[a] = dvKnown[k * K + a];
            if (!isfinite(g[a])) {
                snprintf(detail, sizeof detail, "first-order seed dvKnown[%zu] (%s, direction %zu) is not finite",
                         k * K + a, info->name, a);
                return fail(c, fn, detail);
            }
        }
        for (size_t q = 0; q < P; q++) {
            h[q] = d2vKnown ? d2vKnown[k * P + q] : 0.0;
            if (!isfinite(h[q])) {
                snprintf(detail, sizeof detail, "second-order seed d2vKnown[%zu] (%s) is not finite", k * P + q,
                         info->name);
                return fail(c, fn, detail);
            }
        }
        value[slot] = vKnown[k];
        if (ad2w_seeded(vKnown[k], (int)K, g, h, i >= 0 ? &state_w[i] : &input_w[j])) fits = 0;
    }
    CarParameters p;
    CarEvaluation2w ew;
    car_parameters(c, &p);
    /* the windowed numbers where every result fits their window (unit seeds, the usual case) */
    int full = !fits;
    if (fits) {
        if (ltcar_evaluate_second_order_windowed(&p, state_w, input_w, &ew, c->message, sizeof c->message) != LTCAR_OK)
            return report_model_failure(c, fn);
        for (size_t k = 0; k < nUnknown && !full; k++) {
            const ad2w *rw = evaluation2w_field(&ew, vUnknown_ref[k]);
            if (rw && ad2w_overflowed(rw)) full = 1;
        }
    }
    if (full) { /* the full numbers: evaluated again, the results taken from there */
        ad2 state[LTCAR_NX], input[LTCAR_NU];
        CarEvaluation2 e;
        for (int i = 0; i < LTCAR_NX + LTCAR_NU; i++) {
            ad2 *z = i < LTCAR_NX ? &state[i] : &input[i - LTCAR_NX];
            if (given[i]) ad2_seeded(value[i], (int)K, seed_g[i], seed_h[i], z);
            else *z = ad2_const(value[i]);
        }
        if (ltcar_evaluate_second_order(&p, state, input, &e, c->message, sizeof c->message) != LTCAR_OK)
            return report_model_failure(c, fn);
        for (size_t k = 0; k < nUnknown; k++) {
            const fmi2ValueReference vr = vUnknown_ref[k];
            const int i = state_index(vr), j = input_index(vr);
            const ad2 *r = evaluation2_field(&e, vr) ? evaluation2_field(&e, vr) : i >= 0 ? &state[i] : &input[j];
            vUnknown[k] = ad2_value(r);
            if (K > 0) ad2_derivatives(r, (int)K, dvUnknown + k * K, d2vUnknown + k * P);
        }
    } else {
        for (size_t k = 0; k < nUnknown; k++) {
            const fmi2ValueReference vr = vUnknown_ref[k];
            const int i = state_index(vr), j = input_index(vr);
            const ad2w *r = evaluation2w_field(&ew, vr) ? evaluation2w_field(&ew, vr)
                          : i >= 0 ? &state_w[i] : &input_w[j];
            vUnknown[k] = ad2w_value(r);
            if (K > 0) ad2w_derivatives(r, (int)K, dvUnknown + k * K, d2vUnknown + k * P);
        }
    }
    for (size_t k = 0; k < nUnknown; k++) {
        int finite = isfinite(vUnknown[k]);
        for (size_t q = 0; q < K && finite; q++) finite = isfinite(dvUnknown[k * K + q]);
        for (size_t q = 0; q < P && finite; q++) finite = isfinite(d2vUnknown[k * P + q]);
        if (!finite) {
            snprintf(detail, sizeof detail, "the value or a derivative of %s is not finite (value %g): "
                     "seeds too large or the point outside the model's numeric range",
                     VARIABLE_INFO[vUnknown_ref[k]].name, vUnknown[k]);
            return fail(c, fn, detail);
        }
    }
    return fmi2OK;
}

/* ===================================================================================================
 * END second directional derivatives
 * =================================================================================================== */

/* ------------------------------------------------------- Model Exchange */

fmi2Status fmi2EnterEventMode(fmi2Component instance)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2EnterEventMode", MODE_EVENT | MODE_CONTINUOUS_TIME, fmi2ModelExchange);
    c->s.mode = MODE_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component instance, fmi2EventInfo *eventInfo)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2NewDiscreteStates", MODE_EVENT, fmi2ModelExchange);
    CHECK_NOT_NULL(c, "fmi2NewDiscreteStates", eventInfo);
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component instance)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2EnterContinuousTimeMode", MODE_EVENT, fmi2ModelExchange);
    c->s.mode = MODE_CONTINUOUS_TIME;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component instance, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    Instance *c = (Instance *)instance;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(c, "fmi2CompletedIntegratorStep", MODE_CONTINUOUS_TIME, fmi2ModelExchange);
    CHECK_NOT_NULL(c, "fmi2CompletedIntegratorStep", enterEventMode);
    CHECK_NOT_NULL(c, "fmi2CompletedIntegratorStep", terminateSimulation);
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component instance, fmi2Real time)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2SetTime", MODE_EVENT | MODE_CONTINUOUS_TIME, fmi2ModelExchange);
    if (!isfinite(time)) return fail(c, "fmi2SetTime", "time must be finite");
    c->s.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component instance, const fmi2Real x[], size_t nx)
{
    Instance *c = (Instance *)instance;
    char detail[200];
    CHECK(c, "fmi2SetContinuousStates", MODE_EVENT | MODE_CONTINUOUS_TIME, fmi2ModelExchange);
    CHECK_NOT_NULL(c, "fmi2SetContinuousStates", x);
    if (nx != N_STATES) {
        snprintf(detail, sizeof detail, "nx = %zu, the model has %d continuous states", nx, N_STATES);
        return fail(c, "fmi2SetContinuousStates", detail);
    }
    for (size_t i = 0; i < nx; i++) {
        if (!isfinite(x[i])) {
            snprintf(detail, sizeof detail, "state %s = %g is not a finite number", VARIABLE_INFO[STATE_VRS[i]].name, x[i]);
            return fail(c, "fmi2SetContinuousStates", detail);
        }
    }
    for (size_t i = 0; i < nx; i++) c->s.real[STATE_VRS[i]] = x[i];
    c->values_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component instance, fmi2Real derivatives[], size_t nx)
{
    Instance *c = (Instance *)instance;
    char detail[120];
    CHECK(c, "fmi2GetDerivatives", MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED,
          fmi2ModelExchange);
    CHECK_NOT_NULL(c, "fmi2GetDerivatives", derivatives);
    if (nx != N_STATES) {
        snprintf(detail, sizeof detail, "nx = %zu, the model has %d continuous states", nx, N_STATES);
        return fail(c, "fmi2GetDerivatives", detail);
    }
    if (update_values(c, "fmi2GetDerivatives") != fmi2OK) return fmi2Error;
    for (size_t i = 0; i < nx; i++) derivatives[i] = c->s.real[DERIVATIVE_VRS[i]];
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component instance, fmi2Real eventIndicators[], size_t ni)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2GetEventIndicators", MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED,
          fmi2ModelExchange);
    (void)eventIndicators;
    if (ni != 0) return fail(c, "fmi2GetEventIndicators", "the model has no event indicators (ni must be 0)");
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component instance, fmi2Real x[], size_t nx)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2GetContinuousStates", MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED,
          fmi2ModelExchange);
    CHECK_NOT_NULL(c, "fmi2GetContinuousStates", x);
    if (nx != N_STATES) return fail(c, "fmi2GetContinuousStates", "nx must equal the number of states (6)");
    for (size_t i = 0; i < nx; i++) x[i] = c->s.real[STATE_VRS[i]];
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component instance, fmi2Real x_nominal[], size_t nx)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2GetNominalsOfContinuousStates",
          MODE_INSTANTIATED | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED, fmi2ModelExchange);
    CHECK_NOT_NULL(c, "fmi2GetNominalsOfContinuousStates", x_nominal);
    if (nx != N_STATES) return fail(c, "fmi2GetNominalsOfContinuousStates", "nx must equal the number of states (6)");
    for (size_t i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}

/* ---------------------------------------------------------- Co-Simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    Instance *c = (Instance *)instance;
    const char *fn = "fmi2SetRealInputDerivatives";
    char detail[200];
    CHECK(c, fn, MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE, fmi2CoSimulation);
    if (nvr == 0) return fmi2OK;
    CHECK_NOT_NULL(c, fn, vr);
    CHECK_NOT_NULL(c, fn, order);
    CHECK_NOT_NULL(c, fn, value);
    for (size_t i = 0; i < nvr; i++) {
        int j = input_index(vr[i]);
        if (j < 0) {
            snprintf(detail, sizeof detail, "value reference %u is not a real input", (unsigned)vr[i]);
            return fail(c, fn, detail);
        }
        if (order[i] != 1) {
            snprintf(detail, sizeof detail, "derivative order %d of %s: only order 1 is supported", (int)order[i],
                     VARIABLE_INFO[vr[i]].name);
            return fail(c, fn, detail);
        }
        if (!isfinite(value[i])) {
            snprintf(detail, sizeof detail, "derivative of %s = %g is not a finite number", VARIABLE_INFO[vr[i]].name,
                     value[i]);
            return fail(c, fn, detail);
        }
    }
    for (size_t i = 0; i < nvr; i++) c->s.input_derivative[input_index(vr[i])] = value[i];
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component instance, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2GetRealOutputDerivatives", MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED, fmi2CoSimulation);
    (void)vr; (void)order; (void)value;
    if (nvr == 0) return fmi2OK;
    return fail(c, "fmi2GetRealOutputDerivatives", "output derivatives are not provided (maxOutputDerivativeOrder = 0)");
}

typedef struct {
    Instance *c;
    double t_communication;
    double u[LTCAR_NU];
    CarParameters p;
    LtcarResult result;
} StepContext;

static int step_right_hand_side(void *context, double t, const double y[INTEGRATOR_N], double dy[INTEGRATOR_N])
{
    StepContext *sc = (StepContext *)context;
    double input[LTCAR_NU];
    CarValues e;
    for (int i = 0; i < LTCAR_NU; i++)
        input[i] = sc->u[i] + sc->c->s.input_derivative[i] * (t - sc->t_communication);
    sc->result = ltcar_evaluate_values(&sc->p, y, input, &e, sc->c->message, sizeof sc->c->message);
    if (sc->result != LTCAR_OK) return 1;
    for (int i = 0; i < LTCAR_NX; i++) dy[i] = e.der[i];
    return 0;
}

fmi2Status fmi2DoStep(fmi2Component instance, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *c = (Instance *)instance;
    const char *fn = "fmi2DoStep";
    char detail[MESSAGE_BUFFER_SIZE];
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(c, fn, MODE_STEP_COMPLETE, fmi2CoSimulation);
    if (!isfinite(currentCommunicationPoint) || !isfinite(communicationStepSize) || !(communicationStepSize > 0.0)) {
        snprintf(detail, sizeof detail, "communicationStepSize = %g must be positive and finite, "
                 "currentCommunicationPoint = %g finite", communicationStepSize, currentCommunicationPoint);
        return fail(c, fn, detail);
    }
    if (fabs(currentCommunicationPoint - c->s.time) > 1e-9 * fmax(1.0, fabs(c->s.time))) {
        snprintf(detail, sizeof detail, "currentCommunicationPoint = %.17g differs from the FMU's time %.17g",
                 currentCommunicationPoint, c->s.time);
        return fail(c, fn, detail);
    }
    double t_end = currentCommunicationPoint + communicationStepSize;
    if (c->stop_time_defined && t_end > c->stop_time * (1.0 + 1e-12) + 1e-12) {
        snprintf(detail, sizeof detail, "step to t = %.17g goes past the stopTime %.17g given to fmi2SetupExperiment",
                 t_end, c->stop_time);
        return fail(c, fn, detail);
    }
    StepContext sc;
    sc.c = c;
    sc.t_communication = currentCommunicationPoint;
    sc.result = LTCAR_OK;
    car_parameters(c, &sc.p);
    double y[LTCAR_NX];
    current_state_and_input(c, y, sc.u);
    double t_reached;
    IntegratorResult res = dopri5_advance(step_right_hand_side, &sc, currentCommunicationPoint, t_end, y,
                                          c->s.real[VR_cs_rel_tol], c->s.real[VR_cs_max_step], &c->s.integrator,
                                          &t_reached);
    if (res != INTEGRATOR_OK) {
        if (res == INTEGRATOR_MODEL_FAILED)
            snprintf(detail, sizeof detail, "model evaluation failed at t = %.17g: %.900s", t_reached, c->message);
        else
            snprintf(detail, sizeof detail, "integrator step size underflow (steps below round-off, or more than "
                     "10^5 steps per second of simulated time) at t = %.17g: the model is too stiff or not smooth "
                     "here", t_reached);
        return fail(c, fn, detail);
    }
    for (int i = 0; i < LTCAR_NX; i++) c->s.real[STATE_VRS[i]] = y[i];
    for (int i = 0; i < LTCAR_NU; i++) c->s.input_derivative[i] = 0.0;
    c->s.time = t_end;
    c->values_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component instance)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2CancelStep", MODE_STEP_COMPLETE | MODE_STEP_FAILED, fmi2CoSimulation);
    return fail(c, "fmi2CancelStep", "fmi2DoStep never runs asynchronously, there is no step to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component instance, const fmi2StatusKind s, fmi2Status *value)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2GetStatus", MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED, fmi2CoSimulation);
    CHECK_NOT_NULL(c, "fmi2GetStatus", value);
    if (s != fmi2DoStepStatus) return fail(c, "fmi2GetStatus", "only fmi2DoStepStatus is available");
    *value = fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component instance, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2GetRealStatus", MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED, fmi2CoSimulation);
    CHECK_NOT_NULL(c, "fmi2GetRealStatus", value);
    if (s != fmi2LastSuccessfulTime) return fail(c, "fmi2GetRealStatus", "only fmi2LastSuccessfulTime is available");
    *value = c->s.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component instance, const fmi2StatusKind s, fmi2Integer *value)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2GetIntegerStatus", MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED, fmi2CoSimulation);
    (void)s; (void)value;
    return fail(c, "fmi2GetIntegerStatus", "no integer status is available");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component instance, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2GetBooleanStatus", MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED, fmi2CoSimulation);
    CHECK_NOT_NULL(c, "fmi2GetBooleanStatus", value);
    if (s != fmi2Terminated) return fail(c, "fmi2GetBooleanStatus", "only fmi2Terminated is available");
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component instance, const fmi2StatusKind s, fmi2String *value)
{
    Instance *c = (Instance *)instance;
    CHECK(c, "fmi2GetStringStatus", MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED, fmi2CoSimulation);
    (void)s; (void)value;
    return fail(c, "fmi2GetStringStatus", "no string status is available");
}
