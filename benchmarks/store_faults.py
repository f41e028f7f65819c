"""Fault injection against the artifact store and the CLI: races, kill -9, random damage.

Run: ``python benchmarks/store_faults.py [--races 200] [--kills 50] [--corruptions 100]
[--kill-dag real|toy] [--seed 0]`` (Linux: it reads ``/proc`` to find processes).

Three experiments, each on temporary stores (never ``./artifacts``):

* **races** — 2–4 spawned processes execute the same unit (same content key)
  at the same instant through :func:`pipeline.execute.execute_unit`, so their
  commits collide; plus threads doing the same on a ``memory://`` store (the
  object-store protocol: upload, then manifest with an exclusive create). A
  false failure is any unit reported ``failed``; each trial also checks that
  exactly one writer published, the artifact passes the full check and no
  build folder is left.
* **kills** (:mod:`fault_kills`) — ``weave run --until retarget --clips 'sub3*'`` on the project's
  DAG (``--kill-dag real``; or the toy DAG of :mod:`pipeline.toy` with a slow
  source stage) is killed with SIGKILL, alternately at a uniformly random
  moment of a whole run and at a random moment after a unit started writing.
  Before each trial the retarget artifact (and every other trial the load
  artifact) is deleted so there is work to interrupt. After each kill: every
  folder with a final name must pass the full check (else it is a
  *complete-looking partial*), and no process of the killed run may remain
  (the temporary Prefect server included). A last, uninterrupted run must
  succeed, leave no build folder and verify clean.
* **corruptions** — a random file of a random artifact of the toy DAG is
  truncated, has a byte flipped, is deleted, or the manifest is replaced by
  garbage; then ``weave status --json``, ``weave verify --json`` and
  ``weave run --verify`` run as subprocesses. *Detected* means verify named
  the artifact and exited 1, and the run put an intact artifact back (the
  damaged copy moved aside). ``status`` flags what the cheap check can see.

Every command's output is searched for a Python traceback. Prints a table and,
as its last line, one JSON object with the keys race_trials,
race_false_failures, kills, complete_looking_partials, corruptions,
corruptions_detected, tracebacks.
"""

from __future__ import annotations

import argparse
import json
import logging
import multiprocessing as mp
import os
import random
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from fault_kills import kills
from fault_tools import Tally, child_env, tracebacks, weave
from rich.console import Console
from rich.logging import RichHandler
from rich.table import Table

from pipeline.artifacts import ArtifactStore
from pipeline.execute import UnitJob, execute_unit
from pipeline.integrity import MANIFEST
from pipeline.maintenance import verify_store
from pipeline.toy import write_dag

log = logging.getLogger("store_faults")
# --------------------------------------------------------------------------- races
def _race_worker(inbox: Any, outbox: Any, go: Any) -> None:
    while True:
        item = inbox.get()
        if item is None:
            return
        trial, job = item
        outbox.put(("ready", trial, None, False))
        while go.value < trial:
            time.sleep(0.0002)
        r = execute_unit(job)
        outbox.put((r.status, trial, r.error, r.raced))


def _toy_job(dag: Path, stage: str, unit: str) -> UnitJob:
    from pipeline.flow import schedule
    from pipeline.plan import build_plan

    plan = build_plan(dag)
    jobs, _ = schedule(plan, stage, {})
    return next(j for j in jobs if j.unit.name == unit)


def races(work: Path, trials: int, rng: random.Random) -> Tally:
    t = Tally()
    dag = write_dag(work / "race", units=1, frames=4096)
    job = _toy_job(dag, "source", "u000")
    unit_dir = Path(job.store_url, "source", "u000")
    ctx = mp.get_context("spawn")
    go, outbox = ctx.Value("i", -1), ctx.Queue()
    inboxes = [ctx.Queue() for _ in range(4)]
    procs = [ctx.Process(target=_race_worker, args=(q, outbox, go), daemon=True) for q in inboxes]
    for p in procs:
        p.start()
    try:
        for trial in range(trials):
            k = rng.randint(2, 4)
            for q in inboxes[:k]:
                q.put((trial, job))
            for _ in range(k):
                outbox.get(timeout=300)
            go.value = trial
            results = [outbox.get(timeout=300) for _ in range(k)]
            t.add("trials")
            t.add("writers", k)
            t.add("false_failures", sum(s == "failed" for s, *_ in results))
            t.add("lost_races", sum(raced for *_, raced in results))
            t.add("cached_before_compute", sum(s == "cached" and not raced for s, _, _, raced in results))
            if sum(s == "computed" for s, *_ in results) != 1:
                t.add("not_exactly_one_publisher")
            store = ArtifactStore(job.store_url)
            if store.check("source", "u000", job.key, full=True).state != "ok":
                t.add("damaged_results")
            left = [p.name for p in unit_dir.iterdir() if p.name != job.key]
            t.add("leftover_folders", len(left))
            for s, _, err, _ in results:
                if s == "failed":
                    t.notes.append(f"race trial {trial}: {err}")
            shutil.rmtree(unit_dir / job.key)
    finally:
        for q in inboxes:
            q.put(None)
        for p in procs:
            p.join(timeout=30)
    return t


def memory_races(work: Path, trials: int, rng: random.Random) -> Tally:
    """The same race with threads on a memory:// store (no rename: upload, then an exclusive manifest)."""
    import fsspec

    t = Tally()
    dag = write_dag(work / "race-mem", units=1, frames=1024, store="memory://bench-race")
    job = _toy_job(dag, "source", "u000")
    fs = fsspec.filesystem("memory")
    for trial in range(trials):
        k = rng.randint(2, 4)
        barrier = threading.Barrier(k)
        results: list[Any] = []
        lock = threading.Lock()

        def go(barrier: threading.Barrier, lock: threading.Lock, results: list[Any]) -> None:
            barrier.wait()
            r = execute_unit(job)
            with lock:
                results.append(r)

        threads = [threading.Thread(target=go, args=(barrier, lock, results)) for _ in range(k)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        t.add("trials")
        t.add("writers", k)
        t.add("false_failures", sum(r.status == "failed" for r in results))
        t.add("lost_races", sum(r.raced for r in results))
        t.add("cached_before_compute", sum(r.status == "cached" and not r.raced for r in results))
        if sum(r.status == "computed" for r in results) != 1:
            t.add("not_exactly_one_publisher")
        if ArtifactStore(job.store_url).check("source", "u000", job.key, full=True).state != "ok":
            t.add("damaged_results")
        t.notes += [f"memory race trial {trial}: {r.error}" for r in results if r.status == "failed"]
        fs.rm(ArtifactStore(job.store_url).path("source", "u000", job.key), recursive=True)
    return t


# --------------------------------------------------------------------------- corruptions
GARBAGE = [b'{"key": broken', b"{}", b"[]", b"", b"null", b'"manifest"', b"\xff\xfe\x00\x01",
           b'{"key": 1, "schema_version": 2, "files": {}}']


def _corrupt(art: Path, rng: random.Random) -> str:
    files = [p for p in art.rglob("*") if p.is_file() and p.stat().st_size > 0]
    kind = rng.choice(["truncate", "flip", "delete", "garbage manifest"])
    if kind == "garbage manifest":
        man = art / MANIFEST
        if rng.random() < 0.3:  # valid JSON, plausible fields, one recorded size wrong
            doc = json.loads(man.read_text())
            rel = rng.choice(sorted(doc["files"]))
            doc["files"][rel]["size"] += rng.randint(1, 100)
            man.write_text(json.dumps(doc))
            return f"manifest: size of {rel} altered"
        payload = rng.choice(GARBAGE + [bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))])
        man.write_bytes(payload)
        return "manifest replaced by garbage"
    f = rng.choice(files)
    rel = f.relative_to(art).as_posix()
    if kind == "truncate":
        size = f.stat().st_size
        with open(f, "r+b") as h:
            h.truncate(rng.randrange(size))
        return f"truncate {rel}"
    if kind == "flip":
        data = bytearray(f.read_bytes())
        i = rng.randrange(len(data))
        data[i] ^= 1 << rng.randrange(8)
        f.write_bytes(bytes(data))
        return f"flip a bit of {rel}"
    f.unlink()
    return f"delete {rel}"


def corruptions(work: Path, n: int, rng: random.Random) -> Tally:
    from pipeline.prefect_server import TemporaryServer

    t = Tally()
    dag = write_dag(work / "corrupt-toy", units=6, frames=2048)
    store = ArtifactStore(str(dag.parent / "artifacts"))
    home = work / "prefect-corrupt"
    os.environ["PREFECT_HOME"] = str(home)
    with TemporaryServer() as server:  # one server for every `weave run` of this experiment
        env = {**child_env(home), "PREFECT_API_URL": server.api_url}
        first = weave(["run", "--dag", str(dag)], env)
        t.add("tracebacks", tracebacks(first.stdout, first.stderr))
        if first.returncode != 0:
            raise SystemExit(f"populating run failed: {first.stderr[-2000:]}")
        for trial in range(n):
            intact = [c for c in verify_store(store, full=False) if c.state == "ok"]
            target = Path(rng.choice(intact).path)
            stage, unit, key = target.parts[-3], target.parts[-2], target.name
            what = _corrupt(target, rng)
            t.add("corruptions")
            t.add(what.split(" ")[0] if not what.startswith("manifest") else "manifest")

            st = weave(["status", "--dag", str(dag), "--json"], env)
            ver = weave(["verify", "--dag", str(dag), "--json"], env)
            run = weave(["run", "--dag", str(dag), "--verify"], env)
            t.add("tracebacks", tracebacks(st.stdout, st.stderr, ver.stdout, ver.stderr, run.stdout, run.stderr))
            try:
                rows = json.loads(st.stdout)
                row = next(r for r in rows if (r["stage"], r["unit"]) == (stage, unit))
                t.add("status_flagged", int(row["state"] == "corrupt" or row["key"] != key))
            except (json.JSONDecodeError, StopIteration, KeyError):
                t.add("status_unreadable")
            try:
                doc = json.loads(ver.stdout)
                named = any(p["path"] == str(target) for p in doc["problems"])
            except (json.JSONDecodeError, KeyError):
                named = False
            verified = ver.returncode == 1 and named
            repaired = run.returncode == 0 and store.check(stage, unit, key, full=True).state == "ok"
            t.add("verify_named_it", int(verified))
            t.add("run_repaired_it", int(repaired))
            t.add("detected", int(verified and repaired))
            if not (verified and repaired):
                t.notes.append(f"corruption {trial} ({what} in {stage}/{unit}) not handled: verify rc "
                               f"{ver.returncode}, run rc {run.returncode}: {run.stderr[-300:]}")
            log.info("corruption %d/%d: %s in %s/%s", trial + 1, n, what, stage, unit)
        clean = weave(["verify", "--dag", str(dag)], env)
        t.add("verify_failed_at_end", int(clean.returncode != 0))
        t.add("moved_aside", len(list(Path(store.root).glob("*/*/.corrupt-*"))))
    return t


# --------------------------------------------------------------------------- report
def main(argv: list[str] | None = None) -> dict[str, int]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--races", type=int, default=200)
    ap.add_argument("--memory-races", type=int, default=50)
    ap.add_argument("--kills", type=int, default=50)
    ap.add_argument("--corruptions", type=int, default=100)
    ap.add_argument("--kill-dag", choices=("real", "toy"), default="real")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s",
                        handlers=[RichHandler(console=Console(stderr=True), show_path=False)])
    for noisy in ("pipeline", "prefect", "httpx"):
        logging.getLogger(noisy).setLevel(logging.ERROR)
    rng = random.Random(a.seed)
    work = Path(tempfile.mkdtemp(prefix="weave-store-faults-"))
    timings: dict[str, float] = {}
    try:
        t0 = time.perf_counter()
        kill, what = kills(work, a.kills, rng, a.kill_dag)
        timings["kills"] = time.perf_counter() - t0
        log.info("kills done in %.0f s: %s", timings["kills"], kill.counts)
        t0 = time.perf_counter()
        race = races(work, a.races, rng)
        mem = memory_races(work, a.memory_races, rng)
        timings["races"] = time.perf_counter() - t0
        log.info("races done in %.0f s: %s; memory: %s", timings["races"], race.counts, mem.counts)
        t0 = time.perf_counter()
        cor = corruptions(work, a.corruptions, rng)
        timings["corruptions"] = time.perf_counter() - t0
    finally:
        if not a.keep:
            shutil.rmtree(work, ignore_errors=True)

    table = Table(title=f"store faults (seed {a.seed}, {os.cpu_count()} CPUs, {sys.platform})", show_lines=True)
    for col in ("experiment", "what ran", "trials", "outcome"):
        table.add_column(col, overflow="fold")

    def fmt(t: Tally, *names: str) -> str:
        return ", ".join(f"{k.replace('_', ' ')} {t[k]}" for k in names)

    table.add_row("races (processes)", "2-4 spawned processes execute one toy unit (same key) at once; local store",
                  str(race["trials"]), fmt(race, "writers", "false_failures", "lost_races", "cached_before_compute",
                                           "not_exactly_one_publisher", "damaged_results", "leftover_folders"))
    table.add_row("races (threads, memory://)", "2-4 threads, same unit, object-store protocol (no rename)",
                  str(mem["trials"]), fmt(mem, "writers", "false_failures", "lost_races", "cached_before_compute",
                                          "not_exactly_one_publisher", "damaged_results"))
    table.add_row("kill -9", what + f"; {kill.notes[0]}", str(kill["kills"]),
                  fmt(kill, "kills_at_a_random_moment", "kills_after_a_write_began", "killed_while_writing",
                      "killed_with_a_server", "finished_before_the_kill", "complete_looking_partials",
                      "processes_left", "build_folders_before_last_run", "build_folders_after_last_run",
                      "last_run_failed", "verify_failed_after_last_run"))
    table.add_row("corruptions", "toy DAG, 6 units x 3 stages; each damage then status, verify, run --verify "
                  "(subprocesses)", str(cor["corruptions"]),
                  fmt(cor, "truncate", "flip", "delete", "manifest", "status_flagged", "verify_named_it",
                      "run_repaired_it", "detected", "moved_aside", "verify_failed_at_end"))
    table.add_row("time", "", "", ", ".join(f"{k} {v / 60:.1f} min" for k, v in timings.items()))
    out = Console(width=160)
    out.print(table)
    for note in race.notes + mem.notes + kill.notes[1:] + cor.notes:
        out.print(f"note: {note}", soft_wrap=True, markup=False)
    result = {
        "race_trials": race["trials"] + mem["trials"],
        "race_false_failures": race["false_failures"] + mem["false_failures"],
        "kills": kill["kills"],
        "complete_looking_partials": kill["complete_looking_partials"],
        "corruptions": cor["corruptions"],
        "corruptions_detected": cor["detected"],
        "tracebacks": kill["tracebacks"] + cor["tracebacks"],
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
