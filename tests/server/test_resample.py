"""The stream resampler: 120 Hz frames → 10 Hz windows, gaps filled or refused, order kept."""

import numpy as np
import pytest

from server.resample import OrderError, Resampler


def _points(t):
    """A smooth motion of 3 points, exactly linear in t, so interpolation is exact."""
    return np.array([[t, 2 * t, 1.0], [0.5 - t, 0.0, t], [3 * t, -t, 0.2]])


def test_linear_motion_resamples_exactly_at_10_hz():
    r, out = Resampler(3), []
    for f in range(0, 241):
        out += r.push(f, f / 120, _points(f / 120))
    assert len(out) == 12  # samples at 0.0 … 2.0 s; windows from the 10th sample on
    w = out[-1]
    assert np.allclose(w.times, np.arange(11, 21) * 0.1)
    assert np.allclose(w.points, np.stack([_points(t) for t in w.times]), atol=1e-9)
    assert w.interpolated == 0 and not w.gap and w.frame == 240


def test_frames_off_the_10_hz_grid_are_interpolated():
    r, out = Resampler(3), []
    for f in range(0, 150):  # 90 Hz with jitter: never exactly on a 0.1 s sample
        t = f / 90 + 0.002 * np.sin(f)
        out += r.push(f, t, _points(t))
    assert out and np.allclose(
        out[-1].points, np.stack([_points(t) for t in out[-1].times]), atol=1e-9
    )


def test_a_short_gap_is_filled_and_counted_a_long_one_is_a_gap():
    r, out = Resampler(3, gap_max_s=0.25), []
    for f in range(0, 241):
        p = _points(f / 120)
        if 30 <= f <= 45:  # point 1 lost for 0.13 s
            p[1] = np.nan
        if f >= 160:  # point 2 lost for good from 1.33 s
            p[2] = np.nan
        out += r.push(f, f / 120, p)
    first = out[0]
    assert not first.gap and first.interpolated >= 1
    # At 0.3 s no later frame held point 1 yet: its last position (frame 29) is held.
    assert np.allclose(first.points[3, 1], _points(29 / 120)[1], atol=1e-9)
    assert np.allclose(first.points[3, 0], _points(0.3)[0], atol=1e-9)
    assert out[-1].gap  # by 2.0 s point 2 has been missing 0.67 s
    held = [w for w in out if not w.gap]
    assert held[-1].times[-1] <= 160 / 120 + 0.25 + 1e-9


def test_out_of_order_frames_are_refused():
    r = Resampler(3)
    r.push(5, 0.05, _points(0.05))
    with pytest.raises(OrderError, match="does not follow"):
        r.push(6, 0.05, _points(0.05))
    with pytest.raises(OrderError, match="frame id 4"):
        r.push(4, 0.06, _points(0.06))
    r.push(7, 0.07, _points(0.07))  # and the stream goes on


def test_a_pause_restarts_the_grid_without_a_flood():
    r, out = Resampler(3), []
    for f in range(0, 121):
        out += r.push(f, f / 120, _points(f / 120))
    assert len(out) == 2
    assert r.push(121, 10.0, _points(10.0)) == []  # 9 s later: the grid restarts here
    later = []
    for f in range(1, 109):
        later += r.push(121 + f, 10.0 + f / 120, _points(10.0 + f / 120))
    assert len(later) == 1 and not later[0].gap
    assert np.allclose(later[0].times, 10.0 + np.arange(10) * 0.1)
