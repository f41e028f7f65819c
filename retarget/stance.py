"""Human foot stance from toe motion, with hysteresis.

A foot enters stance when its toe joint moves at most ``speed_on`` metres per
frame horizontally while within ``height_on`` of its floor height, and leaves
it when the toe moves more than ``speed_off`` per frame or rises above
``height_off``. Stance runs shorter than ``min_frames`` are dropped. The floor
height of each toe is a low percentile of its height over the clip (the SMPL-H
toe joint sits a few cm above the sole). Frame-based (a 1 cm/frame
rule); positions in metres, world z up.

A stance foot is held flat on the floor where it landed. A person's heel
rises before the toe leaves the floor, so holding the foot down to the last
stance frame makes the IK sink the pelvis to meet the bending leg and then
snap foot and pelvis up when the hold ends (on a real walking clip: the ankle
12 cm and the pelvis 7 cm in one 30 fps frame). ``hold_weights`` therefore
lets the hold on the height and orientation go over the last
``release_frames`` frames of each stance run that ends before the clip does.
Touch-down is the mirror image: a foot that lands a little above the floor
would be pulled onto it in one frame, the pelvis with it (4 cm in one frame on
the same clip), so the hold is taken up over the first ``onset_frames`` frames
of a run that starts after the clip does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["StanceConfig", "detect_stance", "hold_weights", "runs"]


@dataclass(frozen=True)
class StanceConfig:
    speed_on: float = 0.010  # m/frame
    speed_off: float = 0.020  # m/frame
    height_on: float = 0.04  # m above the toe's floor height
    height_off: float = 0.08  # m
    floor_percentile: float = 5.0
    min_frames: int = 3
    release_frames: int = 6  # frames over which a stance foot's hold is let go before lift-off
    onset_frames: int = 4  # frames over which a stance foot's hold is taken up after touch-down


def runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Half-open ``[start, stop)`` index ranges where ``mask`` (T,) is True."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.diff(m.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def detect_stance(toe: NDArray[np.floating], cfg: StanceConfig = StanceConfig()) -> NDArray[np.bool_]:
    """Stance flags (T,) of one foot from its toe trajectory ``toe`` (T, 3)."""
    toe = np.asarray(toe, dtype=np.float64)
    T = toe.shape[0]
    speed = np.zeros(T)
    speed[1:] = np.linalg.norm(np.diff(toe[:, :2], axis=0), axis=1)
    if T > 1:
        speed[0] = speed[1]
    h = toe[:, 2] - np.percentile(toe[:, 2], cfg.floor_percentile)
    out = np.zeros(T, dtype=bool)
    on = False
    for t in range(T):
        if on:
            on = not (speed[t] > cfg.speed_off or h[t] > cfg.height_off)
        else:
            on = speed[t] <= cfg.speed_on and h[t] <= cfg.height_on
        out[t] = on
    for a, b in runs(out):
        if b - a < cfg.min_frames:
            out[a:b] = False
    return out


def hold_weights(stance: NDArray[np.bool_], release_frames: int, onset_frames: int = 0) -> NDArray[np.float64]:
    """How much of each stance foot's height and orientation hold applies, (T, F) in (0, 1].

    1 during stance, except over the last ``K = release_frames`` frames of a run that ends before the clip:
    ``w = s((stop - t) / (K + 1))`` with ``s(u) = u^2 (3 - 2u)``, so the last stance frame keeps
    ``s(1 / (K + 1))``; and over the first ``N = onset_frames`` frames of a run that starts after frame 0:
    ``w = s((t - start + 1) / (N + 1))`` (the smaller of the two where both apply). Frames outside stance
    get 1 (no hold is applied there)."""
    stance = np.asarray(stance, dtype=bool)
    w = np.ones(stance.shape)
    T = stance.shape[0]
    for f in range(stance.shape[1]):
        for a, b in runs(stance[:, f]):
            if release_frames > 0 and b < T:
                t = np.arange(max(a, b - release_frames), b)
                u = (b - t) / (release_frames + 1.0)
                w[t, f] = u * u * (3.0 - 2.0 * u)
            if onset_frames > 0 and a > 0:
                t = np.arange(a, min(b, a + onset_frames))
                u = (t - a + 1.0) / (onset_frames + 1.0)
                w[t, f] = np.minimum(w[t, f], u * u * (3.0 - 2.0 * u))
    return w
