"""Simulation throughput of the G1 + two Inspire hands + largebox scene (CPU MuJoCo).

Measures, for the scene ``sim.scene.build(object="largebox")`` (box on the
table, robot standing under PD at its home targets):

* single-thread ``mj_step`` physics steps per second;
* ``mujoco.rollout`` physics steps per second for 64 and 256 worlds on
  ``--threads`` threads (persistent thread pool, one call per 50 Hz control
  step of 4 physics steps, as an environment would call it), and 256 worlds
  on one thread;
* the same worlds stepped the way the environment's CPU backend does it
  (``sim.env.cpu``): one ``MjData`` per world, ``mj_step(m, d, 4)`` per world
  on a persistent Python thread pool of ``--threads`` threads, each thread a
  contiguous chunk of worlds (MuJoCo releases the GIL inside ``mj_step``).

Standing state: the home keyframe is not an equilibrium (feet and box settle
for about 2 s, during which a step costs ~25 % more), so the robot is first
simulated for ``--settle`` seconds from the keyframe and every measurement
starts from that settled state (it stays standing: pelvis height constant to
the millimetre over 10 s). Worlds are put back to it every 10 s of simulated
time. One extra row measures the settling transient itself (single thread,
reset to the keyframe every second), as earlier versions of this benchmark
did. Prints a table and, as the last line, one JSON object. Runs in about a
minute.

    python benchmarks/sim_speed.py [--seconds 2.0] [--threads 2] [--settle 3.0]
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np
from mujoco import rollout
from rich.console import Console
from rich.table import Table

from sim import scene
from sim.physics import SUBSTEPS

log = logging.getLogger("sim_speed")

STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
RESET_EVERY_S = 10.0


def settled_state(sc: scene.Scene, seconds: float) -> np.ndarray:
    """Full physics state after ``seconds`` of standing from the home keyframe."""
    m, d = sc.model, sc.make_data()
    for _ in range(int(round(seconds / m.opt.timestep))):
        mujoco.mj_step(m, d)
    state = np.empty(mujoco.mj_stateSize(m, STATE))
    mujoco.mj_getState(m, d, state, STATE)
    return state


def single_thread(sc: scene.Scene, seconds: float, state: np.ndarray | None) -> float:
    """Physics steps per second of plain ``mj_step`` on one thread.

    From ``state`` (reset to it every 10 s of simulated time), or with
    ``state=None`` from the home keyframe, reset to it every second.
    """
    m = sc.model
    d = sc.make_data()
    key = m.key("home").id
    per_reset = int(round((1.0 if state is None else RESET_EVERY_S) / m.opt.timestep))

    def reset() -> None:
        if state is None:
            mujoco.mj_resetDataKeyframe(m, d, key)
        else:
            mujoco.mj_setState(m, d, state, STATE)

    reset()
    for _ in range(50):  # warm-up
        mujoco.mj_step(m, d)
    steps = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        reset()
        for _ in range(per_reset // 10):
            for _ in range(10):
                mujoco.mj_step(m, d)
            steps += 10
            if time.perf_counter() - t0 >= seconds:
                break
    return steps / (time.perf_counter() - t0)


def batched(sc: scene.Scene, nworld: int, nthread: int, seconds: float, state0: np.ndarray) -> float:
    """Physics steps per second (summed over worlds) of ``mujoco.rollout``, one call per control step."""
    m = sc.model
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    ctrl = np.tile(sc.make_data().ctrl, (nworld, SUBSTEPS, 1))
    state = np.tile(state0, (nworld, 1))
    out = np.empty((nworld, SUBSTEPS, state0.size))
    sens = np.empty((nworld, SUBSTEPS, m.nsensordata))
    per_reset = int(round(RESET_EVERY_S / (m.opt.timestep * SUBSTEPS)))
    kwargs = dict(control=ctrl, nstep=SUBSTEPS, state=out, sensordata=sens, persistent_pool=True)
    rollout.rollout(m, datas, state, **kwargs)  # warm-up, creates the pool
    steps, calls, t0 = 0, 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        if calls % per_reset == 0:
            state[:] = state0
        rollout.rollout(m, datas, state, **kwargs)
        state[:] = out[:, -1]
        steps += nworld * SUBSTEPS
        calls += 1
    rate = steps / (time.perf_counter() - t0)
    rollout.shutdown_persistent_pool()
    return rate


def pooled(sc: scene.Scene, nworld: int, nthread: int, seconds: float, state0: np.ndarray) -> float:
    """Physics steps per second of per-world ``MjData`` stepped on a thread pool (``sim.env.cpu``'s scheme)."""
    m = sc.model
    datas = [mujoco.MjData(m) for _ in range(nworld)]
    ctrl = sc.make_data().ctrl.copy()
    chunks = [(k * nworld // nthread, (k + 1) * nworld // nthread) for k in range(nthread)]
    per_reset = int(round(RESET_EVERY_S / (m.opt.timestep * SUBSTEPS)))

    def work(lo: int, hi: int) -> None:
        for d in datas[lo:hi]:
            mujoco.mj_step(m, d, SUBSTEPS)

    def reset() -> None:
        for d in datas:
            mujoco.mj_setState(m, d, state0, STATE)
            d.ctrl[:] = ctrl

    with ThreadPoolExecutor(nthread) as pool:
        reset()
        list(pool.map(lambda c: work(*c), chunks))  # warm-up
        steps, calls, t0 = 0, 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            if calls % per_reset == 0:
                reset()
            list(pool.map(lambda c: work(*c), chunks))
            steps += nworld * SUBSTEPS
            calls += 1
        return steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="wall time per measurement")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--settle", type=float, default=3.0, help="simulated seconds of standing before measuring")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")

    sc = scene.build(object="largebox")
    m = sc.model
    log.info("scene: nq=%d nv=%d nu=%d ngeom=%d nsensordata=%d", m.nq, m.nv, m.nu, m.ngeom, m.nsensordata)
    standing = settled_state(sc, args.settle)
    single = single_thread(sc, args.seconds, standing)
    transient = single_thread(sc, args.seconds, None)
    r64 = batched(sc, 64, args.threads, args.seconds, standing)
    r256 = batched(sc, 256, args.threads, args.seconds, standing)
    r256_1 = batched(sc, 256, 1, args.seconds, standing)
    p64 = pooled(sc, 64, args.threads, args.seconds, standing)
    p256 = pooled(sc, 256, args.threads, args.seconds, standing)

    table = Table(title=f"G1 + 2 Inspire hands + largebox on a table (dt={m.opt.timestep}s, {SUBSTEPS} substeps)")
    for c, j in (("mode", "left"), ("worlds", "right"), ("threads", "right"), ("physics steps/s", "right"),
                 ("control steps/s", "right")):
        table.add_column(c, justify=j)  # type: ignore[arg-type]
    rows = (("mj_step, standing", 1, 1, single), ("mj_step, first 1 s after the keyframe", 1, 1, transient),
            ("rollout", 64, args.threads, r64), ("rollout", 256, args.threads, r256), ("rollout", 256, 1, r256_1),
            ("per-world pool", 64, args.threads, p64), ("per-world pool", 256, args.threads, p256))
    for mode, n, t, r in rows:
        table.add_row(mode, str(n), str(t), f"{r:,.0f}", f"{r / SUBSTEPS:,.0f}")
    Console().print(table)
    print(json.dumps({
        "steps_per_s_single": round(single),
        "rollout_64_steps_per_s": round(r64),
        "rollout_256_steps_per_s": round(r256),
        "rollout_256_1thread_steps_per_s": round(r256_1),
        "pool_64_steps_per_s": round(p64),
        "pool_256_steps_per_s": round(p256),
        "single_settling_steps_per_s": round(transient),
        "nu": int(m.nu),
    }))


if __name__ == "__main__":
    main()
