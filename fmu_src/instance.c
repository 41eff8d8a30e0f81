/* The FMU instance, independent of the FMI version (see instance.h). */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "instance.h"
#include "ltcar_variables.h"

/* Everything defined from here on is internal to the FMU binary (hidden), whatever flags an importer rebuilds
   the sources with; only the functions declared with FMI2_Export / FMI3_Export (default visibility) are
   exported. The system headers stay above this line. */
#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif

/* ------------------------------------------------------------------ logging */

void instance_log(Instance *c, Status status, LogCategory category, const char *fmt, ...)
{
    if (!c->cb.log) return;
    if (status < STATUS_ERROR && !(c->logging_on && c->category_on[category])) return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(c->message, sizeof c->message, fmt, ap);
    va_end(ap);
    /* the logger may treat the message as a printf format: keep it literal */
    for (char *p = c->message; *p; p++)
        if (*p == '%') *p = '#';
    c->cb.log(c->cb.env, c->name, status, LOG_CATEGORY_NAMES[category], c->message);
}

Status instance_fail(Instance *c, const char *fn, const char *detail)
{
    instance_log(c, STATUS_ERROR, LOG_logStatusError, "%s: %s", fn, detail);
    c->s.mode = MODE_ERROR;
    return STATUS_ERROR;
}

static const InstanceWords FMI2_WORDS = {"step complete", "GUID", "vr", "FMUstate", "Real", "Integer/Enumeration"};

static const InstanceWords *words_of(const InstanceCallbacks *cb)
{
    return cb->words ? cb->words : &FMI2_WORDS;
}

const char *instance_mode_name(const Instance *c, Mode m)
{
    switch (m) {
    case MODE_INSTANTIATED: return "instantiated";
    case MODE_INITIALIZATION: return "initialization mode";
    case MODE_EVENT: return "event mode";
    case MODE_CONTINUOUS_TIME: return "continuous-time mode";
    case MODE_STEP_COMPLETE: return words_of(&c->cb)->step_mode;
    case MODE_STEP_FAILED: return "step failed";
    case MODE_TERMINATED: return "terminated";
    case MODE_ERROR: return c->cb.error_mode_name ? c->cb.error_mode_name : "error";
    case MODE_FATAL: return "fatal";
    }
    return "unknown";
}

static const char *interface_name(int type)
{
    return type == INTERFACE_MODEL_EXCHANGE ? "Model Exchange" : "Co-Simulation";
}

int instance_allowed(Instance *c, const char *fn, unsigned modes, int interface)
{
    if (!c) return 0;
    if (c->logging_on && c->category_on[LOG_logCalls])
        instance_log(c, STATUS_OK, LOG_logCalls, "%s (in %s, t = %.17g)", fn, instance_mode_name(c, c->s.mode),
                     c->s.time);
    if (interface != ANY_INTERFACE && interface != (int)c->type) {
        instance_log(c, STATUS_ERROR, LOG_logStatusError, "%s is a %s function, but this instance was instantiated "
                     "for %s", fn, interface_name(interface), interface_name((int)c->type));
        c->s.mode = MODE_ERROR;
        return 0;
    }
    if (c->s.mode & modes) return 1;
    instance_log(c, STATUS_ERROR, LOG_logStatusError, "%s must not be called when the instance is in %s", fn,
                 instance_mode_name(c, c->s.mode));
    if (c->s.mode != MODE_FATAL) c->s.mode = MODE_ERROR;
    return 0;
}

double instance_time(const Instance *c) { return c->s.time; }

#define CHECK(c, fn, modes, interface) \
    do { if (!instance_allowed((c), (fn), (modes), (interface))) return STATUS_ERROR; } while (0)
#define CHECK_NOT_NULL(c, fn, p) \
    do { if (!(p)) return null_argument((c), (fn), #p); } while (0)

/* "argument <name> must not be NULL", the core's names of the FMI arguments in the front end's words */
static Status null_argument(Instance *c, const char *fn, const char *name)
{
    char detail[160];
    const InstanceWords *w = words_of(&c->cb);
    if (strcmp(name, "vr") == 0) name = w->value_references;
    else if (strcmp(name, "state") == 0) name = w->fmu_state;
    else if (strcmp(name, "buffer") == 0) name = "serializedState";
    snprintf(detail, sizeof detail, "argument %s must not be NULL", name);
    return instance_fail(c, fn, detail);
}

/* ------------------------------------------------------------- model */

static int state_index(unsigned vr)
{
    for (int i = 0; i < N_STATES; i++) if ((unsigned)STATE_VRS[i] == vr) return i;
    return -1;
}

static int input_index(unsigned vr)
{
    for (int i = 0; i < LTCAR_NU; i++) if ((unsigned)LTCAR_INPUT_VRS[i] == vr) return i;
    return -1;
}

static void current_state_and_input(const Instance *c, double y[LTCAR_NX], double u[LTCAR_NU])
{
    for (int i = 0; i < LTCAR_NX; i++) y[i] = c->s.real[STATE_VRS[i]];
    for (int i = 0; i < LTCAR_NU; i++) u[i] = c->s.real[LTCAR_INPUT_VRS[i]];
}

/* Evaluates the model at the current point with tangents (dy, du). */
static LtcarResult evaluate_with_tangents(Instance *c, const double dy[LTCAR_NX], const double du[LTCAR_NU],
                                          CarEvaluation *e)
{
    double y[LTCAR_NX], u[LTCAR_NU];
    CarParameters p;
    ad state[LTCAR_NX], input[LTCAR_NU];
    current_state_and_input(c, y, u);
    ltcar_parameters(c->s.real, c->s.integer, &p);
    for (int i = 0; i < LTCAR_NX; i++) state[i] = ad_var(y[i], dy[i]);
    for (int i = 0; i < LTCAR_NU; i++) input[i] = ad_var(u[i], du[i]);
    return ltcar_evaluate(&p, state, input, e, c->message, sizeof c->message);
}

static Status report_model_failure(Instance *c, const char *fn)
{
    char detail[MESSAGE_BUFFER_SIZE];
    snprintf(detail, sizeof detail, "%.900s (t = %.17g)", c->message, c->s.time);
    return instance_fail(c, fn, detail);
}

/* Brings outputs and derivatives up to date with the states and inputs. */
static Status update_values(Instance *c, const char *fn)
{
    if (c->values_valid) return STATUS_OK;
    double y[LTCAR_NX], u[LTCAR_NU];
    CarParameters p;
    CarValues e;
    current_state_and_input(c, y, u);
    ltcar_parameters(c->s.real, c->s.integer, &p);
    if (ltcar_evaluate_values(&p, y, u, &e, c->message, sizeof c->message) != LTCAR_OK)
        return report_model_failure(c, fn);
    ltcar_store_values(c->s.real, &e);
    c->values_valid = 1;
    if (e.axle_lifted && !c->s.lifted_warned) {
        c->s.lifted_warned = 1;
        instance_log(c, STATUS_WARNING, LOG_logStatusWarning,
                     "%s: negative axle load (front %g N, rear %g N) at t = %g: a wheel would lift, outside the "
                     "model's contact assumption (reported once per run)", fn, e.load_front, e.load_rear, c->s.time);
    }
    return STATUS_OK;
}

static void set_start_values(Instance *c)
{
    memset(&c->s, 0, sizeof c->s);
    for (int vr = 0; vr < N_REAL_VARIABLES; vr++) c->s.real[vr] = VARIABLE_INFO[vr].start;
    for (int i = 0; i < N_INTEGER_VARIABLES; i++)
        c->s.integer[i] = (int)VARIABLE_INFO[FIRST_INTEGER_VR + i].start;
    c->s.mode = MODE_INSTANTIATED;
    c->values_valid = 0;
    c->stop_time_defined = 0;
}

static Status check_parameters(Instance *c, const char *fn)
{
    CarParameters p;
    ltcar_parameters(c->s.real, c->s.integer, &p);
    if (ltcar_check_parameters(&p, c->message, sizeof c->message) != 0) {
        char detail[MESSAGE_BUFFER_SIZE];
        snprintf(detail, sizeof detail, "%s", c->message);
        return instance_fail(c, fn, detail);
    }
    return STATUS_OK;
}

/* ------------------------------------------------------ common functions */

int instance_init(Instance *c, const InstanceCallbacks *cb, const char *fn, const char *name, int type,
                  const char *token, int logging_on)
{
    const char *problem = NULL;
    if (!name || !name[0]) problem = "instanceName must be a non-empty string";
    else if (type != INTERFACE_MODEL_EXCHANGE && type != INTERFACE_CO_SIMULATION)
        problem = "the interface type (fmuType) must be Model Exchange or Co-Simulation";
    char token_problem[200];
    if (!problem && (!token || strcmp(token, MODEL_GUID) != 0)) {
        snprintf(token_problem, sizeof token_problem, "the %s does not match this FMU's modelDescription.xml (%s)",
                 words_of(cb)->token, MODEL_GUID);
        problem = token_problem;
    }
    if (problem) {
        char msg[300];
        snprintf(msg, sizeof msg, "%s: %s", fn, problem);
        if (cb->log) cb->log(cb->env, (name && name[0]) ? name : "?", STATUS_ERROR, "logStatusError", msg);
        return -1;
    }
    memset(c, 0, sizeof *c);
    size_t len = strlen(name) + 1;
    c->name = (char *)cb->allocate(len, 1);
    if (!c->name) {
        if (cb->log) cb->log(cb->env, name, STATUS_ERROR, "logStatusError", "out of memory");
        return -1;
    }
    memcpy(c->name, name, len);
    c->cb = *cb;
    c->type = (InterfaceType)type;
    c->logging_on = logging_on;
    for (int k = 0; k < N_LOG_CATEGORIES; k++) c->category_on[k] = logging_on;
    set_start_values(c);
    instance_log(c, STATUS_OK, LOG_logEvents, "%s: %s instance \"%s\" created", fn, interface_name(type), c->name);
    return 0;
}

void instance_release(Instance *c)
{
    if (c && c->name) c->cb.release(c->name);
}

Status instance_set_debug_logging(Instance *c, const char *fn, int logging_on, size_t n,
                                  const char *const categories[])
{
    CHECK(c, fn, MODES_LIVE, ANY_INTERFACE);
    if (n > 0) CHECK_NOT_NULL(c, fn, categories);
    for (size_t i = 0; i < n; i++) {
        int found = -1;
        for (int k = 0; k < N_LOG_CATEGORIES; k++)
            if (categories[i] && strcmp(categories[i], LOG_CATEGORY_NAMES[k]) == 0) found = k;
        if (found < 0) {
            char detail[300];
            snprintf(detail, sizeof detail, "unknown log category \"%.100s\" (known: logEvents, logStatusWarning, "
                     "logStatusDiscard, logStatusError, logStatusFatal, logCalls)",
                     categories[i] ? categories[i] : "(null)");
            return instance_fail(c, fn, detail);
        }
    }
    /* loggingOn with no categories outputs all debug messages; with categories, only those; loggingOn =
     * false switches debug logging off. Errors are reported through the logger regardless. */
    c->logging_on = logging_on;
    for (int k = 0; k < N_LOG_CATEGORIES; k++) c->category_on[k] = (logging_on && n == 0);
    for (size_t i = 0; logging_on && i < n; i++)
        for (int k = 0; k < N_LOG_CATEGORIES; k++)
            if (strcmp(categories[i], LOG_CATEGORY_NAMES[k]) == 0) c->category_on[k] = 1;
    return STATUS_OK;
}

Status instance_setup_experiment(Instance *c, const char *fn, double start_time, int stop_time_defined,
                                 double stop_time)
{
    CHECK(c, fn, MODE_INSTANTIATED, ANY_INTERFACE);
    if (!isfinite(start_time)) return instance_fail(c, fn, "startTime must be finite");
    if (stop_time_defined && !(isfinite(stop_time) && stop_time >= start_time))
        return instance_fail(c, fn, "stopTime must be finite and not before startTime");
    c->s.time = start_time;
    c->stop_time = stop_time;
    c->stop_time_defined = stop_time_defined ? 1 : 0;
    return STATUS_OK;
}

Status instance_enter_initialization_mode(Instance *c, const char *fn)
{
    CHECK(c, fn, MODE_INSTANTIATED, ANY_INTERFACE);
    c->s.mode = MODE_INITIALIZATION;
    c->values_valid = 0;
    instance_log(c, STATUS_OK, LOG_logEvents, "%s at t = %g", fn, c->s.time);
    return STATUS_OK;
}

Status instance_exit_initialization_mode(Instance *c, const char *fn)
{
    CHECK(c, fn, MODE_INITIALIZATION, ANY_INTERFACE);
    if (check_parameters(c, fn) != STATUS_OK) return STATUS_ERROR;
    c->values_valid = 0;
    if (update_values(c, fn) != STATUS_OK) return STATUS_ERROR;
    c->s.mode = (c->type == INTERFACE_MODEL_EXCHANGE) ? MODE_EVENT : MODE_STEP_COMPLETE;
    char start[200];
    ltcar_describe_start(c->s.real, start, sizeof start);
    instance_log(c, STATUS_OK, LOG_logEvents, "%s: %s", fn, start);
    return STATUS_OK;
}

Status instance_terminate(Instance *c, const char *fn)
{
    CHECK(c, fn, MODES_INITIALIZED, ANY_INTERFACE);
    c->s.mode = MODE_TERMINATED;
    return STATUS_OK;
}

Status instance_reset(Instance *c, const char *fn)
{
    CHECK(c, fn, MODES_LIVE, ANY_INTERFACE);
    set_start_values(c);
    instance_log(c, STATUS_OK, LOG_logEvents, "%s: start values restored", fn);
    return STATUS_OK;
}

/* ---------------------------------------------------------- get and set */

static Status check_vr(Instance *c, const char *fn, unsigned vr, int want_integer)
{
    int is_real = vr < N_REAL_VARIABLES;
    int is_int = vr >= FIRST_INTEGER_VR && vr < FIRST_INTEGER_VR + N_INTEGER_VARIABLES;
    char detail[160];
    if (!is_real && !is_int) {
        snprintf(detail, sizeof detail, "unknown value reference %u", vr);
        return instance_fail(c, fn, detail);
    }
    if (want_integer != is_int) {
        snprintf(detail, sizeof detail, "value reference %u (%s) is not of type %s", vr, VARIABLE_INFO[vr].name,
                 want_integer ? words_of(&c->cb)->integer_type : words_of(&c->cb)->real_type);
        return instance_fail(c, fn, detail);
    }
    return STATUS_OK;
}

Status instance_get_real(Instance *c, const char *fn, const unsigned vr[], size_t n, double values[])
{
    CHECK(c, fn, MODES_READABLE, ANY_INTERFACE);
    if (n == 0) return STATUS_OK;
    CHECK_NOT_NULL(c, fn, vr);
    CHECK_NOT_NULL(c, fn, values);
    for (size_t i = 0; i < n; i++)
        if (check_vr(c, fn, vr[i], 0) != STATUS_OK) return STATUS_ERROR;
    if (c->s.mode != MODE_ERROR && update_values(c, fn) != STATUS_OK) return STATUS_ERROR;
    for (size_t i = 0; i < n; i++) values[i] = c->s.real[vr[i]];
    return STATUS_OK;
}

Status instance_get_integer(Instance *c, const char *fn, const unsigned vr[], size_t n, int values[])
{
    CHECK(c, fn, MODES_READABLE, ANY_INTERFACE);
    if (n == 0) return STATUS_OK;
    CHECK_NOT_NULL(c, fn, vr);
    CHECK_NOT_NULL(c, fn, values);
    for (size_t i = 0; i < n; i++) {
        if (check_vr(c, fn, vr[i], 1) != STATUS_OK) return STATUS_ERROR;
        values[i] = c->s.integer[vr[i] - FIRST_INTEGER_VR];
    }
    return STATUS_OK;
}

Status instance_get_time(Instance *c, const char *fn, double *time)
{
    CHECK(c, fn, MODES_READABLE, ANY_INTERFACE);
    CHECK_NOT_NULL(c, fn, time);
    *time = c->s.time;
    return STATUS_OK;
}

/* May variable vr be set in the current mode? */
static int settable_now(const Instance *c, unsigned vr)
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

static Status refuse_set(Instance *c, const char *fn, unsigned vr, const char *why, double value)
{
    char detail[MESSAGE_BUFFER_SIZE];
    snprintf(detail, sizeof detail, "variable %s (value reference %u) = %.17g: %s", VARIABLE_INFO[vr].name, vr,
             value, why);
    return instance_fail(c, fn, detail);
}

static Status set_value(Instance *c, const char *fn, unsigned vr, double value)
{
    const VariableInfo *info = &VARIABLE_INFO[vr];
    char why[200];
    if (!settable_now(c, vr)) {
        snprintf(why, sizeof why, "cannot be set in %s (causality %s, variability %s)",
                 instance_mode_name(c, c->s.mode),
                 info->causality == CAUSALITY_PARAMETER ? "parameter" : info->causality == CAUSALITY_INPUT ? "input" :
                 info->causality == CAUSALITY_OUTPUT ? "output" : "local",
                 info->variability == VARIABILITY_FIXED ? "fixed" :
                 info->variability == VARIABILITY_TUNABLE ? "tunable" : "continuous");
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
        if (info->causality == CAUSALITY_PARAMETER && check_parameters(c, fn) != STATUS_OK) {
            c->s.real[vr] = old;
            return STATUS_ERROR;
        }
    } else {
        int *slot = &c->s.integer[vr - FIRST_INTEGER_VR];
        int old = *slot;
        *slot = (int)value;
        if (check_parameters(c, fn) != STATUS_OK) { *slot = old; return STATUS_ERROR; }
    }
    c->values_valid = 0;
    return STATUS_OK;
}

Status instance_set_real(Instance *c, const char *fn, const unsigned vr[], size_t n, const double values[])
{
    CHECK(c, fn, MODES_WRITABLE, ANY_INTERFACE);
    if (n == 0) return STATUS_OK;
    CHECK_NOT_NULL(c, fn, vr);
    CHECK_NOT_NULL(c, fn, values);
    for (size_t i = 0; i < n; i++) {
        if (check_vr(c, fn, vr[i], 0) != STATUS_OK) return STATUS_ERROR;
        if (set_value(c, fn, vr[i], values[i]) != STATUS_OK) return STATUS_ERROR;
    }
    return STATUS_OK;
}

Status instance_set_integer(Instance *c, const char *fn, const unsigned vr[], size_t n, const int values[])
{
    CHECK(c, fn, MODES_WRITABLE, ANY_INTERFACE);
    if (n == 0) return STATUS_OK;
    CHECK_NOT_NULL(c, fn, vr);
    CHECK_NOT_NULL(c, fn, values);
    for (size_t i = 0; i < n; i++) {
        if (check_vr(c, fn, vr[i], 1) != STATUS_OK) return STATUS_ERROR;
        if (set_value(c, fn, vr[i], (double)values[i]) != STATUS_OK) return STATUS_ERROR;
    }
    return STATUS_OK;
}

/* ------------------------------------------------------------ FMU state */

/* An FMU state as handed to the importer: the snapshot with the interface type of the instance it was taken
 * from (a Co-Simulation state cannot continue a Model Exchange instance: its mode is not one of that
 * interface's), and a tag that tells an FMU state of this FMU from another pointer. */
#define STORED_STATE_TAG 0x4c544353u /* "LTCS" */
typedef struct {
    uint32_t tag;
    InterfaceType type;
    Snapshot s;
} StoredState;

static StoredState *state_slot(Instance *c, void **state)
{
    StoredState *slot = (StoredState *)*state;
    if (!slot) {
        slot = (StoredState *)c->cb.allocate(1, sizeof(StoredState));
        if (slot) *state = slot;
    }
    if (slot) { slot->tag = STORED_STATE_TAG; slot->type = c->type; }
    return slot;
}

/* The stored state behind an importer's pointer, or NULL after logging why it cannot be used here. */
static const StoredState *stored_state(Instance *c, const char *fn, const void *state)
{
    const StoredState *st = (const StoredState *)state;
    if (st->tag != STORED_STATE_TAG) {
        instance_fail(c, fn, "not an FMU state of this FMU (give one from its fmi*GetFMUState)");
        return NULL;
    }
    if (st->type != c->type) {
        instance_fail(c, fn, "FMU state of the other interface type (Model Exchange vs Co-Simulation)");
        return NULL;
    }
    return st;
}

Status instance_get_state(Instance *c, const char *fn, void **state)
{
    CHECK(c, fn, MODES_WRITABLE, ANY_INTERFACE);
    CHECK_NOT_NULL(c, fn, state);
    StoredState *slot = state_slot(c, state);
    if (!slot) return instance_fail(c, fn, "out of memory");
    slot->s = c->s;
    instance_log(c, STATUS_OK, LOG_logEvents, "%s at t = %.17g", fn, c->s.time);
    return STATUS_OK;
}

Status instance_set_state(Instance *c, const char *fn, const void *state)
{
    CHECK(c, fn, MODES_LIVE, ANY_INTERFACE);
    CHECK_NOT_NULL(c, fn, state);
    const StoredState *st = stored_state(c, fn, state);
    if (!st) return STATUS_ERROR;
    c->s = st->s;
    c->values_valid = 0;
    instance_log(c, STATUS_OK, LOG_logEvents, "%s: restored t = %.17g", fn, c->s.time);
    return STATUS_OK;
}

Status instance_free_state(Instance *c, const char *fn, void **state)
{
    CHECK(c, fn, MODES_LIVE, ANY_INTERFACE);
    CHECK_NOT_NULL(c, fn, state);
    if (*state) c->cb.release(*state);
    *state = NULL;
    return STATUS_OK;
}

/* Serialized layout (native byte order), SERIALIZATION_VERSION 1:
 *   magic[8] | u32 version | u32 total size | u32 GUID hash | u32 n_real | u32 n_integer | u32 interface type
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

Status instance_serialized_size(Instance *c, const char *fn, const void *state, size_t *size)
{
    CHECK(c, fn, MODES_LIVE, ANY_INTERFACE);
    CHECK_NOT_NULL(c, fn, state);
    CHECK_NOT_NULL(c, fn, size);
    *size = SERIALIZED_SIZE;
    return STATUS_OK;
}

Status instance_serialize(Instance *c, const char *fn, const void *state, unsigned char buffer[], size_t size)
{
    CHECK(c, fn, MODES_LIVE, ANY_INTERFACE);
    CHECK_NOT_NULL(c, fn, state);
    CHECK_NOT_NULL(c, fn, buffer);
    if (size < SERIALIZED_SIZE) {
        char detail[160];
        snprintf(detail, sizeof detail, "buffer of %zu bytes is smaller than the serialized FMU state (%u bytes)",
                 size, (unsigned)SERIALIZED_SIZE);
        return instance_fail(c, fn, detail);
    }
    const StoredState *st = stored_state(c, fn, state);
    if (!st) return STATUS_ERROR;
    const Snapshot *s = &st->s;
    Writer w = {buffer, 0};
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
    return STATUS_OK;
}

Status instance_deserialize(Instance *c, const char *fn, const unsigned char buffer[], size_t size, void **state)
{
    char detail[300];
    CHECK(c, fn, MODES_LIVE, ANY_INTERFACE);
    CHECK_NOT_NULL(c, fn, buffer);
    CHECK_NOT_NULL(c, fn, state);
    if (size < 8 + 8 || memcmp(buffer, SERIALIZATION_MAGIC, 8) != 0)
        return instance_fail(c, fn, "not an LT-CAR FMU state (magic bytes missing)");
    Reader r = {buffer, 8};
    uint32_t u32[8];
    if (size < 8 + sizeof u32) return instance_fail(c, fn, "truncated FMU state (header incomplete)");
    take(&r, u32, sizeof u32);
    if (u32[0] != SERIALIZATION_VERSION) {
        snprintf(detail, sizeof detail, "FMU state of serialization version %u; this FMU reads version %u only",
                 (unsigned)u32[0], SERIALIZATION_VERSION);
        return instance_fail(c, fn, detail);
    }
    if (size != SERIALIZED_SIZE || u32[1] != SERIALIZED_SIZE) {
        snprintf(detail, sizeof detail, "truncated or padded FMU state: %zu bytes given, header says %u, expected %u",
                 size, (unsigned)u32[1], (unsigned)SERIALIZED_SIZE);
        return instance_fail(c, fn, detail);
    }
    if (u32[2] != guid_hash() || u32[3] != N_REAL_VARIABLES || u32[4] != N_INTEGER_VARIABLES)
        return instance_fail(c, fn, "FMU state written by an FMU with another model description (GUID or variables "
                                    "differ)");
    if (u32[5] != (uint32_t)c->type)
        return instance_fail(c, fn, "FMU state of the other interface type (Model Exchange vs Co-Simulation)");
    uint64_t checksum;
    memcpy(&checksum, buffer + SERIALIZED_SIZE - 8, 8);
    if (checksum != fnv1a(buffer, SERIALIZED_SIZE - 8))
        return instance_fail(c, fn, "FMU state is corrupted (checksum mismatch)");
    Snapshot s;
    memset(&s, 0, sizeof s);
    s.mode = (Mode)u32[6];
    if (!(s.mode & MODES_WRITABLE)) return instance_fail(c, fn, "FMU state holds an invalid instance mode");
    s.lifted_warned = (int)u32[7];
    take(&r, &s.time, 8);
    take(&r, s.real, sizeof s.real);
    for (int i = 0; i < N_INTEGER_VARIABLES; i++) { int32_t v; take(&r, &v, 4); s.integer[i] = (int)v; }
    take(&r, s.input_derivative, sizeof s.input_derivative);
    take(&r, &s.integrator.h, 8);
    uint64_t counters[3];
    take(&r, counters, sizeof counters);
    s.integrator.accepted = (unsigned long)counters[0];
    s.integrator.rejected = (unsigned long)counters[1];
    s.integrator.evaluations = (unsigned long)counters[2];
    /* The checksum catches corruption, not a crafted blob: check the payload as a set of the variables would. */
    if (!isfinite(s.time) || !isfinite(s.integrator.h) || s.integrator.h < 0.0)
        return instance_fail(c, fn, "FMU state holds a non-finite time or integrator step size");
    for (int i = 0; i < LTCAR_NU; i++)
        if (!isfinite(s.input_derivative[i]))
            return instance_fail(c, fn, "FMU state holds a non-finite input derivative");
    for (int vr = 0; vr < N_REAL_VARIABLES + N_INTEGER_VARIABLES; vr++) {
        const VariableInfo *info = &VARIABLE_INFO[vr];
        double v = vr < N_REAL_VARIABLES ? s.real[vr] : (double)s.integer[vr - FIRST_INTEGER_VR];
        int bounded = info->causality == CAUSALITY_PARAMETER || info->causality == CAUSALITY_INPUT;
        if (!isfinite(v) || (bounded && (v < info->min || v > info->max))) {
            snprintf(detail, sizeof detail, "FMU state holds an invalid value of %s (%g)", info->name, v);
            return instance_fail(c, fn, detail);
        }
    }
    CarParameters p;
    ltcar_parameters(s.real, s.integer, &p);
    if (ltcar_check_parameters(&p, c->message, sizeof c->message) != 0) {
        snprintf(detail, sizeof detail, "FMU state holds invalid parameters: %.200s", c->message);
        return instance_fail(c, fn, detail);
    }
    StoredState *slot = state_slot(c, state);
    if (!slot) return instance_fail(c, fn, "out of memory");
    slot->s = s;
    return STATUS_OK;
}

/* ------------------------------------------------- partial derivatives */

#define DERIVATIVE_MODES (MODE_INITIALIZATION | MODES_INITIALIZED | MODE_TERMINATED)

/* Adds seed to the tangent of known variable vr (a state or an input). */
static Status add_seed(Instance *c, const char *fn, size_t k, unsigned vr, double seed, double dy[LTCAR_NX],
                       double du[LTCAR_NU])
{
    char detail[200];
    int i = state_index(vr), j = input_index(vr);
    if (!isfinite(seed)) {
        snprintf(detail, sizeof detail, "seed %zu (of value reference %u) = %g is not a finite number", k, vr, seed);
        return instance_fail(c, fn, detail);
    }
    if (i >= 0) dy[i] += seed;
    else if (j >= 0) du[j] += seed;
    else {
        snprintf(detail, sizeof detail, "known value reference %u is not a continuous state or an input", vr);
        return instance_fail(c, fn, detail);
    }
    return STATUS_OK;
}

/* The seeds of repeated knowns add up; their sum must stay finite (the model checks everything it computes). */
static Status check_seed_sums(Instance *c, const char *fn, const double dy[LTCAR_NX], const double du[LTCAR_NU])
{
    char detail[200];
    for (int i = 0; i < LTCAR_NX + LTCAR_NU; i++) {
        double d = i < LTCAR_NX ? dy[i] : du[i - LTCAR_NX];
        if (!isfinite(d)) {
            ValueReference vr = i < LTCAR_NX ? STATE_VRS[i] : LTCAR_INPUT_VRS[i - LTCAR_NX];
            snprintf(detail, sizeof detail, "the seeds of %s add up to %g, not a finite number",
                     VARIABLE_INFO[vr].name, d);
            return instance_fail(c, fn, detail);
        }
    }
    return STATUS_OK;
}

/* The derivative of unknown vr in evaluation e with tangents (dy, du). */
static Status derivative_of(Instance *c, const char *fn, const CarEvaluation *e, const double dy[LTCAR_NX],
                            const double du[LTCAR_NU], unsigned vr, double *value)
{
    int i = state_index(vr), j = input_index(vr);
    if (ltcar_tangent(e, vr, value)) return STATUS_OK;
    if (i >= 0) { *value = dy[i]; return STATUS_OK; }
    if (j >= 0) { *value = du[j]; return STATUS_OK; }
    char detail[200];
    snprintf(detail, sizeof detail, "unknown value reference %u is not a state, derivative or output", vr);
    return instance_fail(c, fn, detail);
}

Status instance_directional_derivative(Instance *c, const char *fn, const unsigned unknowns[], size_t n_unknowns,
                                       const unsigned knowns[], size_t n_knowns, const double seed[],
                                       double sensitivity[])
{
    CHECK(c, fn, DERIVATIVE_MODES, ANY_INTERFACE);
    if (n_unknowns == 0) return STATUS_OK;
    CHECK_NOT_NULL(c, fn, unknowns);
    CHECK_NOT_NULL(c, fn, sensitivity);
    if (n_knowns > 0) { CHECK_NOT_NULL(c, fn, knowns); CHECK_NOT_NULL(c, fn, seed); }
    double dy[LTCAR_NX] = {0}, du[LTCAR_NU] = {0};
    for (size_t k = 0; k < n_knowns; k++)
        if (add_seed(c, fn, k, knowns[k], seed[k], dy, du) != STATUS_OK) return STATUS_ERROR;
    if (check_seed_sums(c, fn, dy, du) != STATUS_OK) return STATUS_ERROR;
    CarEvaluation e;
    if (evaluate_with_tangents(c, dy, du, &e) != LTCAR_OK) return report_model_failure(c, fn);
    for (size_t k = 0; k < n_unknowns; k++)
        if (derivative_of(c, fn, &e, dy, du, unknowns[k], &sensitivity[k]) != STATUS_OK) return STATUS_ERROR;
    return STATUS_OK;
}

/* sensitivity[j] = sum_i seed[i] J[i][j], column j of J from a forward derivative with a unit seed on known j. */
Status instance_adjoint_derivative(Instance *c, const char *fn, const unsigned unknowns[], size_t n_unknowns,
                                   const unsigned knowns[], size_t n_knowns, const double seed[],
                                   double sensitivity[])
{
    char detail[200];
    CHECK(c, fn, DERIVATIVE_MODES, ANY_INTERFACE);
    if (n_knowns == 0) return STATUS_OK;
    CHECK_NOT_NULL(c, fn, knowns);
    CHECK_NOT_NULL(c, fn, sensitivity);
    if (n_unknowns > 0) { CHECK_NOT_NULL(c, fn, unknowns); CHECK_NOT_NULL(c, fn, seed); }
    for (size_t i = 0; i < n_unknowns; i++) {
        if (!isfinite(seed[i])) {
            snprintf(detail, sizeof detail, "seed[%zu] = %g is not a finite number", i, seed[i]);
            return instance_fail(c, fn, detail);
        }
    }
    for (size_t j = 0; j < n_knowns; j++) {
        double sum = 0.0;
        if (n_unknowns > 0) {
            double dy[LTCAR_NX] = {0}, du[LTCAR_NU] = {0};
            if (add_seed(c, fn, 0, knowns[j], 1.0, dy, du) != STATUS_OK) return STATUS_ERROR;
            CarEvaluation e;
            if (evaluate_with_tangents(c, dy, du, &e) != LTCAR_OK) return report_model_failure(c, fn);
            for (size_t i = 0; i < n_unknowns; i++) {
                double column_i;
                if (derivative_of(c, fn, &e, dy, du, unknowns[i], &column_i) != STATUS_OK) return STATUS_ERROR;
                sum += seed[i] * column_i;
            }
        }
        sensitivity[j] = sum;
    }
    return STATUS_OK;
}

/* The checks shared by the explicit-point derivative entry points (second and vector derivatives). */

/* Every unknown must be a state, an input, a derivative or an output; else logged, STATUS_ERROR. */
static Status check_unknowns(Instance *c, const char *fn, const unsigned vUnknown_ref[], size_t nUnknown)
{
    char detail[200];
    for (size_t k = 0; k < nUnknown; k++) {
        const unsigned vr = vUnknown_ref[k];
        if (!ltcar_is_computed(vr) && state_index(vr) < 0 && input_index(vr) < 0) {
            snprintf(detail, sizeof detail, "unknown value reference %u is not a state, derivative or output",
                     (unsigned)vr);
            return instance_fail(c, fn, detail);
        }
    }
    return STATUS_OK;
}

/* Known k of the point: a continuous state or an input, given once (marked in given[]), its value finite
 * and inside the variable's [min, max]. Returns its slot (state index, or LTCAR_NX + input index), or -1
 * after logging the refusal (the instance is then in its error state). */
static int known_slot(Instance *c, const char *fn, const unsigned vKnown_ref[], const double vKnown[], size_t k,
                      int given[LTCAR_NX + LTCAR_NU])
{
    char detail[300];
    const unsigned vr = vKnown_ref[k];
    const int i = state_index(vr), j = input_index(vr);
    if (i < 0 && j < 0) {
        snprintf(detail, sizeof detail, "known value reference %u is not a continuous state or an input", (unsigned)vr);
        instance_fail(c, fn, detail);
        return -1;
    }
    const int slot = i >= 0 ? i : LTCAR_NX + j;
    const VariableInfo *info = &VARIABLE_INFO[vr];
    if (given[slot]) {
        snprintf(detail, sizeof detail, "known %s is given twice (vKnown_ref[%zu])", info->name, k);
        instance_fail(c, fn, detail);
        return -1;
    }
    given[slot] = 1;
    if (!isfinite(vKnown[k])) {
        snprintf(detail, sizeof detail, "known %s = %g is not a finite number", info->name, vKnown[k]);
        instance_fail(c, fn, detail);
        return -1;
    }
    if (vKnown[k] < info->min || vKnown[k] > info->max) {
        snprintf(detail, sizeof detail, "known %s = %.17g is outside its range [%g, %g]", info->name, vKnown[k],
                 info->min, info->max);
        instance_fail(c, fn, detail);
        return -1;
    }
    return slot;
}

/* ===================================================================================================
 * BEGIN second directional derivatives (ltcar_fmi2GetSecondDirectionalDerivative, an LT-CAR extension
 * beside the FMI functions; docs/model.md, "Second derivatives"). Uses only the helpers above (CHECK,
 * instance_fail, state_index, input_index, current_state_and_input, report_model_failure), the field
 * accessors of ltcar_variables.c and ltcar_evaluate_second_order(_windowed). The parameters keep the
 * names of the exported FMI 2.0 function (fmi2Functions.c), which its messages use.
 * =================================================================================================== */

/* The index of the first value of x[0..n) that is not finite, or n (all finite: x * 0 is 0 for a finite x and
 * NaN otherwise, so one sum checks them all). */
static size_t first_not_finite(const double *x, size_t n)
{
    double t[4] = {0.0, 0.0, 0.0, 0.0}; /* four independent sums, not one long chain */
    size_t i = 0;
    for (; i + 4 <= n; i += 4)
        for (int j = 0; j < 4; j++) t[j] += x[i + j] * 0.0;
    for (; i < n; i++) t[0] += x[i] * 0.0;
    if (t[0] + t[1] + t[2] + t[3] == 0.0) return n;
    for (i = 0; i < n; i++)
        if (!isfinite(x[i])) return i;
    return n;
}

/* 1 if the unknowns are state derivatives (or states and inputs) alone: the model can skip its outputs */
static int only_state_derivatives(const unsigned vUnknown_ref[], size_t nUnknown)
{
    for (size_t k = 0; k < nUnknown; k++) {
        const unsigned vr = vUnknown_ref[k];
        int is_derivative = 0;
        for (int i = 0; i < LTCAR_NX; i++) is_derivative |= (unsigned)DERIVATIVE_VRS[i] == vr;
        if (!is_derivative && ltcar_is_computed(vr)) return 0;
    }
    return 1;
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
 * instance_directional_derivative (STATUS_ERROR, the instance enters its error state): wrong mode, NULL
 * arrays, a known that is not a state or input (or given twice), a point value or seed that is not
 * finite or out of range, nSeeds > 9, the model's own refusals (below v_min, singular extended mass
 * matrix, non-finite), and a non-finite result. */
Status instance_second_directional_derivative(Instance *c, const char *fn, const unsigned vKnown_ref[], size_t nKnown,
                                              const double vKnown[], size_t nSeeds, const double dvKnown[],
                                              const double d2vKnown[], const unsigned vUnknown_ref[],
                                              size_t nUnknown, double vUnknown[], double dvUnknown[],
                                              double d2vUnknown[])
{
    char detail[300];
    CHECK(c, fn, DERIVATIVE_MODES, ANY_INTERFACE);
    if (nSeeds > AD2_N) {
        snprintf(detail, sizeof detail, "nSeeds = %zu: at most %d seed directions", nSeeds, AD2_N);
        return instance_fail(c, fn, detail);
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
    if (check_unknowns(c, fn, vUnknown_ref, nUnknown) != STATUS_OK) return STATUS_ERROR;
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
        const int slot = known_slot(c, fn, vKnown_ref, vKnown, k, given);
        if (slot < 0) return STATUS_ERROR;
        const VariableInfo *info = &VARIABLE_INFO[vKnown_ref[k]];
        double *g = seed_g[slot], *h = seed_h[slot];
        for (size_t a = 0; a < K; a++) {
            g[a] = dvKnown[k * K + a];
            if (!isfinite(g[a])) {
                snprintf(detail, sizeof detail, "first-order seed dvKnown[%zu] (%s, direction %zu) is not finite",
                         k * K + a, info->name, a);
                return instance_fail(c, fn, detail);
            }
        }
        for (size_t q = 0; q < P && d2vKnown; q++) {
            h[q] = d2vKnown[k * P + q];
            if (!isfinite(h[q])) {
                snprintf(detail, sizeof detail, "second-order seed d2vKnown[%zu] (%s) is not finite", k * P + q,
                         info->name);
                return instance_fail(c, fn, detail);
            }
        }
        value[slot] = vKnown[k];
        /* without second-order seeds (NULL: zero) the seeds' second derivatives are not looked at */
        if (ad2w_seeded(vKnown[k], (int)K, g, d2vKnown ? h : NULL,
                        slot < LTCAR_NX ? &state_w[slot] : &input_w[slot - LTCAR_NX]))
            fits = 0;
    }
    CarParameters p;
    CarEvaluation2w ew;
    ltcar_parameters(c->s.real, c->s.integer, &p);
    p.derivatives_only = only_state_derivatives(vUnknown_ref, nUnknown);
    /* the windowed numbers where every result fits their window (unit seeds, the usual case) */
    int full = !fits;
    if (K > 0) { /* the derivatives not stored in a result are zero */
        memset(dvUnknown, 0, sizeof(double) * nUnknown * K);
        memset(d2vUnknown, 0, sizeof(double) * nUnknown * P);
    }
    if (fits) {
        if (ltcar_evaluate_second_order_windowed(&p, state_w, input_w, &ew, c->message, sizeof c->message) != LTCAR_OK)
            return report_model_failure(c, fn);
        for (size_t k = 0; k < nUnknown && !full; k++) {
            const ad2w *rw = ltcar_field2w(&ew, vUnknown_ref[k]);
            if (rw && ad2w_overflowed(rw)) full = 1;
        }
    }
    if (full) { /* the full numbers: evaluated again, the results taken from there */
        ad2 state[LTCAR_NX], input[LTCAR_NU];
        CarEvaluation2 e;
        for (int i = 0; i < LTCAR_NX + LTCAR_NU; i++) {
            ad2 *z = i < LTCAR_NX ? &state[i] : &input[i - LTCAR_NX];
            if (given[i]) ad2_seeded(value[i], (int)K, seed_g[i], d2vKnown ? seed_h[i] : NULL, z);
            else *z = ad2_const(value[i]);
        }
        if (ltcar_evaluate_second_order(&p, state, input, &e, c->message, sizeof c->message) != LTCAR_OK)
            return report_model_failure(c, fn);
        for (size_t k = 0; k < nUnknown; k++) {
            const unsigned vr = vUnknown_ref[k];
            const int i = state_index(vr), j = input_index(vr);
            const ad2 *r = ltcar_field2(&e, vr) ? ltcar_field2(&e, vr) : i >= 0 ? &state[i] : &input[j];
            vUnknown[k] = ad2_value(r);
            if (K > 0) ad2_derivatives_into_zeros(r, (int)K, dvUnknown + k * K, d2vUnknown + k * P);
        }
    } else {
        for (size_t k = 0; k < nUnknown; k++) {
            const unsigned vr = vUnknown_ref[k];
            const int i = state_index(vr), j = input_index(vr);
            const ad2w *r = ltcar_field2w(&ew, vr) ? ltcar_field2w(&ew, vr)
                          : i >= 0 ? &state_w[i] : &input_w[j];
            vUnknown[k] = ad2w_value(r);
            if (K > 0) ad2w_derivatives_into_zeros(r, (int)K, dvUnknown + k * K, d2vUnknown + k * P);
        }
    }
    const int all_finite = first_not_finite(vUnknown, nUnknown) == nUnknown
                           && (K == 0 || (first_not_finite(dvUnknown, nUnknown * K) == nUnknown * K
                                          && first_not_finite(d2vUnknown, nUnknown * P) == nUnknown * P));
    for (size_t k = 0; k < nUnknown && !all_finite; k++) {
        int finite = isfinite(vUnknown[k]);
        for (size_t q = 0; q < K && finite; q++) finite = isfinite(dvUnknown[k * K + q]);
        for (size_t q = 0; q < P && finite; q++) finite = isfinite(d2vUnknown[k * P + q]);
        if (!finite) {
            snprintf(detail, sizeof detail, "the value or a derivative of %s is not finite (value %g): "
                     "seeds too large or the point outside the model's numeric range",
                     VARIABLE_INFO[vUnknown_ref[k]].name, vUnknown[k]);
            return instance_fail(c, fn, detail);
        }
    }
    return STATUS_OK;
}

/* ===================================================================================================
 * END second directional derivatives
 * =================================================================================================== */

/* ===================================================================================================
 * BEGIN vector directional derivatives with parameter seeds (ltcar_fmi2GetVectorDirectionalDerivative,
 * an LT-CAR extension beside the FMI functions; docs/model.md, "Parameter derivatives"). Uses the same
 * helpers as the second derivatives above, the field accessors of ltcar_variables.c and
 * ltcar_evaluate_vector.
 * =================================================================================================== */


/* First derivatives along K seed directions at once, at an explicit point, where a direction may move
 * parameters as well as states and inputs:
 *
 *   vKnown_ref[nKnown], vKnown[nKnown]   states and/or inputs and their values at the point (the others
 *                                        keep the instance's current values); each at most once, finite
 *                                        and inside the variable's [min, max]
 *   nSeeds = K (0..ADV_N)                number of seed directions p_0..p_{K-1}
 *   dvKnown[k * K + a]                   d known_k / d p_a
 *   vParameter_ref[nParameter]           parameters the equations use (m ... r_by2_rear), each at most
 *                                        once; their values are the instance's current ones
 *   dvParameter[k * K + a]               d parameter_k / d p_a
 *   vUnknown_ref[nUnknown]               derivatives (der(x) ...), outputs, states or inputs
 *   vUnknown[k], dvUnknown[k * K + a]    value and derivative of unknown k along p_a: f_z dz/dp_a +
 *                                        f_theta dtheta/dp_a (exact, by vector forward AD: one evaluation
 *                                        of the model for all K directions)
 *
 * The instance's states, inputs and values are not changed. Refusals (STATUS_ERROR, logged, the
 * instance enters its error state): wrong mode, NULL arrays, nSeeds > ADV_N, a known that is not a
 * state or input (or given twice), a parameter reference that is not a parameter of the equations (or
 * given twice), a point value or seed that is not finite or out of range, the model's own refusals
 * (below v_min, singular extended mass matrix, non-finite), and a non-finite result. */
Status instance_vector_directional_derivative(Instance *c, const char *fn, const unsigned vKnown_ref[],
                                              size_t nKnown, const double vKnown[], size_t nSeeds,
                                              const double dvKnown[], const unsigned vParameter_ref[],
                                              size_t nParameter, const double dvParameter[],
                                              const unsigned vUnknown_ref[], size_t nUnknown, double vUnknown[],
                                              double dvUnknown[])
{
    char detail[300];
    CHECK(c, fn, DERIVATIVE_MODES, ANY_INTERFACE);
    if (nSeeds > ADV_N) {
        snprintf(detail, sizeof detail, "nSeeds = %zu: at most %d seed directions", nSeeds, ADV_N);
        return instance_fail(c, fn, detail);
    }
    const size_t K = nSeeds;
    if (nKnown > 0) {
        CHECK_NOT_NULL(c, fn, vKnown_ref);
        CHECK_NOT_NULL(c, fn, vKnown);
        if (K > 0) CHECK_NOT_NULL(c, fn, dvKnown);
    }
    if (nParameter > 0) {
        CHECK_NOT_NULL(c, fn, vParameter_ref);
        if (K > 0) CHECK_NOT_NULL(c, fn, dvParameter);
    }
    if (nUnknown > 0) {
        CHECK_NOT_NULL(c, fn, vUnknown_ref);
        CHECK_NOT_NULL(c, fn, vUnknown);
        if (K > 0) CHECK_NOT_NULL(c, fn, dvUnknown);
    }
    if (check_unknowns(c, fn, vUnknown_ref, nUnknown) != STATUS_OK) return STATUS_ERROR;
    double y[LTCAR_NX], u[LTCAR_NU];
    current_state_and_input(c, y, u);
    adv z[LTCAR_NX + LTCAR_NU]; /* states, then inputs */
    for (int i = 0; i < LTCAR_NX; i++) z[i] = adv_const(y[i]);
    for (int i = 0; i < LTCAR_NU; i++) z[LTCAR_NX + i] = adv_const(u[i]);
    int given[LTCAR_NX + LTCAR_NU] = {0};
    for (size_t k = 0; k < nKnown; k++) {
        const int slot = known_slot(c, fn, vKnown_ref, vKnown, k, given);
        if (slot < 0) return STATUS_ERROR;
        z[slot].v = vKnown[k];
        for (size_t a = 0; a < K; a++) z[slot].d[a] = dvKnown[k * K + a];
    }
    const size_t bad_seed = first_not_finite(dvKnown, nKnown * K);
    if (bad_seed < nKnown * K) {
        snprintf(detail, sizeof detail, "seed dvKnown[%zu] (%s, direction %zu) is not finite", bad_seed,
                 VARIABLE_INFO[vKnown_ref[bad_seed / K]].name, bad_seed % K);
        return instance_fail(c, fn, detail);
    }
    CarParameters p;
    CarParametersV pv;
    ltcar_parameters(c->s.real, c->s.integer, &p);
    ltcar_parameters_vector(&p, &pv);
    for (size_t k = 0; k < nParameter; k++) {
        const unsigned vr = vParameter_ref[k];
        adv *q = ltcar_parameter_field_v(&pv, vr);
        if (!q) {
            if (vr < N_REAL_VARIABLES + N_INTEGER_VARIABLES)
                snprintf(detail, sizeof detail, "vParameter_ref[%zu] = %u (%s) is not a parameter of the model's "
                         "equations (m ... r_by2_rear): no derivative with respect to it", k, (unsigned)vr,
                         VARIABLE_INFO[vr].name);
            else
                snprintf(detail, sizeof detail, "vParameter_ref[%zu] = %u is not a value reference of this FMU", k,
                         (unsigned)vr);
            return instance_fail(c, fn, detail);
        }
        for (size_t j = 0; j < k; j++)
            if (vParameter_ref[j] == vr) {
                snprintf(detail, sizeof detail, "parameter %s is given twice (vParameter_ref[%zu])",
                         VARIABLE_INFO[vr].name, k);
                return instance_fail(c, fn, detail);
            }
        for (size_t a = 0; a < K; a++) q->d[a] = dvParameter[k * K + a];
    }
    const size_t bad_parameter_seed = first_not_finite(dvParameter, nParameter * K);
    if (bad_parameter_seed < nParameter * K) {
        snprintf(detail, sizeof detail, "seed dvParameter[%zu] (%s, direction %zu) is not finite", bad_parameter_seed,
                 VARIABLE_INFO[vParameter_ref[bad_parameter_seed / K]].name, bad_parameter_seed % K);
        return instance_fail(c, fn, detail);
    }
    pv.derivatives_only = only_state_derivatives(vUnknown_ref, nUnknown);
    CarEvaluationV e;
    if (ltcar_evaluate_vector(&pv, z, z + LTCAR_NX, &e, c->message, sizeof c->message) != LTCAR_OK)
        return report_model_failure(c, fn);
    for (size_t k = 0; k < nUnknown; k++) {
        const unsigned vr = vUnknown_ref[k];
        const int i = state_index(vr), j = input_index(vr);
        const adv *r = ltcar_field_v(&e, vr) ? ltcar_field_v(&e, vr) : i >= 0 ? &z[i] : &z[LTCAR_NX + j];
        vUnknown[k] = r->v;
        for (size_t a = 0; a < K; a++) dvUnknown[k * K + a] = r->d[a];
    }
    return STATUS_OK;
}

/* ===================================================================================================
 * END vector directional derivatives
 * =================================================================================================== */

/* ------------------------------------------------------- Model Exchange */

Status instance_enter_event_mode(Instance *c, const char *fn)
{
    CHECK(c, fn, MODE_EVENT | MODE_CONTINUOUS_TIME, INTERFACE_MODEL_EXCHANGE);
    c->s.mode = MODE_EVENT;
    return STATUS_OK;
}

Status instance_update_discrete_states(Instance *c, const char *fn)
{
    CHECK(c, fn, MODE_EVENT, INTERFACE_MODEL_EXCHANGE);
    return STATUS_OK;
}

Status instance_enter_continuous_time_mode(Instance *c, const char *fn)
{
    CHECK(c, fn, MODE_EVENT, INTERFACE_MODEL_EXCHANGE);
    c->s.mode = MODE_CONTINUOUS_TIME;
    return STATUS_OK;
}

Status instance_completed_integrator_step(Instance *c, const char *fn)
{
    CHECK(c, fn, MODE_CONTINUOUS_TIME, INTERFACE_MODEL_EXCHANGE);
    return STATUS_OK;
}

Status instance_set_time(Instance *c, const char *fn, double time)
{
    CHECK(c, fn, MODE_EVENT | MODE_CONTINUOUS_TIME, INTERFACE_MODEL_EXCHANGE);
    if (!isfinite(time)) return instance_fail(c, fn, "time must be finite");
    c->s.time = time;
    return STATUS_OK;
}

static Status check_nx(Instance *c, const char *fn, size_t nx)
{
    if (nx == N_STATES) return STATUS_OK;
    char detail[120];
    snprintf(detail, sizeof detail, "nx = %zu, the model has %d continuous states", nx, N_STATES);
    return instance_fail(c, fn, detail);
}

Status instance_set_continuous_states(Instance *c, const char *fn, const double x[], size_t nx)
{
    char detail[200];
    CHECK(c, fn, MODE_EVENT | MODE_CONTINUOUS_TIME, INTERFACE_MODEL_EXCHANGE);
    CHECK_NOT_NULL(c, fn, x);
    if (check_nx(c, fn, nx) != STATUS_OK) return STATUS_ERROR;
    for (size_t i = 0; i < nx; i++) {
        if (!isfinite(x[i])) {
            snprintf(detail, sizeof detail, "state %s = %g is not a finite number", VARIABLE_INFO[STATE_VRS[i]].name,
                     x[i]);
            return instance_fail(c, fn, detail);
        }
    }
    for (size_t i = 0; i < nx; i++) c->s.real[STATE_VRS[i]] = x[i];
    c->values_valid = 0;
    return STATUS_OK;
}

#define ME_READ_MODES (MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED)

Status instance_get_derivatives(Instance *c, const char *fn, double dx[], size_t nx)
{
    CHECK(c, fn, ME_READ_MODES, INTERFACE_MODEL_EXCHANGE);
    CHECK_NOT_NULL(c, fn, dx);
    if (check_nx(c, fn, nx) != STATUS_OK) return STATUS_ERROR;
    if (update_values(c, fn) != STATUS_OK) return STATUS_ERROR;
    for (size_t i = 0; i < nx; i++) dx[i] = c->s.real[DERIVATIVE_VRS[i]];
    return STATUS_OK;
}

Status instance_get_event_indicators(Instance *c, const char *fn, size_t ni)
{
    CHECK(c, fn, ME_READ_MODES, INTERFACE_MODEL_EXCHANGE);
    if (ni != 0) return instance_fail(c, fn, "the model has no event indicators (ni must be 0)");
    return STATUS_OK;
}

Status instance_get_continuous_states(Instance *c, const char *fn, double x[], size_t nx)
{
    CHECK(c, fn, ME_READ_MODES, INTERFACE_MODEL_EXCHANGE);
    CHECK_NOT_NULL(c, fn, x);
    if (check_nx(c, fn, nx) != STATUS_OK) return STATUS_ERROR;
    for (size_t i = 0; i < nx; i++) x[i] = c->s.real[STATE_VRS[i]];
    return STATUS_OK;
}

Status instance_get_nominals(Instance *c, const char *fn, double nominals[], size_t nx, const double *declared)
{
    CHECK(c, fn, MODE_INSTANTIATED | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED, INTERFACE_MODEL_EXCHANGE);
    CHECK_NOT_NULL(c, fn, nominals);
    if (check_nx(c, fn, nx) != STATUS_OK) return STATUS_ERROR;
    for (size_t i = 0; i < nx; i++) nominals[i] = declared ? declared[i] : 1.0;
    return STATUS_OK;
}

/* ---------------------------------------------------------- Co-Simulation */

Status instance_set_input_derivatives(Instance *c, const char *fn, const unsigned vr[], size_t n, const int order[],
                                      const double values[])
{
    char detail[200];
    CHECK(c, fn, MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE, INTERFACE_CO_SIMULATION);
    if (n == 0) return STATUS_OK;
    CHECK_NOT_NULL(c, fn, vr);
    CHECK_NOT_NULL(c, fn, order);
    CHECK_NOT_NULL(c, fn, values);
    for (size_t i = 0; i < n; i++) {
        int j = input_index(vr[i]);
        if (j < 0) {
            snprintf(detail, sizeof detail, "value reference %u is not a real input", vr[i]);
            return instance_fail(c, fn, detail);
        }
        if (order[i] != 1) {
            snprintf(detail, sizeof detail, "derivative order %d of %s: only order 1 is supported", order[i],
                     VARIABLE_INFO[vr[i]].name);
            return instance_fail(c, fn, detail);
        }
        if (!isfinite(values[i])) {
            snprintf(detail, sizeof detail, "derivative of %s = %g is not a finite number", VARIABLE_INFO[vr[i]].name,
                     values[i]);
            return instance_fail(c, fn, detail);
        }
    }
    for (size_t i = 0; i < n; i++) c->s.input_derivative[input_index(vr[i])] = values[i];
    return STATUS_OK;
}

Status instance_get_output_derivatives(Instance *c, const char *fn, size_t n)
{
    CHECK(c, fn, MODES_CS_STATUS, INTERFACE_CO_SIMULATION);
    if (n == 0) return STATUS_OK;
    return instance_fail(c, fn, "output derivatives are not provided (maxOutputDerivativeOrder = 0)");
}

typedef struct {
    Instance *c;
    double t_communication;
    double u[LTCAR_NU];
    CarParameters p;
} StepContext;

static int step_right_hand_side(void *context, double t, const double y[INTEGRATOR_N], double dy[INTEGRATOR_N])
{
    StepContext *sc = (StepContext *)context;
    double input[LTCAR_NU];
    CarValues e;
    for (int i = 0; i < LTCAR_NU; i++)
        input[i] = sc->u[i] + sc->c->s.input_derivative[i] * (t - sc->t_communication);
    if (ltcar_evaluate_values(&sc->p, y, input, &e, sc->c->message, sizeof sc->c->message) != LTCAR_OK) return 1;
    for (int i = 0; i < LTCAR_NX; i++) dy[i] = e.der[i];
    return 0;
}

Status instance_do_step(Instance *c, const char *fn, double current_communication_point,
                        double communication_step_size)
{
    char detail[MESSAGE_BUFFER_SIZE];
    CHECK(c, fn, MODE_STEP_COMPLETE, INTERFACE_CO_SIMULATION);
    const double t0 = current_communication_point, h = communication_step_size;
    if (!isfinite(t0) || !isfinite(h) || !(h > 0.0)) {
        snprintf(detail, sizeof detail, "communicationStepSize = %g must be positive and finite, "
                 "currentCommunicationPoint = %g finite", h, t0);
        return instance_fail(c, fn, detail);
    }
    if (fabs(t0 - c->s.time) > 1e-9 * fmax(1.0, fabs(c->s.time))) {
        snprintf(detail, sizeof detail, "currentCommunicationPoint = %.17g differs from the FMU's time %.17g", t0,
                 c->s.time);
        return instance_fail(c, fn, detail);
    }
    double t_end = t0 + h;
    if (c->stop_time_defined && t_end > c->stop_time * (1.0 + 1e-12) + 1e-12) {
        snprintf(detail, sizeof detail, "step to t = %.17g goes past the stopTime %.17g of the experiment", t_end,
                 c->stop_time);
        return instance_fail(c, fn, detail);
    }
    StepContext sc;
    sc.c = c;
    sc.t_communication = t0;
    ltcar_parameters(c->s.real, c->s.integer, &sc.p);
    double y[LTCAR_NX], rel_tol, max_step, t_reached, u_end[LTCAR_NU];
    current_state_and_input(c, y, sc.u);
    /* inputs extrapolated by their derivatives (fmi2SetRealInputDerivatives) stay inside their ranges over the
     * step (they are linear in t: the end is the extreme) */
    for (int i = 0; i < LTCAR_NU; i++) {
        const VariableInfo *info = &VARIABLE_INFO[LTCAR_INPUT_VRS[i]];
        u_end[i] = sc.u[i] + c->s.input_derivative[i] * h;
        if (!(u_end[i] >= info->min && u_end[i] <= info->max)) {
            snprintf(detail, sizeof detail, "input %s = %g extrapolated by its derivative %g reaches %g at the step's "
                     "end t = %.17g, outside its range [%g, %g]", info->name, sc.u[i], c->s.input_derivative[i],
                     u_end[i], t_end, info->min, info->max);
            return instance_fail(c, fn, detail);
        }
    }
    ltcar_step_settings(c->s.real, &rel_tol, &max_step);
    IntegratorResult res = dopri5_advance(step_right_hand_side, &sc, t0, t_end, y, rel_tol, max_step,
                                          &c->s.integrator, &t_reached);
    if (res != INTEGRATOR_OK) {
        if (res == INTEGRATOR_MODEL_FAILED)
            snprintf(detail, sizeof detail, "model evaluation failed at t = %.17g: %.900s", t_reached, c->message);
        else
            snprintf(detail, sizeof detail, "integrator step size underflow (steps below round-off, or more than "
                     "10^5 steps per second of simulated time) at t = %.17g: the model is too stiff or not smooth "
                     "here", t_reached);
        return instance_fail(c, fn, detail);
    }
    for (int i = 0; i < LTCAR_NX; i++) c->s.real[STATE_VRS[i]] = y[i];
    /* the inputs hold the extrapolated signal's value at the step's end, so that the outputs computed from the
     * states at t_end use the inputs of t_end (and the next step starts where this one's input ended) */
    for (int i = 0; i < LTCAR_NU; i++) {
        c->s.real[LTCAR_INPUT_VRS[i]] = u_end[i];
        c->s.input_derivative[i] = 0.0;
    }
    c->s.time = t_end;
    c->values_valid = 0;
    return STATUS_OK;
}

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif
