"""Stage ``annotate`` (per reference): 50 Hz reference with body poses, velocities and contact labels.

Input: one ``approach`` artifact (`schemas.approach.Approach`: prefix + interaction, source fps). The method
is `annotate.build_reference` (resampling with exact interpolant velocities,
shared FK, per-link contact labels ``c in {-1, 0, 1}``); the output is a
`schemas.Reference`. Metrics: label statistics.
"""

from __future__ import annotations

import logging

import numpy as np
from pydantic import Field, model_validator

from annotate import build_reference
from models import objects
from motion.contact import ContactThresholds
from motion.split import split_of
from pipeline.stage import Inputs, Metrics, StageError, StageParams
from pipeline.store import ArtifactWriter
from schemas import SchemaError
from schemas.approach import Approach
from schemas.reference import Reference

__all__ = ["HEADLINE", "SCHEMA", "Params", "run"]

log = logging.getLogger(__name__)

SCHEMA = Reference.SCHEMA
HEADLINE = ("duration_s", "label_contact_frac", "left_hand_contact_frac", "right_hand_contact_frac")


class Params(StageParams):
    fps: float = Field(50.0, gt=0, description="output (control) rate, Hz")
    delta_contact_m: float = Field(0.02, gt=0, description="label 1 at or below this distance (m)")
    delta_far_m: float = Field(0.10, gt=0, description="label -1 above this distance (m)")
    test_clips: list[str] = Field(["sub10_largebox_049"], description="globs of clip ids in the test split")
    interaction_tempo: float = Field(1.0, gt=0, le=1, description="the captured interaction (from the seam on) "
                                     "played at this fraction of its captured speed; the walk-up and a re-made "
                                     "carry walk keep their timing")
    carry_ramp_s: float = Field(0.8, ge=0, description="a re-made carry walk's first and last seconds (in double "
                                "support) that ramp from interaction_tempo to its own pace (continuous velocity)")

    @model_validator(mode="after")
    def _order(self):
        if self.delta_far_m <= self.delta_contact_m:
            raise ValueError("delta_far_m must exceed delta_contact_m")
        return self


def run(inputs: Inputs, params: Params, out: ArtifactWriter) -> Metrics:
    unit = inputs.unit.name
    try:
        walk = Approach.read(inputs.one("approach"))
    except SchemaError as e:
        raise StageError(f"{unit}: approach artifact: {e}") from e
    obj_name = str(walk.object)
    if obj_name not in objects.names():
        raise StageError(f"{unit}: object {obj_name!r} is not in the object library")
    split = split_of(inputs.unit.clip, params.test_clips)
    ref = build_reference(walk.qpos, walk.finger_qpos, walk.object_pose, np.asarray(walk.phase), float(walk.fps),
                          params.fps, obj_name, inputs.unit.clip, split,
                          ContactThresholds(params.delta_contact_m, params.delta_far_m), backend=walk.backend,
                          tempo=params.interaction_tempo, carry_ramp_s=params.carry_ramp_s)
    ref.write(out)
    if walk.split not in (None, split):
        log.warning("%s: approach split %r differs from annotate's %r (test_clips differ)", unit, walk.split, split)
    lab, hand, ph, t = ref.contact_label, ref.hand_expected_contact, ref.phase, ref.frames
    seam_out = ref.seam_index
    inter = ph >= 1
    metrics: Metrics = {
        "frames": int(t), "duration_s": float((t - 1) / params.fps), "seam_index": seam_out,
        "label_contact_frac": float((lab == 1).mean()), "label_ambiguous_frac": float((lab == 0).mean()),
        "label_far_frac": float((lab == -1).mean()),
        "left_hand_contact_frac": float(hand[inter, 0].mean()) if inter.any() else 0.0,
        "right_hand_contact_frac": float(hand[inter, 1].mean()) if inter.any() else 0.0,
        "prefix_contact_frames": int((lab[~inter] == 1).any(axis=1).sum()),
    }
    log.info("%s: %s", unit, metrics)
    return metrics
