"""The C open-loop replay (harness/fmi/replay.c) against the fmpy loop of CoSimulator.open_loop.

Both paths make the same FMI calls with the same arguments, so every output must be bitwise equal
(np.array_equal, no tolerance), on every reference case with and without input interpolation and on
runs the FMU refuses part-way (same stop index, same message).
"""
from __future__ import annotations

import fmu_compare as fc
import numpy as np
import pytest

from harness.cosim import case_grid, communication_grid, resample_inputs
from harness.crosscheck import REFERENCE_DIR, list_cases, load_cases
from harness.fmi import replay as frk
from harness.validation import car_for

CASES = list_cases(REFERENCE_DIR)


@pytest.fixture(scope="module")
def cases():
    return {c.name: c for c in load_cases()}


def both_paths(sim, time, inputs, x0, parameters, interpolate=True, progress=False):
    ticks = {True: [], False: []}
    traces = {}
    for use_c in (False, True):
        traces[use_c] = sim.open_loop(time, inputs, x0, parameters, interpolate=interpolate, use_c=use_c,
                                      progress=ticks[use_c].append if progress else None)
    return traces[False], traces[True], ticks


def assert_bitwise_equal(py, c):
    assert set(py.signals) == set(c.signals)
    assert np.array_equal(py.time, c.time) and np.array_equal(py.inputs, c.inputs)
    for name in py.signals:
        assert np.array_equal(py[name], c[name]), (name, np.max(np.abs(py[name] - c[name])))
    assert py.failure == c.failure


def case_run(case):
    grid = case_grid(case)
    return grid, resample_inputs(case.inputs, grid), case.initial_state(), car_for(case).parameters


@pytest.mark.skipif(not CASES, reason="no reference cases in reference_data/")
@pytest.mark.parametrize("interpolate", [True, False], ids=["interpolated", "held"])
@pytest.mark.parametrize("name", CASES)
def test_c_replay_equals_fmpy_bit_for_bit(sim, cases, name, interpolate):
    grid, u, x0, p = case_run(cases[name])
    py, c, _ = both_paths(sim, grid, u, x0, p, interpolate=interpolate)
    if name in fc.REFUSED_REPLAYS:   # the replay spins and the FMU refuses part-way: equal up to there
        assert py.failure and "below minimum speed" in py.failure and len(c.time) < len(grid)
    else:
        assert py.failure is None and len(c.time) == len(grid)
    assert_bitwise_equal(py, c)
    assert np.all(np.isfinite(c.state()))


def test_progress_ticks_equal(sim, cases):
    """With a progress callback the C loop runs in chunks; the ticks add up as the Python loop's do."""
    name = "handling_track" if "handling_track" in cases else next(iter(cases))
    grid, u, x0, p = case_run(cases[name])
    py, c, ticks = both_paths(sim, grid, u, x0, p, progress=True)
    assert_bitwise_equal(py, c)
    assert sum(ticks[True]) == sum(ticks[False]) == len(grid) - 1
    if len(grid) > 4097:
        assert len(ticks[True]) > 1  # chunked, not one call at the end


def test_refusal_in_do_step_stops_at_the_same_point(sim, cases):
    """v_min above a speed the car passes through: the FMU refuses fmi2DoStep part-way."""
    case = cases.get("chicane_100") or next(iter(cases.values()))
    grid, u, x0, p = case_run(case)
    v = np.hypot(x0[3], x0[4])
    py, c, _ = both_paths(sim, grid, u, x0, {**p, "v_min": v - 1.0})
    assert py.failure and "v_min" in py.failure
    assert 1 < len(py.time) < len(grid) - 1
    assert_bitwise_equal(py, c)
    # the kernel itself names the refused call and the index reached
    sim._start({**p, "v_min": v - 1.0}, x0, u[0], grid[0], grid[-1])
    out = np.full((len(grid), len(sim.outputs)), np.nan)
    last, refused = sim._replay_kernel(True).run(grid, u, out, True)
    assert (last, refused) == (len(py.time) - 1, "fmi2DoStep")
    assert np.all(np.isnan(out[last + 1:]))


def test_refusal_in_set_real_stops_at_the_same_point(sim):
    """A NaN input at row 120: the FMU refuses fmi2SetReal of that row, after the step to it."""
    grid = communication_grid(0.0, 3.0)
    u = np.zeros((len(grid), 3))
    u[:, 0] = 0.02 * np.sin(grid)
    u[120, 1] = np.nan
    py, c, _ = both_paths(sim, grid, u, [0, 0, 0, 20.0, 0, 0], {})
    assert py.failure and len(py.time) == 120
    assert_bitwise_equal(py, c)


def test_missing_kernel_is_an_error(sim, monkeypatch, tmp_path):
    from harness import kernels
    monkeypatch.setattr(frk, "_lib", None)
    monkeypatch.setattr(kernels, "_loaded", {})
    monkeypatch.setenv("LTCAR_KERNEL_DIR", str(tmp_path))
    with pytest.raises(frk.KernelError, match="make kernels"):
        frk.load_library()
    monkeypatch.setattr(sim, "_kernel", None)
    grid = communication_grid(0.0, 0.1)
    with pytest.raises(frk.KernelError, match="make kernels"):
        sim.open_loop(grid, np.zeros((len(grid), 3)), [0, 0, 0, 20.0, 0, 0])
    (tmp_path / "fmi_replay.so").write_text("not a shared object")
    with pytest.raises(frk.KernelError, match="does not load"):
        frk.load_library()


def test_fmpy_fallback_for_an_fmu_the_kernel_cannot_drive(sim, monkeypatch):
    assert "not an FMI 2.0 Co-Simulation slave" in frk.unsupported_reason(object(), False)
    assert frk.unsupported_reason(sim._slave, True) is None
    monkeypatch.setattr(sim._slave, "fmiCallLogger", print)
    assert "call logger" in frk.unsupported_reason(sim._slave, True)
    monkeypatch.setattr(sim._slave, "fmiCallLogger", None)
    grid = communication_grid(0.0, 1.0)
    u = np.column_stack([0.01 * grid, np.zeros_like(grid), np.zeros_like(grid)])
    ref = sim.open_loop(grid, u, [0, 0, 0, 20.0, 0, 0], use_c=False)

    def no_kernel(*args, **kwargs):
        raise AssertionError("the C kernel must not run for an FMU it cannot drive")
    monkeypatch.setattr(frk, "unsupported_reason", lambda slave, interpolate: "test: no fmi2DoStep")
    monkeypatch.setattr(frk.ReplayKernel, "run", no_kernel)
    fallback = sim.open_loop(grid, u, [0, 0, 0, 20.0, 0, 0], use_c=True)
    assert_bitwise_equal(ref, fallback)


def test_bad_arguments_give_clear_errors(sim):
    kernel = sim._replay_kernel(True)
    n, m = 5, kernel.n_outputs
    t = np.linspace(0.0, 0.04, n)
    u = np.zeros((n, 3))
    out = np.empty((n, m))
    with pytest.raises(ValueError, match=r"inputs must have shape \(5, 3\), got \(4, 3\)"):
        kernel.run(t, u[:4], out, True)
    with pytest.raises(ValueError, match=r"out must have shape \(5, %d\)" % m):
        kernel.run(t, u, out[:, :2].copy(), True)
    with pytest.raises(ValueError, match="strictly increasing"):
        kernel.run(t[::-1].copy(), u, out, True)
    with pytest.raises(ValueError, match="strictly increasing"):
        kernel.run(np.array([0.0, 0.01, 0.01, 0.02, 0.03]), u, out, True)
    with pytest.raises(ValueError, match="at least two points"):
        kernel.run(t[:1], u[:1], out[:1], True)
    with pytest.raises(ValueError, match="float64"):
        kernel.run(t.astype(np.float32), u, out, True)
    with pytest.raises(ValueError, match="writable"):
        out.flags.writeable = False
        kernel.run(t, u, out, True)
    with pytest.raises(ValueError, match="3 inputs"):
        frk.ReplayKernel(sim._slave, [1, 2], [3])
    with pytest.raises(ValueError, match="cannot drive"):
        frk.ReplayKernel(object(), [1, 2, 3], [4])
    # through the harness API, before the FMU is touched
    with pytest.raises(ValueError, match=r"inputs must have shape \(5, 3\)"):
        sim.open_loop(t, u[:4], [0, 0, 0, 20.0, 0, 0])
    with pytest.raises(ValueError, match="strictly increasing"):
        sim.open_loop(np.array([0.0, 0.01, 0.005, 0.02, 0.03]), u, [0, 0, 0, 20.0, 0, 0])
