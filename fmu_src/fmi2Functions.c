/* FMI 2.0 Model Exchange and Co-Simulation front end of the LT-CAR FMU.
 *
 * Each fmi2 function maps its arguments onto the version-neutral instance
 * core (instance.h), which checks the call against the state machine,
 * validates every value and logs every refusal under the name of the fmi2
 * function. What is FMI 2.0 specific lives here: the callback struct (its
 * logger is variadic, so messages go through a small trampoline), the fmi2
 * types, the Co-Simulation status queries and the functions for variable
 * types this FMU has none of.
 */
#include <stdio.h>

#include "fmi2Functions.h"
#include "instance.h"

/* Everything defined from here on is internal to the FMU binary (hidden), whatever flags an importer rebuilds
   the sources with; only the functions declared with FMI2_Export / FMI3_Export (default visibility) are
   exported. The system headers stay above this line. */
#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif

_Static_assert(sizeof(fmi2ValueReference) == sizeof(unsigned), "value references are unsigned int");
_Static_assert(sizeof(fmi2Integer) == sizeof(int), "fmi2Integer is int");
_Static_assert((int)fmi2OK == STATUS_OK && (int)fmi2Warning == STATUS_WARNING && (int)fmi2Discard == STATUS_DISCARD &&
               (int)fmi2Error == STATUS_ERROR && (int)fmi2Fatal == STATUS_FATAL, "status codes");
_Static_assert((int)fmi2ModelExchange == INTERFACE_MODEL_EXCHANGE && (int)fmi2CoSimulation == INTERFACE_CO_SIMULATION,
               "interface types");

/* An FMI 2.0 component: the core instance and the callbacks it was instantiated with. */
typedef struct {
    Instance core; /* first member: a component pointer is a pointer to its instance */
    fmi2CallbackFunctions functions;
} Component;

static void log_to_fmi2(void *env, const char *instance_name, Status status, const char *category,
                        const char *message)
{
    const fmi2CallbackFunctions *f = (const fmi2CallbackFunctions *)env;
    f->logger(f->componentEnvironment, instance_name, (fmi2Status)status, category, message);
}

static Instance *core(fmi2Component component) { return component ? &((Component *)component)->core : NULL; }

#define S(call) ((fmi2Status)(call))
#define C core(c)

/* ------------------------------------------------------ common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    return S(instance_set_debug_logging(C, "fmi2SetDebugLogging", loggingOn != fmi2False, nCategories, categories));
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    Component *w = (Component *)functions->allocateMemory(1, sizeof(Component));
    if (!w) return NULL;
    w->functions = *functions;
    static const InstanceWords words = {"step complete", "GUID", "vr", "FMUstate", "Real", "Integer/Enumeration"};
    InstanceCallbacks cb = {functions->logger ? log_to_fmi2 : NULL, &w->functions, functions->allocateMemory,
                            functions->freeMemory, "error (call fmi2Reset or fmi2SetFMUstate)", &words};
    if (instance_init(&w->core, &cb, "fmi2Instantiate", instanceName, (int)fmuType, fmuGUID,
                      loggingOn != fmi2False) != 0) {
        functions->freeMemory(w);
        return NULL;
    }
    return w;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (!c) return;
    fmi2CallbackFreeMemory release = ((Component *)c)->functions.freeMemory;
    instance_release(C);
    release(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined; /* the Co-Simulation tolerance is the parameter cs_rel_tol */
    (void)tolerance;
    return S(instance_setup_experiment(C, "fmi2SetupExperiment", startTime, stopTimeDefined != fmi2False, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return S(instance_enter_initialization_mode(C, "fmi2EnterInitializationMode"));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return S(instance_exit_initialization_mode(C, "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c) { return S(instance_terminate(C, "fmi2Terminate")); }
fmi2Status fmi2Reset(fmi2Component c) { return S(instance_reset(C, "fmi2Reset")); }

/* ---------------------------------------------------------- get and set */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return S(instance_get_real(C, "fmi2GetReal", vr, nvr, value));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return S(instance_get_integer(C, "fmi2GetInteger", vr, nvr, value));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return S(instance_set_real(C, "fmi2SetReal", vr, nvr, value));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    return S(instance_set_integer(C, "fmi2SetInteger", vr, nvr, value));
}

/* Boolean and String: this FMU has no such variables. */
static fmi2Status no_such_variables(fmi2Component c, const char *fn, unsigned modes, size_t nvr,
                                    const fmi2ValueReference vr[])
{
    if (!instance_allowed(C, fn, modes, ANY_INTERFACE)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    char detail[160];
    snprintf(detail, sizeof detail, "this FMU has no variables of that type (value reference %u)",
             vr ? (unsigned)vr[0] : 0u);
    return S(instance_fail(C, fn, detail));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    (void)value;
    return no_such_variables(c, "fmi2GetBoolean", MODES_READABLE, nvr, vr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)value;
    return no_such_variables(c, "fmi2GetString", MODES_READABLE, nvr, vr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    (void)value;
    return no_such_variables(c, "fmi2SetBoolean", MODES_WRITABLE, nvr, vr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)value;
    return no_such_variables(c, "fmi2SetString", MODES_WRITABLE, nvr, vr);
}

/* ------------------------------------------------------------ FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return S(instance_get_state(C, "fmi2GetFMUstate", FMUstate));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    return S(instance_set_state(C, "fmi2SetFMUstate", FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return S(instance_free_state(C, "fmi2FreeFMUstate", FMUstate));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    return S(instance_serialized_size(C, "fmi2SerializedFMUstateSize", FMUstate, size));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    return S(instance_serialize(C, "fmi2SerializeFMUstate", FMUstate, (unsigned char *)serializedState, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    return S(instance_deserialize(C, "fmi2DeSerializeFMUstate", (const unsigned char *)serializedState, size,
                                  FMUstate));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    return S(instance_directional_derivative(C, "fmi2GetDirectionalDerivative", vUnknown_ref, nUnknown, vKnown_ref,
                                             nKnown, dvKnown, dvUnknown));
}

/* ---- BEGIN LT-CAR extension, not part of FMI 2.0: exact second directional derivatives (docs/model.md,
 * "Second derivatives"; the arguments are documented at instance_second_directional_derivative). */
FMI2_Export fmi2Status ltcar_fmi2GetSecondDirectionalDerivative(
    fmi2Component c, const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real vKnown[],
    size_t nSeeds, const fmi2Real dvKnown[], const fmi2Real d2vKnown[], const fmi2ValueReference vUnknown_ref[],
    size_t nUnknown, fmi2Real vUnknown[], fmi2Real dvUnknown[], fmi2Real d2vUnknown[]);
fmi2Status ltcar_fmi2GetSecondDirectionalDerivative(
    fmi2Component c, const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real vKnown[],
    size_t nSeeds, const fmi2Real dvKnown[], const fmi2Real d2vKnown[], const fmi2ValueReference vUnknown_ref[],
    size_t nUnknown, fmi2Real vUnknown[], fmi2Real dvUnknown[], fmi2Real d2vUnknown[])
{
    return S(instance_second_directional_derivative(C, "ltcar_fmi2GetSecondDirectionalDerivative", vKnown_ref,
                                                    nKnown, vKnown, nSeeds, dvKnown, d2vKnown, vUnknown_ref,
                                                    nUnknown, vUnknown, dvUnknown, d2vUnknown));
}
/* ---- END LT-CAR extension */

/* ---- BEGIN LT-CAR extension, not part of FMI 2.0: derivatives along several directions at once, with seeds
 * on parameters too (docs/model.md, "Parameter derivatives"; the arguments are documented at
 * instance_vector_directional_derivative). */
FMI2_Export fmi2Status ltcar_fmi2GetVectorDirectionalDerivative(
    fmi2Component c, const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real vKnown[], size_t nSeeds,
    const fmi2Real dvKnown[], const fmi2ValueReference vParameter_ref[], size_t nParameter,
    const fmi2Real dvParameter[], const fmi2ValueReference vUnknown_ref[], size_t nUnknown, fmi2Real vUnknown[],
    fmi2Real dvUnknown[]);
fmi2Status ltcar_fmi2GetVectorDirectionalDerivative(
    fmi2Component c, const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real vKnown[], size_t nSeeds,
    const fmi2Real dvKnown[], const fmi2ValueReference vParameter_ref[], size_t nParameter,
    const fmi2Real dvParameter[], const fmi2ValueReference vUnknown_ref[], size_t nUnknown, fmi2Real vUnknown[],
    fmi2Real dvUnknown[])
{
    return S(instance_vector_directional_derivative(C, "ltcar_fmi2GetVectorDirectionalDerivative", vKnown_ref,
                                                    nKnown, vKnown, nSeeds, dvKnown, vParameter_ref, nParameter,
                                                    dvParameter, vUnknown_ref, nUnknown, vUnknown, dvUnknown));
}
/* ---- END LT-CAR extension */

/* ------------------------------------------------------- Model Exchange */

fmi2Status fmi2EnterEventMode(fmi2Component c) { return S(instance_enter_event_mode(C, "fmi2EnterEventMode")); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo)
{
    const char *fn = "fmi2NewDiscreteStates";
    if (instance_update_discrete_states(C, fn) != STATUS_OK) return fmi2Error;
    if (!eventInfo) return S(instance_fail(C, fn, "argument eventInfo must not be NULL"));
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    return S(instance_enter_continuous_time_mode(C, "fmi2EnterContinuousTimeMode"));
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    const char *fn = "fmi2CompletedIntegratorStep";
    (void)noSetFMUStatePriorToCurrentPoint;
    if (instance_completed_integrator_step(C, fn) != STATUS_OK) return fmi2Error;
    if (!enterEventMode) return S(instance_fail(C, fn, "argument enterEventMode must not be NULL"));
    if (!terminateSimulation) return S(instance_fail(C, fn, "argument terminateSimulation must not be NULL"));
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) { return S(instance_set_time(C, "fmi2SetTime", time)); }

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    return S(instance_set_continuous_states(C, "fmi2SetContinuousStates", x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    return S(instance_get_derivatives(C, "fmi2GetDerivatives", derivatives, nx));
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    (void)eventIndicators;
    return S(instance_get_event_indicators(C, "fmi2GetEventIndicators", ni));
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    return S(instance_get_continuous_states(C, "fmi2GetContinuousStates", x, nx));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    return S(instance_get_nominals(C, "fmi2GetNominalsOfContinuousStates", x_nominal, nx, NULL));
}

/* ---------------------------------------------------------- Co-Simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    return S(instance_set_input_derivatives(C, "fmi2SetRealInputDerivatives", vr, nvr, order, value));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)order; (void)value;
    return S(instance_get_output_derivatives(C, "fmi2GetRealOutputDerivatives", nvr));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    return S(instance_do_step(C, "fmi2DoStep", currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    const char *fn = "fmi2CancelStep";
    if (!instance_allowed(C, fn, MODE_STEP_COMPLETE | MODE_STEP_FAILED, INTERFACE_CO_SIMULATION)) return fmi2Error;
    return S(instance_fail(C, fn, "fmi2DoStep never runs asynchronously, there is no step to cancel"));
}

/* The status queries: fmi2DoStep always completes, with fmi2OK or fmi2Error. */
#define STATUS_QUERY(fn) do { if (!instance_allowed(C, (fn), MODES_CS_STATUS, INTERFACE_CO_SIMULATION)) \
                                  return fmi2Error; } while (0)

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    const char *fn = "fmi2GetStatus";
    STATUS_QUERY(fn);
    if (!value) return S(instance_fail(C, fn, "argument value must not be NULL"));
    if (s != fmi2DoStepStatus) return S(instance_fail(C, fn, "only fmi2DoStepStatus is available"));
    *value = fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    const char *fn = "fmi2GetRealStatus";
    STATUS_QUERY(fn);
    if (!value) return S(instance_fail(C, fn, "argument value must not be NULL"));
    if (s != fmi2LastSuccessfulTime) return S(instance_fail(C, fn, "only fmi2LastSuccessfulTime is available"));
    *value = instance_time(C);
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    STATUS_QUERY("fmi2GetIntegerStatus");
    return S(instance_fail(C, "fmi2GetIntegerStatus", "no integer status is available"));
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    const char *fn = "fmi2GetBooleanStatus";
    STATUS_QUERY(fn);
    if (!value) return S(instance_fail(C, fn, "argument value must not be NULL"));
    if (s != fmi2Terminated) return S(instance_fail(C, fn, "only fmi2Terminated is available"));
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    STATUS_QUERY("fmi2GetStringStatus");
    return S(instance_fail(C, "fmi2GetStringStatus", "no string status is available"));
}

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif
