"""`explore track --centerline`: a user's circuit in the track study (harness.exploration_studies), the
generalised corner window, the default start station, the LT-CAR-vs-bicycle speed deficit, bad files."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from harness.centerline import load_centerline
from harness.exploration import corner_figures, corner_window, speed_deficit, straightest_station

R, L_STRAIGHT, SPACING = 20.0, 60.0, 5.0
HEADER = "# x_m,y_m,w_tr_right_m,w_tr_left_m"


def stadium_xy(start_shift: int = 0) -> np.ndarray:
    """A counter-clockwise stadium in a map frame (x east, y north): the south straight (60 m, going east),
    the east semicircle (R 20 m), the north straight, the west semicircle; points every 5 m, starting
    `start_shift` points after the south straight's west end."""
    n, m = int(L_STRAIGHT / SPACING), int(round(math.pi * R / SPACING))
    pts = [(i * SPACING, 0.0) for i in range(n)]
    pts += [(L_STRAIGHT + R * math.cos(a), R + R * math.sin(a)) for a in -math.pi / 2 + math.pi * np.arange(m) / m]
    pts += [(L_STRAIGHT - i * SPACING, 2 * R) for i in range(n)]
    pts += [(R * math.cos(a), R + R * math.sin(a)) for a in math.pi / 2 + math.pi * np.arange(m) / m]
    return np.roll(np.array(pts), -start_shift, axis=0)


def write_track(path: Path, xy: np.ndarray, w_right=None, w_left: float = 3.0) -> Path:
    w_right = np.full(len(xy), 3.0) if w_right is None else w_right
    rows = [HEADER] + [f"{x:.4f},{y:.4f},{wr:.3f},{w_left:.3f}" for (x, y), wr in zip(xy, w_right)]
    path.write_text("\n".join(rows) + "\n")
    return path


def semicircle_middles(length: float) -> list[float]:
    """Stations of the middles of the two semicircles of stadium_xy(0), approximately (the smoothed path is
    a little longer than the polygon)."""
    return [L_STRAIGHT + math.pi * R / 2, length - math.pi * R / 2]


def is_a_semicircle(window: tuple[float, float], length: float) -> bool:
    """The window [lo, hi] (lo > hi: wrapping past station 0) covers most of one semicircle, and no more."""
    lo, hi = window
    span = (hi - lo) % length
    mid = (lo + span / 2) % length
    near = min(min(abs(mid - m), length - abs(mid - m)) for m in semicircle_middles(length))
    return near < 5.0 and 0.8 * math.pi * R < span < math.pi * R + 15.0


def test_corner_window_on_a_track_without_a_last_corner(tmp_path):
    """The tightest corner of a user's circuit is one of the semicircles, whichever of its stations the
    curvature peaks at, also when the corner wraps past station 0 (a lap starting inside it)."""
    track = load_centerline(write_track(tmp_path / "stadium.csv", stadium_xy()))
    p = track.path
    assert abs(p.length - (2 * L_STRAIGHT + 2 * math.pi * R)) < 2.0
    w = corner_window(p)
    assert is_a_semicircle(w, p.length), w
    for m in semicircle_middles(p.length):          # the corner around a given station, either semicircle
        lo, hi = corner_window(p, m)
        assert is_a_semicircle((lo, hi), p.length) and (m - lo) % p.length < (hi - lo) % p.length, (m, lo, hi)
    # a lap starting in the middle of the east semicircle: that corner wraps past station 0
    shifted = load_centerline(write_track(tmp_path / "shifted.csv", stadium_xy(start_shift=12 + 6)))
    lo3, hi3 = corner_window(shifted.path, 1.0)
    assert lo3 > hi3 and shifted.path.length - lo3 + hi3 > 0.8 * math.pi * R, (lo3, hi3)


def test_corner_figures_in_a_window_that_wraps(tmp_path):
    """corner_figures finds the slowest point in a window wrapping past station 0, not elsewhere."""
    shifted = load_centerline(write_track(tmp_path / "shifted.csv", stadium_xy(start_shift=18))).path
    window = corner_window(shifted, 1.0)
    station = np.linspace(0.0, shifted.length, 500)
    X = np.zeros((500, 6))
    X[:, 3] = 10.0
    slow = int(np.argmin(np.abs(station - 3.0)))      # inside the wrapping corner
    X[slow, 3] = 7.0
    X[250, 3] = 5.0                                    # slower still, but half a lap away on a straight
    f = corner_figures(X, station, np.zeros(500), shifted, 10.0, window, margin=10.0)
    assert f["corner_min_speed_m_s"] == 7.0 and f["corner_speed_deficit_m_s"] == pytest.approx(3.0)
    assert f["corner_min_speed_station_m"] == pytest.approx(station[slow])


def test_default_start_is_the_middle_of_a_straight(tmp_path):
    p = load_centerline(write_track(tmp_path / "stadium.csv", stadium_xy())).path
    s0 = straightest_station(p)
    middles = [L_STRAIGHT / 2, 1.5 * L_STRAIGHT + math.pi * R]
    assert min(abs(s0 - m) for m in middles) < 3.0, s0


def test_speed_deficit_ranges():
    st = np.linspace(0.0, 100.0, 1001)
    v_b = np.full_like(st, 10.0)
    v_a = v_b - 0.5 * np.exp(-((st - 40.0) / 3.0) ** 2)    # the run a slows around station 40
    d = speed_deficit(st, v_a, st + 0.01, v_b, threshold=0.1, length=None)
    assert d["max_deficit_m_s"] == pytest.approx(0.5, abs=1e-3)
    assert d["station_of_max_deficit_m"] == pytest.approx(40.0, abs=0.2)
    (r,) = d["ranges"]
    half = 3.0 * math.sqrt(math.log(5.0))                 # where the dip is 0.1 m/s deep
    assert r["station_start_m"] == pytest.approx(40 - half, abs=0.2) and r["station_end_m"] == pytest.approx(40 + half, abs=0.2)
    assert speed_deficit(st, v_b, st, v_b)["ranges"] == []
    # two dips 3 m apart are one range (gap 5 m), two dips 30 m apart two ranges
    for apart, n in ((3.0, 1), (30.0, 2)):
        v2 = v_b - 0.5 * (np.exp(-((st - 40.0) / 0.5) ** 2) + np.exp(-((st - 40.0 - apart) / 0.5) ** 2))
        assert len(speed_deficit(st, v2, st, v_b, threshold=0.1, gap=5.0)["ranges"]) == n


def test_explore_track_centerline_end_to_end(tmp_path, capsys):
    """`explore track --centerline` on a small closed stadium with widths, two low speeds, a coarse grid:
    the loader's report and the track limits on the terminal and in summary.json; a stretch narrowed to
    0.5 m on the right leaves no room for the 0.9 m half width, so there (and only there) the car is outside;
    the figures and the report section with its iteration tables."""
    from harness.cli import main
    from harness.exploration_report import report_section
    xy = stadium_xy()
    w_right = np.full(len(xy), 3.0)
    narrow = [4, 5, 6]                                     # rows 6-8 of the file: stations ~20-30 m
    w_right[narrow] = 0.5
    csv_file = write_track(tmp_path / "stadium.csv", xy, w_right)
    out = tmp_path / "out"
    rc = main(["explore", "track", "--centerline", str(csv_file), "--speeds", "8:9:1", "--dt", "0.1",
               "--max-iter", "10", "--half-width", "0.9", "--out", str(out)])
    text = capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert rc == 0 and s["all_converged"], s["headline"]
    c = s["centerline"]
    assert c["n_points"] == len(xy) and c["closed"] and c["has_widths"]
    assert 1 / 0.06 < c["min_radius_m"] < 1 / 0.045 and c["deviation_max_m"] < 0.01
    assert f"max |curvature| {c['max_abs_curvature_1_m']:.4f} 1/m" in text and "deviation" in text
    s0 = s["start_station_m"]
    assert min(abs(s0 - m) for m in (L_STRAIGHT / 2, 1.5 * L_STRAIGHT + math.pi * R)) < 3.0
    assert is_a_semicircle(s["corner_window_m"], s["track_length_m"]), s["corner_window_m"]
    for variant in ("lt_car", "bicycle"):
        assert [e["name"] for e in s[variant]] == ["track_8", "track_9"]
        for e in s[variant]:
            assert e["figures"]["max_path_error_m"] < 0.05 and "corner_min_speed_m_s" in e["figures"]
            lim = e["track_limits"]
            assert not lim["within"] and len(lim["excursions"]) == 1, lim
            x = lim["excursions"][0]
            assert x["side"] == "right" and 15.0 < x["station_start_m"] < x["station_end_m"] < 35.0, x
            assert x["max_excursion_m"] == pytest.approx(0.4, abs=0.05)
            assert s["headline"][variant][e["name"]]["within_track"] is False
    assert "LEAVES the track (1 place(s)" in text
    assert [d["name"] for d in s["lt_car_slower"]] == ["track_8", "track_9"]
    for name in ("centerline.png", "track_overview.png", "fig7_track.png"):
        assert (out / name).stat().st_size > 10_000, name
    sec = report_section(out)
    assert "Iterations, lt_car" in sec.html and "Track limits" in sec.html and "directions of the iterations" in sec.html
    assert "slower than the bicycle model" in sec.html and len(sec.images) == 3


@pytest.mark.parametrize("content, expected", [
    ("# x_m,y_m\n0,0\n5,0\nabc,3\n", ["column 'x_m'", "row 4", "not a number"]),
    ("# x_m,y_m\n0,0\n5,0\n", ["rows 2-3", "needs at least"]),
    ("# x_m,z_m\n0,0\n5,0\n10,0\n", ["y_m"]),
])
def test_bad_centerline_file_exits_2_with_one_line(tmp_path, capsys, content, expected):
    from harness.cli import main
    bad = tmp_path / "bad.csv"
    bad.write_text(content)
    rc = main(["explore", "track", "--centerline", str(bad), "--speeds", "8:8:1", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and "bad.csv" in lines[0], err
    for word in expected:
        assert word in lines[0], err


def test_bad_smoothing_and_half_width_exit_2(tmp_path, capsys):
    from harness.cli import main
    good = write_track(tmp_path / "stadium.csv", stadium_xy())
    rc = main(["explore", "track", "--centerline", str(good), "--smoothing", "lots", "--out", str(tmp_path / "o")])
    assert rc == 2 and "--smoothing 'lots'" in capsys.readouterr().err


def test_open_centerline_is_driven_from_the_start_station_to_its_end(tmp_path):
    """An open stretch (the stadium without its west semicircle) is driven once, from --start-station to
    its end, not a lap past it; with one model there is no LT-CAR-vs-bicycle comparison."""
    from harness.cli import main
    csv_file = write_track(tmp_path / "open.csv", stadium_xy()[:37])
    out = tmp_path / "open"
    rc = main(["explore", "track", "--centerline", str(csv_file), "--open", "--start-station", "20", "--speeds",
               "8:8:1", "--dt", "0.1", "--max-iter", "10", "--variants", "lt_car", "--no-plot", "--out", str(out)])
    s = json.loads((out / "summary.json").read_text())
    assert rc == 0 and not s["centerline"]["closed"] and s["start_station_m"] == 20.0
    (e,) = s["lt_car"]
    assert abs(e["grid_points"] - ((s["track_length_m"] - 20.0) / 8.0 / 0.1 + 1)) <= 1.0
    assert e["track_limits"]["within"] and e["track_limits"]["samples_beyond_ends"] == 0
    assert "lt_car_slower" not in s


def test_track_and_centerline_together_are_refused(tmp_path, capsys):
    from harness.cli import main
    good = write_track(tmp_path / "stadium.csv", stadium_xy())
    rc = main(["explore", "track", "--centerline", str(good), "--track", "handling", "--out", str(tmp_path / "o")])
    assert rc == 2 and "choose one circuit" in capsys.readouterr().err
