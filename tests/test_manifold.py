"""Equilibrium manifold slices through the FMU: residuals, continuity, symmetry, the fold, stability,
understeer, the paper's claims (asserting what the model gives), executors, the CLI and bad input."""
import json
import math

import numpy as np
import pytest

from harness.equilibrium import EquilibriumProblem, make_evaluator
from harness.manifold import (
    ETA_SCALE,
    REQUIRED_COLUMNS,
    DaskExecutor,
    ProcessExecutor,
    SerialExecutor,
    SliceLimits,
    SliceSpec,
    apply_overrides,
    centre_of_mass_acceleration,
    counter_steering,
    friction_bound,
    lateral_friction_bound,
    manifold_frame,
    parse_sweep,
    run_slices,
    sweep_specs,
    trace_slice,
    understeer_gradient,
)
from harness.manifold_report import check_claims, high_slip_mask, lt2_deviation, unstable_mask
from harness.presets import resolve_car

SPEEDS = (10.0, 20.0, 30.0, 40.0)
CARS = ("saloon", "sports")


def spec(name, v, **kw):
    car = resolve_car(name)
    return SliceSpec(car=name, parameters=kw.pop("parameters", car.parameters), driven_axle=car.driven_axle,
                     v=v, **kw)


@pytest.fixture(scope="module")
def slices():
    return {(c, v): trace_slice(spec(c, v)) for c in CARS for v in SPEEDS}


@pytest.fixture(scope="module")
def lt2():
    return {c: trace_slice(spec(c, 20.0, variant="lt2_car",
                                limits=SliceLimits(a_lat_max=lateral_friction_bound(resolve_car(c).parameters))))
            for c in CARS}


@pytest.fixture(scope="module")
def sensitivity():
    car = resolve_car("sports")
    return [trace_slice(spec("sports", 40.0, parameters=apply_overrides(car, {"cg_b": b}),
                             labels={"sweep": "cg_b", "sweep_value": b})) for b in (1.1, 1.3, 1.5)]


def test_every_point_is_an_equilibrium(slices, lt2, sensitivity):
    # re-evaluated through a fresh FMU instance, not the stored norms
    for s in list(slices.values()) + list(lt2.values()) + sensitivity:
        ev = make_evaluator(s.spec.parameters, variant=s.spec.variant)
        prob = EquilibriumProblem(ev, s.spec.v, s.spec.driven_axle)
        worst = max(np.linalg.norm(prob.residual(p)) for p in s.eta)
        ev.close()
        assert worst <= 1e-10, (s.spec.car, s.spec.v, worst)
        assert np.all(s.residual <= 1e-10)


def test_jacobian_matches_finite_differences():
    car = resolve_car("saloon")
    ev = make_evaluator(car.parameters)
    prob = EquilibriumProblem(ev, 20.0, car.driven_axle)
    eta = np.array([9.0, -0.08, 0.05, 0.02])
    d = prob.jacobian(eta)
    fd = np.empty_like(d)
    for j in range(4):
        h = 1e-6 * ETA_SCALE[j]
        e1, e2 = eta.copy(), eta.copy()
        e1[j] += h
        e2[j] -= h
        fd[:, j] = (prob.residual(e1) - prob.residual(e2)) / (2 * h)
    ev.close()
    assert np.allclose(d, fd, rtol=1e-6, atol=1e-6 * np.abs(d).max())


def test_curves_are_continuous_and_go_through_the_fold(slices):
    for (c, v), s in slices.items():
        z = s.eta / ETA_SCALE
        jumps = np.linalg.norm(np.diff(z, axis=0), axis=1)
        assert jumps.max() <= 1.5 * s.spec.options.step_max, (c, v, jumps.max())
        assert np.all(np.einsum("ij,ij->i", s.tangent[1:], s.tangent[:-1]) > math.cos(0.6))
        assert s.fold_index is not None, (c, v, s.stop_reason)
        # the first fold is the maximum lateral acceleration, and the curve goes on well past it
        assert s.fold_a_lat == pytest.approx(s.max_abs_a_lat, abs=1e-12)
        assert s.points_past_fold() >= 10
        assert s.a_lat[-1] < s.fold_a_lat - 0.5
        # the fold is refined: a_lat's tangent component vanishes there
        assert abs(s.tangent[s.fold_index, 0]) < 1e-6
        # the tires gave out (or the model refused), with the reason recorded
        assert any(w in s.stop_reason for w in ("limit", "refused", "lifts", "a_lat = 0")), s.stop_reason


def test_left_and_right_turns_mirror(slices):
    right = slices[("sports", 20.0)]
    left = trace_slice(spec("sports", 20.0, direction=-1))
    assert left.fold_a_lat == pytest.approx(-right.fold_a_lat, abs=1e-10)
    assert len(left.eta) == len(right.eta)
    assert np.allclose(left.eta * [-1, -1, -1, 1], right.eta, rtol=0, atol=1e-12)
    assert np.allclose(left.outputs["beta_front"], -right.outputs["beta_front"], atol=1e-12)
    assert np.allclose(left.outputs["load_front"], right.outputs["load_front"], rtol=1e-12)
    assert np.allclose(left.max_real_eig, right.max_real_eig, atol=1e-10)


def test_small_a_lat_approaches_the_linear_tire_model(slices, lt2):
    for c in CARS:
        d = [lt2_deviation(slices[(c, 20.0)], lt2[c], a) for a in (0.1, 1.0, 4.0)]
        for name in ("beta", "delta"):
            assert d[0][name] < d[1][name] < d[2][name], (c, name, d)
            assert d[0][name] < 1e-3, (c, name, d[0])
        # and the linear-tire slice has no fold up to the lateral friction bound
        assert lt2[c].fold_index is None


def test_fold_lies_below_the_friction_bound(slices):
    for s in slices.values():
        p = s.spec.parameters
        a_cm = centre_of_mass_acceleration(s, s.fold_index)
        assert a_cm < friction_bound(p)                      # provable: |mu| <= hypot(d_x, d_y)
        assert s.fold_a_lat < lateral_friction_bound(p)     # the lateral peak mu_y <= d_y
        # the loads stay positive and sum to m g at every equilibrium (vertical balance)
        assert np.all(s.outputs["load_front"] > 0) and np.all(s.outputs["load_rear"] > 0)
        assert np.allclose(s.outputs["load_front"] + s.outputs["load_rear"], p["m"] * p["g"], rtol=1e-9)


def test_linear_understeer_gradient_matches_the_tire_stiffness(slices):
    # independent check in the linear limit: K_us = (1/g)(1/C_f - 1/C_r), C = d_y c_y b_y per unit load
    for (c, v), s in slices.items():
        p = s.spec.parameters
        cf = p["d_y_front"] * p["c_y_front"] * p["b_y_front"]
        cr = p["d_y_rear"] * p["c_y_rear"] * p["b_y_rear"]
        k = understeer_gradient(s)
        assert k["k_us_0"] == pytest.approx((1 / cf - 1 / cr) / p["g"], rel=2e-3), (c, v)
        assert k["k_a"] == pytest.approx((p["a"] + p["b"]) / v ** 2)


def test_stability_eigenvalues(slices):
    for s in slices.values():
        assert abs(s.max_real_eig[0]) < 1e-9           # straight driving: v is neutral at fixed kappa
        assert np.all(s.eigenvalues[0, 1:].real < 0)
        # eigenvalues sorted by decreasing real part
        assert np.all(np.diff(s.eigenvalues.real, axis=1) <= 1e-12)


# ------------------------------------------------------------------ the paper's claims, as the model gives them

def test_paper_claims_as_the_model_gives_them(slices, lt2, sensitivity):
    allsl = list(slices.values()) + list(lt2.values())
    claims = {c.key: c for c in check_claims(allsl, sensitivity)}
    # reproduces: the linear region is close to LT2-CAR
    assert claims["linear_region_close_to_lt2"].reproduces is True
    # does NOT reproduce (docs/paper-errata.md E18): both cars oversteer in the linear region at every speed
    for (c, v), s in slices.items():
        k = understeer_gradient(s)
        assert k["k_us_0"] < 0 and k["k_us_fit"] < 0, (c, v, k)
    assert claims["saloon_understeer"].reproduces is False
    # the sports car: stable at every high-slip equilibrium (reproduces Fig. 3h)
    for v in SPEEDS:
        s = slices[("sports", v)]
        assert high_slip_mask(s).sum() > 10 and not unstable_mask(s).any()
    assert claims["sports_stable_high_slip"].reproduces is True
    # the saloon: NOT unstable in the high-slip region, except a window around the fold at 10 m/s
    assert unstable_mask(slices[("saloon", 10.0)]).any()
    for v in (20.0, 30.0, 40.0):
        assert not unstable_mask(slices[("saloon", v)]).any()
    assert claims["saloon_unstable_high_slip"].reproduces is False
    # Fig. 4: no counter-steering with the centre of mass behind half the wheelbase, counter-steering at
    # the highest rear slips with it ahead (reproduces)
    by_b = {s.spec.parameters["b"]: s for s in sensitivity}
    assert not counter_steering(by_b[1.1]).any()
    for b in (1.3, 1.5):
        s = by_b[b]
        cs = counter_steering(s)
        assert cs.sum() >= 5
        assert cs[int(np.argmax(np.abs(s.outputs["beta_rear"])))]
        assert np.all(s.branch[cs] == "after_fold")
    assert claims["cg_behind_half_wheelbase_same_structure"].reproduces is True
    assert claims["cg_ahead_counter_steering"].reproduces is True
    assert claims["extended_mass_matrix_invertible"].reproduces is True


# ------------------------------------------------------------------ executors and sweeps

def test_sweep_on_dask_localcluster_equals_serial():
    distributed = pytest.importorskip("distributed")
    car = resolve_car("sports")
    specs = sweep_specs(car, "sports", {"cg_b": [1.1, 1.4], "tire_scale": [0.9]}, [25.0])
    serial = run_slices(specs, SerialExecutor(), progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        parallel = run_slices(specs, DaskExecutor(client=client), progress=False)
    assert len(parallel) == len(serial) == 3
    for a, b in zip(serial, parallel):
        assert a.spec.labels == b.spec.labels
        assert np.allclose(a.eta, b.eta, rtol=0, atol=1e-12)
        assert np.allclose(a.max_real_eig, b.max_real_eig, rtol=0, atol=1e-12)
        assert a.stop_reason == b.stop_reason
    fs, fp = manifold_frame(serial), manifold_frame(parallel)
    assert fs[["a_lat", "beta", "delta", "kappa"]].equals(fp[["a_lat", "beta", "delta", "kappa"]])
    # the tire scaling moves the fold: less friction, lower maximum lateral acceleration
    base = trace_slice(spec("sports", 25.0))
    assert serial[2].fold_a_lat < base.fold_a_lat


def test_process_executor_equals_serial():
    specs = [spec("saloon", 15.0), spec("sports", 35.0)]
    serial = run_slices(specs, SerialExecutor(), progress=False)
    ex = ProcessExecutor(2)
    try:
        par = run_slices(specs, ex, progress=False)
    finally:
        ex.close()
    for a, b in zip(serial, par):
        assert a.spec.v == b.spec.v and np.allclose(a.eta, b.eta, rtol=0, atol=1e-12)


def test_sweep_overrides():
    car = resolve_car("sports")
    p = apply_overrides(car, {"cg_b": 1.3})
    assert p["b"] == 1.3 and p["a"] + p["b"] == pytest.approx(car.parameters["a"] + car.parameters["b"])
    p = apply_overrides(car, {"tire_scale": 0.5})
    assert p["d_y_rear"] == pytest.approx(0.5 * car.parameters["d_y_rear"])
    assert p["b_y_rear"] == car.parameters["b_y_rear"]
    assert apply_overrides(car, {"m": 1600})["m"] == 1600.0
    with pytest.raises(ValueError, match="unknown sweep parameter 'mass'"):
        apply_overrides(car, {"mass": 1.0})
    with pytest.raises(ValueError, match="cg_b"):
        apply_overrides(car, {"cg_b": 3.0})
    assert parse_sweep("m=1300,1480") == ("m", [1300.0, 1480.0])
    with pytest.raises(ValueError, match="'x' is not a number"):
        parse_sweep("m=1300,x")
    with pytest.raises(ValueError, match="NAME=V1"):
        parse_sweep("m1300")


# ------------------------------------------------------------------ bad input

@pytest.mark.parametrize("v", [0.0, -5.0, float("nan"), float("inf")])
def test_bad_speed_is_an_error_naming_it(v):
    with pytest.raises(ValueError, match="speed"):
        spec("sports", v)


def test_bad_cars_are_errors_naming_the_problem(tmp_path):
    with pytest.raises(ValueError, match="unknown car 'lorry'"):
        resolve_car("lorry")
    with pytest.raises(FileNotFoundError, match="missing.json"):
        resolve_car(str(tmp_path / "missing.json"))
    params = dict(resolve_car("sports").parameters)
    del params["h"]
    f = tmp_path / "no_h.json"
    f.write_text(json.dumps({"parameters": params}))
    with pytest.raises(ValueError, match="missing field.*h"):
        resolve_car(str(f))
    params = dict(resolve_car("sports").parameters, m="heavy")
    f = tmp_path / "bad_m.json"
    f.write_text(json.dumps({"parameters": params}))
    with pytest.raises(ValueError, match="'m' = 'heavy' is not a finite number"):
        resolve_car(str(f))


def test_cli_bad_input_exits_with_a_message(tmp_path, capsys):
    from harness.cli import main
    assert main(["manifold", "--car", "sports", "--speeds", "20", "0", "--out", str(tmp_path)]) == 2
    assert "speed 0.0 m/s must be positive" in capsys.readouterr().err
    assert main(["manifold", "--car", "lorry", "--out", str(tmp_path)]) == 2
    assert "unknown car 'lorry'" in capsys.readouterr().err
    bad = tmp_path / "car.json"
    bad.write_text(json.dumps({"parameters": {"m": "x"}}))
    assert main(["manifold", "--car", str(bad), "--out", str(tmp_path)]) == 2
    assert "'m' = 'x' is not a finite number" in capsys.readouterr().err
    params = dict(resolve_car("sports").parameters, m=-1.0)
    bad.write_text(json.dumps({"parameters": params}))
    assert main(["manifold", "--car", str(bad), "--out", str(tmp_path)]) == 2
    assert "parameter m = -1 is invalid" in capsys.readouterr().err
    bad.write_text(json.dumps({"parameters": dict(params, m=1480.0, m_typo=1.0)}))
    assert main(["manifold", "--car", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown parameter 'm_typo'" in err and str(bad) in err
    assert main(["manifold", "--car", "sports", "--sweep", "mass=1", "--out", str(tmp_path)]) == 2
    assert "unknown sweep parameter 'mass'" in capsys.readouterr().err


def test_cli_writes_csv_plots_and_summary(tmp_path):
    import pandas as pd

    from harness.cli import main
    out = tmp_path / "m"
    assert main(["manifold", "--car", "sports", "saloon", "--speeds", "20", "40", "--workers", "1", "--quiet",
                 "--sensitivity-b", "1.1", "1.5", "--out", str(out)]) == 0
    df = pd.read_csv(out / "manifold.csv")
    assert set(REQUIRED_COLUMNS) <= set(df.columns)
    assert set(df["car"]) == {"sports", "saloon"} and set(df["v"]) == {20.0, 40.0}
    assert set(df["branch"]) == {"before_fold", "fold", "after_fold"}
    assert (df["load_front"] > 0).all() and (df["load_rear"] > 0).all()
    assert (df["residual"] <= 1e-10).all()
    lt = df[df["variant"] == "lt_car"]
    assert (lt.groupby(["car", "v"])["branch"].apply(lambda b: (b == "fold").sum()) == 1).all()
    for name in ("fig3_sports.png", "fig3_saloon.png", "fig4_sports.png", "summary.txt", "sensitivity.csv"):
        assert (out / name).stat().st_size > 1000, name
    text = (out / "summary.txt").read_text()
    assert "Maximum lateral acceleration" in text and "DOES NOT REPRODUCE" in text and "K_us" in text


def test_two_car_files_of_one_name_are_refused(tmp_path, capsys):
    """Results are labelled by the car's name (a file's stem): two files of one name would mix up."""
    from harness.cli import main
    params = {"driven_axle": "rear", "parameters": dict(resolve_car("sports").parameters)}
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    (tmp_path / "a" / "hatch.json").write_text(json.dumps(params))
    params["parameters"]["b"] = 1.2
    (tmp_path / "b" / "hatch.json").write_text(json.dumps(params))
    assert main(["manifold", "--car", str(tmp_path / "a" / "hatch.json"), str(tmp_path / "b" / "hatch.json"),
                 "--speeds", "20", "--out", str(tmp_path / "out")]) == 2
    assert "are both named 'hatch'" in capsys.readouterr().err


def test_car_file_model_settings_are_not_silently_overridden(tmp_path, capsys):
    """A car file's variant or loss function form that the study would override is refused, saying how."""
    from harness.cli import main
    base = {"driven_axle": "rear", "parameters": dict(resolve_car("sports").parameters)}
    f = tmp_path / "printed.json"
    f.write_text(json.dumps({**base, "parameters": {**base["parameters"], "loss_function_form": 2}}))
    assert main(["manifold", "--car", str(f), "--speeds", "20", "--out", str(tmp_path / "a")]) == 2
    assert "pass --loss-function-form printed" in capsys.readouterr().err
    assert main(["manifold", "--car", str(f), "--speeds", "20", "--loss-function-form", "printed",
                 "--sensitivity-b", "--lt2-speed", "--out", str(tmp_path / "b"), "--quiet"]) == 0
    capsys.readouterr()
    f.write_text(json.dumps({**base, "parameters": {**base["parameters"], "variant": 2}}))
    assert main(["manifold", "--car", str(f), "--speeds", "20", "--out", str(tmp_path / "c")]) == 2
    assert "remove 'variant' from the car file" in capsys.readouterr().err
    assert main(["explore", "track", "--car", str(f), "--speeds", "20:20:1", "--no-plot",
                 "--out", str(tmp_path / "d")]) == 2
    assert "runs the variants of --variants" in capsys.readouterr().err
