"""Per-clip retargeting settings (:func:`retarget.retarget.retarget`; the stage's params map onto them)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from retarget.solver import SolverConfig
from retarget.stance import StanceConfig
from retarget.table import DEFAULT_TABLE
from retarget.targets import Scaling

__all__ = ["RetargetConfig"]


@dataclass(frozen=True)
class RetargetConfig:
    """Per-clip retargeting settings (the stage's params map onto these).

    Attributes:
        scaling: ``ground_contact`` (pelvis height from the feet on the floor) or
            ``height_table`` (GMR per-segment scaling by subject height).
        object_reach: ``adapt`` (default) or ``preserve`` the object's height.
        reach_threshold: the ``adapt`` search's score (the smaller of the contact preservation and the
            fraction of held stance feet on the floor while a hand is on the object) must reach this.
        ground_tol_m: a held stance foot's sole within this of the floor is on it (m).
        reach_min_factor: smallest height factor the search may use.
        reach_steps: bisection steps of the search.
        palm_standoff_m: palm target distance outside the object surface.
        face_inset_m: palm targets stay this far inside a box face's edges.
        approach_frames: lead-in frames before each contact onset (palm guided in along the normal).
        approach_m: lead-in start distance outside the surface target.
        solver: per-frame solve settings (its ``root_height`` follows ``scaling``).
        stance: human stance detection.
        table: retargeting table file.
        single_thread: limit BLAS to one thread while solving (``fps`` is per core).
    """

    scaling: Scaling = "ground_contact"
    object_reach: Literal["adapt", "preserve"] = "adapt"
    reach_threshold: float = 0.9
    ground_tol_m: float = 0.005
    reach_min_factor: float = 0.5
    reach_steps: int = 5
    palm_standoff_m: float = 0.012
    face_inset_m: float = 0.03
    approach_frames: int = 16
    approach_m: float = 0.10
    solver: SolverConfig = field(default_factory=SolverConfig)
    stance: StanceConfig = field(default_factory=StanceConfig)
    table: Path = DEFAULT_TABLE
    single_thread: bool = True
