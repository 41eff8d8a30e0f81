"""The FMU's own recorded output per reference case: the baseline of the CI regression test.

`record_case` writes reference_data/<case>/ltcar_expected.csv: samples of every run the validation makes
(column `time`, then `<mode>.<signal>` for the states, axle loads, accelerations and the inputs the FMU
was given, every 10th communication point, 15 significant digits), and ltcar_expected.json saying what
produced them (FMU hash and GUID, git revision, car parameters, step, hashes of the case files).
tests/test_validation.py reruns the same runs and compares them with this file (`compare_with_expected`)
at a relative tolerance of 1e-9: any change to the model's results fails CI until it is re-recorded on
purpose (`python -m harness record`).
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from harness.cosim import DEFAULT_STEP, CoSimulator, Trace
from harness.crosscheck import Case, atomic_write_text, case_files, format_csv, read_table
from harness.fmi import INPUT_NAMES, STATE_NAMES
from harness.validation import car_for, simulate_case

EXPECTED_CSV = "ltcar_expected.csv"
EXPECTED_META = "ltcar_expected.json"
REGRESSION_RTOL = 1e-9


# what is recorded: the states, the axle loads and the inputs the FMU was given, every RECORD_EVERY-th
# communication point (and the last): any change of the model's results shows in these
RECORDED_SIGNALS = STATE_NAMES + ("load_front", "load_rear", "a_x", "a_y")
RECORD_EVERY = 10


def sample_indices(n: int, every: int = RECORD_EVERY) -> np.ndarray:
    idx = np.arange(0, n, every)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def expected_columns(traces: dict[str, Trace], every: int = RECORD_EVERY) -> tuple[list[str], list[np.ndarray]]:
    modes = list(traces)
    time = traces[modes[0]].time
    idx = sample_indices(len(time), every)
    header, cols = ["time"], [time[idx]]
    for mode, tr in traces.items():
        if len(tr.time) != len(time) or np.any(tr.time != time):
            raise ValueError(f"the {mode} run is not on the same communication grid as the {modes[0]} run")
        for name in RECORDED_SIGNALS:
            header.append(f"{mode}.{name}")
            cols.append(tr.signals[name][idx])
        for i, name in enumerate(INPUT_NAMES):
            header.append(f"{mode}.{name}")
            cols.append(tr.inputs[idx, i])
    return header, cols


def _sha256(path: Path) -> str | None:
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


def case_fingerprint(case: Case) -> dict[str, str | None]:
    files = case_files(case.directory, case.name)
    return {key: _sha256(p) for key, p in files.items() if key in ("in", "ref", "opt")}


def record_case(sim: CoSimulator, case: Case, modes, step: float = DEFAULT_STEP, car: str | None = None,
                identity: dict | None = None) -> Path:
    preset = car_for(case, car)
    traces: dict[str, Trace] = {}
    for mode in modes:
        tr = simulate_case(sim, case, mode, preset, step)
        if tr.failure:
            raise RuntimeError(f"case {case.name} [{mode}]: {tr.failure}; not recorded (leave that mode out with "
                               f"--mode {' '.join(m for m in modes if m != mode) or '...'}: the regression test then "
                               f"compares the modes recorded)")
        traces[mode] = tr
    header, cols = expected_columns(traces)
    meta = {"about": "The LT-CAR FMU's own output for this case, recorded by `python -m harness record`; "
                     "tests/test_validation.py compares the FMU with it at rtol 1e-9.",
            "modes": list(modes), "communication_step": step, "sampled_every": RECORD_EVERY, "car": preset.name,
            "driven_axle": preset.driven_axle, "parameters": preset.parameters,
            "case_files_sha256": case_fingerprint(case), **(identity or {})}
    text = format_csv(header, cols, "%.15g")  # 15 digits: 1e-15 relative, far below the 1e-9 bound
    atomic_write_text(case.directory / EXPECTED_CSV, text)
    atomic_write_text(case.directory / EXPECTED_META, json.dumps(meta, indent=1, sort_keys=True) + "\n")
    return case.directory / EXPECTED_CSV


def read_expected(case: Case):
    """(table, metadata) of the case's recorded FMU output."""
    path = case.directory / EXPECTED_CSV
    table = read_table(path, ["time"], allow_extra=True)
    meta_path = case.directory / EXPECTED_META
    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    return table, meta


def compare_with_expected(traces: dict[str, Trace], table, rtol: float = REGRESSION_RTOL) -> list[str]:
    """Differences between fresh runs and the recorded ones beyond rtol, as readable lines (empty: equal).

    Each signal passes when |new - old| <= rtol * max(|old|) over the run (the signal's scale: a
    relative bound that stays meaningful where the signal crosses zero); an all-zero signal must stay 0.
    """
    problems = []
    header, cols = expected_columns(traces)
    for name, new in zip(header, cols):
        if name not in table:
            problems.append(f"{name}: not in {table.path.name} (re-record)")
            continue
        old = table[name]
        if len(old) != len(new):
            problems.append(f"{name}: {len(new)} samples now, {len(old)} recorded")
            continue
        scale = float(np.max(np.abs(old))) if len(old) else 0.0
        diff = np.abs(new - old)
        k = int(np.argmax(diff))
        if diff[k] > rtol * scale:
            problems.append(f"{name}: differs by {diff[k]:.3g} at t = {table.time[k]:.4g} s "
                            f"(now {new[k]:.17g}, recorded {old[k]:.17g}; bound {rtol:g} x {scale:.4g})")
    modes = tuple(f"{m}." for m in traces)
    extra = [n for n in table.columns if n.startswith(modes) and n not in header]
    if extra:
        problems.append(f"recorded columns no longer produced: {', '.join(extra[:6])}")
    return problems


def recorded_modes(case: Case) -> tuple[str, ...] | None:
    """The modes of a case's earlier recording (its ltcar_expected.json), None if there is none."""
    from harness.crosscheck import MODES
    try:
        modes = json.loads((case.directory / EXPECTED_META).read_text())["modes"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    modes = tuple(m for m in modes if m in MODES) if isinstance(modes, list) else ()
    return modes or None


def record_cases(fmu_path: str | Path | None = None, case_names=None, modes=None, step: float = DEFAULT_STEP,
                 car: str | None = None, reference_dir: str | Path | None = None,
                 on_recorded=None) -> list[Path]:
    """Records every case (default: all under the reference folder); on_recorded(path) after each. modes
    None: a case's modes as recorded before (its ltcar_expected.json: a case whose open loop stops early is
    recorded closed loop only), both modes for a case not recorded yet."""
    from harness.crosscheck import MODES, check_fmu_variables, load_cases
    from harness.fmi import LoadedFmu, default_fmu_path, fmu_file_hash
    from harness.report import git_revision
    cases = load_cases(case_names, reference_dir)
    if not cases:
        raise ValueError(f"no reference case under {reference_dir or 'the reference folder'}")
    given = tuple(dict.fromkeys(modes)) if modes else None
    written = []
    with LoadedFmu.load(fmu_path if fmu_path is not None else default_fmu_path()) as fmu:
        identity = {"fmu_sha256": fmu_file_hash(fmu.path), "fmu_guid": fmu.model_description.guid,
                    "git_revision": git_revision()}
        with CoSimulator(fmu) as sim:
            for case in cases:
                check_fmu_variables(fmu, case)
                path = record_case(sim, case, given or recorded_modes(case) or MODES, step, car, identity)
                written.append(path)
                if on_recorded is not None:
                    on_recorded(path)
    return written
