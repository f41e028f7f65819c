"""Stage ``load`` (per clip): typed, validated human–object interaction clips.

Input: InterMimic-layout OMOMO ``.pt`` files — one float32 tensor ``(T, 591)``
at 30 fps (the files store no rate; ``params.fps`` says it). Columns:

====================  =========================================================
``0:3``               root position (m, world z-up)
``3:7``               root quaternion, **x y z w**
``9:162``             51×3 local exponential-map joint rotations (rad)
``162:318``           52×3 global joint positions (m)
``318:321``           object position (m) — the origin of the object's mesh frame
``321:325``           object quaternion, **x y z w**
``330``               object-in-contact flag {0, 1}
``331:383``           52 per-body human contact labels {-1, 0, 1}
``383:591``           52×4 global body quaternions, **x y z w**
====================  =========================================================

Output artifact (quaternions converted to **w x y z**):
``joints (T,52,3)`` m, ``body_quat (T,52,4)``, ``root_pos (T,3)``,
``root_quat (T,4)``, ``dof_expmap (T,51,3)`` rad, ``object_pose (T,7)``
pos + wxyz, ``contact (T,52)`` int8, ``object_contact (T,)`` int8; attrs name
the joints, their parents, fps, subject and height, object and mesh.
Table ``frames``: per-frame hand contact and object speed.

Safety: tensors are read with ``torch.load(weights_only=True)``; the subject
height table (a pickle in the bundled data) is read with an unpickler that
only reconstructs floats; clip ids must match ``[A-Za-z0-9_.-]``.
"""

from __future__ import annotations

import io
import json
import logging
import pickle
import re
from collections.abc import Mapping, Sequence
from functools import cache
from pathlib import Path
from typing import Literal

import numpy as np
import yaml
from pydantic import Field

from pipeline.keys import file_digest
from pipeline.stage import Inputs, Metrics, StageError, StageParams, UnitPlan, UNIT_NAME_RE
from pipeline.store import ArtifactWriter
from sim.assets import holosoma_file, omomo_demo_dir
from sim.transforms import quat_from_xyzw, quat_normalize

__all__ = ["Params", "units", "run", "read_intermimic_pt", "read_height_table", "SKELETON"]

log = logging.getLogger(__name__)

DATA_FILES = ("human/smplh_skeleton.yaml",)
HEADLINE = ("frames", "hand_contact_frac", "object_travel_m")
SCHEMA = "weave.load/1"
N_COLS = 591
N_JOINTS = 52
_CLIP_RE = re.compile(r"^(?P<subject>sub\d+)_(?P<object>[A-Za-z]+)_(?P<index>\d+)$")


class Params(StageParams):
    source: str = Field("bundled", description="'bundled' (the two holosoma OMOMO clips) or a folder of .pt clips")
    format: Literal["intermimic_pt"] = "intermimic_pt"
    object_meshes: str | None = Field(None, description="folder with <object>/<object>.obj or <object>.obj")
    heights: str | None = Field(None, description="subject height table (.json or .pkl); default: the bundled one")
    fps: float = Field(30.0, gt=0, description="frame rate of the .pt clips (not stored in the files)")
    quat_tolerance: float = Field(1e-3, gt=0, description="max | |q| - 1 | accepted before normalising")


@cache
def _skeleton() -> tuple[tuple[str, ...], tuple[int, ...]]:
    path = Path(__file__).resolve().parents[1] / "data" / DATA_FILES[0]
    rows = yaml.safe_load(path.read_text())["joints"]
    names = tuple(r["name"] for r in rows)
    parents = tuple(-1 if r["parent"] is None else names.index(r["parent"]) for r in rows)
    return names, parents


SKELETON = _skeleton


# --------------------------------------------------------------------------- sources
def _source_dir(params: Params) -> Path:
    if params.source == "bundled":
        return omomo_demo_dir()
    p = Path(params.source).expanduser().resolve()
    if not p.is_dir():
        raise StageError(f"load.source: {p} is not a folder")
    return p


def _mesh_dirs(params: Params) -> list[Path]:
    dirs = []
    if params.object_meshes:
        dirs.append(Path(params.object_meshes).expanduser().resolve())
    dirs.append(holosoma_file("models"))
    return dirs


def find_object_mesh(name: str, dirs: Sequence[Path]) -> Path | None:
    for d in dirs:
        for cand in (d / name / f"{name}.obj", d / f"{name}.obj"):
            if cand.is_file():
                return cand
    return None


def _heights_path(params: Params) -> Path:
    return Path(params.heights).expanduser().resolve() if params.heights else holosoma_file("demo_data/height_dict.pkl")


class _FloatsOnlyUnpickler(pickle.Unpickler):
    """Reconstructs nothing but NumPy float scalars (the bundled table's values)."""

    def find_class(self, module: str, name: str):
        if module in ("numpy.core.multiarray", "numpy._core.multiarray") and name == "scalar":
            return _np_scalar
        if module == "numpy" and name == "dtype":
            return _np_dtype
        raise pickle.UnpicklingError(f"global '{module}.{name}' is not allowed in a height table")


def _np_dtype(code: str, align: bool = False, copy: bool = True) -> np.dtype:
    if code not in ("f4", "f8", "f2"):
        raise pickle.UnpicklingError(f"dtype {code!r} is not allowed in a height table")
    return np.dtype(code)


def _np_scalar(dtype: np.dtype, data: bytes) -> float:
    if not isinstance(dtype, np.dtype) or dtype.kind != "f" or len(data) != dtype.itemsize:
        raise pickle.UnpicklingError("bad float scalar in height table")
    return float(np.frombuffer(data, dtype=dtype)[0])


def read_height_table(path: Path) -> dict[str, float]:
    """Subject id → height (m) from a ``.json`` or a (restricted) ``.pkl`` file."""
    try:
        raw = path.read_bytes()
        table = json.loads(raw) if path.suffix == ".json" else _FloatsOnlyUnpickler(io.BytesIO(raw)).load()
    except (OSError, pickle.UnpicklingError, json.JSONDecodeError, EOFError, ValueError) as e:
        raise StageError(f"{path}: cannot read subject height table: {e}") from e
    if not isinstance(table, dict) or not all(isinstance(k, str) for k in table):
        raise StageError(f"{path}: height table must map subject id (str) to height (m)")
    out = {}
    for k, v in table.items():
        if not isinstance(v, (int, float)) or not (0.5 < float(v) < 2.5):
            raise StageError(f"{path}: height of '{k}' is {v!r}, expected metres in (0.5, 2.5)")
        out[k] = float(v)
    return out


def units(params: Params, upstream: Mapping[str, Sequence[UnitPlan]]) -> list[UnitPlan]:
    """One unit per ``.pt`` file in the source folder; the file's digest is part of the key."""
    src = _source_dir(params)
    mesh_dirs = _mesh_dirs(params)
    heights_path = _heights_path(params)
    heights_digest = file_digest(str(heights_path)) if heights_path.exists() else "missing"
    out = []
    for i, f in enumerate(sorted(src.glob("*.pt"))):
        clip = f.stem
        if not UNIT_NAME_RE.match(clip):
            out.append(UnitPlan(name=f"rejected-{i}", clip="", error=f"{f}: clip id {clip!r} has characters outside [A-Za-z0-9_.-]"))
            continue
        m = _CLIP_RE.match(clip)
        obj = m["object"] if m else None
        mesh = find_object_mesh(obj, mesh_dirs) if obj else None
        out.append(
            UnitPlan(
                name=clip,
                clip=clip,
                meta={"file": str(f), "subject": m["subject"] if m else None, "object": obj,
                      "mesh": str(mesh) if mesh else None, "heights": str(heights_path),
                      "mesh_dirs": [str(d) for d in mesh_dirs]},
                key_extra={"sha256": file_digest(str(f)), "mesh_sha256": file_digest(str(mesh)) if mesh else None,
                           "heights_sha256": heights_digest},
            )
        )
    if not out:
        log.warning("load: no .pt clips in %s", src)
    return out


# --------------------------------------------------------------------------- reading
def read_intermimic_pt(path: Path, quat_tolerance: float = 1e-3) -> np.ndarray:
    """Read and validate one InterMimic-layout clip; returns float64 ``(T, 591)``.

    Raises:
        StageError: naming the file and the problem (unreadable or not a tensor,
            wrong shape, fewer than 2 frames, NaN/Inf, non-unit quaternions,
            contact labels outside {-1, 0, 1}).
    """
    import torch

    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:
        detail = str(e).split("WeightsUnpickler error:")[-1].strip().splitlines()[0]
        raise StageError(f"{path}: not a plain tensor file (refused to unpickle it: {detail})") from e
    except Exception as e:  # noqa: BLE001 - torch raises RuntimeError/EOFError/... for damaged files
        raise StageError(f"{path}: cannot read (truncated or not a torch file): {type(e).__name__}: {e}") from e
    if not isinstance(obj, torch.Tensor):
        raise StageError(f"{path}: expected one tensor (T, {N_COLS}), found {type(obj).__name__}")
    a = obj.detach().to(torch.float64).numpy()
    if a.ndim != 2 or a.shape[1] != N_COLS:
        raise StageError(f"{path}: expected shape (T, {N_COLS}), got {tuple(a.shape)} (wrong column count)")
    if a.shape[0] < 2:
        raise StageError(f"{path}: {a.shape[0]} frame(s); at least 2 are needed")
    bad = ~np.isfinite(a)
    if bad.any():
        t, c = np.argwhere(bad)[0]
        raise StageError(f"{path}: {int(bad.sum())} NaN/Inf values (first at frame {t}, column {c})")
    for name, sl in (("root", slice(3, 7)), ("object", slice(321, 325)), ("body", slice(383, 591))):
        q = a[:, sl].reshape(a.shape[0], -1, 4)
        err = np.abs(np.linalg.norm(q, axis=-1) - 1.0)
        if err.max() > quat_tolerance:
            t, j = np.unravel_index(err.argmax(), err.shape)
            raise StageError(
                f"{path}: non-unit {name} quaternion at frame {t}" + (f", body {j}" if name == "body" else "")
                + f" (| |q| - 1 | = {err.max():.3g} > {quat_tolerance})"
            )
    labels = a[:, 331:383]
    if not np.isin(labels, (-1.0, 0.0, 1.0)).all():
        raise StageError(f"{path}: contact labels (columns 331:383) must be in {{-1, 0, 1}}")
    if not np.isin(a[:, 330], (0.0, 1.0)).all():
        raise StageError(f"{path}: object-contact flag (column 330) must be 0 or 1")
    return a


def run(inputs: Inputs, params: Params, out: ArtifactWriter) -> Metrics:
    meta = inputs.unit.meta
    path = Path(meta["file"])
    if meta.get("object") is None:
        raise StageError(f"{path}: clip id '{inputs.unit.clip}' does not follow sub<N>_<object>_<index>")
    if meta.get("mesh") is None:
        raise StageError(f"{path}: unknown object mesh '{meta['object']}' (looked in {', '.join(meta['mesh_dirs'])})")
    heights = read_height_table(Path(meta["heights"]))
    if meta["subject"] not in heights:
        raise StageError(f"{path}: subject '{meta['subject']}' not in height table {meta['heights']}")
    a = read_intermimic_pt(path, params.quat_tolerance)
    names, parents = _skeleton()
    T = a.shape[0]

    joints = a[:, 162:318].reshape(T, N_JOINTS, 3)
    body_quat = quat_normalize(quat_from_xyzw(a[:, 383:591].reshape(T, N_JOINTS, 4)))
    root_quat = quat_normalize(quat_from_xyzw(a[:, 3:7]))
    obj_quat = quat_normalize(quat_from_xyzw(a[:, 321:325]))
    object_pose = np.concatenate([a[:, 318:321], obj_quat], axis=1)
    contact = a[:, 331:383].astype(np.int8)
    object_contact = a[:, 330].astype(np.int8)

    hands_l = slice(names.index("L_Wrist"), names.index("L_Thumb3") + 1)
    hands_r = slice(names.index("R_Wrist"), names.index("R_Thumb3") + 1)
    left = (contact[:, hands_l] == 1).any(axis=1)
    right = (contact[:, hands_r] == 1).any(axis=1)
    step = np.linalg.norm(np.diff(object_pose[:, :3], axis=0), axis=1)

    f32 = np.float32
    out.array("joints", joints.astype(f32), attrs={"units": "m", "frame": "world", "dims": ["frame", "joint", "xyz"]})
    out.array("body_quat", body_quat.astype(f32), attrs={"convention": "wxyz", "frame": "world", "dims": ["frame", "joint", "wxyz"]})
    out.array("root_pos", a[:, 0:3].astype(f32), attrs={"units": "m", "frame": "world"})
    out.array("root_quat", root_quat.astype(f32), attrs={"convention": "wxyz", "frame": "world"})
    out.array("dof_expmap", a[:, 9:162].reshape(T, N_JOINTS - 1, 3).astype(f32),
              attrs={"units": "rad", "frame": "parent", "joints": list(names[1:])})
    out.array("object_pose", object_pose.astype(f32), attrs={"layout": "x y z qw qx qy qz", "units": "m", "frame": "world"})
    out.array("contact", contact, attrs={"values": "{-1: must not touch, 0: don't care, 1: must touch}", "joints": list(names)})
    out.array("object_contact", object_contact)
    out.attrs(
        schema=SCHEMA,
        clip=inputs.unit.clip,
        subject=meta["subject"],
        height_m=heights[meta["subject"]],
        object=meta["object"],
        object_mesh=meta["mesh"],
        object_mesh_sha256=inputs.unit.key_extra.get("mesh_sha256"),
        fps=params.fps,
        joint_names=list(names),
        joint_parents=list(parents),
        quat_convention="wxyz",
        frame="world, z up, metres",
        source_file=str(path),
        source_format=params.format,
        synthetic=False,
    )
    out.table(
        "frames",
        {
            "frame": np.arange(T),
            "t_s": np.arange(T) / params.fps,
            "left_hand_contact": left,
            "right_hand_contact": right,
            "object_contact": object_contact.astype(bool),
            "object_speed_m_s": np.concatenate([[0.0], step * params.fps]),
        },
    )
    return {
        "frames": int(T),
        "duration_s": float((T - 1) / params.fps),
        "fps": float(params.fps),
        "hand_contact_frac": float((left | right).mean()),
        "object_travel_m": float(step.sum()),
        "subject": meta["subject"],
        "object": meta["object"],
        "height_m": heights[meta["subject"]],
    }
