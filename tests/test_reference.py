"""Reference traces: manoeuvre geometry, speed profiles, the driver, the MB frame conversion, the stored
cases and the fitted car. The regeneration test re-simulates the shortest case (dlc_080, about 10 s of
driving) and compares it with the committed files."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from harness import manoeuvres as M
from harness.crosscheck import REFERENCE_DIR, read_case
from harness.driver import Driver, DriverGains, driver_for, gains_for
from harness.reference import convert, mb

SHORT_CASE = "dlc_080"


# ------------------------------------------------------------------------------------------ paths

def test_straight_path_projection_sign_and_station():
    path = M.RoadPath.from_segments([M.straight(100.0)])  # heading north from the origin
    s, e = path.project(10.0, 2.0)     # 2 m east = to the right of a north-bound path
    assert s == pytest.approx(10.0, abs=1e-9)
    assert e == pytest.approx(2.0, abs=1e-9)
    s, e = path.project(30.0, -1.5, s_hint=25.0)
    assert (s, e) == (pytest.approx(30.0), pytest.approx(-1.5))
    s, e = path.project(-5.0, 0.0)     # before the start: negative station along the tangent
    assert s == pytest.approx(-5.0)


def test_right_hand_arc_geometry():
    R = 50.0
    path = M.RoadPath.from_segments([M.arc(R, angle_deg=90.0)], ds=0.01)
    # a right-hand quarter circle from the origin heading north ends at (R, R) heading east
    assert path.x[-1] == pytest.approx(R, abs=1e-3) and path.y[-1] == pytest.approx(R, abs=1e-3)
    assert path.psi[-1] == pytest.approx(math.pi / 2, abs=1e-9)
    assert np.all(path.kappa > 0)
    # the centre (0, R) lies to the right: a point there has positive offset
    s, e = path.project(10.0, 40.0, s_hint=20.0)
    assert e > 0


def test_handling_track_closes_with_twelve_corners():
    path = M.handling_track_path()
    assert path.closed
    assert math.hypot(path.x[-1] - path.x[0], path.y[-1] - path.y[0]) < 1e-3
    assert path.psi[-1] - path.psi[0] == pytest.approx(2 * math.pi, abs=1e-9)  # clockwise: +2 pi in NED
    assert 2500.0 < path.length < 5000.0
    # corners: maximal runs of non-zero curvature of one sign
    sign = np.sign(np.where(np.abs(path.kappa) > 1e-6, path.kappa, 0.0))
    runs = [int(k) for k, prev in zip(sign[1:], sign[:-1]) if k != 0 and k != prev]
    assert len(runs) + (sign[0] != 0) == 12
    # the lap station keeps counting past the start line
    st, _ = path.project_many(np.r_[path.x[-200:-1], path.x[1:200]], np.r_[path.y[-200:-1], path.y[1:200]],
                              s0=path.length - 20.0)
    assert np.all(np.diff(st) > 0) and st[-1] > path.length


def test_dlc_path_stays_in_the_iso_lanes():
    lay = M.dlc_layout()
    path = M.dlc_path()
    lead = 60.0
    y_iso = -path.y   # ISO lateral coordinate, left positive
    x_cone = path.x - lead
    for (lo, hi), (x0, x1) in ((lay["lane1"], (0, 15)), (lay["lane3"], (45, 70)), (lay["lane5"], (95, 110))):
        sel = (x_cone >= x0) & (x_cone <= x1)
        car_lo, car_hi = y_iso[sel] - M.VEHICLE_WIDTH / 2, y_iso[sel] + M.VEHICLE_WIDTH / 2
        assert car_lo.min() >= lo - 1e-6 and car_hi.max() <= hi + 1e-6, (lo, hi, car_lo.min(), car_hi.max())


# --------------------------------------------------------------------------------- speed profiles

def test_max_speed_profile_respects_and_reaches_the_combined_limit():
    path = M.chicane_path()
    a_max = 5.0
    prof = M.max_speed_profile(path, a_max, 40.0, a_brake_max=4.0)
    v = prof.v
    ax = np.gradient(0.5 * v**2, path.s)
    ay = v**2 * path.kappa
    combined = np.hypot(ax, ay)
    assert combined.max() <= a_max * 1.02
    assert ax.min() >= -4.0 * 1.02
    # tight: in the arcs the car runs at the lateral limit, and it does brake at the limit somewhere
    assert np.isclose(np.abs(ay).max(), a_max, rtol=1e-3)
    assert ax.min() < -0.95 * 4.0
    assert v[0] == pytest.approx(40.0)
    # more grip never makes the profile slower
    faster = M.max_speed_profile(path, 1.2 * a_max, 40.0, a_brake_max=4.0)
    assert np.all(faster.v >= v - 1e-9)


def test_chicane_family_and_case_names():
    vmins = [M.get_manoeuvre(f"chicane_{p:03d}").speed.v.min() for p in M.CHICANE_FRACTIONS]
    assert np.all(np.diff(vmins) > 0)
    for p in M.CHICANE_FRACTIONS:
        assert M.get_manoeuvre(f"chicane_{p:03d}").speed.speed_at(20.0) == pytest.approx(150 / 3.6)
    for bad in ("Chicane_100", "../etc", "chicane-100", "", "chicane_055"):
        with pytest.raises(ValueError, match="case"):
            M.get_manoeuvre(bad)


# ------------------------------------------------------------------------------------------ driver

def test_driver_steers_towards_the_path_and_tracks_speed():
    path = M.RoadPath.from_segments([M.straight(200.0)])
    speed = M.constant_speed(path, 20.0)
    d = Driver(path, speed, DriverGains())
    # right of the path (positive offset) -> steer left (negative delta), and vice versa
    assert d.steering_demand(0.0, 50.0, 1.0, 0.0, 20.0) < 0
    d.reset()
    assert d.steering_demand(0.0, 50.0, -1.0, 0.0, 20.0) > 0
    d.reset()
    # heading to the right of the path -> steer left
    assert d.steering_demand(0.0, 50.0, 0.0, 0.05, 20.0) < 0
    assert d.acceleration_demand(0.0, 50.0, 18.0) > 0
    assert d.acceleration_demand(0.0, 50.0, 22.0) < 0
    g = d.gains
    assert d.acceleration_demand(0.0, 50.0, 60.0) == pytest.approx(-g.max_brake)
    assert abs(d.steering_demand(0.0, 50.0, 30.0, 0.0, 20.0)) == pytest.approx(g.max_steer)
    assert d.steering_rate(1.0, 0.0) == pytest.approx(g.max_steer_rate)
    assert d.abs_factor(0.0) == 1.0 and d.abs_factor(1.0) == 0.0


def test_driver_feedforward_on_a_right_hand_arc():
    R = 80.0
    path = M.RoadPath.from_segments([M.arc(R, angle_deg=180.0)])
    d = Driver(path, M.constant_speed(path, 10.0), DriverGains(wheelbase=2.5))
    x, y = path.position_at(50.0)
    delta = d.steering_demand(0.0, float(x), float(y), float(path.heading_at(50.0)), 10.0)
    assert delta == pytest.approx(math.atan(2.5 / R), rel=1e-3)   # on the path: the kinematic angle, right


def test_driver_gains_are_validated():
    with pytest.raises(ValueError, match="max_brake"):
        DriverGains(max_brake=-1.0)
    with pytest.raises(ValueError, match="k_yaw"):
        DriverGains(k_yaw=float("nan"))


def test_driver_for_uses_the_manoeuvre_gains():
    m = M.get_manoeuvre("chicane_080")
    d = driver_for(m)
    assert d.gains == gains_for(m) and d.gains.preview_time == m.driver["preview_time"]
    assert d.station == m.s_start


# ------------------------------------------------------------------------------ frame conversion

def test_iso_to_ned_conversion_of_a_right_turn():
    b = 1.4
    # ISO right turn: heading 30 deg to the right of x (negative psi), negative yaw rate and steering
    psi_iso, r_iso, d_iso = math.radians(-30), -0.3, -0.04
    vx, vy_iso = 20.0, 0.5  # C slides to the left (ISO +y) = outward in a right turn
    out = convert.iso_cog_to_ned_rear(10.0, -5.0, psi_iso, vx, vy_iso, r_iso, d_iso, b)
    assert out["psi"] == pytest.approx(math.radians(30)) and out["psi_dot"] == pytest.approx(0.3)
    assert out["delta"] == pytest.approx(0.04)
    # rear point: b behind C along the heading, in NED (x north, y east = -y_iso)
    assert out["x"] == pytest.approx(10.0 - b * math.cos(math.radians(30)))
    assert out["y"] == pytest.approx(5.0 - b * math.sin(math.radians(30)))
    # rigid-body velocity of the rear point, computed in the ISO frame and then mirrored
    vy_rear_iso = vy_iso + r_iso * (-b)
    assert out["v_y"] == pytest.approx(-vy_rear_iso) and out["v_x"] == pytest.approx(vx)
    # and back: the pose of C
    X, Y, p = convert.ned_rear_to_iso_cog_pose(out["x"], out["y"], out["psi"], b)
    assert (X, Y, p) == (pytest.approx(10.0), pytest.approx(-5.0), pytest.approx(psi_iso))


def test_mb_right_hand_turn_gives_positive_fmu_signs_and_mirrored_labels():
    """A short MB run onto a right-hand circle: converted psi_dot, delta, lateral acceleration positive;
    the outer (ISO left) wheels carry the load, and commonroad labels them 'R'."""
    path = M.circle_path(40.0, laps=0.5)
    man = M.Manoeuvre(name="test_circle", title="t", path=path, speed=M.constant_speed(path, 12.0),
                      s_stop=110.0, sample_rate=20.0)
    run = mb.simulate(man)
    on_arc = run.station > 70.0
    assert on_arc.sum() > 10
    fm = run.fmu
    assert np.all(fm["psi_dot"][on_arc] > 0.2) and np.all(fm["delta"][on_arc] > 0.04)
    assert np.all(fm["y"][-1] > fm["y"][0])                   # turned right from north: towards east
    assert np.abs(run.lateral_offset).max() < 0.3
    ay = np.hypot(fm["v_x"], fm["v_y"]) * fm["psi_dot"]
    assert np.all(ay[on_arc] > 2.5)
    loads = run.wheel_loads[on_arc]
    assert np.all(loads[:, 1] > loads[:, 0] + 500) and np.all(loads[:, 3] > loads[:, 2] + 300)
    p = mb.vehicle_parameters()
    assert np.allclose(run.load_front + run.load_rear, p.m * 9.81, rtol=0.02)
    # the rear contact point runs on the path: its side slip is the small rear-axle one
    assert np.all(np.abs(fm["v_y"][on_arc] / fm["v_x"][on_arc]) < 0.05)


def test_mb_detects_a_lifted_wheel():
    path = M.circle_path(40.0, laps=1.0)
    man = M.Manoeuvre(name="test_lift", title="t", path=path, speed=M.constant_speed(path, 22.0),
                      s_stop=150.0, sample_rate=20.0)
    with pytest.raises(mb.ManoeuvreFailed, match="lifted|left the path"):
        mb.simulate(man)


# ------------------------------------------------------------------------------------ stored cases

CAR_SUFFIXES = ("", "_ford_escort", "_vw_vanagon")   # the three commonroad cars' case sets


@pytest.mark.parametrize("name", [n + s for s in CAR_SUFFIXES for n in M.CASE_NAMES])
def test_stored_case_is_complete_and_consistent(name):
    from harness.case_manoeuvre import rebuild_manoeuvre
    d = REFERENCE_DIR / name
    if not d.is_dir():
        pytest.fail(f"{d} missing: generate it with `python -m harness reference --case {name}`")
    case = read_case(d)
    ref, inp = case.reference, case.inputs
    m = rebuild_manoeuvre(case)   # the manoeuvre of the case's own car, checked against its provenance
    mass = json.loads((d / "provenance.json").read_text())["vehicle_parameters"]["m"]
    assert np.array_equal(ref.time, inp.time)
    assert case.options["StopTime"] == pytest.approx(ref.time[-1])
    # starts on the path at the profile speed, ends at the stop station
    assert abs(ref["lateral_offset"][0]) < 1e-6 and ref["station"][0] == pytest.approx(m.s_start, abs=1e-6)
    assert ref["station"][-1] >= m.s_stop - 1.0
    assert ref["v_x"][0] == pytest.approx(float(m.speed.speed_at(m.s_start)), rel=1e-6)
    # axle loads positive and summing to the weight (within the vertical dynamics)
    total = ref["load_front"] + ref["load_rear"]
    assert ref["load_front"].min() > 0 and ref["load_rear"].min() > 0
    assert np.median(total) == pytest.approx(mass * 9.81, rel=0.01)
    if name in M.CASE_NAMES:   # the BMW's
        assert mass == pytest.approx(1093.2952, abs=1e-4)
    # the path columns agree with the positions
    xs, ys = m.path.position_at(ref["station"])
    psi = m.path.heading_at(ref["station"])
    e = (ref["x"] - xs) * -np.sin(psi) + (ref["y"] - ys) * np.cos(psi)
    assert np.allclose(e, ref["lateral_offset"], atol=2e-3)
    # files: thresholds and provenance in machine-readable form, the ReadMe names the command
    th = json.loads((d / "thresholds.json").read_text())
    assert set(th) >= {"closed_loop", "open_loop", "car"}
    prov = json.loads((d / "provenance.json").read_text())
    assert prov["generator"]["package"] == "commonroad-vehicle-models"
    base, suffix = M.split_case_name(name)
    assert f"python -m harness reference --case {base}" in case.readme and th["car"] == m.car.name == (suffix or "bmw320i")
    assert prov["measured"]["negative_wheel_load_samples"] == 0


def test_regenerating_the_short_case_reproduces_the_stored_files(tmp_path):
    from harness.reference import generate_case
    stored = REFERENCE_DIR / SHORT_CASE
    if not stored.is_dir():
        pytest.fail(f"{stored} missing")
    generate_case(SHORT_CASE, tmp_path, progress=False)
    for suffix in ("_in.csv", "_ref.csv"):
        a = np.genfromtxt(stored / f"{SHORT_CASE}{suffix}", delimiter=",", skip_header=1)
        b = np.genfromtxt(tmp_path / SHORT_CASE / f"{SHORT_CASE}{suffix}", delimiter=",", skip_header=1)
        assert a.shape == b.shape
        assert np.allclose(a, b, rtol=1e-6, atol=1e-7), f"{suffix}: max diff {np.max(np.abs(a - b))}"
        assert (stored / f"{SHORT_CASE}{suffix}").read_text().splitlines()[0] == \
            (tmp_path / SHORT_CASE / f"{SHORT_CASE}{suffix}").read_text().splitlines()[0]
    assert (stored / f"{SHORT_CASE}_ref.opt").read_text() == (tmp_path / SHORT_CASE / f"{SHORT_CASE}_ref.opt").read_text()


def test_reference_command_rejects_bad_names(capsys):
    from harness.cli import main
    assert main(["reference", "--case", "no/such"]) == 2
    assert "malformed case name" in capsys.readouterr().err
    assert main(["reference", "--case", "chicane_055"]) == 2
    assert "unknown case" in capsys.readouterr().err


# --------------------------------------------------------------------------------------- fitted car

def test_fitted_preset_resolves_and_matches_the_reference_tire(fmu):
    from harness import tire_fit
    from harness.fmi import ModelExchangeEvaluator
    from harness.presets import resolve_car
    car = resolve_car("bmw320i")
    assert car.driven_axle == "rear"
    p = mb.vehicle_parameters()
    assert car.parameters["m"] == pytest.approx(p.m) and car.parameters["b"] == pytest.approx(p.b)
    names = [v.name for v in fmu.model_description.modelVariables if v.causality == "parameter"]
    for key in tire_fit.TIRE_KEYS:
        for ax in ("front", "rear"):
            assert f"{key}_{ax}" in car.parameters and f"{key}_{ax}" in names
    data = json.loads((tire_fit.FITTED_DIR / "bmw320i.json").read_text())
    res = data["fit"]["residuals_mu"]
    assert res["front"]["all"]["rms"] < data["fit"]["start_residuals_mu"]["front"]["rms"]
    # independent spot check through the FMU: pure lateral and longitudinal peaks within 0.02 of commonroad
    Fz = tire_fit.nominal_wheel_loads(p)["front"]
    with ModelExchangeEvaluator(fmu, car.parameters) as ev:
        for beta in (-0.1, 0.03, 0.15):
            mu = ev.outputs((0, 0, 0, 20.0, 20.0 * math.tan(beta), 0.0), (0.0, 0.0, 0.0), ["mu_front_y"])[0]
            _, ref = tire_fit.reference_mu(np.array([0.0]), np.array([beta]), Fz, p)
            assert mu == pytest.approx(float(ref[0]), abs=0.02)
        for kappa in (-0.1, 0.05, 0.2):
            mu = ev.outputs((0, 0, 0, 20.0, 0.0, 0.0), (0.0, kappa, 0.0), ["mu_front_x"])[0]
            ref, _ = tire_fit.reference_mu(np.array([kappa]), np.array([0.0]), Fz, p)
            assert mu == pytest.approx(float(ref[0]), abs=0.02)


def test_fmu_tire_with_commonroad_coefficients_reproduces_its_pure_lateral_curve(fmu):
    """Sign conventions of the fit: commonroad's pure lateral coefficients mapped onto the paper's
    formula (no shifts at zero camber) give the same curve through the FMU, to rounding."""
    from harness import tire_fit
    p = mb.vehicle_parameters()
    start = tire_fit._start_values(p)
    tires = tire_fit.LtcarTires(fmu, tire_fit.car_parameters(p))
    beta = np.linspace(-0.25, 0.25, 11)
    mu = tires.mu({f"{k}_{ax}": v for ax in ("front", "rear") for k, v in start.items()},
                  np.zeros_like(beta), np.zeros_like(beta), beta)
    _, ref = tire_fit.reference_mu(np.zeros_like(beta), beta, tire_fit.nominal_wheel_loads(p)["front"], p)
    assert np.allclose(mu[:, 1], ref, atol=1e-9) and np.allclose(mu[:, 3], ref, atol=1e-9)
    assert np.all(np.sign(mu[beta > 0, 1]) < 0)  # a tire force opposes its slip (NED: slip right, force left)


def test_fit_tires_command_rejects_a_bad_name(capsys, tmp_path):
    from harness.cli import main
    assert main(["fit-tires", "--name", "../x", "--out-dir", str(tmp_path)]) == 2
    assert "--name" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize("vehicle, preset", [(1, "ford_escort"), (2, "bmw320i"), (3, "vw_vanagon")])
def test_stored_fit_residuals_are_those_of_the_stored_parameters(fmu, vehicle, preset):
    """The residuals written into the preset are recomputed from its parameters through the FMU."""
    from harness import tire_fit
    data = json.loads((tire_fit.FITTED_DIR / f"{preset}.json").read_text())
    p = mb.vehicle_parameters(vehicle)
    loads = tire_fit.nominal_wheel_loads(p)
    assert data["fit"]["nominal_wheel_loads_N"] == pytest.approx(loads)
    cf, cr = (tire_fit.CurveSet.build(loads[ax], p) for ax in ("front", "rear"))
    mu = tire_fit.LtcarTires(fmu, tire_fit.car_parameters(p)).mu(data["parameters"], cf.kappa, cr.kappa, cf.beta)
    for ax, c, (ix, iy) in (("front", cf, (0, 1)), ("rear", cr, (2, 3))):
        for g, idx in c.groups.items():
            col, ref = (ix, c.mu_x) if g.endswith("_x") else (iy, c.mu_y)
            r = mu[idx, col] - ref[idx]
            stored = data["fit"]["residuals_mu"][ax][g]
            assert np.sqrt(np.mean(r**2)) == pytest.approx(stored["rms"], rel=1e-6)
            assert np.max(np.abs(r)) == pytest.approx(stored["max"], rel=1e-6)


def test_stored_right_hand_circle_has_positive_yaw_rate_and_steering():
    case = read_case(REFERENCE_DIR / "circle_r60")
    ref, inp = case.reference, case.inputs
    on = ref["station"] > 70.0
    assert np.all(ref["psi_dot"][on] > 0) and np.all(inp["delta"][on] > 0)
    v = np.hypot(ref["v_x"], ref["v_y"])
    R = v[on] / ref["psi_dot"][on]
    assert np.median(R) == pytest.approx(60.0, rel=0.02)   # the rear contact point runs on the circle
    # rising speed on a fixed radius asks more steering (the car understeers at the end)
    assert inp["delta"][on][-1] > inp["delta"][on][0]
    assert np.all(ref["psi"][on][1:] - ref["psi"][on][:-1] > 0)  # clockwise from above: psi grows


def test_a_case_names_car_suffix_chooses_the_vehicle():
    """`reference --case dlc_080_ford_escort` generates the Escort's case, not the BMW's dlc_080; a typo in the
    suffix or a vehicle that disagrees with it is refused (before, the suffix was dropped silently)."""
    from harness.reference.vehicles import vehicle_for_cases
    assert vehicle_for_cases(["dlc_080_ford_escort"], None) == "1"
    assert vehicle_for_cases(["dlc_080_vw_vanagon", "circle_r60_vw_vanagon"], None) == "3"
    assert vehicle_for_cases(["dlc_080"], None) == "2"
    assert vehicle_for_cases(["dlc_080"], "1") == "1"          # a bare manoeuvre: for the vehicle given
    with pytest.raises(ValueError, match="car suffix 'xyz' is not one of the commonroad vehicles"):
        vehicle_for_cases(["dlc_080_xyz"], None)
    with pytest.raises(ValueError, match="vehicle 1 \\(ford_escort\\) drives it as dlc_080_ford_escort"):
        vehicle_for_cases(["dlc_080_vw_vanagon"], "1")
    with pytest.raises(ValueError, match="different vehicles"):
        vehicle_for_cases(["dlc_080_vw_vanagon", "dlc_080_ford_escort"], None)
