"""Writes hairpin_circuit.csv: a closed test circuit with a 10 m-radius hairpin and fast sweepers.

    python harness/data/tracks/make_hairpin_circuit.py [OUT.csv]

The circuit is built from harness.manoeuvres segments (straights, clothoids, arcs; curvature positive
for a right-hand bend, the FMU's NED frame) and closed exactly by harness.manoeuvres.closed_circuit,
which adjusts the main straight (heading north) and the first back straight (heading east). It is
clockwise seen from above. The file uses the layout of public racing-circuit centrelines: a header
row `# x_m,y_m,w_tr_right_m,w_tr_left_m` with x east and y north (so harness.centerline.load_centerline
reads it with its default axes "x_east_y_north"), points every ~5 m (the length divided evenly),
the first point not repeated at the end, coordinates rounded to the millimetre. Widths are the
distances from the centreline to the track edge on the driver's right and left: 4.5 m right and
5.5 m left, except in the hairpin (right 4.0 m, the inside; left 7.0 m, the run-off outside).

CORNERS lists every corner; the tests compare the loaded curvature with these radii.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path as FilePath

import numpy as np

from harness import manoeuvres as mv

OUT = FilePath(__file__).resolve().parent / "hairpin_circuit.csv"
POINT_SPACING = 5.0  # m, target distance between rows

# (name, radius [m] (+ right), turning angle [deg] (+ right), clothoid length [m] at each end)
# before it: the straight of BEFORE (m, 0 = none)
CORNERS = (
    ("T1 fast right", 150.0, 90.0, 40.0),
    ("T2 fast right sweeper", 250.0, 40.0, 40.0),
    ("T3 left", -60.0, -50.0, 25.0),
    ("T4 right", 45.0, 100.0, 20.0),
    ("T5 hairpin", 10.0, 180.0, 8.0),
    ("T6 left", -35.0, -90.0, 15.0),
    ("T7 left", -70.0, -90.0, 25.0),
    ("T8 right", 50.0, 90.0, 20.0),
    ("T9 last right", 80.0, None, 30.0),  # angle closes the heading
)
BEFORE = (None, None, 60.0, 0.0, 150.0, 60.0, 290.0, 80.0, 40.0)  # T1: main straight, T2: east straight
HAIRPIN = "T5 hairpin"
WIDTH_RIGHT, WIDTH_LEFT = 4.5, 5.5
HAIRPIN_WIDTH_RIGHT, HAIRPIN_WIDTH_LEFT = 4.0, 7.0


def corner(radius: float, angle_deg: float, clothoid_length: float) -> list[mv.Segment]:
    """Clothoid in, arc, clothoid out: the whole corner turns by angle_deg."""
    k = 1.0 / radius
    arc_length = abs(math.radians(angle_deg) * radius) - clothoid_length  # each clothoid turns k lc / 2
    if arc_length <= 1.0:
        raise ValueError(f"corner R {radius} of {angle_deg} deg is too short for {clothoid_length} m clothoids")
    return [mv.clothoid(clothoid_length, 0.0, k), mv.Segment(arc_length, k, k), mv.clothoid(clothoid_length, k, 0.0)]


    """Clothoid in, arc, clothoid out: the whole corner turns by angle_deg."""
    k = 1.0 / radius
    arc_length = abs(math.radians(angle_deg) * radius) - clothoid_length  # each clothoid turns k lc / 2
    if arc_length <= 1.0:
        raise ValueError(f"corner R {radius} of {angle_deg} deg is too short for {clothoid_length} m clothoids")
    return [mv.clothoid(clothoid_length, 0.0, k), mv.Segment(arc_length, k, k), mv.clothoid(clothoid_length, k, 0.0)]


def _layout(l_main: float, l_east: float):
    """(name, straight before, radius, angle, clothoid length) of every corner; the last angle closes."""
    lengths = (l_main, l_east) + BEFORE[2:]
    turned, out = 0.0, []
    for (name, radius, angle, lc), before in zip(CORNERS, lengths):
        if angle is None:
            angle = 360.0 - turned
        turned += angle
        out.append((name, before or 0.0, radius, angle, lc))
    return out


def _segments(l_main: float, l_east: float) -> list[mv.Segment]:
    segs: list[mv.Segment] = []
    for _, before, radius, angle, lc in _layout(l_main, l_east):
        if before > 0:
            segs.append(mv.straight(before))
        segs += corner(radius, angle, lc)
    return segs


def circuit() -> tuple[mv.RoadPath, list[tuple[str, float, float, float]]]:
    """The closed path (ds 0.1 m) and the station range of every corner's arc: (name, s0, s1, radius)."""
    path, l_main, l_east = mv.closed_circuit(_segments, "hairpin circuit")
    arcs, s = [], 0.0
    for name, before, radius, angle, lc in _layout(l_main, l_east):
        s += before
        arc_length = abs(math.radians(angle) * radius) - lc
        arcs.append((name, s + lc, s + lc + arc_length, radius))
        s += 2 * lc + arc_length
    return path, arcs


def widths(arcs, stations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Right and left widths at the stations: the hairpin's widths from 25 m before its arc to 25 m
    after it, blended linearly over 20 m into the others."""
    _, s0, s1, _ = next(a for a in arcs if a[0] == HAIRPIN)
    blend = np.clip(np.minimum(stations - (s0 - 45.0), (s1 + 45.0) - stations) / 20.0, 0.0, 1.0)
    w_right = WIDTH_RIGHT + (HAIRPIN_WIDTH_RIGHT - WIDTH_RIGHT) * blend
    w_left = WIDTH_LEFT + (HAIRPIN_WIDTH_LEFT - WIDTH_LEFT) * blend
    return w_right, w_left


def write(out: FilePath = OUT) -> FilePath:
    path, arcs = circuit()
    n = int(round(path.length / POINT_SPACING))
    st = np.arange(n) * (path.length / n)  # the closing point (station = length) is not repeated
    x_north, y_east = path.position_at(st)
    w_right, w_left = widths(arcs, st)
    lines = ["# x_m,y_m,w_tr_right_m,w_tr_left_m"]
    lines += [f"{e:.3f},{nn:.3f},{wr:.3f},{wl:.3f}" for e, nn, wr, wl in zip(y_east, x_north, w_right, w_left)]
    out.write_text("\n".join(lines) + "\n")
    return out


if __name__ == "__main__":
    target = FilePath(sys.argv[1]) if len(sys.argv) > 1 else OUT
    write(target)
    path, arcs = circuit()
    print(f"{target}: {path.length:.1f} m, {int(round(path.length / POINT_SPACING))} points")
    for name, s0, s1, r in arcs:
        print(f"  {name:24s} R {r:+7.1f} m  arc stations {s0:8.1f} - {s1:8.1f} m")
