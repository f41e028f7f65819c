"""Object-height adaptation: keep the object's true size and motion unless contacts are out of reach.

``object_reach = "preserve"`` keeps the captured object trajectory exactly.
``"adapt"`` (default) keeps it too when the contacts are reachable (factor 1);
otherwise it scales the object's height ABOVE ITS RESTING HEIGHT by one factor
per clip, ``z' = z_rest + f (z - z_rest)``, where ``z_rest(t)`` is the height at
which the object, at its orientation in frame ``t``, would touch the floor.
Horizontal motion and orientation are never changed. The factor is the one
closest to 1 (the least change) whose retargeting keeps the contacts with the
feet on the floor, found by bisection on a score the caller defines
(``retarget.retarget``: the smaller of the contact preservation and the
fraction of held stance feet on the floor while a hand is on the object; an
object carried at a person's height above the G1's shoulders otherwise lifts
the robot onto straight legs with the soles off the floor).

Heights in metres, world z up; poses (T, 7) pos + wxyz of the object frame.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from models.objects import ObjectModel

__all__ = ["ReachSearch", "rest_heights", "scale_object_height", "search_height_factor"]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]


def rest_heights(pose: F64, obj: ObjectModel) -> F64:
    """Height (T,) of the object frame when resting on the floor at each frame's orientation."""
    return np.array([-obj.lowest_z(q) for q in np.asarray(pose)[:, 3:]])


def scale_object_height(pose: F64, factor: float, obj: ObjectModel) -> F64:
    """The object trajectory with its height above rest scaled by ``factor`` (module docstring)."""
    out = np.array(pose, dtype=np.float64, copy=True)
    if factor == 1.0:
        return out
    z0 = rest_heights(out, obj)
    out[:, 2] = z0 + factor * (out[:, 2] - z0)
    return out


@dataclass
class ReachSearch:
    """Outcome of the factor search: chosen ``factor``, its ``score`` and every ``(factor, score)`` tried."""

    factor: float
    score: float
    tried: list[tuple[float, float]] = field(default_factory=list)
    restored: bool = True


def search_height_factor(score: Callable[[float], float], threshold: float, *, min_factor: float = 0.5,
                         steps: int = 5) -> ReachSearch:
    """Largest factor in ``[min_factor, 1]`` with ``score(factor) >= threshold`` (bisection).

    ``score`` is evaluated at 1 first; if that already meets the threshold the
    result is 1 (the object is untouched). If even ``min_factor`` falls short,
    the factor with the best score is returned with ``restored=False``.
    """
    tried: list[tuple[float, float]] = []

    def ev(f: float) -> float:
        s = float(score(f))
        tried.append((f, s))
        log.info("object height factor %.3f: reach score %.3f", f, s)
        return s

    s1 = ev(1.0)
    if s1 >= threshold:
        return ReachSearch(1.0, s1, tried)
    s_lo = ev(min_factor)
    if s_lo < threshold:
        f, s = max(tried, key=lambda x: x[1])
        log.info("object height factor: even %.2f reaches only %.3f (< %.2f); using %.3f",
                    min_factor, s_lo, threshold, f)
        return ReachSearch(f, s, tried, restored=False)
    lo, hi, best = min_factor, 1.0, (min_factor, s_lo)
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        s = ev(mid)
        if s >= threshold:
            lo, best = mid, (mid, s)
        else:
            hi = mid
    return ReachSearch(best[0], best[1], tried)
