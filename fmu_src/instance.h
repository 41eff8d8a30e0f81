/* The FMU instance, independent of the FMI version.
 *
 * One instance of the LT-CAR FMU: every variable in one array indexed by value
 * reference (the enum generated from modelDescription.xml), the state machine
 * shared by the FMI 2.0 and FMI 3.0 front ends (fmi2Functions.c,
 * fmi3Functions.c), the validation of every value it is given, the FMU state
 * and its serialization, Model Exchange evaluation and Co-Simulation stepping.
 *
 * Every operation takes the name of the FMI function being executed (fn), so
 * that each refusal is logged with the name the importer called; a refusal
 * logs an error naming the problem and puts the instance into its error mode.
 * Status values equal those of fmi2Status and fmi3Status.
 *
 * The front end owns the memory of the instance (it may embed Instance in its
 * own struct); the core allocates the copy of the name and FMU states through
 * the callbacks it is given. No global mutable state.
 *
 * Co-Simulation inputs between communication points: held constant at the
 * value set before the step, or extrapolated linearly over that one step when
 * input derivatives (order 1) were set before it; they apply to the next step
 * only.
 */
#ifndef LTCAR_INSTANCE_H
#define LTCAR_INSTANCE_H

#include <stddef.h>

#include "config.h"
#include "ltcar_integrator.h"
#include "ltcar_model.h"

typedef enum { STATUS_OK = 0, STATUS_WARNING, STATUS_DISCARD, STATUS_ERROR, STATUS_FATAL } Status;

/* The values are those of fmi2Type; they are part of the serialized FMU state. */
typedef enum { INTERFACE_MODEL_EXCHANGE = 0, INTERFACE_CO_SIMULATION = 1 } InterfaceType;
#define ANY_INTERFACE (-1)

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

#define MODES_LIVE (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | \
                    MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED | MODE_ERROR)
#define MODES_INITIALIZED (MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP_COMPLETE | MODE_STEP_FAILED)
#define MODES_READABLE (MODE_INITIALIZATION | MODES_INITIALIZED | MODE_TERMINATED | MODE_ERROR)
#define MODES_WRITABLE (MODES_LIVE & ~MODE_ERROR)
#define MODES_CS_STATUS (MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED)

/* The front end's logger; message is literal text (no '%'). */
typedef void (*InstanceLogger)(void *env, const char *instance_name, Status status, const char *category,
                               const char *message);

/* The words of the front end's FMI version that the core's messages use (NULL in InstanceCallbacks: FMI 2.0). */
typedef struct {
    const char *step_mode;        /* the Co-Simulation mode between steps: "step complete", "Step Mode" */
    const char *token;            /* the instantiation argument checked against the GUID: "GUID", "instantiationToken" */
    const char *value_references; /* the value-reference array argument: "vr", "valueReferences" */
    const char *fmu_state;        /* the FMU state argument: "FMUstate", "FMUState" */
    const char *real_type;        /* the type of the real variables: "Real", "Float64" */
    const char *integer_type;     /* the type of the integer and enumeration variables: "Integer/Enumeration", "Int64" */
} InstanceWords;

typedef struct {
    InstanceLogger log;              /* may be NULL: nothing is logged */
    void *env;                       /* first argument of log */
    void *(*allocate)(size_t n, size_t size); /* zero-filled, as calloc */
    void (*release)(void *p);
    const char *error_mode_name; /* how the front end names the error mode, with the calls that leave it */
    const InstanceWords *words;  /* may be NULL: the FMI 2.0 words */
} InstanceCallbacks;

/* Everything that determines the continuation of a run (the FMU state). */
typedef struct {
    Mode mode;
    double time;
    double real[N_REAL_VARIABLES];
    int integer[N_INTEGER_VARIABLES];
    double input_derivative[LTCAR_NU];
    IntegratorMemory integrator;
    int lifted_warned;
} Snapshot;

typedef struct {
    InstanceCallbacks cb;
    char *name;
    InterfaceType type;
    int logging_on;
    int category_on[N_LOG_CATEGORIES];
    Snapshot s;
    int values_valid;     /* outputs and derivatives in s.real match the states and inputs */
    double stop_time;
    int stop_time_defined;
    char message[MESSAGE_BUFFER_SIZE];
} Instance;

/* ---- life cycle */

/* Checks the instantiation arguments (name non-empty, type, token = the GUID of modelDescription.xml) and
 * sets c up with the start values; 0 on success. On failure logs through cb (if it has a logger) and
 * returns -1; c then holds nothing to release. */
int instance_init(Instance *c, const InstanceCallbacks *cb, const char *fn, const char *name, int type,
                  const char *token, int logging_on);
void instance_release(Instance *c); /* frees what instance_init allocated (not c itself) */

/* ---- state machine and messages */

/* Whether fn may be called now (modes: a mask of Mode, interface: InterfaceType or ANY_INTERFACE); if not,
 * logs why and enters error mode. Logs the call in the category logCalls when that is on. */
int instance_allowed(Instance *c, const char *fn, unsigned modes, int interface);
/* Logs "fn: detail" as an error and enters error mode. */
Status instance_fail(Instance *c, const char *fn, const char *detail);
/* Logs a message (errors always, others only when debug logging of category is on). */
void instance_log(Instance *c, Status status, LogCategory category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
const char *instance_mode_name(const Instance *c, Mode m);
double instance_time(const Instance *c); /* the instance's time, without a mode check */

/* ---- common functions */

Status instance_set_debug_logging(Instance *c, const char *fn, int logging_on, size_t n,
                                  const char *const categories[]);
Status instance_setup_experiment(Instance *c, const char *fn, double start_time, int stop_time_defined,
                                 double stop_time);
Status instance_enter_initialization_mode(Instance *c, const char *fn);
Status instance_exit_initialization_mode(Instance *c, const char *fn);
Status instance_terminate(Instance *c, const char *fn);
Status instance_reset(Instance *c, const char *fn);

/* ---- variables (value references of modelDescription.xml) */

Status instance_get_real(Instance *c, const char *fn, const unsigned vr[], size_t n, double values[]);
Status instance_get_integer(Instance *c, const char *fn, const unsigned vr[], size_t n, int values[]);
Status instance_set_real(Instance *c, const char *fn, const unsigned vr[], size_t n, const double values[]);
Status instance_set_integer(Instance *c, const char *fn, const unsigned vr[], size_t n, const int values[]);
Status instance_get_time(Instance *c, const char *fn, double *time); /* readable when variables are */

/* ---- FMU state */

Status instance_get_state(Instance *c, const char *fn, void **state);
Status instance_set_state(Instance *c, const char *fn, const void *state);
Status instance_free_state(Instance *c, const char *fn, void **state);
Status instance_serialized_size(Instance *c, const char *fn, const void *state, size_t *size);
Status instance_serialize(Instance *c, const char *fn, const void *state, unsigned char buffer[], size_t size);
Status instance_deserialize(Instance *c, const char *fn, const unsigned char buffer[], size_t size, void **state);

/* ---- partial derivatives (exact, forward mode) */

/* sensitivity = J seed, J = d unknowns / d knowns (knowns: states and inputs) */
Status instance_directional_derivative(Instance *c, const char *fn, const unsigned unknowns[], size_t n_unknowns,
                                       const unsigned knowns[], size_t n_knowns, const double seed[],
                                       double sensitivity[]);
/* sensitivity = seed^T J, one forward derivative per known */
Status instance_adjoint_derivative(Instance *c, const char *fn, const unsigned unknowns[], size_t n_unknowns,
                                   const unsigned knowns[], size_t n_knowns, const double seed[],
                                   double sensitivity[]);
/* first and second derivatives along seed directions at an explicit point (ltcar_fmi2GetSecondDirectionalDerivative,
 * documented in instance.c and docs/model.md) */
Status instance_second_directional_derivative(Instance *c, const char *fn, const unsigned vKnown_ref[], size_t nKnown,
                                              const double vKnown[], size_t nSeeds, const double dvKnown[],
                                              const double d2vKnown[], const unsigned vUnknown_ref[],
                                              size_t nUnknown, double vUnknown[], double dvUnknown[],
                                              double d2vUnknown[]);
/* first derivatives along up to ADV_N directions in states, inputs and parameters at once, at an explicit
 * point (ltcar_fmi2GetVectorDirectionalDerivative, documented in instance.c and docs/model.md) */
Status instance_vector_directional_derivative(Instance *c, const char *fn, const unsigned vKnown_ref[],
                                              size_t nKnown, const double vKnown[], size_t nSeeds,
                                              const double dvKnown[], const unsigned vParameter_ref[],
                                              size_t nParameter, const double dvParameter[],
                                              const unsigned vUnknown_ref[], size_t nUnknown, double vUnknown[],
                                              double dvUnknown[]);

/* ---- Model Exchange */

Status instance_enter_event_mode(Instance *c, const char *fn);
Status instance_update_discrete_states(Instance *c, const char *fn); /* nothing to update: checks the mode */
Status instance_enter_continuous_time_mode(Instance *c, const char *fn);
Status instance_completed_integrator_step(Instance *c, const char *fn); /* checks the mode; no event follows */
Status instance_set_time(Instance *c, const char *fn, double time);
Status instance_set_continuous_states(Instance *c, const char *fn, const double x[], size_t nx);
Status instance_get_derivatives(Instance *c, const char *fn, double dx[], size_t nx);
Status instance_get_event_indicators(Instance *c, const char *fn, size_t ni);
Status instance_get_continuous_states(Instance *c, const char *fn, double x[], size_t nx);
/* nominals: the declared ones (declared != NULL, nx values) or 1 */
Status instance_get_nominals(Instance *c, const char *fn, double nominals[], size_t nx, const double *declared);

/* ---- Co-Simulation */

Status instance_set_input_derivatives(Instance *c, const char *fn, const unsigned vr[], size_t n, const int order[],
                                      const double values[]);
Status instance_get_output_derivatives(Instance *c, const char *fn, size_t n);
Status instance_do_step(Instance *c, const char *fn, double current_communication_point,
                        double communication_step_size);

#endif
