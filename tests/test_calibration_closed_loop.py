"""Closed-loop calibration (harness.calibration.closed_loop): the discrete closed loop is the validation's
closed-loop co-simulation up to its input hold and RK4 truncation; its forward sensitivities are those of
whole closed-loop simulations; it recovers known parameters from closed-loop traces the FMU made with the
same driver; bad option combinations are refused in one line. dlc_080 over 0-3 s keeps it fast."""
from __future__ import annotations

import numpy as np
import pytest

from harness.calibration import CalibrationError, CaseData, build_problem, calibrate
from harness.calibration.closed_loop import (
    PATH_ERROR,
    ClosedLoopCase,
    closed_loop_data,
    respond_closed,
)
from harness.cli import main
from harness.cosim import CoSimulator, controller_for_case
from harness.crosscheck import load_cases
from harness.presets import resolve_car

SIGNALS = ("v_x", "v_y", "psi_dot", "load_front", "load_rear", PATH_ERROR)
TRUE_FACTORS = {"b_y_front": 1.1, "I_zz": 0.9, "d_y_rear": 0.95}


@pytest.fixture(scope="module")
def case():
    return load_cases(["dlc_080"])[0]


@pytest.fixture(scope="module")
def preset():
    return resolve_car("bmw320i")


@pytest.fixture(scope="module")
def car(preset):
    return dict(preset.parameters)


@pytest.fixture(scope="module")
def window(case):
    """dlc_080 from its start through the first lane change, closed loop."""
    return closed_loop_data(case, stop=3.0)


@pytest.fixture(scope="module")
def spec(case, preset):
    return ClosedLoopCase.of(case, preset.driven_axle)


def cosim_closed_loop(fmu_path, case, preset, window, parameters):
    """The validation's closed loop (CoSimulator.closed_loop with controller_for_case), a tight tolerance."""
    ctl = controller_for_case(case, preset.with_parameters(**parameters))
    with CoSimulator(fmu_path) as sim:
        tr = sim.closed_loop(window.time, window.x0, ctl, {**parameters, "cs_rel_tol": 1e-12})
    assert tr.failure is None
    return tr


def test_the_discrete_closed_loop_is_the_cosimulation_to_its_hold_and_truncation(fmu_path, case, preset, car,
                                                                                  window, spec):
    tr = cosim_closed_loop(fmu_path, case, preset, window, car)
    d = np.column_stack([tr.signals[s] for s in SIGNALS[:-1]])
    gaps = []
    for substeps in (8, 16):
        r = respond_closed(str(fmu_path), car, [], window, spec, SIGNALS, sensitivities=False, substeps=substeps)
        assert r.failure is None
        gaps.append(np.max(np.abs(r.y[:, :-1] - d) / np.maximum(np.abs(d), 1.0)))
    # measured 2.5e-6 and 6.4e-7: the steering ramp held at each RK4 step's midpoint, second order
    assert gaps[0] < 5e-6, gaps
    assert 3.0 < gaps[0] / gaps[1] < 5.0, gaps


def test_closed_loop_sensitivities_equal_differences_of_whole_closed_loop_simulations(fmu_path, car, window, spec,
                                                                                      monkeypatch):
    # m: the slip mapping of the controller depends on it too (L_p)
    names = ["b_y_front", "I_zz", "m"]
    f = str(fmu_path)
    r = respond_closed(f, car, names, window, spec, SIGNALS, substeps=4, differences="central")
    assert r.failure is None
    scale = np.max(np.abs(r.dy_dp), axis=0)
    assert np.all(scale > 0)
    fd = {}
    for rel in (1e-3, 1e-4):
        fd[rel] = np.empty_like(r.dy_dp)
        for i, n in enumerate(names):
            dp = rel * car[n]
            plus = respond_closed(f, {**car, n: car[n] + dp}, [], window, spec, SIGNALS, sensitivities=False, substeps=4)
            minus = respond_closed(f, {**car, n: car[n] - dp}, [], window, spec, SIGNALS, sensitivities=False, substeps=4)
            fd[rel][:, :, i] = (plus.y - minus.y) / (2 * dp)
    own = np.max(np.abs(fd[1e-3] - fd[1e-4]), axis=0) / scale
    gap = np.max(np.abs(fd[1e-4] - r.dy_dp), axis=0) / scale
    assert np.all(gap <= 2 * own + 1e-9), (gap, own)
    assert gap.max() < 1e-6, gap
    forward = respond_closed(f, car, names, window, spec, SIGNALS, substeps=4)   # F_p by forward differences
    assert np.max(np.abs(forward.dy_dp - r.dy_dp) / scale) < 1e-5
    # the controller's own dependence on m (L_p) matters: without it v_x's sensitivity to m is 27 % off
    import harness.calibration.closed_loop as cl
    monkeypatch.setattr(cl, "_same_law", lambda a, b: True)
    without = respond_closed(f, car, ["m"], window, spec, SIGNALS, substeps=4, differences="central")
    assert np.max(np.abs(without.dy_dp[:, 0, 0] - r.dy_dp[:, 0, 2])) > 0.1 * scale[0, 2]


def test_recovers_perturbed_parameters_from_closed_loop_traces_of_the_fmu(fmu_path, case, preset, car, window, spec):
    truth = {**car, **{n: car[n] * f for n, f in TRUE_FACTORS.items()}}
    tr = cosim_closed_loop(fmu_path, case, preset, window, truth)
    data = {s: tr.signals[s] for s in SIGNALS[:-1]}
    data[PATH_ERROR] = np.zeros(len(window.time))
    made = CaseData("dlc_080", window.time, tr.inputs, window.x0, data)
    made_spec = ClosedLoopCase(case, preset.driven_axle, tr.signals["x"], tr.signals["y"])   # its own path
    problem = build_problem(str(fmu_path), [made], car, list(TRUE_FACTORS), signals=SIGNALS, substeps=16,
                            loop="closed", closed={"dlc_080": made_spec})
    result = calibrate(problem)
    for e in result.estimates:
        # the discrete model differs from the co-simulation by < 1e-6 relative (16 substeps, test above): the
        # values are biased by that much (measured 4.8e-6, 2.1e-6, 8.3e-7)
        assert abs(e.value / truth[e.name] - 1) < 2e-5, (e.name, e.value, truth[e.name])
    assert result.cost < 1e-10
    assert result.lm.iterations < 15
    # from the discrete closed loop's own traces (the same FMU and driver, 4 substeps): exact recovery
    named = SIGNALS[:-1] + ("x", "y")
    own = respond_closed(str(fmu_path), truth, [], window, spec, named, sensitivities=False, substeps=4)
    exact = CaseData("dlc_080", window.time, window.inputs, window.x0,
                     {s: own.y[:, j] for j, s in enumerate(named)} | {PATH_ERROR: np.zeros(len(window.time))})
    own_spec = ClosedLoopCase(case, preset.driven_axle, exact.data["x"], exact.data["y"])
    result = calibrate(build_problem(str(fmu_path), [exact], car, list(TRUE_FACTORS), signals=SIGNALS, substeps=4,
                                     loop="closed", closed={"dlc_080": own_spec}))
    for e in result.estimates:
        assert abs(e.value / truth[e.name] - 1) < 1e-8, (e.name, e.value, truth[e.name])
    assert result.cost < 1e-20


def test_bad_closed_loop_options_are_refused_in_one_line(fmu_path, car, window, spec, capsys):
    f = str(fmu_path)
    with pytest.raises(CalibrationError, match="path_error is a closed-loop signal"):
        build_problem(f, [window], car, ["I_zz"], signals=SIGNALS)
    with pytest.raises(CalibrationError, match=r"closed loop: no driver for case\(s\) \['dlc_080'\]"):
        build_problem(f, [window], car, ["I_zz"], signals=SIGNALS, loop="closed", closed={})
    with pytest.raises(CalibrationError, match="loop 'half': expected one of open, closed"):
        build_problem(f, [window], car, ["I_zz"], loop="half")

    def one_line(*argv):
        try:
            code = main(list(argv))
        except SystemExit as exc:
            code = exc.code
        err = capsys.readouterr().err
        lines = [line for line in err.splitlines() if line.strip()]
        assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
        return lines[0]

    common = ("calibrate", "--cases", "dlc_080", "--parameters", "I_zz", "--out", "unused", "--fmu", f)
    line = one_line(*common, "--loop", "closed", "--window", "1", "3")
    assert line.startswith("error: --loop closed --window 1 3: the driver starts at the case's StartTime"), line
    line = one_line(*common, "--signals", "v_y", "path_error")
    assert line.startswith("error: signal path_error is a closed-loop signal"), line
    assert "invalid choice: 'both'" in one_line(*common, "--loop", "both")


def test_closed_loop_cases_in_worker_processes_equal_serial(fmu_path, car, case, preset):
    """The (CaseData, ClosedLoopCase) tasks travel to worker processes (the Case pickled, the driver rebuilt
    there) and give the serial responses bit for bit."""
    from harness.calibration.sweep import ResilientProcessExecutor
    short = closed_loop_data(case, stop=1.5)
    other = load_cases(["chicane_050"])[0]
    items = [(short, ClosedLoopCase.of(case, preset.driven_axle)),
             (closed_loop_data(other, stop=1.5), ClosedLoopCase.of(other, preset.driven_axle))]
    problem = build_problem(str(fmu_path), [c for c, _ in items], car, ["I_zz"], signals=SIGNALS, substeps=4,
                            loop="closed", closed={c.name: s for c, s in items})
    theta = np.array([1.05 * car["I_zz"]])
    serial = problem.residuals(problem.responses(theta))
    ex = ResilientProcessExecutor(2)
    try:
        parallel = problem.residuals(problem.responses(theta, ex))
    finally:
        ex.close()
    assert np.array_equal(serial[0], parallel[0]) and np.array_equal(serial[1], parallel[1])


def test_a_reconstructed_driver_that_does_not_steer_as_the_trace_is_reported(fmu_path, car, window, spec, tmp_path,
                                                                              capsys):
    """A closed-loop fit assumes the case's driver drove the trace. dlc_080's driver (the reference's) steers as
    its trace with the preset (2 % rms off over 0-3 s); the synthetic fixture was driven by a steering sine,
    open loop, and the driver reconstructed along its trajectory steers ~20 % off even with its own car (an
    imported FMU trace: 43 %, where the fit walked I_zz to its bound): the command says so before and after its
    table."""
    from pathlib import Path

    from harness.calibration.closed_loop import steering_mismatch
    from harness.crosscheck import read_case
    assert steering_mismatch(str(fmu_path), car, window, spec, 4) < 0.05
    directory = Path(__file__).parent / "fixtures" / "synthetic_sine"
    synthetic = read_case(directory)
    adams = resolve_car("adams")
    m = steering_mismatch(str(fmu_path), adams.parameters, closed_loop_data(synthetic, stop=3.0),
                          ClosedLoopCase.of(synthetic, adams.driven_axle), 4)
    assert m > 0.15, m
    assert main(["calibrate", "--loop", "closed", "--cases", str(directory), "--car", "adams", "--parameters", "I_zz",
                 "--window", "0", "2", "--max-iterations", "1", "--substeps", "2", "--workers", "1",
                 "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert out.count("warning: case synthetic_sine is not a documented manoeuvre") == 2, out
    assert "steers" in out and "use --loop open" in out
