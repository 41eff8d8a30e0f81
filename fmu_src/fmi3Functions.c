/* FMI 3.0 Model Exchange and Co-Simulation front end of the LT-CAR FMU.
 *
 * Each fmi3 function maps its arguments onto the version-neutral instance
 * core (instance.h), which checks the call against the state machine,
 * validates every value and logs every refusal under the name of the fmi3
 * function. What is FMI 3.0 specific lives here:
 *
 *   - the instance environment and logMessage callback; memory from calloc/free;
 *   - the independent variable `time` has a value reference of its own
 *     (FMI3_TIME_VR, generated from modelDescription.xml): fmi3GetFloat64
 *     returns the instance's time, fmi3SetFloat64 refuses it;
 *   - Enumerations are Int64 in FMI 3.0 (the core stores int);
 *   - array sizes (nValues, nSeed, nSensitivity) must match, all variables being scalars;
 *   - fmi3GetNominalsOfContinuousStates returns the nominals that the
 *     generated FMI 3.0 modelDescription.xml declares;
 *   - every other fmi3 function (other variable types, clocks, intervals,
 *     configuration mode, scheduled execution, ...) returns fmi3Error with a
 *     logged message when asked about any variable, fmi3OK for zero-length
 *     calls.
 *
 * Built with hidden visibility, the binary exports the fmi3 functions only.
 */
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi3Functions.h"
#include "fmi3_variables.h"
#include "instance.h"

/* Everything defined from here on is internal to the FMU binary (hidden), whatever flags an importer rebuilds
   the sources with; only the functions declared with FMI2_Export / FMI3_Export (default visibility) are
   exported. The system headers stay above this line. */
#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif

_Static_assert(FMI3_N_STATES == N_STATES, "FMI 3.0 and FMI 2.0 descriptions must have the same states");
_Static_assert(sizeof(fmi3ValueReference) == sizeof(unsigned), "value references are unsigned int");
_Static_assert(sizeof(fmi3Float64) == sizeof(double), "fmi3Float64 is double");
_Static_assert((int)fmi3OK == STATUS_OK && (int)fmi3Warning == STATUS_WARNING && (int)fmi3Discard == STATUS_DISCARD &&
               (int)fmi3Error == STATUS_ERROR && (int)fmi3Fatal == STATUS_FATAL, "status codes");

/* An FMI 3.0 instance: the core instance and the importer's logger. */
typedef struct {
    Instance core; /* first member */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Fmi3Instance;

static void log_to_fmi3(void *env, const char *instance_name, Status status, const char *category,
                        const char *message)
{
    const Fmi3Instance *w = (const Fmi3Instance *)env;
    (void)instance_name;
    if (w->log) w->log(w->env, (fmi3Status)status, category, message);
}

static void *allocate_zeroed(size_t n, size_t size) { return calloc(n, size); }

#define S(call) ((fmi3Status)(call))
#define BEGIN(name)                                                  \
    Instance *c = instance ? &((Fmi3Instance *)instance)->core : NULL; \
    const char *fn = (name);                                         \
    if (!c) return fmi3Error

#define VR(p) ((const unsigned *)(p))

/* Describes value reference vr for a message: its name and FMI 3.0 type. */
static void describe(fmi3ValueReference vr, char *buf, size_t n)
{
    if (vr == FMI3_TIME_VR)
        snprintf(buf, n, "value reference %u (time) is a Float64 variable", (unsigned)vr);
    else if (vr < N_REAL_VARIABLES)
        snprintf(buf, n, "value reference %u (%s) is a Float64 variable", (unsigned)vr, VARIABLE_INFO[vr].name);
    else if (vr >= FIRST_INTEGER_VR && vr < FIRST_INTEGER_VR + N_INTEGER_VARIABLES)
        snprintf(buf, n, "value reference %u (%s) is an Enumeration (Int64) variable", (unsigned)vr,
                 VARIABLE_INFO[vr].name);
    else
        snprintf(buf, n, "value reference %u is unknown", (unsigned)vr);
}

/* All variables of this FMU are scalars: nValues must equal nValueReferences. */
static int counts_ok(Instance *c, const char *fn, size_t nvr, size_t nValues)
{
    char detail[160];
    if (nvr == nValues) return 1;
    snprintf(detail, sizeof detail, "nValues = %zu, but the %zu value references name scalar variables (nValues "
             "must be %zu)", nValues, nvr, nvr);
    instance_fail(c, fn, detail);
    return 0;
}

/* Getters/setters of types this FMU has no variables of. */
static fmi3Status no_variables(Instance *c, const char *fn, const char *type, const fmi3ValueReference vr[],
                               size_t nvr, int setter)
{
    char what[200], detail[300];
    if (!instance_allowed(c, fn, setter ? MODES_WRITABLE : MODES_READABLE, ANY_INTERFACE)) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    if (!vr) return S(instance_fail(c, fn, "argument valueReferences must not be NULL"));
    describe(vr[0], what, sizeof what);
    snprintf(detail, sizeof detail, "this FMU has no %s variables: %s", type, what);
    return S(instance_fail(c, fn, detail));
}

/* -------------------------------------------------------- common functions */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    BEGIN("fmi3SetDebugLogging");
    return S(instance_set_debug_logging(c, fn, loggingOn ? 1 : 0, nCategories, categories));
}

static fmi3Instance instantiate(const char *fn, InterfaceType type, fmi3String instanceName,
                                fmi3String instantiationToken, fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                fmi3LogMessageCallback log)
{
    for (int i = 0; i < N_STATES; i++) {
        if (FMI3_STATE_VRS[i] != (unsigned)STATE_VRS[i]) {
            if (log) log(env, fmi3Fatal, "logStatusFatal", "FMI 3.0 and FMI 2.0 state vectors differ: rebuild the FMU");
            return NULL;
        }
    }
    Fmi3Instance *w = (Fmi3Instance *)calloc(1, sizeof *w);
    if (!w) {
        if (log) log(env, fmi3Error, "logStatusError", "out of memory");
        return NULL;
    }
    w->env = env;
    w->log = log;
    static const InstanceWords words = {"Step Mode", "instantiationToken", "valueReferences", "FMUState", "Float64",
                                        "Int64"};
    InstanceCallbacks cb = {log_to_fmi3, w, allocate_zeroed, free, "error (call fmi3Reset or fmi3SetFMUState)",
                            &words};
    if (instance_init(&w->core, &cb, fn, instanceName, (int)type, instantiationToken, loggingOn ? 1 : 0) != 0) {
        free(w);
        return NULL;
    }
    return w;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)resourcePath; (void)visible;
    return instantiate("fmi3InstantiateModelExchange", INTERFACE_MODEL_EXCHANGE, instanceName, instantiationToken,
                       loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)resourcePath; (void)visible;
    (void)earlyReturnAllowed; /* fmi3DoStep never returns early */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate; /* providesIntermediateUpdate = false: never called */
    if (eventModeUsed) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: eventModeUsed = true, but this FMU has no event mode "
                       "(hasEventMode = false)");
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: requiredIntermediateVariables given, but this FMU provides no "
                       "intermediate update (providesIntermediateUpdate = false)");
        return NULL;
    }
    return instantiate("fmi3InstantiateCoSimulation", INTERFACE_CO_SIMULATION, instanceName, instantiationToken,
                       loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU supports Model Exchange and Co-Simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    if (!instance) return;
    instance_release(&((Fmi3Instance *)instance)->core);
    free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    BEGIN("fmi3EnterInitializationMode");
    (void)toleranceDefined; /* the Co-Simulation tolerance is the parameter cs_rel_tol */
    (void)tolerance;
    if (instance_setup_experiment(c, fn, startTime, stopTimeDefined ? 1 : 0, stopTime) != STATUS_OK) return fmi3Error;
    return S(instance_enter_initialization_mode(c, fn));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    BEGIN("fmi3ExitInitializationMode");
    return S(instance_exit_initialization_mode(c, fn));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    BEGIN("fmi3EnterEventMode");
    return S(instance_enter_event_mode(c, fn));
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    BEGIN("fmi3Terminate");
    return S(instance_terminate(c, fn));
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    BEGIN("fmi3Reset");
    return S(instance_reset(c, fn));
}

/* ------------------------------------------------------------- get and set */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues)
{
    BEGIN("fmi3GetFloat64");
    if (!counts_ok(c, fn, nValueReferences, nValues)) return fmi3Error;
    if (nValueReferences == 0 || !valueReferences || !values)
        return S(instance_get_real(c, fn, VR(valueReferences), nValueReferences, values));
    /* runs of model variables from the variable table; time is the instance's time */
    size_t i = 0;
    while (i < nValueReferences) {
        if (valueReferences[i] == FMI3_TIME_VR) {
            if (instance_get_time(c, fn, &values[i]) != STATUS_OK) return fmi3Error;
            i++;
            continue;
        }
        size_t j = i;
        while (j < nValueReferences && valueReferences[j] != FMI3_TIME_VR) j++;
        if (instance_get_real(c, fn, VR(valueReferences + i), j - i, values + i) != STATUS_OK) return fmi3Error;
        i = j;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues)
{
    BEGIN("fmi3SetFloat64");
    if (!counts_ok(c, fn, nValueReferences, nValues)) return fmi3Error;
    for (size_t i = 0; valueReferences && i < nValueReferences; i++)
        if (valueReferences[i] == FMI3_TIME_VR)
            return S(instance_fail(c, fn, "time is the independent variable and cannot be set: the start time is an "
                                          "argument of fmi3EnterInitializationMode, then fmi3SetTime (Model Exchange) "
                                          "or fmi3DoStep (Co-Simulation) advance it"));
    return S(instance_set_real(c, fn, VR(valueReferences), nValueReferences, values));
}

static int refuse_time_as_int64(Instance *c, const char *fn, const fmi3ValueReference vr[], size_t nvr)
{
    char what[200], detail[300];
    for (size_t i = 0; vr && i < nvr; i++) {
        if (vr[i] != FMI3_TIME_VR) continue; /* other mismatches are explained by the core */
        describe(vr[i], what, sizeof what);
        snprintf(detail, sizeof detail, "%s, not Int64", what);
        instance_fail(c, fn, detail);
        return 1;
    }
    return 0;
}

#define INT_CHUNK 64

fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int64 values[], size_t nValues)
{
    BEGIN("fmi3GetInt64");
    if (!counts_ok(c, fn, nValueReferences, nValues)) return fmi3Error;
    if (refuse_time_as_int64(c, fn, valueReferences, nValueReferences)) return fmi3Error;
    if (nValueReferences == 0 || !valueReferences || !values)
        return S(instance_get_integer(c, fn, VR(valueReferences), nValueReferences, NULL));
    int buf[INT_CHUNK];
    for (size_t i = 0; i < nValueReferences; i += INT_CHUNK) {
        size_t n = nValueReferences - i < INT_CHUNK ? nValueReferences - i : INT_CHUNK;
        if (instance_get_integer(c, fn, VR(valueReferences + i), n, buf) != STATUS_OK) return fmi3Error;
        for (size_t k = 0; k < n; k++) values[i + k] = (fmi3Int64)buf[k];
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int64 values[], size_t nValues)
{
    BEGIN("fmi3SetInt64");
    char what[200], detail[400];
    if (!counts_ok(c, fn, nValueReferences, nValues)) return fmi3Error;
    if (refuse_time_as_int64(c, fn, valueReferences, nValueReferences)) return fmi3Error;
    if (nValueReferences == 0 || !valueReferences || !values)
        return S(instance_set_integer(c, fn, VR(valueReferences), nValueReferences, NULL));
    for (size_t i = 0; i < nValueReferences; i++) {
        if (values[i] < INT_MIN || values[i] > INT_MAX) {
            describe(valueReferences[i], what, sizeof what);
            snprintf(detail, sizeof detail, "value %lld for %s is outside the range of every value of this FMU",
                     (long long)values[i], what);
            return S(instance_fail(c, fn, detail));
        }
    }
    int buf[INT_CHUNK];
    for (size_t i = 0; i < nValueReferences; i += INT_CHUNK) {
        size_t n = nValueReferences - i < INT_CHUNK ? nValueReferences - i : INT_CHUNK;
        for (size_t k = 0; k < n; k++) buf[k] = (int)values[i + k];
        if (instance_set_integer(c, fn, VR(valueReferences + i), n, buf) != STATUS_OK) return fmi3Error;
    }
    return fmi3OK;
}

/* Types this FMU has no variables of */
#define NO_VARIABLES_GET(Type, CType)                                                                            \
    fmi3Status fmi3Get##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[],                 \
                             size_t nValueReferences, CType values[], size_t nValues)                           \
    {                                                                                                            \
        BEGIN("fmi3Get" #Type);                                                                                  \
        (void)values;                                                                                            \
        if (!counts_ok(c, fn, nValueReferences, nValues)) return fmi3Error;                                      \
        return no_variables(c, fn, #Type, valueReferences, nValueReferences, 0);                                 \
    }
#define NO_VARIABLES_SET(Type, CType)                                                                            \
    fmi3Status fmi3Set##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[],                 \
                             size_t nValueReferences, const CType values[], size_t nValues)                     \
    {                                                                                                            \
        BEGIN("fmi3Set" #Type);                                                                                  \
        (void)values;                                                                                            \
        if (!counts_ok(c, fn, nValueReferences, nValues)) return fmi3Error;                                      \
        return no_variables(c, fn, #Type, valueReferences, nValueReferences, 1);                                 \
    }
#define NO_VARIABLES(Type, CType) NO_VARIABLES_GET(Type, CType) NO_VARIABLES_SET(Type, CType)

NO_VARIABLES(Float32, fmi3Float32)
NO_VARIABLES(Int8, fmi3Int8)
NO_VARIABLES(UInt8, fmi3UInt8)
NO_VARIABLES(Int16, fmi3Int16)
NO_VARIABLES(UInt16, fmi3UInt16)
NO_VARIABLES(Int32, fmi3Int32)
NO_VARIABLES(UInt32, fmi3UInt32)
NO_VARIABLES(UInt64, fmi3UInt64)
NO_VARIABLES(Boolean, fmi3Boolean)
NO_VARIABLES(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    BEGIN("fmi3GetBinary");
    (void)valueSizes; (void)values;
    if (!counts_ok(c, fn, nValueReferences, nValues)) return fmi3Error;
    return no_variables(c, fn, "Binary", valueReferences, nValueReferences, 0);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    BEGIN("fmi3SetBinary");
    (void)valueSizes; (void)values;
    if (!counts_ok(c, fn, nValueReferences, nValues)) return fmi3Error;
    return no_variables(c, fn, "Binary", valueReferences, nValueReferences, 1);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[])
{
    BEGIN("fmi3GetClock");
    (void)values;
    return no_variables(c, fn, "Clock", valueReferences, nValueReferences, 0);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[])
{
    BEGIN("fmi3SetClock");
    (void)values;
    return no_variables(c, fn, "Clock", valueReferences, nValueReferences, 1);
}

/* ------------------------------------------------------ variable dependencies */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    BEGIN("fmi3GetNumberOfVariableDependencies");
    (void)valueReference; (void)nDependencies;
    return S(instance_fail(c, fn, "not provided (providesPerElementDependencies = false): the dependencies are "
                                  "those of ModelStructure in modelDescription.xml"));
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    BEGIN("fmi3GetVariableDependencies");
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return S(instance_fail(c, fn, "not provided (providesPerElementDependencies = false): the dependencies are "
                                  "those of ModelStructure in modelDescription.xml"));
}

/* --------------------------------------------------------------- FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    BEGIN("fmi3GetFMUState");
    return S(instance_get_state(c, fn, FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    BEGIN("fmi3SetFMUState");
    return S(instance_set_state(c, fn, FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    BEGIN("fmi3FreeFMUState");
    return S(instance_free_state(c, fn, FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    BEGIN("fmi3SerializedFMUStateSize");
    return S(instance_serialized_size(c, fn, FMUState, size));
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    BEGIN("fmi3SerializeFMUState");
    return S(instance_serialize(c, fn, FMUState, serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    BEGIN("fmi3DeserializeFMUState");
    return S(instance_deserialize(c, fn, serializedState, size, FMUState));
}

/* -------------------------------------------------------- partial derivatives */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    BEGIN("fmi3GetDirectionalDerivative");
    char detail[200];
    if (nSeed != nKnowns || nSensitivity != nUnknowns) {
        snprintf(detail, sizeof detail, "nSeed = %zu and nSensitivity = %zu must equal nKnowns = %zu and nUnknowns = "
                 "%zu (all variables are scalars)", nSeed, nSensitivity, nKnowns, nUnknowns);
        return S(instance_fail(c, fn, detail));
    }
    return S(instance_directional_derivative(c, fn, VR(unknowns), nUnknowns, VR(knowns), nKnowns, seed, sensitivity));
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    BEGIN("fmi3GetAdjointDerivative");
    char detail[200];
    if (nSeed != nUnknowns || nSensitivity != nKnowns) {
        snprintf(detail, sizeof detail, "nSeed = %zu and nSensitivity = %zu must equal nUnknowns = %zu and nKnowns = "
                 "%zu (all variables are scalars)", nSeed, nSensitivity, nUnknowns, nKnowns);
        return S(instance_fail(c, fn, detail));
    }
    return S(instance_adjoint_derivative(c, fn, VR(unknowns), nUnknowns, VR(knowns), nKnowns, seed, sensitivity));
}

/* --------------------------------------------- configuration mode, clocks */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    BEGIN("fmi3EnterConfigurationMode");
    return S(instance_fail(c, fn, "this FMU has no structural parameters, so it has no configuration mode"));
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    BEGIN("fmi3ExitConfigurationMode");
    return S(instance_fail(c, fn, "this FMU has no structural parameters, so it has no configuration mode"));
}

static fmi3Status no_clocks(Instance *c, const char *fn, const fmi3ValueReference vr[], size_t nvr)
{
    char what[200], detail[300];
    if (nvr == 0) return fmi3OK;
    if (!vr) return S(instance_fail(c, fn, "argument valueReferences must not be NULL"));
    describe(vr[0], what, sizeof what);
    snprintf(detail, sizeof detail, "this FMU has no clocks: %s", what);
    return S(instance_fail(c, fn, detail));
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    BEGIN("fmi3GetIntervalDecimal");
    (void)intervals; (void)qualifiers;
    return no_clocks(c, fn, valueReferences, nValueReferences);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    BEGIN("fmi3GetIntervalFraction");
    (void)counters; (void)resolutions; (void)qualifiers;
    return no_clocks(c, fn, valueReferences, nValueReferences);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[])
{
    BEGIN("fmi3GetShiftDecimal");
    (void)shifts;
    return no_clocks(c, fn, valueReferences, nValueReferences);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    BEGIN("fmi3GetShiftFraction");
    (void)counters; (void)resolutions;
    return no_clocks(c, fn, valueReferences, nValueReferences);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[])
{
    BEGIN("fmi3SetIntervalDecimal");
    (void)intervals;
    return no_clocks(c, fn, valueReferences, nValueReferences);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    BEGIN("fmi3SetIntervalFraction");
    (void)counters; (void)resolutions;
    return no_clocks(c, fn, valueReferences, nValueReferences);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[])
{
    BEGIN("fmi3SetShiftDecimal");
    (void)shifts;
    return no_clocks(c, fn, valueReferences, nValueReferences);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    BEGIN("fmi3SetShiftFraction");
    (void)counters; (void)resolutions;
    return no_clocks(c, fn, valueReferences, nValueReferences);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    BEGIN("fmi3EvaluateDiscreteStates");
    return S(instance_fail(c, fn, "not provided (providesEvaluateDiscreteStates = false): the model has no discrete "
                                  "states"));
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    BEGIN("fmi3UpdateDiscreteStates");
    if (!discreteStatesNeedUpdate || !terminateSimulation || !nominalsOfContinuousStatesChanged ||
        !valuesOfContinuousStatesChanged || !nextEventTimeDefined || !nextEventTime)
        return S(instance_fail(c, fn, "its output arguments must not be NULL"));
    if (instance_update_discrete_states(c, fn) != STATUS_OK) return fmi3Error;
    *discreteStatesNeedUpdate = false;
    *terminateSimulation = false;
    *nominalsOfContinuousStatesChanged = false;
    *valuesOfContinuousStatesChanged = false;
    *nextEventTimeDefined = false;
    *nextEventTime = 0.0;
    return fmi3OK;
}

/* ----------------------------------------------------------- Model Exchange */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    BEGIN("fmi3EnterContinuousTimeMode");
    return S(instance_enter_continuous_time_mode(c, fn));
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    BEGIN("fmi3CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (instance_completed_integrator_step(c, fn) != STATUS_OK) return fmi3Error;
    if (!enterEventMode) return S(instance_fail(c, fn, "argument enterEventMode must not be NULL"));
    if (!terminateSimulation) return S(instance_fail(c, fn, "argument terminateSimulation must not be NULL"));
    *enterEventMode = false;
    *terminateSimulation = false;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    BEGIN("fmi3SetTime");
    return S(instance_set_time(c, fn, time));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    BEGIN("fmi3SetContinuousStates");
    return S(instance_set_continuous_states(c, fn, continuousStates, nContinuousStates));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    BEGIN("fmi3GetContinuousStateDerivatives");
    return S(instance_get_derivatives(c, fn, derivatives, nContinuousStates));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    BEGIN("fmi3GetEventIndicators");
    (void)eventIndicators;
    return S(instance_get_event_indicators(c, fn, nEventIndicators));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    BEGIN("fmi3GetContinuousStates");
    return S(instance_get_continuous_states(c, fn, continuousStates, nContinuousStates));
}

/* The nominals declared in the FMI 3.0 modelDescription.xml */
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{
    BEGIN("fmi3GetNominalsOfContinuousStates");
    return S(instance_get_nominals(c, fn, nominals, nContinuousStates, FMI3_STATE_NOMINALS));
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    BEGIN("fmi3GetNumberOfEventIndicators");
    if (!instance_allowed(c, fn, MODES_LIVE, ANY_INTERFACE)) return fmi3Error;
    if (!nEventIndicators) return S(instance_fail(c, fn, "argument nEventIndicators must not be NULL"));
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    BEGIN("fmi3GetNumberOfContinuousStates");
    if (!instance_allowed(c, fn, MODES_LIVE, ANY_INTERFACE)) return fmi3Error;
    if (!nContinuousStates) return S(instance_fail(c, fn, "argument nContinuousStates must not be NULL"));
    *nContinuousStates = N_STATES;
    return fmi3OK;
}

/* ------------------------------------------------------------ Co-Simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    BEGIN("fmi3EnterStepMode");
    return S(instance_fail(c, fn, "this FMU has no event mode (hasEventMode = false): fmi3ExitInitializationMode "
                                  "enters step mode directly"));
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    BEGIN("fmi3GetOutputDerivatives");
    (void)valueReferences; (void)orders; (void)values;
    if (!counts_ok(c, fn, nValueReferences, nValues)) return fmi3Error;
    return S(instance_get_output_derivatives(c, fn, nValueReferences));
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    BEGIN("fmi3DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return S(instance_fail(c, fn, "its output arguments must not be NULL"));
    Status s = instance_do_step(c, fn, currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = false;
    *terminateSimulation = false;
    *earlyReturn = false;
    *lastSuccessfulTime = instance_time(c); /* the step's end if it succeeded, its start otherwise */
    return S(s);
}

/* ------------------------------------------------------ Scheduled Execution */

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    BEGIN("fmi3ActivateModelPartition");
    (void)clockReference; (void)activationTime;
    return S(instance_fail(c, fn, "this FMU supports Model Exchange and Co-Simulation only (no Scheduled Execution)"));
}

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif
