"""How well the centreline loader's smoothing recovers a known curvature (a study, not a test).

    .venv/bin/python benchmarks/centerline_smoothing.py [--seed 7]

Takes the hairpin circuit (harness/data/tracks/hairpin_circuit.csv, generated from known segments by
make_hairpin_circuit.py), adds independent Gaussian noise of 0 to 20 cm to each coordinate of its
points, loads each noisy file with harness.centerline.load_centerline and prints, per noise level:
the noise estimate of smoothing="auto", and the RMS error of the loaded curvature against the
generating path's, for "auto", for interpolation (smoothing=0) and for the best of 26 fixed
smoothing values (0 and 2 mm to 40 cm, geometric).
"""
from __future__ import annotations

import argparse
import importlib.util
import tempfile
from pathlib import Path

import numpy as np

from harness.centerline import load_centerline

TRACKS = Path(__file__).resolve().parent.parent / "harness" / "data" / "tracks"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    spec = importlib.util.spec_from_file_location("make_hairpin_circuit", TRACKS / "make_hairpin_circuit.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    true, _ = mod.circuit()
    data = np.loadtxt(TRACKS / "hairpin_circuit.csv", delimiter=",", comments="#")
    rng = np.random.default_rng(args.seed)

    def kappa_rms_error(track) -> float:
        p = track.path
        e = p.kappa - true.curvature_at(p.s * true.length / p.length)
        return float(np.sqrt(np.mean(e**2)))

    print("noise [m]  estimate [m]  kappa RMS error [1/m]: auto   interpolation  best fixed (at [m])")
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "noisy.csv"
        for noise in (0.0, 0.01, 0.02, 0.05, 0.1, 0.2):
            d = data.copy()
            if noise:
                d[:, :2] += rng.normal(0.0, noise, d[:, :2].shape)
            np.savetxt(f, d, delimiter=",", fmt="%.4f", header="x_m,y_m,w_tr_right_m,w_tr_left_m")
            auto = load_centerline(f)
            e_auto, e_zero = kappa_rms_error(auto), kappa_rms_error(load_centerline(f, smoothing=0.0))
            best = min((kappa_rms_error(load_centerline(f, smoothing=float(s))), float(s))
                       for s in np.r_[0.0, np.geomspace(0.002, 0.4, 25)])
            print(f"{noise:9.3f}  {auto.report.noise_estimate_m:12.4f}  {e_auto:27.5f}  {e_zero:13.5f}  "
                  f"{best[0]:10.5f} ({best[1]:.3f})")


if __name__ == "__main__":
    main()
