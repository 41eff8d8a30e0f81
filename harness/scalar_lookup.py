"""Scalar table look-ups for the closed-loop driver, bit for bit equal to numpy's.

The driver asks a handful of one-number questions of its path and speed profile at every
communication step (heading, curvature, speed at a station). `np.interp` answers them exactly but
costs a few microseconds of call overhead each; `Table1D` gives the same float (the same bracket, the
same formula `slope * (x - x_j) + y_j` as numpy's C implementation, the same clamping outside the
table) from Python lists in a fraction of that. One bracket search serves several columns sharing
the abscissa (`Table1D.at`).

`NearestVertex` is the path projection's window search (the first vertex nearest to a point, as
numpy's argmin over the squared distances finds it) in one C call (harness/path_kernel.c).

Only strictly increasing, finite abscissae qualify (`Table1D.usable`); callers keep `np.interp` for
any other table.
"""
from __future__ import annotations

import ctypes
import math
from bisect import bisect_right
from typing import Sequence

import numpy as np


class Table1D:
    """Columns `fp[c]` tabulated over the strictly increasing `xp`, interpolated like `np.interp`."""

    __slots__ = ("xp", "cols", "n")

    def __init__(self, xp: np.ndarray, *cols: np.ndarray) -> None:
        self.xp: list[float] = np.asarray(xp, dtype=float).tolist()
        self.cols: tuple[list[float], ...] = tuple(np.asarray(c, dtype=float).tolist() for c in cols)
        self.n = len(self.xp)

    @staticmethod
    def usable(xp: np.ndarray) -> bool:
        xp = np.asarray(xp, dtype=float)
        return xp.ndim == 1 and len(xp) >= 2 and bool(np.all(np.isfinite(xp))) and bool(np.all(np.diff(xp) > 0))

    def bracket(self, x: float) -> tuple[int, float]:
        """(j, w): j the interval index (-1 left of the table, n - 1 at or right of its end, else
        xp[j] <= x < xp[j + 1]), x itself passed back for `value`."""
        xp = self.xp
        if x > xp[-1]:
            return self.n, x
        if x < xp[0]:
            return -1, x
        return bisect_right(xp, x) - 1, x

    def value(self, c: int, j: int, x: float) -> float:
        """Column c at x, bracketed by `bracket` (numpy's arithmetic, including its NaN fallbacks)."""
        fp = self.cols[c]
        if j < 0:
            return fp[0]
        if j >= self.n - 1:
            return fp[-1]
        xj = self.xp[j]
        if xj == x:
            return fp[j]
        slope = (fp[j + 1] - fp[j]) / (self.xp[j + 1] - xj)
        r = slope * (x - xj) + fp[j]
        if math.isnan(r):
            r = slope * (x - self.xp[j + 1]) + fp[j + 1]
            if math.isnan(r) and fp[j] == fp[j + 1]:
                r = fp[j]
        return r

    def at(self, x: float, cols: Sequence[int] = (0,)) -> list[float]:
        """Several columns at one x (one bracket search; `value`'s arithmetic, inlined)."""
        if x != x:
            return [x for _ in cols]
        xp = self.xp
        if x > xp[-1] or x < xp[0] or x == xp[-1]:
            j = 0 if x < xp[0] else self.n - 1
            return [self.cols[c][j] for c in cols]
        j = bisect_right(xp, x) - 1
        xj = xp[j]
        if xj == x:
            return [self.cols[c][j] for c in cols]
        dx = xp[j + 1] - xj
        u = x - xj
        out = []
        for c in cols:
            fp = self.cols[c]
            f0 = fp[j]
            r = (fp[j + 1] - f0) / dx * u + f0
            if r != r:
                r = self.value(c, j, x)
            out.append(r)
        return out

    def __call__(self, x: float, c: int = 0) -> float:
        """Column c at x (`bracket` and `value` inlined: this is the driver's per-step call)."""
        if x != x:
            return x
        xp = self.xp
        fp = self.cols[c]
        if x > xp[-1]:
            return fp[-1]
        if x < xp[0]:
            return fp[0]
        j = bisect_right(xp, x) - 1
        if j >= self.n - 1:
            return fp[-1]
        xj = xp[j]
        if xj == x:
            return fp[j]
        f0 = fp[j]
        r = (fp[j + 1] - f0) / (xp[j + 1] - xj) * (x - xj) + f0
        return r if r == r else self.value(c, j, x)


class NearestVertex:
    """The first j in [lo, hi) minimising (x[j] - qx)^2 + (y[j] - qy)^2 over finite vertex arrays: the
    index `int(np.argmin((x[lo:hi] - qx) ** 2 + (y[lo:hi] - qy) ** 2))` gives, from the C kernel
    harness/path_kernel.c (`make kernels`)."""

    def __init__(self, x: np.ndarray, y: np.ndarray) -> None:
        from harness.kernels import load_kernel
        self.x = np.ascontiguousarray(x, dtype=float).copy()
        self.y = np.ascontiguousarray(y, dtype=float).copy()
        if self.x.shape != self.y.shape or self.x.ndim != 1:
            raise ValueError("vertex arrays x and y must be one-dimensional and of equal length")
        f = load_kernel("path_kernel").path_nearest
        f.restype = ctypes.c_long
        f.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long, ctypes.c_long, ctypes.c_double, ctypes.c_double]
        self._f = f
        self._px, self._py = self.x.ctypes.data, self.y.ctypes.data

        n = len(self.x)
        r = load_kernel("path_kernel").path_refine
        r.restype = ctypes.c_int
        r.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long, ctypes.c_int, ctypes.c_long, ctypes.c_double,
                      ctypes.c_double, ctypes.c_void_p]
        out = (ctypes.c_double * 3)()
        out_p = ctypes.addressof(out)

        def refine(closed: bool, i: int, qx: float, qy: float) -> tuple[int, float, float]:
            """RoadPath.project's refinement on the chords beside vertex i: (j0, t clipped, t raw)."""
            if r(self._px, self._py, n, int(closed), i, qx, qy, out_p) != 0:
                raise ValueError("a path needs at least two vertices")
            return int(out[0]), out[1], out[2]
        self.refine = refine

        def first(lo: int, hi: int, qx: float, qy: float) -> int:
            if not (0 <= lo < hi <= n):
                raise ValueError(f"window [{lo}, {hi}) outside the {n} vertices")
            return f(self._px, self._py, lo, hi, qx, qy)
        self.first = first

    def __call__(self, lo: int, hi: int, qx: float, qy: float) -> int:
        return self.first(lo, hi, qx, qy)

    def follow(self, lo_of: np.ndarray, hi_of: np.ndarray, qx: np.ndarray, qy: np.ndarray) -> np.ndarray:
        """For each point k the first nearest vertex in [lo_of[j], hi_of[j]) of the previous point's vertex j
        (j = 0 before the first point; a non-finite point keeps j): the loop of metrics' station-following
        projection, in C."""
        from harness.kernels import load_kernel
        n = len(self.x)
        lo_of = np.ascontiguousarray(lo_of, dtype=np.int64)
        hi_of = np.ascontiguousarray(hi_of, dtype=np.int64)
        qx = np.ascontiguousarray(qx, dtype=float)
        qy = np.ascontiguousarray(qy, dtype=float)
        if not (lo_of.shape == hi_of.shape == (n,) and qx.shape == qy.shape and qx.ndim == 1):
            raise ValueError("follow: window bounds per vertex and equally long point arrays expected")
        out = np.empty(len(qx), dtype=np.int64)
        f = load_kernel("path_kernel").path_follow
        f.restype = ctypes.c_int
        f.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long,
                                              ctypes.c_void_p]
        if f(self._px, self._py, lo_of.ctypes.data, hi_of.ctypes.data, n, qx.ctypes.data, qy.ctypes.data, len(qx),
             out.ctypes.data) != 0:
            raise ValueError("follow: a window outside the vertices")
        return out
