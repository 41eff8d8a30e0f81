"""harness.centerline: what smoothing="auto" chooses (the file's rounding, too few points, the track's shape
taken for noise), a smoothed path that leaves the given track, track limits measured from the given points,
the curvature overshoot note."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from harness.centerline import (
    DEVIATION_WARNING_M,
    CenterlineError,
    coordinate_resolution,
    load_centerline,
    track_limits,
)

HEADER = "x_m,y_m,w_tr_right_m,w_tr_left_m"


def pieces_xy(pieces, spacing: float = 1.0) -> np.ndarray:
    """Points every ~spacing metres along straights (curvature 0) and arcs: pieces of (length, curvature),
    counter-clockwise positive in a map frame (x east, y north), starting at the origin heading east; the
    last point (back at the start on a closed circuit) dropped."""
    pts, x, y, h = [(0.0, 0.0)], 0.0, 0.0, 0.0
    for length, k in pieces:
        n = max(1, int(round(length / spacing)))
        for _ in range(n):
            step = length / n
            if k == 0.0:
                x, y = x + step * math.cos(h), y + step * math.sin(h)
            else:
                x, y = x + (math.sin(h + k * step) - math.sin(h)) / k, y - (math.cos(h + k * step) - math.cos(h)) / k
                h += k * step
            pts.append((x, y))
    return np.array(pts[:-1])


R_OVAL = 40.0
OVAL = [(math.pi * R_OVAL, 1 / R_OVAL), (150.0, 0.0), (math.pi * R_OVAL, 1 / R_OVAL), (150.0, 0.0)]
R_S, TH = 15.0, math.pi / 3
S_OVAL = [(math.pi * R_OVAL, 1 / R_OVAL), (20.0, 0.0), (R_S * TH, 1 / R_S), (R_S * TH, -1 / R_S), (60.0, 0.0),
          (math.pi * R_OVAL, 1 / R_OVAL), (60.0, 0.0), (R_S * TH, 1 / R_S), (R_S * TH, -1 / R_S), (20.0, 0.0)]


def write_mm(path: Path, xy: np.ndarray, widths: float | None = 4.0) -> Path:
    """The points rounded to the millimetre (the common layout), optionally with equal widths."""
    head = HEADER if widths is not None else "x_m,y_m"
    rows = [f"{a:.3f},{b:.3f}" + (f",{widths:.1f},{widths:.1f}" if widths is not None else "") for a, b in xy]
    path.write_text("\n".join([head] + rows) + "\n")
    return path


def test_coordinate_resolution():
    assert coordinate_resolution(np.array([0.0, 0.997, 12.5, -3.012])) == pytest.approx(1e-3)
    assert coordinate_resolution(np.array([0.0, 100.0, 200.0])) == 1.0
    assert coordinate_resolution(np.array([500000.997, 5400000.012])) == pytest.approx(1e-3)
    assert coordinate_resolution(np.array([0.1, math.pi])) == 0.0


def test_auto_smoothing_keeps_the_rounding_out_of_the_curvature(tmp_path):
    """Exact points 1 m apart rounded to the mm: the fifth differences are mostly exact zeros (estimate 0),
    so the fit would interpolate and put the rounding into the curvature (amplified as 1/spacing^2);
    auto smooths at least the rounding's RMS, 1 mm / sqrt(12). Inside the arcs (more than 5 m from a
    curvature step) the curvature then stays within 2 % of 1/R (0.8 % measured), while interpolating
    ripples it by more than 5 % (10 % measured)."""
    f = write_mm(tmp_path / "oval.csv", pieces_xy(OVAL))
    auto = load_centerline(f)
    r = auto.report
    assert r.noise_estimate_m < 1e-5 and r.rounding_m == pytest.approx(1e-3) and r.auto_fallback is None
    assert r.smoothing_m == pytest.approx(1e-3 / math.sqrt(12.0))
    assert "at least the file's rounding" in "\n".join(r.lines())

    def arc_error(tr):
        p = tr.path
        s = p.s * tr.report.polygon_length_m / p.length    # the polygon's stations ~ the true ones
        L = math.pi * R_OVAL
        ends = np.array([0.0, L, L + 150.0, 2 * L + 150.0, 2 * L + 300.0])
        arc = ((s < L) | ((s > L + 150.0) & (s < 2 * L + 150.0))) & (np.abs(s[:, None] - ends).min(axis=1) > 5.0)
        return float(np.abs(np.abs(p.kappa[arc]) * R_OVAL - 1.0).max())
    assert arc_error(auto) < 0.02
    assert arc_error(load_centerline(f, smoothing=0.0)) > 0.05
    # the overshoot at the straight-to-arc steps stays and is said (9 % measured)
    assert 0.05 < r.curvature_overshoot < 0.15 and r.points_curvature_median
    assert any(line.startswith("note:") and "overshoots where the given curvature jumps" in line for line in r.lines())


def test_auto_smoothing_does_not_take_the_shape_for_noise(tmp_path):
    """A 200 m square as 8 points: the noise estimate (28 m) is the corners; auto refuses it (too few
    points), interpolates within the file's rounding and says so; the path keeps to the points."""
    square = np.array([(0, 0), (100, 0), (200, 0), (200, 100), (200, 200), (100, 200), (0, 200), (0, 100)], float)
    f = tmp_path / "square8.csv"
    f.write_text("x_m,y_m\n" + "\n".join(f"{a:.0f},{b:.0f}" for a, b in square) + "\n")
    tr = load_centerline(f)
    r = tr.report
    assert r.noise_estimate_m > 20.0 and r.auto_fallback and "too few" in r.auto_fallback
    assert r.smoothing_m == pytest.approx(1.0 / math.sqrt(12.0))      # integer metres
    assert r.deviation_max_m < 0.5
    assert any("auto smoothing: 8 points are too few" in w for w in r.warnings)
    # 48 points 5 m apart around R 20 m semicircles: enough points, but the estimate grows ~50 fold from
    # every other point, so it measures the corners, not noise
    L, R, h = 60.0, 20.0, 5.0
    xy = pieces_xy([(L, 0.0), (math.pi * R, 1 / R), (L, 0.0), (math.pi * R, 1 / R)], spacing=h)
    tr = load_centerline(write_mm(tmp_path / "stadium.csv", xy))
    assert len(xy) >= 30 and tr.report.noise_estimate_2h_m > 2.0 * tr.report.noise_estimate_m
    assert "measures the track's shape" in tr.report.auto_fallback
    # noise of 5 cm on the 1 m oval: the estimate is kept (the same at twice the spacing)
    noisy = pieces_xy(OVAL) + np.random.default_rng(5).normal(0.0, 0.05, (len(pieces_xy(OVAL)), 2))
    tr = load_centerline(write_mm(tmp_path / "noisy.csv", noisy))
    assert tr.report.auto_fallback is None and tr.report.smoothing_m == pytest.approx(0.05, rel=0.15)


def test_a_smoothed_path_off_the_given_track_is_refused(tmp_path):
    """--smoothing 50 on the S-curve oval (widths 4 m) cuts its corners by ~70 m: refused, naming the
    row, the station, the deviation and --smoothing; without widths a warning above DEVIATION_WARNING_M."""
    xy = pieces_xy(S_OVAL)
    with pytest.raises(CenterlineError) as err:
        load_centerline(write_mm(tmp_path / "s.csv", xy), smoothing=50.0)
    msg = str(err.value)
    assert "row " in msg and "station" in msg and "beyond the track's" in msg and "--smoothing" in msg
    assert err.value.row is not None
    tr = load_centerline(write_mm(tmp_path / "s_nowidth.csv", xy, widths=None), smoothing=50.0)
    assert tr.report.deviation_max_m > 10.0
    assert any(f"more than {DEVIATION_WARNING_M:g} m" in w for w in tr.report.warnings)
    small = load_centerline(write_mm(tmp_path / "s_nowidth.csv", xy, widths=None))
    assert not any("more than" in w for w in small.report.warnings)


def test_track_limits_are_measured_from_the_given_points(tmp_path):
    """A smoothing of 0.2 m RMS moves the path up to ~0.5 m off the points of a coarse circuit; a trajectory
    along the given points themselves has offset 0 from the given centreline, so its margin is the width
    (4 m), not the width less the smoothed path's deviation."""
    xy = pieces_xy(S_OVAL, spacing=3.0)
    tr = load_centerline(write_mm(tmp_path / "s3.csv", xy), smoothing=0.2)
    assert tr.report.deviation_max_m > 0.3
    X = tr.points      # north, east
    lim = track_limits(tr, X, half_width=0.0)
    assert lim.within and lim.min_margin_m == pytest.approx(4.0, abs=0.02)
    # 3.7 m to the right of the given points everywhere: 0.3 m left to the right edge (the smoothed path's
    # own offset would say 0.3 m +- the deviation)
    nx, ny = -np.sin(tr.path.heading_at(tr.point_station)), np.cos(tr.path.heading_at(tr.point_station))
    shifted = X + 3.7 * np.column_stack([nx, ny])
    lim = track_limits(tr, shifted, half_width=0.0)
    assert lim.within and lim.min_margin_m == pytest.approx(0.3, abs=0.05)
    lim = track_limits(tr, shifted, half_width=0.5)
    assert not lim.within and lim.max_excursion_m == pytest.approx(0.2, abs=0.05)
    # the whole lap outside on the right: one excursion, across the lap's end and start
    assert len(lim.excursions) == 1 and lim.excursions[0].side == "right"


def test_an_excursion_across_the_lap_start_is_one_place(tmp_path):
    xy = pieces_xy(OVAL, spacing=2.0)
    tr = load_centerline(write_mm(tmp_path / "oval2.csv", xy))
    p = tr.path
    s = np.linspace(100.0, 100.0 + p.length, 800, endpoint=False)   # one lap from station 100
    x, y = p.position_at(s)
    psi = p.heading_at(s)
    wide = np.where(np.abs(np.mod(s, p.length) - 100.0) < 10.0, 4.5, 0.0)   # 4.5 m right near station 100
    X = np.column_stack([x - wide * np.sin(psi), y + wide * np.cos(psi)])
    lim = track_limits(tr, X, half_width=0.0, s0=100.0)
    assert not lim.within and len(lim.excursions) == 1, [e.as_dict() for e in lim.excursions]
    e = lim.excursions[0]
    assert e.first_sample > e.last_sample and e.max_excursion_m == pytest.approx(0.5, abs=0.05)
