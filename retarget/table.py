"""The retargeting table: human joint <-> robot frame map, weights and limits, as data.

The table (``data/ik/smplh_to_g1.yaml`` by default) holds everything specific
to one source skeleton and one robot (GMR style: data, not code branches). This
module only parses and checks it; :func:`validate` checks every name against a
compiled model and the source skeleton.

Units: metres, radians, seconds. Weights are costs on errors in m (positions)
and rad (orientations).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Literal, TypeVar

import mujoco
import numpy as np
import yaml

from models.assets import data_file
from retarget.balance import SupportConfig
from retarget.height_cap import PelvisCap

__all__ = [
    "DEFAULT_TABLE",
    "FrameMap",
    "FootDef",
    "HandDef",
    "CollisionMargins",
    "RetargetTable",
    "TableError",
    "load_table",
    "validate",
]

_S = TypeVar("_S")

#: The bundled SMPL-H -> G1 table (located from this file, never from the cwd).
DEFAULT_TABLE: Path = data_file("ik", "smplh_to_g1.yaml")

SEGMENTS = ("root", "legs", "spine", "arms")


class TableError(ValueError):
    """The retargeting table is malformed or names something that does not exist."""


@dataclass(frozen=True)
class FrameMap:
    """One matched frame: robot ``robot`` (a body or site) follows human joint ``human``.

    Attributes:
        robot: robot frame name.
        type: ``"body"`` or ``"site"``.
        human: SMPL-H joint name.
        segment: scale segment (``root``, ``legs``, ``spine``, ``arms``).
        rot: orientation weights (pass 1, pass 2).
        pos: position weights (pass 1, pass 2); relative to ``anchor`` except for the root (world x, y).
        anchor: robot frame (another entry) the relative position is measured from; None for the root.
    """

    robot: str
    type: Literal["body", "site"]
    human: str
    segment: str
    rot: tuple[float, float]
    pos: tuple[float, float]
    anchor: str | None = None


@dataclass(frozen=True)
class FootDef:
    """One foot: ``link`` (ankle roll body), ``sole`` and ``toe`` sites, matched human joints."""

    side: str
    link: str
    sole: str
    toe: str
    human_toe: str
    human_ankle: str


@dataclass(frozen=True)
class HandDef:
    """One hand: palm site, human palm joints (their mean is the palm point), contact joint range,
    palm outward normal (palm-site frame)."""

    side: str
    palm_site: str
    human_palm: tuple[str, ...]
    contact: tuple[str, str]
    palm_normal: tuple[float, float, float]


@dataclass(frozen=True)
class CollisionMargins:
    """Soft non-penetration settings (m): detection distances (body vs object, hand pairs, floor
    pairs, robot self pairs), minimum distances per pair group, constraint gain and slack penalties."""

    detect: float
    detect_hand: float
    detect_floor: float
    detect_self: float
    body_object: float
    body_floor: float
    hand_object: float
    hand_floor: float
    self_min: float
    gain: float
    slack_quadratic: float
    slack_linear: float


@dataclass(frozen=True)
class RetargetTable:
    """The parsed table (see the YAML file for the meaning of each section)."""

    path: Path
    robot_height_m: float
    tpose: dict[str, float]
    sites: dict[str, tuple[str, tuple[float, float, float]]]
    reference_height_m: float
    segment_scale: dict[str, float]
    frames: tuple[FrameMap, ...]
    feet: tuple[FootDef, FootDef]
    foot_weights: dict[str, float]
    hands: tuple[HandDef, HandDef]
    hand_weights: dict[str, float]
    regularization: dict[str, float]
    velocity_limits: dict[str, float]
    collision: CollisionMargins
    pelvis_cap: PelvisCap | None = None
    balance: SupportConfig | None = None

    @property
    def root(self) -> FrameMap:
        """The root entry (the one without an anchor)."""
        return next(f for f in self.frames if f.anchor is None)

    def frame(self, robot: str) -> FrameMap:
        for f in self.frames:
            if f.robot == robot:
                return f
        raise KeyError(robot)


def _pair(v, where: str) -> tuple[float, float]:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (2,) or np.any(a < 0) or not np.all(np.isfinite(a)):
        raise TableError(f"{where}: expected two non-negative weights [pass1, pass2], got {v!r}")
    return float(a[0]), float(a[1])


def _require(d: dict, key: str, where: str):
    if key not in d:
        raise TableError(f"{where}: missing '{key}'")
    return d[key]


@cache
def load_table(path: Path = DEFAULT_TABLE) -> RetargetTable:
    """Parse a retargeting table (cached per path). Raises :class:`TableError` on bad content."""
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise TableError(f"{path}: cannot read retargeting table: {e}") from e
    if not isinstance(raw, dict):
        raise TableError(f"{path}: expected a mapping at the top level")
    w = str(path)
    frames = []
    for i, f in enumerate(_require(raw, "frames", w)):
        where = f"{w}: frames[{i}]"
        typ = f.get("type", "body")
        if typ not in ("body", "site"):
            raise TableError(f"{where}: type must be body or site, got {typ!r}")
        seg = _require(f, "segment", where)
        if seg not in SEGMENTS:
            raise TableError(f"{where}: segment {seg!r} not in {SEGMENTS}")
        frames.append(FrameMap(robot=_require(f, "robot", where), type=typ, human=_require(f, "human", where),
                               segment=seg, rot=_pair(f.get("rot", [0, 0]), where),
                               pos=_pair(f.get("pos", [0, 0]), where), anchor=f.get("anchor")))
    roots = [f for f in frames if f.anchor is None]
    if len(roots) != 1:
        raise TableError(f"{w}: exactly one frame must have no anchor (the root), found {len(roots)}")
    robots = [f.robot for f in frames]
    if len(set(robots)) != len(robots):
        raise TableError(f"{w}: a robot frame appears twice in frames")
    for f in frames:
        if f.anchor is not None and f.anchor not in robots:
            raise TableError(f"{w}: anchor {f.anchor!r} of {f.robot!r} is not a matched frame")
    sites = {}
    for name, s in (raw.get("sites") or {}).items():
        pos = tuple(float(x) for x in _require(s, "pos", f"{w}: sites.{name}"))
        if len(pos) != 3:
            raise TableError(f"{w}: sites.{name}.pos must have 3 numbers")
        sites[name] = (str(_require(s, "body", f"{w}: sites.{name}")), pos)
    ht = _require(raw, "height_table", w)
    scale = {k: float(v) for k, v in _require(ht, "scale", f"{w}: height_table").items()}
    if set(scale) != set(SEGMENTS) or any(not (0.1 < v < 3.0) for v in scale.values()):
        raise TableError(f"{w}: height_table.scale needs {SEGMENTS} with values in (0.1, 3)")
    feet = []
    hands = []
    for side in ("left", "right"):
        fd = _require(_require(raw, "feet", w), side, f"{w}: feet")
        feet.append(FootDef(side=side, **{k: str(_require(fd, k, f"{w}: feet.{side}"))
                                          for k in ("link", "sole", "toe", "human_toe", "human_ankle")}))
        hd = _require(_require(raw, "hands", w), side, f"{w}: hands")
        contact = tuple(_require(hd, "contact", f"{w}: hands.{side}"))
        normal = tuple(float(x) for x in _require(hd, "palm_normal", f"{w}: hands.{side}"))
        if len(contact) != 2 or len(normal) != 3 or abs(np.linalg.norm(normal) - 1) > 1e-6:
            raise TableError(f"{w}: hands.{side}: contact is [first, last] and palm_normal a unit 3-vector")
        hands.append(HandDef(side=side, palm_site=str(_require(hd, "palm_site", f"{w}: hands.{side}")),
                             human_palm=tuple(_require(hd, "human_palm", f"{w}: hands.{side}")),
                             contact=(str(contact[0]), str(contact[1])), palm_normal=normal))  # type: ignore[arg-type]
    col = _require(raw, "collision", w)
    try:
        margins = CollisionMargins(**{k: float(col[k]) for k in CollisionMargins.__dataclass_fields__})
    except KeyError as e:
        raise TableError(f"{w}: collision: missing {e}") from e
    return RetargetTable(
        path=path,
        robot_height_m=float(_require(raw, "robot_height_m", w)),
        tpose={k: float(v) for k, v in (raw.get("tpose") or {}).items()},
        sites=sites,
        reference_height_m=float(_require(ht, "reference_height_m", f"{w}: height_table")),
        segment_scale=scale,
        frames=tuple(frames),
        feet=(feet[0], feet[1]),
        foot_weights={k: float(v) for k, v in _require(raw, "foot_weights", w).items()},
        hands=(hands[0], hands[1]),
        hand_weights={k: float(v) for k, v in _require(raw, "hand_weights", w).items()},
        regularization={k: float(v) for k, v in _require(raw, "regularization", w).items()},
        velocity_limits={k: float(v) for k, v in _require(raw, "velocity_limits", w).items()},
        collision=margins,
        pelvis_cap=_pelvis_cap(raw.get("pelvis_cap"), f"{w}: pelvis_cap"),
        balance=_balance(raw.get("balance"), f"{w}: balance"),
    )


def _section(v, cls: type[_S], where: str, expected: str, valid: Callable[[_S], bool], needs: str) -> _S | None:
    """An optional table section of numbers as ``cls`` (None when absent); errors name ``where``."""
    if v is None:
        return None
    try:
        sec = cls(**{k: float(x) for k, x in dict(v).items()})
    except (TypeError, ValueError) as e:
        raise TableError(f"{where}: expected {expected} ({e})") from None
    if not valid(sec):
        raise TableError(f"{where}: needs {needs}, got {v!r}")
    return sec


def _balance(v, where: str) -> SupportConfig | None:
    return _section(v, SupportConfig, where, "heel_x, toe_x, half_width, margin [, gain] in metres",
                    lambda c: c.heel_x < c.toe_x and c.half_width > 0 and c.margin >= 0 and c.gain > 0,
                    "heel_x < toe_x, half_width > 0, margin >= 0 and gain > 0")


def _pelvis_cap(v, where: str) -> PelvisCap | None:
    return _section(v, PelvisCap, where, "height_m, delay_s and ramp_s",
                    lambda c: bool(np.all(np.isfinite([c.height_m, c.delay_s, c.ramp_s])))
                    and c.height_m > 0 and c.delay_s >= 0 and c.ramp_s > 0,
                    "height_m > 0 (m), delay_s >= 0 and ramp_s > 0 (s)")


def _has(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> bool:
    return mujoco.mj_name2id(model, obj, name) >= 0


def validate(table: RetargetTable, model: mujoco.MjModel, human_joints: Sequence[str],
             body_joints: Sequence[str]) -> list[str]:
    """Every problem with ``table`` against a compiled IK ``model`` (with the table's sites),
    the human skeleton's joint names and the robot's body joints; empty when valid."""
    errs: list[str] = []
    hj = set(human_joints)
    body, site = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_SITE
    for f in table.frames:
        if not _has(model, body if f.type == "body" else site, f.robot):
            errs.append(f"frames: robot {f.type} {f.robot!r} not in the model")
        if f.human not in hj:
            errs.append(f"frames: human joint {f.human!r} not in the skeleton")
    for name, (b, _) in table.sites.items():
        if not _has(model, body, b):
            errs.append(f"sites.{name}: body {b!r} not in the model")
    for j in table.tpose:
        if j not in body_joints:
            errs.append(f"tpose: {j!r} is not a body joint")
        elif not (model.joint(j).range[0] <= table.tpose[j] <= model.joint(j).range[1]):
            errs.append(f"tpose: {j}={table.tpose[j]} outside its range")
    for ft in table.feet:
        if not _has(model, body, ft.link):
            errs.append(f"feet.{ft.side}: link {ft.link!r} not in the model")
        for s in (ft.sole, ft.toe):
            if not _has(model, site, s):
                errs.append(f"feet.{ft.side}: site {s!r} not in the model")
        for h in (ft.human_toe, ft.human_ankle):
            if h not in hj:
                errs.append(f"feet.{ft.side}: human joint {h!r} not in the skeleton")
    names = list(human_joints)
    for hd in table.hands:
        if not _has(model, site, hd.palm_site):
            errs.append(f"hands.{hd.side}: site {hd.palm_site!r} not in the model")
        for h in (*hd.human_palm, *hd.contact):
            if h not in hj:
                errs.append(f"hands.{hd.side}: human joint {h!r} not in the skeleton")
        if all(h in hj for h in hd.contact) and names.index(hd.contact[0]) > names.index(hd.contact[1]):
            errs.append(f"hands.{hd.side}: contact range is reversed")
    for key in table.velocity_limits:
        if key in ("root_linear", "root_angular"):
            continue
        if not any(key in j for j in body_joints):
            errs.append(f"velocity_limits: {key!r} matches no body joint")
    uncovered = [j for j in body_joints if not any(k in j for k in table.velocity_limits)]
    if uncovered:
        errs.append(f"velocity_limits: no limit for {uncovered}")
    return errs
