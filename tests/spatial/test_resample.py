"""`ResampleGrid`: uniform resampling and the slowed (time-warped) grid."""

from __future__ import annotations

import numpy as np
import pytest

from spatial.resample import ResampleGrid


def test_slowed_grid_plays_the_tail_at_the_tempo():
    # 31 frames at 30 Hz (1 s), slowed to a third from frame 15 (0.5 s): 0.5 s + 1.5 s at 60 Hz
    g = ResampleGrid.slowed(31, 30.0, 60.0, 15, 1.0 / 3.0)
    assert g.n == 121
    src_time = (g.i0 + g.alpha) / 30.0
    out_time = np.arange(g.n) / 60.0
    np.testing.assert_allclose(src_time[:31], out_time[:31], atol=1e-12)
    np.testing.assert_allclose(src_time[30:], 0.5 + (out_time[30:] - 0.5) / 3.0, atol=1e-12)
    np.testing.assert_array_equal(g.speed(), np.r_[np.ones(30), np.full(91, 1.0 / 3.0)])
    x = np.arange(31.0) ** 2
    np.testing.assert_allclose(g.lerp(x)[-1], 900.0)


def test_without_a_warp_it_is_the_uniform_grid():
    a, b = ResampleGrid.between(31, 30.0, 50.0), ResampleGrid.slowed(31, 30.0, 50.0, 12, 1.0)
    np.testing.assert_array_equal(a.i0, b.i0)
    np.testing.assert_allclose(a.alpha, b.alpha, atol=1e-12)
    assert a.rate is None and b.rate is None and np.all(a.speed() == 1.0)


@pytest.mark.parametrize("tempo, start, match", [(0.0, 3, "tempo"), (1.5, 3, "tempo"), (0.5, 40, "from_frame")])
def test_slowed_refuses_bad_arguments(tempo, start, match):
    with pytest.raises(ValueError, match=match):
        ResampleGrid.slowed(31, 30.0, 50.0, start, tempo)


def test_warped_grid_plays_each_segment_at_its_own_tempo():
    # 6 frames at 10 Hz; the segments last 0.1, 0.2, 0.2, 0.1 and 0.4 s: 1 s at 20 Hz
    g = ResampleGrid.warped(6, 10.0, 20.0, np.array([1.0, 0.5, 0.5, 1.0, 0.25]))
    assert g.n == 21
    src = g.i0 + g.alpha  # fractional source frame of every output frame
    t = np.arange(21) / 20.0
    want = np.interp(t, [0.0, 0.1, 0.3, 0.5, 0.6, 1.0], [0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    np.testing.assert_allclose(src, want, atol=1e-12)
    # a frame on a boundary takes the speed of the segment it starts; the last frame ends the last segment
    np.testing.assert_array_equal(g.speed(), [1, 1, *[.5] * 8, 1, 1, *[.25] * 9])
    np.testing.assert_allclose(g.lerp(np.arange(6.0) * 2.0), 2.0 * want, atol=1e-12)


def test_slowed_is_the_warp_with_one_tempo_from_a_frame_on():
    a = ResampleGrid.slowed(31, 30.0, 50.0, 12, 0.4)
    b = ResampleGrid.warped(31, 30.0, 50.0, np.where(np.arange(30) >= 12, 0.4, 1.0))
    np.testing.assert_array_equal(a.i0, b.i0)
    np.testing.assert_array_equal(a.alpha, b.alpha)
    np.testing.assert_array_equal(a.speed(), b.speed())


@pytest.mark.parametrize("tempo, match", [(np.ones(4), "one value per source segment"),
                                          (np.r_[np.ones(29), 0.0], "tempo must be in"),
                                          (np.r_[np.ones(29), 1.5], "tempo must be in")])
def test_warped_refuses_bad_tempi(tempo, match):
    with pytest.raises(ValueError, match=match):
        ResampleGrid.warped(31, 30.0, 50.0, tempo)
