"""Build folders of interrupted writers: who owns them, when they are stale, what the sweep and gc remove."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pipeline import hygiene
from pipeline.artifacts import ArtifactStore
from pipeline.maintenance import collect, sweep_stale_builds, verify_store

K = "a" * 64


def dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_build_folder_names_their_writer():
    name = hygiene.tmp_name(K)
    assert name.startswith(".tmp-aaaaaaaaaaaa-") and name.endswith(f"-{os.getpid()}-{socket.gethostname()}")
    assert not hygiene.is_stale(name, time.time())  # this process is alive


def test_stale_when_the_writer_is_gone_on_this_host():
    host = socket.gethostname()
    assert hygiene.is_stale(f".tmp-{K[:12]}-0123abcd-{dead_pid()}-{host}", time.time())
    assert not hygiene.is_stale(f".tmp-{K[:12]}-0123abcd-{os.getppid()}-{host}", time.time())


def test_a_reused_pid_does_not_keep_a_folder_alive():
    host = socket.gethostname()
    parent = os.getppid()
    started = hygiene.process_start_time(parent)
    if started is None:  # no process table with start times here (not Linux)
        return
    assert hygiene.is_stale(f".tmp-{K[:12]}-0123abcd-{parent}-{host}", started - 60)


def test_other_hosts_folders_are_stale_only_past_the_age():
    name = f".tmp-{K[:12]}-0123abcd-123-some-other-host.example"
    now = time.time()
    assert not hygiene.is_stale(name, now - 10 * 3600)
    assert not hygiene.is_stale(name, now - 10 * 3600, max_age_s=24 * 3600, now=now)
    assert hygiene.is_stale(name, now - 25 * 3600, max_age_s=24 * 3600, now=now)


def test_unnamed_legacy_folders_are_stale_when_older_than_this_process():
    assert hygiene.is_stale(".tmp-aaaaaaaaaaaa-0123abcd", 1.0)
    assert not hygiene.is_stale(".tmp-aaaaaaaaaaaa-0123abcd", time.time() + 5)


def _store_with_leftovers(tmp_path: Path) -> tuple[ArtifactStore, dict[str, Path]]:
    store = ArtifactStore(str(tmp_path / "arts"))
    w = store.writer("s", "u", K)
    w.array("x", np.zeros(3))
    w.commit({"metrics": {}})
    unit = tmp_path / "arts" / "s" / "u"
    host = socket.gethostname()
    paths = {
        "dead": unit / f".tmp-{K[:12]}-00000001-{dead_pid()}-{host}",
        "live": store.writer("s", "u", "b" * 64).dir,  # a writer of this (running) process
        "corrupt": unit / hygiene.corrupt_name(K),
        "scratch": unit / f".scratch-{K[:16]}",
    }
    for p in paths.values():
        p.mkdir(exist_ok=True)
        (p / "f").write_bytes(b"12345")
    return store, paths


def test_the_run_sweep_removes_only_dead_writers_folders(tmp_path):
    store, paths = _store_with_leftovers(tmp_path)
    removed = sweep_stale_builds(store, ["s"])
    assert [r.path for r in removed] == [str(paths["dead"])]
    assert not paths["dead"].exists()
    assert paths["live"].exists() and paths["corrupt"].exists() and paths["scratch"].exists()
    assert store.check("s", "u", K).state == "ok"


def test_gc_deletes_moved_aside_damage_only_when_asked(tmp_path):
    store, paths = _store_with_leftovers(tmp_path)
    dry = collect(store, dry_run=True)
    assert {i.path for i in dry.removed} == {str(paths["dead"])} and paths["dead"].exists()
    first = collect(store)
    assert {i.path for i in first.removed} == {str(paths["dead"])}
    assert {i.kind for i in first.kept} == {"tmp", "corrupt"}  # the live writer's folder and the damage
    second = collect(store, corrupt=True)
    assert {i.path for i in second.removed} == {str(paths["corrupt"])} and second.bytes_removed == 5
    assert paths["live"].exists() and paths["scratch"].exists()
    assert [c.state for c in verify_store(store)] == ["ok"]


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_child_pids_and_running_tell_live_zombie_and_reaped_children() -> None:
    proc = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE)
    try:
        assert proc.pid in hygiene.child_pids(os.getpid())
        assert hygiene.running(proc.pid)
    finally:
        proc.stdin.close()  # the child exits; until it is waited for it is a zombie
    deadline = time.monotonic() + 10
    while hygiene.running(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.02)
    assert not hygiene.running(proc.pid)
    assert hygiene.pid_alive(proc.pid)  # a zombie still has its pid
    proc.wait()
    assert not hygiene.running(proc.pid)
    assert proc.pid not in hygiene.child_pids(os.getpid())
