/* What the C micro-benchmarks share: a thread's CPU clock, the FMI callbacks, and loading FMI functions
 * from an FMU binary by name (bench_derivative.c, bench_stage_derivatives.c). */
#ifndef BENCH_FMI_COMMON_H
#define BENCH_FMI_COMMON_H

#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

/* CPU time of this thread [s]: time the machine gives to other processes does not count */
static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    if (status >= fmi2Warning) fprintf(stderr, "[%s] %s: %s\n", name, category, message);
}

static void *alloc_memory(size_t n, size_t size) { return calloc(n, size); }

static void *load(void *lib, const char *name)
{
    void *sym = dlsym(lib, name);
    if (!sym) { fprintf(stderr, "%s not exported: %s\n", name, dlerror()); exit(2); }
    return sym;
}
/* a local variable `name` of function-pointer type `type`, the FMU's symbol of that name */
#define LOAD(lib, type, name) type name; { void *s_ = load((lib), #name); memcpy(&name, &s_, sizeof name); }
/* the Model Exchange functions both benchmarks call, as local variables of their names */
#define LOAD_MODEL_EXCHANGE(lib)                                                  \
    LOAD(lib, fmi2InstantiateTYPE *, fmi2Instantiate)                             \
    LOAD(lib, fmi2FreeInstanceTYPE *, fmi2FreeInstance)                           \
    LOAD(lib, fmi2SetupExperimentTYPE *, fmi2SetupExperiment)                     \
    LOAD(lib, fmi2EnterInitializationModeTYPE *, fmi2EnterInitializationMode)     \
    LOAD(lib, fmi2ExitInitializationModeTYPE *, fmi2ExitInitializationMode)       \
    LOAD(lib, fmi2EnterContinuousTimeModeTYPE *, fmi2EnterContinuousTimeMode)     \
    LOAD(lib, fmi2SetContinuousStatesTYPE *, fmi2SetContinuousStates)             \
    LOAD(lib, fmi2GetDerivativesTYPE *, fmi2GetDerivatives)                       \
    LOAD(lib, fmi2GetDirectionalDerivativeTYPE *, fmi2GetDirectionalDerivative)   \
    LOAD(lib, fmi2SetRealTYPE *, fmi2SetReal)

#endif
