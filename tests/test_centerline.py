"""harness.centerline: loading a circuit centreline CSV, its report, bad files, track limits."""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path as FilePath

import numpy as np
import pytest

from harness.centerline import (
    CenterlineError,
    find_self_intersection,
    load_centerline,
    plot_centerline,
    three_point_curvature,
    track_limits,
)

TRACKS = FilePath(__file__).resolve().parent.parent / "harness" / "data" / "tracks"
HAIRPIN_CSV = TRACKS / "hairpin_circuit.csv"
HEADER = "# x_m,y_m,w_tr_right_m,w_tr_left_m"


def write_csv(path: FilePath, xy: np.ndarray, widths: tuple[float, float] | np.ndarray | None = (2.0, 6.0),
              header: str = HEADER) -> FilePath:
    lines = [header if widths is not None else header.split(",w_tr")[0]]
    for k, (a, b) in enumerate(xy):
        if widths is None:
            lines.append(f"{a:.6f},{b:.6f}")
        else:
            wr, wl = widths[k] if isinstance(widths, np.ndarray) else widths
            lines.append(f"{a:.6f},{b:.6f},{wr:.4f},{wl:.4f}")
    path.write_text("\n".join(lines) + "\n")
    return path


def circle_xy(radius: float = 50.0, spacing: float = 5.0, centre=(0.0, 0.0), repeat_first: bool = False) -> np.ndarray:
    """A counter-clockwise circle in a map frame (x east, y north), starting due east of the centre."""
    n = int(round(2 * math.pi * radius / spacing))
    t = np.arange(n + (1 if repeat_first else 0)) * 2 * math.pi / n
    return np.column_stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)])


@pytest.fixture(scope="module")
def circuit_module():
    spec = importlib.util.spec_from_file_location("make_hairpin_circuit", TRACKS / "make_hairpin_circuit.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# ------------------------------------------------------------------------------ known shapes


def test_circle_curvature_length_and_closure(tmp_path):
    R = 50.0
    f = write_csv(tmp_path / "circle.csv", circle_xy(R))
    tr = load_centerline(f, smoothing=0.0)
    p = tr.path
    assert tr.report.closed and tr.report.closed_decided_from_data
    # counter-clockwise seen from above = a left-hand bend: negative curvature in the FMU's frame
    assert np.allclose(p.kappa, -1.0 / R, rtol=1e-4)
    assert tr.point_station[0] == pytest.approx(0.0, abs=1e-9)
    assert np.all(np.diff(tr.point_station) > 0)
    # the default: the points are exact (6 decimals); the noise estimate is the circle's own fifth
    # differences, about R (h/R)^5 / sqrt(252), so the fit nearly interpolates
    default = load_centerline(f)
    h = 2 * math.pi * R / len(circle_xy(R))
    assert default.report.smoothing_auto and default.report.noise_estimate_m < 1.5 * R * (h / R) ** 5 / math.sqrt(252)
    # a ripple of the deviation's size (0.08 mm measured) at the knots' spacing (~2 h): 1.1e-4 measured
    assert default.report.deviation_max_m < 1e-4
    assert np.allclose(default.path.kappa, -1.0 / R, rtol=1e-4 * (2 * math.pi / (2 * h)) ** 2 * R)
    # 1 cm RMS: scipy's few knots ripple the curvature (0.5 % measured), its integral stays one turn
    rippled = load_centerline(f, smoothing=0.01)
    assert np.allclose(rippled.path.kappa, -1.0 / R, rtol=0.01)
    assert rippled.report.deviation_rms_m <= 0.0101
    assert np.trapezoid(rippled.path.kappa, rippled.path.s) == pytest.approx(-2 * math.pi, rel=1e-9)
    assert p.length == pytest.approx(2 * math.pi * R, rel=1e-5)
    assert (p.x[-1], p.y[-1]) == (p.x[0], p.y[0])
    assert np.allclose(np.diff(p.s), p.s[1] - p.s[0])
    # heading continuous, one full left turn
    assert p.psi[-1] - p.psi[0] == pytest.approx(-2 * math.pi, abs=1e-6)
    # first point due east of the centre, heading north (psi = 0) on a counter-clockwise circle
    assert (p.x[0], p.y[0]) == pytest.approx((0.0, R), abs=1e-9)
    assert math.cos(p.psi[0]) == pytest.approx(1.0, abs=1e-6)
    assert tr.report.min_radius_m == pytest.approx(R, rel=1e-4)
    assert tr.report.max_curvature_bend == "left"
    assert tr.report.deviation_max_m < 0.01
    assert np.nanmax(np.abs(tr.raw_curvature + 1.0 / R)) < 1e-3 / R


def test_ellipse_max_curvature_and_station(tmp_path):
    a, b = 120.0, 60.0   # semi-axes east and north
    n = 180
    t = np.arange(n) * 2 * math.pi / n
    xy = np.column_stack([a * np.cos(t), b * np.sin(t)])
    tr = load_centerline(write_csv(tmp_path / "ellipse.csv", xy), smoothing=0.0)
    p = tr.path
    # curvature at parameter t: a b / (a^2 sin^2 t + b^2 cos^2 t)^(3/2); max a / b^2 at the ends of the major axis
    assert tr.report.max_abs_curvature_1_m == pytest.approx(a / b**2, rel=2e-3)
    assert np.abs(p.kappa).min() == pytest.approx(b / a**2, rel=2e-3)
    x_max, y_max = p.position_at(tr.report.station_of_max_curvature_m)
    assert abs(y_max) == pytest.approx(a, abs=0.05)     # east = +-a
    assert x_max == pytest.approx(0.0, abs=0.5)
    # the whole curvature profile against the exact one at the curve's own points
    t_of = np.arctan2(p.x / b, p.y / a)
    exact = -a * b / (a**2 * np.sin(t_of) ** 2 + b**2 * np.cos(t_of) ** 2) ** 1.5
    assert np.max(np.abs(p.kappa - exact)) < 2e-3 * a / b**2


def test_hairpin_circuit_radii_and_widths(circuit_module, tmp_path):
    true_path, arcs = circuit_module.circuit()
    for smoothing, tol in ((0.0, 0.025), (None, 0.025), (0.01, 0.04)):   # measured 2.1 %, 1.6 %, 3.7 %
        kwargs = {} if smoothing is None else {"smoothing": smoothing}
        tr = load_centerline(HAIRPIN_CSV, **kwargs)
        p, r = tr.path, tr.report
        assert r.closed and r.closed_decided_from_data and not r.dropped_repeated_first_point
        assert p.length == pytest.approx(true_path.length, abs=0.2)
        for name, s0, s1, radius in arcs:   # middle half of every arc: the known radius
            sel = (p.s > s0 + 0.25 * (s1 - s0)) & (p.s < s1 - 0.25 * (s1 - s0))
            assert np.max(np.abs(p.kappa[sel] * radius - 1.0)) < tol, (name, smoothing)
        name, s0, s1, radius = next(a for a in arcs if a[0] == circuit_module.HAIRPIN)
        assert s0 - 10 < r.station_of_max_curvature_m < s1 + 10
        assert r.min_radius_m == pytest.approx(radius, rel=0.05)
        assert r.max_curvature_bend == "right"
        # widths: the hairpin's on its arc, the others on the main straight
        mid = np.argmin(np.abs(p.s - 0.5 * (s0 + s1)))
        assert (tr.w_right[mid], tr.w_left[mid]) == pytest.approx(
            (circuit_module.HAIRPIN_WIDTH_RIGHT, circuit_module.HAIRPIN_WIDTH_LEFT))
        assert tr.widths_at(50.0) == pytest.approx((circuit_module.WIDTH_RIGHT, circuit_module.WIDTH_LEFT))
    # the data file is what the documented script writes
    assert HAIRPIN_CSV.read_text() == circuit_module.write(tmp_path / "c.csv").read_text()


def test_smoothing_reduces_noise_and_reports_deviation(tmp_path):
    rng = np.random.default_rng(3)
    xy = circle_xy(80.0) + rng.normal(0.0, 0.05, (101, 2))
    f = write_csv(tmp_path / "noisy.csv", xy)
    raw = load_centerline(f, smoothing=0.0)
    smooth = load_centerline(f, smoothing=0.05)
    err_raw = np.sqrt(np.mean((raw.path.kappa + 1 / 80.0) ** 2))
    err_smooth = np.sqrt(np.mean((smooth.path.kappa + 1 / 80.0) ** 2))
    assert err_smooth < 0.2 * err_raw
    assert raw.report.deviation_max_m < 1e-3
    assert smooth.report.deviation_rms_m == pytest.approx(0.05, rel=0.3)
    # the reported deviation is the distance of each point from the smoothed path
    k = int(np.argmax(np.abs(smooth.deviation)))
    assert smooth.report.deviation_max_row == smooth.rows[k]
    ss = smooth.point_station[k] + np.arange(-2.0, 2.0, 1e-3)
    xs, ys = smooth.path.position_at(ss)
    d = np.min(np.hypot(xs - smooth.points[k, 0], ys - smooth.points[k, 1]))
    assert abs(smooth.deviation[k]) == pytest.approx(d, abs=1e-4)
    # scipy's s given directly: the same fit
    same = load_centerline(f, spline_s=101 * 0.05**2)
    assert np.array_equal(same.path.kappa, smooth.path.kappa)


def test_auto_smoothing_follows_the_noise(tmp_path, circuit_module):
    true_path, _ = circuit_module.circuit()
    clean = load_centerline(HAIRPIN_CSV)
    assert clean.report.noise_estimate_m < 1e-3      # the file rounds to the millimetre
    d = np.loadtxt(HAIRPIN_CSV, delimiter=",", comments="#")
    d[:, :2] += np.random.default_rng(11).normal(0.0, 0.05, (len(d), 2))
    f = tmp_path / "noisy.csv"
    np.savetxt(f, d, delimiter=",", fmt="%.4f", header="x_m,y_m,w_tr_right_m,w_tr_left_m")
    auto = load_centerline(f)
    assert auto.report.smoothing_m == auto.report.noise_estimate_m == pytest.approx(0.05, rel=0.15)

    def kappa_error(tr):
        p = tr.path
        return np.sqrt(np.mean((p.kappa - true_path.curvature_at(p.s * true_path.length / p.length)) ** 2))
    assert kappa_error(auto) < kappa_error(load_centerline(f, smoothing=0.0)) / 3
    with pytest.raises(ValueError, match="'auto' or an RMS distance"):
        load_centerline(f, smoothing="strong")


# ----------------------------------------------------------------------- axes, closed, sides


def test_axes_flag_mirrors(tmp_path):
    xy = circle_xy(40.0, centre=(100.0, -30.0))
    xy[:, 0] *= 1.5   # an ellipse, so that the swap is not a symmetry of the shape
    f = write_csv(tmp_path / "e.csv", xy)
    a = load_centerline(f, axes="x_east_y_north")
    b = load_centerline(f, axes="x_north_y_east")
    assert np.allclose(a.points, b.points[:, ::-1])
    assert a.path.length == pytest.approx(b.path.length, rel=1e-12)
    assert np.allclose(a.path.x, b.path.y) and np.allclose(a.path.y, b.path.x)
    assert np.allclose(a.path.kappa, -b.path.kappa)        # the mirror image bends the other way
    assert a.report.max_curvature_bend == "left" and b.report.max_curvature_bend == "right"
    with pytest.raises(ValueError, match="unknown axes"):
        load_centerline(f, axes="x_up_y_left")


def test_open_and_closed(tmp_path):
    R = 50.0
    circle = write_csv(tmp_path / "c.csv", circle_xy(R))
    closed = load_centerline(circle)
    forced_open = load_centerline(circle, closed=False)
    assert closed.path.closed and not forced_open.path.closed
    # one spacing short (less the open spline's end effects, 6 cm measured)
    assert forced_open.path.length == pytest.approx(closed.path.length * 62 / 63, abs=0.1)
    # a repeated first point is recognised and dropped
    rep = load_centerline(write_csv(tmp_path / "r.csv", circle_xy(R, repeat_first=True)))
    assert rep.report.dropped_repeated_first_point and rep.report.n_points == closed.report.n_points
    assert rep.path.length == pytest.approx(closed.path.length, rel=1e-9)
    # a half circle: open by the data
    half = load_centerline(write_csv(tmp_path / "h.csv", circle_xy(R)[:32]))
    assert not half.report.closed and half.report.closed_decided_from_data
    assert half.path.length == pytest.approx(31 * 2 * math.pi * R / 63, rel=1e-3)
    assert np.max(np.abs(half.path.kappa + 1 / R)) < 0.02 / R
    # forced closed: the spline bridges the gap, and says so
    bridged = load_centerline(write_csv(tmp_path / "h2.csv", circle_xy(R)[:32]), closed=True)
    assert bridged.path.closed and any("bridges the gap" in w for w in bridged.report.warnings)
    # open ends: the raw curvature is undefined there
    assert np.isnan(half.raw_curvature[0]) and np.isnan(half.raw_curvature[-1])


def _edge_radii(track, centre_ned):
    right, left = track.edges()
    return (np.hypot(right[:, 0] - centre_ned[0], right[:, 1] - centre_ned[1]),
            np.hypot(left[:, 0] - centre_ned[0], left[:, 1] - centre_ned[1]))


def test_width_sides(tmp_path):
    """Widths are the driver's right and left driving in row order, in the frame the axes declare.

    A counter-clockwise circle on a map (x east, y north) is a left-hand bend: the driver's right is
    the outside. Converting to north-east-down keeps that (a rotation, not a mirror); reversing the
    direction of travel swaps the sides, so the physical edges stay where they are."""
    R, wr, wl = 50.0, 2.0, 6.0
    f = write_csv(tmp_path / "c.csv", circle_xy(R), widths=(wr, wl))
    enu = load_centerline(f, smoothing=0.0)
    r_right, r_left = _edge_radii(enu, (0.0, 0.0))
    assert np.allclose(r_right, R + wr, atol=1e-3) and np.allclose(r_left, R - wl, atol=1e-3)
    # the edge points computed independently in the file's own map frame: right normal (t_y, -t_x)
    xy = circle_xy(R)
    t = np.roll(xy, -1, axis=0) - np.roll(xy, 1, axis=0)
    t /= np.hypot(*t.T)[:, None]
    right_file = xy + wr * np.column_stack([t[:, 1], -t[:, 0]])
    x, y = enu.path.position_at(enu.point_station)
    psi = enu.path.heading_at(enu.point_station)
    w_right, _ = enu.widths_at(enu.point_station)
    right_ned = np.column_stack([x - w_right * np.sin(psi), y + w_right * np.cos(psi)])
    assert np.allclose(right_ned[:, ::-1], right_file, atol=1e-3)
    # reversed: right and left swap, the edges stay in place
    rev = load_centerline(f, reverse=True, smoothing=0.0)
    assert rev.report.max_curvature_bend == "right"
    assert np.allclose(rev.w_right, wl) and np.allclose(rev.w_left, wr)
    rr, rl = _edge_radii(rev, (0.0, 0.0))
    assert np.allclose(rl, R + wr, atol=1e-3) and np.allclose(rr, R - wl, atol=1e-3)
    # varying widths follow the rows (by station) after the reversal
    n = len(xy)
    w = np.column_stack([np.linspace(1.0, 3.0, n), np.full(n, 5.0)])
    g = load_centerline(write_csv(tmp_path / "v.csv", xy, widths=w), reverse=True)
    assert np.allclose(g.point_widths, w[::-1, ::-1], atol=1e-4)   # the file keeps 4 decimals
    assert g.widths_at(g.point_station[10]) == pytest.approx((5.0, w[n - 11, 0]), abs=1e-3)


# ------------------------------------------------------------------------------- bad files


def _expect(path: FilePath, column, row, fragment: str, **kwargs) -> CenterlineError:
    with pytest.raises(CenterlineError) as info:
        load_centerline(path, **kwargs)
    msg = str(info.value)
    assert str(path) in msg, msg
    for c in ([column] if isinstance(column, str) else column or []):
        assert f"'{c}'" in msg, msg
    if row is not None:
        assert f"row {row}" in msg or f"rows {row}" in msg, msg
    assert fragment in msg, msg
    assert isinstance(info.value, ValueError)
    return info.value


GOOD_ROWS = [f"{50 * math.cos(t):.3f},{50 * math.sin(t):.3f},2,6" for t in np.arange(30) * 2 * math.pi / 30]


def _file(tmp_path, lines: list[str], name="bad.csv") -> FilePath:
    f = tmp_path / name
    f.write_text("\n".join(lines) + "\n")
    return f


def test_missing_and_empty_file(tmp_path):
    _expect(tmp_path / "nope.csv", None, None, "file not found")
    _expect(_file(tmp_path, [""], "empty.csv"), ["x_m", "y_m"], 1, "empty file")
    _expect(_file(tmp_path, ["# just a comment"], "comments.csv"), ["x_m", "y_m"], 1, "only comment lines")
    _expect(tmp_path, None, None, "is a directory")


def test_missing_column(tmp_path):
    _expect(_file(tmp_path, ["x_m,north,w_tr_right_m,w_tr_left_m"] + GOOD_ROWS), "y_m", 1, "missing column")
    _expect(_file(tmp_path, ["", "# comment", "# x_m,y_m,w_tr_right_m"] + GOOD_ROWS), "w_tr_left_m", 3,
            "need both")
    _expect(_file(tmp_path, ["x_m,y_m,x_m"] + GOOD_ROWS), "x_m", 1, "appears twice")
    _expect(_file(tmp_path, GOOD_ROWS), "x_m", 1, "no header row (row 1 holds numbers)")
    _expect(_file(tmp_path, ["x_m;y_m"] + [r.replace(",", ";") for r in GOOD_ROWS]), "x_m", 1, "comma separated")


def test_too_few_points(tmp_path):
    e = _expect(_file(tmp_path, [HEADER] + GOOD_ROWS[:5]), ["x_m", "y_m"], "2-6", "needs at least 6",
                closed=False)
    assert "5 points" in str(e)
    _expect(_file(tmp_path, [HEADER] + GOOD_ROWS[:5]), ["x_m", "y_m"], "2-6", "needs at least 7", closed=True)
    _expect(_file(tmp_path, [HEADER]), ["x_m", "y_m"], 1, "no data rows")
    _expect(_file(tmp_path, [HEADER] + GOOD_ROWS[:2]), ["x_m", "y_m"], "2-3", "at least")


def test_bad_cells(tmp_path):
    rows = list(GOOD_ROWS)
    cases = [
        (3, "12.0,nan,2,6", "y_m", "not finite"),
        (4, "12.0,inf,2,6", "y_m", "not finite"),
        (5, "-inf,1.0,2,6", "x_m", "not finite"),
        (6, "1.0,abc,2,6", "y_m", "'abc' is not a number"),
        (7, "1.0,2.0,2,", "w_tr_left_m", "missing value"),
        (8, "1.0,2.0,2", "w_tr_left_m", "missing value"),
        (9, "1.0,2.0,-0.5,6", "w_tr_right_m", "negative track width"),
        (10, "1.0,2.0,2,6,7", "w_tr_left_m", "5 values where the header has 4"),
    ]
    for row, line, column, fragment in cases:
        bad = list(rows)
        bad[row - 2] = line   # row 1 is the header
        _expect(_file(tmp_path, [HEADER] + bad, f"cell{row}.csv"), column, row, fragment)
    # comment and blank lines keep their line numbers
    bad = [HEADER, "# a comment", ""] + rows
    bad[7] = "1.0,x,2,6"
    _expect(_file(tmp_path, bad, "shifted.csv"), "y_m", 8, "'x' is not a number")


def test_duplicate_consecutive_points(tmp_path):
    rows = list(GOOD_ROWS)
    rows.insert(5, rows[4])   # lines 6 and 7
    e = _expect(_file(tmp_path, [HEADER] + rows), ["x_m", "y_m"], 7, "rows 6 and 7 are the same point")
    assert e.row == 7


def test_self_intersection(tmp_path):
    # a figure eight (lemniscate of Gerono), crossing itself at the origin
    tt = np.arange(80) * 2 * math.pi / 80 + 0.01
    eight = np.column_stack([100 * np.cos(tt), 50 * np.sin(2 * tt)])
    f = write_csv(tmp_path / "eight.csv", eight)
    P = eight[:, ::-1]
    hit = find_self_intersection(P, closed=True)
    assert hit is not None
    i, j = hit
    assert np.hypot(*P[i]) < 10 and np.hypot(*P[j]) < 10
    e = _expect(f, ["x_m", "y_m"], None, "crosses itself")
    assert f"from row {i + 2} to row {i + 3}" in str(e) and f"segment from row {j + 2} to row" in str(e)
    assert f"rows {i + 2} and {j + 2}" in str(e)
    # no crossing on a plain circle or a square; a bow tie crosses
    assert find_self_intersection(circle_xy(50.0), closed=True) is None
    assert find_self_intersection(np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]]), closed=True) is None
    assert find_self_intersection(np.array([[0, 0], [1, 1], [1, 0], [0, 1.0]]), closed=True) == (0, 2)
    # an open polyline that doubles back onto itself
    assert find_self_intersection(np.array([[0, 0], [2, 0], [2, 1], [1, -1.0]]), closed=False) == (0, 2)


def test_hairpin_legs_do_not_count_as_crossing(tmp_path):
    """A 10 m hairpin at 5 m spacing: the legs come within 20 m, and nothing crosses."""
    tr = load_centerline(HAIRPIN_CSV)
    assert find_self_intersection(tr.points, closed=True) is None


def test_three_point_curvature_sign():
    # a right-hand bend in the north-east frame: heading north, turning east
    P = np.array([[0.0, 0.0], [10 * math.sin(0.3), 10 * (1 - math.cos(0.3))],
                  [10 * math.sin(0.6), 10 * (1 - math.cos(0.6))]])
    k = three_point_curvature(P, closed=False)
    assert np.isnan(k[0]) and k[1] == pytest.approx(0.1, rel=1e-12)


# ----------------------------------------------------------------------------- track limits


def _offset_trajectory(track, stations, offsets):
    p = track.path
    x, y = p.position_at(stations)
    psi = p.heading_at(stations)
    return np.column_stack([x - offsets * np.sin(psi), y + offsets * np.cos(psi), np.zeros(len(stations))])


def test_track_limits_excursion_at_known_place(tmp_path):
    R = 50.0
    tr = load_centerline(write_csv(tmp_path / "c.csv", circle_xy(R), widths=(2.0, 6.0)))
    s = np.arange(0.0, 1.5 * tr.path.length, 0.25)     # one and a half laps
    # 3 m to the right between stations 100 and 120 of every lap (a cosine bump of 20 m)
    sl = np.mod(s, tr.path.length)
    bump = np.where((sl > 100) & (sl < 120), 3.0 * 0.5 * (1 - np.cos(2 * math.pi * (sl - 100) / 20)), 0.0)
    X = _offset_trajectory(tr, s, bump)
    lim = track_limits(tr, X)
    assert not lim.within
    assert len(lim.excursions) == 2            # one in each lap, at the same place
    e, e2 = lim.excursions
    assert e2.station_of_max_m == pytest.approx(e.station_of_max_m, abs=0.3)
    assert lim.station[e2.sample_of_max] == pytest.approx(tr.path.length + 110.0, abs=0.5)
    assert e.side == "right"
    assert e.max_excursion_m == pytest.approx(1.0, abs=0.01)
    assert e.station_of_max_m == pytest.approx(110.0, abs=0.5)
    # outside where the bump exceeds 2 m: 20/(2 pi) acos(1 - 4/3) around 110
    half = 20 / (2 * math.pi) * math.acos(1 - 2 * 2.0 / 3.0)
    assert e.station_start_m == pytest.approx(100 + half, abs=0.3)
    assert e.station_end_m == pytest.approx(120 - half, abs=0.3)
    assert lim.side_of_max_excursion == "right" and lim.max_excursion_m == pytest.approx(1.0, abs=0.01)
    # with the car's half width the excursion grows by it
    lim2 = track_limits(tr, X, half_width=0.8)
    assert lim2.max_excursion_m == pytest.approx(1.8, abs=0.01)
    assert lim2.excursions[0].station_start_m < e.station_start_m
    # to the left by the same bump: 6 m of width there, inside; by 7 m: 1 m outside on the left
    assert track_limits(tr, _offset_trajectory(tr, s, -bump)).within
    left = track_limits(tr, _offset_trajectory(tr, s, -7.0 / 3.0 * bump))
    assert left.excursions[0].side == "left" and left.max_excursion_m == pytest.approx(1.0, abs=0.01)
    inside = track_limits(tr, _offset_trajectory(tr, s, np.zeros_like(s)), half_width=0.5)
    assert inside.within and inside.min_margin_m == pytest.approx(1.5, abs=1e-3)
    assert "within the track limits" in inside.lines()[0]
    assert "leaves the track in 2 place(s)" in lim.lines()[0] and len(lim.lines()) == 3


def test_track_limits_on_the_hairpin_circuit(circuit_module):
    tr = load_centerline(HAIRPIN_CSV)
    _, arcs = circuit_module.circuit()
    _, s0, s1, _ = next(a for a in arcs if a[0] == circuit_module.HAIRPIN)
    apex = 0.5 * (s0 + s1)
    s = np.arange(1000.0, 1400.0, 0.5)
    # cuts the hairpin: 5 m to the inside (right, width 4 m) around its apex
    off = 5.0 * np.exp(-(((s - apex) / 6.0) ** 2))
    lim = track_limits(tr, _offset_trajectory(tr, s, off), half_width=0.0)
    assert [x.side for x in lim.excursions] == ["right"]
    assert lim.station_of_max_excursion_m == pytest.approx(apex, abs=0.5)
    assert lim.max_excursion_m == pytest.approx(1.0, abs=0.02)
    with pytest.raises(ValueError, match="non-finite"):
        track_limits(tr, np.array([[0.0, 0.0], [np.nan, 1.0]]))


def test_track_limits_needs_widths(tmp_path):
    tr = load_centerline(write_csv(tmp_path / "n.csv", circle_xy(50.0), widths=None))
    assert not tr.has_widths
    with pytest.raises(ValueError, match="no track widths"):
        track_limits(tr, np.zeros((3, 2)))


def test_plot(tmp_path):
    tr = load_centerline(HAIRPIN_CSV)
    s = np.arange(0.0, 600.0, 1.0)
    X = _offset_trajectory(tr, s, 6.0 * np.exp(-(((s - 300) / 10.0) ** 2)))
    out = plot_centerline(tr, tmp_path / "c.png", X, track_limits(tr, X))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000


def test_track_limits_on_an_open_track(tmp_path):
    R = 50.0
    tr = load_centerline(write_csv(tmp_path / "h.csv", circle_xy(R)[:32], widths=(2.0, 6.0)))
    assert not tr.path.closed
    s = np.arange(-10.25, tr.path.length + 10.0, 0.5)   # starts before the track and runs past its end
    lim = track_limits(tr, _offset_trajectory(tr, s, np.full(len(s), 1.0)))
    assert lim.within and lim.samples_beyond_ends == int(np.sum((s < 0) | (s > tr.path.length)))
    assert lim.station[0] == pytest.approx(-10.25, abs=2e-3)   # Path.project: along the first 0.1 m chord
    assert lim.min_margin_m == pytest.approx(1.0, abs=1e-3)


def test_smoothing_too_strong_is_refused(tmp_path):
    """A paper clip: two 100 m legs 6 m apart joined by 3 m-radius bends. Smoothed by metres, the
    smoothed path first strays from the points by more than half the track width (a warning), then
    crosses itself (refused)."""
    t = np.linspace(0.0, math.pi, 8)
    bend = np.column_stack([3.0 * np.cos(t), 3.0 * np.sin(t)])
    legs = np.arange(1, 21) * 5.0
    xy = np.vstack([np.column_stack([np.full(20, 3.0), -legs[::-1]]), bend,
                    np.column_stack([np.full(20, -3.0), -legs])])
    f = write_csv(tmp_path / "clip.csv", xy)
    assert load_centerline(f, smoothing=0.0, closed=True).report.deviation_max_m < 1e-3
    strayed = load_centerline(f, smoothing=2.0, closed=True)
    assert any("more than half its narrower track width" in w for w in strayed.report.warnings)
    with pytest.raises(CenterlineError) as info:
        load_centerline(f, smoothing=10.0, closed=True)
    msg = str(info.value)
    assert str(f) in msg and "'x_m', 'y_m'" in msg and "rows " in msg and "smoothed centreline crosses itself" in msg
