#!/usr/bin/env python3
"""Print the instantiation token and the value references of the named variables of an FMI 3.0
modelDescription.xml, space separated, for the command line of tests/c/fmi3_bad_calls.c.
Usage: fmi3_description_args.py MODEL_DESCRIPTION NAME...
"""
import sys
import xml.etree.ElementTree as ET


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        sys.exit(__doc__)
    root = ET.parse(argv[0]).getroot()
    refs = {v.get("name"): v.get("valueReference") for v in root.find("ModelVariables")}
    missing = [n for n in argv[1:] if n not in refs]
    if missing:
        sys.exit(f"{argv[0]}: no variables named {', '.join(missing)}")
    print(root.get("instantiationToken"), *(refs[n] for n in argv[1:]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
