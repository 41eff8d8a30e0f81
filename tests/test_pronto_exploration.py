"""Exploration strategy (harness/exploration.py): quasi-static desired curves and the continuation,
on reduced versions of the paper's studies (the full runs are `python -m harness explore ...`)."""
from __future__ import annotations

import numpy as np
import pytest

from harness.fmi import DEFAULT_FMU

pytestmark = pytest.mark.skipif(not DEFAULT_FMU.is_file(), reason="build the FMU with `make fmu`")


@pytest.fixture(scope="module")
def corner():
    from harness.manoeuvres import RoadPath, arc, clothoid, straight
    return RoadPath.from_segments([straight(60.0), clothoid(30.0, 0.0, 1 / 60.0), arc(60.0, angle_deg=60.0),
                               clothoid(30.0, 1 / 60.0, 0.0), straight(60.0)])


@pytest.fixture(scope="module")
def solvers():
    from harness.quasi_static import QuasiStaticSolver
    a, b = QuasiStaticSolver("sports"), QuasiStaticSolver("sports", variant="lt2_car")
    yield a, b
    a.close()
    b.close()


def test_quasi_static_curve_is_an_equilibrium_where_the_path_is_a_circle(corner, solvers):
    from harness.exploration import quasi_static_curve
    from harness.fmi import ModelExchangeEvaluator
    from harness.manoeuvres import constant_speed
    from harness.presets import resolve_car
    c = quasi_static_curve("c", corner, constant_speed(corner, 20.0), 0.0, corner.length, 0.05, *solvers)
    assert not c.lt2_fallback.any()
    on_arc = np.abs(c.extra["a_lat"] - 400.0 / 60.0) < 1e-9
    assert on_arc.sum() > 10
    with ModelExchangeEvaluator(parameters=resolve_car("sports").parameters) as ev:
        for k in np.flatnonzero(on_arc)[::5]:
            d = ev.derivatives(c.xd[k], c.ud[k])
            assert np.abs(d[3:]).max() < 1e-8                       # steady: no acceleration in the body frame
            assert abs(np.hypot(d[0], d[1]) - 20.0) < 1e-9          # at the desired speed
            # moving along the path heading
            assert abs(np.arctan2(d[1], d[0]) - corner.heading_at(c.station[k])) < 1e-9
    np.testing.assert_allclose(c.xd[on_arc, 5], 20.0 / 60.0)


def test_beyond_the_fold_the_lt2_car_point_is_used(corner, solvers):
    from harness.exploration import quasi_static_curve
    from harness.manoeuvres import constant_speed
    from harness.quasi_static import BeyondFoldError
    with pytest.raises(BeyondFoldError):
        quasi_static_curve("c", corner, constant_speed(corner, 30.0), 0.0, corner.length, 0.05, solvers[0])
    c = quasi_static_curve("c", corner, constant_speed(corner, 30.0), 0.0, corner.length, 0.05, *solvers)
    fb = c.lt2_fallback
    assert fb.any() and not fb.all()
    assert np.all(np.abs(c.extra["a_lat"][fb]) > solvers[0].fold_a_lat(30.0))


@pytest.fixture(scope="module")
def last_corner():
    """The study circuit's last corner (harness.exploration.study_track_path): R 50 m, 100 deg, 30 m
    clothoids, between 150 m straights."""
    import math

    from harness.manoeuvres import RoadPath, Segment, straight
    R, lc = 50.0, 30.0
    return RoadPath.from_segments([straight(150.0), Segment(lc, 0.0, 1 / R), Segment(math.radians(100) * R - lc, 1 / R, 1 / R),
                               Segment(lc, 1 / R, 0.0), straight(150.0)])


def _newton_tail(res):
    """The last step is an exact Newton step of nearly full length, the converged record's direction
    too, and that last step cut -Dg.zeta by more than 100x (a first-order method's ratios stay near
    constant, typically 0.1 to 0.9)."""
    from harness.pronto.search_direction import SECOND_ORDER
    assert all(r.direction == SECOND_ORDER for r in res.log[-2:]), [r.direction for r in res.log]
    assert res.log[-2].step > 0.5
    d = [-r.dg_zeta for r in res.log[-3:]]
    assert d[-1] / d[-2] < 0.01, d


def test_constant_speed_continuation_reaches_25_m_s_through_the_last_corner(last_corner):
    """Algorithm 5 in small, on the study circuit's last corner: LT2-CAR quasi-static desired curves at
    22, 23, 24, 25 m/s (25 m/s asks 12.5 m/s^2, beyond the sports car's limit, about 11.2 for the LT-CAR
    and 11.7 for the bicycle model), each optimum the next initial trajectory, LT-CAR and bicycle.
    Every step converges to a trajectory (dynamics residual) with Newton-like final iterations. Below
    the limit both follow the desired curve to centimetres; at 25 m/s the LT-CAR has to slow down in the
    corner and leave the path, and the bicycle model, without load transfer, follows more closely."""
    from harness.exploration import controlled_inputs, exploration_strategy, path_figures, quasi_static_curve
    from harness.exploration_studies import REG_Q, REG_R, TRACK_Q, TRACK_R, input_weights
    from harness.manoeuvres import constant_speed
    from harness.presets import resolve_car
    from harness.pronto.fmi_model import FmiModel
    from harness.pronto.regulator import RegulatorWeights
    from harness.pronto.solver import ProntoOptions
    from harness.quasi_static import QuasiStaticSolver
    car = resolve_car("sports")
    with QuasiStaticSolver(car, variant="lt2_car") as lt2:
        curves = [quasi_static_curve(f"v{v:g}", last_corner, constant_speed(last_corner, v), 0.0, last_corner.length,
                                     0.05, lt2) for v in (22.0, 23.0, 24.0, 25.0)]
    assert np.abs(curves[-1].extra["a_lat"]).max() > 12.4
    names = controlled_inputs(car.driven_axle)
    R = input_weights(TRACK_R, names, car.driven_axle)
    reg = RegulatorWeights(REG_Q, input_weights(REG_R, names, car.driven_axle))
    fig = {}
    for variant in ("lt_car", "bicycle"):
        model = FmiModel(parameters={**car.parameters, "variant": variant}, inputs=names)
        try:
            steps = exploration_strategy(model, curves, lambda c: (TRACK_Q, R, TRACK_Q), reg,
                                         ProntoOptions(tol=1e-10, max_iter=40))
        finally:
            model.close()
        assert len(steps) == 4 and all(s.result.converged for s in steps), [s.result.status for s in steps]
        for s in steps:
            assert s.result.residual < 1e-9
            _newton_tail(s.result)
        fig[variant] = [path_figures(s.result.traj.X, last_corner, 0.0, float(s.curve.extra["v"][0]))[0] for s in steps]
        first, last = steps[0].result, steps[-1].result
        assert last.cost < 0.2 * last.log[0].cost        # the optimizer did the work at 25 m/s
        assert fig[variant][0]["max_path_error_m"] < 0.02 and fig[variant][0]["max_speed_deficit_m_s"] < 0.02
        assert first.cost < 0.05 * first.log[0].cost
    lt, bi = fig["lt_car"][-1], fig["bicycle"][-1]
    corner_start = 150.0
    assert 0.25 < lt["max_speed_deficit_m_s"] < 1.0, lt            # slows down ...
    assert corner_start < lt["min_speed_station_m"] < corner_start + 175.0, lt   # ... in the corner
    assert 0.3 < lt["max_path_error_m"] < 1.0, lt
    assert bi["max_speed_deficit_m_s"] < 0.6 * lt["max_speed_deficit_m_s"], (bi, lt)
    assert bi["max_path_error_m"] < 0.9 * lt["max_path_error_m"], (bi, lt)


def test_chicane_continuation_reaches_100_percent():
    """Algorithm 4 in small: the chicane reference traces (commonroad MB) at 50 ... 100 % of a_max from
    t = 5 s (1.5 s before the first braking), every second sample (dt 0.04 s), as desired curves with zero,
    lightly weighted desired inputs; each optimum the next initial trajectory. Every step converges, and
    against the 100 % reference the LT-CAR optimum stays within a few centimetres of the path, 5 cm/s in
    v_x and 0.2 m/s in v_y (the paper: 0.2 m, 0.36 m/s and 0.22 m/s against Adams) and reproduces the
    load transfer (correlation of the axle loads). The initial trajectory of the first step is 12 cm off
    the path and 0.23 m/s off in v_x."""
    from harness.crosscheck import REFERENCE_DIR, read_case
    from harness.exploration import controlled_inputs, exploration_strategy, reference_curve, reference_errors
    from harness.exploration_studies import CHICANE_Q, CHICANE_R, DEFAULT_INPUTS, REG_Q, REG_R, input_weights
    from harness.presets import resolve_car
    from harness.pronto.fmi_model import FmiModel
    from harness.pronto.regulator import RegulatorWeights
    from harness.pronto.solver import ProntoOptions
    dirs = [REFERENCE_DIR / f"chicane_{p:03d}" for p in (50, 60, 70, 80, 90, 100)]
    if not all((d / f"{d.name}_ref.csv").is_file() for d in dirs):
        pytest.skip("reference_data/chicane_050 ... chicane_100 not generated")
    cases = [read_case(d) for d in dirs]
    car = resolve_car(cases[-1].thresholds.car)
    curves = [reference_curve(c, start=5.0, every=2) for c in cases]
    names = controlled_inputs(car.driven_axle, DEFAULT_INPUTS["chicane"])
    model = FmiModel(parameters=car.parameters, inputs=names)
    try:
        steps = exploration_strategy(model, curves, lambda c: (CHICANE_Q, input_weights(CHICANE_R, names, car.driven_axle),
                                                       CHICANE_Q),
                             RegulatorWeights(REG_Q, input_weights(REG_R, names, car.driven_axle)),
                             ProntoOptions(tol=1e-10, max_iter=40))
        assert len(steps) == 6 and all(s.result.converged for s in steps), [s.result.status for s in steps]
        errs = []
        for s in steps:
            assert s.result.residual < 1e-9
            _newton_tail(s.result)
            X, U = s.result.traj.X, s.result.traj.U
            loads = model.outputs(X, np.vstack([U, U[-1:]]), ["load_front", "load_rear"])
            errs.append(reference_errors(X, loads, s.curve))
    finally:
        model.close()
    e = errs[-1]
    assert e["max_path_error_m"] < 0.05, e
    assert e["max_v_x_error_m_s"] < 0.05, e
    assert e["max_v_y_error_m_s"] < 0.2, e
    assert e["load_front_correlation"] > 0.95 and e["load_rear_correlation"] > 0.95, e
    assert e["rms_load_front_error_N"] < 250 and e["rms_load_rear_error_N"] < 250, e
    # the load transfer under braking is there: the front axle gains more than 1 kN over the run
    assert e["load_front_range_optimal_N"][1] - e["load_front_range_optimal_N"][0] > 1000.0


def test_explore_command_writes_its_outputs(tmp_path):
    """`python -m harness explore track` end to end on two speeds of the study circuit (coarse grid):
    trajectories, iteration logs, summary.json, Fig. 7 and report.html, all consistent; the report section
    can be added to the validation report."""
    import csv
    import json

    from harness.cli import main
    from harness.exploration_report import report_section
    out = tmp_path / "track"
    rc = main(["explore", "track", "--speeds", "20:21:1", "--dt", "0.2", "--variants", "lt_car", "--out", str(out)])
    s = json.loads((out / "summary.json").read_text())
    assert rc == 0 and s["all_converged"], s.get("headline")
    assert s["inputs"] == ["delta", "kappa_rear"] and s["last_corner_radius_m"] == 50.0
    for name, entry in zip(("track_20", "track_21"), s["lt_car"]):
        rows = list(csv.DictReader(open(out / f"optimal_lt_car_{name}.csv")))
        assert len(rows) == entry["grid_points"]
        assert all(float(r["kappa_front"]) == 0.0 for r in rows)            # the undriven axle's slip is held
        log = list(csv.DictReader(open(out / f"iterations_lt_car_{name}.csv")))
        assert len(log) == entry["iterations"] + 1 and float(log[-1]["cost"]) == entry["final_cost"]
        assert entry["figures"]["max_path_error_m"] < 0.05
    assert (out / "fig7_track.png").stat().st_size > 10_000 and (out / "report.html").is_file()
    sec = report_section(out)
    assert "track_21" in sec.html and sec.images


def test_explore_defaults_are_the_studies_lm_best_with_the_fmu_limits():
    """`explore` parses to the studies' PRONTO options: the LM fallback ("lm-best") and the barrier
    constraints on (--no-constraints turns them off); its fallback choices are the library's."""
    from harness.cli import build_parser
    from harness.exploration_studies import STUDY_FALLBACK, ChicaneStudy, TrackStudy, study_options
    from harness.pronto.barrier import vehicle_constraints
    from harness.pronto.search_direction import FALLBACKS
    parser = build_parser()
    args = parser.parse_args(["explore", "track", "--out", "o"])
    assert args.fallback == STUDY_FALLBACK and args.constraints is True
    opts = study_options(args.tol, args.max_iter, args.fallback, args.constraints)
    assert opts.fallback == "lm-best" and opts.constraints is vehicle_constraints
    for study in (ChicaneStudy(), TrackStudy()):
        assert study.options.fallback == STUDY_FALLBACK and study.options.constraints is vehicle_constraints
    off = parser.parse_args(["explore", "chicane", "--out", "o", "--no-constraints", "--fallback", "best"])
    assert study_options(off.tol, off.max_iter, off.fallback, off.constraints).constraints is None
    explore = next(a for a in parser._subparsers._group_actions[0].choices["explore"]._actions
                   if "--fallback" in a.option_strings)
    assert set(explore.choices) == set(FALLBACKS)
