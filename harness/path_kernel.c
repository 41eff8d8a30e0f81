/* The nearest vertex of a path window to a point: the inner search of RoadPath.project (harness/manoeuvres.py).
 *
 * Returns the offset k in [0, hi - lo) of the first j in [lo, hi) minimising (x[j] - qx)^2 + (y[j] - qy)^2,
 * the same squares and sum, in the same order, as the numpy expression it replaces (built with -std=c11,
 * so no contraction into fused multiply-adds), so the index is the one numpy's argmin gives. -1 for an
 * empty window. */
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
