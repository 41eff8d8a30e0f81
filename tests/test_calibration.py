"""Calibration from traces alone (harness.calibration): on traces the FMU made itself with known
parameters it recovers them; its sensitivities are those of whole simulations; refused trials cost the
trial; bad input is refused clearly; Dask and worker processes give the serial results, also when a
worker dies in the middle of a sweep. Short windows of dlc_080 and two or three parameters keep it fast."""
from __future__ import annotations

import functools
import os

import numpy as np
import pytest

from harness.calibration import CalibrationError, CaseData, build_problem, calibrate, case_data, parse_bounds, respond
from harness.calibration.solver import levenberg_marquardt
from harness.calibration.sweep import DaskExecutor, ResilientProcessExecutor, SerialExecutor, run_all
from harness.cosim import CoSimulator
from harness.crosscheck import load_cases
from harness.presets import resolve_car

SIGNALS = ("v_x", "v_y", "psi_dot", "load_front", "load_rear")
TRUE_FACTORS = {"b_y_front": 1.1, "I_zz": 0.9, "d_y_rear": 0.95}


@pytest.fixture(scope="module")
def car():
    return dict(resolve_car("bmw320i").parameters)


@pytest.fixture(scope="module")
def window():
    """dlc_080 from its start through the first lane change (the car steers from ~1 s on)."""
    return case_data(load_cases(["dlc_080"])[0]).window(0.0, 3.0)


def fmu_traces(fmu_path, window: CaseData, parameters, name="fmu_made") -> CaseData:
    """The FMU's own Co-Simulation result (inputs interpolated between the samples as `harness validate`
    replays them, a tight internal tolerance) as measured data."""
    with CoSimulator(fmu_path) as sim:
        tr = sim.open_loop(window.time, window.inputs, window.x0, {**parameters, "cs_rel_tol": 1e-12},
                           interpolate=True)
    assert tr.failure is None
    return CaseData(name, window.time, window.inputs, window.x0, {s: tr.signals[s] for s in SIGNALS})


@pytest.fixture(scope="module")
def truth(car):
    return {**car, **{n: car[n] * f for n, f in TRUE_FACTORS.items()}}


@pytest.fixture(scope="module")
def made(fmu_path, window, truth):
    return fmu_traces(fmu_path, window, truth)


def test_discrete_model_matches_the_cosimulation(fmu_path, window, truth, made):
    r = respond(str(fmu_path), truth, [], made, SIGNALS, sensitivities=False)
    assert r.failure is None
    d = np.column_stack([made.data[s] for s in SIGNALS])
    rel = np.max(np.abs(r.y - d) / np.maximum(np.abs(d), 1.0))
    assert rel < 1e-9, rel


def test_cosimulation_residuals_are_the_cosimulated_signals(fmu_path, car, window, made):
    """simulation="cosimulation": y is the FMU's own Co-Simulation run; its sensitivities (the RK4 map
    restarted at each communication point) equal those of the RK4 simulation to that map's truncation."""
    names = ["b_y_front", "I_zz"]
    cs = respond(str(fmu_path), car, names, made, SIGNALS, simulation="cosimulation", sensitivity_substeps=4)
    with CoSimulator(fmu_path) as sim:
        tr = sim.open_loop(made.time, made.inputs, made.x0, car, interpolate=True)
    np.testing.assert_array_equal(cs.y, np.column_stack([tr.signals[s] for s in SIGNALS]))
    rk4 = respond(str(fmu_path), car, names, made, SIGNALS, simulation="rk4", substeps=8)
    scale = np.max(np.abs(rk4.dy_dp), axis=0)
    gap = np.max(np.abs(cs.dy_dp - rk4.dy_dp), axis=0) / scale
    assert np.all(gap < 1e-6), gap
    coarse = respond(str(fmu_path), car, names, made, SIGNALS, simulation="cosimulation", sensitivity_substeps=1)
    gap1 = np.max(np.abs(coarse.dy_dp - rk4.dy_dp), axis=0) / scale
    assert np.all(gap1 < 1e-4) and gap1.max() > gap.max(), (gap1, gap)   # one step: coarser (9e-6), still close


def test_cosimulation_refusal_costs_the_trial(fmu_path, car, made):
    r = respond(str(fmu_path), {**car, "d_y_rear": 0.05}, ["I_zz"], made, SIGNALS, simulation="cosimulation")
    assert r.failure and r.y is None and "case fmu_made" in r.failure


@pytest.mark.parametrize("simulation", ["cosimulation", "rk4"])
def test_recovers_perturbed_parameters_without_noise(fmu_path, car, truth, made, simulation):
    names = list(TRUE_FACTORS)
    problem = build_problem(str(fmu_path), [made], car, names, simulation=simulation)
    result = calibrate(problem)
    for e in result.estimates:
        assert abs(e.value / truth[e.name] - 1) < 1e-6, (e.name, e.value, truth[e.name])
    assert result.cost < 1e-16
    assert result.lm.iterations < 15


def test_recovers_within_its_intervals_with_noise(fmu_path, car, truth, made):
    rng = np.random.default_rng(20261215)
    noisy = CaseData("noisy", made.time, made.inputs, made.x0,
                     {s: v + 0.02 * np.mean(np.abs(v)) * rng.standard_normal(len(v)) for s, v in made.data.items()})
    names = list(TRUE_FACTORS)
    result = calibrate(build_problem(str(fmu_path), [noisy], car, names))
    for e in result.estimates:
        assert e.ci_low <= truth[e.name] <= e.ci_high, (e.name, e.ci_low, truth[e.name], e.ci_high)
        assert e.ci_high - e.ci_low < 0.2 * truth[e.name]   # noise widens the interval, the data still decide
        assert not e.undetermined
    assert result.estimates[0].ci_high - result.estimates[0].ci_low > 1e-6 * truth["b_y_front"]


def smooth_input_trace(fmu_path, parameters, step: float = 0.02, stop: float = 3.0) -> CaseData:
    """A trace the FMU made with smoothly varying inputs (a steering sine from 0.5 s, a slow front-slip ramp
    from 1.5 s) at `step` (50 Hz by default), replayed as `harness validate` replays a case: the inputs
    interpolated linearly between the samples (CoSimulator.open_loop, fmi2SetRealInputDerivatives)."""
    t = np.round(np.arange(0.0, stop + step / 2, step), 12)
    delta = np.where(t > 0.5, 0.04 * np.sin(2 * np.pi * 0.6 * (t - 0.5)), 0.0)
    kappa_front = np.where(t > 1.5, 0.004 * (t - 1.5), 0.0)
    inputs = np.column_stack([delta, kappa_front, np.zeros_like(t)])
    x0 = np.array([0.0, 0.0, 0.0, 20.0, 0.0, 0.0])
    with CoSimulator(fmu_path) as sim:
        tr = sim.open_loop(t, inputs, x0, {**parameters, "cs_rel_tol": 1e-12}, interpolate=True)
    assert tr.failure is None
    return CaseData("smooth_inputs", t, inputs, x0, {s: tr.signals[s] for s in SIGNALS})


@pytest.mark.parametrize("simulation", ["cosimulation", "rk4"])
def test_recovers_the_parameters_of_a_trace_with_smoothly_varying_inputs(fmu_path, car, simulation):
    """The inputs of a trace are interpolated between its samples in the calibration's simulation and
    sensitivities as in the validation (each RK4 stage at the interpolation's value at its time): a trace
    the FMU made that way gives its true I_zz and d_y_rear back, and the 95 % interval, with a little
    noise on the data, holds them. Holding each sample over its interval instead (the calibration before)
    put I_zz 2.5 % off with an interval of +-0.15 % (an audit's imported FMU trace)."""
    truth = {**car, "I_zz": 1.1 * car["I_zz"], "d_y_rear": 0.95 * car["d_y_rear"]}
    clean = smooth_input_trace(fmu_path, truth)
    names = ["I_zz", "d_y_rear"]
    result = calibrate(build_problem(str(fmu_path), [clean], car, names, simulation=simulation))
    for e in result.estimates:
        # the Co-Simulation residuals are the maker's own run; the RK4 map (8 steps per 0.02 s) differs from
        # it by its truncation error, ~1e-9 relative
        assert abs(e.value / truth[e.name] - 1) < (1e-7 if simulation == "cosimulation" else 1e-5), (e.name, e.value)
    rng = np.random.default_rng(20261215)
    noisy = CaseData("smooth_noisy", clean.time, clean.inputs, clean.x0,
                     {s: v + 0.002 * np.mean(np.abs(v)) * rng.standard_normal(len(v)) for s, v in clean.data.items()})
    result = calibrate(build_problem(str(fmu_path), [noisy], car, names, simulation=simulation))
    for e in result.estimates:
        assert e.ci_low <= truth[e.name] <= e.ci_high, (e.name, e.ci_low, truth[e.name], e.ci_high)
        assert e.ci_high - e.ci_low < 0.02 * truth[e.name], (e.name, e.ci_low, e.ci_high)


def test_a_case_is_fitted_on_its_own_step(fmu_path):
    """case_data samples a case on its StepSize (the _ref.opt file; 0.02 s for the synthetic fixture), not
    on a fixed 0.01 s grid whose extra samples would be interpolated data."""
    from pathlib import Path

    from harness.calibration.problem import case_step
    from harness.crosscheck import read_case
    case = read_case(Path(__file__).parent / "fixtures" / "synthetic_sine")
    assert case.options["StepSize"] == 0.02 and case_step(case) == 0.02
    data = case_data(case)
    np.testing.assert_allclose(np.diff(data.time), 0.02, atol=1e-12)
    assert np.allclose(np.diff(case_data(case, step=0.01).time), 0.01)
    with pytest.raises(CalibrationError, match=r"--window 20 30 leaves nothing of the case, which runs from 0 s to 6 s"):
        case_data(case, start=20.0, stop=30.0)


def test_an_estimate_at_a_bound_gets_no_interval(fmu_path, car, made, truth):
    """I_zz's truth (0.9 x the start) lies below its bounds: the fit ends at the lower bound, where the normal
    approximation of the intervals does not hold; no interval is printed or written, and the reason is said."""
    import io

    from harness.calibration.outputs import calibrated_preset, parameters_csv, print_table
    from harness.presets import CarPreset
    result = calibrate(build_problem(str(fmu_path), [made], car, ["I_zz"], {"I_zz": (car["I_zz"], 1.5 * car["I_zz"])}),
                       max_iterations=5)
    e = result.estimates[0]
    assert e.at_bound and e.value == car["I_zz"] and e.interval is None and "at a bound" in e.undetermined
    out = io.StringIO()
    print_table(result, out)
    assert "none (at a bound)" in out.getvalue() and f"{e.ci_low:.6g}" not in out.getvalue()
    assert "I_zz ended at its lower bound" in out.getvalue() and "no 95 % interval" in out.getvalue()
    row = parameters_csv(result).splitlines()[1].split(",")
    assert row[5] == row[6] == "" and row[8] == "true"
    preset = CarPreset("bmw320i", "test", "rear", car)
    assert calibrated_preset(result, preset)["calibration"]["estimates"][0]["ci95"] is None


def test_sensitivities_equal_differences_of_whole_simulations(fmu_path, car, made):
    names = ["b_y_front", "I_zz"]
    r = respond(str(fmu_path), car, names, made, SIGNALS)
    scale = np.max(np.abs(r.dy_dp), axis=0)   # per signal and parameter
    fd = {}
    for rel in (1e-3, 1e-4):
        fd[rel] = np.empty_like(r.dy_dp)
        for i, n in enumerate(names):
            dp = rel * car[n]
            plus = respond(str(fmu_path), {**car, n: car[n] + dp}, [], made, SIGNALS, sensitivities=False)
            minus = respond(str(fmu_path), {**car, n: car[n] - dp}, [], made, SIGNALS, sensitivities=False)
            fd[rel][:, :, i] = (plus.y - minus.y) / (2 * dp)
    # the differences' own error, estimated by the change between the two steps, bounds the gap
    own = np.max(np.abs(fd[1e-3] - fd[1e-4]), axis=0) / scale
    gap = np.max(np.abs(fd[1e-4] - r.dy_dp), axis=0) / scale
    assert np.all(gap <= 2 * own + 1e-9), (gap, own)
    assert gap.max() < 1e-6, gap


def test_the_sensitivity_kernel_equals_the_recursion_of_the_one_step_jacobians(fmu_path, car, made):
    """pk_sensitivities (S_{k+1} = F_x S_k + F_p in one C pass, F_x S_k seeded by S_k's columns) against the
    same recursion built from pk_linearize's full one-step Jacobians and pk_increment_all's differences
    (PRONTO's kernels, which hold the input over a step: the inputs are held here, U1 not given)."""
    from harness.calibration.sensitivity import _loaded, _model, _rollout, substep_grid
    from harness.fmi import STATE_NAMES
    names = ["b_y_front", "I_zz"]
    loaded = _loaded(str(fmu_path))
    base = _model(loaded, car)
    h, U, _ = substep_grid(made.time, made.inputs, 2)
    X = _rollout(base, h, made.x0, U)[:-1]
    dp = np.array([1e-5 * car[n] for n in names])
    perturbed = [_model(loaded, {**car, n: car[n] + sign * d}, 1 + 2 * i + j)
                 for i, (n, d) in enumerate(zip(names, dp)) for j, sign in enumerate((1.0, -1.0))]
    S = base.sensitivities(h, X, U, perturbed, dp, central=True)
    _, Fz = base.linearize(h, X, U)
    nx = len(STATE_NAMES)
    Fp = np.stack([(perturbed[2 * i].increment_all(h, X, U) - perturbed[2 * i + 1].increment_all(h, X, U)) / (2 * d)
                   for i, d in enumerate(dp)], axis=-1)
    ref = np.zeros_like(S)
    for k in range(len(h)):
        ref[k + 1] = Fz[k, :, :nx] @ ref[k] + Fp[k]
    assert np.max(np.abs(S - ref) / np.max(np.abs(ref), axis=(0, 1))) < 1e-12
    forward = base.sensitivities(h, X, U, perturbed[::2], dp, central=False)   # p + dp against the base
    assert 0 < np.max(np.abs(forward - ref) / np.max(np.abs(ref), axis=(0, 1))) < 1e-4
    with pytest.raises(ValueError, match="perturbed instances for 2 parameters"):
        base.sensitivities(h, X, U, perturbed[:3], dp, central=True)


def test_forward_differences_in_the_parameters_are_close_to_central(fmu_path, car, made):
    names = ["b_y_front", "d_y_rear", "I_zz"]
    central = respond(str(fmu_path), car, names, made, SIGNALS, differences="central",
                      parameter_derivatives="differences")
    forward = respond(str(fmu_path), car, names, made, SIGNALS, parameter_derivatives="differences")
    scale = np.max(np.abs(central.dy_dp), axis=0)
    assert np.max(np.abs(forward.dy_dp - central.dy_dp) / scale) < 1e-6
    with pytest.raises(ValueError, match="differences must be one of"):
        respond(str(fmu_path), car, names, made, SIGNALS, differences="backward")


def test_exact_parameter_sensitivities_equal_the_differences_to_their_truncation_error(fmu_path, car, made):
    """The FMU's vector entry point (F_p and g_p exact, one call per RK4 stage) against the FMI 2.0 fallback
    (F_p and g_p by differences in p): central differences (error ~dp^2) agree to ~1e-9 on the states and
    ~1e-8 on the axle loads (there g_p is a central difference of a ~4 kN output, whose rounding, eps |g| / dp,
    is large against the loads' weak dependence on, e.g., b_y_front), forward ones (error ~dp) to ~1e-8 (~1e-6 for h), and
    the exact state sensitivities lie closer to the central ones than the forward ones do."""
    names = ["b_y_front", "d_y_rear", "I_zz", "h"]
    exact = respond(str(fmu_path), car, names, made, SIGNALS)
    central = respond(str(fmu_path), car, names, made, SIGNALS, differences="central",
                      parameter_derivatives="differences")
    forward = respond(str(fmu_path), car, names, made, SIGNALS, parameter_derivatives="differences")
    assert exact.failure is None and np.array_equal(exact.y, central.y)
    scale = np.max(np.abs(exact.dy_dp), axis=0)   # per signal and parameter
    to_central = np.max(np.abs(exact.dy_dp - central.dy_dp) / scale, axis=0)
    to_forward = np.max(np.abs(exact.dy_dp - forward.dy_dp) / scale, axis=0)
    states = [SIGNALS.index(s) for s in ("v_x", "v_y", "psi_dot")]
    assert to_central[states].max() < 1e-8, to_central
    assert to_central.max() < 1e-7, to_central
    # where truncation dominates the differences (I_zz), their gap to the exact values falls like dp^2
    i = names.index("I_zz")
    coarse = respond(str(fmu_path), car, ["I_zz"], made, SIGNALS, differences="central", rel_step=1e-4,
                     parameter_derivatives="differences")
    gap_coarse = np.max(np.abs(exact.dy_dp[:, states, i] - coarse.dy_dp[:, states, 0]) / scale[states, i])
    assert gap_coarse > 30 * to_central[states, i].max(), (gap_coarse, to_central[states, i])
    assert to_forward.max() < 1e-5, to_forward
    # on the states (the loads' g_p is the same central difference in both fallbacks)
    assert np.all(to_central[states] < to_forward[states]), (to_central, to_forward)
    # one pass of the vector entry point, not one perturbed instance per parameter
    assert exact.evaluations == 2 and forward.evaluations == 1 + len(names)


def test_an_fmu_without_the_vector_entry_point_gets_the_differences(fmu_path, car, made):
    """The dispatch: a model whose FMU does not export ltcar_fmi2GetVectorDirectionalDerivative (here the
    pointer removed from the loaded model) falls back to F_p by differences, with the same numbers as
    asking for the fallback."""
    from harness.calibration.sensitivity import _loaded, _model
    names = ["b_y_front", "I_zz"]
    model = _model(_loaded(str(fmu_path)), car)
    assert model.exact_parameter_derivatives
    saved = model._ctx.get_vector_dir_der
    model._ctx.get_vector_dir_der = None
    try:
        assert not model.exact_parameter_derivatives
        auto = respond(str(fmu_path), car, names, made, SIGNALS)
    finally:
        model._ctx.get_vector_dir_der = saved
    fallback = respond(str(fmu_path), car, names, made, SIGNALS, parameter_derivatives="differences")
    assert auto.evaluations == fallback.evaluations == 1 + len(names)
    assert np.array_equal(auto.dy_dp, fallback.dy_dp)
    with pytest.raises(ValueError, match="parameter_derivatives must be one of"):
        respond(str(fmu_path), car, names, made, SIGNALS, parameter_derivatives="exact")


def test_the_trials_trajectory_is_reused_for_its_jacobian(fmu_path, car, made):
    p = {**car, "I_zz": 1.01 * car["I_zz"]}
    trial = respond(str(fmu_path), p, ["I_zz"], made, SIGNALS, sensitivities=False)
    full = respond(str(fmu_path), p, ["I_zz"], made, SIGNALS)
    assert trial.simulated and not full.simulated
    assert np.array_equal(trial.y, full.y)
    again = respond(str(fmu_path), p, ["I_zz"], made, SIGNALS)   # used once: simulated again
    assert again.simulated and np.array_equal(again.y, full.y) and np.array_equal(again.dy_dp, full.dy_dp)
    other = respond(str(fmu_path), {**p, "h": 1.01 * car["h"]}, ["I_zz"], made, SIGNALS)
    assert other.simulated


def test_a_refused_trial_costs_the_trial_not_the_calibration():
    # the model refuses theta < 0.5 (as the FMU refuses a car that spins below v_min); the unconstrained
    # minimum is at 0.4: the first Gauss-Newton step lands in the refused region
    calls = []

    def evaluate(theta, with_jacobian):
        calls.append(float(theta[0]))
        if theta[0] < 0.5:
            return None
        t = np.linspace(0, 1, 20)
        r = (theta[0] - 0.4) * (1 + t)
        return r, (1 + t)[:, None]

    res = levenberg_marquardt(evaluate, np.array([1.0]), np.array([0.1]), np.array([2.0]),
                              refusal=lambda: "below minimum speed")
    assert res.rejected >= 1 and res.refused and res.refused[0] == "below minimum speed"
    assert 0.5 <= res.theta[0] < 0.51
    assert any(c < 0.5 for c in calls)


def test_the_fmu_refusing_a_trial_is_a_failed_response(fmu_path, car, window):
    spin = {**car, "d_y_rear": 0.1 * car["d_y_rear"]}   # the rear lets go, the car spins below v_min
    r = respond(str(fmu_path), spin, ["I_zz"], window, SIGNALS)
    assert r.y is None and "below minimum speed" in r.failure and "refused the step from t = " in r.failure
    problem = build_problem(str(fmu_path), [window], car, ["d_y_rear"], {"d_y_rear": (0.05 * car["d_y_rear"],
                                                                                    1.5 * car["d_y_rear"])})
    assert problem.residuals(problem.responses(np.array([spin["d_y_rear"]]))) is None
    assert "below minimum speed" in problem.last_failures[0]


def test_bad_input_is_refused_clearly(fmu_path, car, window):
    f = str(fmu_path)
    with pytest.raises(CalibrationError, match="unknown or non-calibratable parameter.*'b_y_frnt'"):
        build_problem(f, [window], car, ["b_y_frnt"])
    with pytest.raises(CalibrationError, match="no case to calibrate on"):
        build_problem(f, [], car, ["I_zz"])
    with pytest.raises(CalibrationError, match="no parameter"):
        build_problem(f, [window], car, [])
    with pytest.raises(CalibrationError, match=r"bounds of I_zz \[2000, 3000\] do not contain its start value 1791"):
        build_problem(f, [window], car, ["I_zz"], {"I_zz": (2000.0, 3000.0)})
    with pytest.raises(CalibrationError, match="not calibrated"):
        build_problem(f, [window], car, ["I_zz"], {"m": (1.0, 2.0)})
    with pytest.raises(CalibrationError, match="non-calibratable.*'g'"):
        build_problem(f, [window], car, ["g"])
    with pytest.raises(CalibrationError, match=r"^--substeps 0: the RK4 steps per communication interval must be >= 1$"):
        build_problem(f, [window], car, ["I_zz"], substeps=0)
    with pytest.raises(CalibrationError, match=r"^--sensitivity-substeps 0: .* must be >= 1$"):
        build_problem(f, [window], car, ["I_zz"], sensitivity_substeps=0)
    with pytest.raises(CalibrationError, match=r"^--substeps 4 must be a multiple of --sensitivity-substeps 3"):
        build_problem(f, [window], car, ["I_zz"], substeps=4, sensitivity_substeps=3, simulation="rk4")
    with pytest.raises(CalibrationError, match="expected NAME=LO:HI"):
        parse_bounds(["I_zz=1000"])
    with pytest.raises(CalibrationError, match="LO < HI"):
        parse_bounds(["I_zz=3000:1000"])


def test_command_bad_input_exit_2(capsys):
    from harness.cli import main
    assert main(["calibrate", "--cases", "no_such_case", "--parameters", "I_zz", "--out", "/nonexistent/x"]) == 2
    assert "unknown case(s) no_such_case" in capsys.readouterr().err
    assert main(["calibrate", "--cases", "dlc_080", "--holdout", "dlc_080", "--parameters", "I_zz", "--out", "x"]) == 2
    assert "both fitted and held out" in capsys.readouterr().err


# ------------------------------------------------------------ sweeps: Dask, worker processes, dead workers

def _kill_first_time(marker: str, task, item):
    """Kills the worker process that runs it the first time (a marker file remembers), then runs task."""
    if not os.path.exists(marker):
        with open(marker, "w"):
            pass
        os._exit(1)
    return task(item)


def _windows(made):
    return [CaseData(f"w{k}", made.time[:n], made.inputs[:n], made.x0, {s: v[:n] for s, v in made.data.items()})
            for k, n in enumerate((120, 200, 301))]


def test_sweeps_on_dask_equal_serial_also_when_a_worker_dies(fmu_path, car, made, tmp_path):
    distributed = pytest.importorskip("distributed")
    cases = _windows(made)
    task = functools.partial(respond, str(fmu_path), car, ("b_y_front", "I_zz"), signals=SIGNALS)

    def run(case):
        return task(case)
    serial = run_all(SerialExecutor(), _Task(task), cases)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        ex = DaskExecutor(client=client)
        parallel = run_all(ex, _Task(task), cases)
        killer = functools.partial(_kill_first_time, str(tmp_path / "killed"), _Task(task))
        survived = run_all(ex, killer, cases)
        # a case failing for its own reason comes back as a reported failure, once
        spin = {**car, "d_y_rear": 0.1 * car["d_y_rear"]}
        failed = run_all(ex, _Task(functools.partial(respond, str(fmu_path), spin, ("I_zz",), signals=SIGNALS)),
                         [made])
    assert (tmp_path / "killed").exists()
    for a, b, c in zip(serial, parallel, survived):
        assert np.array_equal(a.y, b.y) and np.array_equal(a.dy_dp, b.dy_dp)
        assert np.array_equal(a.y, c.y) and np.array_equal(a.dy_dp, c.dy_dp)
    assert failed[0].y is None and "below minimum speed" in failed[0].failure


def test_process_pool_survives_a_dying_worker(fmu_path, car, made, tmp_path):
    cases = _windows(made)
    task = _Task(functools.partial(respond, str(fmu_path), car, ("I_zz",), signals=("v_y",)))
    serial = run_all(SerialExecutor(), task, cases)
    ex = ResilientProcessExecutor(2)
    try:
        survived = run_all(ex, functools.partial(_kill_first_time, str(tmp_path / "killed"), task), cases)
    finally:
        ex.close()
    assert ex.restarts >= 1
    for a, c in zip(serial, survived):
        assert np.array_equal(a.y, c.y) and np.array_equal(a.dy_dp, c.dy_dp)


def test_calibration_on_dask_equals_serial(fmu_path, car, made):
    distributed = pytest.importorskip("distributed")
    cases = _windows(made)
    names = ["b_y_front", "I_zz"]
    serial = calibrate(build_problem(str(fmu_path), cases, car, names), max_iterations=3)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        dask = calibrate(build_problem(str(fmu_path), cases, car, names), DaskExecutor(client=client), max_iterations=3)
    assert np.array_equal(serial.lm.theta, dask.lm.theta) and serial.cost == dask.cost


class _Task:
    """A picklable callable (a lambda is not)."""

    def __init__(self, fn):
        self.fn = fn

    def __call__(self, case):
        return self.fn(case)


def test_more_parameters_than_one_call_of_the_vector_entry_point_takes(fmu_path, car, made):
    """Seven parameters: the FMU's vector entry point takes at most 6 directions a call (docs/model.md), so
    the kernel splits them; the result equals the central differences as for fewer parameters."""
    names = ["b_y_front", "d_y_rear", "I_zz", "h", "m", "a", "c_y_rear"]
    exact = respond(str(fmu_path), car, names, made, SIGNALS)
    central = respond(str(fmu_path), car, names, made, SIGNALS, differences="central",
                      parameter_derivatives="differences")
    assert exact.failure is None, exact.failure
    scale = np.max(np.abs(central.dy_dp), axis=0)
    assert np.max(np.abs(exact.dy_dp - central.dy_dp) / scale) < 1e-6
