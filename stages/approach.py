"""Stage ``approach`` (per clip x K start azimuths): a walk-up prefix ending exactly at the interaction.

Input: one trajectory artifact (`schemas.trajectory.BodyTrajectory`) of the
stage named by ``Params.source_stage`` (default ``refine_hands``; ``retarget``
has the same trajectory fields): ``qpos (T, 36)``, ``finger_qpos (T, 24)``,
``object_pose (T, 7)``, attrs ``fps``, ``object``.
Units: ``{clip}__az{k}``, ``k < K`` with K = ``k_test`` for clips matching
``test_clips`` (globs) and ``k_train`` otherwise; the azimuth index is hashed
into the content key.

Method (``walk``): seam frame in the first ``seam_window_s`` (0.5 s; both feet
down, calm, joints off their limits, stance at most 0.45 m wide),
the clip trimmed there; start ``k`` from stratified azimuths with a seeded
offset (seed from ``seed`` and the clip id), distance in
``[distance_min_m, distance_max_m]``, collision-free; the backend
(``lipm``: placo LIPM walk + whole-body IK) generates the prefix; the gates
(``walk.gates``) are measured on the MJCF. Up to ``max_retries`` retries:
smaller steps, then path jitter, then a new seed (new distance and offset).

Carry (``carry: walk``): the stretch where the object is held and the feet
step is re-made as the G1's own walk (`walk.carry`: placo's LIPM walk along
the captured route, the object carried upright before the chest by the
lift's grasp, or riding the torso as the lift ends with ``carry_posture:
held``; both seams exact); ``phase`` 2 marks its rows, attrs ``carry``
and ``carry_info`` hold its figures (the ZMP over the support, captured vs
re-made). Where the clip has no carry walk, the interaction stays as captured.

**Rejection**: a unit whose prefix fails the gates on every try is logged at
ERROR level and fails with a ``StageError`` that lists the failed gates and
their figures per try; it then has no artifact and downstream stages skip it
(the run reports it as a failed unit). A failing prefix is never stored.

Output (`schemas.approach.Approach`; world z up, metres, seconds, wxyz; fps of the source):

========================  ====================================================
``qpos (P+T', 36)``        prefix then interaction (from the seam frame on)
``finger_qpos (P+T', 24)`` fingers (static at the seam values in the prefix)
``object_pose (P+T', 7)``  object (static at its seam pose in the prefix)
``phase (P+T',)``          0 prefix, 1 interaction, 2 re-made carry walk
``footsteps (F, 4)``       x, y, yaw, side (0 left, 1 right)
``path (N, 2)``            planned path (xy)
``stance (P, 2)``          planned stance of the prefix (left, right)
``zmp (P, 2)``             planned ZMP of the prefix (xy)
========================  ====================================================

Attrs: ``seam_index`` (first interaction row = P), ``seam_source_index``
(seam frame in the source clip), backend name and version, split, azimuth,
distance, start, attempt, fps, joint names, object. Metrics: the gate figures
(``walk.GATE_KEYS``), ``passed``, ``path_length_m``, ``duration_s``,
``mean_speed_m_s``, ``generation_s``, ``retries``.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any, Literal

import numpy as np
from pydantic import Field

from models.robot import names
from motion.split import split_of
from pipeline.stage import Inputs, Metrics, StageError, StageParams, UnitPlan, UnitRejected
from pipeline.store import ArtifactWriter
from schemas import SchemaError
from schemas.approach import Approach
from schemas.refine_hands import RefinedHands
from schemas.retarget import Retargeted
from schemas.trajectory import BodyTrajectory
from walk import (
    GATE_KEYS,
    ApproachRequest,
    BackendUnavailable,
    GateConfig,
    Interaction,
    SeamConfig,
    StartConfig,
    failed_gates,
    get_backend,
    measure_prefix,
    object_footprint,
    select_seam,
    stratified_starts,
)
from walk.carry import CARRY_PHASE, CarryConfig, remake_carry
from walk.seam import stance_frame

__all__ = ["Params", "run", "units", "HEADLINE", "SCHEMA", "SOURCE_STAGE"]

log = logging.getLogger(__name__)

SOURCE_STAGE = "refine_hands"
SCHEMA = Approach.SCHEMA
HEADLINE = ("passed", "zmp_inside_frac", "stance_slip_mean_cm_s", "terminal_joint_err_deg", "retries")


class Params(StageParams):
    source_stage: str = Field(SOURCE_STAGE, description="upstream stage with the interaction trajectory")
    backend: str = Field("lipm", description="approach backend (walk registry): lipm, or one a plugin package adds")
    k_train: int = Field(3, ge=1, description="start azimuths per train clip")
    k_test: int = Field(5, ge=1, description="start azimuths per test clip")
    test_clips: list[str] = Field(["sub10_largebox_049"], description="globs of clip ids in the test split")
    distance_min_m: float = Field(2.0, gt=0.5)
    distance_max_m: float = Field(4.0, gt=0.5)
    seed: int = Field(0, description="base seed (combined with the clip id)")
    max_retries: int = Field(3, ge=0, le=10)
    seam_window_s: float = Field(0.5, gt=0.0, le=3.0,
                                 description="the seam frame is chosen in the clip's first seam_window_s seconds")
    carry: Literal["captured", "walk"] = Field(
        "captured", description="captured: the interaction as captured; walk: its carry (object held, feet "
        "stepping) re-made as the G1's own LIPM walk with the upper body and the object riding on it")
    carry_posture: Literal["upright", "held"] = Field(
        "upright", description="carry: walk only. upright: the torso upright and the object carried before the "
        "chest by the lift's grasp; held: the upper body and the object as the lift ends (e.g. bent over)")


def units(params: Params, upstream: Mapping[str, Sequence[UnitPlan]]) -> list[UnitPlan]:
    src = params.source_stage
    if src not in upstream:
        raise StageError(f"approach: source stage {src!r} is not an input (inputs: {list(upstream)})")
    out = []
    for u in upstream[src]:
        split = split_of(u.clip, params.test_clips)
        k_total = params.k_test if split == "test" else params.k_train
        for k in range(k_total):
            out.append(UnitPlan(name=f"{u.name}__az{k}", clip=u.clip, inputs={src: [u.name]},
                                meta={"split": split}, key_extra={"azimuth_index": k, "azimuths": k_total}))
    return out


def _seed(clip: str, base: int) -> int:
    return int.from_bytes(hashlib.sha256(f"{clip}:{base}".encode()).digest()[:4], "little")


def _interaction(art, unit: str, window_s: float) -> tuple[Interaction, int]:
    try:
        src = BodyTrajectory.read_any(art, kinds=(RefinedHands, Retargeted))
    except SchemaError as e:
        raise StageError(f"{unit}: source artifact: {e}") from e
    q = np.asarray(src.qpos, dtype=np.float64)
    fq = np.asarray(src.finger_qpos, dtype=np.float64)
    op = np.asarray(src.object_pose, dtype=np.float64)
    fps, obj = float(src.fps), str(src.object)
    if q.ndim != 2 or q.shape[1] != 36 or len(q) < 3:
        raise StageError(f"{unit}: qpos must be (T >= 3, 36), got {q.shape}")
    seam = select_seam(q, fps, SeamConfig(window_s=window_s))
    if not seam.both_feet:
        log.warning("%s: no double-support frame in the seam window; using frame %d", unit, seam.index)
    i = seam.index
    return Interaction(q[i:], fq[i:], op[i:], fps, obj), i


def _remade_carry(inter: Interaction, unit: str, seed: int,
                  cfg: CarryConfig) -> tuple[Interaction, np.ndarray, dict[str, Any]]:
    """The interaction with its carry re-made (`walk.carry`), its phase labels (1 captured, 2 re-made) and the
    re-make's figures; the captured interaction where it has no carry walk or the walk generator gives up."""
    phase = np.ones(len(inter.qpos), np.int8)
    try:
        remade = remake_carry(inter, cfg, seed)
    except (RuntimeError, ValueError) as e:
        log.warning("%s: the carry walk could not be made, the captured carry stays (%s: %s)", unit,
                    type(e).__name__, str(e).splitlines()[0][:120] if str(e) else "")
        return inter, phase, {"carry": "captured", "reason": f"walk generation failed: {type(e).__name__}"}
    if remade is None:
        log.info("%s: no carry walk in the interaction; it stays as captured", unit)
        return inter, phase, {"carry": "captured", "reason": "no carry walk found"}
    phase = np.ones(len(remade.qpos), np.int8)
    phase[remade.rows[0]:remade.rows[1]] = CARRY_PHASE
    info = {"carry": "walk", "rows": list(remade.rows), "captured_frames": [remade.captured.start, remade.captured.end],
            "footsteps": remade.footsteps.tolist(), **remade.info}
    log.info("%s: carry re-made: %.2f s captured -> %.2f s walked, ZMP over the support %.2f -> %.2f", unit,
             remade.info["captured_duration_s"], remade.info["duration_s"], remade.info["zmp_inside_frac_captured"],
             remade.info["zmp_inside_frac"])
    return replace(inter, qpos=remade.qpos, finger_qpos=remade.finger_qpos, object_pose=remade.object_pose), phase, info


def run(inputs: Inputs, params: Params, out: ArtifactWriter) -> Metrics:
    unit = inputs.unit
    if params.distance_max_m < params.distance_min_m:
        raise StageError(f"{unit.name}: distance_max_m < distance_min_m")
    try:
        backend = get_backend(params.backend)
    except BackendUnavailable as e:
        raise StageError(f"{unit.name}: {e}") from e
    inter, seam_src = _interaction(inputs.one(params.source_stage), unit.name, params.seam_window_s)
    inter_phase = np.ones(len(inter.qpos), np.int8)
    carry_info: dict[str, Any] = {"carry": "captured"}
    if params.carry == "walk":
        inter, inter_phase, carry_info = _remade_carry(inter, unit.name, _seed(unit.clip, params.seed),
                                                       CarryConfig(posture=params.carry_posture))
    k = int(unit.key_extra["azimuth_index"])
    k_total = int(unit.key_extra["azimuths"])
    split = split_of(unit.clip, params.test_clips)
    target, heading, _ = stance_frame(inter.qpos[0])
    obj_c, obj_r = object_footprint(inter.object_name, inter.object_pose[0])
    scfg = StartConfig(distance_min_m=params.distance_min_m, distance_max_m=params.distance_max_m)
    gcfg = GateConfig()
    seed = _seed(unit.clip, params.seed)
    tries: list[str] = []
    for attempt in range(params.max_retries + 1):
        # retries 1-2 keep the start (smaller steps, path jitter); later ones draw a new seed
        s = seed + max(0, attempt - 2)
        start = stratified_starts(k_total, target, heading, obj_c, obj_r, s, scfg)[k]
        req = ApproachRequest(inter, start.azimuth, start.distance, seed=s * 7 + k, attempt=min(attempt, 2))
        try:
            res = backend.generate(req)
        except (RuntimeError, ValueError) as e:  # the pattern generator or the whole-body QP gave up
            tries.append(f"try {attempt}: generation failed ({type(e).__name__}: {str(e).splitlines()[0][:120]})")
            log.info("%s: %s", unit.name, tries[-1])  # retries are routine (metric `retries`, `failed_tries`)
            continue
        m = measure_prefix(res.qpos, inter.qpos, res.stance, inter.fps, inter.object_name, inter.object_pose[0],
                           target, gcfg)
        bad = failed_gates(m, gcfg)
        if not bad:
            break
        tries.append(f"try {attempt}: " + ", ".join(f"{g}={m[g]:.4g}" for g in bad))
        log.info("%s: prefix failed gates (%s)", unit.name, tries[-1])
    else:
        msg = f"{unit.name}: walk-up prefix rejected after {params.max_retries + 1} tries; " + "; ".join(tries)
        log.error(msg)
        raise UnitRejected(msg)

    p = res.qpos.shape[0]
    info = res.info
    Approach(
        qpos=np.vstack([res.qpos, inter.qpos]), finger_qpos=np.vstack([res.finger_qpos, inter.finger_qpos]),
        object_pose=np.vstack([res.object_pose, inter.object_pose]),
        phase=np.r_[np.zeros(p, np.int8), inter_phase], footsteps=res.footsteps,
        path=res.path, stance=res.stance, zmp=res.zmp,
        clip=unit.clip, split=split, fps=inter.fps, object=inter.object_name, joint_names=list(names.BODY_JOINTS),
        finger_joint_names=list(names.HAND_JOINTS), source_stage=params.source_stage, seam_index=p,
        seam_source_index=seam_src, backend=backend.name, backend_version=backend.version, azimuth_index=k,
        azimuths=k_total, azimuth_rad=start.azimuth, distance_m=start.distance, start_xy=start.position.tolist(),
        target_xy=target.tolist(), heading_rad=heading, attempt=attempt, failed_tries=tries, backend_info=info,
        carry=str(carry_info["carry"]), carry_info=carry_info,
    ).write(out)
    metrics: Metrics = {g: (int(m[g]) if g == "joint_limit_violations" else float(m[g])) for g in GATE_KEYS}
    metrics.update(passed=True, path_length_m=info["path_length_m"], duration_s=info["duration_s"],
                   mean_speed_m_s=info["mean_speed_m_s"], generation_s=info["generation_s"], retries=attempt,
                   carry_walk=carry_info["carry"] == "walk")
    if carry_info["carry"] == "walk":
        metrics.update({f"carry_{k}": float(carry_info[k]) for k in
                        ("duration_s", "captured_duration_s", "zmp_inside_frac", "zmp_inside_frac_captured")})
    log.info("%s: %s", unit.name, metrics)
    return metrics
