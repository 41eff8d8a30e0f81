/* Bad calls into the FMI 3.0 binary, for a build with address and undefined-behaviour sanitizers.
 *
 * Loads the FMU binary with dlopen and makes every kind of call the FMI 3.0 front end must refuse (NULL instance,
 * NULL arrays, wrong counts, unknown and wrongly typed value references, the independent variable,
 * non-finite values and seeds, out-of-range integers, unsupported functions, NULL output arguments,
 * damaged FMU states): each must return fmi3Error (or the documented status) with a message through
 * logMessage, and never crash. After each refusal fmi3Reset gives an instance that simulates again.
 * Prints how many calls it made.
 * Usage: fmi3_bad_calls BINARY TOKEN VR(time) VR(v_x) VR(delta) VR(variant) VR(der(v_x))
 * (`make test-c-fmi3` runs it on the sanitizer build, with the arguments from the FMI 3.0 modelDescription.xml)
 */
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3FunctionTypes.h"

static int n_messages, n_calls, n_failures;
static char last_message[2048];

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env; (void)status; (void)category;
    n_messages++;
    snprintf(last_message, sizeof last_message, "%s", message ? message : "(null)");
}

static void *lib;
typedef void (*GenericFunction)(void);
static GenericFunction sym(const char *name)
{
    void *p = dlsym(lib, name);
    GenericFunction f;
    if (!p) { fprintf(stderr, "missing symbol %s\n", name); exit(2); }
    memcpy(&f, &p, sizeof f); /* ISO C has no object-to-function pointer conversion */
    return f;
}
#define F(name) ((name##TYPE *)sym(#name))

/* expect status want, and (for errors) a new message */
static void expect(const char *what, fmi3Status got, fmi3Status want, int before)
{
    n_calls++;
    if (got != want) {
        n_failures++;
        fprintf(stderr, "FAIL %s: status %d, expected %d\n", what, (int)got, (int)want);
    } else if (want == fmi3Error && before >= 0 && n_messages == before) {
        n_failures++;
        fprintf(stderr, "FAIL %s: fmi3Error without a message\n", what);
    }
}
#define EXPECT(call, want) do { int before_ = n_messages; fmi3Status s_ = (call); expect(#call, s_, (want), before_); } while (0)
#define EXPECT_NULL_INSTANCE(call) do { fmi3Status s_ = (call); expect(#call, s_, fmi3Error, -1); } while (0)

int main(int argc, char **argv)
{
    if (argc != 8) {
        fprintf(stderr, "usage: %s BINARY TOKEN VR(time) VR(v_x) VR(delta) VR(variant) VR(der(v_x))\n", argv[0]);
        return 2;
    }
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    const char *token = argv[2];
    const fmi3ValueReference time_vr = (fmi3ValueReference)atoi(argv[3]), vx = (fmi3ValueReference)atoi(argv[4]),
                             delta = (fmi3ValueReference)atoi(argv[5]), variant = (fmi3ValueReference)atoi(argv[6]),
                             der_vx = (fmi3ValueReference)atoi(argv[7]);
    double d[8] = {0}, nan = NAN;
    fmi3Int64 i64[4] = {0};
    fmi3Boolean b[4];
    size_t n = 0;
    fmi3Float64 t = 0;

    /* NULL instance everywhere */
    EXPECT_NULL_INSTANCE(F(fmi3EnterInitializationMode)(NULL, 0, 0, 0, 0, 0));
    EXPECT_NULL_INSTANCE(F(fmi3GetFloat64)(NULL, &vx, 1, d, 1));
    EXPECT_NULL_INSTANCE(F(fmi3DoStep)(NULL, 0, 0.1, 0, b, b + 1, b + 2, &t));
    EXPECT_NULL_INSTANCE(F(fmi3GetAdjointDerivative)(NULL, &der_vx, 1, &vx, 1, d, 1, d + 1, 1));
    EXPECT_NULL_INSTANCE(F(fmi3GetInt16)(NULL, NULL, 0, NULL, 0));
    F(fmi3FreeInstance)(NULL);

    /* instantiation: bad arguments give NULL (no logMessage: must not crash either) */
    n_calls += 4;
    if (F(fmi3InstantiateModelExchange)(NULL, token, NULL, 0, 0, NULL, logger)) n_failures++;
    if (F(fmi3InstantiateModelExchange)("x", NULL, NULL, 0, 0, NULL, NULL)) n_failures++;
    if (F(fmi3InstantiateCoSimulation)("x", "{wrong}", NULL, 0, 0, 0, 0, NULL, 0, NULL, logger, NULL)) n_failures++;
    if (F(fmi3InstantiateScheduledExecution)("x", token, NULL, 0, 0, NULL, logger, NULL, NULL, NULL)) n_failures++;

    fmi3Instance cs = F(fmi3InstantiateCoSimulation)("cs", token, NULL, 0, 0, 0, 0, NULL, 0, NULL, logger, NULL);
    fmi3Instance me = F(fmi3InstantiateModelExchange)("me", token, NULL, 0, 0, NULL, logger);
    if (!cs || !me) { fprintf(stderr, "instantiation failed\n"); return 1; }

#define RESET_INIT(c) do { F(fmi3Reset)(c); F(fmi3EnterInitializationMode)(c, 0, 0, 0, 0, 0); } while (0)
    F(fmi3EnterInitializationMode)(cs, 0, 0, 0, 0, 0);
    EXPECT(F(fmi3GetFloat64)(cs, NULL, 1, d, 1), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3GetFloat64)(cs, &vx, 1, NULL, 1), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3GetFloat64)(cs, &vx, 1, d, 3), fmi3Error); RESET_INIT(cs);
    { fmi3ValueReference v[3] = {vx, time_vr, 4000000000u}; EXPECT(F(fmi3GetFloat64)(cs, v, 3, d, 3), fmi3Error); } RESET_INIT(cs);
    { fmi3ValueReference v[2] = {time_vr, vx}; EXPECT(F(fmi3GetFloat64)(cs, v, 2, d, 2), fmi3OK); }
    EXPECT(F(fmi3SetFloat64)(cs, &time_vr, 1, d, 1), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3SetFloat64)(cs, &delta, 1, &nan, 1), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3SetFloat64)(cs, &variant, 1, d, 1), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3SetFloat64)(cs, &delta, 1, NULL, 1), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3GetInt64)(cs, &time_vr, 1, i64, 1), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3GetInt64)(cs, &variant, 1, NULL, 1), fmi3Error); RESET_INIT(cs);
    i64[0] = (fmi3Int64)1 << 40; EXPECT(F(fmi3SetInt64)(cs, &variant, 1, i64, 1), fmi3Error); RESET_INIT(cs);
    i64[0] = -((fmi3Int64)1 << 40); EXPECT(F(fmi3SetInt64)(cs, &variant, 1, i64, 1), fmi3Error); RESET_INIT(cs);
    i64[0] = 2; EXPECT(F(fmi3SetInt64)(cs, &variant, 1, i64, 1), fmi3OK);
    EXPECT(F(fmi3GetInt32)(cs, &vx, 1, NULL, 1), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3GetInt32)(cs, NULL, 1, NULL, 1), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3GetInt32)(cs, NULL, 0, NULL, 0), fmi3OK);
    EXPECT(F(fmi3SetString)(cs, &vx, 1, NULL, 1), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3GetBinary)(cs, &vx, 1, NULL, NULL, 1), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3SetBinary)(cs, &vx, 1, NULL, NULL, 1), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3GetClock)(cs, &vx, 1, NULL), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3SetClock)(cs, NULL, 1, NULL), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3GetIntervalDecimal)(cs, &vx, 1, NULL, NULL), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3SetShiftFraction)(cs, NULL, 1, NULL, NULL), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3GetVariableDependencies)(cs, vx, NULL, NULL, NULL, NULL, 0), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3EnterConfigurationMode)(cs), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3ExitConfigurationMode)(cs), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3ActivateModelPartition)(cs, 0, 0.0), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3GetOutputDerivatives)(cs, &vx, 1, NULL, d, 1), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3GetNumberOfContinuousStates)(cs, NULL), fmi3Error); RESET_INIT(cs);
    /* derivatives (after initialization) */
    F(fmi3ExitInitializationMode)(cs);
    EXPECT(F(fmi3GetDirectionalDerivative)(cs, &der_vx, 1, &vx, 1, NULL, 1, d, 1), fmi3Error); RESET_INIT(cs);
    F(fmi3ExitInitializationMode)(cs);
    EXPECT(F(fmi3GetDirectionalDerivative)(cs, &der_vx, 1, &vx, 1, d, 2, d, 1), fmi3Error); RESET_INIT(cs);
    F(fmi3ExitInitializationMode)(cs);
    EXPECT(F(fmi3GetAdjointDerivative)(cs, &der_vx, 1, &vx, 1, d, 1, NULL, 1), fmi3Error); RESET_INIT(cs);
    F(fmi3ExitInitializationMode)(cs);
    EXPECT(F(fmi3GetAdjointDerivative)(cs, &der_vx, 1, &vx, 1, &nan, 1, d, 1), fmi3Error); RESET_INIT(cs);
    F(fmi3ExitInitializationMode)(cs);
    EXPECT(F(fmi3GetAdjointDerivative)(cs, &der_vx, 1, &time_vr, 1, d, 1, d + 1, 1), fmi3Error); RESET_INIT(cs);
    F(fmi3ExitInitializationMode)(cs);
    { fmi3ValueReference kn[2] = {vx, delta}; d[2] = d[3] = 7;
      EXPECT(F(fmi3GetAdjointDerivative)(cs, NULL, 0, kn, 2, NULL, 0, d + 2, 2), fmi3OK);
      if (d[2] != 0 || d[3] != 0) { n_failures++; fprintf(stderr, "FAIL adjoint with no unknowns is not 0\n"); } }
    /* FMU state */
    EXPECT(F(fmi3GetFMUState)(cs, NULL), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3SetFMUState)(cs, NULL), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3SerializedFMUStateSize)(cs, NULL, &n), fmi3Error); RESET_INIT(cs);
    { unsigned char junk[300]; memset(junk, 0xA5, sizeof junk); fmi3FMUState s = NULL;
      EXPECT(F(fmi3DeserializeFMUState)(cs, junk, sizeof junk, &s), fmi3Error); RESET_INIT(cs);
      EXPECT(F(fmi3DeserializeFMUState)(cs, junk, 3, &s), fmi3Error); RESET_INIT(cs);
      EXPECT(F(fmi3DeserializeFMUState)(cs, NULL, 300, &s), fmi3Error); RESET_INIT(cs); }
    { fmi3FMUState s = NULL; size_t size = 0;
      F(fmi3GetFMUState)(cs, &s); F(fmi3SerializedFMUStateSize)(cs, s, &size);
      unsigned char *blob = malloc(size);
      EXPECT(F(fmi3SerializeFMUState)(cs, s, blob, size - 1), fmi3Error); RESET_INIT(cs);
      EXPECT(F(fmi3SerializeFMUState)(cs, s, blob, size), fmi3OK);
      fmi3FMUState s2 = NULL;
      EXPECT(F(fmi3DeserializeFMUState)(cs, blob, size - 8, &s2), fmi3Error); RESET_INIT(cs);
      EXPECT(F(fmi3DeserializeFMUState)(cs, blob, size, &s2), fmi3OK);
      F(fmi3FreeFMUState)(cs, &s2); F(fmi3FreeFMUState)(cs, &s); free(blob); }
    /* Co-Simulation steps */
    F(fmi3ExitInitializationMode)(cs);
    EXPECT(F(fmi3DoStep)(cs, 0, 0.1, 0, NULL, b, b, &t), fmi3Error); RESET_INIT(cs);
    F(fmi3ExitInitializationMode)(cs);
    EXPECT(F(fmi3DoStep)(cs, 0, -0.1, 0, b, b + 1, b + 2, &t), fmi3Error); RESET_INIT(cs);
    F(fmi3ExitInitializationMode)(cs);
    EXPECT(F(fmi3DoStep)(cs, 0, nan, 0, b, b + 1, b + 2, &t), fmi3Error); RESET_INIT(cs);
    F(fmi3ExitInitializationMode)(cs);
    EXPECT(F(fmi3DoStep)(cs, 5.0, 0.1, 0, b, b + 1, b + 2, &t), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3EnterStepMode)(cs), fmi3Error); RESET_INIT(cs);
    EXPECT(F(fmi3UpdateDiscreteStates)(cs, b, b, b, b, b, &t), fmi3Error); RESET_INIT(cs);
    /* the instance works after all this */
    F(fmi3ExitInitializationMode)(cs);
    for (int k = 0; k < 100; k++) EXPECT(F(fmi3DoStep)(cs, k * 0.01, 0.01, 0, b, b + 1, b + 2, &t), fmi3OK);
    { fmi3ValueReference v[2] = {time_vr, vx}; F(fmi3GetFloat64)(cs, v, 2, d, 2);
      if (fabs(d[0] - 1.0) > 1e-12 || !(d[1] > 15 && d[1] < 25)) { n_failures++; fprintf(stderr, "FAIL after recovery t=%g v_x=%g\n", d[0], d[1]); } }

    /* Model Exchange */
    EXPECT(F(fmi3EnterInitializationMode)(me, 0, 0, nan, 0, 0), fmi3Error); F(fmi3Reset)(me);
    F(fmi3EnterInitializationMode)(me, 0, 0, 0, 0, 0);
    F(fmi3ExitInitializationMode)(me);
    EXPECT(F(fmi3UpdateDiscreteStates)(me, b, NULL, b, b, b, &t), fmi3Error); F(fmi3Reset)(me);
#define ME_READY() do { F(fmi3Reset)(me); F(fmi3EnterInitializationMode)(me, 0, 0, 0, 0, 0); F(fmi3ExitInitializationMode)(me); \
                        F(fmi3EnterContinuousTimeMode)(me); } while (0)
    ME_READY();
    EXPECT(F(fmi3CompletedIntegratorStep)(me, 0, NULL, b), fmi3Error); ME_READY();
    EXPECT(F(fmi3SetContinuousStates)(me, d, 5), fmi3Error); ME_READY();
    EXPECT(F(fmi3SetContinuousStates)(me, NULL, 6), fmi3Error); ME_READY();
    { double x[6] = {0, 0, 0, nan, 0, 0}; EXPECT(F(fmi3SetContinuousStates)(me, x, 6), fmi3Error); } ME_READY();
    EXPECT(F(fmi3GetContinuousStateDerivatives)(me, NULL, 6), fmi3Error); ME_READY();
    EXPECT(F(fmi3GetNominalsOfContinuousStates)(me, d, 7), fmi3Error); ME_READY();
    EXPECT(F(fmi3GetNominalsOfContinuousStates)(me, NULL, 6), fmi3Error); ME_READY();
    EXPECT(F(fmi3GetEventIndicators)(me, d, 1), fmi3Error); ME_READY();
    EXPECT(F(fmi3SetTime)(me, INFINITY), fmi3Error); ME_READY();
    EXPECT(F(fmi3DoStep)(me, 0, 0.1, 0, b, b + 1, b + 2, &t), fmi3Error); ME_READY();
    EXPECT(F(fmi3EvaluateDiscreteStates)(me), fmi3Error); ME_READY();
    EXPECT(F(fmi3GetNumberOfEventIndicators)(me, &n), fmi3OK);
    EXPECT(F(fmi3SetDebugLogging)(me, 1, 1, (const fmi3String[]){"noSuchCategory"}), fmi3Error); ME_READY();
    { double x[6], dx[6];
      EXPECT(F(fmi3GetContinuousStates)(me, x, 6), fmi3OK);
      EXPECT(F(fmi3GetContinuousStateDerivatives)(me, dx, 6), fmi3OK);
      if (!(x[3] == 20.0) || !isfinite(dx[3])) { n_failures++; fprintf(stderr, "FAIL ME after recovery\n"); } }

    F(fmi3FreeInstance)(cs);
    F(fmi3FreeInstance)(me);
    dlclose(lib);
    printf("fmi3_bad_calls: %d calls checked, %d messages logged, %d failures\n", n_calls, n_messages, n_failures);
    return n_failures ? 1 : 0;
}
