/* The inner loops of RoadPath.project (harness/manoeuvres.py): the nearest vertex of a path window to a point
 * (path_nearest) and the refinement on the chords beside it (path_refine).
 *
 * path_nearest:
 *
 * Returns the offset k in [0, hi - lo) of the first j in [lo, hi) minimising (x[j] - qx)^2 + (y[j] - qy)^2,
 * the same squares and sum, in the same order, as the numpy expression it replaces (built with -std=c11,
 * so no contraction into fused multiply-adds), so the index is the one numpy's argmin gives. -1 for an
 * empty window. */
#include <math.h>
#include <stddef.h>

__attribute__((visibility("default")))
long path_nearest(const double *x, const double *y, long lo, long hi, double qx, double qy)
{
    if (x == NULL || y == NULL || hi <= lo) {
        return -1;
    }
    long best = 0;
    double dx = x[lo] - qx, dy = y[lo] - qy;
    double best_d = dx * dx + dy * dy;
    for (long j = lo + 1; j < hi; ++j) {
        dx = x[j] - qx;
        dy = y[j] - qy;
        const double d = dx * dx + dy * dy;
        if (d < best_d) {
            best_d = d;
            best = j - lo;
        }
    }
    return best;
}

/* The refinement of RoadPath.project on the two chords beside vertex i (harness/manoeuvres.py, the same
 * operations in the same order: the squares of the distances through pow(., 2), as Python's ** 2 computes
 * them). out[0] = the chord's first vertex j0, out[1] = the clipped chord parameter, out[2] = the raw one.
 * Returns 0, or -1 when no chord qualifies (a path of fewer than two vertices). */
__attribute__((visibility("default")))
int path_refine(const double *x, const double *y, long n, int closed, long i, double qx, double qy, double *out)
{
    if (x == NULL || y == NULL || out == NULL || n < 2) {
        return -1;
    }
    int found = 0;
    double best_d = 0.0;
    for (long j = i - 1; j <= i; ++j) {
        long j0, j1;
        if (closed) {
            j0 = ((j % (n - 1)) + (n - 1)) % (n - 1); /* Python's modulo of a negative index */
            j1 = j0 + 1;
        } else {
            if (j < 0 || j + 1 > n - 1) {
                continue;
            }
            j0 = j;
            j1 = j + 1;
        }
        const double ax = x[j0], ay = y[j0];
        const double ex = x[j1] - ax, ey = y[j1] - ay;
        const double L2 = ex * ex + ey * ey;
        const double t = L2 > 0 ? ((qx - ax) * ex + (qy - ay) * ey) / L2 : 0.0;
        double tc = (0.0 > t) ? 0.0 : t;  /* Python's max(t, 0.0), then min(., 1.0) */
        tc = (1.0 < tc) ? 1.0 : tc;
        const double px = ax + tc * ex, py = ay + tc * ey;
        const double d = pow(qx - px, 2.0) + pow(qy - py, 2.0);
        if (!found || d < best_d) {
            found = 1;
            best_d = d;
            out[0] = (double)j0;
            out[1] = tc;
            out[2] = t;
        }
    }
    return found ? 0 : -1;
}

/* The station-following nearest vertex of metrics._nearest_following: for each point k, the first nearest
 * vertex among [lo_of[j], hi_of[j]) of the previous point's vertex j (j = 0 before the first point); a
 * non-finite point keeps j. Writes out[0..m-1]; returns 0, -1 on bad arguments. */
__attribute__((visibility("default")))
int path_follow(const double *x, const double *y, const long *lo_of, const long *hi_of, long n,
                const double *qx, const double *qy, long m, long *out)
{
    if (x == NULL || y == NULL || lo_of == NULL || hi_of == NULL || qx == NULL || qy == NULL || out == NULL || n < 1) {
        return -1;
    }
    long j = 0;
    for (long k = 0; k < m; ++k) {
        if (isfinite(qx[k]) && isfinite(qy[k])) {
            const long lo = lo_of[j], hi = hi_of[j];
            if (lo < 0 || hi > n || hi <= lo) {
                return -1;
            }
            j = lo + path_nearest(x, y, lo, hi, qx[k], qy[k]);
        }
        out[k] = j;
    }
    return 0;
}
