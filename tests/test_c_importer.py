"""The C importer of tests/c (dlopen + raw FMI 2.0 calls, as a tool vendor's) and fmpy get the same numbers.

The C driver writes a Co-Simulation run with variable communication steps (its inputs, step sizes and
outputs at 17 significant digits); fmpy then makes the same calls on the same binary, and every output
must agree bit for bit.
"""
from __future__ import annotations

import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from harness.fmi import FmuInstance
from harness.fmi.instance import CO_SIMULATION

REPO = Path(__file__).resolve().parent.parent
DRIVER = REPO / "build" / "asan" / "fmi_call_test"
OUTPUTS = ["x", "y", "psi", "v_x", "v_y", "psi_dot", "load_front", "load_rear"]
INPUTS = ["delta", "kappa_front", "kappa_rear"]


@pytest.fixture(scope="module")
def trace(fmu_path, tmp_path_factory):
    if not DRIVER.is_file():
        pytest.fail(f"{DRIVER} missing: build it with `make test-c`")
    work = tmp_path_factory.mktemp("c_importer")
    with zipfile.ZipFile(fmu_path) as z:
        z.extract("binaries/linux64/ltcar.so", work)
    out = work / "trace.csv"
    run = subprocess.run([str(DRIVER), str(work / "binaries/linux64/ltcar.so"), str(REPO / "modelDescription.xml"),
                          "--trace", str(out)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    header = out.read_text().splitlines()[0].split(",")
    return header, np.loadtxt(out, delimiter=",", skiprows=1)


def test_c_importer_and_fmpy_agree_bit_for_bit(fmu, trace):
    header, rows = trace
    col = {name: i for i, name in enumerate(header)}
    assert len(rows) > 800 and set(np.round(rows[:, col["h"]], 6)) == {0.01, 0.005}
    vr = fmu.vr
    slave = FmuInstance(fmu, CO_SIMULATION, name="fmpy-side").fmu_object
    slave.setupExperiment(startTime=0.0)
    slave.setReal([vr["v_x"]], [30.0])
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    mismatches = 0
    for row in rows:
        slave.setReal([vr[n] for n in INPUTS], [row[col[n]] for n in INPUTS])
        y = np.array(slave.getReal([vr[n] for n in OUTPUTS]))
        mismatches += int(np.count_nonzero(y != row[[col[n] for n in OUTPUTS]]))
        slave.doStep(row[col["time"]], row[col["h"]])
    slave.freeInstance()
    assert mismatches == 0
    # the run is not trivial: it turns and brakes
    assert rows[-1, col["y"]] > 20 and rows[-1, col["v_x"]] < 25
