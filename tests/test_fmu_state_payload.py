"""A serialized FMU state whose checksum is valid but whose payload is not (a crafted blob) is refused."""
from __future__ import annotations

import struct

import pytest
from fmpy.fmi1 import FMICallException

from harness.fmi import FmuInstance
from harness.fmi.instance import CO_SIMULATION

HEADER = 8 + 8 * 4 + 8  # magic, eight u32 fields, time (layout documented in fmu_src/instance.c)


def _fnv1a(data: bytes) -> int:
    h = 1469598103934665603
    for b in data:
        h = ((h ^ b) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


@pytest.mark.parametrize("name,value", [("m", float("nan")), ("m", -5.0), ("kappa_rear", 3.0), ("h", float("inf"))])
def test_forged_state_with_valid_checksum_is_refused(fmu, name, value):
    vr = fmu.vr
    slave = FmuInstance(fmu, CO_SIMULATION, name="f").fmu_object
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.doStep(0.0, 0.01)
    blob = bytearray(slave.serializeFMUstate(slave.getFMUstate()))
    # the untouched blob is accepted
    slave.freeFMUstate(slave.deSerializeFMUstate(bytes(blob)))
    at = HEADER + 8 * vr[name]
    blob[at:at + 8] = struct.pack("<d", value)
    blob[-8:] = struct.pack("<Q", _fnv1a(bytes(blob[:-8])))
    with pytest.raises(FMICallException):
        slave.deSerializeFMUstate(bytes(blob))
    slave.freeInstance()
