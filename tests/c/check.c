#define _POSIX_C_SOURCE 200809L
#include "check.h"

#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

int g_passed = 0, g_failed = 0;

int check(int ok, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs(ok ? "ok   " : "FAIL ", stdout);
    vprintf(fmt, ap);
    fputc('\n', stdout);
    va_end(ap);
    if (ok) g_passed++; else g_failed++;
    fflush(stdout);
    return ok;
}

void note(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("     ", stdout);
    vprintf(fmt, ap);
    fputc('\n', stdout);
    va_end(ap);
}

int check_summary(void)
{
    printf("%d passed, %d failed\n", g_passed, g_failed);
    fflush(stdout);
    return g_failed == 0 ? 0 : 1;
}

uint64_t rng_next(Rng *r)
{
    uint64_t z = (r->s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

double rng_uniform(Rng *r) { return (double)(rng_next(r) >> 11) * (1.0 / 9007199254740992.0); }
double rng_range(Rng *r, double lo, double hi) { return lo + (hi - lo) * rng_uniform(r); }
unsigned rng_below(Rng *r, unsigned n) { return n ? (unsigned)(rng_next(r) % n) : 0u; }

void random_model_point(Rng *r, double z[9])
{
    z[0] = rng_range(r, -100, 100); z[1] = rng_range(r, -100, 100); z[2] = rng_range(r, -PI, PI);
    z[3] = rng_range(r, 8.0, 30.0); z[4] = rng_range(r, -1.5, 1.5); z[5] = rng_range(r, -0.6, 0.6);
    z[6] = rng_range(r, -0.15, 0.15); z[7] = rng_range(r, -0.12, 0.12); z[8] = rng_range(r, -0.12, 0.12);
}

void model_vrs(const ModelDescription *md, fmi2ValueReference known[9], fmi2ValueReference der[6])
{
    static const char *const names[9] = {"x", "y", "psi", "v_x", "v_y", "psi_dot", "delta", "kappa_front", "kappa_rear"};
    static const char *const ders[6] = {"der(x)", "der(y)", "der(psi)", "der(v_x)", "der(v_y)", "der(psi_dot)"};
    for (int i = 0; i < 9; i++) known[i] = md_vr(md, names[i]);
    for (int i = 0; i < 6; i++) der[i] = md_vr(md, ders[i]);
}

int open_extension(int argc, char **argv, ModelDescription *md, Fmu *fmu, const char *name, void **symbol)
{
    *symbol = NULL;
    if (argc < 3) {
        fprintf(stderr, "usage: %s LIB.so modelDescription.xml\n", argv[0]);
        return 2;
    }
    if (md_read(argv[2], md) != 0 || fmu_load(argv[1], fmu) != 0) return 2;
    *symbol = dlsym(fmu->handle, name);
    check(*symbol != NULL, "the FMU exports %s", name);
    return 0;
}

void random_model_seeds(Rng *r, double *s, int k)
{
    static const double scale[9] = {1, 1, 0.5, 2, 0.5, 0.2, 0.05, 0.05, 0.05};
    for (int i = 0; i < 9; i++)
        for (int a = 0; a < k; a++) s[i * k + a] = scale[i] * rng_range(r, -1.0, 1.0);
}

double wall_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int all_finite(const double *x, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if (!isfinite(x[i])) return 0;
    return 1;
}

int bits_equal(const double *a, const double *b, size_t n) { return memcmp(a, b, n * sizeof(double)) == 0; }

uint64_t hash_doubles(uint64_t h, const double *x, size_t n)
{
    const unsigned char *p = (const unsigned char *)x;
    for (size_t i = 0; i < n * sizeof(double); i++) { h ^= p[i]; h *= 1099511628211ull; }
    return h;
}

int real_vrs(const ModelDescription *md, fmi2ValueReference *vrs, int max)
{
    int n = 0;
    for (int i = 0; i < md->n && n < max; i++)
        if (md->v[i].type == VT_REAL) vrs[n++] = md->v[i].vr;
    return n;
}

int short_cs_run_works(const Fmu *fmu, const ModelDescription *md, fmi2Component c)
{
    fmi2ValueReference vrs[MAX_VARIABLES];
    double values[MAX_VARIABLES];
    int n = real_vrs(md, vrs, MAX_VARIABLES);
    if (fmu_initialize(fmu, c, 0.0) != fmi2OK) return 0;
    double t = 0.0;
    for (int k = 0; k < 20; k++) {
        if (fmu->DoStep(c, t, 0.01, fmi2True) != fmi2OK) return 0;
        t += 0.01;
        if (fmu->GetReal(c, vrs, (size_t)n, values) != fmi2OK || !all_finite(values, (size_t)n)) return 0;
    }
    return 1;
}
