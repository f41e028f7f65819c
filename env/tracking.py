"""The reference-tracking environment: N worlds, torch tensors in and out.

``TrackingEnv(bank, cfg)`` runs one policy's worlds over the references of a
:class:`~env.references.ReferenceBank` (many objects in one batch). Each
world holds one object for its lifetime; worlds are assigned to objects in
proportion to the objects' total reference frames (at least one world each
when there are enough worlds), and a world only draws references of its own
object. The MDP is documented in :mod:`env.config` (actions),
:mod:`env.observations`, :mod:`env.rewards`, :mod:`env.terminations`
and :mod:`env.sampling`; the physics in :mod:`env.backend`, which world
simulates what in :mod:`env.worlds`.

One control step (50 Hz):

1. ``q* = clip(q̄_{t+1} + scale ⊙ clip(a))`` is applied for 4 physics substeps, ``q̄`` the
   reference's action reference (its ``ctrl``: its joint angles, or a plan's executed targets);
2. the measured state at ``t + 1`` is compared with reference frame ``t + 1``:
   rewards, terminations (``terminated``), end of reference or of
   ``max_episode_s`` (``truncated``), non-finite state (``terminated``, counted
   in ``nan_resets``);
3. finished worlds are reset by reference state initialisation at a sampled
   start (robot and object from the reference, small noise, fresh
   randomisation) unless ``auto_reset`` is off;
4. observations of the (post-reset) state are returned; ``info
   ["final_critic_obs"]`` holds, in the rows of truncated worlds, the critic
   observations of their pre-reset state (bootstrap values; they are computed
   only when some world was truncated), ``info["episode"]`` per-episode
   means of the finished episodes (reward-term sums, length, termination
   fractions), ``info["reward_terms"]`` the step's weighted reward terms
   (``{term: (N,)}``, summing to the reward before the NaN mask).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor

from env.backend import Backend
from env.config import EnvConfig
from env.context import StepContext
from env.observations import ObsContext
from env.randomization import sample_params
from env.references import ReferenceBank
from env.sampling import AdaptiveSampler
from env.surface import SurfaceGrids
from env.terminations import lost_contact_now
from env.tmath import quat_err_angle, quat_mul, quat_rotate, quat_rotate_inv
from env.worlds import assign_objects, make_backend, torch_threads
from models import objects
from models.geometry.bps import bps_descriptor
from models.robot import names
from models.scene import home_ctrl
from policies.env import Obs

__all__ = ["TrackingEnv", "assign_objects", "make_backend"]

log = logging.getLogger(__name__)

N_TIPS = len(names.FINGERTIP_SITES)
N_HAND_LINKS = len(names.HAND_CONTACT_LINKS)


class TrackingEnv:
    """See the module docstring. ``world_refs`` fixes one reference per world (evaluation)."""

    num_actions = len(names.ACTUATORS)

    def __init__(self, bank: ReferenceBank, cfg: EnvConfig | None = None, *, world_refs: Sequence[int] | None = None,
                 backend: Backend | None = None) -> None:
        self.cfg = cfg = cfg or EnvConfig()
        self.bank = bank
        if world_refs is not None:
            self.world_refs = torch.as_tensor(list(world_refs), dtype=torch.long)
            world_objects = [bank.objects[r] for r in self.world_refs.tolist()]
        else:
            self.world_refs = None
            world_objects = assign_objects(bank, cfg.num_worlds)
        for o in set(world_objects):
            if o not in objects.names():
                raise ValueError(f"object {o!r} of the references is not in the object library")
        self.world_objects = tuple(world_objects)
        self.num_envs = n = len(world_objects)
        if backend is None:
            backend = make_backend(cfg.backend, world_objects, cfg.threads, cfg.cuda_graphs)
        self.backend = backend
        self.index = self.backend.index  # type: ignore[attr-defined]
        self.dt = float(1.0 / bank.fps)
        self.gen = torch.Generator().manual_seed(int(cfg.seed))
        obj_names = sorted(set(world_objects))
        self.surface = SurfaceGrids(obj_names, cfg.sdf_spacing, cfg.sdf_padding)
        self.world_obj = torch.tensor([obj_names.index(o) for o in world_objects], dtype=torch.long)
        bps = torch.stack([torch.from_numpy(bps_descriptor(objects.get(o), cfg.bps_points)) for o in obj_names])
        self.bps = bps[self.world_obj]
        self.sampler = AdaptiveSampler(bank, cfg.sampling, obj_names)
        self.action_scale = torch.tensor(cfg.action.scale(), dtype=torch.float32)
        ix = self.index
        self.ctrl_lo = torch.tensor(ix.ctrl_range[:, 0], dtype=torch.float32)
        self.ctrl_hi = torch.tensor(ix.ctrl_range[:, 1], dtype=torch.float32)
        lim = torch.tensor(ix.body_limits, dtype=torch.float32)
        mid, half = lim.mean(-1), (lim[:, 1] - lim[:, 0]) / 2 * cfg.soft_limit_factor
        self.body_soft_limits = torch.stack([mid - half, mid + half], dim=-1)
        self.default_joint_pos = torch.tensor(home_ctrl(), dtype=torch.float32)
        self.act_qpos = torch.as_tensor(ix.act_qpos, dtype=torch.long)
        self.act_qvel = torch.as_tensor(ix.act_qvel, dtype=torch.long)
        self.future = torch.tensor(cfg.future_frames, dtype=torch.long)
        self.max_steps = int(round(cfg.max_episode_s * bank.fps)) if cfg.max_episode_s else None
        # per-world episode state
        self.ref = torch.zeros(n, dtype=torch.long)
        self.t = torch.zeros(n, dtype=torch.long)
        self.start = torch.zeros(n, dtype=torch.long)
        self.steps = torch.zeros(n, dtype=torch.long)
        self.action = torch.zeros(n, self.num_actions)
        self.prev_action = torch.zeros(n, self.num_actions)
        self.contact_lost = torch.zeros(n, dtype=torch.long)
        self.prev_link_pos = torch.zeros(n, len(names.TRACKED_LINKS), 3)
        self.ep_sums = {k: torch.zeros(n) for k in cfg.rewards}
        self.nan_resets = 0
        self.ctx: StepContext | None = None
        self.target = torch.zeros(n, self.num_actions)  # the PD targets of the last step (rad)
        self._obs: Obs | None = None
        self.device = torch.device(getattr(self.backend, "device", "cpu"))
        if self.device.type != "cpu":
            self._to_device()

    def _to_device(self) -> None:
        """Keep every per-world tensor, the references and the surface grids on the backend's device
        (the sampler and the randomisation draw on the CPU generator and are moved per reset)."""
        d = self.device
        self.bank = self.bank.to(d)
        self.surface.to(d)
        for k in ("world_obj", "bps", "action_scale", "ctrl_lo", "ctrl_hi", "body_soft_limits", "default_joint_pos",
                  "act_qpos", "act_qvel", "future", "ref", "t", "start", "steps", "action", "prev_action",
                  "contact_lost", "prev_link_pos", "target"):
            setattr(self, k, getattr(self, k).to(d))
        if self.world_refs is not None:
            self.world_refs = self.world_refs.to(d)
        self.ep_sums = {k: v.to(d) for k, v in self.ep_sums.items()}

    # ---- dimensions --------------------------------------------------------------
    def _ensure_obs(self) -> Obs:
        if self._obs is None:
            self.reset()
        assert self._obs is not None
        return self._obs

    @property
    def actor_obs_dims(self) -> dict[str, int]:
        return {k: int(v.shape[-1]) for k, v in self._ensure_obs().actor.items()}

    @property
    def critic_obs_dims(self) -> dict[str, int]:
        return {k: int(v.shape[-1]) for k, v in self._ensure_obs().critic.items()}

    def obs_layout(self) -> dict[str, dict[str, list[str]]]:
        """Term names of each observation group, in concatenation order."""
        return {side: {g: list(terms) for g, terms in groups.items()} for side, groups in self.cfg.observations.items()}

    # ---- state -> context ---------------------------------------------------------
    def _context(self) -> StepContext:
        s = self.backend.state()
        ix, b, n = self.index, self.bank, self.num_envs
        qpos = s.qpos.float()
        qvel = s.qvel.float()
        finite = torch.isfinite(qpos).all(-1) & torch.isfinite(qvel).all(-1)
        if not bool(finite.all()):
            qpos = torch.nan_to_num(qpos)
            qvel = torch.nan_to_num(qvel)
        self._finite = finite
        op = qpos[:, ix.object_qpos : ix.object_qpos + 3]
        oq = qpos[:, ix.object_qpos + 3 : ix.object_qpos + 7]
        ov = qvel[:, ix.object_qvel : ix.object_qvel + 6]
        ov = torch.cat([ov[:, :3], quat_rotate(oq, ov[:, 3:])], dim=-1)
        site = torch.nan_to_num(s.site_pos.float())
        tips = site[:, :N_TIPS]
        local = quat_rotate_inv(oq[:, None].expand(-1, N_TIPS, -1), tips - op[:, None])
        sdf, closest, normal = self.surface.query(self.world_obj, local)
        qe = oq[:, None].expand(-1, N_TIPS, -1)
        sens = torch.nan_to_num(s.sensordata.float())
        c = sens[:, ix.contact : ix.contact + 4 * N_HAND_LINKS].reshape(n, N_HAND_LINKS, 4)
        f = sens[:, ix.foot : ix.foot + 8].reshape(n, 2, 4)
        rows = b.rows(self.ref, self.t)
        link_pos = torch.nan_to_num(s.link_pos.float())
        return StepContext(
            root_pos=qpos[:, :3], root_quat=qpos[:, 3:7], root_linvel=qvel[:, :3], root_angvel=qvel[:, 3:6],
            joint_pos=qpos.index_select(1, self.act_qpos), joint_vel=qvel.index_select(1, self.act_qvel),
            link_pos=link_pos, link_quat=torch.nan_to_num(s.link_quat.float()), prev_link_pos=self.prev_link_pos,
            site_pos=site, object_pos=op, object_quat=oq, object_vel=ov,
            tip_closest=op[:, None] + quat_rotate(qe, closest), tip_normal=quat_rotate(qe, normal), tip_sdf=sdf,
            link_contact=c[..., 0] > 0, link_force=torch.linalg.vector_norm(c[..., 1:], dim=-1),
            foot_contact=f[..., 0] > 0,
            ref_root_pos=b.take("root_pos", rows), ref_root_quat=b.take("root_quat", rows),
            ref_joint_pos=b.take("joint_pos", rows), ref_joint_vel=b.take("joint_vel", rows),
            ref_link_pos=b.take("link_pos", rows), ref_link_quat=b.take("link_quat", rows),
            ref_object_pos=b.take("object_pos", rows), ref_object_quat=b.take("object_quat", rows),
            ref_hand_label=b.take("hand_label", rows), ref_hand_expected=b.take("hand_expected", rows),
            action=self.action, prev_action=self.prev_action, contact_lost_steps=self.contact_lost,
            body_soft_limits=self.body_soft_limits, dt=self.dt,
        )

    def _observe(self, ctx: StepContext) -> Obs:
        b = self.bank
        rows = b.rows(self.ref[:, None], self.t[:, None] + self.future[None])
        fut = {k: b.take(k, rows) for k in ("joint_pos", "root_pos", "root_quat", "object_pos", "object_quat",
                                            "hand_label")}
        o = ObsContext(ctx, fut, self.bps, self.default_joint_pos)
        out = {}
        for side, groups in self.cfg.observations.items():
            out[side] = {g: torch.cat([term(o) for term in terms.values()], dim=-1) for g, terms in groups.items()}
        return Obs(out["actor"], out["critic"])

    # ---- resets -----------------------------------------------------------------
    def _initial_state(self, ref: Tensor, start: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """World qpos, qvel and ctrl for reference state initialisation (float64)."""
        b, rc, k = self.bank, self.cfg.reset, len(ref)
        rows = b.rows(ref, start)
        g = self.gen

        def u(*shape: int) -> Tensor:
            return (2.0 * torch.rand(*shape, generator=g) - 1.0).to(ref.device)

        q = b.take("qpos", rows).double().clone()
        v = b.take("qvel", rows).double().clone()
        q[:, :2] += rc.root_pos * u(k, 2).double()
        yaw = rc.root_yaw * u(k).double()
        zero = torch.zeros_like(yaw)
        dq = torch.stack([torch.cos(yaw / 2), zero, zero, torch.sin(yaw / 2)], dim=-1)
        q[:, 3:7] = quat_mul(dq, q[:, 3:7])
        body = list(names.BODY_QPOS_INDEX)
        q[:, body] += rc.joint_pos * u(k, len(body)).double()
        v[:, :3] += rc.root_vel * u(k, 3).double()
        v[:, [i - 1 for i in body]] += rc.joint_vel * u(k, len(body)).double()
        lo = torch.as_tensor(self.index.body_limits[:, 0], device=q.device)
        hi = torch.as_tensor(self.index.body_limits[:, 1], device=q.device)
        q[:, body] = torch.maximum(torch.minimum(q[:, body], hi), lo)
        op = b.take("object_pos", rows).double().clone()
        op[:, :2] += rc.object_pos * u(k, 2).double()
        oq = b.take("object_quat", rows).double()
        ov = b.take("object_vel", rows).double()
        ang_local = quat_rotate_inv(oq, ov[:, 3:])
        qpos = torch.cat([q, op, oq], dim=-1)
        qvel = torch.cat([v, ov[:, :3], ang_local], dim=-1)
        lo, hi = self.ctrl_lo.double(), self.ctrl_hi.double()
        ctrl = torch.maximum(torch.minimum(b.take("ctrl", rows).double(), hi), lo)
        return qpos, qvel, ctrl

    def _reset_worlds(self, ids: Tensor, ref: Tensor | None = None, start: Tensor | None = None) -> None:
        if len(ids) == 0:
            return
        if ref is None or start is None:
            if self.world_refs is not None:
                ref, start = self.world_refs[ids], torch.zeros(len(ids), dtype=torch.long, device=ids.device)
            else:
                ref, start = self.sampler.sample([self.world_objects[i] for i in ids.tolist()], self.gen)
                ref, start = ref.to(ids.device), start.to(ids.device)
        self.ref[ids], self.t[ids], self.start[ids] = ref, start, start
        self.steps[ids] = 0
        self.action[ids] = 0.0
        self.prev_action[ids] = 0.0
        self.contact_lost[ids] = 0
        for k in self.ep_sums:
            self.ep_sums[k][ids] = 0.0
        params = sample_params(len(ids), self.cfg.randomization, self.gen, self._nominal_dampratio())
        self.backend.set_params(ids, params)
        qpos, qvel, ctrl = self._initial_state(ref, start)
        self.backend.reset(ids, qpos, qvel, ctrl)
        self.prev_link_pos[ids] = self.backend.state().link_pos[ids].float().to(self.device)

    def _nominal_dampratio(self) -> float:
        f = getattr(self.backend, "nominal_dampratio", None)
        return float(f()) if f is not None else 1.0

    @torch_threads
    def reset(self, ref: Tensor | None = None, start: Tensor | None = None) -> Obs:
        """Reset every world (sampled starts, or the given ``ref``/``start`` per world); returns observations."""
        ids = torch.arange(self.num_envs, device=self.device)
        self._reset_worlds(ids, None if ref is None else ref.to(self.device),
                           None if start is None else start.to(self.device))
        self.ctx = self._context()
        self._obs = self._observe(self.ctx)
        return self._obs

    # ---- step -------------------------------------------------------------------
    @torch_threads
    def step(self, actions: Tensor) -> tuple[Obs, Tensor, Tensor, Tensor, dict]:
        self._ensure_obs()
        cfg, b = self.cfg, self.bank
        a = torch.clamp(actions.detach().float().to(self.device), -cfg.action.clip, cfg.action.clip)
        self.prev_action = self.action
        self.action = a
        nxt = b.take("ctrl", b.rows(self.ref, self.t + 1))
        target = torch.maximum(torch.minimum(nxt + self.action_scale * a, self.ctrl_hi), self.ctrl_lo)
        self.prev_link_pos = self.ctx.link_pos.clone() if self.ctx is not None else self.prev_link_pos
        self.target = target
        self.backend.step(target)
        self.t = self.t + 1
        self.steps = self.steps + 1
        ctx = self._context()
        self.contact_lost = (self.contact_lost + 1) * lost_contact_now(ctx).long()
        ctx.contact_lost_steps = self.contact_lost

        terms = {k: cfg.rewards[k].weight * term(ctx) for k, term in cfg.rewards.items()}  # weighted
        reward = torch.zeros(self.num_envs, device=self.device)
        for k, wv in terms.items():
            reward = reward + wv
            self.ep_sums[k] += wv
        fired = {k: term(ctx) for k, term in cfg.terminations.items()}
        nan = ~self._finite
        terminated = nan.clone()
        for v in fired.values():
            terminated |= v
        end = self.t >= b.length[self.ref] - 1
        if self.max_steps is not None:
            end |= self.steps >= self.max_steps
        truncated = end & ~terminated
        reward = torch.where(nan, torch.zeros_like(reward), reward)
        self.ctx = ctx
        done = terminated | truncated
        info: dict = {"terminations": fired, "nan": nan, "reward_terms": terms}
        reset_now = bool(done.any()) and cfg.auto_reset
        # the pre-reset observations are only needed for bootstrapping truncated worlds; skip them otherwise
        obs = self._observe(ctx) if not reset_now or bool(truncated.any()) else None
        final_critic = obs.critic if obs is not None else None
        if bool(done.any()):
            ids = torch.nonzero(done).flatten()
            info["episode"] = self._episode_log(ids, fired, nan, truncated)
            self.sampler.update(self.ref[ids].cpu(), self.start[ids].cpu(), terminated[ids].cpu())
            if nan.any():
                self.nan_resets += int(nan.sum())
                log.warning("%d world(s) with non-finite physics state reset", int(nan.sum()))
            if cfg.auto_reset:
                self._reset_worlds(ids)
                self.ctx = self._context()
                obs = self._observe(self.ctx)
        else:
            info["episode"] = {}
        assert obs is not None
        # rows of truncated worlds: their pre-reset state; other rows (unused by the learner) may be post-reset
        info["final_critic_obs"] = final_critic if final_critic is not None else obs.critic
        self._obs = obs
        return obs, reward, terminated, truncated, info

    def _episode_log(self, ids: Tensor, fired: dict[str, Tensor], nan: Tensor, truncated: Tensor) -> dict[str, float]:
        out = {f"reward/{k}": float(v[ids].mean()) for k, v in self.ep_sums.items()}
        out["episode_length_s"] = float(self.steps[ids].float().mean() * self.dt)
        out["progress"] = float(((self.t[ids] - self.start[ids]).float()
                                 / (self.bank.length[self.ref[ids]] - 1 - self.start[ids]).clamp(min=1).float()).mean())
        out["success"] = float(truncated[ids].float().mean())
        for k, v in fired.items():
            out[f"termination/{k}"] = float(v[ids].float().mean())
        out["termination/nan"] = float(nan[ids].float().mean())
        return out

    # ---- evaluation ----------------------------------------------------------------
    def tracking_errors(self, ctx: StepContext | None = None) -> dict[str, Tensor]:
        """Per-world errors of the current step against the reference frame (the paper's E terms):
        positions in cm (world frame), rotations in degrees (geodesic), joints in rad and rad/s
        (mean absolute over the 41 actuated joints); body terms averaged over the tracked links."""
        c = ctx or self.ctx
        assert c is not None
        deg = 180.0 / np.pi
        rows = self.bank.rows(self.ref, self.t)
        return {
            "E_anchor_p_cm": 100 * torch.linalg.vector_norm(c.root_pos - c.ref_root_pos, dim=-1),
            "E_anchor_R_deg": deg * quat_err_angle(c.root_quat, c.ref_root_quat),
            "E_body_p_cm": 100 * torch.linalg.vector_norm(c.link_pos - c.ref_link_pos, dim=-1).mean(-1),
            "E_body_R_deg": deg * quat_err_angle(c.link_quat, c.ref_link_quat).mean(-1),
            "E_joint_q": (c.joint_pos - c.ref_joint_pos).abs().mean(-1),
            "E_joint_qd": (c.joint_vel - self.bank.take("joint_vel", rows)).abs().mean(-1),
            "E_obj_p_cm": 100 * torch.linalg.vector_norm(c.object_pos - c.ref_object_pos, dim=-1),
            "E_obj_R_deg": deg * quat_err_angle(c.object_quat, c.ref_object_quat),
        }

    def close(self) -> None:
        self.backend.close()
