"""How long a long step will take, said before it starts, from measurements rather than constants.

- The co-simulation of the validation: the number of communication steps of every case x mode (the work
  size) times the cost of one step, plus the cost of starting each run, both measured on two short
  calibration runs of the first case in each mode.
- Any other step (the manifold, the PRONTO studies, the report): the wall time the same step took in the
  previous run into the same output folder (`timings.json` there), when there was one; otherwise only
  the work size is said.
"""
from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Sequence

TIMINGS_FILE = "timings.json"


def describe_seconds(seconds: float) -> str:
    if seconds < 1.0:
        return "under a second"
    if seconds < 90.0:
        return f"about {seconds:.0f} s"
    return f"about {seconds / 60.0:.1f} min"


def cosimulation_cost(fmu, case, modes: Sequence[str], step: float, car: str | None = None,
                      steps: tuple[int, int] = (100, 500)) -> dict[str, tuple[float, float]]:
    """(seconds per run, seconds per communication step) in each mode, measured on two short runs of
    `case` (its first steps[0] and steps[1] steps): the difference gives the cost of a step, the rest the
    cost of starting a run (reset, initialisation, the driver's set-up). fmu: a LoadedFmu or a path."""
    from harness.cosim import CoSimulator, case_grid, controller_for_case, resample_inputs
    from harness.fmi import FmuError
    from harness.validation import car_for
    preset = car_for(case, car)
    full = case_grid(case, step)
    cost: dict[str, tuple[float, float]] = {}
    def once(sim, mode: str, n: int) -> float | None:
        grid = full[: n + 1]
        started = time.perf_counter()
        try:
            if mode == "open_loop":
                trace = sim.open_loop(grid, resample_inputs(case.inputs, grid), case.initial_state(), preset.parameters)
            else:
                trace = sim.closed_loop(grid, case.initial_state(), controller_for_case(case, preset, step),
                                        preset.parameters)
        except (FmuError, ValueError):
            return None   # no estimate for this mode; the validation itself reports the problem
        return None if trace.failure or len(trace.time) != len(grid) else time.perf_counter() - started

    n1, n2 = min(steps[0], len(full) - 1), min(steps[1], len(full) - 1)
    with CoSimulator(fmu, instance_name="calibration") as sim:
        for mode in modes:
            if n2 <= n1 or once(sim, mode, 10) is None:   # the first run pays for lazy imports: not counted
                continue
            t1 = [once(sim, mode, n1) for _ in range(2)]
            t2 = [once(sim, mode, n2) for _ in range(2)]
            if None in t1 or None in t2:
                continue
            per_step = max(0.0, (min(t2) - min(t1)) / (n2 - n1))   # best of two: the machine may be shared
            cost[mode] = (max(0.0, min(t1) - n1 * per_step), per_step)
    return cost


def cosimulation_plan(cases, modes: Sequence[str], step: float, cost: dict[str, tuple[float, float]]) -> str:
    """One line: what the co-simulation will do and about how long it takes on one core."""
    from harness.cosim import case_grid
    per_mode = {m: sum(len(case_grid(c, step)) - 1 for c in cases) for m in modes}
    total = sum(per_mode.values())
    head = f"co-simulating {len(cases)} case(s) x {len(modes)} mode(s): {total:,} communication steps of {step:g} s"
    if any(m not in cost for m in modes):
        return head + " (no time estimate: the calibration run did not go through)"
    seconds = sum(len(cases) * cost[m][0] + per_mode[m] * cost[m][1] for m in modes)
    rates = ", ".join(f"{m.replace('_', ' ')} {cost[m][1] * 1e6:.3g} us" for m in modes)
    return (f"{head}, {describe_seconds(seconds)} of co-simulation on one core (per step, measured on two short "
            f"runs: {rates})")


class Timings:
    """Wall times of named steps, kept in DIR/timings.json for the next run's estimates."""

    def __init__(self, out: str | Path) -> None:
        self.path = Path(out) / TIMINGS_FILE
        try:
            self.previous: dict[str, float] = {k: float(v) for k, v in json.loads(self.path.read_text()).items()}
        except (OSError, ValueError, TypeError, AttributeError):
            self.previous = {}
        self.now: dict[str, float] = {}

    def expect(self, name: str) -> str:
        """'about N s (the previous run here)' or '' when there is no earlier measurement."""
        s = self.previous.get(name)
        return f"{describe_seconds(s)} (as long as the previous run in {self.path.parent})" if s is not None else ""

    def record(self, name: str, seconds: float) -> None:
        self.now[name] = round(seconds, 2)

    def save(self) -> None:
        from harness.crosscheck import atomic_write_text
        atomic_write_text(self.path, json.dumps({**self.previous, **self.now}, indent=1) + "\n")
