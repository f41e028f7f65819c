"""Tracking-environment throughput against raw physics, same backend, same worlds.

For each world count, builds the environment on the bundled references (the
``annotate`` artifacts of the default DAG; run ``make run`` first), then
measures

* ``raw``: the backend stepping the same worlds of the same models with
  constant controls (one control step = 4 physics substeps), no
  observations, rewards or resets;
* ``env``: ``TrackingEnv.step`` with zero actions (observations, rewards,
  terminations, automatic resets of fallen worlds included).

Both in control steps per second summed over worlds. Prints a table and, as
its last line, one JSON object ``{"env_steps_per_s_64", "env_steps_per_s_256",
"raw_steps_per_s", "ratio_to_raw"}`` (raw and ratio at 256 worlds).

    python benchmarks/env_speed.py [--worlds 64 256] [--seconds 6] [--backend cpu|warp]
"""

from __future__ import annotations

import argparse
import json
import logging
import time

import torch
from rich.console import Console
from rich.table import Table

from pipeline import store
from sim.env.config import EnvConfig
from sim.env.references import ReferenceBank
from sim.env.tracking import TrackingEnv

log = logging.getLogger("env_speed")


def measure(env: TrackingEnv, seconds: float) -> tuple[float, float]:
    """(raw, env) control steps/s."""
    n = env.num_envs
    env.reset()
    ctrl = env.backend.state().qpos.new_zeros(n, env.num_actions).float() + env.default_joint_pos
    zero = torch.zeros(n, env.num_actions)
    for _ in range(3):
        env.step(zero)
    out = {}
    for mode in ("raw", "env"):
        env.reset()
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            if mode == "raw":
                env.backend.step(ctrl)
            else:
                env.step(zero)
            steps += 1
        out[mode] = steps * n / (time.perf_counter() - t0)
    return out["raw"], out["env"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, nargs="+", default=[64, 256])
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--backend", default="cpu", choices=["cpu", "warp"])
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    bank = ReferenceBank.from_artifacts(store.open_all("annotate"))
    rows = {}
    for n in args.worlds:
        env = TrackingEnv(bank, EnvConfig(num_worlds=n, backend=args.backend, threads=args.threads))
        rows[n] = measure(env, args.seconds)
        env.close()
    t = Table(title=f"TrackingEnv vs raw physics ({args.backend}, {args.threads} threads; control steps/s)")
    for c in ("worlds", "raw", "env", "env / raw"):
        t.add_column(c, justify="right")
    for n, (raw, e) in rows.items():
        t.add_row(str(n), f"{raw:,.0f}", f"{e:,.0f}", f"{e / raw:.2f}")
    Console().print(t)
    big = max(rows)
    print(json.dumps({
        "env_steps_per_s_64": round(rows[64][1]) if 64 in rows else None,
        "env_steps_per_s_256": round(rows[256][1]) if 256 in rows else None,
        "raw_steps_per_s": round(rows[big][0]),
        "ratio_to_raw": round(rows[big][1] / rows[big][0], 3),
    }))


if __name__ == "__main__":
    main()
