"""Stage ``train`` (whole dataset): one PPO tracking policy over every train reference and object.

Inputs: every ``annotate`` artifact; the ``train`` split (by captured clip, see
``annotate.test_clips``) is used. The environment is :class:`env.TrackingEnv`
(paper MDP, reference state initialisation with adaptive sampling, early
termination, per-world randomisation, worlds assigned to objects in proportion
to their reference frames); the learner is :mod:`policies` (PPO, asymmetric
actor-critic, SimBaV2 or MLP, Muon + AdamW; the update runs in bf16 only where the
hardware runs bf16 fast, see :mod:`policies.precision`).

Resumable: checkpoints go to the artifact's scratch folder (keyed by the
content key, :meth:`pipeline.store.ArtifactWriter.scratch_dir`), so a killed
training re-run with the same key resumes from its last checkpoint and
continues its curves; the folder is removed once the artifact is published.

Outputs (`schemas.train.TrainedPolicy`): ``policy.pt`` (trained), ``policy_init.pt`` (the same network at
initialisation: the untrained baseline ``evaluate`` reports), ``actor.onnx``
(deterministic actor, observation normalisation baked in, metadata: joint
order, action scale, PD gains, observation layout), table ``curves`` (one row
per iteration) and ``curves.csv``, ``training_curves.png``, ``tensorboard/``
(event files). Attrs: the environment's observation layout and action
definition, the train references.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import shutil
import time
from typing import Literal

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from pydantic import Field

from env.config import EnvConfig, RandomizationConfig
from env.references import ReferenceBank, ReferenceError, read_plans, read_references
from env.tracking import TrackingEnv
from models.robot import names
from pipeline.stage import Inputs, Metrics, StageError, StageParams
from pipeline.store import ArtifactWriter
from policies.config import ActorCriticConfig, NetworkConfig, PPOConfig, TrainerConfig
from policies.export import export_actor_onnx
from policies.io import save_policy
from policies.precision import cpu_description
from policies.trainer import Trainer, curves_to_columns
from schemas.train import TrainedPolicy

__all__ = ["Params", "run", "HEADLINE", "SCHEMA", "load_bank", "make_env", "trainer_config", "policy_metadata",
           "plot_curves", "iteration_seconds"]

log = logging.getLogger(__name__)

SCHEMA = TrainedPolicy.SCHEMA
HEADLINE = ("iterations", "minutes", "precision", "collect_s_per_iter", "update_s_per_iter", "reward_per_step",
            "episode_length_s")


class Params(StageParams):
    worlds: int = Field(64, gt=0, description="parallel worlds")
    backend: Literal["cpu", "warp"] = "cpu"
    threads: int = Field(2, gt=0, description="CPU backend threads")
    seed: int = 0
    iterations: int = Field(40, gt=0)
    time_budget_min: float | None = Field(None, gt=0, description="stop after this many minutes (None: no limit)")
    steps_per_env: int = Field(24, gt=0)
    epochs: int = Field(5, gt=0)
    minibatches: int = Field(4, gt=0)
    learning_rate: float = Field(1e-3, gt=0)
    entropy_coef: float = Field(0.005, ge=0)
    network: Literal["simbav2", "mlp"] = "simbav2"
    optimizer: Literal["muon", "adamw"] = "muon"
    actor_hidden: int = Field(512, gt=0)
    actor_blocks: int = Field(1, gt=0)
    critic_hidden: int = Field(1024, gt=0)
    critic_blocks: int = Field(2, gt=0)
    latent: int = Field(128, gt=0, description="per-group encoder width (critic: twice this)")
    init_noise_std: float = Field(0.5, gt=0)
    precision: Literal["auto", "fp32", "bf16"] = Field(
        "auto", description="update precision; auto: bf16 only where a probe finds it faster (policies.precision)")
    checkpoint_every: int = Field(10, ge=0)
    references: Literal["kinematic", "feasible"] = Field(
        "kinematic", description="kinematic: the annotate references; feasible: the references whose plan succeeded "
        "(the plan's executed PD targets are the action reference: a zero action replays the plan)")
    randomize: bool = True
    max_episode_s: float | None = Field(None, gt=0)


def load_feasible_bank(arts: dict, split: str | None) -> tuple[ReferenceBank, int]:
    """The successful plans of ``split`` (None: all) from ``feasible`` artifacts, and how many of the split's
    plans failed (left out)."""
    try:
        plans = {u: p for u, p in read_plans(arts).items() if split is None or p.split == split}
        ok = {u: p for u, p in plans.items() if p.success}
        if not ok:
            raise StageError(f"no successful plan among the {len(plans)} feasible references of split {split!r} "
                             "(plan more references, or set train.references=kinematic)")
        return ReferenceBank.from_references(ok), len(plans) - len(ok)
    except ReferenceError as e:
        raise StageError(str(e)) from e


def load_bank(arts: dict, split: str | None) -> ReferenceBank:
    """References of ``split`` (None: all) from ``annotate`` artifacts."""
    try:
        refs = read_references(arts)
        sel = {u: r for u, r in refs.items() if split is None or r.split == split}
        if not sel:
            raise StageError(f"no annotate references in split {split!r}")
        return ReferenceBank.from_references(sel)
    except ReferenceError as e:
        raise StageError(str(e)) from e


def make_env(bank: ReferenceBank, p: Params, **kw) -> TrackingEnv:
    cfg = EnvConfig(num_worlds=p.worlds, backend=p.backend, threads=p.threads, seed=p.seed,
                    max_episode_s=p.max_episode_s, randomization=RandomizationConfig(enabled=p.randomize))
    return TrackingEnv(bank, cfg, **kw)


def trainer_config(p: Params) -> TrainerConfig:
    model = ActorCriticConfig(
        actor=NetworkConfig(p.network, hidden=p.actor_hidden, blocks=p.actor_blocks, latent=p.latent),
        critic=NetworkConfig(p.network, hidden=p.critic_hidden, blocks=p.critic_blocks, latent=2 * p.latent),
        init_noise_std=p.init_noise_std)
    ppo = PPOConfig(num_epochs=p.epochs, num_minibatches=p.minibatches, learning_rate=p.learning_rate,
                    entropy_coef=p.entropy_coef, optimizer=p.optimizer, precision=p.precision)
    budget = p.time_budget_min * 60.0 if p.time_budget_min else None
    return TrainerConfig(iterations=p.iterations, steps_per_env=p.steps_per_env, checkpoint_every=p.checkpoint_every,
                         seed=p.seed, time_budget_s=budget, ppo=ppo, model=model)


def policy_metadata(env: TrackingEnv) -> dict:
    """What a deployment needs next to the actor: joint order, action definition, PD gains, observation layout."""
    return {
        "joint_order": list(names.ACTUATORS),
        "action": "q* = q_ref(t+1) + action_scale * clip(a, -clip, clip), clipped to ctrl_range",
        "action_scale": env.action_scale.tolist(), "action_clip": env.cfg.action.clip,
        "ctrl_range": env.index.ctrl_range.tolist(),
        "pd_kp": env.index.kp.tolist(), "pd_kd": env.index.kd.tolist(),
        "control_hz": 1.0 / env.dt, "physics_substeps": env.backend.substeps,
        "observation_layout": env.obs_layout(), "actor_obs_dims": env.actor_obs_dims,
        "critic_obs_dims": env.critic_obs_dims, "future_frames": list(env.cfg.future_frames),
    }


def plot_curves(curves: pd.DataFrame, path, title: str = "PPO training") -> None:
    """Mean reward per step, mean episode length and KL / learning rate against iteration."""
    fig = Figure(figsize=(12, 3.4))
    axes = fig.subplots(1, 3)
    it = curves["iteration"]
    for ax, col, label in ((axes[0], "mean_reward", "mean reward / step"),
                           (axes[1], "episode_length", "episode length (steps)")):
        if col in curves:
            y = curves[col].astype(float)
            ax.plot(it, y, alpha=0.35, label="raw")
            ax.plot(it, y.ewm(span=50, ignore_na=True).mean(), label="EMA (span 50)")
            ax.set_ylabel(label)
            ax.legend()
    if "kl" in curves:
        axes[2].plot(it, curves["kl"], label="KL")
        axes[2].set_yscale("log")
        ax2 = axes[2].twinx()
        ax2.plot(it, curves["lr"], color="C3", label="lr")
        ax2.set_yscale("log")
        axes[2].set_ylabel("KL (blue) / lr (red)")
    for ax in axes:
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def iteration_seconds(curves: pd.DataFrame) -> dict[str, float]:
    """Mean collect and update seconds per iteration, the first iteration left out when there are more
    (it pays for allocation and warm-up)."""
    rows = curves.iloc[1:] if len(curves) > 1 else curves
    return {"collect_s_per_iter": float(rows["collect_s"].mean()), "update_s_per_iter": float(rows["update_s"].mean())}


def run(inputs: Inputs, params: Params, out: ArtifactWriter) -> Metrics:
    left_out = 0
    if params.references == "feasible":
        bank, left_out = load_feasible_bank(inputs.all("feasible") if "feasible" in inputs.stages else {}, "train")
    else:
        bank = load_bank(inputs.all("annotate"), "train")
    env = make_env(bank, params)
    try:
        cfg = trainer_config(params)
        scratch = out.scratch_dir()
        trainer = Trainer(env, cfg, log_dir=scratch)
        init_state = copy.deepcopy(trainer.model.state_dict())
        if trainer.resume():
            log.info("train: resumed at iteration %d from %s", trainer.iteration, scratch)
        t0 = time.perf_counter()
        curves = trainer.train()
        log.info("train: %d iterations in %.1f min (this attempt)", trainer.iteration, (time.perf_counter() - t0) / 60)
        if not curves:
            raise StageError("train: no iteration completed")
        meta = policy_metadata(env)
        init = copy.deepcopy(trainer.model)
        init.load_state_dict(init_state)
        table = pd.DataFrame(curves_to_columns(curves))
        tb = scratch / "tb"
        n_actor = sum(p.numel() for p in trainer.model.actor.parameters())
        n_critic = sum(p.numel() for p in trainer.model.critic.parameters())
        TrainedPolicy(
            policy=lambda path: save_policy(trainer.model, path, meta),
            policy_init=lambda path: save_policy(init, path, meta),
            actor_onnx=lambda path: export_actor_onnx(trainer.model, path, metadata=meta),
            curves=table, curves_csv=trainer.write_curves_csv,
            curves_figure=lambda path: plot_curves(table, path, f"PPO on {bank.num_references} train references "
                                                                f"({params.network} + {params.optimizer})"),
            tensorboard=(lambda path: shutil.copytree(tb, path)) if tb.exists() else None,
            references=list(bank.units), objects=sorted(set(bank.objects)), world_objects=list(env.world_objects),
            policy_meta=meta, actor_params=n_actor, critic_params=n_critic, trainer=dataclasses.asdict(cfg),
        ).write(out)
        last = curves[-1]
        tail = table.tail(max(1, len(table) // 10))
        return {
            "iterations": int(trainer.iteration), "minutes": float(trainer.wall_time / 60.0),
            "env_steps": int(last["env_steps"]), "worlds": env.num_envs,
            "reward_per_step": float(tail["mean_reward"].mean()),
            "episode_length_s": float(np.nanmean(tail["episode_length"].astype(float))) * env.dt,
            "steps_per_s": float(table["steps_per_s"].mean()),
            **iteration_seconds(table),
            **trainer.ppo.precision.as_metrics(),
            "cpu": cpu_description()["model"], "cpu_native_bf16": bool(cpu_description()["native_bf16"]),
            "actor_params": int(n_actor), "critic_params": int(n_critic),
            "train_references": bank.num_references, "references": params.references,
            "failed_plans_left_out": int(left_out),
            "train_hours": float((bank.length - 1).sum()) / bank.fps / 3600.0,
        }
    finally:
        env.close()

