"""How long a long step will take, said before it starts, from measurements rather than constants.

- The co-simulation of the validation: the number of communication steps of every case x mode (the work
  size) times the cost of one step measured on a short calibration run of the first case in each mode.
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
                      steps: int = 300) -> dict[str, float]:
    """Seconds per communication step in each mode, measured on the first `steps` steps of `case`
    (fmu: a LoadedFmu or a path)."""
    from harness.cosim import CoSimulator, case_grid, controller_for_case, resample_inputs
    from harness.validation import car_for
    preset = car_for(case, car)
    grid = case_grid(case, step)[: steps + 1]
    from harness.fmi import FmuError
    cost: dict[str, float] = {}
    with CoSimulator(fmu, instance_name="calibration") as sim:
        for mode in modes:
            started = time.perf_counter()
            try:
                if mode == "open_loop":
                    trace = sim.open_loop(grid, resample_inputs(case.inputs, grid), case.initial_state(),
                                          preset.parameters)
                else:
                    trace = sim.closed_loop(grid, case.initial_state(), controller_for_case(case, preset, step),
                                            preset.parameters)
            except (FmuError, ValueError):
                continue   # no estimate for this mode; the validation itself reports the problem
            if len(trace.time) > 1:
                cost[mode] = (time.perf_counter() - started) / (len(trace.time) - 1)
    return cost


def cosimulation_plan(cases, modes: Sequence[str], step: float, cost: dict[str, float]) -> str:
    """One line: what the co-simulation will do and about how long it takes on one core."""
    from harness.cosim import case_grid
    per_mode = {m: sum(len(case_grid(c, step)) - 1 for c in cases) for m in modes}
    total = sum(per_mode.values())
    head = f"co-simulating {len(cases)} case(s) x {len(modes)} mode(s): {total:,} communication steps of {step:g} s"
    if any(m not in cost for m in modes):
        return head + " (no time estimate: the calibration run did not go through)"
    seconds = sum(per_mode[m] * cost[m] for m in modes)
    rates = ", ".join(f"{m.replace('_', ' ')} {cost[m] * 1e6:.0f} us" for m in modes)
    return f"{head}, {describe_seconds(seconds)} of co-simulation on one core (measured per step: {rates})"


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
