"""Simulation throughput of the G1 + two Inspire hands + largebox scene (CPU MuJoCo).

Measures, for the scene ``sim.scene.build(object="largebox")`` (box on the
table, robot at its home pose holding the home PD targets):

* single-thread ``mj_step`` physics steps per second;
* ``mujoco.rollout`` physics steps per second for 64 and 256 worlds on
  ``--threads`` threads (persistent thread pool, one call per 50 Hz control
  step of 4 physics steps, as an environment would call it);
* the same worlds stepped the way the environment's CPU backend does it
  (``sim.env.cpu``): one ``MjData`` per world, ``mj_step(m, d, 4)`` per world
  on a persistent Python thread pool of ``--threads`` threads, each thread a
  contiguous chunk of worlds (MuJoCo releases the GIL inside ``mj_step``).

The robot is reset to the home keyframe every second of simulated time so the
numbers describe a standing robot, not one lying on the floor. Prints a table
and, as the last line, one JSON object. Runs in well under a minute.

    python benchmarks/sim_speed.py [--seconds 2.0] [--threads 2]
"""

from __future__ import annotations

import argparse
import json
import logging
import time

import mujoco
import numpy as np
from mujoco import rollout
from rich.console import Console
from rich.table import Table

from sim import scene
from sim.physics import SUBSTEPS

log = logging.getLogger("sim_speed")


def single_thread(sc: scene.Scene, seconds: float) -> float:
    """Physics steps per second of plain ``mj_step`` on one thread."""
    m = sc.model
    d = sc.make_data()
    key = m.key("home").id
    per_reset = int(round(1.0 / m.opt.timestep))
    for _ in range(50):  # warm-up
        mujoco.mj_step(m, d)
    steps = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        mujoco.mj_resetDataKeyframe(m, d, key)
        for _ in range(per_reset):
            mujoco.mj_step(m, d)
        steps += per_reset
    return steps / (time.perf_counter() - t0)


def batched(sc: scene.Scene, nworld: int, nthread: int, seconds: float) -> float:
    """Physics steps per second (summed over worlds) of ``mujoco.rollout``, one call per control step."""
    m = sc.model
    d0 = sc.make_data()
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d0, state0, spec)
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    ctrl = np.tile(d0.ctrl, (nworld, SUBSTEPS, 1))
    state = np.tile(state0, (nworld, 1))
    out = np.empty((nworld, SUBSTEPS, state0.size))
    sens = np.empty((nworld, SUBSTEPS, m.nsensordata))
    per_reset = int(round(1.0 / (m.opt.timestep * SUBSTEPS)))
    kwargs = dict(control=ctrl, nstep=SUBSTEPS, state=out, sensordata=sens, persistent_pool=True)
    rollout.rollout(m, datas, state, **kwargs)  # warm-up, creates the pool
    steps = 0
    t0 = time.perf_counter()
    calls = 0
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


def pooled(sc: scene.Scene, nworld: int, nthread: int, seconds: float) -> float:
    """Physics steps per second of per-world ``MjData`` stepped on a thread pool (``sim.env.cpu``'s scheme)."""
    from concurrent.futures import ThreadPoolExecutor

    m = sc.model
    datas = [sc.make_data() for _ in range(nworld)]
    key = m.key("home").id
    chunks = [(k * nworld // nthread, (k + 1) * nworld // nthread) for k in range(nthread)]
    per_reset = int(round(1.0 / (m.opt.timestep * SUBSTEPS)))

    def work(lo: int, hi: int) -> None:
        for d in datas[lo:hi]:
            mujoco.mj_step(m, d, SUBSTEPS)

    with ThreadPoolExecutor(nthread) as pool:
        list(pool.map(lambda c: work(*c), chunks))  # warm-up
        steps, calls, t0 = 0, 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            if calls % per_reset == 0:
                for d in datas:
                    mujoco.mj_resetDataKeyframe(m, d, key)
            list(pool.map(lambda c: work(*c), chunks))
            steps += nworld * SUBSTEPS
            calls += 1
        return steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="wall time per measurement")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")

    sc = scene.build(object="largebox")
    m = sc.model
    log.info("scene: nq=%d nv=%d nu=%d ngeom=%d nsensordata=%d", m.nq, m.nv, m.nu, m.ngeom, m.nsensordata)
    single = single_thread(sc, args.seconds)
    r64 = batched(sc, 64, args.threads, args.seconds)
    r256 = batched(sc, 256, args.threads, args.seconds)
    p64 = pooled(sc, 64, args.threads, args.seconds)
    p256 = pooled(sc, 256, args.threads, args.seconds)
    r256_1 = batched(sc, 256, 1, args.seconds)

    table = Table(title=f"G1 + 2 Inspire hands + largebox on a table (dt={m.opt.timestep}s, {SUBSTEPS} substeps)")
    table.add_column("mode")
    table.add_column("worlds", justify="right")
    table.add_column("threads", justify="right")
    table.add_column("physics steps/s", justify="right")
    table.add_column("control steps/s", justify="right")
    rows = (("mj_step", 1, 1, single), ("rollout", 64, args.threads, r64), ("rollout", 256, args.threads, r256),
            ("rollout", 256, 1, r256_1), ("per-world pool", 64, args.threads, p64),
            ("per-world pool", 256, args.threads, p256))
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
        "nu": int(m.nu),
    }))


if __name__ == "__main__":
    main()
