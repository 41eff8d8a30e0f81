"""Errors of a co-simulation trace against a reference trace.

All errors are FMU minus reference, compared at the reference's sample times inside the span both
cover (the FMU trace is linearly interpolated there; at the default 10 ms communication step and a
reference sampled at 10 ms or coarser that interpolation is exact at the shared points).

Signals:
- x, y, psi, v_x, v_y, psi_dot, load_front, load_rear: RMS and maximum absolute error (psi wrapped
  to (-pi, pi]). v_x and v_y are the longitudinal and lateral speed errors (body frame at the rear
  contact point, as the FMU defines them).
- path_error: the signed lateral offset (positive to the right, NED) of the FMU's position from the
  reference car's driven path (the polyline of the reference's x, y), regardless of time: how far
  the car is off the reference's track, not how far ahead or behind.
- position_error: the distance between the two positions at the same time (includes lag along the path).
- load_front_correlation, load_rear_correlation: Pearson correlation of the FMU's axle load with the
  reference's (how well the load transfer follows); the CSV reports 1 - r in its error columns.
- time_not_simulated: seconds of the reference window the FMU did not reach (0 when it ran through).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from harness.crosscheck import COMPARED_SIGNALS, Bound, Case

LOAD_SIGNALS = ("load_front", "load_rear")
SIGNAL_UNITS = {"x": "m", "y": "m", "psi": "rad", "v_x": "m/s", "v_y": "m/s", "psi_dot": "rad/s",
                "load_front": "N", "load_rear": "N", "path_error": "m", "position_error": "m",
                "load_front_correlation": "1 - r", "load_rear_correlation": "1 - r", "time_not_simulated": "s"}
# order of the rows in metrics.csv and the report
SIGNAL_ORDER = ("path_error", "position_error", "v_x", "v_y", "psi_dot", "psi", "x", "y",
                "load_front", "load_rear", "load_front_correlation", "load_rear_correlation", "time_not_simulated")


@dataclass
class SignalMetric:
    signal: str
    rms_error: float
    max_error: float
    correlation: float | None = None  # for *_correlation rows: r itself
    max_time: float | None = None  # where the maximum error occurs (reference time and station)
    max_station: float | None = None
    bound: Bound | None = None
    passed: bool | None = None  # None: no threshold given
    threshold_text: str = ""

    def judge(self, bound: Bound | None, force_fail: bool = False) -> None:
        self.bound = bound
        if bound is None:
            self.passed = False if force_fail else None
            self.threshold_text = ""
            return
        if bound.min is not None:
            r = self.correlation
            ok = r is not None and math.isfinite(r) and r >= bound.min
            self.threshold_text = f"r >= {bound.min:g}"
        else:
            ok = True
            parts = []
            if bound.rms is not None:
                ok &= math.isfinite(self.rms_error) and self.rms_error <= bound.rms
                parts.append(f"rms <= {bound.rms:g}")
            if bound.max is not None:
                ok &= math.isfinite(self.max_error) and self.max_error <= bound.max
                parts.append(f"max <= {bound.max:g}")
            self.threshold_text = ", ".join(parts)
        self.passed = bool(ok) and not force_fail

    @property
    def threshold_value(self) -> float | None:
        """One number for the CSV's threshold column: the bound on the max error (else on the rms);
        1 - r_min for a correlation row, so that passed means error <= threshold in every row."""
        b = self.bound
        if b is None:
            return None
        if b.min is not None:
            return 1.0 - b.min  # the error columns of a correlation row hold 1 - r
        return b.max if b.max is not None else b.rms


@dataclass
class Comparison:
    """A trace compared with its reference: metrics plus the error series used by the plots."""

    case: str
    mode: str
    metrics: list[SignalMetric]
    time: np.ndarray  # reference sample times inside the compared window
    station: np.ndarray
    errors: dict[str, np.ndarray] = field(default_factory=dict)
    simulated: dict[str, np.ndarray] = field(default_factory=dict)  # FMU signals at `time`
    failure: str | None = None

    def metric(self, signal: str) -> SignalMetric:
        for m in self.metrics:
            if m.signal == signal:
                return m
        raise KeyError(signal)

    @property
    def passed(self) -> bool | None:
        """False if a judged metric failed or the run stopped early; None if the case gives no
        threshold for this mode (only the run's completion is then judged, and it completed)."""
        judged = [m.passed for m in self.metrics if m.passed is not None and m.signal != "time_not_simulated"]
        ran_through = self.metric("time_not_simulated").passed is not False
        if not judged:
            return None if ran_through else False
        return all(judged) and ran_through


def wrap_angle(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def lateral_offset_from_path(px: np.ndarray, py: np.ndarray, qx: np.ndarray, qy: np.ndarray,
                             follow: bool = False, window: float = 25.0) -> np.ndarray:
    """Signed distance of the points q from the polyline p (positive to the right of the direction of
    travel in the NED frame: x north, y east). Each point is projected on the two segments beside
    its nearest vertex; points beyond the ends are measured from the end segment's line.

    follow=True (what `compare` uses): q is a trajectory along p (q[0] near p's start); the nearest vertex of
    each point is searched only within +-window metres of path length around the previous point's
    (a projection that follows the station), so on a path that passes the same place several times
    (laps of a circle) a point is never matched to another lap; points more than 1 m beyond the
    polyline's end (a car ahead of the reference's last sample) take the nearest vertex overall.
    follow=False: the nearest vertex of the whole polyline (a KD-tree), for any set of points; on
    repeated paths it jumps between laps."""
    p = np.column_stack([px, py])
    keep = np.concatenate([[True], np.hypot(np.diff(px), np.diff(py)) > 1e-9])  # drop repeated vertices
    p = p[keep]
    if len(p) < 2:
        raise ValueError("the reference path has fewer than two distinct points")
    q = np.column_stack([qx, qy])
    if follow:
        j = _nearest_following(p, q, window)
    else:
        from scipy.spatial import cKDTree  # imported here: scipy costs about a second to import
        j = cKDTree(p).query(q)[1]
    best = np.full(len(q), np.inf)
    signed = np.zeros(len(q))
    for seg in (j - 1, j):
        s = np.clip(seg, 0, len(p) - 2)
        a = p[s]
        d = p[s + 1] - a
        length2 = np.einsum("ij,ij->i", d, d)
        rel = q - a
        tau = np.einsum("ij,ij->i", rel, d) / length2
        first, last = s == 0, s == len(p) - 2
        tau_c = np.where(first & (tau < 0), tau, np.where(last & (tau > 1), tau, np.clip(tau, 0, 1)))
        foot = a + tau_c[:, None] * d
        diff = q - foot
        dist = np.hypot(diff[:, 0], diff[:, 1])
        # right of travel: cross(d, rel) > 0 with x north, y east (z down)
        side = np.sign(d[:, 0] * rel[:, 1] - d[:, 1] * rel[:, 0])
        better = dist < best
        best = np.where(better, dist, best)
        signed = np.where(better, np.where(side == 0, 1.0, side) * dist, signed)
    return signed


def _nearest_following(p: np.ndarray, q: np.ndarray, window: float) -> np.ndarray:
    """Index of the nearest vertex of p to each q[k], searched among the vertices within +-window of
    path length around the match of q[k - 1] (q[0]: around p[0]); non-finite points keep the last match."""
    from harness.scalar_lookup import NearestVertex
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    search = NearestVertex(p[:, 0], p[:, 1])
    lo_of = np.searchsorted(arc, arc - window, side="left")    # window bounds per vertex, computed once
    hi_of = np.searchsorted(arc, arc + window, side="right")
    out = search.follow(lo_of, hi_of, q[:, 0], q[:, 1]).astype(np.intp)  # the sample-by-sample loop, in C
    # more than a metre past the end of p there is no station left to follow: such points take the nearest
    # vertex of the whole polyline (on a repeated path an earlier lap, else the end and its tangent's extension)
    d_end = (p[-1] - p[-2]) / np.hypot(*(p[-1] - p[-2]))
    past = (out == len(p) - 1) & ((q - p[-1]) @ d_end > 1.0) & np.all(np.isfinite(q), axis=1)
    if np.any(past):
        from scipy.spatial import cKDTree
        out[past] = cKDTree(p).query(q[past])[1]
    return out


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(e)))) if len(e) else float("nan")


def _max(e: np.ndarray) -> float:
    return float(np.max(np.abs(e))) if len(e) else float("nan")


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson r; NaN when either series is constant (no load transfer to follow)."""
    if len(a) < 3:
        return float("nan")
    sa, sb = np.std(a), np.std(b)
    scale = max(np.max(np.abs(a)), np.max(np.abs(b)), 1.0)
    if sa <= 1e-12 * scale or sb <= 1e-12 * scale:
        return float("nan")
    return float(np.mean((a - a.mean()) * (b - b.mean())) / (sa * sb))


def compare(case: Case, trace, thresholds_mode: str | None = None) -> Comparison:
    """Metrics of `trace` (a cosim.Trace) against the case's reference, judged by its thresholds."""
    mode = thresholds_mode or trace.mode
    ref = case.reference
    t0, t1 = case.start_time, case.stop_time
    tr_t = trace.time
    window = (ref.time >= t0 - 1e-9) & (ref.time <= t1 + 1e-9)
    covered = window & (ref.time <= tr_t[-1] + 1e-9)
    t = ref.time[covered]
    sim = {name: np.interp(t, tr_t, trace[name]) for name in COMPARED_SIGNALS}
    errors: dict[str, np.ndarray] = {}
    metrics: list[SignalMetric] = []
    for name in COMPARED_SIGNALS:
        e = sim[name] - ref[name][covered]
        if name == "psi":
            e = wrap_angle(e)
        errors[name] = e
    # the whole driven path of the reference (inside the window), whatever the FMU covered
    errors["path_error"] = lateral_offset_from_path(ref["x"][window], ref["y"][window], sim["x"], sim["y"],
                                                      follow=True)
    errors["position_error"] = np.hypot(errors["x"], errors["y"])
    station = ref["station"][covered]
    for name, e in errors.items():
        m = SignalMetric(name, _rms(e), _max(e))
        if len(e):
            k = int(np.argmax(np.abs(e)))
            m.max_time, m.max_station = float(t[k]), float(station[k])
        metrics.append(m)
    for name in LOAD_SIGNALS:
        r = correlation(sim[name], ref[name][covered])
        metrics.append(SignalMetric(f"{name}_correlation", 1.0 - r, 1.0 - r, correlation=r))
    missing = max(0.0, float(t1 - min(tr_t[-1], t1)))
    metrics.append(SignalMetric("time_not_simulated", missing, missing))
    metrics.sort(key=lambda m: SIGNAL_ORDER.index(m.signal) if m.signal in SIGNAL_ORDER else len(SIGNAL_ORDER))
    failed_run = trace.failure is not None or missing > 1e-9
    for m in metrics:
        bound = case.thresholds.bound(mode, m.signal)
        if m.signal == "time_not_simulated":
            bound = bound or Bound(rms=0.0, max=0.0)  # a run that stops early never passes
        m.judge(bound, force_fail=failed_run and bound is not None)
    return Comparison(case=case.name, mode=mode, metrics=metrics, time=t, station=station,
                      errors=errors, simulated=sim, failure=trace.failure)


def failed_comparison(case: Case, mode: str, message: str) -> Comparison:
    """The comparison of a run that produced nothing (the FMU refused to start): every error unknown,
    the whole window not simulated, every judged metric failed."""
    nan = float("nan")
    names = [n for n in SIGNAL_ORDER]
    metrics = []
    for name in names:
        if name == "time_not_simulated":
            span = case.stop_time - case.start_time
            m = SignalMetric(name, span, span)
        elif name.endswith("_correlation"):
            m = SignalMetric(name, nan, nan, correlation=nan)
        else:
            m = SignalMetric(name, nan, nan)
        bound = case.thresholds.bound(mode, name)
        if name == "time_not_simulated":
            bound = bound or Bound(rms=0.0, max=0.0)
        m.judge(bound, force_fail=bound is not None)
        metrics.append(m)
    empty = np.zeros(0)
    return Comparison(case=case.name, mode=mode, metrics=metrics, time=empty, station=empty,
                      errors={n: empty for n in names}, simulated={}, failure=message)


def summary_line(c: Comparison) -> str:
    parts = []
    for name in ("path_error", "v_x", "v_y", "psi_dot", "load_front"):
        m = c.metric(name)
        parts.append(f"{name} rms {m.rms_error:.3g} max {m.max_error:.3g} {SIGNAL_UNITS[name]}")
    r = c.metric("load_front_correlation").correlation
    parts.append(f"load r {r:.3f}" if r is not None and math.isfinite(r) else "load r n/a")
    verdict = {True: "PASS", False: "FAIL", None: "no thresholds"}[c.passed]
    return f"{c.case} [{c.mode}] {verdict}: " + "; ".join(parts)


def rows(comparisons: Sequence[Comparison]) -> list[dict[str, object]]:
    """The rows of metrics.csv."""
    out = []
    for c in comparisons:
        for m in c.metrics:
            out.append({"case": c.case, "mode": c.mode, "signal": m.signal, "rms_error": m.rms_error,
                        "max_error": m.max_error, "threshold": m.threshold_value,
                        "passed": "" if m.passed is None else str(bool(m.passed)).lower()})
    return out


def metrics_csv(comparisons: Sequence[Comparison]) -> str:
    header = ["case", "mode", "signal", "rms_error", "max_error", "threshold", "passed"]
    lines = [",".join(header)]
    for r in rows(comparisons):
        th = r["threshold"]
        lines.append(",".join([str(r["case"]), str(r["mode"]), str(r["signal"]), _fmt(r["rms_error"]),
                               _fmt(r["max_error"]), "" if th is None else _fmt(th), str(r["passed"])]))
    return "\n".join(lines) + "\n"


def _fmt(v) -> str:
    v = float(v)
    return "nan" if not math.isfinite(v) else f"{v:.6g}"
