"""Benchmark of the command line's startup (not a test): `--help` of the harness and of every command, the
current code against the code before the lazy imports, measured in the same run.

    .venv/bin/python benchmarks/bench_cli_startup.py [--repetitions 5] [--baseline REV]

The baseline is the package `harness/` of git revision REV (default: the last commit before the CLI's
lazy imports), unpacked with `git archive` into a temporary folder and run from there with the same Python
(its harness/commands/* modules imported numpy, pandas, matplotlib and the library at module level). Each
figure is the median wall time of --repetitions runs of `python -m harness [COMMAND] --help` in a fresh
process, the two code paths alternating; the ratio is baseline / current. `python -c pass` is measured
too: the interpreter's own start, which no change of the harness can remove. Goal: every --help under
0.5 s.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BASELINE_REV = "ccd095e"   # main before the CLI's lazy imports (issue 12)
COMMANDS = ("", "simulate", "manifold", "validate", "record", "demo", "explore", "reference", "fit-tires", "import")
GOAL_S = 0.5


def unpack(rev: str, into: Path) -> None:
    """harness/ of `rev` into `into` (git archive: nothing of the repository's own state changes)."""
    data = subprocess.run(["git", "-C", str(REPO), "archive", "--format=tar", rev, "harness"], check=True,
                          capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(data)) as tar:
        tar.extractall(into, filter="data")


def wall(argv: list[str], cwd: Path, pythonpath: Path, missing_ok: bool = False) -> float | None:
    """Wall time of one run; None when missing_ok and the command does not exist in that code."""
    env = {**os.environ, "PYTHONPATH": str(pythonpath)}
    started = time.perf_counter()
    p = subprocess.run(argv, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    elapsed = time.perf_counter() - started
    if missing_ok and p.returncode == 2 and b"invalid choice" in p.stderr:
        return None
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} (PYTHONPATH {pythonpath}) failed: {p.stderr.decode()[-400:]}")
    return elapsed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repetitions", type=int, default=5, help="runs per command and code path; the median counts "
                                                               "(default 5)")
    ap.add_argument("--baseline", default=BASELINE_REV, help=f"git revision of the old code (default {BASELINE_REV})")
    args = ap.parse_args(argv)
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"load average {os.getloadavg()[0]:.1f}; median of {args.repetitions} runs; baseline {args.baseline}")
    with tempfile.TemporaryDirectory(prefix="bench_cli_") as tmp:
        old, cwd = Path(tmp) / "baseline", Path(tmp) / "cwd"
        old.mkdir()
        cwd.mkdir()   # an empty working folder: `python -m` puts it first on sys.path, PYTHONPATH picks the code
        unpack(args.baseline, old)
        py = [sys.executable]
        for root in (old, REPO):
            where = subprocess.run(py + ["-c", "import harness; print(harness.__file__)"], cwd=cwd, check=True,
                                   env={**os.environ, "PYTHONPATH": str(root)}, capture_output=True, text=True)
            if not Path(where.stdout.strip()).is_relative_to(root):
                raise RuntimeError(f"PYTHONPATH={root} imports {where.stdout.strip()}")
        start = [wall(py + ["-c", "pass"], cwd, REPO) for _ in range(args.repetitions)]
        print(f"{'python -c pass':28s} {statistics.median(start):7.3f} s (the interpreter alone)")
        print(f"{'command':28s} {'before':>9s} {'now':>9s} {'ratio':>7s}")
        worst = 0.0
        for command in COMMANDS:
            cmd = py + ["-m", "harness"] + ([command] if command else []) + ["--help"]
            before, now = [], []
            for _ in range(args.repetitions):
                before.append(wall(cmd, cwd, old, missing_ok=True))
                now.append(wall(cmd, cwd, REPO))
            n = statistics.median(now)
            worst = max(worst, n)
            label = f"harness {command} --help".replace("  ", " ")
            if None in before:   # a command the baseline does not have
                print(f"{label:28s} {'-':>9s} {n:8.3f}s {'-':>7s} (not in the baseline)")
                continue
            b = statistics.median(before)
            print(f"{label:28s} {b:8.3f}s {n:8.3f}s {b / n:6.1f}x")
    print(f"slowest --help now {worst:.3f} s: goal (< {GOAL_S} s) {'met' if worst < GOAL_S else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
