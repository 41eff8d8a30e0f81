#!/usr/bin/env python3
"""Generate the C view of modelDescription.xml (the one list of variables).

Writes a header with the GUID, one enum naming every value reference, the
table of variable attributes (causality, variability, start, min, max) and the
state/derivative order. The C sources refer to variables only through these
names, so they cannot drift from the model description: a renamed or removed
variable fails the build. Usage: gen_model_variables.py MODEL_DESCRIPTION OUT_HEADER
"""
from __future__ import annotations

import re
import sys
import xml.etree.ElementTree as ET

CAUSALITIES = ["parameter", "calculatedParameter", "input", "output", "local", "independent"]
VARIABILITIES = ["constant", "fixed", "tunable", "discrete", "continuous"]
INITIALS = ["", "exact", "approx", "calculated"]


def c_name(name: str) -> str:
    m = re.fullmatch(r"der\((.+)\)", name)
    base = ("der_" + m.group(1)) if m else name
    ident = re.sub(r"[^A-Za-z0-9_]", "_", base)
    return "VR_" + ident


def c_double(text: str | None, default: str) -> str:
    if text is None:
        return default
    value = float(text)
    return repr(value)


def fail(msg: str) -> None:
    sys.exit(f"gen_model_variables: {msg}")


def main(src: str, out: str) -> None:
    root = ET.parse(src).getroot()
    guid = root.get("guid")
    if not guid:
        fail(f"{src}: no guid")
    identifiers = {e.get("modelIdentifier") for e in root if e.tag in ("ModelExchange", "CoSimulation")}
    if len(identifiers) != 1:
        fail(f"{src}: ModelExchange and CoSimulation must share one modelIdentifier, found {sorted(identifiers)}")
    categories = [c.get("name") for c in root.find("LogCategories")]
    svs = root.find("ModelVariables").findall("ScalarVariable")
    reals, ints = [], []
    for index, sv in enumerate(svs, start=1):
        typ = sv[0]
        entry = dict(name=sv.get("name"), vr=int(sv.get("valueReference")), index=index,
                     causality=sv.get("causality", "local"), variability=sv.get("variability", "continuous"),
                     initial=sv.get("initial", ""), start=typ.get("start"), min=typ.get("min"), max=typ.get("max"),
                     derivative=typ.get("derivative"))
        if typ.tag == "Real":
            reals.append(entry)
        elif typ.tag in ("Integer", "Enumeration"):
            ints.append(entry)
        else:
            fail(f"{src}: variable {entry['name']}: type {typ.tag} is not supported by the C glue")
    if [v["vr"] for v in reals] != list(range(len(reals))):
        fail(f"{src}: Real value references must be 0..{len(reals) - 1} in order")
    if [v["vr"] for v in ints] != list(range(len(reals), len(reals) + len(ints))):
        fail(f"{src}: Integer/Enumeration value references must follow the Real ones in order")
    by_index = {v["index"]: v for v in reals}
    states, derivatives = [], []
    for v in reals:
        if v["derivative"]:
            derivatives.append(v)
            states.append(by_index[int(v["derivative"])])

    lines = [
        "/* Generated from modelDescription.xml by fmu_src/gen_model_variables.py. Do not edit. */",
        "#ifndef LTCAR_MODEL_VARIABLES_H", "#define LTCAR_MODEL_VARIABLES_H", "",
        "#include <math.h> /* INFINITY */", "",
        f'#define MODEL_GUID "{guid}"',
        f'#define MODEL_IDENTIFIER_STRING "{identifiers.pop()}"', "",
        "typedef enum {",
    ]
    for v in reals + ints:
        lines.append(f"    {c_name(v['name'])} = {v['vr']}, /* {v['name']} */")
    lines += ["} ValueReference;", "",
              f"#define N_REAL_VARIABLES {len(reals)}",
              f"#define FIRST_INTEGER_VR {len(reals)}",
              f"#define N_INTEGER_VARIABLES {len(ints)}",
              f"#define N_STATES {len(states)}", "",
              "typedef enum { " + ", ".join(f"CAUSALITY_{c.upper()}" for c in CAUSALITIES) + " } Causality;",
              "typedef enum { " + ", ".join(f"VARIABILITY_{c.upper()}" for c in VARIABILITIES) + " } Variability;",
              "typedef enum { INITIAL_NONE, INITIAL_EXACT, INITIAL_APPROX, INITIAL_CALCULATED } Initial;", "",
              "typedef struct {",
              "    const char *name;", "    Causality causality;", "    Variability variability;",
              "    Initial initial;", "    double start, min, max;", "} VariableInfo;", "",
              "static const VariableInfo VARIABLE_INFO[N_REAL_VARIABLES + N_INTEGER_VARIABLES] = {"]
    for v in reals + ints:
        lines.append("    {\"%s\", CAUSALITY_%s, VARIABILITY_%s, INITIAL_%s, %s, %s, %s}," % (
            v["name"], v["causality"].upper(), v["variability"].upper(), (v["initial"] or "none").upper(),
            c_double(v["start"], "0.0"), c_double(v["min"], "-INFINITY"), c_double(v["max"], "INFINITY")))
    lines += ["};", "",
              "static const ValueReference STATE_VRS[N_STATES] = {" + ", ".join(c_name(v["name"]) for v in states) + "};",
              "static const ValueReference DERIVATIVE_VRS[N_STATES] = {"
              + ", ".join(c_name(v["name"]) for v in derivatives) + "};",
              "", "typedef enum { " + ", ".join(f"LOG_{c}" for c in categories) + ", N_LOG_CATEGORIES } LogCategory;",
              "static const char *const LOG_CATEGORY_NAMES[N_LOG_CATEGORIES] = {"
              + ", ".join(f'"{c}"' for c in categories) + "};",
              "", "#endif", ""]
    with open(out, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines))


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
