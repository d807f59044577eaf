"""Thinning long plot lines (LTTB): shape, breaks and the no-jump rule."""
from __future__ import annotations

import numpy as np
import pytest

from addon.report.thin import lttb, thin_lines, unbroken


def _runs(x, y, keep=None):
    """``(first x, last x)`` of every unbroken run of the points ``keep`` (default all)."""
    keep = np.arange(len(y)) if keep is None else keep
    return [(x[keep][a], x[keep][b - 1]) for a, b in unbroken(y[keep], 180.0)]


def test_short_lines_are_kept_whole():
    y = np.random.default_rng(0).normal(size=(3, 50))
    keep = thin_lines(np.arange(50), y, 50, max_jump=180.0)
    assert all(np.array_equal(k, np.arange(50)) for k in keep)


def test_lttb_keeps_ends_peaks_and_shape():
    x = np.arange(400.0)
    smooth = np.sin(x / 400 * 2 * np.pi) * 20
    spiky = smooth.copy()
    spiky[123] = 90.0  # one spike
    idx = lttb(x, np.stack([smooth, spiky]), 30)
    assert idx.shape == (2, 30)
    for row in idx:
        assert row[0] == 0 and row[-1] == 399 and np.all(np.diff(row) > 0)
    assert 123 in idx[1]
    # the smooth line drawn through 30 of its 400 points stays within half a degree of it
    k = idx[0]
    assert np.abs(np.interp(x, x[k], smooth[k]) - smooth).max() < 0.5
    assert smooth[k].max() > 19.9 and smooth[k].min() < -19.9
    with pytest.raises(ValueError):
        lttb(x, smooth[None], 400)


def test_thinning_adds_no_jump():
    """A steep continuous ramp (9 degrees a frame, 3600 in all): 10 kept points would step
    400 degrees; points are put back until no step exceeds 180."""
    x = np.arange(400.0)
    y = np.linspace(0.0, 3600.0, 400)
    keep = thin_lines(x, y[None], 10, max_jump=180.0)[0]
    steps = np.abs(np.diff(y[keep]))
    assert steps.max() <= 180.0 and len(keep) > 10
    assert keep[0] == 0 and keep[-1] == 399
    assert len(_runs(x, y, keep)) == 1


def test_breaks_stay_where_they_were():
    x = np.arange(300.0)
    y = 30 * np.sin(x / 20)
    y[100:] += 300.0  # a jump of 300 degrees between frames 99 and 100
    y[200] = np.nan  # a gap
    full = _runs(x, y)
    assert full == [(0.0, 99.0), (100.0, 199.0), (201.0, 299.0)]
    keep = thin_lines(x, y[None], 40, max_jump=180.0)[0]
    assert len(keep) < 80
    assert _runs(x, y, keep) == full
    assert {99, 100, 200, 201, 199} <= set(keep.tolist())
