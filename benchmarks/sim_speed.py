"""Physics throughput of the old and the new contact model side by side, and of the planning model (CPU MuJoCo).

Models (``models.robot.RobotConfig``), all without render-only geoms:

* ``old``: ``RobotConfig.legacy()``, the model before the lean contact model
  (seven capsules per sole, every self-collision pair, IMU sensors, 50
  line-search iterations, automatic Jacobian);
* ``new``: ``RobotConfig()``, the default;
* ``planning``: ``RobotConfig.planning(finger_pose)``, the new model with the
  fingers welded at the walk-up reference's first finger targets and 10 ms
  physics steps (``PhysicsConfig.planning()``; walk and standing only: it has
  no fingers to squeeze with).

Workloads, each on the model an environment or trial uses:

* ``standing``: the environment model of the largebox (``env.model``: robot,
  box on the floor 0.6 m ahead, foot sensors), the zero-action standing
  reference (``annotate.standing_reference``) held by PD; a PD-only G1 tips
  backwards after ~1.2 s, and a world is put back on the reference when its
  pelvis is 0.25 m off it (the environment's ``pelvis_pos`` termination);
* ``walk``: the same model, the first 5 s of the walk-up reference
  ``sub3_largebox_003__az0`` (the shared store's ``annotate`` artifact; its
  newest stored version when the current code's key has none; a standing
  reference if the store has none at all, said in the log) under PD, PD
  targets = the reference's joint targets, the same reset rule (the robot
  falls at the first single support, ~1.3 s);
* ``hold``: the squeeze-hold trial (``grasp.squeeze.hold_trial``: the
  largebox on ``HOLD_TABLE``, torso welded, palms targeted 2 cm inside the
  faces, 0.5 s on the table, table removed, 2 s), repeated.

Each workload runs as a loop over its control steps (50 Hz, 4 physics steps
each) from its start, starting over at its end. Modes: ``single``, one world
with ``mj_step`` on one thread; ``rollout``, ``--worlds`` worlds stepped with
``mujoco.rollout`` on ``--threads`` threads (persistent pool, one call per
control step, as an environment calls it), world ``i`` starting
``i / worlds`` of the way through the workload so the worlds are in
different phases. Every (model, workload, mode) is measured ``--repeats``
times for ``--seconds`` of wall time, round-robin over all of them, so that
load from other processes on the host spreads over old and new alike; the
table gives medians of physics steps/s and of simulated seconds per wall
second, and ratios to ``old`` in simulated time (the same as the ratio of
physics steps/s at equal step size; the planning model takes 10 ms steps,
two per control step, where the others take four of 5 ms, so what a
planner's rollout costs per simulated second is what compares). Prints a
table and, as the last line, one JSON object with the single-thread
new/old ratios (``standing_speedup``, ``walk_speedup``, ``hold_speedup``;
``planning_model_speedup``: planning/old on the walk, and
``planning_model_physics_step_ratio``, the same in physics steps/s), the same
ratios for ``rollout`` and the medians (physics steps/s).

    python benchmarks/sim_speed.py [--seconds 2.0] [--threads 2] [--worlds 256] [--repeats 5]
"""

from __future__ import annotations

import argparse
import copy
import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout
from rich.console import Console
from rich.table import Table

from annotate.standing import standing_reference
from env.model import add_foot_sensors, env_model
from grasp.squeeze import SqueezeConfig, build_hold_scene, squeeze_pose
from models import scene
from models.kinematics import full_qpos
from models.physics import CONTROL_DT
from models.robot import names
from models.robot.g1 import RobotConfig
from models.robot.inspire_hand import ACTUATED_RANGES
from schemas.reference import Reference

log = logging.getLogger("sim_speed")

STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
WALK_UNIT = "sub3_largebox_003__az0"
WALK_SECONDS = 5.0
RESET_DISTANCE = 0.25  # m, pelvis from its reference (env.terminations.pelvis_pos)


@dataclass
class Workload:
    """A control-step schedule on one model.

    ``start``: full physics state at step 0; ``ctrl (T, nu)``: PD targets of
    each control step; ``ref_qpos (T, nq)``: the state a world is put back on
    when its pelvis is ``RESET_DISTANCE`` off it (None: no resets);
    ``table_off``: control step at which the table's collisions go off (the
    hold), ``off_model`` the model with the table off.
    """

    model: mujoco.MjModel
    start: np.ndarray
    ctrl: np.ndarray
    ref_qpos: np.ndarray | None = None
    table_off: int | None = None
    off_model: mujoco.MjModel | None = None

    @property
    def steps(self) -> int:
        return len(self.ctrl)

    @property
    def substeps(self) -> int:
        """Physics steps per 20 ms control step (4 at 5 ms; the planning model's 10 ms steps: 2)."""
        return int(round(CONTROL_DT / self.model.opt.timestep))

    def model_at(self, t: int) -> mujoco.MjModel:
        if self.table_off is not None and t >= self.table_off:
            assert self.off_model is not None
            return self.off_model
        return self.model

    def reset_state(self, t: int) -> np.ndarray | None:
        """The state to restart from at control step ``t`` (the reference's, at rest)."""
        if self.ref_qpos is None:
            return None
        d = mujoco.MjData(self.model)
        d.qpos[:] = self.ref_qpos[t]
        d.ctrl[:] = self.ctrl[t]
        return _state(self.model, d)


def _state(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    s = np.empty(mujoco.mj_stateSize(m, STATE))
    mujoco.mj_getState(m, d, s, STATE)
    return s


def _env_like(robot: RobotConfig) -> mujoco.MjModel:
    """The environment model of the largebox for ``robot`` (the planning model built the same way)."""
    if not robot.welded:
        return env_model("largebox", robot).model
    spec = scene.build(robot=robot, object="largebox", table=False, visual=False).spec
    add_foot_sensors(spec)
    return spec.compile()


def walk_reference() -> tuple[Reference, str]:
    """The walk-up reference from the shared store, and where it came from."""
    from pipeline import store
    from pipeline.plan import build_plan, default_dag_path

    current = store.open_all("annotate")
    if WALK_UNIT in current:
        return Reference.read(current[WALK_UNIT]), f"annotate/{WALK_UNIT} (current key)"
    st = build_plan(default_dag_path()).store
    keys = st.keys("annotate", WALK_UNIT)
    if keys:
        return Reference.read(st.open("annotate", WALK_UNIT, keys[0])), \
            f"annotate/{WALK_UNIT} key {keys[0][:12]} (newest stored; the current code's key has none)"
    log.warning("the store has no annotate/%s: the walk workload uses a standing reference instead", WALK_UNIT)
    return standing_reference("largebox", seconds=WALK_SECONDS), "a standing reference (store has no walk-up)"


def _reference_workload(m: mujoco.MjModel, ref: Reference, seconds: float, welded: bool) -> Workload:
    """PD tracking of ``ref``'s first ``seconds`` on ``m`` (robot + largebox free joint), with resets."""
    t = min(int(round(seconds * ref.fps)), len(ref.qpos))
    q36 = np.asarray(ref.qpos[:t], dtype=np.float64)
    fingers = np.asarray(ref.finger_qpos[:t], dtype=np.float64)
    full = full_qpos(q36, fingers)
    robot_q = q36 if welded else full
    ctrl = q36[:, 7:] if welded else np.c_[q36[:, 7:], full[:, list(names.HAND_ACTUATED_QPOS_INDEX)]]
    ctrl = np.clip(ctrl, m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1])
    oq = int(m.jnt_qposadr[m.joint(scene.OBJECT_JOINT).id])
    ref_q = np.zeros((t, m.nq))
    ref_q[:, :oq] = robot_q
    ref_q[:, oq:oq + 7] = np.asarray(ref.object_pose[:t], dtype=np.float64)
    d = mujoco.MjData(m)
    d.qpos[:] = ref_q[0]
    d.ctrl[:] = ctrl[0]
    mujoco.mj_forward(m, d)
    return Workload(m, _state(m, d), ctrl, ref_q)


def _first_finger_pose(ref: Reference) -> tuple[float, ...]:
    full = full_qpos(np.asarray(ref.qpos[:1]), np.asarray(ref.finger_qpos[:1]))[0]
    pose = full[list(names.HAND_ACTUATED_QPOS_INDEX)]
    lo = np.array([r[0] for r in ACTUATED_RANGES] * 2)
    hi = np.array([r[1] for r in ACTUATED_RANGES] * 2)
    return tuple(float(x) for x in np.clip(pose, lo, hi))


def hold_workload(robot: RobotConfig) -> Workload:
    sc = build_hold_scene("largebox", robot=robot, visual=False)
    m = sc.model
    scene.set_table(m, True)
    d = sc.make_data()
    scene.set_anchor(m, d, True)
    ctrl, _ = squeeze_pose(sc, d, SqueezeConfig())
    d.ctrl[:] = ctrl
    off = copy.copy(sc.model)
    scene.remove_table(off)
    settle, hold = int(round(0.5 / sc.physics.control_dt)), int(round(2.0 / sc.physics.control_dt))
    return Workload(m, _state(m, d), np.tile(ctrl, (settle + hold, 1)), table_off=settle, off_model=off)


def single(w: Workload, seconds: float) -> float:
    """Physics steps/s of one world on one thread."""
    d = mujoco.MjData(w.model)
    resets = [w.reset_state(t) if w.ref_qpos is not None else None for t in range(w.steps)]
    steps, t, t0 = 0, 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        if t == 0:
            mujoco.mj_setState(w.model, d, w.start, STATE)
            d.qacc_warmstart[:] = 0.0
        m = w.model_at(t)
        d.ctrl[:] = w.ctrl[t]
        mujoco.mj_step(m, d, w.substeps)
        steps += w.substeps
        t = (t + 1) % w.steps
        if w.ref_qpos is not None and np.linalg.norm(d.qpos[:3] - w.ref_qpos[t, :3]) > RESET_DISTANCE:
            mujoco.mj_setState(w.model, d, resets[t], STATE)
            d.qacc_warmstart[:] = 0.0
    return steps / (time.perf_counter() - t0)


def batched(w: Workload, nworld: int, nthread: int, seconds: float) -> float:
    """Physics steps/s (summed over worlds) of ``mujoco.rollout``, one call per control step."""
    m0 = w.model
    datas = [mujoco.MjData(m0) for _ in range(nthread)]
    # the workload's state at every control step, from one pass (worlds start in different phases)
    path = np.empty((w.steps, w.start.size))
    d = mujoco.MjData(m0)
    mujoco.mj_setState(m0, d, w.start, STATE)
    resets = [w.reset_state(t) if w.ref_qpos is not None else None for t in range(w.steps)]
    for t in range(w.steps):
        path[t] = _state(m0, d)
        d.ctrl[:] = w.ctrl[t]
        mujoco.mj_step(w.model_at(t), d, w.substeps)
        if w.ref_qpos is not None and np.linalg.norm(d.qpos[:3] - w.ref_qpos[(t + 1) % w.steps, :3]) > RESET_DISTANCE:
            mujoco.mj_setState(m0, d, resets[(t + 1) % w.steps], STATE)
    phase = (np.arange(nworld) * w.steps) // nworld
    state = path[phase].copy()
    sub = w.substeps
    out = np.empty((nworld, sub, w.start.size))
    sens = np.empty((nworld, sub, m0.nsensordata))
    qpos = slice(1, 1 + m0.nq)  # FULLPHYSICS layout: time, qpos, ...

    def call() -> None:
        models = [w.model_at(int(t)) for t in phase] if w.table_off is not None else m0
        ctrl = np.repeat(w.ctrl[phase][:, None], sub, axis=1)
        rollout.rollout(models, datas, state, ctrl, nstep=sub, state=out, sensordata=sens, persistent_pool=True)
        state[:] = out[:, -1]
        phase[:] = (phase + 1) % w.steps
        restart = phase == 0
        state[restart] = w.start
        if w.ref_qpos is not None:
            far = np.linalg.norm(state[:, qpos][:, :3] - w.ref_qpos[phase, :3], axis=1) > RESET_DISTANCE
            for i in np.flatnonzero(far & ~restart):
                state[i] = resets[phase[i]]

    call()  # warm-up, creates the pool
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        call()
        steps += nworld * sub
    rate = steps / (time.perf_counter() - t0)
    rollout.shutdown_persistent_pool()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="wall time per measurement")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--worlds", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=5, help="measurements per entry (median reported)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")

    ref, source = walk_reference()
    log.info("walk-up reference: %s", source)
    standing = standing_reference("largebox", seconds=WALK_SECONDS)
    old, new = RobotConfig.legacy(), RobotConfig()
    planning = RobotConfig.planning(_first_finger_pose(ref))
    workloads: dict[tuple[str, str], Workload] = {}
    for label, robot in (("old", old), ("new", new), ("planning", planning)):
        m = _env_like(robot)
        log.info("%s: nq=%d nv=%d nu=%d ngeom=%d nsensordata=%d", label, m.nq, m.nv, m.nu, m.ngeom, m.nsensordata)
        workloads[(label, "standing")] = _reference_workload(m, standing, WALK_SECONDS, robot.welded)
        workloads[(label, "walk")] = _reference_workload(m, ref, WALK_SECONDS, robot.welded)
        if not robot.welded:
            workloads[(label, "hold")] = hold_workload(robot)
    entries: list[tuple[str, str, str, Callable[[], float]]] = []
    for (label, wl), w in workloads.items():
        entries.append((label, wl, "single", lambda w=w: single(w, args.seconds)))
        entries.append((label, wl, "rollout", lambda w=w: batched(w, args.worlds, args.threads, args.seconds)))
    runs: dict[tuple[str, str, str], list[float]] = {e[:3]: [] for e in entries}
    for r in range(args.repeats):  # round-robin, so a burst of load on the host spreads over every entry
        for label, wl, mode, fn in entries:
            runs[(label, wl, mode)].append(fn())
        log.info("repeat %d/%d done", r + 1, args.repeats)
    med = {k: float(np.median(v)) for k, v in runs.items()}

    dt = {k: w.model.opt.timestep for k, w in workloads.items()}
    # simulated seconds per wall second: the ratio that compares models of different step sizes
    sim = {(label, wl, mode): v * dt[(label, wl)] for (label, wl, mode), v in med.items()}

    table = Table(title=f"Physics steps/s and simulated s per wall s, medians of {args.repeats} round-robin repeats "
                        f"(rollout: {args.worlds} worlds on {args.threads} threads); ratios of simulated time to old")
    for c in ("workload", "model", "dt ms", "single thread", "sim s/s", "ratio to old", f"rollout {args.worlds}",
              "ratio to old"):
        table.add_column(c, justify="left" if c in ("workload", "model") else "right")
    for wl in ("standing", "walk", "hold"):
        for label in ("old", "new", "planning"):
            if (label, wl, "single") not in med:
                continue
            k1, kb = (label, wl, "single"), (label, wl, "rollout")
            table.add_row(wl, label, f"{dt[(label, wl)] * 1e3:g}", f"{med[k1]:,.0f}", f"{sim[k1]:.1f}",
                          f"{sim[k1] / sim[('old', wl, 'single')]:.2f}", f"{med[kb]:,.0f}",
                          f"{sim[kb] / sim[('old', wl, 'rollout')]:.2f}")
    Console(width=130).print(table)

    def ratio(label: str, wl: str, mode: str) -> float:
        return round(sim[(label, wl, mode)] / sim[("old", wl, mode)], 3)

    out = {
        "standing_speedup": ratio("new", "standing", "single"),
        "walk_speedup": ratio("new", "walk", "single"),
        "hold_speedup": ratio("new", "hold", "single"),
        "planning_model_speedup": ratio("planning", "walk", "single"),
        "planning_model_physics_step_ratio": round(med[("planning", "walk", "single")]
                                                   / med[("old", "walk", "single")], 3),
        "rollout": {"standing_speedup": ratio("new", "standing", "rollout"),
                    "walk_speedup": ratio("new", "walk", "rollout"),
                    "hold_speedup": ratio("new", "hold", "rollout"),
                    "planning_model_speedup": ratio("planning", "walk", "rollout")},
        "steps_per_s": {f"{label}/{wl}/{mode}": round(v) for (label, wl, mode), v in med.items()},
        "walk_reference": source,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
