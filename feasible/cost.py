"""The sampling planner's cost: tracking, balance and contact terms as data.

``{name: CostTerm(func, weight)}``: each ``func(ctx) -> (B, n)`` is evaluated at
the end of every control step of ``B`` rollouts of ``n`` steps and
contributes ``weight * value``; a rollout's cost is the sum over its steps.
Errors are against the kinematic reference (`PlanTarget`) at the same frames:
world frame z up, metres, radians. The failure term mirrors the environment's
termination thresholds, so the planner avoids exactly what ends an episode.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from env.context import ANKLES, WRISTS
from feasible.rollouts import SensorView
from models.robot import names
from spatial.transforms import quat_conj, quat_rotate

__all__ = ["CostContext", "CostTerm", "default_cost", "evaluate", "failure", "grip", "hand_touching", "planted_feet"]

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class CostContext:
    """A batch of rollouts (``view``) and the reference at their control-step ends (``(n, ...)``)."""

    view: SensorView
    root_pos: F64
    root_quat: F64
    link_pos: F64
    joint_pos: F64  # (n, 41) the kinematic joint angles in actuator order
    com: F64  # (n, 3) the reference's whole-body centre of mass
    object_pos: F64
    object_quat: F64
    hand_expected: NDArray[np.bool_]  # (n, 2)
    act_qpos: NDArray[np.int64]  # qpos address of each actuator's joint
    object_qpos: int
    contact_adr: int  # start of the hand contact sensor blocks in sensordata
    hand_weight: F64 | None = None  # (n, 2) 1 where a hand is expected on the object, ramping to 0 around it
    stance: NDArray[np.bool_] | None = None  # (n, 2) the feet (left, right) the reference stands on
    lost_steps: int = 0  # consecutive executed control steps with every expected hand off the object
    n_body: int = len(names.BODY_JOINTS)


@dataclass(frozen=True)
class CostTerm:
    func: Callable[..., F64]
    weight: float
    params: Mapping[str, float] = None  # type: ignore[assignment]

    def __call__(self, ctx: CostContext) -> F64:
        return self.func(ctx, **(self.params or {}))


def _angle(q: F64, r: F64) -> F64:
    """Geodesic angle (rad) between unit quaternions ``q (..., 4)`` and ``r (..., 4)``."""
    return 2.0 * np.arccos(np.clip(np.abs(np.sum(q * r, axis=-1)), 0.0, 1.0))


def root_position(ctx: CostContext) -> F64:
    """Squared pelvis position error (m^2)."""
    return np.sum((ctx.view.qpos[..., :3] - ctx.root_pos) ** 2, axis=-1)


def root_orientation(ctx: CostContext) -> F64:
    """Squared pelvis orientation error (rad^2)."""
    return _angle(ctx.view.qpos[..., 3:7], ctx.root_quat) ** 2


def body_positions(ctx: CostContext) -> F64:
    """Mean squared tracked-link position error (m^2)."""
    return np.mean(np.sum((ctx.view.link_pos - ctx.link_pos) ** 2, axis=-1), axis=-1)


def body_joints(ctx: CostContext) -> F64:
    """Mean squared body-joint angle error (rad^2)."""
    q = ctx.view.qpos[..., ctx.act_qpos[: ctx.n_body]]
    return np.mean((q - ctx.joint_pos[:, : ctx.n_body]) ** 2, axis=-1)


def centre_of_mass(ctx: CostContext) -> F64:
    """Squared horizontal centre-of-mass error (m^2): balance."""
    return np.sum((ctx.view.com[..., :2] - ctx.com[:, :2]) ** 2, axis=-1)


def planted_feet(ctx: CostContext) -> F64:
    """Squared position error (m^2) of the feet the reference stands on (``ctx.stance``), summed over
    them: a stance foot that lifts, rolls onto its toes or edge (its ankle frame rises) or slides; 0
    without stance flags. The tracked-link terms average a foot with every other link and hardly see it."""
    if ctx.stance is None:
        return np.zeros(ctx.view.qpos.shape[:-1])
    a = list(ANKLES)
    e = np.sum((ctx.view.link_pos[..., a, :] - ctx.link_pos[:, a, :]) ** 2, axis=-1)
    return np.sum(ctx.stance * e, axis=-1)


def object_position(ctx: CostContext) -> F64:
    """Squared object position error (m^2)."""
    o = ctx.object_qpos
    return np.sum((ctx.view.qpos[..., o:o + 3] - ctx.object_pos) ** 2, axis=-1)


def object_orientation(ctx: CostContext) -> F64:
    """Squared object orientation error (rad^2)."""
    o = ctx.object_qpos
    return _angle(ctx.view.qpos[..., o + 3:o + 7], ctx.object_quat) ** 2


def _in_object_frame(p: F64, pos: F64, quat: F64) -> F64:
    """Points ``p (..., k, 3)`` (world) in the frame of an object at ``pos (..., 3)``, ``quat (..., 4)``."""
    return quat_rotate(quat_conj(quat)[..., None, :], p - pos[..., None, :])


def hand_object(ctx: CostContext) -> F64:
    """Squared error (m^2) of each wrist's position in the object's frame against the reference's (the
    hand where the reference holds the object, wherever the object went), weighted by
    ``ctx.hand_weight`` and summed over the hands; 0 without weights."""
    if ctx.hand_weight is None:
        return np.zeros(ctx.view.qpos.shape[:-1])
    o, wr = ctx.object_qpos, list(WRISTS)
    q = ctx.view.qpos
    mine = _in_object_frame(ctx.view.link_pos[..., wr, :], q[..., o:o + 3], q[..., o + 3:o + 7])
    ref = _in_object_frame(ctx.link_pos[:, wr, :], ctx.object_pos, ctx.object_quat)
    return np.sum(ctx.hand_weight * np.sum((mine - ref) ** 2, axis=-1), axis=-1)


def _hand_sensors(ctx: CostContext) -> F64:
    """(B, n, 2, L, 4): per hand (left, right) and hand link, its contact sensor block [found, fx, fy, fz]
    (fx..fz the link's force on the object, N, world)."""
    n_links = len(names.HAND_CONTACT_LINKS)
    s = ctx.view.sensordata[..., ctx.contact_adr:ctx.contact_adr + 4 * n_links]
    return s.reshape(s.shape[:-1] + (2, n_links // 2, 4))


def hand_touching(ctx: CostContext) -> NDArray[np.bool_]:
    """(B, n, 2): whether any link of each hand touches the object (hand contact sensors)."""
    return (_hand_sensors(ctx)[..., 0] > 0).any(axis=-1)


def _hand_forces(ctx: CostContext) -> F64:
    """(B, n, 2): magnitude (N) of each hand's net force on the object (its links' contact sensors summed)."""
    return np.linalg.norm(_hand_sensors(ctx)[..., 1:].sum(axis=-2), axis=-1)


def grip(ctx: CostContext, force_n: float = 30.0) -> F64:
    """Squeeze shortfall of the hands expected on the object: ``sum_h (1 - min(1, |F_h| / force_n))^2``
    over the expected hands, ``F_h`` the hand's net force on the object (N); 0 where both press with at
    least ``force_n``."""
    short = 1.0 - np.minimum(1.0, _hand_forces(ctx) / force_n)
    return np.sum(ctx.hand_expected * short**2, axis=-1)


def missing_contact(ctx: CostContext) -> F64:
    """Hands expected on the object but touching nothing (count, 0-2)."""
    return np.sum(ctx.hand_expected & ~hand_touching(ctx), axis=-1).astype(np.float64)


def failure(ctx: CostContext, pelvis_m: float = 0.25, object_m: float = 0.30, pelvis_gravity: float = 0.8,
            object_gravity: float = 0.3, end_effector_m: float = 0.25, lost_steps: int = 10) -> F64:
    """1 from the first step where the rollout breaks a termination of the environment (the same terms and
    thresholds: `env.terminations`), else 0."""
    v, o = ctx.view, ctx.object_qpos
    bad = np.linalg.norm(v.qpos[..., :3] - ctx.root_pos, axis=-1) > pelvis_m
    bad |= np.linalg.norm(v.qpos[..., o:o + 3] - ctx.object_pos, axis=-1) > object_m
    bad |= np.abs(_gravity_z(v.qpos[..., 3:7]) - _gravity_z(ctx.root_quat)) > pelvis_gravity
    bad |= np.abs(_gravity_z(v.qpos[..., o + 3:o + 7]) - _gravity_z(ctx.object_quat)) > object_gravity
    ends = list(ANKLES + WRISTS)
    bad |= (np.abs(v.link_pos[..., ends, 2] - ctx.link_pos[:, ends, 2]) > end_effector_m).any(axis=-1)
    lost = ctx.hand_expected.any(axis=-1) & ~(ctx.hand_expected & hand_touching(ctx)).any(axis=-1)
    streak = np.full(lost.shape[0], float(ctx.lost_steps))
    for j in range(lost.shape[1]):
        streak = (streak + 1.0) * lost[:, j]
        bad[:, j] |= streak >= lost_steps
    return np.maximum.accumulate(bad, axis=-1).astype(np.float64)


def _gravity_z(q: F64) -> F64:
    """z component of world gravity (0, 0, -1) in the frame of unit quaternion ``q (..., 4)`` (w, x, y, z)."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return -(1.0 - 2.0 * (x * x + y * y))


def default_cost() -> dict[str, CostTerm]:
    """Weights per term (per control step): tracking at the scale of centimetres and degrees, balance
    and contact, and a failure penalty that dominates every tracking error."""
    return {
        "root_position": CostTerm(root_position, 30.0),
        "root_orientation": CostTerm(root_orientation, 5.0),
        "body_positions": CostTerm(body_positions, 10.0),
        "body_joints": CostTerm(body_joints, 0.5),
        "centre_of_mass": CostTerm(centre_of_mass, 30.0),
        "planted_feet": CostTerm(planted_feet, 30.0),  # stance feet flat (docs/stages.md, `feasible`)
        "object_position": CostTerm(object_position, 20.0),
        "object_orientation": CostTerm(object_orientation, 2.0),
        "hand_object": CostTerm(hand_object, 200.0),
        "missing_contact": CostTerm(missing_contact, 0.05),
        "grip": CostTerm(grip, 2.0),  # both hands on the box more often (docs/stages.md, `feasible`)
        "failure": CostTerm(failure, 1e3),
    }


def evaluate(terms: Mapping[str, CostTerm], ctx: CostContext) -> tuple[F64, dict[str, F64]]:
    """Total cost per rollout ``(B,)`` and each term's weighted sum ``{name: (B,)}``."""
    parts = {k: t.weight * t(ctx).sum(axis=-1) for k, t in terms.items() if t.weight != 0.0}
    total = np.sum(list(parts.values()), axis=0) if parts else np.zeros(ctx.view.qpos.shape[0])
    return total, parts
