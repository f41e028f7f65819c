"""Stage ``export`` (whole dataset): the physically executed rollouts of the trained policy, as a dataset.

For every reference of both splits, ``rollouts_per_reference`` episodes of the
trained policy (deterministic actions, from the reference's first frame):
rollout 0 without randomisation or reset noise, rollouts 1.. with both (the
training ranges, seed ``seed + r``) when ``randomize`` is on. Only successful
episodes are kept by default (``keep: success``): physically consistent data.

Dataset (`schemas.export.Rollouts`; world frame z up, metres, seconds, radians,
quaternions w x y z; one row per executed frame, frame 0 the initial state;
ragged over episodes with ``episode_offsets (E + 1,)``, Blosc-zstd + shuffle,
chunks of 4096 frames):

=======================  =====================================================
``robot_qpos (F, 60)``   root xyz, root wxyz, ``names.ROBOT_JOINTS`` (rad)
``robot_qvel (F, 59)``   MuJoCo free-joint convention (root linear world,
                         angular pelvis frame), joints rad/s
``actions (F, 41)``      policy outputs (clipped), ``names.ACTUATORS``; row 0 zero
``joint_targets (F, 41)`` PD targets sent to the actuators (rad)
``object_pose (F, 7)``   object pose; ``object_vel (F, 6)`` linear, angular (world)
``link_pos/link_quat``   ``names.TRACKED_LINKS`` frames (F, 16, 3 / 4)
``hand_link_pos``        ``names.HAND_CONTACT_LINKS`` frame positions (F, 24, 3)
``contact_flags (F, 24)`` measured hand-link/object contact (bool)
``contact_force (F, 24, 3)`` net force each hand link exerts on the object (N, world)
``contact_force_norm``   its magnitude (F, 24)
``ref_contact_label``    the reference's per-link labels {-1, 0, 1} (F, 16)
``rewards (F, K)``       the step's weighted reward terms (``reward_names``); row 0 zero
=======================  =====================================================

Successful ``feasible`` plans join the dataset as episodes with ``source:
planner`` (the executed trajectory, the plan's PD targets as ``joint_targets``,
zero ``actions`` and ``rewards``), beside the policy's (``source: policy``).

Table ``episodes`` (Parquet): episode, source, reference, clip, object, split, rollout,
seed, randomized, start, stop, frames, duration_s, success, progress,
termination, policy_key, and the clip-balanced tracking errors of the episode.
Also ``DATACARD.md`` (counts, hours, per-object table, the fields with units
and frames, the exact DAG keys) and ``lerobot/``: the same episodes in the
LeRobot v3.0 dataset layout (`schemas.lerobot`: ``data/chunk-000/file-000.parquet``,
``meta/info.json``, ``meta/tasks.parquet``, ``meta/episodes/chunk-000/file-000.parquet``,
``meta/stats.json``; ``observation.state`` = robot qpos + qvel, ``action`` = joint targets).
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Literal

import numpy as np
import pandas as pd
import torch
from pydantic import Field

from env.config import EnvConfig, RandomizationConfig, ResetConfig
from env.episodes import run_episodes
from env.references import ReferenceBank, ReferenceError, read_references
from env.tracking import TrackingEnv
from models.kinematics import RobotKinematics, full_qpos
from models.robot import names
from pipeline.stage import Inputs, Metrics, StageError, StageParams
from pipeline.store import ArtifactWriter
from policies.io import PolicyFileError, load_policy
from schemas import SchemaError
from schemas.export import EPISODE_COLUMNS, EpisodeFrames, Rollouts
from schemas.lerobot import features, write_lerobot
from schemas.plan import Plan
from schemas.train import TrainedPolicy

__all__ = ["Params", "run", "HEADLINE", "SCHEMA", "Episode", "rollout_episodes"]

log = logging.getLogger(__name__)

SCHEMA = Rollouts.SCHEMA
HEADLINE = ("episodes", "hours", "success_fraction")


class Params(StageParams):
    rollouts_per_reference: int = Field(1, gt=0)
    randomize: bool = Field(True, description="rollouts after the first use reset noise and domain randomisation")
    keep: Literal["success", "all"] = "success"
    seed: int = 1000
    threads: int = Field(2, gt=0)
    backend: Literal["cpu", "warp"] = "cpu"
    max_seconds: float | None = Field(None, gt=0, description="cap on each episode (None: the whole reference)")


@dataclasses.dataclass
class Episode:
    """One rollout: its per-frame arrays and what the ``episodes`` table says of it."""

    data: EpisodeFrames
    reference: str
    object: str
    split: str
    success: bool
    progress: float
    termination: str
    errors: dict[str, float]
    rollout: int = 0
    seed: int = 0
    randomized: bool = False
    source: str = "policy"


def reward_names() -> list[str]:
    """The reward terms of the rollouts' environment (``EnvConfig``'s default table, in its order)."""
    return list(EnvConfig().rewards)


def _empty_frames() -> EpisodeFrames:
    """Zero frames with each array's trailing shape (the dataset of a run that kept no episode)."""
    nl, nh, na = len(names.TRACKED_LINKS), len(names.HAND_CONTACT_LINKS), len(names.ACTUATORS)
    z = np.zeros
    return EpisodeFrames(
        robot_qpos=z((0, names.NQ_ROBOT)), robot_qvel=z((0, names.NV_ROBOT)), actions=z((0, na)),
        joint_targets=z((0, na)), object_pose=z((0, 7)), object_vel=z((0, 6)), link_pos=z((0, nl, 3)),
        link_quat=z((0, nl, 4)), hand_link_pos=z((0, nh, 3)), contact_flags=z((0, nh), bool),
        contact_force=z((0, nh, 3)), contact_force_norm=z((0, nh)), ref_contact_label=z((0, nl), np.int8),
        rewards=z((0, len(reward_names())), np.float32))


def rollout_episodes(env: TrackingEnv, model, max_steps: int | None = None) -> list[Episode]:
    """One deterministic episode per world (:func:`env.episodes.run_episodes`), recording every frame
    (``hand_link_pos`` is left for forward kinematics) and the weighted reward terms of every step."""
    n, b, ix = env.num_envs, env.bank, env.index
    rec: list[dict[str, torch.Tensor]] = []
    nh = len(names.HAND_CONTACT_LINKS)

    terms = list(env.cfg.rewards)
    if terms != reward_names():
        raise ValueError(f"export: the environment's reward terms {terms} differ from {reward_names()}")

    def record(action: torch.Tensor, target: torch.Tensor, rewards: dict[str, torch.Tensor] | None) -> None:
        s, c = env.backend.state(), env.ctx
        q, v = s.qpos.float(), s.qvel.float()
        sens = s.sensordata.float()[:, ix.contact: ix.contact + 4 * nh].reshape(n, nh, 4)
        rows = b.rows(env.ref, env.t)
        frame = dict(robot_qpos=q[:, : names.NQ_ROBOT], robot_qvel=v[:, : names.NV_ROBOT], actions=action,
                     joint_targets=target, object_pose=torch.cat([c.object_pos, c.object_quat], -1),
                     object_vel=c.object_vel, link_pos=c.link_pos, link_quat=c.link_quat,
                     contact_flags=c.link_contact, contact_force=sens[..., 1:], contact_force_norm=c.link_force,
                     ref_contact_label=b.take("contact_label", rows),
                     rewards=torch.zeros(n, len(terms)) if rewards is None else
                     torch.stack([rewards[k].float() for k in terms], -1))
        rec.append({k: x.detach().cpu().clone() for k, x in frame.items()})

    model = model.to(env.device)
    res = run_episodes(env, model.act_deterministic, max_steps, record=record)
    stacked = {k: torch.stack([r[k] for r in rec], dim=1) for k in rec[0]}  # (n, steps+1, ...)
    out = []
    for i in range(n):
        e = int(res.steps[i]) + 1  # frame 0 plus every executed step
        ref = int(env.world_refs[i].item())
        frames = EpisodeFrames(**{k: v[i, :e].numpy() for k, v in stacked.items()})
        out.append(Episode(frames, reference=b.units[ref], object=b.objects[ref], split=b.splits[ref],
                           success=bool(res.success[i]),
                           progress=float(res.end_t[i]) / max(1, int(b.length[ref].item()) - 1),
                           termination=res.reason[i], errors={k: float(v[i]) for k, v in res.error_mean.items()}))
    return out


def planner_episodes(plans: dict[str, Plan]) -> list[Episode]:
    """The successful plans as episodes (``source: planner``): the executed states, the plan's PD targets as
    ``joint_targets`` and zero ``actions`` (no policy acted)."""
    nh = len(names.HAND_CONTACT_LINKS)
    out = []
    for unit, p in sorted(plans.items()):
        if not p.success:
            continue
        n = p.executed_frames
        q = full_qpos(p.exec_qpos, p.exec_finger_qpos)
        v = np.zeros((n, names.NV_ROBOT))
        v[:, :6] = p.exec_qvel[:, :6]
        v[:, [i - 1 for i in names.BODY_QPOS_INDEX]] = p.exec_qvel[:, 6:]
        v[:, [i - 1 for i in names.HAND_QPOS_INDEX]] = p.exec_finger_qvel
        force = np.asarray(p.contact_force, np.float32).reshape(n, nh, 3)
        f32 = np.float32
        frames = EpisodeFrames(
            robot_qpos=q.astype(f32), robot_qvel=v.astype(f32), actions=np.zeros((n, len(names.ACTUATORS)), f32),
            joint_targets=np.asarray(p.ctrl, f32), object_pose=np.asarray(p.exec_object_pose, f32),
            object_vel=np.asarray(p.exec_object_vel, f32), link_pos=np.asarray(p.exec_link_pos, f32),
            link_quat=np.asarray(p.exec_link_quat, f32), contact_flags=np.asarray(p.contact_found, bool),
            contact_force=force, contact_force_norm=np.linalg.norm(force, axis=-1),
            ref_contact_label=np.asarray(p.contact_label[:n], np.int8),
            rewards=np.zeros((n, len(reward_names())), f32))
        out.append(Episode(frames, reference=unit, object=p.object, split=p.split, success=True, progress=1.0,
                           termination="end_of_reference", errors=dict(p.errors), source="planner"))
    return out


def _datacard(idx: pd.DataFrame, keys: dict, params: Params, fps: float, total: int) -> str:
    n_plan = int((idx.source == "planner").sum()) if len(idx) else 0
    lines = ["# Weave rollout dataset", "",
             f"Physically executed trajectories in MuJoCo ({fps:g} Hz control, 200 Hz physics), with per-link "
             "contact annotations: the trained tracking policy's rollouts (`source: policy`) and the sampling "
             "planner's successful plans (`source: planner`, executed with no assistance on the same model).", "",
             f"* policy episodes kept: **{len(idx) - n_plan}** of {total} rolled out (keep = `{params.keep}`)",
             f"* planner episodes: **{n_plan}**",
             f"* hours: **{idx.duration_s.sum() / 3600:.3f}**, frames: {int(idx.frames.sum())}",
             f"* successful episodes (reached the end of their reference): {int(idx.success.sum()) if len(idx) else 0}",
             f"* rollouts per reference: {params.rollouts_per_reference} "
             f"(randomised after the first: {params.randomize})",
             "", "## Per object", "", "| object | split | episodes | hours | success |", "|---|---|---|---|---|"]
    for (o, s), g in idx.groupby(["object", "split"]):
        lines.append(f"| {o} | {s} | {len(g)} | {g.duration_s.sum() / 3600:.4f} | {g.success.mean():.2f} |")
    lines += ["", "## Fields (one row per executed frame; ragged with `episode_offsets`)", "",
              "| field | units | frame | description |", "|---|---|---|---|"]
    for k, (attrs, _) in Rollouts.array_doc().items():
        if k in Rollouts.frame_fields():
            lines.append(f"| `{k}` | {attrs['units']} | {attrs['frame']} | {attrs['description']} |")
    lines += ["", "Quaternions are (w, x, y, z). Joint and link orders: `models.robot.names` (also in the Zarr attrs).",
              "", "## Provenance (content keys)", ""]
    for k, v in keys.items():
        lines.append(f"* `{k}`: `{v}`")
    return "\n".join(lines) + "\n"


def _rollouts(bank: ReferenceBank, model, params: Params, steps: int | None) -> tuple[list[Episode], int, int]:
    """Every rollout of every reference; returns (kept episodes, episodes rolled out, successes)."""
    episodes, total, n_success = [], 0, 0
    for r in range(params.rollouts_per_reference):
        rand = params.randomize and r > 0
        cfg = EnvConfig(backend=params.backend, threads=params.threads, seed=params.seed + r, auto_reset=False,
                        reset=ResetConfig() if rand else ResetConfig.none(),
                        randomization=RandomizationConfig(enabled=rand))
        env = TrackingEnv(bank, cfg, world_refs=list(range(bank.num_references)))
        try:
            eps = rollout_episodes(env, model, steps)
        finally:
            env.close()
        for ep in eps:
            ep.rollout, ep.seed, ep.randomized = r, params.seed + r, rand
        total += len(eps)
        n_success += sum(e.success for e in eps)
        episodes += [e for e in eps if params.keep == "all" or e.success]
    return episodes, total, n_success


def _plans(inputs: Inputs) -> dict[str, Plan]:
    if "feasible" not in inputs.stages:
        return {}
    try:
        return {u: Plan.read(a) for u, a in inputs.all("feasible").items()}
    except SchemaError as e:
        raise StageError(f"export: {e}") from e


def run(inputs: Inputs, params: Params, out: ArtifactWriter) -> Metrics:
    train = inputs.one("train")
    arts = inputs.all("annotate")
    if not arts:
        raise StageError("export: no annotate references")
    try:
        refs = read_references(arts)
        bank = ReferenceBank.from_references(refs)
    except ReferenceError as e:
        raise StageError(str(e)) from e
    try:
        model, _ = load_policy(TrainedPolicy.stored_policy(train, "trained"))
    except (SchemaError, PolicyFileError) as e:
        raise StageError(f"export: {e}") from e
    steps = int(round(params.max_seconds * bank.fps)) if params.max_seconds else None
    episodes, total, n_success = _rollouts(bank, model, params, steps)
    planned = planner_episodes(_plans(inputs))
    log.info("export: kept %d of %d policy episodes, %d planner episodes", len(episodes), total, len(planned))
    episodes = planned + episodes
    fk = RobotKinematics(links=names.HAND_CONTACT_LINKS, sites=())
    rows, start = [], 0
    for e in episodes:
        e.data.hand_link_pos = fk(e.data.robot_qpos.astype(np.float64)).link_pos.astype(np.float32)
        f = e.data.frames
        name = f"{e.reference}__plan" if e.source == "planner" else f"{e.reference}__r{e.rollout}"
        rows.append({"episode": name, "source": e.source, "reference": e.reference,
                     "clip": refs[e.reference].clip, "object": e.object, "split": e.split, "rollout": e.rollout,
                     "seed": e.seed, "randomized": e.randomized, "start": start, "stop": start + f, "frames": f,
                     "duration_s": (f - 1) / bank.fps, "success": e.success, "progress": e.progress,
                     "termination": e.termination, "policy_key": train.key, **e.errors})
        start += f
    idx = pd.DataFrame(rows, columns=list(EPISODE_COLUMNS) + (list(episodes[0].errors) if episodes else []))
    keys = {"export": out.key, "train": train.key, **{f"annotate/{u}": a.key for u, a in sorted(arts.items())}}
    frames = [e.data for e in episodes]
    lerobot = features(names.ROBOT_JOINTS, names.ACTUATORS, names.HAND_CONTACT_LINKS, names.TRACKED_LINKS)
    Rollouts(
        **Rollouts.concat(frames, _empty_frames()), episodes=idx,
        datacard=_datacard(idx, keys, params, bank.fps, total),
        lerobot=lambda path: write_lerobot(path, frames, idx, bank.fps, lerobot),
        fps=bank.fps, joint_names=list(names.ROBOT_JOINTS), actuators=list(names.ACTUATORS),
        links=list(names.TRACKED_LINKS), hand_links=list(names.HAND_CONTACT_LINKS), reward_names=reward_names(),
        policy_key=train.key,
        keep=params.keep,
    ).write(out)
    by_obj = {o: int(n) for o, n in idx.groupby("object").size().items()} if len(idx) else {}
    return {"episodes": int(len(idx)), "rolled_out": int(total), "frames": int(idx.frames.sum()) if len(idx) else 0,
            "hours": float(idx.duration_s.sum() / 3600.0) if len(idx) else 0.0,
            "success_fraction": float(n_success / max(1, total)),
            "planner_episodes": int(len(planned)), "policy_successes": int(n_success),
            "episodes_per_object": by_obj}
