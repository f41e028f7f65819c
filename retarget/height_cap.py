"""The pelvis height cap: the highest pelvis the IK may use, reached gradually from the first frame.

A subject standing tall or walking with a bent torso puts the scaled pelvis
above the G1's straight-leg height (~0.79 m over the floor): the IK then
meets the pelvis target with straight legs and lets the stance soles float up
to 2 cm above the floor, a stance no simulation can stand on. The cap bounds
the pelvis height (a hard bound on the root's world-z step in the QP). The
walk-up ends in the first frame (the seam) and leaves it with its velocity, so
the bound stays at the first frame's solved pelvis height ``z_0`` for
``delay_s`` and then comes down to ``height_m`` along a smoothstep of
``ramp_s``::

    u = clip((t - delay_s) / ramp_s, 0, 1)
    z_max(t) = max(height_m, z_0 - (z_0 - height_m) * u^2 (3 - 2u))

with ``t`` seconds since the first frame: the seam frame and its velocity are
those of the uncapped reference unless its pelvis rises above ``z_0`` within
``delay_s``. World frame z up, metres above the floor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["PelvisCap"]


@dataclass(frozen=True)
class PelvisCap:
    """``height_m``: the cap (m above the floor); ``delay_s``: how long the bound stays at the first frame's
    pelvis height (s); ``ramp_s``: how long it takes from there down to the cap (s)."""

    height_m: float
    delay_s: float
    ramp_s: float

    def limits(self, z0: float, t_s: NDArray[np.float64]) -> NDArray[np.float64]:
        """Upper bound on the pelvis height (m) at times ``t_s`` (s since the first frame), given the first
        frame's pelvis height ``z0`` (m)."""
        u = np.clip((np.asarray(t_s, dtype=np.float64) - self.delay_s) / self.ramp_s, 0.0, 1.0)
        return np.maximum(self.height_m, z0 - (z0 - self.height_m) * u * u * (3.0 - 2.0 * u))
