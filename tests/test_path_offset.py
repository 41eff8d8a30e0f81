"""The path error's projection (harness.metrics.lateral_offset_from_path) on a path driven several
times over: it must follow the station, never jump to another lap."""
from __future__ import annotations

import numpy as np

from harness.metrics import lateral_offset_from_path


def _spiral(radius0: float, growth_per_lap: float, laps: float, step: float, offset: float = 0.0):
    """A right-hand (clockwise seen from above, NED) slowly widening circle sampled every `step` metres;
    `offset` moves every point outwards (to the left of travel)."""
    theta = np.arange(0.0, 2 * np.pi * laps, step / radius0)
    r = radius0 + growth_per_lap * theta / (2 * np.pi) + offset
    return r * np.cos(theta), r * np.sin(theta)


def test_projection_follows_the_station_over_laps():
    # three laps whose radius grows 0.5 m per lap; the car drives 0.4 m outside, i.e. closer to the next
    # lap of the reference than to its own: a nearest-point projection of the whole path matches it there
    px, py = _spiral(60.0, 0.5, 3.0, 1.0)
    qx, qy = _spiral(60.0, 0.5, 3.0, 1.0, offset=0.4)
    e = lateral_offset_from_path(px, py, qx, qy, follow=True)
    assert np.allclose(e, -0.4, atol=0.01), (e.min(), e.max())  # left of travel: negative
    assert np.max(np.abs(np.diff(e))) < 0.01  # no jump anywhere
    global_nearest = lateral_offset_from_path(px, py, qx, qy, follow=False)
    assert np.max(np.abs(global_nearest + 0.4)) > 0.2  # what the lap-jumping projection reported


def test_points_beyond_the_reference_end_fall_back_to_the_nearest_lap():
    # the car runs 30 m further than the reference's last sample, on the same circle 0.3 m inside
    px, py = _spiral(60.0, 0.0, 2.0, 1.0)
    theta = np.arange(0.0, 2 * 2 * np.pi + 30.0 / 60.0, 1.0 / 60.0)
    qx, qy = 59.7 * np.cos(theta), 59.7 * np.sin(theta)
    e = lateral_offset_from_path(px, py, qx, qy, follow=True)
    # right of travel (inside): positive; within 1 m past the end the end tangent's extension is used,
    # which leaves the circle by up to (1 m)^2 / (2 R) plus the chord's sagitta
    assert np.allclose(e, 0.3, atol=0.02), (e.min(), e.max())
    assert np.allclose(e[-25:], 0.3, atol=0.002)  # the last 25 m, well past the end: on the earlier lap


def test_straight_path_sign_and_ends():
    px, py = np.linspace(0.0, 100.0, 101), np.zeros(101)   # heading north
    qx, qy = np.linspace(-5.0, 105.0, 56), np.full(56, 1.5)  # east of it: right of travel
    e = lateral_offset_from_path(px, py, qx, qy, follow=True)
    assert np.allclose(e, 1.5)
