"""Source FMUs: both FMUs carry the sources and the build information an importer needs.

Each test strips the binary from a copy of the FMU, rebuilds it from the sources inside the FMU the way an
importer would, and finds the rebuilt FMU's results equal to the original's (<= 1e-12 relative per signal,
in practice bitwise) on the braking-in-a-turn manoeuvre in Co-Simulation and Model Exchange:

- FMI 2.0: `fmpy compile` (CMake) from the modelDescription's <SourceFiles>;
- FMI 3.0: one plain gcc call made only from sources/buildDescription.xml (language, compiler options,
  preprocessor definitions, include directories, source files, libraries) with nothing but the FMI 3.0
  headers added, which an FMI 3.0 importer provides; and `fmpy compile` as well.
"""
from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmu_compare as fc
import pytest
from fmpy import read_model_description
from fmpy.model_description import read_build_description
from fmpy.validation import validate_fmu

FMPY_C = Path(__import__("fmpy").__file__).parent / "c-code"
LANGUAGE_FLAGS = {"C89": "-std=c89", "C90": "-std=c90", "C99": "-std=c99", "C11": "-std=c11", "C17": "-std=c17"}


@pytest.fixture
def workdir(tmp_path):
    return tmp_path


def manoeuvre_results(path):
    kw = dict(input=fc.braking_in_a_turn(), stop_time=4.0, start_values=fc.BRAKING_TURN_START)
    return {kind: fc.simulate(path, kind, **kw) for kind in ("CoSimulation", "ModelExchange")}


def assert_same_results(original, rebuilt, label):
    a, b = manoeuvre_results(original), manoeuvre_results(rebuilt)
    for kind in a:
        diff = fc.compare(a[kind], b[kind])
        print(f"{label}, {kind}: rebuilt vs original {diff}")
        assert diff.worst[1] <= fc.ROUND_OFF, (kind, diff)
        assert a[kind]["time"][-1] == pytest.approx(4.0)


def fmpy_compile(path: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    return subprocess.run([sys.executable, "-m", "fmpy", "compile", str(path)], capture_output=True, text=True,
                          env=env, timeout=300)


EXPORTED = re.compile(r"(fmi2|fmi3|ltcar_fmi)[A-Za-z0-9_]*")  # the FMI functions and the documented extensions


def assert_exports_only_fmi_functions(fmu: Path, binary: str, workdir: Path) -> None:
    """The rebuilt binary's dynamic symbol table holds the FMI functions (and the ltcar_fmi* extensions) only:
    the sources hide the model's internals themselves, not the project's Makefile flags."""
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) is not installed")
    so = workdir / ("exported_" + Path(binary).name)
    with zipfile.ZipFile(fmu) as z:
        so.write_bytes(z.read(binary))
    out = subprocess.run([nm, "-D", "--defined-only", str(so)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    names = [line.split()[-1] for line in out.stdout.splitlines() if line.strip()]
    assert any(n.startswith(("fmi2", "fmi3")) for n in names), names
    internal = sorted(n for n in names if not EXPORTED.fullmatch(n))
    assert internal == [], f"{binary} exports {len(internal)} internal symbols: {internal}"


def stripped_copy(original: Path, dst: Path) -> Path:
    names = fc.strip_binaries(original, dst)
    assert not any(n.startswith("binaries/") for n in names)
    assert any(n.startswith("sources/") for n in names)
    return dst


def binaries_in(path: Path) -> list[str]:
    with zipfile.ZipFile(path) as z:
        return [n for n in z.namelist() if n.startswith("binaries/") and not n.endswith("/")]


def test_fmi2_source_fmu_rebuilt_with_fmpy_compile(fmu_path, workdir):
    md = read_model_description(str(fmu_path))
    with zipfile.ZipFile(fmu_path) as z:
        present = set(z.namelist())
    files = md.buildConfigurations[0].sourceFileSets[0].sourceFiles  # the <SourceFiles> of the description
    assert files and all(f"sources/{f}" in present for f in files), files
    src = stripped_copy(fmu_path, workdir / "ltcar_source.fmu")
    out = fmpy_compile(src)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    assert binaries_in(src) == ["binaries/linux64/ltcar.so"]
    assert_exports_only_fmi_functions(src, "binaries/linux64/ltcar.so", workdir)
    assert validate_fmu(str(src)) == []
    assert_same_results(fmu_path, src, "FMI 2.0 source FMU (fmpy compile)")


def build_description_gcc_command(unzipped: Path, fmi3_headers: Path, output: Path) -> list[str]:
    """The compiler call an importer makes from sources/buildDescription.xml (its first BuildConfiguration
    for this platform), with the importer's FMI 3.0 headers on the include path."""
    read_build_description(str(unzipped), validate=True)  # schema check (fmpy keeps no platform/libraries)
    root = ET.parse(unzipped / "sources" / "buildDescription.xml").getroot()
    config = next(c for c in root.findall("BuildConfiguration") if c.get("platform") in (None, "x86_64-linux"))
    sources = unzipped / "sources"
    cmd = ["gcc", "-shared", "-fPIC"]
    for fs in config.findall("SourceFileSet"):
        assert fs.get("compiler") in (None, "gcc"), fs.get("compiler")
        if fs.get("language"):
            cmd.append(LANGUAGE_FLAGS[fs.get("language")])
        cmd += shlex.split(fs.get("compilerOptions") or "")
        for d in fs.findall("PreprocessorDefinition"):
            cmd.append(f"-D{d.get('name')}" + (f"={d.get('value')}" if d.get("value") is not None else ""))
        cmd += [f"-I{sources / d.get('name')}" for d in fs.findall("IncludeDirectory")]
        cmd += [f"-I{fmi3_headers}"]
        cmd += [str(sources / f.get("name")) for f in fs.findall("SourceFile")]
    cmd += ["-o", str(output)]
    cmd += [f"-l{lib.get('name')}" for lib in config.findall("Library")]
    return cmd


def test_fmi3_source_fmu_rebuilt_from_build_description(workdir):
    original = fc.fmu3_path()
    if not original.is_file():
        pytest.fail(f"{original} does not exist: build it with `make fmu3`", pytrace=False)
    src = stripped_copy(original, workdir / "ltcar-fmi3_source.fmu")
    unzipped = workdir / "unzipped"
    with zipfile.ZipFile(src) as z:
        z.extractall(unzipped)
    # the importer provides the FMI 3.0 headers, and only those
    headers = workdir / "fmi3_headers"
    headers.mkdir()
    for h in ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"):
        shutil.copy(FMPY_C / h, headers / h)
    md = read_model_description(str(unzipped))
    so = unzipped / "binaries" / "x86_64-linux" / f"{md.coSimulation.modelIdentifier}.so"
    so.parent.mkdir(parents=True)
    cmd = build_description_gcc_command(unzipped, headers, so)
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, " ".join(cmd) + "\n" + out.stderr[-3000:]
    rebuilt = workdir / "ltcar-fmi3_rebuilt.fmu"
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(rebuilt, "w", zipfile.ZIP_DEFLATED) as zo:
        for item in zi.infolist():
            zo.writestr(item, zi.read(item))
        zo.write(so, f"binaries/x86_64-linux/{so.name}")
    assert_exports_only_fmi_functions(rebuilt, f"binaries/x86_64-linux/{so.name}", workdir)
    assert validate_fmu(str(rebuilt)) == []
    assert_same_results(original, rebuilt, "FMI 3.0 source FMU (gcc from buildDescription.xml)")


def test_fmi3_source_fmu_rebuilt_with_fmpy_compile(workdir):
    original = fc.fmu3_path()
    if not original.is_file():
        pytest.fail(f"{original} does not exist: build it with `make fmu3`", pytrace=False)
    src = stripped_copy(original, workdir / "ltcar-fmi3_source.fmu")
    out = fmpy_compile(src)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    assert binaries_in(src) == ["binaries/x86_64-linux/ltcar.so"]
    assert_exports_only_fmi_functions(src, "binaries/x86_64-linux/ltcar.so", workdir)
    assert_same_results(original, src, "FMI 3.0 source FMU (fmpy compile)")
