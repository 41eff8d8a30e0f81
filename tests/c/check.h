/* Check counting and printing, a seeded PRNG and small helpers shared by
 * the C FMI test drivers. Checks are made from one thread only. */
#ifndef LTCAR_TEST_CHECK_H
#define LTCAR_TEST_CHECK_H

#include <stdint.h>
#include "importer.h"

#define PI 3.14159265358979323846

extern int g_passed, g_failed;

/* Records one check: prints "ok   ..." or "FAIL ..." with the formatted
 * description; returns ok. */
int check(int ok, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* Prints a failure detail line (indented) without counting a check. */
void note(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;
/* Prints "N passed, M failed" and returns the process exit code. */
int check_summary(void);

/* Seeded PRNG (splitmix64): reproducible across runs and platforms. */
typedef struct { uint64_t s; } Rng;
uint64_t rng_next(Rng *r);
double rng_uniform(Rng *r);                 /* [0, 1) */
double rng_range(Rng *r, double lo, double hi);
unsigned rng_below(Rng *r, unsigned n);     /* 0 .. n-1 */
/* A random point z = (x, y, psi, v_x, v_y, psi_dot, delta, kappa_front, kappa_rear) inside the model's
 * domain (forward speeds 8-30 m/s, moderate slips), and k random seed directions per variable, scaled to
 * the variables (angles, speeds, slips): s[i * k + a] for variable i, direction a. */
void random_model_point(Rng *r, double z[9]);
void random_model_seeds(Rng *r, double *s, int k);
/* The value references of the model's 6 states and 3 inputs (in random_model_point's order) and of the
 * 6 state derivatives. */
void model_vrs(const ModelDescription *md, fmi2ValueReference known[9], fmi2ValueReference der[6]);
/* A test of an LT-CAR extension, run as PROGRAM LIB.so modelDescription.xml: reads the description, loads the
 * binary and looks up the export `name` (checked: *symbol NULL if missing). 2 on bad usage or a failed load. */
int open_extension(int argc, char **argv, ModelDescription *md, Fmu *fmu, const char *name, void **symbol);

double wall_seconds(void);
int all_finite(const double *x, size_t n);
/* 1 if the bytes of a and b are equal (bit-for-bit, NaN payloads included). */
int bits_equal(const double *a, const double *b, size_t n);
/* FNV-1a over n doubles' bytes, chained with h. */
uint64_t hash_doubles(uint64_t h, const double *x, size_t n);

/* The model description's real variables, by value reference order of appearance. */
int real_vrs(const ModelDescription *md, fmi2ValueReference *vrs, int max);

/* A short CS run from start values: init, 20 steps of 10 ms at the
 * default operating point; returns 1 if every call was fmi2OK and the
 * outputs finite. Used to show that an instance works again after fmi2Reset. */
int short_cs_run_works(const Fmu *fmu, const ModelDescription *md, fmi2Component c);

#endif
