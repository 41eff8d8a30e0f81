"""A validation run (all cases, both modes, report included): the current path against the former one,
measured in the same run.

    .venv/bin/python benchmarks/bench_validation.py [--case NAME ...] [--workers N] [--dask tcp://host:port]
                                                    [--repeat N] [--out DIR]

1. The closed-loop driver per step: every case's reference samples (pose, speed) go through the
   driver's steering and acceleration laws, with the numpy look-ups (Driver.fast=False, the former code)
   and with the scalar look-ups plus the C window search (the default); the outputs must be identical
   bit for bit. Best of --repeat, interleaved.
2. `validate` end to end, each path in a fresh interpreter (imports count):
     former:  one case after the other, the fmpy Python loop for open loop
              (CoSimulator.open_loop(use_c=False)), the numpy driver, matplotlib PNG figures;
     current: cases in worker processes (one per core, or on the Dask cluster given), the C open-loop
              replay, the fast driver, figures drawn by harness/lineplot.py (PNG).
   Both write metrics.csv and report.html; the two metrics.csv must be byte for byte the same.
3. With --baseline REV (default: the merge base with main): main's own code at that revision
   (`git archive REV harness` into a temporary folder, the kernels copied from harness/_lib), run with its
   defaults, as a second baseline (its metrics differ where this branch changed the path error's projection).
Prints the wall times, their ratios, the report sizes. Targets: driver >= 4x, validate >= 5x.
"""
from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

JOB = """
import sys, time
sys.path.insert(0, {root!r})
t0 = time.perf_counter()
from harness.validation import run_validation, validation_report, write_outputs
kw = {kw}
run = run_validation(case_names={cases}, progress=False, **kw)
write_outputs(run, {out!r}, validation_report(run))
print("WALL", time.perf_counter() - t0)
"""


def driver_per_step(case_names, repeat: int) -> tuple[float, float, int]:
    """(us per step numpy, us per step fast, steps) over the cases' reference samples."""
    from harness import driver as dm
    from harness import manoeuvres
    from harness.crosscheck import load_cases
    cases = [c for c in load_cases(case_names) if c.name in manoeuvres.CASE_NAMES]
    samples = []
    for case in cases:
        ref = case.reference
        v = np.hypot(ref["v_x"], ref["v_y"])
        beta = np.arctan2(ref["v_y"], np.maximum(ref["v_x"], 0.1))
        rows = list(zip(ref.time.tolist(), ref["x"].tolist(), ref["y"].tolist(), ref["psi"].tolist(), v.tolist(),
                        beta.tolist()))
        samples.append((manoeuvres.get_manoeuvre(case.name), rows))

    def run(fast: bool) -> tuple[float, list]:
        out, t = [], 0.0
        for man, rows in samples:
            d = dm.driver_for(man)
            d.fast = fast
            t0 = time.perf_counter()
            for (tk, x, y, psi, vk, b) in rows:
                dd = d.steering_demand(tk, x, y, psi, vk, b)
                ad = d.acceleration_demand(tk, d.station, vk)
                out.append((dd, ad, d.station, d.lateral_offset, d.steering_rate(dd, 0.0)))
            t += time.perf_counter() - t0
        return t, out

    n = sum(len(r) for _, r in samples)
    best = {False: math.inf, True: math.inf}
    results = {}
    for _ in range(repeat):
        for fast in (False, True):
            t, out = run(fast)
            best[fast] = min(best[fast], t)
            results[fast] = out
    if results[False] != results[True]:
        raise SystemExit("FAIL: the fast driver's outputs differ from the numpy driver's")
    return best[False] / n * 1e6, best[True] / n * 1e6, n


CPU: dict[str, float] = {}


def validate(kw: dict, cases, out: Path, root: Path = ROOT) -> float:
    """Wall time of one validate job in a fresh interpreter; its CPU time (user + system, with its worker
    processes) goes to CPU[out.name]."""
    import resource
    code = JOB.format(kw=repr(kw), cases=repr(cases), out=str(out), root=str(root))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    CPU[out.name] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if res.returncode != 0:
        raise SystemExit(f"FAIL: validate {kw} exited {res.returncode}:\n{res.stderr[-3000:]}")
    return wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", dest="cases", nargs="+", default=None, help="cases (default: all)")
    ap.add_argument("--workers", type=int, default=None,
                    help="worker processes of the current path (default: harness.validation.default_workers, one per core)")
    ap.add_argument("--dask", default=None, help="Dask scheduler address for the current path (tcp://host:port)")
    ap.add_argument("--repeat", type=int, default=3, help="driver timing: best of N (default 3)")
    ap.add_argument("--out", default=None, help="keep the outputs here (default: a temporary folder)")
    ap.add_argument("--baseline", default="merge-base", help="git revision of main's code to time as well "
                    "(default: the merge base of HEAD and main; 'none' to skip)")
    args = ap.parse_args()

    import os
    print(f"machine: {os.cpu_count()} cores, load average {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    numpy_us, fast_us, n = driver_per_step(args.cases, args.repeat)
    print(f"driver per step ({n} reference samples, best of {args.repeat}): numpy {numpy_us:.1f} us, "
          f"fast {fast_us:.1f} us -> {numpy_us / fast_us:.2f}x (outputs identical)")

    with tempfile.TemporaryDirectory() as tmp:
        base = Path(args.out) if args.out else Path(tmp)
        former = {"workers": 1, "replay": "fmpy", "fast_driver": False, "figures": "matplotlib"}
        current = {"workers": args.workers, "dask": args.dask}
        t_old = validate(former, args.cases, base / "former")
        t_new = validate(current, args.cases, base / "current")
        same = (base / "former" / "metrics.csv").read_bytes() == (base / "current" / "metrics.csv").read_bytes()
        s_old = (base / "former" / "report.html").stat().st_size
        s_new = (base / "current" / "report.html").stat().st_size
        print(f"validate (all modes, report included, fresh interpreter): former {t_old:.1f} s, current "
              f"{t_new:.1f} s -> {t_old / t_new:.2f}x wall; CPU time former {CPU['former']:.1f} s, current "
              f"{CPU['current']:.1f} s -> {CPU['former'] / CPU['current']:.2f}x")
        print(f"report.html: former {s_old / 1e6:.2f} MB, current {s_new / 1e6:.2f} MB; metrics.csv "
              f"{'identical' if same else 'DIFFERENT'}")
        if args.baseline != "none":
            t_main = validate({}, args.cases, base / "main", checkout(args.baseline, base / "main_code"))
            s_main = (base / "main" / "report.html").stat().st_size
            print(f"validate with main's code ({args.baseline}, its defaults): {t_main:.1f} s wall, CPU "
                  f"{CPU['main']:.1f} s -> current is {t_main / t_new:.2f}x faster (wall), "
                  f"{CPU['main'] / CPU['current']:.2f}x (CPU); its report.html {s_main / 1e6:.2f} MB")
        print(f"load average after: {', '.join(f'{x:.1f}' for x in os.getloadavg())} (the wall-time ratios depend "
              "on how many cores are free for the worker processes)")
        if not same:
            return 1
    return 0


def checkout(rev: str, target: Path) -> Path:
    """main's harness/ at `rev` in `target` (kernels copied from this checkout's harness/_lib)."""
    import shutil
    if rev == "merge-base":
        rev = subprocess.run(["git", "merge-base", "HEAD", "main"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout.strip()
    target.mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(["git", "archive", rev, "harness"], cwd=ROOT, capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(target)], input=archive, check=True)
    shutil.copytree(ROOT / "harness" / "_lib", target / "harness" / "_lib", dirs_exist_ok=True)
    return target


if __name__ == "__main__":
    sys.exit(main())
