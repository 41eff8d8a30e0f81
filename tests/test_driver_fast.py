"""The driver's fast path (scalar look-ups, the C window search) gives the numpy path's results bit for bit."""
from __future__ import annotations

import numpy as np
import pytest

from harness import driver as dm
from harness import manoeuvres
from harness.scalar_lookup import Table1D


@pytest.mark.parametrize("name", ["handling_track", "dlc_080", "circle_r60"])
def test_projection_equals_the_numpy_projection(name):
    path = manoeuvres.get_manoeuvre(name).path
    rng = np.random.default_rng(7)
    L = path.length
    for _ in range(1500):
        # near the start and the end (windows that wrap or are clipped) and anywhere, also beyond the ends
        s = float(rng.choice([rng.uniform(-30, 30), rng.uniform(L - 30, L + 30), rng.uniform(0, L)]))
        x, y = (float(v) for v in path.position_at(s % L if path.closed else s))
        x, y = x + rng.normal(0, 2), y + rng.normal(0, 2)
        hint = s + rng.normal(0, 3)
        assert path.project(x, y, hint) == path.project_numpy(x, y, hint)
        assert path.heading_at1(hint) == float(path.heading_at(hint))
        assert path.curvature_at1(hint) == float(path.curvature_at(hint))


def test_table_equals_np_interp_at_and_between_the_knots():
    xp = np.cumsum(np.random.default_rng(3).uniform(0.01, 1.0, 200))
    fp = np.sin(xp) * 1e3
    tab = Table1D(xp, fp)
    qs = np.concatenate([xp, (xp[1:] + xp[:-1]) / 2, [xp[0] - 1, xp[-1] + 1, np.nan],
                         np.random.default_rng(4).uniform(xp[0] - 1, xp[-1] + 1, 3000)])
    got = np.array([tab(float(q)) for q in qs])
    assert np.array_equal(np.array([tab.at(float(q))[0] for q in qs]), got, equal_nan=True)
    want = np.interp(qs, xp, fp)
    assert np.array_equal(got, want, equal_nan=True)


def test_driver_demands_are_identical():
    man = manoeuvres.get_manoeuvre("dlc_080")
    fast, slow = dm.driver_for(man), dm.driver_for(man)
    slow.fast = False
    x, y = (float(v) for v in man.path.position_at(man.s_start))
    rng = np.random.default_rng(5)
    for k in range(400):
        t = 0.01 * k
        s = man.s_start + 22.0 * t
        x, y = (float(v) for v in man.path.position_at(s))
        x, y, psi, v = x + rng.normal(0, 0.3), y + rng.normal(0, 0.3), rng.normal(0, 0.05), 22.0 + rng.normal(0, 0.5)
        a = (fast.steering_demand(t, x, y, psi, v, 0.01), fast.acceleration_demand(t, fast.station, v))
        b = (slow.steering_demand(t, x, y, psi, v, 0.01), slow.acceleration_demand(t, slow.station, v))
        assert a == b and fast.station == slow.station and fast.lateral_offset == slow.lateral_offset
        assert fast.steering_rate(a[0], 0.01) == slow.steering_rate(b[0], 0.01)
