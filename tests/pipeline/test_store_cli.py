"""The store's guarantees through the real `weave` executable (subprocesses, Prefect, the toy DAG)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline.hygiene import child_pids, running
from pipeline.toy import write_dag

pytestmark = pytest.mark.slow


def one_line(proc) -> str:
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


def test_usage_errors_of_the_real_executable_are_one_line(tmp_path, weave):
    dag = str(write_dag(tmp_path))
    for args, code, text in [
        (("run", "--set", "source.work_s=[1"), 2, "not a plain YAML value"),
        (("run", "--set", "source.work_s=!!python/name:os.system"), 2, "could not determine a constructor"),
        (("run", "--workers", "-3"), 2, "--workers"),
        (("run", "--clips", "zzz*"), 1, "nothing to run"),
    ]:
        p = weave(*args, "--dag", dag)
        assert p.returncode == code and text in one_line(p), (args, p.stderr)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to find the server process")
def test_kill_9_leaves_no_server_and_no_complete_looking_partial(tmp_path, weave, prefect_home):
    dag = write_dag(tmp_path, units=2, work_s=60.0)
    exe = Path(sys.executable).with_name("weave")
    env = {**os.environ, "PREFECT_HOME": str(prefect_home), "PREFECT_SERVER_ANALYTICS_ENABLED": "false"}
    env.pop("PREFECT_API_URL", None)
    proc = subprocess.Popen([str(exe), "run", "--dag", str(dag)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    store = tmp_path / "artifacts" / "source"
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and not list(store.glob("*/.tmp-*")):
            assert proc.poll() is None, "the run ended before writing"
            time.sleep(0.2)
        assert list(store.glob("*/.tmp-*")), "no unit started writing"
        spawned = child_pids(proc.pid)
        assert spawned, "the run has no server process"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and any(running(p) for p in spawned):
            time.sleep(0.2)
        assert not any(running(p) for p in spawned), "a process of the killed run is still running"
    finally:
        proc.kill()
    assert [p for p in store.glob("*/*") if not p.name.startswith(".")] == []  # nothing looks complete
    leftover = list(store.glob("*/.tmp-*"))
    gc = json.loads(weave("gc", "--dag", str(dag), "--dry-run", "--json", check=True).stdout)
    assert sorted(i["path"] for i in gc["removed"]) == sorted(str(p) for p in leftover)

    again = weave("run", "--dag", str(dag), "--set", "source.work_s=0", check=True)
    assert "Traceback" not in again.stderr
    assert list(store.glob("*/.tmp-*")) == []  # the next run swept the dead writer's folders
    assert weave("verify", "--dag", str(dag)).returncode == 0


def test_damage_is_reported_then_repaired_by_run(tmp_path, weave):
    dag = str(write_dag(tmp_path, units=2))
    weave("run", "--dag", dag, check=True)
    rows = json.loads(weave("status", "--dag", dag, "--json", check=True).stdout)
    key = {(r["stage"], r["unit"]): r["key"] for r in rows}
    broken = tmp_path / "artifacts" / "source" / "u000" / key[("source", "u000")]
    (broken / "manifest.json").write_text('{"key": broken')
    flipped = tmp_path / "artifacts" / "double" / "u001" / key[("double", "u001")] / "data.zarr" / "y" / "c" / "0" / "0"
    data = bytearray(flipped.read_bytes())
    data[-2] ^= 0x20
    flipped.write_bytes(bytes(data))

    rows = {(r["stage"], r["unit"]): r for r in json.loads(weave("status", "--dag", dag, "--json", check=True).stdout)}
    assert rows[("source", "u000")]["state"] == "corrupt" and rows[("double", "u001")]["state"] == "fresh"
    v = weave("verify", "--dag", dag)
    assert v.returncode == 1 and str(broken) in v.stderr and str(flipped) in v.stderr

    run = weave("run", "--dag", dag, check=True)
    assert "source/u000: was damaged (manifest.json: not valid JSON" in run.stderr
    assert weave("verify", "--dag", dag).returncode == 1  # the flipped byte needs --verify
    fixed = weave("run", "--dag", dag, "--verify", check=True)
    assert "double/u001: was damaged (data.zarr/y/c/0/0: content differs" in fixed.stderr
    assert weave("verify", "--dag", dag).returncode == 0
    aside = sorted(p.parent.parent.name for p in (tmp_path / "artifacts").glob("*/*/.corrupt-*/manifest.json"))
    assert aside == ["u000", "u001"]  # both damaged copies kept
    gone = json.loads(weave("gc", "--dag", dag, "--corrupt", "--json", check=True).stdout)
    assert len(gone["removed"]) == 2 and not list((tmp_path / "artifacts").glob("*/*/.corrupt-*"))
