"""The FMI 2.0 interface of the LT-CAR FMU, through fmpy.

Validation and the fmpy command line; Co-Simulation against Model Exchange
integrated by scipy; directional derivatives; FMU state save/restore and
serialization (also across processes); independence of instances; refusal of
every bad input with a message naming it, and recovery by fmi2Reset; log
categories.

Relative errors of trajectories are defined per signal: max over the
communication points of |CS - ME| divided by the max over the same points of
|ME| (the signal's own magnitude), so a signal that passes through zero is not
judged by its small values.
"""
from __future__ import annotations

import csv
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from harness.cosim import simulate_cosimulation
from harness.fmi import ModelEvaluationError, ModelExchangeEvaluator

REPO = Path(__file__).resolve().parent.parent
STATES = ["x", "y", "psi", "v_x", "v_y", "psi_dot"]
INPUTS = ["delta", "kappa_front", "kappa_rear"]
COMPARED_OUTPUTS = ["load_front", "load_rear", "a_x", "a_y", "beta", "beta_front"]


def braking_turn(t):
    """30 m/s, steering ramp to 0.05 rad in 1 s, both axles braking with a slip ramp to -0.05."""
    t = np.asarray(t, dtype=float)
    delta = 0.05 * np.clip(t / 1.0, 0.0, 1.0)
    kappa = -0.05 * np.clip((t - 0.5) / 2.0, 0.0, 1.0)
    return np.column_stack([delta, kappa, kappa])


def me_reference(fmu, t, U, x0, parameters=None, slopes=None):
    """ME integrated by solve_ivp (DOP853, rtol 1e-10) from one communication point to the next, the inputs
    held at U[k] over [t_k, t_k+1) (or U[k] + slopes[k] (s - t_k) if slopes are given), as CS holds them."""
    X = [np.asarray(x0, dtype=float)]
    with ModelExchangeEvaluator(fmu, parameters=parameters) as ev:
        for k in range(len(t) - 1):
            if slopes is None:
                def rhs(s, y, u=U[k]):
                    return ev.derivatives(y, u)
            else:
                def rhs(s, y, u=U[k], du=slopes[k], tk=t[k]):
                    return ev.derivatives(y, u + du * (s - tk))
            sol = solve_ivp(rhs, (t[k], t[k + 1]), X[-1], method="DOP853", rtol=1e-10, atol=1e-10)
            assert sol.success, sol.message
            X.append(sol.y[:, -1])
    return np.array(X)


def relative_errors(actual, reference):
    """Per signal: max |actual - reference| / max |reference| (see the module docstring)."""
    return np.max(np.abs(actual - reference), axis=0) / np.max(np.abs(reference), axis=0)


# ----------------------------------------------------- validation and CLI

def test_validate_fmu_finds_no_problem(fmu_path):
    assert validate_fmu(str(fmu_path)) == []


def test_both_interfaces_and_capabilities_declared(fmu):
    md = fmu.model_description
    assert md.fmiVersion == "2.0"
    assert md.modelExchange is not None and md.coSimulation is not None
    assert md.modelExchange.providesDirectionalDerivative
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert [v.name for v in md.modelVariables if v.causality == "input"] == INPUTS
    assert [d.variable.name for d in md.derivatives] == [f"der({s})" for s in STATES]


def _fmpy_cli(*args):
    fmpy_exe = Path(sys.executable).with_name("fmpy")
    return subprocess.run([str(fmpy_exe), *args], capture_output=True, text=True, timeout=60)


def test_fmpy_cli_validate_and_simulate_with_input_csv(fmu_path, presets, tmp_path):
    assert "No problems found" in _fmpy_cli("validate", str(fmu_path)).stdout
    inp = tmp_path / "input.csv"
    inp.write_text("time,delta,kappa_front,kappa_rear\n0,0,0,0\n1,0.04,0,0\n2,0.04,-0.03,-0.03\n3,0.04,-0.03,-0.03\n")
    results = {}
    for kind in ("CoSimulation", "ModelExchange"):
        out = tmp_path / f"out_{kind}.csv"
        proc = _fmpy_cli("simulate", str(fmu_path), "--interface-type", kind, "--input-file", str(inp),
                         "--output-file", str(out), "--stop-time", "3", "--output-interval", "0.01",
                         "--relative-tolerance", "1e-8", "--start-values", "v_x", "25",
                         "--output-variables", "x", "y", "psi", "v_x", "psi_dot", "delta", "load_front", "load_rear")
        assert proc.returncode == 0, proc.stderr
        with out.open() as fh:
            rows = list(csv.DictReader(fh))
        results[kind] = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    p = presets["sports"].parameters
    L = p["a"] + p["b"]
    for r in results.values():
        assert len(r["time"]) == 301 and r["time"][-1] == pytest.approx(3.0)
        assert r["load_front"][0] == pytest.approx(p["m"] * p["g"] * p["b"] / L, rel=1e-12)  # static at t = 0
        np.testing.assert_allclose(r["load_front"] + r["load_rear"], p["m"] * p["g"], rtol=1e-9)
        # one second of straight driving at 25 m/s while the steering ramps up from 0
        assert r["x"][10] == pytest.approx(2.5, rel=1e-5)
        assert np.all(r["y"][50:] > 0) and np.all(np.diff(r["psi"][20:]) > 0)  # positive steering turns right
        assert r["v_x"][-1] < r["v_x"][200] - 3.0  # it brakes in the last second
        assert r["delta"][150] == pytest.approx(0.04)
    cs, me = results["CoSimulation"], results["ModelExchange"]
    # CS holds the CSV inputs over each 10 ms step, ME interpolates them: the runs differ by O(10 ms) only
    for name in ("x", "y", "psi", "v_x"):
        assert relative_errors(cs[name][:, None], me[name][:, None])[0] < 5e-3


def test_binary_agrees_with_model_description(raw_instance, fmu):
    """The value references, names and start values compiled into the binary are those of the XML: every
    Real with a start value reads back as it, and every settable Real refuses NaN under its own name and
    value reference."""
    md = fmu.model_description
    inst = raw_instance("cs")
    inst.f.setupExperiment(startTime=0.0)
    inst.f.enterInitializationMode()
    reals = [v for v in md.modelVariables if v.type == "Real"]
    with_start = [v for v in reals if v.start is not None]
    assert len(with_start) > 40
    np.testing.assert_array_equal(inst.f.getReal([v.valueReference for v in with_start]),
                                  [float(v.start) for v in with_start])
    settable = [v for v in reals if v.causality in ("parameter", "input")]
    for v in settable:
        inst.f.reset()
        inst.f.setupExperiment(startTime=0.0)
        inst.expect_error(inst.f.setReal, [v.valueReference], [float("nan")],
                          fragments=[f"variable {v.name} (value reference {v.valueReference})"])


# ------------------------------------------------------------- ME vs CS

def test_cosimulation_through_fmpy_matches_model_exchange(fmu):
    """Braking in a turn, 4 s at 10 ms communication steps: every state and output within 1e-6 (relative)."""
    dt, T = 0.01, 4.0
    t = np.linspace(0.0, T, 401)
    u = braking_turn(t)
    table = np.array(list(zip(t, *u.T)), dtype=[("time", float)] + [(n, float) for n in INPUTS])
    res = simulate_fmu(str(fmu.unzip_dir), validate=False, fmi_type="CoSimulation", start_time=0.0, stop_time=T,
                       output_interval=dt, input=table, start_values={"v_x": 30.0},
                       output=STATES + INPUTS + COMPARED_OUTPUTS)
    np.testing.assert_allclose(res["time"], t, rtol=0, atol=1e-12)
    # what fmpy held over [t_k, t_k+1) is what the FMU reports at t_k+1
    held = np.column_stack([res[n] for n in INPUTS])[1:]
    np.testing.assert_allclose(held, u[:-1], rtol=0, atol=1e-15)
    X = me_reference(fmu, t, held, [0, 0, 0, 30.0, 0, 0])
    cs = np.column_stack([res[s] for s in STATES])
    assert X[-1, 3] < 15.0 and X[-1, 2] > 1.0  # it really braked and turned
    err = relative_errors(cs, X)
    assert np.all(err < 1e-6), dict(zip(STATES, err))
    with ModelExchangeEvaluator(fmu) as ev:
        me_out = np.array([ev.outputs(X[k + 1], held[k], COMPARED_OUTPUTS) for k in range(len(t) - 1)])
    cs_out = np.column_stack([res[n] for n in COMPARED_OUTPUTS])[1:]
    err = relative_errors(cs_out, me_out)
    assert np.all(err < 1e-6), dict(zip(COMPARED_OUTPUTS, err))


def test_cosimulation_with_variable_communication_steps(fmu, presets):
    rng = np.random.default_rng(11)
    steps = rng.uniform(0.001, 0.05, 400)
    t = np.concatenate([[0.0], np.cumsum(steps)])
    t = t[t <= 3.5]
    u = braking_turn(t)
    params = presets["saloon"].parameters
    cs = simulate_cosimulation(fmu, t, u, [0, 0, 0, 30.0, 0, 0], parameters=params, outputs=STATES)
    X = me_reference(fmu, t, u, [0, 0, 0, 30.0, 0, 0], parameters=params)
    err = relative_errors(cs, X)
    assert np.all(err < 1e-6), dict(zip(STATES, err))


def test_cosimulation_with_linear_inputs_from_input_derivatives(raw_instance, fmu):
    """fmi2SetRealInputDerivatives (order 1) before a step: the FMU extrapolates the inputs linearly over it."""
    t = np.linspace(0.0, 3.0, 151)  # 20 ms steps
    u = braking_turn(t)
    slopes = np.diff(u, axis=0) / np.diff(t)[:, None]
    inst = raw_instance("cs")
    inst.initialize(v_x=30.0)
    u_vr = [inst.vr[n] for n in INPUTS]
    cs = [inst.get(*STATES)]
    for k in range(len(t) - 1):
        inst.f.setReal(u_vr, list(u[k]))
        inst.f.setRealInputDerivatives(u_vr, [1, 1, 1], list(slopes[k]))
        inst.f.doStep(t[k], t[k + 1] - t[k])
        cs.append(inst.get(*STATES))
    cs = np.array(cs)
    X = me_reference(fmu, t, u, [0, 0, 0, 30.0, 0, 0], slopes=slopes)
    err = relative_errors(cs, X)
    assert np.all(err < 1e-6), dict(zip(STATES, err))
    held = me_reference(fmu, t, u, [0, 0, 0, 30.0, 0, 0])
    assert np.max(relative_errors(held, X)) > 1e-4  # the input derivatives made a difference


# ------------------------------------------------- directional derivatives

def _unknowns(fmu):
    md = fmu.model_description
    outs = [v.name for v in md.modelVariables if v.causality == "output" and v.name not in STATES]
    return outs + [f"der({s})" for s in STATES]


class _Point:
    """An ME instance evaluated at (x, u) for all unknowns, with directional derivatives."""

    def __init__(self, inst, unknowns):
        from conftest import as_ctypes
        self.inst, self.as_ctypes = inst, as_ctypes
        self.uvr = [inst.vr[n] for n in unknowns]
        self.kvr = [inst.vr[n] for n in STATES + INPUTS]

    def values(self, z):
        f = self.inst.f
        f.setContinuousStates(self.as_ctypes(z[:6]), 6)
        f.setReal(self.kvr[6:], list(z[6:]))
        return np.array(f.getReal(self.uvr))

    def jacobian(self, z):
        self.values(z)
        return np.array([self.inst.f.getDirectionalDerivative(self.uvr, [k], [1.0]) for k in self.kvr]).T

    def central_differences(self, z, h):
        C = np.empty((len(self.uvr), len(z)))
        for j in range(len(z)):
            zp, zm = z.copy(), z.copy()
            zp[j] += h[j]
            zm[j] -= h[j]
            C[:, j] = (self.values(zp) - self.values(zm)) / (2 * h[j])
        return C


# characteristic size of each known (x, y, psi, v_x, v_y, psi_dot, delta, kappa_f, kappa_r)
KNOWN_SCALE = np.array([10.0, 10.0, 1.0, 20.0, 1.0, 0.3, 0.1, 0.05, 0.05])


def _random_z(rng):
    return np.array([rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-3, 3), rng.uniform(5, 40),
                     rng.uniform(-2, 2), rng.uniform(-0.6, 0.6), rng.uniform(-0.2, 0.2),
                     rng.uniform(-0.12, 0.12), rng.uniform(-0.12, 0.12)])


def _scaled_error(J, C):
    """Per unknown: max_j |J_ij - C_ij| s_j / max_j |J_ij| s_j, s_j the size of known j (an unknown that
    depends on no known, such as a bicycle-model load, is judged by the absolute difference)."""
    A, B = J * KNOWN_SCALE, C * KNOWN_SCALE
    row = np.max(np.abs(A), axis=1)
    return np.max(np.abs(A - B), axis=1) / np.where(row > 0, row, 1.0)


@pytest.mark.parametrize("variant", ["lt_car", "lt2_car", "bicycle"])
def test_directional_derivatives_match_central_differences(raw_instance, fmu, variant):
    """All outputs and derivatives w.r.t. all states and inputs, at 15 random points: agreement to 1e-6
    (relative, per unknown, see _scaled_error); central differences with h = 1e-5 s_j are good to ~1e-8."""
    inst = raw_instance("me")
    inst.initialize(variant={"lt_car": 1, "lt2_car": 2, "bicycle": 3}[variant])
    unknowns = _unknowns(fmu)
    point = _Point(inst, unknowns)
    rng = np.random.default_rng(5)
    worst = np.zeros(len(unknowns))
    for _ in range(15):
        z = _random_z(rng)
        if variant == "lt2_car":
            z[7:] *= 0.25  # linear tires do not saturate: keep |mu_x| physical
        J = point.jacobian(z)
        C = point.central_differences(z, 1e-5 * KNOWN_SCALE)
        worst = np.maximum(worst, _scaled_error(J, C))
    assert np.all(worst < 1e-6), {n: e for n, e in zip(unknowns, worst) if e >= 1e-6}


def test_central_differences_converge_quadratically_to_the_directional_derivatives(raw_instance, fmu):
    """If fmi2GetDirectionalDerivative were itself a difference quotient, the error of central differences
    against it would stall; against the exact derivative it falls like h^2 (100x per decade of h)."""
    inst = raw_instance("me")
    inst.initialize()
    point = _Point(inst, _unknowns(fmu))
    z = np.array([3.0, -4.0, 0.4, 24.0, -1.2, 0.35, 0.06, -0.04, 0.03])
    J = point.jacobian(z)
    e3 = np.max(_scaled_error(J, point.central_differences(z, 1e-3 * KNOWN_SCALE)))
    e4 = np.max(_scaled_error(J, point.central_differences(z, 1e-4 * KNOWN_SCALE)))
    assert 1e-7 < e3 < 1e-2
    assert 0.003 < e4 / e3 < 0.03


def test_directional_derivative_is_linear_in_the_seed(raw_instance, fmu):
    inst = raw_instance("me")
    inst.initialize()
    point = _Point(inst, _unknowns(fmu))
    rng = np.random.default_rng(9)
    for _ in range(5):
        z = _random_z(rng)
        J = point.jacobian(z)
        seed = rng.normal(size=9) * KNOWN_SCALE
        combined = np.array(inst.f.getDirectionalDerivative(point.uvr, point.kvr, list(seed)))
        bound = np.abs(J) @ np.abs(seed)
        assert np.all(np.abs(combined - J @ seed) <= 1e-13 * bound + 1e-300)
        # forward-mode derivatives scale exactly with a power-of-two seed (a difference quotient would not)
        for factor in (0.5, 8.0):
            scaled = np.array(inst.f.getDirectionalDerivative(point.uvr, point.kvr, list(factor * seed)))
            np.testing.assert_array_equal(scaled, factor * combined)


def test_kinematic_and_invariance_derivatives_are_exact(raw_instance, fmu):
    """x' = v_x cos psi - v_y sin psi, y' = v_x sin psi + v_y cos psi, psi' = psi_dot; v and beta by
    definition; the dynamics do not depend on x, y, psi (Section II-C)."""
    inst = raw_instance("me")
    inst.initialize()
    names = ["der(x)", "der(y)", "der(psi)", "der(v_x)", "der(v_y)", "der(psi_dot)", "v", "beta"]
    point = _Point(inst, names)
    rng = np.random.default_rng(2)
    for _ in range(10):
        z = _random_z(rng)
        _, _, psi, vx, vy, _ = z[:6]
        J = point.jacobian(z)
        d = {(n, k): J[i, j] for i, n in enumerate(names) for j, k in enumerate(STATES + INPUTS)}
        assert d["der(x)", "v_x"] == pytest.approx(np.cos(psi), rel=1e-15, abs=1e-16)
        assert d["der(x)", "v_y"] == pytest.approx(-np.sin(psi), rel=1e-15, abs=1e-16)
        assert d["der(y)", "v_x"] == pytest.approx(np.sin(psi), rel=1e-15, abs=1e-16)
        assert d["der(x)", "psi"] == pytest.approx(-vx * np.sin(psi) - vy * np.cos(psi), rel=1e-14)
        assert d["der(y)", "psi"] == pytest.approx(vx * np.cos(psi) - vy * np.sin(psi), rel=1e-14)
        assert d["der(psi)", "psi_dot"] == 1.0
        assert d["v", "v_x"] == pytest.approx(vx / np.hypot(vx, vy), rel=1e-14)
        assert d["beta", "v_y"] == pytest.approx(vx / (vx ** 2 + vy ** 2), rel=1e-14)
        for n in names:
            assert d[n, "x"] == 0.0 and d[n, "y"] == 0.0
        for n in ("der(v_x)", "der(v_y)", "der(psi_dot)"):
            assert d[n, "psi"] == 0.0


def test_directional_derivative_rejects_a_known_that_is_not_a_state_or_input(raw_instance):
    inst = raw_instance("me")
    inst.initialize()
    inst.expect_error(inst.f.getDirectionalDerivative, [inst.vr["der(v_x)"]], [inst.vr["load_front"]], [1.0],
                      fragments=["known value reference 19", "not a continuous state or an input"])


# ---------------------------------------------------------------- FMU state

def _run(inst, t0, n, dt=0.01):
    """n steps of the braking turn from t0; returns the raw bits of states and outputs at each point."""
    out = []
    names = STATES + COMPARED_OUTPUTS
    for k in range(n):
        t = t0 + k * dt
        inst.f.setReal([inst.vr[v] for v in INPUTS], list(braking_turn([t])[0]))
        inst.f.doStep(t, dt)
        out.append(inst.get(*names))
    return np.array(out).view(np.uint64)


def test_fmu_state_restore_replays_bit_for_bit(raw_instance):
    inst = raw_instance("cs")
    inst.initialize(v_x=30.0)
    _run(inst, 0.0, 80)
    state = inst.f.getFMUstate()
    first = _run(inst, 0.8, 80)
    inst.f.setFMUstate(state)
    again = _run(inst, 0.8, 80)
    np.testing.assert_array_equal(again, first)
    # serialized into a fresh instance that was never initialized
    blob = inst.f.serializeFMUstate(state)
    inst.f.freeFMUstate(state)
    assert blob[:8] == b"LTCARFMU"
    assert int.from_bytes(blob[8:12], sys.byteorder) == 1  # version
    assert int.from_bytes(blob[12:16], sys.byteorder) == len(blob)  # size
    other = raw_instance("cs", name="restored")
    restored = other.f.deSerializeFMUstate(blob)
    other.f.setFMUstate(restored)
    other.f.freeFMUstate(restored)
    np.testing.assert_array_equal(_run(other, 0.8, 80), first)


def test_model_exchange_state_restore(raw_instance):
    from conftest import as_ctypes
    inst = raw_instance("me")
    inst.initialize()
    x = as_ctypes([1.0, 2.0, 0.3, 25.0, -0.4, 0.2])
    inst.f.setContinuousStates(x, 6)
    inst.set(delta=0.03, kappa_rear=0.02)
    inst.f.setTime(1.5)
    before = np.array(inst.get(*(f"der({s})" for s in STATES), *COMPARED_OUTPUTS))
    state = inst.f.getFMUstate()
    inst.f.setContinuousStates(as_ctypes([0, 0, 0, 10.0, 0, 0]), 6)
    inst.set(delta=-0.1)
    blob = inst.f.serializeFMUstate(state)
    inst.f.setFMUstate(state)
    after = np.array(inst.get(*(f"der({s})" for s in STATES), *COMPARED_OUTPUTS))
    np.testing.assert_array_equal(after.view(np.uint64), before.view(np.uint64))
    assert inst.get("v_x", "delta") == [25.0, 0.03]
    # a Co-Simulation instance refuses a Model Exchange state
    cs = raw_instance("cs", name="cs")
    cs.expect_error(cs.f.deSerializeFMUstate, blob, fragments=["other interface type"])
    # ... and so does fmi2SetFMUstate with the state itself (it would leave the instance in a mode of the
    # other interface, refusing every further call)
    cs2 = raw_instance("cs", name="cs2")
    cs2.initialize()
    cs2.expect_error(cs2.f.setFMUstate, state, fragments=["other interface type"])


def test_input_derivatives_keep_inputs_in_range_and_end_at_the_extrapolated_value(raw_instance):
    """After a step with input derivatives the inputs hold their value at the step's end (the outputs at
    t_end match the states and inputs of t_end); a derivative that takes an input outside its range over the
    step is refused, naming the input."""
    inst = raw_instance("cs")
    inst.initialize(v_x=20.0)
    d = inst.vr["delta"]
    inst.f.setReal([d], [0.0])
    inst.f.setRealInputDerivatives([d], [1], [0.1])
    inst.f.doStep(0.0, 0.5)
    delta_end, a_y = inst.get("delta", "a_y")
    assert delta_end == pytest.approx(0.05, rel=1e-15)
    inst.f.setReal([d], [delta_end])   # the same input set explicitly: the same outputs
    assert inst.get("a_y")[0] == a_y
    k = inst.vr["kappa_front"]
    inst.f.setRealInputDerivatives([k], [1], [10.0])
    inst.expect_error(inst.f.doStep, 0.5, 0.5, fragments=["kappa_front", "reaches 5", "outside its range [-1, 1]"])


CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    sys.path.insert(0, {tests!r})
    from conftest import RawInstance
    from harness.fmi import LoadedFmu
    from test_fmu_interface import _run
    fmu = LoadedFmu.load({fmu!r})
    inst = RawInstance(fmu, kind="cs", name="child")
    inst.initialize(v_x=30.0)
    _run(inst, 0.0, 60)
    state = inst.f.getFMUstate()
    open({blob!r}, "wb").write(inst.f.serializeFMUstate(state))
    np.save({result!r}, _run(inst, 0.6, 120))
    inst.free()
    fmu.cleanup()
""")


def test_serialized_state_replays_bit_for_bit_in_another_process(raw_instance, fmu_path, tmp_path):
    blob_file, result_file = tmp_path / "state.bin", tmp_path / "child.npy"
    script = CHILD.format(tests=str(REPO / "tests"), fmu=str(fmu_path), blob=str(blob_file), result=str(result_file))
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
                          cwd=str(REPO), env={**os.environ, "PYTHONPATH": str(REPO)})
    assert proc.returncode == 0, proc.stderr
    child = np.load(result_file)
    inst = raw_instance("cs", name="parent")
    state = inst.f.deSerializeFMUstate(blob_file.read_bytes())
    inst.f.setFMUstate(state)
    inst.f.freeFMUstate(state)
    mine = _run(inst, 0.6, 120)
    assert child.dtype == np.uint64 and child.shape == mine.shape
    np.testing.assert_array_equal(mine, child)


def test_damaged_serialized_states_are_refused(raw_instance):
    inst = raw_instance("cs")
    inst.initialize()
    state = inst.f.getFMUstate()
    blob = inst.f.serializeFMUstate(state)
    inst.f.freeFMUstate(state)

    def refused(data, *fragments):
        other = raw_instance("cs", name="victim")
        return other.expect_error(other.f.deSerializeFMUstate, data, fragments=fragments)

    refused(blob[:-5], "truncated")
    refused(blob[:20], "truncated")
    refused(blob + b"\0", "padded")
    version = bytearray(blob)
    version[8:12] = (7).to_bytes(4, sys.byteorder)
    refused(bytes(version), "version 7")
    flipped = bytearray(blob)
    flipped[200] ^= 0x10
    refused(bytes(flipped), "corrupted", "checksum")
    refused(b"NOTANFMU" + blob[8:], "magic")


# --------------------------------------------------------------- instances

def test_two_instances_in_one_process_are_independent(raw_instance, fmu, presets):
    def start(name, params, v0):
        inst = raw_instance("cs", name=name)
        inst.initialize(v_x=v0, **params)
        return inst

    saloon = {k: v for k, v in presets["saloon"].parameters.items()}
    alone_a = _run(start("a", {}, 30.0), 0.0, 150)
    alone_b = _run(start("b", saloon, 22.0), 0.0, 150)
    a, b = start("a2", {}, 30.0), start("b2", saloon, 22.0)
    me = raw_instance("me", name="me")
    me.initialize(h=0.9, variant=3)
    mixed_a, mixed_b = [], []
    for k in range(150):
        mixed_a.append(_run(a, 0.01 * k, 1)[0])
        me.set(delta=0.1 * np.sin(k))  # a third instance busy in between
        me.get("der(v_y)")
        mixed_b.append(_run(b, 0.01 * k, 1)[0])
    np.testing.assert_array_equal(np.array(mixed_a), alone_a)
    np.testing.assert_array_equal(np.array(mixed_b), alone_b)
    assert not np.array_equal(alone_a, alone_b)


# ----------------------------------------------------------- bad inputs

def _healthy_after_reset(inst):
    """fmi2Reset brings back the start values, and the instance runs again: 0.1 s straight at 20 m/s."""
    inst.f.reset()
    inst.clear_log()
    inst.initialize()
    assert inst.get("m", "v_x") == [1480.0, 20.0]
    for k in range(10):
        inst.f.doStep(0.01 * k, 0.01)
    x, v_x = inst.get("x", "v_x")
    assert x == pytest.approx(2.0, rel=1e-12) and v_x == 20.0
    assert inst.errors() == []


@pytest.mark.parametrize("when", ["before_init", "after_init"])
@pytest.mark.parametrize("name,value,fragments", [
    ("delta", float("nan"), ["delta", "not a finite number"]),
    ("kappa_rear", float("inf"), ["kappa_rear", "not a finite number"]),
    ("kappa_front", 1.5, ["kappa_front", "outside its range"]),
    ("delta", 0.02 + 2 * math.pi, ["delta", "outside its range [-1.5708, 1.5708]"]),
    ("delta", 1e300, ["delta", "outside its range"]),
    ("m", -1.0, ["parameter m", "mass must be positive"]),
    ("m", float("nan"), ["variable m", "not a finite number"]),
    ("I_zz", 0.0, ["parameter I_zz", "invalid"]),
    ("h", -0.1, ["parameter h", "invalid"]),
    ("g", float("-inf"), ["variable g", "not a finite number"]),
    ("d_x_front", float("nan"), ["d_x_front", "not a finite number"]),
    ("v_min", 0.0, ["v_min"]),
    ("cs_rel_tol", 1.0, ["cs_rel_tol", "outside its range"]),
])
def test_bad_real_value_is_refused_by_name_and_reset_recovers(raw_instance, when, name, value, fragments):
    inst = raw_instance("cs")
    if when == "after_init":
        inst.initialize()
    else:
        inst.f.setupExperiment(startTime=0.0)
    inst.expect_error(inst.set, **{name: value}, fragments=fragments)
    # the instance is in error mode until reset
    inst.expect_error(inst.f.doStep, 0.0, 0.01, fragments=["fmi2DoStep", "fmi2Reset"])
    _healthy_after_reset(inst)


@pytest.mark.parametrize("name,value,fragments", [
    ("variant", 7, ["variant", "outside its range [1, 3]"]),
    ("variant", 0, ["variant", "outside its range"]),
    ("loss_function_form", 3, ["loss_function_form", "outside its range [1, 2]"]),
])
def test_bad_enumeration_parameter_is_refused(raw_instance, name, value, fragments):
    inst = raw_instance("cs")
    inst.expect_error(inst.set, **{name: value}, fragments=fragments)
    _healthy_after_reset(inst)


def test_nan_continuous_state_is_refused(raw_instance):
    from conftest import as_ctypes
    inst = raw_instance("me")
    inst.initialize()
    inst.expect_error(inst.f.setContinuousStates, as_ctypes([0, 0, 0, float("nan"), 0, 0]), 6,
                      fragments=["state v_x", "not a finite number"])
    inst.f.reset()
    inst.initialize()
    dx = as_ctypes([0.0] * 6)
    inst.f.getDerivatives(dx, 6)
    assert list(dx) == [20.0, 0, 0, 0, 0, 0]


# braking from 12 m/s, then the slip ramps to traction: the speed dips to ~4.69 m/s at t ~ 2 s and recovers
DIP_START = {"v_x": 12.0, "kappa_front": -0.03, "kappa_rear": -0.03}
DIP_SLOPE, DIP_T = 0.015, 4.0


def _dip_instance(raw_instance, name, **settings):
    inst = raw_instance("cs", name=name)
    inst.initialize(**DIP_START, **settings)
    inst.f.setRealInputDerivatives([inst.vr["kappa_front"], inst.vr["kappa_rear"]], [1, 1], [DIP_SLOPE] * 2)
    return inst


def test_refused_stage_point_shrinks_the_step_instead_of_failing(raw_instance):
    """A Runge-Kutta stage point below v_min (the accepted trajectory stays above it) is a rejected step, not a
    failed doStep; a trajectory that does cross v_min still fails, at the crossing."""
    fine = _dip_instance(raw_instance, "fine", cs_max_step=0.01)
    t, h, v_x = 0.0, 0.01, []
    while t < DIP_T - 1e-12:
        k = DIP_START["kappa_rear"] + DIP_SLOPE * t
        fine.set(kappa_front=k, kappa_rear=k)
        fine.f.setRealInputDerivatives([fine.vr["kappa_front"], fine.vr["kappa_rear"]], [1, 1], [DIP_SLOPE] * 2)
        fine.f.doStep(t, h)
        t += h
        v_x.append(fine.get("v_x")[0])
    v_low, t_low = min(v_x), h * (1 + int(np.argmin(v_x)))
    assert 4.0 < v_low < 5.0 and 1.5 < t_low < 2.5, (v_low, t_low)
    # v_min just below the dip: one long doStep with long internal steps (their stage points undershoot)
    coarse = _dip_instance(raw_instance, "coarse", cs_max_step=0.5, v_min=0.9999 * v_low)
    coarse.f.doStep(0.0, DIP_T)
    assert coarse.errors() == []
    assert coarse.get("v_x")[0] == pytest.approx(v_x[-1], rel=1e-4)
    # v_min just above the dip: the solution leaves the domain; the failure names it near the crossing
    crossing = _dip_instance(raw_instance, "crossing", cs_max_step=0.5, v_min=1.001 * v_low)
    msg = crossing.expect_error(crossing.f.doStep, 0.0, DIP_T, fragments=["fmi2DoStep", "below minimum speed"])
    t_fail = float(msg.split("model evaluation failed at t = ")[1].split(":")[0])
    assert t_low - 0.5 < t_fail < t_low, (t_fail, t_low)


def test_speed_below_v_min_is_an_error_not_nan(raw_instance, fmu):
    inst = raw_instance("cs")
    inst.f.setupExperiment(startTime=0.0)
    inst.set(v_x=0.5)
    inst.f.enterInitializationMode()
    inst.expect_error(inst.f.exitInitializationMode, fragments=["below minimum speed", "v_x = 0.5", "v_min = 1"])
    _healthy_after_reset(inst)
    # braking to a standstill: doStep stops with the condition named, at the time it happened
    inst.f.reset()
    inst.initialize(v_x=5.0, kappa_front=-0.1, kappa_rear=-0.1)
    t, msg = 0.0, None
    while t < 5.0:
        try:
            inst.f.doStep(t, 0.01)
        except FMICallException:
            msg = "\n".join(inst.errors())
            break
        t += 0.01
    assert msg is not None and "below minimum speed" in msg and "fmi2DoStep" in msg
    assert 0.2 < t < 1.0  # 4 m/s lost at ~1.3 g
    _healthy_after_reset(inst)
    # the harness turns it into an exception with the same message
    with ModelExchangeEvaluator(fmu) as ev:
        with pytest.raises(ModelEvaluationError, match="below minimum speed"):
            ev.derivatives([0, 0, 0, 0.9, 0, 0], [0, 0, 0])
        assert np.all(np.isfinite(ev.derivatives([0, 0, 0, 1.1, 0, 0], [0, 0, 0])))


def test_singular_extended_mass_matrix_is_refused_where_theorem_2_5_says(fmu, presets):
    """A tall car (h = 1.9 m) with strong rear traction: a + b + h (mu_fx - mu_rx) reaches 0 before the rear
    tire's peak (d_x = 1.355 > (a+b)/h = 1.29). The FMU must refuse exactly where the Theorem 2.5 factor
    (a+b+h(mu_fx-mu_rx))/(a+b) falls below det_tolerance, and name the condition."""
    p = {**presets["sports"].parameters, "h": 1.9}
    L = p["a"] + p["b"]
    for tol in (1e-3, 0.05):
        with ModelExchangeEvaluator(fmu, parameters={**p, "det_tolerance": tol}) as ev:
            x = [0, 0, 0, 20.0, 0, 0]

            def factor(kappa, x=x):
                det, = ev.outputs(x, [0, 0, kappa], ["det_extended_mass_matrix"])
                return det / (p["m"] ** 2 * p["I_zz"] * L)

            lo, hi = 0.0, 0.1
            with pytest.raises(ModelEvaluationError, match=r"singular extended mass matrix \(Theorem 2.5\)"):
                factor(hi)
            for _ in range(45):
                mid = 0.5 * (lo + hi)
                try:
                    factor(mid)
                    lo = mid
                except ModelEvaluationError:
                    hi = mid
            assert factor(lo) == pytest.approx(tol, abs=1e-6)
            mu_rx, = ev.outputs(x, [0, 0, lo], ["mu_rear_x"])
            assert mu_rx == pytest.approx((1 - tol) * L / p["h"], rel=1e-5)  # mu_fx = 0 here
            assert np.all(np.isfinite(ev.derivatives(x, [0, 0, lo])))


def test_singular_extended_mass_matrix_during_cosimulation(raw_instance):
    inst = raw_instance("cs")
    inst.initialize(h=1.9)
    msg = None
    for k in range(200):
        inst.set(kappa_rear=0.001 * k)
        try:
            inst.f.doStep(0.01 * k, 0.01)
        except FMICallException:
            msg = "\n".join(inst.errors())
            break
    assert msg is not None, "the run never reached the singular extended mass matrix"
    assert "singular extended mass matrix" in msg and "det_tolerance" in msg
    assert "nan" not in msg
    _healthy_after_reset(inst)


def test_call_sequence_errors(raw_instance):
    inst = raw_instance("cs")
    inst.f.setupExperiment(startTime=0.0)
    inst.expect_error(inst.f.doStep, 0.0, 0.01, fragments=["fmi2DoStep", "instantiated"])
    _healthy_after_reset(inst)

    inst.f.reset()
    inst.f.setupExperiment(startTime=0.0)
    inst.f.enterInitializationMode()
    inst.expect_error(inst.f.doStep, 0.0, 0.01, fragments=["fmi2DoStep", "initialization mode"])
    _healthy_after_reset(inst)

    inst.f.reset()
    inst.initialize()
    inst.expect_error(inst.set, variant=2, fragments=["variant", "cannot be set", "fixed"])
    _healthy_after_reset(inst)

    inst.f.reset()
    inst.initialize()
    inst.expect_error(inst.f.getReal, [9999], fragments=["fmi2GetReal", "unknown value reference 9999"])
    _healthy_after_reset(inst)

    inst.f.reset()
    inst.initialize()
    inst.expect_error(inst.f.setReal, [12345], [1.0], fragments=["unknown value reference 12345"])
    _healthy_after_reset(inst)

    inst.f.reset()
    inst.initialize()
    inst.expect_error(inst.set, load_front=1.0, fragments=["load_front", "cannot be set"])
    _healthy_after_reset(inst)

    inst.f.reset()
    inst.initialize()
    inst.expect_error(inst.set, v_x=25.0, fragments=["v_x", "cannot be set"])  # states only before init
    _healthy_after_reset(inst)

    inst.f.reset()
    inst.initialize()
    inst.expect_error(inst.f.doStep, 0.5, 0.01, fragments=["currentCommunicationPoint"])
    _healthy_after_reset(inst)

    inst.f.reset()
    inst.initialize()
    inst.expect_error(inst.f.doStep, 0.0, -0.01, fragments=["communicationStepSize"])
    _healthy_after_reset(inst)

    inst.f.reset()
    inst.initialize()
    inst.expect_error(inst.f.setRealInputDerivatives, [inst.vr["delta"]], [2], [1.0], fragments=["order 2"])
    _healthy_after_reset(inst)


def test_tunable_parameter_may_change_after_initialization(raw_instance, presets):
    """m is tunable: setting it after init is accepted and takes effect (static loads follow m g b/L)."""
    inst = raw_instance("cs")
    inst.initialize()
    inst.set(m=2000.0)
    p = presets["sports"].parameters
    assert inst.get("load_front")[0] == pytest.approx(2000.0 * p["g"] * p["b"] / (p["a"] + p["b"]), rel=1e-12)


# ----------------------------------------------------------------- logging

def _categories(inst, min_status=0, max_status=2):
    return {cat for status, cat, _ in inst.messages() if min_status <= status <= max_status}


def test_logging_off_gives_only_errors(raw_instance):
    inst = raw_instance("cs", logging_on=False)
    inst.initialize()
    inst.f.doStep(0.0, 0.01)
    assert inst.messages() == []
    inst.expect_error(inst.f.getReal, [777], fragments=["unknown value reference 777"])
    assert _categories(inst, 3, 4) == {"logStatusError"}


def test_debug_logging_enables_exactly_the_given_category(raw_instance):
    inst = raw_instance("cs", logging_on=False)
    inst.f.setDebugLogging(True, ["logEvents"])
    inst.initialize()
    inst.f.doStep(0.0, 0.01)
    assert _categories(inst) == {"logEvents"}
    assert any("fmi2ExitInitializationMode" in m for _, c, m in inst.messages() if c == "logEvents")

    inst.f.setDebugLogging(True, ["logCalls"])
    inst.clear_log()
    inst.f.doStep(0.01, 0.01)
    calls = [m for _, c, m in inst.messages() if c == "logCalls"]
    assert any(m.startswith("fmi2DoStep") for m in calls)

    inst.f.setDebugLogging(False, ["logCalls"])
    inst.clear_log()
    inst.f.doStep(0.02, 0.01)
    inst.get("x")
    assert "logCalls" not in _categories(inst)


def test_debug_logging_with_categories_replaces_the_previous_selection(raw_instance):
    inst = raw_instance("cs", logging_on=True)
    inst.f.setDebugLogging(True, ["logEvents"])
    inst.clear_log()
    inst.initialize()
    inst.f.doStep(0.0, 0.01)
    assert _categories(inst) == {"logEvents"}


def test_debug_logging_all_categories(raw_instance):
    inst = raw_instance("cs", logging_on=True)
    inst.initialize()
    inst.f.doStep(0.0, 0.01)
    assert {"logEvents", "logCalls"} <= _categories(inst)
    inst.f.setDebugLogging(False, [])
    inst.clear_log()
    inst.f.doStep(0.01, 0.01)
    assert inst.messages() == []


def test_warning_category_filters_the_lifted_axle_warning(raw_instance):
    """Hard braking of a tall car takes the rear axle's load below zero (m h a_x / L > m g a / L): a warning,
    shown only while logStatusWarning is enabled."""
    for enabled in (True, False):
        inst = raw_instance("cs", name=f"warn{enabled}")
        if enabled:
            inst.f.setDebugLogging(True, ["logStatusWarning"])
        inst.initialize(h=1.2, kappa_front=-0.1, kappa_rear=-0.1)
        load_rear, = inst.get("load_rear")
        assert load_rear < 0
        warnings = [m for status, c, m in inst.messages() if status == 1 and c == "logStatusWarning"]
        assert bool(warnings) == enabled
        if enabled:
            assert "negative axle load" in warnings[0]


def test_unknown_log_category_is_an_error(raw_instance):
    inst = raw_instance("cs")
    inst.expect_error(inst.f.setDebugLogging, True, ["logEverything"],
                      fragments=["unknown log category", "logEverything"])
    _healthy_after_reset(inst)
