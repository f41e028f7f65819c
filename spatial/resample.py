"""Resampling uniformly sampled time series to another frame rate.

A series of ``n`` frames at ``src_fps`` spans ``(n - 1) / src_fps`` seconds;
the resampled one has frames at ``k / dst_fps`` for every ``k`` with
``k / dst_fps <= (n - 1) / src_fps`` (frame 0 is kept, the tail shorter than
one output period is dropped). Positions are interpolated linearly,
rotations by slerp of (w, x, y, z) quaternions (shortest arc), discrete
labels take the nearest source frame.

`ResampleGrid.warped` plays each source segment at its own fraction
``tempo`` of the source's speed (a time warp: one output second covers
``tempo`` source seconds there), `ResampleGrid.slowed` one tempo from a source
frame on; ``rate`` holds that factor per output frame, so a derivative of the
interpolant is the source slope times ``rate``.

Example:
    >>> import numpy as np
    >>> g = ResampleGrid.between(5, 60.0, 30.0)
    >>> g.n, g.lerp(np.arange(5.0)).tolist()
    (3, [0.0, 2.0, 4.0])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from spatial.transforms import quat_from_axis_angle, quat_slerp, quat_to_axis_angle

__all__ = ["ResampleGrid"]


@dataclass(frozen=True)
class ResampleGrid:
    """Where each output frame falls between two source frames.

    Attributes:
        i0: ``(m,)`` index of the source frame at or before each output frame.
        alpha: ``(m,)`` fraction in ``[0, 1]`` of the way to frame ``i0 + 1``.
        src_fps: source rate (Hz).
        dst_fps: output rate (Hz).
        rate: ``(m,)`` source seconds per output second at each output frame (1 without a time warp), or
            ``None`` for 1 everywhere.
    """

    i0: NDArray[np.int64]
    alpha: NDArray[np.float64]
    src_fps: float
    dst_fps: float
    rate: NDArray[np.float64] | None = None

    @classmethod
    def between(cls, n: int, src_fps: float, dst_fps: float) -> ResampleGrid:
        """The grid taking ``n`` frames at ``src_fps`` to ``dst_fps`` (``n >= 2``)."""
        return cls.warped(n, src_fps, dst_fps, np.ones(max(n - 1, 0)))

    @classmethod
    def slowed(cls, n: int, src_fps: float, dst_fps: float, from_frame: int, tempo: float) -> ResampleGrid:
        """The grid taking ``n`` frames at ``src_fps`` to ``dst_fps``, at the source's speed up to source
        frame ``from_frame`` and at ``tempo`` (0 < tempo <= 1) times it after: the part after
        ``from_frame`` lasts ``1 / tempo`` times longer. Output frames stay ``1 / dst_fps`` apart."""
        if not 0 <= from_frame <= n - 1:
            raise ValueError(f"from_frame must be a frame index in [0, {n - 1}], got {from_frame}")
        if not 0.0 < tempo <= 1.0:
            raise ValueError(f"tempo must be in (0, 1], got {tempo}")
        return cls.warped(n, src_fps, dst_fps, np.where(np.arange(max(n - 1, 0)) >= from_frame, tempo, 1.0))

    @classmethod
    def warped(cls, n: int, src_fps: float, dst_fps: float, tempo: np.ndarray) -> ResampleGrid:
        """The grid taking ``n`` frames at ``src_fps`` to ``dst_fps`` with source segment ``k`` (frame ``k``
        to ``k + 1``) played at ``tempo[k]`` (0 < tempo <= 1) times the source's speed: it lasts
        ``1 / (tempo[k] src_fps)`` output seconds. Output frames stay ``1 / dst_fps`` apart; an output
        frame on a segment boundary takes the speed of the segment it starts."""
        if n < 2:
            raise ValueError(f"need at least 2 frames to resample, got {n}")
        if not (src_fps > 0 and dst_fps > 0):
            raise ValueError(f"frame rates must be positive, got {src_fps} and {dst_fps}")
        tempo = np.asarray(tempo, dtype=np.float64)
        if tempo.shape != (n - 1,):
            raise ValueError(f"tempo must have one value per source segment ({n - 1}), got shape {tempo.shape}")
        if not np.all((tempo > 0.0) & (tempo <= 1.0)):
            raise ValueError(f"tempo must be in (0, 1], got values in [{tempo.min()}, {tempo.max()}]")
        seg = 1.0 / (src_fps * tempo)  # output seconds per source segment
        t_src = np.r_[0.0, np.cumsum(seg)]  # output time of every source frame
        m = int(np.floor(t_src[-1] * dst_fps + 1e-9)) + 1
        t = np.arange(m) / dst_fps
        k = np.clip(np.searchsorted(t_src, t + 1e-12, side="right") - 1, 0, n - 2)
        u = k + (t - t_src[k]) / seg[k]  # fractional source frame
        i0 = np.minimum(np.floor(u + 1e-9).astype(np.int64), n - 2)
        alpha = np.clip(u - i0, 0.0, 1.0)
        alpha[np.abs(alpha) < 1e-9] = 0.0
        rate = None if np.all(tempo == 1.0) else tempo[k]
        return cls(i0, alpha, float(src_fps), float(dst_fps), rate)

    def speed(self) -> NDArray[np.float64]:
        """``(m,)`` source seconds per output second at each output frame (`rate`, ones without a warp)."""
        return np.ones(self.n) if self.rate is None else self.rate

    @property
    def n(self) -> int:
        """Number of output frames."""
        return int(self.i0.shape[0])

    def _w(self, x: np.ndarray) -> np.ndarray:
        return self.alpha.reshape((-1,) + (1,) * (x.ndim - 1))

    def lerp(self, x: np.ndarray) -> np.ndarray:
        """Linear interpolation of ``x (n, ...)`` (positions, scalars)."""
        x = np.asarray(x, dtype=np.float64)
        w = self._w(x)
        return (1.0 - w) * x[self.i0] + w * x[self.i0 + 1]

    def slerp(self, q: np.ndarray) -> np.ndarray:
        """Slerp of unit (w, x, y, z) quaternions ``q (n, ..., 4)``."""
        q = np.asarray(q, dtype=np.float64)
        t = np.broadcast_to(self.alpha.reshape((-1,) + (1,) * (q.ndim - 2)), q[self.i0].shape[:-1])
        return quat_slerp(q[self.i0], q[self.i0 + 1], t)

    def slerp_axis_angle(self, rotvec: np.ndarray) -> np.ndarray:
        """Slerp of rotation vectors ``(n, ..., 3)`` (rad); returns rotation vectors."""
        return quat_to_axis_angle(self.slerp(quat_from_axis_angle(np.asarray(rotvec, dtype=np.float64))))

    def nearest(self, x: np.ndarray) -> np.ndarray:
        """Nearest source frame (ties to the earlier one) of ``x (n, ...)``; keeps the dtype."""
        x = np.asarray(x)
        return x[self.i0 + (self.alpha > 0.5)]
