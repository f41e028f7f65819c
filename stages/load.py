"""Stage ``load`` (per clip): typed, validated human–object interaction clips.

Three sources produce the same artifact, `schemas.clip.Clip` (``weave.load/1``:
SMPL-H joints, body quaternions w x y z, object pose, contact labels, subject
height; world z up, metres):

- ``intermimic_pt`` — InterMimic-layout OMOMO ``.pt`` tensors at ``params.fps``
  (:mod:`motion.formats.intermimic_pt`); subject heights from a table
  (``params.heights``, :mod:`motion.formats.heights`);
- ``smplx_npz`` — AMASS-style SMPL-X parameter files with an object-track
  sidecar, forward kinematics on the user's model files, resampled to
  ``params.target_fps``, contact labels derived from skin distance when the file
  has none (:mod:`motion.formats.smplx_npz`);
- ``synthetic`` — generated multi-object clips (:mod:`motion.synth`).

``load.format`` (``auto`` picks per file: ``.pt`` → ``intermimic_pt``, ``.npz`` →
``smplx_npz``, except the ``*.object.npz`` sidecars; a clip id present in both
formats is rejected: both files fail, naming each other). Readers raise
`motion.errors.HumanDataError`; this stage turns it into `StageError`, so one
bad clip fails alone.

Every rejected file keeps a unit of its own (a ``rejected-<digest>`` name
derived from its path, the path in the message): a bad id, a folder or
another non-file named like a clip, a symlink leading out of the source folder
(or to nothing), an id given by two sources. Every clip read must be
plausible: root, joint and object positions within ``±position_limit_m`` of
the origin, the root within ``root_pelvis_tolerance_m`` of the pelvis joint.

Table ``frames``: per-frame hand contact and object speed. Metrics: frames,
duration, fps, hand contact fraction, object travel, subject, object, height,
and for synthetic clips the generator's quality checks (``synth_*``).

Safety: tensors are read with ``torch.load(weights_only=True)``; ``.npz``
files (clips, sidecars, body models) with ``allow_pickle=False``; the subject
height table (a pickle in the bundled data) is read with an unpickler that
only reconstructs floats; clip ids must match ``[A-Za-z0-9_.-]``.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from models.assets import holosoma_file, omomo_demo_dir
from motion.contact import DELTA_CONTACT, DELTA_FAR
from motion.errors import HumanDataError
from motion.formats.derived_contacts import ContactDerivation
from motion.formats.discovery import SUFFIX_FORMAT, clip_files, unreadable_reason
from motion.formats.intermimic_pt import intermimic_clip
from motion.formats.naming import find_object_mesh, parse_clip_id
from motion.formats.smplx_npz import SmplxOptions, smplx_clip
from motion.object_track import find_sidecar, read_header
from motion.skeleton import smplh_skeleton
from motion.smplx_model import model_file
from motion.smplx_sequence import peek_gender
from pipeline.keys import file_digest
from pipeline.stage import UNIT_NAME_RE, Inputs, Metrics, StageError, StageParams, UnitPlan, placeholder_name
from pipeline.store import ArtifactWriter
from schemas.clip import Clip

__all__ = ["Params", "units", "run", "SKELETON", "SCHEMA"]

log = logging.getLogger(__name__)

HEADLINE = ("frames", "hand_contact_frac", "object_travel_m")
SCHEMA = Clip.SCHEMA


class Params(StageParams):
    source: str | list[str] = Field(
        "bundled", description="one or a list of: 'bundled' (the two holosoma OMOMO clips), 'synthetic' "
        "(generated multi-object clips, see synthetic_*), or a folder of clips")
    format: Literal["auto", "intermimic_pt", "smplx_npz"] = Field(
        "auto", description="'auto': by extension (.pt InterMimic, .npz SMPL-X); otherwise only files of that format")
    object_meshes: str | None = Field(None, description="folder with <object>/<object>.obj or <object>.obj")
    heights: str | None = Field(
        None, description="subject height table (.json or .pkl) for .pt clips; default: the bundled one")
    fps: float = Field(30.0, gt=0, description="frame rate of the .pt clips (not stored in the files)")
    quat_tolerance: float = Field(1e-3, gt=0, description="max | |q| - 1 | accepted before normalising")
    # SMPL-X parameter clips
    smplx_model_dir: str | None = Field(
        None, description="folder with the user's SMPLX_<GENDER>.npz model files (or its smplx/ subfolder)")
    smplx_gender: Literal["auto", "neutral", "male", "female"] = Field(
        "auto", description="body model: 'auto' uses the clip's 'gender' entry (neutral when it has none)")
    smplx_flat_hand_mean: bool = Field(
        True, description="hand poses are absolute (AMASS); False adds the model's hands_mean like smplx's default")
    smplx_up_axis: Literal["z", "y"] = Field(
        "z", description="world up axis of .npz clips and their object tracks; 'y' data is rotated to z up")
    target_fps: float = Field(
        30.0, gt=0, description="frame rate of the artifact; .npz clips at another rate are resampled")
    contact_delta: float = Field(
        DELTA_CONTACT, ge=0,
        description="derived contact labels: distance (m) at or below which a body part touches (1)")
    contact_far: float = Field(
        DELTA_FAR, gt=0,
        description="derived contact labels: distance (m) beyond which a body part must not touch (-1)")
    contact_sdf: Literal["auto", "primitives", "hull", "mesh"] = Field(
        "auto", description="object geometry for derived labels (models.objects.from_mesh sdf=): "
        "auto = the mesh if watertight, else its convex hull")
    contact_points_per_part: int | None = Field(
        64, ge=1, description="skin samples per body part for derived labels (farthest-point); None = every vertex")

    # synthetic clips (source 'synthetic'): deterministic by seed
    synthetic_objects: list[str] | None = Field(
        None, description="library objects to synthesise clips for; None = every object with a motion rule")
    synthetic_per_object: int = Field(2, ge=1, description="synthetic clips per object (consecutive seeds)")
    synthetic_seed: int = Field(0, ge=0, description="first seed of the synthetic clips")

    # plausibility of every clip read (any format)
    position_limit_m: float = Field(
        100.0, gt=0, description="root, joint and object positions must lie within ±this (m) of the origin on "
        "every axis (catches wrong units and garbage)")
    root_pelvis_tolerance_m: float = Field(
        0.01, gt=0, description="max distance (m) between the root position and the pelvis joint in any frame")

    @property
    def sources(self) -> list[str]:
        return [self.source] if isinstance(self.source, str) else list(self.source)

    @field_validator("source")
    @classmethod
    def _no_empty_source(cls, v: str | list[str]) -> str | list[str]:
        if any(not s.strip() for s in ([v] if isinstance(v, str) else v)):
            raise ValueError("an empty source (give 'bundled', 'synthetic' or a folder)")
        return v

    @model_validator(mode="after")
    def _thresholds(self) -> Params:
        if not self.contact_far > self.contact_delta:
            raise ValueError(f"contact_far ({self.contact_far}) must exceed contact_delta ({self.contact_delta})")
        return self

    def smplx_options(self) -> SmplxOptions:
        return SmplxOptions(
            model_dir=self.smplx_model_dir, gender=self.smplx_gender, flat_hand_mean=self.smplx_flat_hand_mean,
            up_axis=self.smplx_up_axis, target_fps=self.target_fps, quat_tolerance=self.quat_tolerance,
            contacts=ContactDerivation(delta_contact=self.contact_delta, delta_far=self.contact_far,
                                       sdf=self.contact_sdf, points_per_part=self.contact_points_per_part),
        )


def _skeleton() -> tuple[tuple[str, ...], tuple[int, ...]]:
    sk = smplh_skeleton()
    return sk.names, sk.parents


SKELETON = _skeleton


# --------------------------------------------------------------------------- planning
def _source_dir(source: str) -> Path:
    if source == "bundled":
        return omomo_demo_dir().resolve()
    p = Path(source).expanduser().resolve()
    if not p.is_dir():
        raise StageError(f"load.source: {p} is not a folder")
    return p


def _mesh_dirs(params: Params) -> list[Path]:
    dirs = []
    if params.object_meshes:
        dirs.append(Path(params.object_meshes).expanduser().resolve())
    dirs.append(holosoma_file("models"))
    return dirs


def _heights_path(params: Params) -> Path:
    return Path(params.heights).expanduser().resolve() if params.heights else holosoma_file("demo_data/height_dict.pkl")


@lru_cache(maxsize=64)
def _digest_cached(path: str, mtime_ns: int, size: int) -> str:
    return file_digest(path)


def _digest(path: Path | None) -> str | None:
    """sha256 of a file (memoised per path, mtime and size: model files are large), or None."""
    if path is None:
        return None
    try:
        st = path.stat()
    except OSError:
        return None
    return _digest_cached(str(path), st.st_mtime_ns, st.st_size)


def _rejected(f: Path, error: str) -> UnitPlan:
    return UnitPlan(name=placeholder_name(str(f)), clip="", meta={"file": str(f)}, error=error)


def units(params: Params, upstream: Mapping[str, Sequence[UnitPlan]]) -> list[UnitPlan]:
    """One unit per clip of every source; the digests of every file read are part of the key.

    ``.pt`` units hash the clip, its mesh and the height table; ``.npz`` units
    the clip, its object-track sidecar, the mesh and the SMPL-X model file;
    synthetic units their (object, seed) (the generator's code is in the
    stage's code fingerprint). A clip id found in two sources is rejected.
    """
    out: list[UnitPlan] = []
    seen: dict[str, str] = {}
    for source in params.sources:
        got = _synthetic_units(params) if source == "synthetic" else _folder_units(params, source)
        for u in got:
            what = u.meta.get("file") or f"synthetic clip {u.name}"
            if u.error is None and u.name in seen:
                u = UnitPlan(name=placeholder_name(f"{source}|{what}"), clip="", meta={"file": what},
                             error=f"{what}: clip id '{u.name}' already comes from {seen[u.name]} "
                             "(an earlier load.source)")
            elif u.error is None:
                seen[u.name] = what
            out.append(u)
    return out


def _synthetic_units(params: Params) -> list[UnitPlan]:
    from models import objects
    from motion import synth
    from motion.synth.rules import motion_rules

    known = [n for n in objects.names() if n in motion_rules().objects]
    names = params.synthetic_objects or known
    unknown = [n for n in names if n not in known]
    if unknown:
        raise StageError(f"load.synthetic_objects: no synthetic motion for {unknown} (available: {known})")
    return [
        UnitPlan(name=synth.clip_id(obj, seed), clip=synth.clip_id(obj, seed),
                 meta={"format": "synthetic", "object": obj, "seed": seed},
                 key_extra={"synthetic": {"object": obj, "seed": seed}})
        for obj, seed in synth.default_clips(list(names), params.synthetic_per_object, params.synthetic_seed)
    ]


def _folder_units(params: Params, source: str) -> list[UnitPlan]:
    src = _source_dir(source)
    mesh_dirs = _mesh_dirs(params)
    files = clip_files(src, params.format)
    by_id: dict[str, list[Path]] = {}
    for f, _, _ in files:
        by_id.setdefault(f.stem, []).append(f)
    heights: tuple[Path, str] | None = None
    out = []
    for f, kind, problem in files:
        clip = f.stem
        twins = [g.name for g in by_id[clip] if g != f]
        if problem is not None:
            out.append(_rejected(f, f"{f}: {problem}"))
        elif not UNIT_NAME_RE.match(clip):
            out.append(_rejected(f, f"{f}: clip id {clip!r} has characters outside [A-Za-z0-9_.-]"))
        elif clip in (".", ".."):
            out.append(_rejected(f, f"{f}: clip id {clip!r} is not a usable name"))
        elif twins:
            out.append(_rejected(f, f"{f}: clip id '{clip}' is also {', '.join(twins)} in {src}; "
                                 "set load.format to pick one format"))
        elif kind == "smplx_npz":
            out.append(_smplx_unit(f, clip, params, mesh_dirs, src))
        else:
            if heights is None:
                path = _heights_path(params)
                heights = (path, file_digest(str(path)) if path.exists() else "missing")
            out.append(_intermimic_unit(f, clip, mesh_dirs, *heights))
    if not out:
        others = sorted({f.suffix for f in src.iterdir()
                         if SUFFIX_FORMAT.get(f.suffix, params.format) != params.format})
        hint = ""
        if params.format != "auto" and others:
            hint = f" (it has {', '.join(others)} files; load.format=auto reads them)"
        log.warning("load: no %s clips in %s%s", "InterMimic .pt or SMPL-X .npz" if params.format == "auto"
                    else params.format, src, hint)
    return out


def _intermimic_unit(f: Path, clip: str, mesh_dirs: list[Path], heights: Path, heights_digest: str) -> UnitPlan:
    name = parse_clip_id(clip)
    mesh = find_object_mesh(name.object, mesh_dirs) if name else None
    return UnitPlan(
        name=clip,
        clip=clip,
        meta={"file": str(f), "format": "intermimic_pt", "subject": name.subject if name else None,
              "object": name.object if name else None, "mesh": str(mesh) if mesh else None, "heights": str(heights),
              "mesh_dirs": [str(d) for d in mesh_dirs]},
        key_extra={"sha256": file_digest(str(f)), "mesh_sha256": file_digest(str(mesh)) if mesh else None,
                   "heights_sha256": heights_digest},
    )


def _smplx_unit(f: Path, clip: str, params: Params, mesh_dirs: list[Path], src: Path) -> UnitPlan:
    """Plan one SMPL-X clip: locate sidecar, mesh and model file (problems are reported by run())."""
    meta: dict[str, Any] = {"file": str(f), "format": "smplx_npz", "mesh_dirs": [str(d) for d in mesh_dirs]}
    name = parse_clip_id(clip)
    meta["subject"] = name.subject if name else None
    sidecar = mesh = None
    try:
        sidecar = find_sidecar(f)
        problem = unreadable_reason(sidecar, src) if sidecar is not None else None
        if problem is not None:
            raise HumanDataError(f"{sidecar}: {problem}")
        if sidecar is not None:
            head = read_header(sidecar)
            meta["object"] = head.name
            mesh = head.mesh if head.mesh is not None else find_object_mesh(head.name, mesh_dirs)
    except HumanDataError as e:
        meta["sidecar_error"] = str(e)
    meta["sidecar"] = str(sidecar) if sidecar else None
    meta["mesh"] = str(mesh) if mesh else None
    gender = params.smplx_gender if params.smplx_gender != "auto" else (peek_gender(f) or "neutral")
    meta["gender"] = gender
    model = None
    if params.smplx_model_dir:
        try:
            model = model_file(params.smplx_model_dir, gender)
        except HumanDataError:
            pass
    meta["model_file"] = str(model) if model else None
    return UnitPlan(
        name=clip,
        clip=clip,
        meta=meta,
        key_extra={"sha256": _digest(f), "sidecar_sha256": _digest(sidecar), "mesh_sha256": _digest(mesh),
                   "model_sha256": _digest(model)},
    )


# --------------------------------------------------------------------------- running
def _read(unit: UnitPlan, params: Params) -> tuple[Clip, dict[str, Any]]:
    """The unit's clip and, for synthetic clips, the generator's quality checks."""
    meta = unit.meta
    fmt = meta.get("format", "intermimic_pt")
    if fmt == "synthetic":
        from motion import synth

        try:
            c = synth.generate(meta["object"], int(meta["seed"]), fps=params.fps)
        except (KeyError, ValueError) as e:
            raise StageError(f"synthetic clip {unit.name}: {e}") from e
        return c, dict(c.metrics)
    path = Path(meta["file"])
    mesh = Path(meta["mesh"]) if meta.get("mesh") else None
    try:
        if fmt == "smplx_npz":
            sidecar = Path(meta["sidecar"]) if meta.get("sidecar") else None
            clip = smplx_clip(path, sidecar=sidecar, mesh=mesh, mesh_dirs=meta["mesh_dirs"],
                              options=params.smplx_options(), clip=unit.clip, subject=meta.get("subject"),
                              sidecar_error=meta.get("sidecar_error"))
        else:
            clip = intermimic_clip(path, mesh=mesh, mesh_dirs=meta["mesh_dirs"], heights=Path(meta["heights"]),
                                   fps=params.fps, quat_tolerance=params.quat_tolerance, clip=unit.clip)
    except HumanDataError as e:
        raise StageError(str(e)) from e
    return clip, {}


def _metrics(clip: Clip, quality: Mapping[str, Any]) -> Metrics:
    left, right = clip.hand_contact()
    T, fps = clip.n_frames, clip.fps
    return {
        "frames": int(T),
        "duration_s": float((T - 1) / fps),
        "fps": float(fps),
        "hand_contact_frac": float((left | right).mean()),
        "object_travel_m": float(clip.object_steps().sum()),
        "subject": clip.subject,
        "object": clip.object,
        "height_m": clip.height_m,
        "synthetic": clip.synthetic,
        **{f"synth_{k}": v for k, v in quality.items() if isinstance(v, (int, float, bool))},
    }


def check_plausible(clip: Clip, params: Params, where: str) -> None:
    """Refuse a clip whose positions are implausible (see the module docstring); errors name ``where``."""
    limit = params.position_limit_m
    for what, arr in (("root position", clip.root_pos), ("joint position", clip.joints),
                      ("object position", clip.object_pose[:, :3])):
        a = np.abs(np.asarray(arr, dtype=np.float64))
        if a.size and a.max() > limit:
            idx = np.unravel_index(int(a.argmax()), a.shape)
            joint = f" (joint {clip.joint_names[idx[1]]})" if what == "joint position" else ""
            raise StageError(f"{where}: {what} {float(np.asarray(arr)[idx]):.3g} m at frame {idx[0]}{joint} "
                             f"is outside ±{limit:g} m (load.position_limit_m)")
    gap = np.linalg.norm(np.asarray(clip.root_pos, np.float64) - np.asarray(clip.joints, np.float64)[:, 0], axis=1)
    if gap.size and gap.max() > params.root_pelvis_tolerance_m:
        t = int(gap.argmax())
        raise StageError(f"{where}: the root position is {gap[t]:.3g} m from the pelvis joint at frame {t} "
                         f"(more than load.root_pelvis_tolerance_m = {params.root_pelvis_tolerance_m:g})")


def run(inputs: Inputs, params: Params, out: ArtifactWriter) -> Metrics:
    clip, quality = _read(inputs.unit, params)
    check_plausible(clip, params, inputs.unit.meta.get("file") or f"synthetic clip {inputs.unit.name}")
    clip = clip.replace(clip=inputs.unit.clip, object_mesh_sha256=inputs.unit.key_extra.get("mesh_sha256"))
    clip.write(out)
    return _metrics(clip, quality)
