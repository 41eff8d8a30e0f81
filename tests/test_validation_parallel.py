"""Cases run in worker processes give the same results as one after the other in this process."""
from __future__ import annotations

from harness.metrics import metrics_csv
from harness.validation import run_validation

CASES = ["dlc_080", "circle_r60"]


def test_worker_processes_give_the_serial_results():
    serial = run_validation(case_names=CASES, progress=False, workers=1, figures=None)
    lines: list[str] = []
    parallel = run_validation(case_names=CASES, progress=False, workers=2, figures=None, echo=lines.append)
    assert metrics_csv(parallel.comparisons) == metrics_csv(serial.comparisons)
    assert [c.case for c in parallel.comparisons] == [c.case for c in serial.comparisons]  # the serial order
    for case in CASES:
        for mode, tr in serial.traces[case].items():
            other = parallel.traces[case][mode]
            assert (other.time == tr.time).all()
            for name, values in tr.signals.items():
                assert (other.signals[name] == values).all(), (case, mode, name)
    assert len(lines) == 4 and all(line.split()[0] in CASES for line in lines)  # one line per case and mode
