"""GPU check: environment throughput and training iterations at scale, in one short run.

Runs without pipeline artifacts: the references are constructed standing
references, one per library object (``sim.env.standing``), so worlds of every
object share the batch as in training. Measures

* environment control steps/s of ``TrackingEnv`` on ``--backend`` with
  ``--worlds`` worlds (zero actions, resets included) and the raw backend
  stepping the same worlds;
* ``--iterations`` PPO iterations (the paper's network sizes unless
  ``--tiny``), seconds per iteration.

Prints a table and, as the last line, one JSON object ``{"backend", "worlds",
"env_steps_per_s", "raw_steps_per_s", "physics_share", "seconds_per_iteration", "iterations",
"device"}``. ``benchmarks/gpu_check.sh`` wraps it with the sizes for a GPU
machine (4096 worlds, 50 iterations) or, with ``--tiny``, for a CPU.
"""

from __future__ import annotations

import argparse
import json
import logging
import time

import torch
from rich.console import Console
from rich.table import Table

from env_speed import measure  # benchmarks/env_speed.py, next to this script
from policies.trainer import Trainer
from sim import objects
from sim.env.config import EnvConfig
from sim.env.references import ReferenceBank
from sim.env.standing import standing_reference
from sim.env.tracking import TrackingEnv
from stages import train


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backend", default="warp", choices=["cpu", "warp"])
    ap.add_argument("--worlds", type=int, default=4096)
    ap.add_argument("--iterations", type=int, default=50)
    ap.add_argument("--seconds", type=float, default=10.0, help="wall time of each throughput measurement")
    ap.add_argument("--tiny", action="store_true", help="tiny networks and short rollouts (CPU smoke test)")
    ap.add_argument("--objects", type=int, default=9, help="how many library objects share the batch")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s %(message)s")
    objs = objects.names()[: args.objects]
    bank = ReferenceBank.from_arrays({f"stand_{o}": standing_reference(o, seconds=4.0) for o in objs})
    t0 = time.perf_counter()
    env = TrackingEnv(bank, EnvConfig(num_worlds=args.worlds, backend=args.backend))
    build_s = time.perf_counter() - t0
    raw, steps, share = measure(env, args.seconds)
    size = dict(actor_hidden=32, critic_hidden=32, critic_blocks=1, latent=16, steps_per_env=8, epochs=1,
                minibatches=2) if args.tiny else {}
    p = train.Params(worlds=args.worlds, backend=args.backend, iterations=args.iterations, checkpoint_every=0, **size)
    cfg = train.trainer_config(p)
    cfg.progress = False
    trainer = Trainer(env, cfg, log_dir=None)
    t0 = time.perf_counter()
    trainer.train()
    per_it = (time.perf_counter() - t0) / max(1, trainer.iteration)
    env.close()
    device = torch.cuda.get_device_name(0) if torch.cuda.is_available() else "cpu"
    t = Table(title=f"GPU check: {args.backend} backend, {args.worlds} worlds, {len(objs)} objects ({device})")
    for c in ("env build s", "raw steps/s", "env steps/s", "physics share", "s / iteration", "iterations"):
        t.add_column(c, justify="right")
    t.add_row(f"{build_s:.1f}", f"{raw:,.0f}", f"{steps:,.0f}", f"{share:.2f}", f"{per_it:.2f}", str(trainer.iteration))
    Console().print(t)
    print(json.dumps({"backend": args.backend, "worlds": args.worlds, "env_steps_per_s": round(steps),
                      "raw_steps_per_s": round(raw),
                      "physics_share": round(share, 3), "seconds_per_iteration": round(per_it, 3),
                      "iterations": trainer.iteration, "device": device}))


if __name__ == "__main__":
    main()
