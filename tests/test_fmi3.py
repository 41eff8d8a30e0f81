"""The FMI 3.0 FMU (build/ltcar-fmi3.fmu, `make fmu3`) against the FMI 2.0 one (same model and instance core).

- its modelDescription.xml validates and is the FMI 2.0 one translated (same variables and value
  references, time as the independent variable, units, display units, nominals);
- the binary exports the FMI 3.0 functions and nothing else;
- fmpy simulates it in ME and CS, and the results equal the FMI 2.0 FMU's to round-off (<= 1e-12 relative
  per signal; in practice bitwise) on a braking-in-a-turn run and on every cross-check case that exists.
  In ME with CVode the FMI 3.0 FMU declares state nominals (v_x 20 m/s, ...) that the FMI 2.0 one does
  not, and CVode scales its absolute tolerances by them; so that comparison gives the importer's CVode
  nominals 1 for both FMUs (and the nominals themselves are checked separately);
- directional derivatives equal the FMI 2.0 ones, the adjoint is the transpose of the forward Jacobian;
- FMU state get/set/serialize replays bitwise, also in a fresh instance, and the serialized state is
  byte for byte that of the FMI 2.0 FMU after the same run;
- calls the FMI 3.0 front end cannot serve return fmi3Error with a logged message, and fmi3Reset recovers.
"""
from __future__ import annotations

import ctypes
import shutil
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmu_compare as fc
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.validation import validate_fmu

FMI3_HEADER = Path(__import__("fmpy").__file__).parent / "c-code" / "fmi3Functions.h"


@pytest.fixture(scope="module")
def fmu3() -> Path:
    path = fc.fmu3_path()
    if not path.is_file():
        pytest.fail(f"{path} does not exist: build it with `make fmu3` (or run the suite with `make test`)",
                    pytrace=False)
    return path


@pytest.fixture(scope="module")
def md3(fmu3):
    return read_model_description(str(fmu3), validate=False)


@pytest.fixture(scope="module")
def md2(fmu_path):
    return read_model_description(str(fmu_path), validate=False)


@pytest.fixture(scope="module")
def unzipped(fmu3, fmu_path):
    dirs = {"fmi3": extract(str(fmu3)), "fmi2": extract(str(fmu_path))}
    yield dirs
    for d in dirs.values():
        shutil.rmtree(d, ignore_errors=True)


class Log:
    def __init__(self):
        self.messages: list[tuple[int, str, str]] = []

        def log(env, status, category, message):
            self.messages.append((int(status), (category or b"").decode(), (message or b"").decode()))

        self.callback = log

    def errors(self) -> str:
        return "\n".join(m for s, _, m in self.messages if s >= 3)


@pytest.fixture
def make3(md3, unzipped):
    """make3('me'|'cs', logging=False) -> (FMU3Model|FMU3Slave instance, Log); freed after the test."""
    made = []

    def make(kind: str = "cs", logging: bool = False):
        cls, iface = (FMU3Slave, md3.coSimulation) if kind == "cs" else (FMU3Model, md3.modelExchange)
        f = cls(guid=md3.guid, unzipDirectory=unzipped["fmi3"], modelIdentifier=iface.modelIdentifier,
                instanceName=f"fmi3_{kind}_{len(made)}")
        log = Log()
        f.instantiate(loggingOn=logging, logMessage=log.callback)
        made.append(f)
        return f, log

    yield make
    for f in made:
        if f.component:
            f.freeInstance()  # fmpy's freeInstance also unloads the library
        else:
            f.freeLibrary()


@pytest.fixture
def make2(md2, unzipped):
    made = []

    def make(kind: str = "cs"):
        cls, iface = (FMU2Slave, md2.coSimulation) if kind == "cs" else (FMU2Model, md2.modelExchange)
        f = cls(guid=md2.guid, unzipDirectory=unzipped["fmi2"], modelIdentifier=iface.modelIdentifier,
                instanceName=f"fmi2_{kind}_{len(made)}")
        f.instantiate()
        made.append(f)
        return f

    yield make
    for f in made:
        if f.component:
            f.freeInstance()  # fmpy's freeInstance also unloads the library
        else:
            f.freeLibrary()


def vrs(md, names):
    by_name = {v.name: v.valueReference for v in md.modelVariables}
    return [by_name[n] for n in names]


def expect_error(log: Log, call, *args, fragments=()):
    log.messages.clear()
    with pytest.raises(FMICallException) as info:
        call(*args)
    assert info.value.status == 3, f"expected fmi3Error (3), got {info.value.status}"
    text = log.errors()
    assert text, "fmi3Error without a logged message"
    for fragment in fragments:
        assert fragment in text, f"{fragment!r} not in the message {text!r}"
    return text


# ------------------------------------------------------------------ description


def test_fmi3_fmu_validates(fmu3):
    assert validate_fmu(str(fmu3)) == []


def test_description_speaks_fmi3(fmu3):
    """The translated descriptions name FMI 3.0 statuses (fmi3Discard, fmi3Error), never an FMI 2.0 name."""
    with zipfile.ZipFile(fmu3) as z:
        text = z.read("modelDescription.xml").decode()
    assert "fmi2" not in text, [line.strip() for line in text.splitlines() if "fmi2" in line]
    assert 'name="logStatusDiscard" description="Calls that returned fmi3Discard"' in text
    assert "evaluation fails with fmi3Error" in text


def test_description_is_the_fmi2_one_translated(md2, md3, fmu3):
    assert md3.fmiVersion == "3.0"
    assert md3.instantiationToken == md2.guid
    v2 = {v.name: v for v in md2.modelVariables}
    v3 = {v.name: v for v in md3.modelVariables}
    assert set(v3) == set(v2) | {"time"}
    time = v3["time"]
    assert (time.causality, time.variability, time.type) == ("independent", "continuous", "Float64")
    assert time.valueReference not in {v.valueReference for v in md2.modelVariables}
    for name, a in v2.items():
        b = v3[name]
        assert b.type == {"Real": "Float64", "Enumeration": "Enumeration"}[a.type], name
        for attr in ("valueReference", "causality", "variability", "initial", "start", "min", "max", "unit",
                     "displayUnit"):
            assert getattr(b, attr) == getattr(a, attr), (name, attr)
        if a.derivative is not None:
            assert b.derivative.name == a.derivative.name
        if a.declaredType is not None:
            assert b.declaredType.name == a.declaredType.name
            assert [(i.name, i.value) for i in b.declaredType.items] == [(i.name, i.value) for i in a.declaredType.items]
    units = {u.name: {d.name: d.factor for d in u.displayUnits} for u in md3.unitDefinitions}
    assert units["rad"]["deg"] == pytest.approx(180 / np.pi, rel=1e-15)
    assert units["m/s"]["km/h"] == 3.6
    assert [c.name for c in md3.logCategories] == [c.name for c in md2.logCategories]
    # model structure: the same unknowns, by value reference
    for part in ("outputs", "derivatives", "initialUnknowns"):
        assert [u.variable.name for u in getattr(md3, part)] == [u.variable.name for u in getattr(md2, part)], part
    with zipfile.ZipFile(fmu3) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    for tag in ("ModelExchange", "CoSimulation"):
        flags = root.find(tag).attrib
        assert flags["modelIdentifier"] == "ltcar"
        for flag in ("canGetAndSetFMUState", "canSerializeFMUState", "providesDirectionalDerivatives",
                     "providesAdjointDerivatives"):
            assert flags[flag] == "true", (tag, flag)
    assert root.find("CoSimulation").get("canHandleVariableCommunicationStepSize") == "true"
    assert root.find("CoSimulation").get("hasEventMode") == "false"
    # sensible nominals: every state has one, v_x the speed scale
    nominal = {n: float(v3[n].nominal) for n in fc.STATES if v3[n].nominal is not None}
    assert set(nominal) == set(fc.STATES) - {"psi", "psi_dot"}  # angles keep the default 1
    assert nominal["v_x"] == 20.0 and nominal["x"] == 100.0
    with zipfile.ZipFile(fmu3) as z:
        names = set(z.namelist())
    assert "binaries/x86_64-linux/ltcar.so" in names and "sources/buildDescription.xml" in names


def test_binary_exports_the_fmi3_functions_only(unzipped):
    declared = sorted(set(__import__("re").findall(r"FMI3_Export\s+(fmi3\w+)TYPE", FMI3_HEADER.read_text())))
    assert len(declared) > 60
    so = Path(unzipped["fmi3"]) / "binaries" / "x86_64-linux" / "ltcar.so"
    lib = ctypes.CDLL(str(so))
    missing = [f for f in declared if not hasattr(lib, f)]
    assert not missing, f"not exported: {missing}"
    leaked = [f for f in ("fmi2Instantiate", "fmi2GetReal", "fmi2DoStep", "ltcar_evaluate", "instance_init")
              if hasattr(lib, f)]
    assert not leaked, f"internal symbols exported: {leaked}"
    import subprocess
    out = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True)
    if out.returncode == 0:  # nm is there: the exact export list
        exported = sorted(line.split()[-1] for line in out.stdout.splitlines() if line.split())
        assert exported == declared


def test_fmi2_binary_exports_the_fmi2_functions_only(unzipped):
    """The FMI 2.0 binary of the same core: every fmi2 function of the standard header and the documented
    LT-CAR extensions ltcar_fmi2GetSecondDirectionalDerivative and ltcar_fmi2GetVectorDirectionalDerivative
    (docs/model.md), nothing else."""
    header = FMI3_HEADER.parent / "fmi2Functions.h"
    declared = sorted(set(__import__("re").findall(r"FMI2_Export\s+fmi2\w+TYPE\s+(fmi2\w+);", header.read_text())))
    assert len(declared) > 40
    so = Path(unzipped["fmi2"]) / "binaries" / "linux64" / "ltcar.so"
    lib = ctypes.CDLL(str(so))
    assert not [f for f in declared if not hasattr(lib, f)]
    leaked = [f for f in ("instance_init", "instance_do_step", "ltcar_evaluate", "ltcar_parameters") if hasattr(lib, f)]
    assert not leaked, f"internal symbols exported: {leaked}"
    import subprocess
    out = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True)
    if out.returncode == 0:
        exported = sorted(line.split()[-1] for line in out.stdout.splitlines() if line.split())
        assert exported == sorted(declared + ["ltcar_fmi2GetSecondDirectionalDerivative",
                                              "ltcar_fmi2GetVectorDirectionalDerivative"])


# ------------------------------------------------------------------ simulation


def run_both(fmu_path, fmu3, fmi_type, **kw):
    r2 = fc.simulate(fmu_path, fmi_type, **kw)
    r3 = fc.simulate(fmu3, fmi_type, unit_nominals=(fmi_type == "ModelExchange" and kw.get("solver", "CVode") == "CVode"),
                     **kw)
    return r2, r3, fc.compare(r2, r3)


@pytest.mark.parametrize("fmi_type,solver", [("CoSimulation", None), ("ModelExchange", "CVode"),
                                             ("ModelExchange", "Euler")])
def test_braking_in_a_turn_equals_fmi2(fmu_path, fmu3, fmi_type, solver):
    kw = dict(input=fc.braking_in_a_turn(), stop_time=4.0, start_values=fc.BRAKING_TURN_START)
    if solver:
        kw["solver"] = solver
    if solver == "Euler":
        kw["step_size"] = 1e-3
    r2, r3, diff = run_both(fmu_path, fmu3, fmi_type, **kw)
    assert r3["time"][-1] == pytest.approx(4.0)
    # the manoeuvre does something: it turns and brakes
    assert abs(r3["psi"][-1]) > 0.5 and r3["v_x"][-1] < 20.0 and np.min(r3["a_x"]) < -2.0
    print(f"braking in a turn, {fmi_type} {solver or ''}: FMI 3.0 vs FMI 2.0 {diff}")
    assert diff.worst[1] <= fc.ROUND_OFF, diff


CASES = fc.reference_cases()


ME_WINDOW = 10.0  # s of each case in Model Exchange (fmpy's CVode calls back into Python: keep CI time down)


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_reference_case_inputs_equal_fmi2(fmu_path, fmu3, case):
    """The case's inputs from its initial state with its car: the whole case in CS (up to 1 s before the
    refusal of a replay the FMU refuses part-way), its first 10 s in ME."""
    for fmi_type in ("CoSimulation", "ModelExchange"):
        args = fc.case_run_arguments(case)
        if case.name in fc.REFUSED_REPLAYS:
            args["stop_time"] = min(args["stop_time"], fc.REFUSED_REPLAYS[case.name] - 1.0)
        if fmi_type == "ModelExchange":
            args["stop_time"] = min(args["stop_time"], args["start_time"] + ME_WINDOW)
        r2, r3, diff = run_both(fmu_path, fmu3, fmi_type, **args)
        assert r3["time"][-1] == pytest.approx(args["stop_time"], abs=args["output_interval"])
        print(f"{case.name} {fmi_type}: FMI 3.0 vs FMI 2.0 {diff}")
        assert diff.worst[1] <= fc.ROUND_OFF, (fmi_type, diff)


def test_state_nominals_are_the_declared_ones(make3, md3):
    f, _ = make3("me")
    declared = [float(v.nominal) if v.nominal is not None else 1.0 for v in
                (u.variable.derivative for u in md3.derivatives)]
    nominals = (ctypes.c_double * 6)()
    f.getNominalsOfContinuousStates(nominals, 6)
    assert list(nominals) == declared
    n = ctypes.c_size_t()
    f.fmi3GetNumberOfContinuousStates(f.component, ctypes.byref(n))
    assert n.value == 6
    f.fmi3GetNumberOfEventIndicators(f.component, ctypes.byref(n))
    assert n.value == 0


def test_time_is_readable_and_not_settable(make3, md3):
    t_vr = vrs(md3, ["time"])[0]
    f, log = make3("me")
    f.enterInitializationMode(startTime=0.25)
    assert f.getFloat64([t_vr]) == [0.25]
    f.exitInitializationMode()
    f.updateDiscreteStates()
    f.enterContinuousTimeMode()
    f.setTime(1.5)
    vx, t = f.getFloat64([vrs(md3, ["v_x"])[0], t_vr])
    assert (vx, t) == (20.0, 1.5)
    expect_error(log, f.setFloat64, [t_vr], [2.0], fragments=["fmi3SetFloat64", "independent variable"])
    c, log = make3("cs")
    c.enterInitializationMode(startTime=0.0)
    c.exitInitializationMode()
    c.doStep(0.0, 0.125)
    assert c.getFloat64([t_vr]) == [0.125]


# ------------------------------------------------------------------ derivatives


POINT = {"v_x": 24.0, "v_y": 0.6, "psi_dot": 0.25, "psi": 0.3, "delta": 0.035, "kappa_front": -0.02,
         "kappa_rear": -0.04}


def initialized_pair(make2, make3, md2, md3, kind):
    f2, (f3, log) = make2(kind), make3(kind)
    names = list(POINT)
    f2.setReal(vrs(md2, names), list(POINT.values()))
    f3.setFloat64(vrs(md3, names), list(POINT.values()))
    f2.setupExperiment(startTime=0.0)
    f2.enterInitializationMode()
    f2.exitInitializationMode()
    f3.enterInitializationMode(startTime=0.0)
    f3.exitInitializationMode()
    if kind == "me":
        f2.enterContinuousTimeMode()
        f3.updateDiscreteStates()
        f3.enterContinuousTimeMode()
    return f2, f3, log


UNKNOWNS = [f"der({s})" for s in fc.STATES] + list(fc.OUTPUTS)
KNOWNS = list(fc.STATES) + list(fc.INPUTS)


@pytest.mark.parametrize("kind", ["me", "cs"])
def test_directional_and_adjoint_derivatives(make2, make3, md2, md3, kind):
    f2, f3, _ = initialized_pair(make2, make3, md2, md3, kind)
    unk2, kn2 = vrs(md2, UNKNOWNS), vrs(md2, KNOWNS)
    unk3, kn3 = vrs(md3, UNKNOWNS), vrs(md3, KNOWNS)
    J2 = np.column_stack([f2.getDirectionalDerivative(unk2, [k], [1.0]) for k in kn2])
    J3 = np.column_stack([f3.getDirectionalDerivative(unk3, [k], [1.0]) for k in kn3])
    assert np.array_equal(J3, J2), "forward Jacobians differ"
    assert np.count_nonzero(J3[:6, 3:]) > 10  # the dynamics do depend on speeds, yaw rate and inputs
    rng = np.random.default_rng(6)
    v = rng.standard_normal(len(kn3))
    assert np.array_equal(f3.getDirectionalDerivative(unk3, kn3, list(v)),
                          f2.getDirectionalDerivative(unk2, kn2, list(v)))
    # adjoint: unit seeds give the rows of J exactly; a random seed w gives w^T J to round-off
    for i in range(len(unk3)):
        e = np.zeros(len(unk3))
        e[i] = 1.0
        row = f3.getAdjointDerivative(unk3, kn3, list(e), nSensitivity=len(kn3))
        assert np.array_equal(row, J3[i]), UNKNOWNS[i]
    w = rng.standard_normal(len(unk3))
    adj = np.array(f3.getAdjointDerivative(unk3, kn3, list(w), nSensitivity=len(kn3)))
    bound = 1e-14 * (np.abs(w) @ np.abs(J3))
    assert np.all(np.abs(adj - w @ J3) <= bound + 1e-300)
    # a subset, in another order, with a repeated known
    sub_unk, sub_kn = [unk3[9], unk3[0], unk3[4]], [kn3[7], kn3[3], kn3[7]]
    ws = [0.5, -2.0, 3.0]
    expected = np.array(ws) @ J3[[9, 0, 4]][:, [7, 3, 7]]
    got = f3.getAdjointDerivative(sub_unk, sub_kn, ws, nSensitivity=3)
    assert np.allclose(got, expected, rtol=1e-14, atol=0)


# ------------------------------------------------------------------ FMU state


def cs_run(f, md, t0, n, h, steer):
    out = []
    names = ["x", "y", "psi", "v_x", "v_y", "psi_dot", "load_front", "a_y"]
    in_vr, out_vr = vrs(md, ["delta", "kappa_rear"]), vrs(md, names)
    get = f.getFloat64 if isinstance(f, FMU3Slave) else f.getReal
    put = f.setFloat64 if isinstance(f, FMU3Slave) else f.setReal
    t = t0
    for _ in range(n):
        put(in_vr, [steer * np.sin(0.9 * t), -0.03 * min(1.0, t)])
        f.doStep(t, h)
        t += h
        out.append(get(out_vr))
    return np.array(out), t


def test_fmu_state_round_trip_replays_bitwise(make2, make3, md2, md3):
    f2, f3, log = initialized_pair(make2, make3, md2, md3, "cs")
    a3, t = cs_run(f3, md3, 0.0, 100, 0.01, 0.05)
    a2, _ = cs_run(f2, md2, 0.0, 100, 0.01, 0.05)
    assert np.array_equal(a3, a2)
    state = f3.getFMUState()
    blob = f3.serializeFMUState(state)
    s2 = f2.getFMUstate()
    assert blob == f2.serializeFMUstate(s2), "the FMI 3.0 state is not the FMI 2.0 one"
    f2.freeFMUstate(s2)
    first, t_end = cs_run(f3, md3, t, 150, 0.01, 0.05)
    f3.setFMUState(state)
    assert f3.getFloat64(vrs(md3, ["time"])) == [t]
    again, _ = cs_run(f3, md3, t, 150, 0.01, 0.05)
    assert np.array_equal(first, again)
    f3.freeFMUState(state)
    # the serialized state in a fresh instance
    g, _ = make3("cs")
    g.enterInitializationMode(startTime=0.0)
    g.exitInitializationMode()
    restored = g.deserializeFMUState(blob)
    g.setFMUState(restored)
    g.freeFMUState(restored)
    assert g.getFloat64(vrs(md3, ["time"])) == [t]
    replay, _ = cs_run(g, md3, t, 150, 0.01, 0.05)
    assert np.array_equal(first, replay)
    # a damaged blob is refused with a message
    bad = bytearray(blob)
    bad[40] ^= 0xFF
    expect_error(log, f3.deserializeFMUState, bytes(bad), fragments=["fmi3DeserializeFMUState", "corrupted"])
    expect_error(log, f3.deserializeFMUState, blob[:-9], fragments=["truncated"])


def test_me_state_round_trip(make3, md3):
    f, _ = make3("me")
    f.enterInitializationMode(startTime=0.0)
    f.exitInitializationMode()
    f.updateDiscreteStates()
    f.enterContinuousTimeMode()
    x0 = (ctypes.c_double * 6)()
    f.getContinuousStates(x0, 6)
    state = f.getFMUState()
    f.setContinuousStates((ctypes.c_double * 6)(1, 2, 0.3, 15, 0.5, 0.1), 6)
    f.setTime(2.0)
    f.setFMUState(state)
    x1 = (ctypes.c_double * 6)()
    f.getContinuousStates(x1, 6)
    assert list(x1) == list(x0) and f.getFloat64(vrs(md3, ["time"])) == [0.0]
    f.freeFMUState(state)


# ------------------------------------------------------------------ refused calls


def test_refused_calls_log_and_reset_recovers(make3, md3, unzipped):
    f, log = make3("cs")
    vx = vrs(md3, ["v_x"])[0]
    variant = vrs(md3, ["variant"])[0]

    def fresh():
        f.reset()
        f.enterInitializationMode(startTime=0.0)

    f.enterInitializationMode(startTime=0.0)
    expect_error(log, f.getFloat64, [9999], fragments=["fmi3GetFloat64", "unknown value reference 9999"])
    f.reset()
    # other variable types: none exist; zero-length calls are fine where a get is (not before initialization)
    expect_error(log, f.fmi3GetInt32, f.component, None, 0, None, 0, fragments=["fmi3GetInt32", "instantiated"])
    f.reset()
    f.enterInitializationMode(startTime=0.0)
    assert f.fmi3GetInt32(f.component, None, 0, None, 0) == 0
    assert f.fmi3SetUInt64(f.component, None, 0, None, 0) == 0
    assert f.fmi3GetIntervalDecimal(f.component, None, 0, None, None) == 0
    expect_error(log, f.getInt32, [vx], fragments=["fmi3GetInt32", "no Int32 variables", "v_x", "Float64"])
    fresh()
    expect_error(log, f.setBoolean, [vx], [True], fragments=["fmi3SetBoolean", "no Boolean variables"])
    fresh()
    # the enumerations are Int64
    assert f.getInt64([variant]) == [1]
    expect_error(log, f.setInt64, [variant], [2 ** 40], fragments=["fmi3SetInt64", "outside the range"])
    fresh()
    expect_error(log, f.setInt64, [variant], [7], fragments=["variant", "outside its range"])
    fresh()
    # the steering angle has a physical range (a full turn more is not the same angle)
    expect_error(log, f.setFloat64, vrs(md3, ["delta"]), [0.02 + 6.283185307179586],
                 fragments=["fmi3SetFloat64", "delta", "outside its range [-1.5708, 1.5708]"])
    fresh()
    expect_error(log, f.getInt64, [vx], fragments=["value reference", "(v_x) is not of type Int64"])
    fresh()
    expect_error(log, f.getFloat64, [variant], fragments=["(variant) is not of type Float64"])
    fresh()
    # FMI 3.0 names: the argument valueReferences, Step Mode
    expect_error(log, f.fmi3GetFloat64, f.component, None, 1, (ctypes.c_double * 1)(), 1,
                 fragments=["argument valueReferences must not be NULL"])
    fresh()
    f.exitInitializationMode()
    expect_error(log, f.setInt64, [variant], [2], fragments=["cannot be set in Step Mode"])
    fresh()
    fresh()
    # nValues must match
    values = (ctypes.c_double * 2)()
    refs = (ctypes.c_uint32 * 1)(vx)
    log.messages.clear()
    with pytest.raises(FMICallException):
        f.fmi3GetFloat64(f.component, refs, 1, values, 2)
    assert "nValues = 2" in log.errors()
    fresh()
    for call, fragment in ((f.enterConfigurationMode, "no structural parameters"),
                           (f.enterStepMode, "no event mode"),
                           (f.enterEventMode, "Model Exchange function"),
                           (lambda: f.fmi3EvaluateDiscreteStates(f.component), "providesEvaluateDiscreteStates"),
                           (lambda: f.fmi3GetNumberOfVariableDependencies(f.component, vx, ctypes.byref(ctypes.c_size_t())),
                            "providesPerElementDependencies")):
        expect_error(log, call, fragments=[fragment])
        f.reset()
    # after errors and resets the instance runs normally
    f.enterInitializationMode(startTime=0.0)
    f.exitInitializationMode()
    expect_error(log, f.doStep, 0.0, -0.01, fragments=["fmi3DoStep", "communicationStepSize"])
    f.reset()
    f.enterInitializationMode(startTime=0.0)
    f.exitInitializationMode()
    f.doStep(0.0, 0.5)
    assert f.getFloat64([vx])[0] == pytest.approx(20.0, rel=1e-3)
    # instantiation problems: NULL with a message
    for kwargs, fragment in (({"eventModeUsed": True}, "no event mode"),
                             ({"requiredIntermediateVariables": [vx]}, "intermediate update")):
        g = FMU3Slave(guid=md3.guid, unzipDirectory=unzipped["fmi3"], modelIdentifier="ltcar", instanceName="bad")
        glog = Log()
        with pytest.raises(Exception, match="Failed to instantiate"):
            g.instantiate(logMessage=glog.callback, **kwargs)
        assert fragment in glog.errors()
        g.freeLibrary()
    g = FMU3Model(guid="{not-the-token}", unzipDirectory=unzipped["fmi3"], modelIdentifier="ltcar", instanceName="x")
    glog = Log()
    with pytest.raises(Exception, match="Failed to instantiate"):
        g.instantiate(logMessage=glog.callback)
    assert "instantiationToken does not match" in glog.errors() and "GUID" not in glog.errors()
    g.freeLibrary()


def test_logging_goes_through_logmessage(make3):
    f, log = make3("me", logging=True)
    f.enterInitializationMode(startTime=0.0)
    f.exitInitializationMode()
    categories = {c for _, c, _ in log.messages}
    texts = "\n".join(m for _, _, m in log.messages)
    assert "logEvents" in categories and "fmi3ExitInitializationMode" in texts
