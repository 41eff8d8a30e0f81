#!/usr/bin/env python3
"""Generate the FMI 3.0 view of modelDescription.xml (the one list of variables).

The FMI 3.0 FMU is the model and its version-neutral instance core behind
the FMI 3.0 front end (fmu_src/fmi3Functions.c), so its model description is
a translation of the FMI 2.0 one, never a second hand-written list. This script writes

  * the FMI 3.0 modelDescription.xml: instantiationToken = the FMI 2.0 guid,
    Float64/Enumeration variables with the FMI 2.0 value references, the
    independent variable `time` with a value reference of its own (one past
    the largest FMI 2.0 one), `derivative` attributes as value references,
    EnumerationType/Float64Type type definitions, units with their display
    units, log categories, ModelStructure by value reference, and
    ModelExchange/CoSimulation capability flags translated from FMI 2.0;
  * sources/buildDescription.xml: how an importer compiles the sources
    (language, source files, include directory, libm);
  * a C header with the value reference of `time` and the nominal values of
    the continuous states, so that fmi3GetNominalsOfContinuousStates returns
    exactly the nominals this description declares.

Nominal values (Float64 only), first rule that applies:
  1. a `nominal` attribute in modelDescription.xml;
  2. |start| if the variable has a non-zero start value (v_x: 20 m/s);
  3. the typical magnitude of its unit (UNIT_SCALES below: positions 100 m,
     speeds 20 m/s, accelerations 10 m/s2, forces 10 kN, ...);
  4. none (FMI default 1).

The source files of the FMI 3.0 build are given on the command line (the
Makefile's list); the script reads no C.

Usage: gen_fmi3_description.py MODEL_DESCRIPTION OUT_MODEL_DESCRIPTION OUT_BUILD_DESCRIPTION OUT_HEADER SOURCE.c...
"""
from __future__ import annotations

import re
import sys
import xml.etree.ElementTree as ET
from xml.sax.saxutils import quoteattr

# Typical magnitude of a quantity of each unit, for nominal values (rule 3).
UNIT_SCALES = {
    "m": "100", "m/s": "20", "m/s2": "10", "rad/s2": "10", "N": "10000", "kg": "1000",
    "kg.m2": "1000", "kg2.m2": "1e6",
}

# FMI 2.0 capability flags of ModelExchange/CoSimulation and their FMI 3.0 names.
COMMON_FLAGS = {"canGetAndSetFMUstate": "canGetAndSetFMUState", "canSerializeFMUstate": "canSerializeFMUState",
                "providesDirectionalDerivative": "providesDirectionalDerivatives",
                "canBeInstantiatedOnlyOncePerProcess": "canBeInstantiatedOnlyOncePerProcess",
                "needsExecutionTool": "needsExecutionTool"}
CS_FLAGS = {"canHandleVariableCommunicationStepSize": "canHandleVariableCommunicationStepSize",
            "maxOutputDerivativeOrder": "maxOutputDerivativeOrder"}
# FMI 2.0 attributes with no FMI 3.0 counterpart in this FMU
DROPPED = {"modelIdentifier", "canNotUseMemoryManagementFunctions", "completedIntegratorStepNotNeeded",
           "canInterpolateInputs", "canRunAsynchronuously"}
DEPENDENCY_KINDS = {"dependent", "constant", "fixed", "tunable", "discrete"}


def fail(msg: str) -> None:
    sys.exit(f"gen_fmi3_description: {msg}")


FMI3_STATUS_WORDS = {f"fmi2{w}": f"fmi3{w}" for w in ("OK", "Warning", "Discard", "Error", "Fatal")}


def fmi3_words(text: str) -> str:
    """A description of the FMI 2.0 model description in FMI 3.0 terms: the status names (fmi2Error ->
    fmi3Error ...); any other FMI 2.0 name left in a description is an error, to be reworded at its source."""
    out = re.sub(r"\bfmi2[A-Za-z]+\b", lambda m: FMI3_STATUS_WORDS.get(m.group(0), m.group(0)), text)
    if "fmi2" in out:
        fail(f"description {text!r} names an FMI 2.0 function with no FMI 3.0 wording")
    return out


def attrs(**kv) -> str:
    if kv.get("description") is not None:
        kv["description"] = fmi3_words(kv["description"])
    return "".join(f" {k}={quoteattr(str(v))}" for k, v in kv.items() if v is not None)


def translate_flags(elem: ET.Element, table: dict[str, str], kind: str) -> dict[str, str]:
    out = {}
    for name, value in elem.attrib.items():
        if name in table:
            out[table[name]] = value
        elif name not in DROPPED and name not in COMMON_FLAGS and name not in CS_FLAGS:
            fail(f"{kind}: FMI 2.0 attribute {name}={value!r} has no translation to FMI 3.0")
    return out


def nominal_of(typ: ET.Element) -> str | None:
    if typ.get("nominal") is not None:
        return typ.get("nominal")
    start = typ.get("start")
    if start is not None and float(start) != 0.0:
        return start.lstrip("+-")
    return UNIT_SCALES.get(typ.get("unit"))


def main(src: str, out_md: str, out_bd: str, out_header: str, sources: list[str]) -> None:
    root = ET.parse(src).getroot()
    if root.get("fmiVersion") != "2.0":
        fail(f"{src}: expected an FMI 2.0 model description")
    me, cs = root.find("ModelExchange"), root.find("CoSimulation")
    identifiers = {e.get("modelIdentifier") for e in (me, cs) if e is not None}
    if len(identifiers) != 1:
        fail(f"{src}: ModelExchange and CoSimulation must share one modelIdentifier")
    model_identifier = identifiers.pop()

    svs = root.find("ModelVariables").findall("ScalarVariable")
    vr_of_index = {i: int(sv.get("valueReference")) for i, sv in enumerate(svs, start=1)}
    if len(set(vr_of_index.values())) != len(svs):
        fail(f"{src}: value references must be unique (FMI 3.0 has no aliases here)")
    time_vr = max(vr_of_index.values()) + 1

    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             "<!-- Generated from the FMI 2.0 modelDescription.xml by fmu_src/gen_fmi3_description.py. Do not edit. -->",
             "<fmiModelDescription" + attrs(fmiVersion="3.0", modelName=root.get("modelName"),
                                            instantiationToken=root.get("guid"), description=root.get("description"),
                                            version=root.get("version"), generationTool=root.get("generationTool"),
                                            variableNamingConvention=root.get("variableNamingConvention")) + ">", ""]
    derivatives_provided = False
    if me is not None:
        flags = translate_flags(me, COMMON_FLAGS, "ModelExchange")
        derivatives_provided |= flags.get("providesDirectionalDerivatives") == "true"
        flags["providesAdjointDerivatives"] = flags.get("providesDirectionalDerivatives", "false")
        flags["needsCompletedIntegratorStep"] = \
            "false" if me.get("completedIntegratorStepNotNeeded") == "true" else "true"
        lines.append("  <ModelExchange" + attrs(modelIdentifier=model_identifier, **flags) + "/>")
    if cs is not None:
        flags = translate_flags(cs, {**COMMON_FLAGS, **CS_FLAGS}, "CoSimulation")
        flags["providesAdjointDerivatives"] = flags.get("providesDirectionalDerivatives", "false")
        # inputs are held constant between communication points (no FMI 3.0 input derivatives), no event mode
        flags["hasEventMode"] = "false"
        lines.append("  <CoSimulation" + attrs(modelIdentifier=model_identifier, **flags) + "/>")

    units = root.find("UnitDefinitions")
    if units is not None:
        lines += ["", "  <UnitDefinitions>"]
        for unit in units:
            inner = ""
            for child in unit:
                if child.tag not in ("BaseUnit", "DisplayUnit"):
                    fail(f"unit {unit.get('name')}: unexpected element {child.tag}")
                inner += f"<{child.tag}" + attrs(**child.attrib) + "/>"
            lines.append(f"    <Unit{attrs(name=unit.get('name'))}>{inner}</Unit>" if inner
                         else f"    <Unit{attrs(name=unit.get('name'))}/>")
        lines.append("  </UnitDefinitions>")

    types = root.find("TypeDefinitions")
    if types is not None:
        lines += ["", "  <TypeDefinitions>"]
        for st in types.findall("SimpleType"):
            body = st[0]
            if body.tag == "Enumeration":
                enum_attrs = attrs(name=st.get('name'), description=st.get('description'), quantity=body.get('quantity'))
                lines.append(f"    <EnumerationType{enum_attrs}>")
                for item in body.findall("Item"):
                    lines.append("      <Item" + attrs(name=item.get("name"), value=item.get("value"),
                                                      description=item.get("description")) + "/>")
                lines.append("    </EnumerationType>")
            elif body.tag == "Real":
                lines.append(f"    <Float64Type{attrs(name=st.get('name'), description=st.get('description'), **body.attrib)}/>")
            else:
                fail(f"type {st.get('name')}: {body.tag} type definitions are not translated")
        lines.append("  </TypeDefinitions>")

    cats = root.find("LogCategories")
    if cats is not None:
        lines += ["", "  <LogCategories>"]
        lines += [f"    <Category{attrs(**c.attrib)}/>" for c in cats]
        lines.append("  </LogCategories>")
    de = root.find("DefaultExperiment")
    if de is not None:
        lines += ["", f"  <DefaultExperiment{attrs(**de.attrib)}/>"]

    has_seconds = units is not None and any(u.get('name') == 's' for u in units)
    time_attrs = attrs(name='time', valueReference=time_vr, causality='independent', variability='continuous',
                       unit='s' if has_seconds else None, description='Simulation time (FMI 3.0 independent variable)')
    lines += ["", "  <ModelVariables>",
              f"    <Float64{time_attrs}/>"]
    state_vrs, state_nominals, derivative_vrs = [], [], []
    for sv in svs:
        typ = sv[0]
        common = dict(name=sv.get("name"), valueReference=sv.get("valueReference"), description=sv.get("description"),
                      causality=sv.get("causality"), variability=sv.get("variability"), initial=sv.get("initial"))
        if typ.tag == "Real":
            derivative = None
            if typ.get("derivative") is not None:
                state_index = int(typ.get("derivative"))
                derivative = vr_of_index[state_index]
                derivative_vrs.append(int(sv.get("valueReference")))
                state_vrs.append(derivative)
                state_nominals.append(nominal_of(svs[state_index - 1][0]) or "1")
            lines.append("    <Float64" + attrs(**common, declaredType=typ.get("declaredType"), quantity=typ.get("quantity"),
                                                unit=typ.get("unit"), displayUnit=typ.get("displayUnit"),
                                                relativeQuantity=typ.get("relativeQuantity"), min=typ.get("min"),
                                                max=typ.get("max"), nominal=nominal_of(typ), unbounded=typ.get("unbounded"),
                                                start=typ.get("start"), derivative=derivative,
                                                reinit=typ.get("reinit")) + "/>")
        elif typ.tag == "Enumeration":
            lines.append("    <Enumeration" + attrs(**common, declaredType=typ.get("declaredType"), quantity=typ.get("quantity"),
                                                    min=typ.get("min"), max=typ.get("max"), start=typ.get("start")) + "/>")
        else:
            fail(f"variable {sv.get('name')}: type {typ.tag} is not handled by the FMI 3.0 front end")
    lines.append("  </ModelVariables>")
    if derivative_vrs != sorted(derivative_vrs):
        fail("state derivatives must be declared in value-reference order (the order of the C core's state vector)")

    ms = root.find("ModelStructure")
    lines += ["", "  <ModelStructure>"]
    def unknowns(group: str) -> list[ET.Element]:
        elem = ms.find(group)
        return list(elem) if elem is not None else []

    expected_derivatives = [vr_of_index[int(u.get("index"))] for u in unknowns("Derivatives")]
    if expected_derivatives != derivative_vrs:
        fail("ModelStructure/Derivatives must list the derivative variables in value-reference order")
    for group, tag in (("Outputs", "Output"), ("Derivatives", "ContinuousStateDerivative"),
                       ("InitialUnknowns", "InitialUnknown")):
        for u in unknowns(group):
            deps = u.get("dependencies")
            kinds = u.get("dependenciesKind")
            if deps is not None:
                deps = " ".join(str(vr_of_index[int(i)]) for i in deps.split())
            if kinds is not None and not set(kinds.split()) <= DEPENDENCY_KINDS:
                fail(f"unknown dependenciesKind in {kinds!r}")
            lines.append(f"    <{tag}" + attrs(valueReference=vr_of_index[int(u.get('index'))], dependencies=deps,
                                               dependenciesKind=kinds) + "/>")
    lines += ["  </ModelStructure>", "", "</fmiModelDescription>", ""]
    with open(out_md, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines))

    # ---- buildDescription.xml
    files3 = [f.replace("\\", "/").rsplit("/", 1)[-1] for f in sources]
    if not files3 or not all(f.endswith(".c") for f in files3) or len(set(files3)) != len(files3):
        fail(f"the FMI 3.0 source files must be distinct .c files, got {sources}")
    build_attrs = attrs(modelIdentifier=model_identifier, description='Shared library of the FMI 3.0 FMU: compile '
                        'the source files below into ' + model_identifier + ' with the FMI 3.0 headers on the include path')
    bd = ['<?xml version="1.0" encoding="UTF-8"?>',
          "<!-- Generated by fmu_src/gen_fmi3_description.py. Do not edit. -->",
          '<fmiBuildDescription fmiVersion="3.0">',
          f"  <BuildConfiguration{build_attrs}>",
          '    <SourceFileSet language="C11" compiler="gcc" compilerOptions="-O2 -fvisibility=hidden">']
    bd += [f"      <SourceFile{attrs(name=f)}/>" for f in files3]
    bd += ['      <IncludeDirectory name="."/>', "    </SourceFileSet>",
           '    <Library name="m" external="true" description="C math library (libm)"/>',
           "  </BuildConfiguration>", "</fmiBuildDescription>", ""]
    with open(out_bd, "w", encoding="utf-8") as fh:
        fh.write("\n".join(bd))

    # ---- C header for the FMI 3.0 front end
    hdr = ["/* Generated from modelDescription.xml by fmu_src/gen_fmi3_description.py. Do not edit. */",
           "#ifndef LTCAR_FMI3_VARIABLES_H", "#define LTCAR_FMI3_VARIABLES_H", "",
           f"#define FMI3_TIME_VR {time_vr}u /* the independent variable time */",
           f"#define FMI3_N_STATES {len(state_vrs)}", "",
           "/* Nominal values of the continuous states, in state-vector order (as in modelDescription.xml) */",
           "static const double FMI3_STATE_NOMINALS[FMI3_N_STATES] = {"
           + ", ".join(repr(float(n)) for n in state_nominals) + "};",
           "static const unsigned FMI3_STATE_VRS[FMI3_N_STATES] = {" + ", ".join(f"{v}u" for v in state_vrs) + "};",
           "", "#endif", ""]
    with open(out_header, "w", encoding="utf-8") as fh:
        fh.write("\n".join(hdr))


if __name__ == "__main__":
    if len(sys.argv) < 6:
        sys.exit(__doc__)
    main(*sys.argv[1:5], sources=sys.argv[5:])
