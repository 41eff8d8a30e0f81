"""A user's racing-circuit centreline (CSV) turned into a smooth `harness.manoeuvres.RoadPath`.

File layout (the one public circuit centrelines use): comma separated, one header row naming the
columns, then one point per row::

    # x_m,y_m,w_tr_right_m,w_tr_left_m
    0.000,0.000,4.500,5.500
    ...

* `x_m`, `y_m` (required): the centreline point [m]. What the axes mean is the `axes` argument:
  "x_east_y_north" (default; the common layout: a map with x east and y north, counter-clockwise
  positive) or "x_north_y_east" (already the FMU's north-east-down frame). Points are converted to the
  FMU's frame: x north, y east, heading from north positive turning right, curvature positive in a
  right-hand bend.
* `w_tr_right_m`, `w_tr_left_m` (optional, both or neither): the distance [m] from the centreline to
  the track edge on the driver's right and left, driving in the order of the rows. Right and left are
  physical sides: converting "x_east_y_north" to north-east-down swaps the coordinates, but the map is
  then seen from below instead of from above (z up becomes z down), which is a rotation, not a
  mirror, so the driver's right stays the right. The sides swap only when the direction of travel is
  reversed (`reverse=True`).
* The header may start with '#'; other lines starting with '#' (before or after the header) and
  blank lines are skipped; other columns are ignored; names may be double-quoted.
* Rows are numbered as lines of the file (the first line is row 1), so a message's row is the line
  an editor shows.

Closed or open: `closed=None` (default) decides from the data: the centreline is closed when the
gap from its last point back to its first is at most CLOSED_GAP_FACTOR (1.5) times the median
distance between consecutive points; a last point within DUPLICATE_TOLERANCE (1 mm) of the first is
the first repeated, and is dropped. closed=True/False overrides the decision.

Smoothing: the points are fitted with a parametric smoothing spline of degree `degree` (default 5,
so that the curvature is twice continuously differentiable) in chord-length parameter, periodic for a
closed centreline (scipy.interpolate.splprep, per=1). `smoothing` is the RMS distance [m] the spline
may keep from the points (scipy's bound on the sum of squared residuals is then
s = n_points * smoothing^2); `spline_s` gives scipy's s directly instead; smoothing=0 interpolates.
The default, smoothing="auto", uses the points' own noise level (`choose_auto_smoothing`): the robust
spread of their fifth differences (`estimate_noise`), but at least the noise of the file's own rounding
(`coordinate_resolution` / sqrt(12): exact points 1 m apart rounded to the millimetre have mostly zero
fifth differences, an estimate of 0, and interpolating them puts the rounding, amplified as
1/spacing^2, into the curvature: on a stadium oval of R 40 m the curvature inside the arcs rippled
0.0224-0.0276 1/m interpolated, 0.0248-0.0251 with the rounding's 0.29 mm). The estimate is not used
when it measures the track's shape instead of noise: with fewer than AUTO_MIN_POINTS (30) points, or
when the estimate from every other point is more than AUTO_SCALE_RATIO (2) times the one from all
points (independent noise is the same at any spacing, the shape grows with it); the spline then
interpolates within the rounding and the report's warnings say why (a 200 m square given as 8 points:
the estimate was 28 m, its corners). On the hairpin circuit with noise of 1 to 20 cm added to the points
(benchmarks/centerline_smoothing.py, seed 7) the estimate came within 9 % of the noise, and the
curvature's RMS error was 2.6 to 10 times smaller than with interpolation and at most 1.2 times that
of the best of 26 fixed settings; on the clean file the estimate is 0.4 mm (the file rounds to the
millimetre), so the fit nearly interpolates. scipy places the knots itself
(as few as the bound allows), so a smoothing larger than the noise ripples the curvature: judge it
with `plot_centerline`. Where the given curvature jumps (a straight meeting an arc, an S changing
direction) any smooth spline overshoots it over about a metre: 9 % on the R 40 m oval, 17 % where two
R 15 m arcs meet; the report says so above CURVATURE_OVERSHOOT_NOTE (5 %), against the points' own
curvature (`_curvature_overshoot`).

A smoothed path further from a given point than the track's width on that side (the smoothed
centreline outside the given track) raises CenterlineError naming the row, the station and the
deviation; without widths a deviation above DEVIATION_WARNING_M (0.5 m) is a warning.
The spline is resampled at a uniform station step `ds` into a Path whose heading and curvature are
the spline's exact derivatives: kappa = (x' y'' - y' x'') / |r'|^3 in the north-east frame. The
track widths are interpolated linearly by station between the rows (periodically on a closed track).

Bad files raise CenterlineError (a ValueError) whose message names the file, the column and the
row: a missing or empty file, a missing column, too few points, a cell that is not a number or not
finite, a negative width, two consecutive points at the same place, a centreline that crosses itself.

`track_limits(track, X)` says whether a trajectory (rear contact point X[:, 0] north, X[:, 1] east)
stays within the track widths, measured from the given points' centreline (not the smoothed one), and
where it does not. `plot_centerline` draws the track from above
and the curvature against station (the raw three-point curvature of the given points and the
smoothed one) so that the smoothing can be judged.
"""
from __future__ import annotations

import csv
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Sequence

import numpy as np
from scipy.interpolate import splev, splprep

from harness.crosscheck import finite_cell, read_text
from harness.manoeuvres import RoadPath

AXES: dict[str, str] = {
    "x_east_y_north": "x_m east, y_m north (a map, counter-clockwise positive; the common layout)",
    "x_north_y_east": "x_m north, y_m east (the FMU's north-east-down frame)",
}
DEFAULT_AXES = "x_east_y_north"
POINT_COLUMNS: tuple[str, str] = ("x_m", "y_m")
WIDTH_COLUMNS: tuple[str, str] = ("w_tr_right_m", "w_tr_left_m")
DUPLICATE_TOLERANCE = 1e-3   # m: consecutive points closer than this are the same point
CLOSED_GAP_FACTOR = 1.5      # closed when the last-to-first gap <= this x the median point spacing
DEFAULT_SMOOTHING = "auto"   # the points' noise level (estimate_noise), or an RMS distance in m
DEFAULT_DEGREE = 5
DEFAULT_DS = 0.1             # m, station step of the resampled Path
AUTO_MIN_POINTS = 30         # smoothing="auto" estimates the noise from at least this many points
AUTO_SCALE_RATIO = 2.0       # ... and only when the estimate from every other point is within this factor
DEVIATION_WARNING_M = 0.5    # m: without track widths, warn when the smoothed path is further from a point
SAMPLES_PER_INTERVAL = 16    # arc-length quadrature cells (Simpson pairs) per interval between given points


class CenterlineError(ValueError):
    """A centreline file is malformed; `file`, `column` and `row` say where (row N is line N of the file)."""

    def __init__(self, file: str | FilePath, message: str, column: str | Sequence[str] | None = None,
                 row: int | str | None = None):
        self.file = str(file)
        self.column = column
        self.row = row
        where = [self.file]
        if isinstance(column, str):
            where.append(f"column '{column}'")
        elif column is not None:
            where.append("columns " + ", ".join(f"'{c}'" for c in column))
        if isinstance(row, int):
            where.append(f"row {row}")
        elif row is not None:
            where.append(f"rows {row}")
        super().__init__(f"{', '.join(where)}: {message}")


# ------------------------------------------------------------------------------------ reading


@dataclass(frozen=True)
class _RawCenterline:
    file: FilePath
    points: np.ndarray          # (m, 2) in the file's axes
    widths: np.ndarray | None   # (m, 2): right, left
    rows: np.ndarray            # line number of every point
    header_row: int


def _split(line: str) -> list[str]:
    return next(csv.reader([line]))


def _name(cell: str) -> str:
    return cell.strip().strip('"').strip().lower()


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _read(file: FilePath) -> _RawCenterline:
    if not file.exists():
        raise CenterlineError(file, "file not found")
    if file.is_dir():
        raise CenterlineError(file, "is a directory, not a CSV file")
    text = read_text(file, CenterlineError)
    lines = text.splitlines()
    expected = f"{', '.join(POINT_COLUMNS)} (and optionally {', '.join(WIDTH_COLUMNS)})"
    header_row, names = None, None
    for i, line in enumerate(lines):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            cells = [_name(c) for c in _split(stripped.lstrip("#"))]
            if POINT_COLUMNS[0] in cells or POINT_COLUMNS[1] in cells:
                header_row, names = i + 1, cells
                break
            continue  # a comment line
        header_row, names = i + 1, [_name(c) for c in _split(stripped)]
        break
    if header_row is None:
        what = "empty file" if not any(l.strip() for l in lines) else "only comment lines"
        raise CenterlineError(file, f"{what}: expected a header row naming the columns {expected}",
                              column=POINT_COLUMNS, row=1)
    seen: set[str] = set()
    for name in names:
        if name and name in seen:
            raise CenterlineError(file, "the column appears twice in the header", column=name, row=header_row)
        seen.add(name)
    for col in POINT_COLUMNS:
        if col not in names:
            if all(_is_number(n) for n in names):
                raise CenterlineError(file, f"missing column: no header row (row {header_row} holds numbers); "
                                            f"expected a header row naming the columns {expected}",
                                      column=col, row=header_row)
            hint = "; the file must be comma separated" if any(";" in n or "\t" in n for n in names) else ""
            raise CenterlineError(file, f"missing column (the header names {', '.join(repr(n) for n in names)}; "
                                        f"expected {expected}{hint})", column=col, row=header_row)
    have_w = [c in names for c in WIDTH_COLUMNS]
    if any(have_w) and not all(have_w):
        missing = WIDTH_COLUMNS[have_w.index(False)]
        raise CenterlineError(file, f"missing column: track widths need both {' and '.join(WIDTH_COLUMNS)}",
                              column=missing, row=header_row)
    wanted = list(POINT_COLUMNS) + (list(WIDTH_COLUMNS) if all(have_w) else [])
    index = [names.index(c) for c in wanted]
    values, rows = [], []
    for i in range(header_row, len(lines)):
        line = lines[i].strip()
        if not line or line.startswith("#"):
            continue
        row = i + 1
        cells = _split(line)
        if len(cells) > len(names):
            raise CenterlineError(file, f"{len(cells)} values where the header has {len(names)} columns",
                                  column=names[-1], row=row)
        vals = []
        for col, j in zip(wanted, index):
            if j >= len(cells) or not cells[j].strip():
                raise CenterlineError(file, "missing value" + (f" (the row has {len(cells)} values, the header "
                                                               f"{len(names)} columns)" if j >= len(cells) else ""),
                                      column=col, row=row)
            v = finite_cell(cells[j], file, col, row, CenterlineError)
            if col in WIDTH_COLUMNS and v < 0:
                raise CenterlineError(file, f"negative track width {v:g} m", column=col, row=row)
            vals.append(v)
        values.append(vals)
        rows.append(row)
    data = np.array(values, float).reshape(len(values), len(wanted))
    return _RawCenterline(file, data[:, :2], data[:, 2:4] if all(have_w) else None, np.array(rows, int), header_row)


def to_ned(points: np.ndarray, axes: str) -> np.ndarray:
    """(x, y) in the file's axes -> (north, east)."""
    if axes == "x_east_y_north":
        return np.column_stack([points[:, 1], points[:, 0]])
    if axes == "x_north_y_east":
        return np.array(points, float)
    raise ValueError(f"unknown axes {axes!r}: choose one of {', '.join(AXES)}")


def _row_range(rows: np.ndarray) -> str | int:
    if len(rows) == 0:
        return "none"
    return int(rows[0]) if len(rows) == 1 else f"{int(rows[0])}-{int(rows[-1])}"


def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def find_self_intersection(points: np.ndarray, closed: bool) -> tuple[int, int] | None:
    """The first pair (i, j), i < j, of non-adjacent segments of the polygon that cross or touch;
    segment k joins point k to point k + 1 (the last, on a closed polygon, joins the last point to the
    first). None if there is none."""
    P = np.asarray(points, float)
    Q = np.roll(P, -1, axis=0) if closed else P[1:]
    A = P[:len(Q)]
    n = len(A)
    # scale for the touching tolerance
    eps = 1e-12 * max(1.0, float(np.abs(P).max())) ** 2
    for i in range(n - 2):
        j0 = i + 2
        j1 = n - 1 if (closed and i == 0) else n  # the closing segment is adjacent to segment 0
        if j1 <= j0:
            continue
        ax, ay = A[i]
        bx, by = Q[i]
        cx, cy = A[j0:j1, 0], A[j0:j1, 1]
        dx, dy = Q[j0:j1, 0], Q[j0:j1, 1]
        # bounding boxes first
        near = ((np.minimum(cx, dx) <= max(ax, bx)) & (np.maximum(cx, dx) >= min(ax, bx))
                & (np.minimum(cy, dy) <= max(ay, by)) & (np.maximum(cy, dy) >= min(ay, by)))
        if not near.any():
            continue
        k = np.flatnonzero(near)
        cx, cy, dx, dy = cx[k], cy[k], dx[k], dy[k]
        o1 = _orient(ax, ay, bx, by, cx, cy)
        o2 = _orient(ax, ay, bx, by, dx, dy)
        o3 = _orient(cx, cy, dx, dy, ax, ay)
        o4 = _orient(cx, cy, dx, dy, bx, by)
        proper = (o1 * o2 < -eps) & (o3 * o4 < -eps)
        # touching / collinear overlap (bounding boxes already overlap)
        touch = (np.abs(o1) <= eps) | (np.abs(o2) <= eps) | (np.abs(o3) <= eps) | (np.abs(o4) <= eps)
        touch &= (o1 * o2 <= eps) & (o3 * o4 <= eps)
        hit = np.flatnonzero(proper | touch)
        if hit.size:
            return i, int(j0 + k[hit[0]])
    return None


def estimate_noise(points: np.ndarray, closed: bool) -> float:
    """Standard deviation [m] of independent noise in each coordinate of the points, estimated from
    their fifth differences: noise of deviation sigma gives fifth differences of deviation
    sigma sqrt(252) (252 = C(10, 5)), while a smooth curve sampled every h metres contributes only
    about h^5 times its fifth derivative (a circle of radius R: R (h/R)^5, 5e-4 m for R = 50 m,
    h = 5 m); the median absolute deviation (scaled by 1.4826 to a standard deviation) ignores the few
    tight corners and curvature steps where that is not small. 0 with fewer than 6 points."""
    P = np.asarray(points, float)
    d5 = np.diff(np.vstack([P, P[:5]]) if closed else P, n=5, axis=0).ravel()
    if d5.size == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(d5 - np.median(d5))) / math.sqrt(252.0))


def coordinate_resolution(values: np.ndarray) -> float:
    """The step [m] the coordinates are rounded to: the largest power of ten from 1 m down to 1e-9 m
    of which every value is a whole multiple (the last digit the file writes); 0 when none is (the
    values carry full precision)."""
    v = np.asarray(values, float).ravel()
    if v.size == 0:
        return 0.0
    for k in range(0, 10):
        q = 10.0 ** -k
        r = v / q
        if np.all(np.abs(r - np.round(r)) <= 1e-4 + 1e-12 * np.abs(r)):
            return q
    return 0.0


@dataclass(frozen=True)
class AutoSmoothing:
    """How smoothing="auto" chose its RMS distance (choose_auto_smoothing)."""

    smoothing_m: float          # the RMS distance the spline may keep from the points
    noise_m: float              # estimate_noise at the points' spacing
    noise_2h_m: float           # the same from every other point (twice the spacing); nan with too few points
    rounding_m: float           # coordinate_resolution of the file (0: full precision)
    rounding_noise_m: float     # its RMS error, rounding_m / sqrt(12)
    fallback: str | None        # why the noise estimate was not used (None: it was)


def noise_at_twice_the_spacing(points: np.ndarray, closed: bool) -> float:
    """estimate_noise from every other point (both phases pooled): independent noise gives the same
    value as at the full spacing, while the track's own shape grows in fifth differences with the
    spacing (as h^5 on a smooth bend, as h at a kink). nan with fewer than 12 points."""
    P = np.asarray(points, float)
    if len(P) < 12:
        return math.nan
    d5 = []
    for phase in (0, 1):
        Q = P[phase::2]
        d5.append(np.diff(np.vstack([Q, Q[:5]]) if closed else Q, n=5, axis=0).ravel())
    d = np.concatenate(d5)
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / math.sqrt(252.0))


def choose_auto_smoothing(points: np.ndarray, closed: bool, file_values: np.ndarray | None = None) -> AutoSmoothing:
    """smoothing="auto": the points' noise estimate (estimate_noise), but never below the noise of the
    file's own rounding (coordinate_resolution / sqrt(12): on exact points rounded to the millimetre the
    fifth differences are mostly exact zeros, the estimate 0, and an interpolating spline puts the rounding
    into the curvature, amplified by 1/spacing^2), and not at all when the estimate measures the track's
    shape instead of noise: with fewer than AUTO_MIN_POINTS points, or when the estimate from every other
    point is more than AUTO_SCALE_RATIO times the one from all points (noise_at_twice_the_spacing). Then the
    smoothing is the rounding noise alone (the spline nearly interpolates) and `fallback` says why."""
    P = np.asarray(points, float)
    noise = estimate_noise(P, closed)
    noise_2h = noise_at_twice_the_spacing(P, closed)
    q = coordinate_resolution(P if file_values is None else file_values)
    q_noise = q / math.sqrt(12.0)
    fallback = None
    if len(P) < AUTO_MIN_POINTS:
        fallback = (f"{len(P)} points are too few to tell noise from the track's shape (auto needs at least "
                    f"{AUTO_MIN_POINTS})")
    elif noise > q_noise and noise_2h > AUTO_SCALE_RATIO * noise:
        fallback = (f"the noise estimate {noise:.3g} m grows to {noise_2h:.3g} m from every other point: it "
                    f"measures the track's shape (too few points per corner), not noise")
    if fallback is not None:
        return AutoSmoothing(q_noise, noise, noise_2h, q, q_noise, fallback)
    return AutoSmoothing(max(noise, q_noise), noise, noise_2h, q, q_noise, None)


def three_point_curvature(points: np.ndarray, closed: bool) -> np.ndarray:
    """Signed curvature of the circle through every point and its two neighbours (north-east frame:
    positive for a right-hand bend); NaN at the ends of an open polygon."""
    P = np.asarray(points, float)
    a, b, c = np.roll(P, 1, axis=0), P, np.roll(P, -1, axis=0)
    ab, bc, ac = b - a, c - b, c - a
    cross = ab[:, 0] * bc[:, 1] - ab[:, 1] * bc[:, 0]
    den = np.hypot(*ab.T) * np.hypot(*bc.T) * np.hypot(*ac.T)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(den > 0, 2.0 * cross / den, np.nan)
    if not closed:
        k[0] = k[-1] = np.nan
    return k


# ------------------------------------------------------------------------------------ the track


@dataclass
class CenterlineReport:
    """What the loader measured (lengths in m, curvature in 1/m, stations along the smoothed path)."""

    file: str
    axes: str
    closed: bool
    closed_decided_from_data: bool
    n_points: int
    dropped_repeated_first_point: bool
    closing_gap_m: float
    median_point_spacing_m: float
    length_m: float
    polygon_length_m: float
    degree: int
    smoothing_m: float | None        # the RMS distance used (None when spline_s was given)
    smoothing_auto: bool             # smoothing_m is the noise estimate
    noise_estimate_m: float          # estimate_noise of the points
    spline_s: float
    ds_m: float
    max_abs_curvature_1_m: float
    station_of_max_curvature_m: float
    min_radius_m: float
    max_curvature_bend: str
    raw_max_abs_curvature_1_m: float
    raw_max_curvature_row: int
    deviation_max_m: float
    deviation_max_row: int
    deviation_max_station_m: float
    deviation_rms_m: float
    has_widths: bool
    min_width_right_m: float | None = None
    min_width_left_m: float | None = None
    rounding_m: float = 0.0                  # coordinate_resolution of the file
    noise_estimate_2h_m: float = math.nan    # noise_at_twice_the_spacing
    auto_fallback: str | None = None         # why auto did not use the noise estimate
    points_max_abs_curvature_1_m: float = math.nan  # the points' own (_curvature_overshoot)
    curvature_overshoot: float = math.nan    # max |kappa| of the path / the points' own - 1
    points_curvature_median: bool = False    # the points' own is a running median (dense points)
    warnings: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        return dict(self.__dict__)

    def lines(self) -> list[str]:
        """A short human-readable account."""
        out = [f"{self.file}: {self.n_points} points ({'closed' if self.closed else 'open'}"
               f"{', decided from the data' if self.closed_decided_from_data else ''}), axes {self.axes}",
               f"length {self.length_m:.1f} m (polygon {self.polygon_length_m:.1f} m), median point spacing "
               f"{self.median_point_spacing_m:.2f} m",
               f"smoothing: degree {self.degree}, " + (f"{self.smoothing_m:.3g} m RMS" if self.smoothing_m is not None
                                                        else "scipy's s given") + f" (scipy s = {self.spline_s:.4g}"
               + ((", auto: the file's rounding alone, see the warning" if self.auto_fallback else
                   ", auto: the points' noise estimate" + (f", at least the file's rounding "
                                                          f"{self.rounding_m:g} m / sqrt(12)" if self.rounding_m else ""))
                  if self.smoothing_auto else f"; the points' noise estimate is {self.noise_estimate_m:.3g} m") + ")",
               (f"max |curvature| {self.max_abs_curvature_1_m:.4f} 1/m (radius {self.min_radius_m:.2f} m, "
                f"{self.max_curvature_bend}-hand) at station {self.station_of_max_curvature_m:.1f} m"
                if self.max_abs_curvature_1_m > 0 else "max |curvature| 0: a straight")
               + f"; raw three-point {self.raw_max_abs_curvature_1_m:.4f} 1/m at row {self.raw_max_curvature_row}",
               f"deviation of the smoothed path from the points: max {self.deviation_max_m:.3f} m at row "
               f"{self.deviation_max_row} (station {self.deviation_max_station_m:.1f} m), "
               f"RMS {self.deviation_rms_m:.3f} m"]
        if self.has_widths:
            out.append(f"track widths: right >= {self.min_width_right_m:.2f} m, left >= {self.min_width_left_m:.2f} m")
        if self.curvature_overshoot > CURVATURE_OVERSHOOT_NOTE:
            out.append(f"note: the smoothed path's max |curvature| is {100 * self.curvature_overshoot:.0f} % above the "
                       f"points' own ({self.points_max_abs_curvature_1_m:.4f} 1/m, "
                       + (f"median of {CURVATURE_MEDIAN_POINTS} three-point circles" if self.points_curvature_median
                          else "the largest three-point circle") + "): a smooth spline overshoots where the given "
                       "curvature jumps (a straight meeting an arc, an S changing direction) or a corner has few "
                       "points, and the desired "
                       "lateral acceleration v^2 kappa follows it")
        out += [f"warning: {w}" for w in self.warnings]
        return out


@dataclass
class CenterlineTrack:
    """A loaded centreline: the smoothed Path (north-east frame), the widths on its stations and the
    given points with what the loader measured on them."""

    path: RoadPath
    report: CenterlineReport
    points: np.ndarray                 # (m, 2) given points, north-east, in driving order
    rows: np.ndarray                   # file line of each point
    point_station: np.ndarray          # station of each point's projection on the smoothed path
    deviation: np.ndarray              # signed distance of each point from the smoothed path (+ right)
    raw_curvature: np.ndarray          # three-point curvature at each point (NaN at open ends)
    point_widths: np.ndarray | None    # (m, 2) right, left as given (sides in driving order)
    w_right: np.ndarray | None         # on path.s
    w_left: np.ndarray | None

    @property
    def has_widths(self) -> bool:
        return self.w_right is not None

    def widths_at(self, s) -> tuple[np.ndarray, np.ndarray]:
        """(right, left) track width at station(s) s (wrapped on a closed track, clipped on an open one)."""
        if not self.has_widths:
            raise ValueError(f"{self.report.file}: the centreline has no track widths "
                             f"(columns {', '.join(WIDTH_COLUMNS)})")
        sw = self.path._wrap(s)
        return np.interp(sw, self.path.s, self.w_right), np.interp(sw, self.path.s, self.w_left)

    def deviation_at(self, s) -> np.ndarray:
        """The given points' signed offset (+ right) from the smoothed path at station(s) s, linear between
        the points (periodic on a closed track, the end values beyond an open one's end points)."""
        sw = self.path._wrap(s)
        if self.path.closed:
            return np.interp(sw, self.point_station, self.deviation, period=self.path.length)
        order = np.argsort(self.point_station, kind="stable")
        return np.interp(sw, self.point_station[order], self.deviation[order])

    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Right and left track edges on the path's stations, each (n, 2) north-east: the widths from the
        given points' centreline (deviation_at from the smoothed path)."""
        if not self.has_widths:
            raise ValueError(f"{self.report.file}: the centreline has no track widths")
        p = self.path
        nx, ny = -np.sin(p.psi), np.cos(p.psi)   # unit vector to the right of the path
        d = self.deviation_at(p.s)
        right = np.column_stack([p.x + (d + self.w_right) * nx, p.y + (d + self.w_right) * ny])
        left = np.column_stack([p.x + (d - self.w_left) * nx, p.y + (d - self.w_left) * ny])
        return right, left


def _arc_length_table(tck, m_intervals: int) -> tuple[np.ndarray, np.ndarray]:
    """Dense parameter grid and the arc length along it (composite Simpson on each pair of cells)."""
    n = 2 * SAMPLES_PER_INTERVAL * max(m_intervals, 1)
    u = np.linspace(0.0, 1.0, n + 1)
    dx, dy = splev(u, tck, der=1)
    speed = np.hypot(dx, dy)
    h = u[1] - u[0]
    # Simpson on [u_2k, u_2k+2]; the odd points by the trapezoid-corrected midpoint rule
    pair = h / 3.0 * (speed[0:-2:2] + 4.0 * speed[1:-1:2] + speed[2::2])
    s_even = np.concatenate([[0.0], np.cumsum(pair)])
    s = np.empty(n + 1)
    s[0::2] = s_even
    s[1::2] = s_even[:-1] + h / 12.0 * (5.0 * speed[0:-2:2] + 8.0 * speed[1:-1:2] - speed[2::2])
    return u, s


def _resample(tck, u_dense: np.ndarray, s_dense: np.ndarray, ds: float, closed: bool):
    """A spline (x(u), y(u)) sampled at a uniform station step: stations, positions, heading psi (from north,
    positive turning right), curvature kappa = d psi / d s (positive in a right-hand bend), the parameter
    speed |d(x, y)/du| and the parameter values."""
    length = float(s_dense[-1])
    n = max(2, int(math.ceil(length / ds)))
    st = np.linspace(0.0, length, n + 1)
    u = np.interp(st, s_dense, u_dense)
    x, y = (np.asarray(c) for c in splev(u, tck))
    dx, dy = (np.asarray(c) for c in splev(u, tck, der=1))
    ddx, ddy = (np.asarray(c) for c in splev(u, tck, der=2))
    if closed:
        x[-1], y[-1], dx[-1], dy[-1], ddx[-1], ddy[-1] = x[0], y[0], dx[0], dy[0], ddx[0], ddy[0]
    speed = np.hypot(dx, dy)
    psi = np.unwrap(np.arctan2(dy, dx))
    kappa = (dx * ddy - dy * ddx) / speed**3
    return st, x, y, psi, kappa, speed, u


CURVATURE_MEDIAN_POINTS = 5     # the points' own curvature: median of this many three-point curvatures
CURVATURE_MEDIAN_TURN = 0.5      # rad: ... where they turn less than this at their largest curvature
CURVATURE_OVERSHOOT_NOTE = 0.05  # the report notes an overshoot above this fraction


def _curvature_overshoot(kappa: np.ndarray, raw_k: np.ndarray, spacing: float) -> tuple[float, float, bool]:
    """(the points' own max |curvature|, how far the smoothed path's max |curvature| exceeds it as a
    fraction, whether the median was taken). The points' own: the largest running median of
    CURVATURE_MEDIAN_POINTS consecutive three-point curvatures (it keeps a step in curvature and drops the
    noise of single points) where the points are dense (that many of them turn less than
    CURVATURE_MEDIAN_TURN at the largest curvature, and there are AUTO_MIN_POINTS), else the largest
    three-point curvature (a corner of few points would be lost in the median)."""
    a = np.abs(raw_k[np.isfinite(raw_k)])
    if a.size == 0:
        return math.nan, math.nan, False
    w = CURVATURE_MEDIAN_POINTS
    dense = a.size >= max(AUTO_MIN_POINTS, w) and (w - 1) * spacing * float(a.max()) < CURVATURE_MEDIAN_TURN
    if dense:
        a = np.median(np.lib.stride_tricks.sliding_window_view(a, w), axis=1)
    ref = float(a.max())
    k = float(np.abs(kappa).max())
    return ref, (k / ref - 1.0 if ref > 0 else (0.0 if k == 0 else math.inf)), dense


def smooth_open_path(points: np.ndarray, ds: float = DEFAULT_DS, degree: int = DEFAULT_DEGREE,
                     description: str = "") -> tuple[RoadPath, np.ndarray]:
    """An open RoadPath through planar points (NED, in driving order, at least degree + 1 distinct ones) by the
    smoothing spline the loader uses, its smoothing set to the points' own noise (estimate_noise): e.g. a
    recorded trajectory, whose finite-difference curvature is too rough for a driver to follow. Returns the
    path and the station of each point along it."""
    pts = np.asarray(points, dtype=float)
    gaps = np.hypot(*np.diff(pts, axis=0).T)
    if len(pts) < degree + 1 or np.any(gaps <= 0) or not np.all(np.isfinite(pts)):
        raise ValueError(f"a smooth path needs at least {degree + 1} distinct, finite points in order")
    u_pts = np.concatenate([[0.0], np.cumsum(gaps)])
    u_pts /= u_pts[-1]
    noise = estimate_noise(pts, False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tck, _ = splprep([pts[:, 0], pts[:, 1]], u=u_pts, s=float(len(pts) * noise**2), k=degree, per=0, quiet=1)
    u_dense, s_dense = _arc_length_table(tck, len(pts) - 1)
    st, x, y, psi, kappa, _, _ = _resample(tck, u_dense, s_dense, ds, False)
    return RoadPath(st, x, y, psi, kappa, False, description), np.interp(u_pts, u_dense, s_dense)


def load_centerline(path: str | FilePath, axes: str = DEFAULT_AXES, closed: bool | None = None,
                    smoothing: float | str = DEFAULT_SMOOTHING, spline_s: float | None = None,
                    ds: float = DEFAULT_DS, degree: int = DEFAULT_DEGREE, reverse: bool = False) -> CenterlineTrack:
    """Reads a centreline CSV (see the module doc) and returns the smoothed track.

    axes: "x_east_y_north" (default) or "x_north_y_east"; closed: None decides from the data;
    smoothing: RMS distance [m] the spline may keep from the points, or "auto" (the points' noise
    estimate); ignored when spline_s, scipy's s, is given; ds: station step [m] of the Path;
    degree: spline degree (3 or 5);
    reverse: drive the rows in reverse order (the widths' sides swap).
    """
    file = FilePath(path)
    if axes not in AXES:
        raise ValueError(f"unknown axes {axes!r}: choose one of {', '.join(AXES)}")
    if degree not in (3, 5):
        raise ValueError(f"spline degree must be 3 or 5, got {degree}")
    if not (ds > 0 and math.isfinite(ds)):
        raise ValueError(f"station step ds must be positive, got {ds}")
    auto = isinstance(smoothing, str)
    if auto and smoothing != "auto":
        raise ValueError(f"smoothing must be 'auto' or an RMS distance in m, got {smoothing!r}")
    if not auto and not (smoothing >= 0 and math.isfinite(smoothing)):
        raise ValueError(f"smoothing must be a finite RMS distance >= 0 m, got {smoothing}")
    if spline_s is not None and not (spline_s >= 0 and math.isfinite(spline_s)):
        raise ValueError(f"spline_s must be finite and >= 0, got {spline_s}")
    raw = _read(file)
    pts = to_ned(raw.points, axes)
    rows = raw.rows
    widths = raw.widths
    if reverse:
        pts, rows = pts[::-1].copy(), rows[::-1].copy()
        widths = None if widths is None else widths[::-1, ::-1].copy()  # right <-> left
    m = len(pts)
    if m == 0:
        raise CenterlineError(file, f"no data rows after the header; a centreline needs at least {degree + 1} "
                                    f"points (open) or {degree + 2} (closed)", column=POINT_COLUMNS, row=raw.header_row)
    if m < 3:
        raise CenterlineError(file, f"{m} point(s); a centreline needs at least {degree + 1} points (open) or "
                                    f"{degree + 2} (closed) for a degree-{degree} spline", column=POINT_COLUMNS,
                              row=_row_range(np.sort(rows)))
    gaps = np.hypot(*np.diff(pts, axis=0).T)
    dup = np.flatnonzero(gaps < DUPLICATE_TOLERANCE)
    if dup.size:
        i = int(dup[0])
        r0, r1 = sorted((int(rows[i]), int(rows[i + 1])))
        raise CenterlineError(file, f"rows {r0} and {r1} are the same point ({gaps[i] * 1000:.3g} mm apart); "
                                    f"remove one", column=POINT_COLUMNS, row=r1)
    spacing = float(np.median(gaps))
    gap_close = float(np.hypot(*(pts[-1] - pts[0])))
    decided = closed is None
    if decided:
        closed = gap_close <= CLOSED_GAP_FACTOR * spacing
    dropped = False
    if closed and gap_close < DUPLICATE_TOLERANCE:
        pts, rows = pts[:-1], rows[:-1]
        widths = None if widths is None else widths[:-1]
        dropped, m = True, m - 1
        gap_close = float(np.hypot(*(pts[-1] - pts[0])))
    need = degree + 2 if closed else degree + 1
    if m < need:
        raise CenterlineError(file, f"{m} points; {'a closed' if closed else 'an open'} centreline needs at least "
                                    f"{need} for a degree-{degree} spline", column=POINT_COLUMNS,
                              row=_row_range(np.sort(rows)))
    hit = find_self_intersection(pts, closed)
    if hit is not None:
        i, j = hit
        a = (int(rows[i]), int(rows[(i + 1) % m]))
        b = (int(rows[j]), int(rows[(j + 1) % m]))
        raise CenterlineError(file, f"the centreline crosses itself: the segment from row {a[0]} to row {a[1]} "
                                    f"meets the segment from row {b[0]} to row {b[1]}",
                              column=POINT_COLUMNS, row=f"{a[0]} and {b[0]}")
    warn: list[str] = []
    if closed and gap_close > 3.0 * spacing:
        warn.append(f"closed, but the last point is {gap_close:.1f} m from the first ({spacing:.1f} m median spacing): "
                    f"the spline bridges the gap")

    # -- the smoothing spline (chord-length parameter)
    data = np.vstack([pts, pts[:1]]) if closed else pts
    chord = np.hypot(*np.diff(data, axis=0).T)
    u_pts = np.concatenate([[0.0], np.cumsum(chord)])
    polygon_length = float(u_pts[-1])
    u_pts /= polygon_length
    choice = choose_auto_smoothing(pts, bool(closed), raw.points)
    noise = choice.noise_m
    smoothing_m = None if spline_s is not None else (choice.smoothing_m if auto else float(smoothing))
    if auto and spline_s is None and choice.fallback is not None:
        warn.append(f"auto smoothing: {choice.fallback}; the spline interpolates the points within their "
                    f"rounding ({choice.smoothing_m:.3g} m RMS); give --smoothing METRES to smooth them")
    s_fit = float(m * smoothing_m**2) if spline_s is None else float(spline_s)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        (tck, _), fp, ier, msg = splprep([data[:, 0], data[:, 1]], u=u_pts, s=s_fit, k=degree,
                                         per=1 if closed else 0, full_output=1, quiet=1)
    if ier >= 10:
        raise CenterlineError(file, f"the smoothing spline could not be fitted ({msg})", column=POINT_COLUMNS)
    if ier > 0:
        warn.append(f"spline fit: {msg.strip()}")

    # -- resample at a uniform station step
    u_dense, s_dense = _arc_length_table(tck, len(data) - 1)
    st, x, y, psi, kappa, speed, u = _resample(tck, u_dense, s_dense, ds, bool(closed))
    length = float(s_dense[-1])
    bad = np.flatnonzero(~np.isfinite(kappa) | (speed <= 0))
    if bad.size:
        k = int(np.argmin(np.abs(u_pts[:m] - u[bad[0]])))
        raise CenterlineError(file, f"the smoothed centreline has a cusp at station {st[bad[0]]:.1f} m (near this "
                                    f"row): use less smoothing", column=POINT_COLUMNS, row=int(rows[k]))
    # the smoothed path, one sample per point spacing, must not cross itself either
    coarse = np.linspace(0.0, length, max(int(length / spacing), m) + 1)[:-1 if closed else None]
    cu = np.interp(coarse, s_dense, u_dense)
    hit = find_self_intersection(np.column_stack(splev(cu, tck)), bool(closed))
    if hit is not None:
        ka, kb = (int(np.argmin(np.abs(u_pts[:m] - cu[h]))) for h in hit)
        raise CenterlineError(file, f"the smoothed centreline crosses itself near stations {coarse[hit[0]]:.1f} m "
                                    f"and {coarse[hit[1]]:.1f} m: use less smoothing",
                              column=POINT_COLUMNS, row=f"{int(rows[ka])} and {int(rows[kb])}")
    path = RoadPath(st, x, y, psi, kappa, bool(closed), "")

    # -- the points against the smoothed path
    s_hint = np.interp(u_pts[:m], u_dense, s_dense)
    p_st = np.empty(m)
    dev = np.empty(m)
    for k in range(m):
        p_st[k], dev[k] = path.project(float(pts[k, 0]), float(pts[k, 1]), float(s_hint[k]),
                                       window=4.0 * spacing + 10.0)
    if closed:  # a point at station 0 projects onto the closing end of the path
        p_st = np.mod(p_st, length)
    p_st[np.abs(p_st) < 1e-9] = 0.0
    raw_k = three_point_curvature(pts, bool(closed))
    w_right = w_left = None
    if widths is not None:
        if closed:
            w_right = np.interp(st, p_st, widths[:, 0], period=length)
            w_left = np.interp(st, p_st, widths[:, 1], period=length)
        else:
            order = np.argsort(p_st, kind="stable")
            w_right = np.interp(st, p_st[order], widths[order, 0])
            w_left = np.interp(st, p_st[order], widths[order, 1])

    i_k = int(np.argmax(np.abs(kappa)))
    i_d = int(np.argmax(np.abs(dev)))
    i_r = int(np.nanargmax(np.abs(raw_k)))
    if widths is not None:
        inner = np.where(kappa > 0, w_right, w_left)
        fold = np.flatnonzero(inner * np.abs(kappa) >= 1.0)
        if fold.size:
            warn.append(f"the inner track edge folds over itself (width {inner[fold[0]]:.2f} m >= radius "
                        f"{1.0 / abs(kappa[fold[0]]):.2f} m) at station {st[fold[0]]:.1f} m")
        # the smoothed path lies -dev from each point (dev: the point's offset, + right): beyond the given
        # track where that exceeds the width on its side
        side_width = np.where(dev > 0, widths[:, 1], widths[:, 0])
        off_track = np.flatnonzero(np.abs(dev) > side_width)
        if off_track.size:
            k = int(off_track[np.argmax(np.abs(dev[off_track]) - side_width[off_track])])
            how = (f"scipy's s = {s_fit:g} now" if smoothing_m is None else
                   f"now {smoothing_m:.3g} m RMS{' (auto)' if auto else ''}") + "; 0 interpolates the points"
            raise CenterlineError(file, f"the smoothed centreline is {abs(dev[k]):.2f} m from the given point at "
                                        f"station {p_st[k]:.1f} m, beyond the track's {'left' if dev[k] > 0 else 'right'} "
                                        f"edge there (width {side_width[k]:.2f} m), so it would drive a different "
                                        f"track: use a smaller --smoothing ({how})",
                                  column=POINT_COLUMNS, row=int(rows[k]))
        half = 0.5 * np.minimum(widths[:, 0], widths[:, 1])
        far = np.flatnonzero(np.abs(dev) > np.maximum(half, 1e-9))
        if far.size:
            k = int(far[np.argmax(np.abs(dev[far]))])
            warn.append(f"the smoothed path is {abs(dev[k]):.2f} m from the point of row {int(rows[k])}, "
                        f"more than half its narrower track width: less smoothing? (the track limits are "
                        f"measured from the given points)")
    elif abs(dev[i_d]) > DEVIATION_WARNING_M:
        warn.append(f"the smoothed path is {abs(dev[i_d]):.2f} m from the point of row {int(rows[i_d])} (station "
                    f"{p_st[i_d]:.1f} m), more than {DEVIATION_WARNING_M:g} m: it may drive a different track "
                    f"(no track widths to judge it); a smaller --smoothing keeps closer to the points")
    overshoot = _curvature_overshoot(kappa, raw_k, spacing)
    report = CenterlineReport(
        file=str(file), axes=axes, closed=bool(closed), closed_decided_from_data=decided, n_points=m,
        dropped_repeated_first_point=dropped, closing_gap_m=gap_close, median_point_spacing_m=spacing,
        length_m=length, polygon_length_m=polygon_length if closed else float(np.sum(gaps)), degree=degree,
        smoothing_m=smoothing_m, smoothing_auto=auto and spline_s is None, noise_estimate_m=noise, spline_s=s_fit,
        ds_m=float(st[1] - st[0]),
        max_abs_curvature_1_m=float(abs(kappa[i_k])), station_of_max_curvature_m=float(st[i_k]),
        min_radius_m=float(1.0 / abs(kappa[i_k])) if kappa[i_k] != 0 else math.inf,
        max_curvature_bend="right" if kappa[i_k] > 0 else "left",
        raw_max_abs_curvature_1_m=float(abs(raw_k[i_r])), raw_max_curvature_row=int(rows[i_r]),
        deviation_max_m=float(abs(dev[i_d])), deviation_max_row=int(rows[i_d]),
        deviation_max_station_m=float(p_st[i_d]), deviation_rms_m=float(np.sqrt(np.mean(dev**2))),
        has_widths=widths is not None,
        min_width_right_m=None if widths is None else float(widths[:, 0].min()),
        min_width_left_m=None if widths is None else float(widths[:, 1].min()),
        rounding_m=choice.rounding_m, noise_estimate_2h_m=choice.noise_2h_m,
        auto_fallback=choice.fallback if auto and spline_s is None else None,
        points_max_abs_curvature_1_m=overshoot[0], curvature_overshoot=overshoot[1],
        points_curvature_median=overshoot[2],
        warnings=warn)
    desc = (f"centreline {file.name} ({m} points, {'closed' if closed else 'open'}, axes {axes}"
            f"{', reversed' if reverse else ''}; degree-{degree} smoothing spline, "
            + (f"{smoothing_m:.3g} m RMS{' (auto)' if auto else ''}" if spline_s is None else f"s = {spline_s:g}")
            + f"): {length:.1f} m, max |curvature| {report.max_abs_curvature_1_m:.4f} 1/m "
              f"(R {report.min_radius_m:.1f} m) "
              f"at station {report.station_of_max_curvature_m:.1f} m, deviation from the points max "
              f"{report.deviation_max_m:.3f} m (row {report.deviation_max_row}), RMS {report.deviation_rms_m:.3f} m")
    path = RoadPath(st, x, y, psi, kappa, bool(closed), desc)
    return CenterlineTrack(path=path, report=report, points=pts, rows=rows, point_station=p_st, deviation=dev,
                           raw_curvature=raw_k, point_widths=widths, w_right=w_right, w_left=w_left)


# ------------------------------------------------------------------------------- track limits


@dataclass
class Excursion:
    """One stretch of the trajectory outside the track (stations on the track, wrapped on a closed one)."""

    first_sample: int
    last_sample: int
    station_start_m: float
    station_end_m: float
    side: str                  # "right", "left" or "both"
    max_excursion_m: float     # how far beyond the edge (car half width included)
    station_of_max_m: float
    sample_of_max: int

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class TrackLimitsReport:
    """Whether a trajectory stays within the track widths; excursions beyond an edge are positive."""

    within: bool
    half_width_m: float
    n_samples: int
    n_outside: int
    max_excursion_m: float
    station_of_max_excursion_m: float
    sample_of_max_excursion: int
    side_of_max_excursion: str | None
    min_margin_m: float               # smallest distance left to an edge (negative: outside)
    station_of_min_margin_m: float
    samples_beyond_ends: int          # open track: samples projected before its start or past its end
    excursions: list[Excursion]
    station: np.ndarray = field(repr=False)   # per sample, continuous over laps
    offset: np.ndarray = field(repr=False)    # per sample, + right of the centreline
    excursion: np.ndarray = field(repr=False)  # per sample, >= 0

    def as_dict(self) -> dict:
        d = {k: v for k, v in self.__dict__.items() if not isinstance(v, np.ndarray)}
        d["excursions"] = [e.as_dict() for e in self.excursions]
        return d

    def lines(self) -> list[str]:
        if self.within:
            return [f"within the track limits (car half width {self.half_width_m:g} m): smallest margin "
                    f"{self.min_margin_m:.2f} m at station {self.station_of_min_margin_m:.1f} m"]
        out = [f"leaves the track in {len(self.excursions)} place(s) ({self.n_outside} of {self.n_samples} samples, "
               f"car half width {self.half_width_m:g} m); furthest {self.max_excursion_m:.2f} m beyond the "
               f"{self.side_of_max_excursion} edge at station {self.station_of_max_excursion_m:.1f} m"]
        out += [f"  stations {e.station_start_m:.1f}-{e.station_end_m:.1f} m ({e.side}): "
                f"up to {e.max_excursion_m:.2f} m "
                f"at {e.station_of_max_m:.1f} m" for e in self.excursions]
        return out


def track_limits(track: CenterlineTrack, X: np.ndarray, half_width: float = 0.0, s0: float | None = None,
                 window: float = 25.0) -> TrackLimitsReport:
    """Whether the trajectory's rear contact point (X[:, 0] north, X[:, 1] east) keeps within the track.

    A sample is outside when its lateral offset from the given points' centreline (its offset from the
    smoothed one less the points' deviation there, CenterlineTrack.deviation_at), plus `half_width` (the car's half
    width, so that the whole car must stay on the track), exceeds the width on that side. The samples
    are projected on the smoothed centreline one after the other (harness.manoeuvres.RoadPath.project_many,
    each search within +-window metres of the previous station; s0 seeds the first, None searches the
    whole track). On an open track, samples projected beyond its ends are counted in
    samples_beyond_ends and judged against the end widths. On a closed track an excursion across the
    lap's end and start (within `window` on the track) is one excursion, its first_sample > last_sample.
    """
    if not track.has_widths:
        raise ValueError(f"{track.report.file}: no track widths (columns {', '.join(WIDTH_COLUMNS)}), "
                         f"so no track limits to check")
    X = np.asarray(X, float)
    if X.ndim != 2 or X.shape[1] < 2 or X.shape[0] < 1:
        raise ValueError(f"trajectory must be an (n, >=2) array of states (x north, y east first), got shape {X.shape}")
    bad = np.flatnonzero(~np.isfinite(X[:, :2]).all(axis=1))
    if bad.size:
        raise ValueError(f"trajectory sample {int(bad[0])} has a non-finite position {X[bad[0], :2].tolist()}")
    if not (half_width >= 0 and math.isfinite(half_width)):
        raise ValueError(f"half_width must be >= 0 m, got {half_width}")
    p = track.path
    st, off = p.project_many(X[:, 0], X[:, 1], s0=s0, window=window)
    if p.closed:  # the first sample's station in [0, length) (a point at station 0 projects to the closing end)
        st = st - p.length * math.floor(st[0] / p.length + 1e-12)
    s_on = np.mod(st, p.length) if p.closed else st
    beyond = 0 if p.closed else int(np.sum((st < -1e-6) | (st > p.length + 1e-6)))
    w_r, w_l = track.widths_at(s_on)
    # the offset from the given points' centreline, not the smoothed one: the points lie track.deviation
    # (+ right) from the smoothed path, interpolated by station between them
    off = off - track.deviation_at(s_on)
    over_r = off + half_width - w_r      # > 0: beyond the right edge
    over_l = -off + half_width - w_l     # > 0: beyond the left edge
    worst = np.maximum(over_r, over_l)
    exc = np.maximum(worst, 0.0)
    outside = worst > 0
    excursions: list[Excursion] = []
    idx = np.flatnonzero(outside)
    if idx.size:
        breaks = np.flatnonzero(np.diff(idx) > 1)
        starts = np.concatenate([[idx[0]], idx[breaks + 1]])
        ends = np.concatenate([idx[breaks], [idx[-1]]])
        for a, b in zip(starts, ends):
            seg = slice(int(a), int(b) + 1)
            k = int(a) + int(np.argmax(exc[seg]))
            r_side, l_side = bool(np.any(over_r[seg] > 0)), bool(np.any(over_l[seg] > 0))
            excursions.append(Excursion(int(a), int(b), float(s_on[a]), float(s_on[b]),
                                        "both" if r_side and l_side else ("right" if r_side else "left"),
                                        float(exc[k]), float(s_on[k]), k))
        # a closed lap that ends where it started: an excursion across the lap's start and end is one place
        if (p.closed and len(excursions) > 1 and excursions[0].first_sample == 0
                and excursions[-1].last_sample == len(X) - 1):
            a, b = excursions[-1], excursions.pop(0)
            gap = abs((b.station_start_m - a.station_end_m + 0.5 * p.length) % p.length - 0.5 * p.length)
            if gap <= window:
                top = a if a.max_excursion_m >= b.max_excursion_m else b
                excursions[-1] = Excursion(a.first_sample, b.last_sample, a.station_start_m, b.station_end_m,
                                           a.side if a.side == b.side else "both", top.max_excursion_m,
                                           top.station_of_max_m, top.sample_of_max)
            else:
                excursions.insert(0, b)
    k_max = int(np.argmax(exc))
    k_min = int(np.argmax(worst))
    return TrackLimitsReport(
        within=not idx.size, half_width_m=float(half_width), n_samples=len(X), n_outside=int(idx.size),
        max_excursion_m=float(exc[k_max]), station_of_max_excursion_m=float(s_on[k_max]),
        sample_of_max_excursion=k_max,
        side_of_max_excursion=(("right" if over_r[k_max] >= over_l[k_max] else "left") if idx.size else None),
        min_margin_m=float(-worst[k_min]), station_of_min_margin_m=float(s_on[k_min]),
        samples_beyond_ends=beyond, excursions=excursions, station=st, offset=off, excursion=exc)


# -------------------------------------------------------------------------------------- plots


def plot_centerline(track: CenterlineTrack, out: str | FilePath, trajectory: np.ndarray | None = None,
                    limits: TrackLimitsReport | None = None, title: str | None = None) -> FilePath:
    """PNG with the track from above (north up, east right: given points, smoothed centreline, edges,
    the point of max curvature; optionally a trajectory and where it leaves the track) and the curvature
    against station (three-point curvature of the given points, the smoothed path's). Returns `out`."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = FilePath(out)
    p, r = track.path, track.report
    fig, (ax, axk) = plt.subplots(1, 2, figsize=(14, 6.5), gridspec_kw={"width_ratios": [1, 1.25]})
    if track.has_widths:
        right, left = track.edges()
        ax.plot(right[:, 1], right[:, 0], color="0.35", lw=0.8, label="track edges")
        ax.plot(left[:, 1], left[:, 0], color="0.35", lw=0.8)
    ax.plot(p.y, p.x, color="tab:blue", lw=1.0, label="smoothed centreline")
    ax.plot(track.points[:, 1], track.points[:, 0], ".", color="tab:orange", ms=2.5, label="given points")
    ax.annotate("start", (p.y[0], p.x[0]), xytext=(6, 6), textcoords="offset points", fontsize=8)
    k0 = min(len(p.s) - 1, max(1, int(round(10.0 / max(r.ds_m, 1e-9)))))
    ax.annotate("", xy=(p.y[k0], p.x[k0]), xytext=(p.y[0], p.x[0]), arrowprops={"arrowstyle": "->", "color": "k"})
    xm, ym = p.position_at(r.station_of_max_curvature_m)
    ax.plot([ym], [xm], "o", mfc="none", mec="tab:red", ms=9, label=f"max |curvature| (R {r.min_radius_m:.1f} m)")
    if trajectory is not None:
        T = np.asarray(trajectory, float)
        ax.plot(T[:, 1], T[:, 0], color="tab:green", lw=0.9, label="trajectory")
        if limits is not None and limits.n_outside:
            o = limits.excursion > 0
            ax.plot(T[o, 1], T[o, 0], "x", color="tab:red", ms=4, label="outside the track")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.legend(fontsize=8, loc="best")
    ax.set_title("track from above")
    ok = np.isfinite(track.raw_curvature)
    axk.plot(track.point_station[ok], track.raw_curvature[ok], ".", color="tab:orange", ms=3,
             label="given points (three-point circle)")
    axk.plot(p.s, p.kappa, color="tab:blue", lw=1.0, label="smoothed path")
    axk.axhline(0.0, color="0.6", lw=0.5)
    axk.plot([r.station_of_max_curvature_m], [p.curvature_at(r.station_of_max_curvature_m)], "o", mfc="none",
             mec="tab:red", ms=9)
    axk.set_xlabel("station [m]")
    axk.set_ylabel("curvature [1/m] (+ right-hand bend)")
    axk.set_title(f"max |curvature| {r.max_abs_curvature_1_m:.4f} 1/m at {r.station_of_max_curvature_m:.0f} m; "
                  f"deviation max {r.deviation_max_m:.3f} m, RMS {r.deviation_rms_m:.3f} m", fontsize=9)
    axk.legend(fontsize=8)
    fig.suptitle(title or f"{FilePath(r.file).name}: {r.length_m:.0f} m, "
                 + (f"smoothing {r.smoothing_m:.3g} m RMS" if r.smoothing_m is not None else f"s = {r.spline_s:g}")
                 + (" (auto)" if r.smoothing_auto else ""))
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
