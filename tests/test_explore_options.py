"""`explore`: bad options refused before any work (exit 2, the option and its range named, no banner, no
output folder); the terminal summary names every variant's problems and the ones that did not converge;
a straight open centreline; a too coarse time grid named in the error."""
from __future__ import annotations

import json
import math

import pytest
from test_centerline_smoothing import S_OVAL, pieces_xy, write_mm

from harness.cli import main
from harness.commands.explore import human_summary

TRACK = ["explore", "track", "--variants", "lt_car", "--no-plot", "--speeds", "10:10:1"]


@pytest.mark.parametrize("args, expected", [
    (["--dt", "0"], "--dt 0: the grid's time step must be > 0 and at most 0.5 s"),
    (["--dt", "5"], "--dt 5:"),
    (["--dt", "nan"], "--dt nan:"),
    (["--dt", "-0.05"], "--dt -0.05:"),
    (["--tol", "-1"], "--tol -1: must be a finite number > 0"),
    (["--tol", "nan"], "--tol nan:"),
    (["--max-iter", "-1"], "--max-iter -1: must be a whole number >= 1"),
    (["--max-iter", "0"], "--max-iter 0:"),
    (["--speeds", "10:5:1"], "--speeds '10:5:1': need first:last:step"),
    (["--speeds", "fast"], "--speeds 'fast': expected first:last:step"),
    (["--speeds", "10:nan:1"], "--speeds '10:nan:1'"),
    (["--variants", "lt_car,foo"], "unknown variant 'foo'; choose from lt_car, lt2_car, bicycle"),
    (["--variants", "lt_car,lt_car"], "appears twice"),
    (["--half-width", "-1"], "--half-width -1:"),
    (["--smoothing", "inf"], "--smoothing 'inf': must be auto or a finite distance"),
    (["--smoothing", "lots"], "--smoothing 'lots': expected auto"),
    (["--last-radius", "0"], "--last-radius 0: the study circuit's last corner needs a radius > 0"),
    (["--last-radius", "-5"], "--last-radius -5:"),
    (["--last-radius", "1e9"], "at most 300 m"),
    (["--last-radius", "10"], "too short for its 30 m clothoids: its radius must be more than 17.8 m"),
    (["--track", "handling", "--last-radius", "60"], "--last-radius applies to the study circuit only"),
])
def test_bad_track_options_exit_2_before_any_work(tmp_path, capsys, args, expected):
    out = tmp_path / "out"
    rc = main(TRACK + args + ["--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 2 and expected in cap.err, cap.err
    assert cap.out == "" and not out.exists()      # no banner, no folder: nothing started


@pytest.mark.parametrize("args, expected", [
    (["--percents", "50,0"], "--percents '50,0': 0 is not a percentage"),
    (["--percents", "50,120"], "120 is not a percentage"),
    (["--percents", "5x"], "expected whole numbers"),
    (["--percents", "50,50"], "appears twice"),
    (["--percents", "50,55"], "no chicane reference trace for 55 %"),
    (["--tol", "nan"], "--tol nan:"),
    (["--max-iter", "-1"], "--max-iter -1:"),
])
def test_bad_chicane_options_exit_2_before_any_work(tmp_path, capsys, args, expected):
    out = tmp_path / "out"
    rc = main(["explore", "chicane", "--out", str(out)] + args)
    cap = capsys.readouterr()
    assert rc == 2 and expected in cap.err and cap.out == "" and not out.exists(), cap.err


def test_bad_options_are_refused_before_the_centerline_is_loaded(tmp_path, capsys):
    """The options first: a bad --speeds with a bad centreline file names --speeds, not the file."""
    bad = tmp_path / "bad.csv"
    bad.write_text("x_m,y_m\n0,0\n")
    rc = main(["explore", "track", "--centerline", str(bad), "--speeds", "5:1:1", "--out", str(tmp_path / "o")])
    assert rc == 2 and "--speeds" in capsys.readouterr().err


def test_summary_names_every_variant_and_the_unconverged():
    step = {"name": "track_10", "iterations": 2, "converged": False, "status": "maximum iterations",
            "final_cost": 1.0, "seconds": 1.0}
    ok = dict(step, converged=True)
    s = {"study": "circuit", "car": "sports", "all_converged": False, "variants": ["lt2_car", "bicycle"],
         "lt2_car": [step], "bicycle": [ok], "not_attempted": {"bicycle": ["track_11"]}}
    lines = human_summary(s)
    assert lines[0].endswith("NOT all problems converged: lt2_car: track_10, bicycle: track_11 (not attempted)")
    assert any(line.startswith("  lt2_car: track_10: 2 iterations, not converged") for line in lines)
    assert any(line.startswith("  bicycle: track_10: 2 iterations, converged") for line in lines)


def test_a_straight_open_centerline_is_driven(tmp_path, capsys):
    f = tmp_path / "straight.csv"
    f.write_text("x_m,y_m\n" + "\n".join(f"{50 * i},0" for i in range(6)) + "\n")
    out = tmp_path / "out"
    rc = main(TRACK[:3] + ["lt_car,lt2_car", "--no-plot", "--speeds", "10:10:1", "--centerline", str(f),
                           "--max-iter", "5", "--out", str(out)])
    text = capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert rc == 0 and s["all_converged"] and s["corner_window_m"] == [0.0, pytest.approx(250.0, abs=0.1)]
    assert "max |curvature| 0: a straight" in text and "radius inf" not in text
    assert "  lt2_car: track_10:" in text and "driven from station 0.0 m to its end" in text


def test_a_too_coarse_grid_is_named(tmp_path, capsys):
    """0.15 s on the S-curve oval at 10 m/s: the projection of the initial curve leaves the constraint set
    (measured); the error names --dt and the default instead of an internal error."""
    f = write_mm(tmp_path / "s.csv", pieces_xy(S_OVAL))
    rc = main(TRACK + ["--centerline", str(f), "--dt", "0.15", "--max-iter", "3", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "--dt 0.15 s" in err and "internal error" not in err, err


@pytest.mark.parametrize("radius, expected", [(0.0, "finite, nonzero radius"), (math.inf, "finite, nonzero"),
                                              (-50.0, "the radius's sign (+ right) must be the turn's")])
def test_track_segments_refuse_a_bad_last_radius(radius, expected):
    from harness.manoeuvres import track_segments
    with pytest.raises(ValueError, match=expected.replace("(", r"\(").replace(")", r"\)").replace("+", r"\+")):
        track_segments(600.0, 300.0, last_radius=radius)


def test_station_ranges_read_as_ranges_or_one_station():
    from harness.exploration import station_range_text
    assert station_range_text(170.2, 180.4) == "170-180 m"
    assert station_range_text(177.2, 177.4) == "177 m"


def test_chicane_study_on_your_own_references(tmp_path, capsys):
    """explore chicane --cases: a user's references as the continuation's desired curves; a reference that
    names no car needs --car (no silent default car); bad combinations are refused before any work."""
    import shutil
    from pathlib import Path
    fixture = Path(__file__).resolve().parent / "fixtures" / "synthetic_sine"
    case = tmp_path / "my_sine"
    shutil.copytree(fixture, case)
    for f in case.iterdir():   # the case's files carry its name
        if f.name.startswith("synthetic_sine"):
            f.rename(case / f.name.replace("synthetic_sine", "my_sine"))
    base = ["explore", "chicane", "--no-plot", "--cases", str(case)]
    assert main([*base, "--out", str(tmp_path / "ok")]) == 0
    summary = json.loads((tmp_path / "ok" / "summary.json").read_text())
    assert summary["car"] == "adams" and [s["name"] for s in summary["steps"]] == ["my_sine"]
    assert summary["all_converged"]
    capsys.readouterr()
    th = case / "thresholds.json"
    data = json.loads(th.read_text())
    del data["car"]
    th.write_text(json.dumps(data))
    assert main([*base, "--out", str(tmp_path / "nocar")]) == 2
    assert "case my_sine names no car" in capsys.readouterr().err
    assert main([*base, "--car", "adams", "--out", str(tmp_path / "car")]) == 0
    capsys.readouterr()
    for extra, words in ([["--percents", "50,60"], "--cases and --percents: choose one"],
                         [["--cases", str(tmp_path / "none")], "is neither a case folder"]):
        assert main([*base, *extra, "--out", str(tmp_path / "bad")]) == 2
        assert words in capsys.readouterr().err
    assert main(["explore", "track", "--cases", str(case), "--out", str(tmp_path / "bad")]) == 2
    assert "--cases applies to the chicane study" in capsys.readouterr().err


def test_report_tables_list_every_variant_run():
    from harness.exploration_report import _track_parts
    step = {"name": "track_10", "iterations": 3, "converged": True, "directions": ["second-order"] * 3,
            "final_cost": 0.01, "seconds": 1.0,
            "track_limits": {"within": True, "min_margin_m": 3.0, "station_of_min_margin_m": 160.0, "excursions": []}}
    html = "".join(_track_parts({"variants": ["lt_car", "lt2_car"], "lt_car": [step], "lt2_car": [step],
                                 "half_width_m": 0.9}))
    assert "Iterations, lt2_car" in html and html.count(">lt2_car<") == 1   # its track-limits row


def test_report_of_your_own_references_does_not_claim_the_chicane(tmp_path):
    import shutil
    from pathlib import Path

    from harness.exploration_report import report_section
    case = tmp_path / "my_sine"
    shutil.copytree(Path(__file__).resolve().parent / "fixtures" / "synthetic_sine", case)
    for f in case.iterdir():
        if f.name.startswith("synthetic_sine"):
            f.rename(case / f.name.replace("synthetic_sine", "my_sine"))
    assert main(["explore", "chicane", "--cases", str(case), "--out", str(tmp_path / "out")]) == 0
    html = str(report_section(tmp_path / "out").__dict__)
    assert "your references (my_sine)" in html and "Fig. 6 of the paper" not in html and "100 %" not in html


@pytest.mark.parametrize("argv, words", [
    (["explore", "track", "--percents", "55"], "--percents applies to explore chicane, not to explore track"),
    (["explore", "chicane", "--speeds", "10:12:1"], "--speeds applies to explore track, not to explore chicane"),
    (["explore", "chicane", "--dt", "0.02"], "--dt applies to explore track"),
])
def test_an_option_of_the_other_study_is_refused_not_ignored(tmp_path, capsys, argv, words):
    assert main([*argv, "--out", str(tmp_path / "o")]) == 2
    assert words in capsys.readouterr().err
