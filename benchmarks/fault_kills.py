"""The ``kill -9`` experiment of the store fault injection (see ``store_faults.py``).

A ``weave run`` is killed with SIGKILL, alternately at a uniformly random
moment of a whole run and at a random moment after a unit started writing.
After each kill every folder with a final name must pass the full check and
no process of the killed run may remain; a last, uninterrupted run must
succeed, leave no build folder and verify clean.
"""

from __future__ import annotations

import logging
import random
import shutil
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from fault_tools import WEAVE, Tally, child_env, servers_of, tracebacks, weave

from pipeline.artifacts import ArtifactStore
from pipeline.hygiene import child_pids, running
from pipeline.toy import write_dag

log = logging.getLogger("store_faults")


@dataclass(frozen=True)
class KillSetup:
    """What is run and killed: the command, its store and the stages it writes."""

    home: Path
    store: Path
    env: dict[str, str]
    args: list[str]
    stages: list[str]
    first: str
    last: str
    what: str


def _setup(work: Path, which: str) -> KillSetup:
    home = work / "prefect-kills"
    if which == "real":
        store = work / "kill-store"
        return KillSetup(home, store, child_env(home, WEAVE_ARTIFACTS=str(store)),
                         ["run", "--until", "retarget", "--clips", "sub3*"], ["load", "retarget"], "load", "retarget",
                         "weave run --until retarget --clips 'sub3*' (the project's dag.yaml, 1 clip: load + retarget)")
    dag = write_dag(work / "kill-toy", units=2, frames=20000, work_s=2.0)
    return KillSetup(home, dag.parent / "artifacts", child_env(home), ["run", "--dag", str(dag)],
                     ["source", "double", "total"], "source", "double",
                     "weave run on the toy DAG (2 units, 2 s per source unit)")


def _key_folders(root: Path, stages: list[str]) -> list[Path]:
    return [p for s in stages for p in root.glob(f"{s}/*/*") if not p.name.startswith(".")]


def _remove_artifacts(store: Path, stage: str) -> None:
    for p in store.glob(f"{stage}/*/*"):
        if not p.name.startswith("."):
            shutil.rmtree(p)


def _uninterrupted_s(k: KillSetup, t: Tally) -> float:
    """Wall time of one whole run (the first of two also creates Prefect's database)."""
    full_s = 0.0
    for attempt in ("warm-up", "timed"):
        for p in _key_folders(k.store, k.stages):
            shutil.rmtree(p)
        t0 = time.perf_counter()
        base = weave(k.args, k.env)
        full_s = time.perf_counter() - t0
        t.add("tracebacks", tracebacks(base.stdout, base.stderr))
        if base.returncode != 0:
            raise SystemExit(f"{attempt} run failed ({base.returncode}): {base.stderr[-2000:]}")
    return full_s


def _kill_once(k: KillSetup, trial: int, full_s: float, rng: random.Random, t: Tally) -> None:
    """One trial: start a run, kill it (at a random moment, or once a write began), then check the store."""
    _remove_artifacts(k.store, k.last)
    if trial % 2 == 0:
        _remove_artifacts(k.store, k.first)
    before = set(k.store.glob("*/*/.tmp-*"))
    err = tempfile.TemporaryFile(mode="w+")
    proc = subprocess.Popen([WEAVE, *k.args], env=k.env, stdout=subprocess.DEVNULL, stderr=err)
    started = time.perf_counter()
    if trial % 2 == 0:
        delay = rng.uniform(0.0, 0.95 * full_s)
        while time.perf_counter() - started < delay and proc.poll() is None:
            time.sleep(0.02)
        t.add("kills_at_a_random_moment")
    else:
        deadline = started + 3 * full_s
        while time.perf_counter() < deadline and proc.poll() is None and not set(k.store.glob("*/*/.tmp-*")) - before:
            time.sleep(0.01)
        time.sleep(rng.uniform(0.0, 2.0))
        t.add("kills_after_a_write_began")
    writing = bool(set(k.store.glob("*/*/.tmp-*")) - before)
    spawned = child_pids(proc.pid)
    if proc.poll() is None:
        proc.send_signal(signal.SIGKILL)
        t.add("kills")
        t.add("killed_while_writing", int(writing))
        t.add("killed_with_a_server", int(bool(spawned)))
    else:
        t.add("finished_before_the_kill")
    proc.wait()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (any(running(p) for p in spawned) or servers_of(k.home)):
        time.sleep(0.2)
    t.add("processes_left", sum(running(p) for p in spawned) + len(servers_of(k.home)))
    for p in _key_folders(k.store, k.stages):
        stage, unit, key = p.parts[-3], p.parts[-2], p.name
        if ArtifactStore(str(k.store)).check(stage, unit, key, full=True).state != "ok":
            t.add("complete_looking_partials")
            t.notes.append(f"kill {trial}: {p} looks complete but is not")
    err.seek(0)
    t.add("tracebacks", tracebacks(err.read()))
    err.close()
    log.info("kill %d done (%s)", t["kills"], "while writing" if writing else "not writing")


def kills(work: Path, n: int, rng: random.Random, which: str) -> tuple[Tally, str]:
    """``n`` SIGKILLs of ``weave run`` on the project's DAG (``which="real"``) or the toy DAG."""
    t = Tally()
    k = _setup(work, which)
    full_s = _uninterrupted_s(k, t)
    t.notes.append(f"an uninterrupted run took {full_s:.1f} s")
    trial = -1
    while t["kills"] < n and trial < 3 * n:
        trial += 1
        _kill_once(k, trial, full_s, rng, t)
    t.add("build_folders_before_last_run", len(list(k.store.glob("*/*/.tmp-*"))))
    final = weave(k.args, k.env)
    t.add("tracebacks", tracebacks(final.stdout, final.stderr))
    t.add("last_run_failed", int(final.returncode != 0))
    t.add("build_folders_after_last_run", len(list(k.store.glob("*/*/.tmp-*"))))
    v = weave(["verify", *(["--dag", k.args[2]] if which == "toy" else [])], k.env)
    t.add("tracebacks", tracebacks(v.stdout, v.stderr))
    t.add("verify_failed_after_last_run", int(v.returncode != 0))
    return t, k.what
