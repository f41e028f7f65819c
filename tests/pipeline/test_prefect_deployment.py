"""The Prefect deployment end to end, with Prefect's own server, CLI and client.

The commands are the ones docs/pipeline.md gives: ``prefect server start``,
``weave serve`` (registers and serves ``weave/default``), ``prefect deployment
run weave/default --param ... --watch``. The DAG is the toy one
(:mod:`pipeline.toy`) in a temporary folder, so the test needs no robot data.
Both background processes are stopped by the test, whatever happens.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

from pipeline.toy import write_dag

pytestmark = pytest.mark.slow

BIN = Path(sys.executable).parent


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stop(proc: subprocess.Popen) -> None:
    """SIGTERM the process group, then SIGKILL what is left after 20 s."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=20)
    except ProcessLookupError:
        pass


def _wait(what: str, ok, timeout_s: float, procs: list[subprocess.Popen]) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if ok():
            return
        for p in procs:
            assert p.poll() is None, f"{p.args[:3]} exited with {p.returncode} while waiting for {what}"
        time.sleep(0.5)
    raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")


@pytest.fixture
def server(tmp_path: Path) -> Iterator[dict[str, str]]:
    """A Prefect server on a free local port; yields the environment that points at it."""
    port = _free_port()
    env = dict(os.environ, PREFECT_HOME=str(tmp_path / "prefect-home"),
               PREFECT_API_URL=f"http://127.0.0.1:{port}/api", PREFECT_SERVER_ANALYTICS_ENABLED="false",
               DO_NOT_TRACK="1", PREFECT_SERVER_UI_ENABLED="false")
    log = open(tmp_path / "server.log", "w")
    proc = subprocess.Popen([str(BIN / "prefect"), "server", "start", "--host", "127.0.0.1", "--port", str(port)],
                            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)

    def healthy() -> bool:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/health", timeout=2) as r:
                return r.status == 200
        except OSError:
            return False

    try:
        _wait("the Prefect server", healthy, 180, [proc])
        yield env
    finally:
        _stop(proc)
        log.close()


def _flow_runs(env: dict[str, str]) -> list[dict]:
    """Every flow run of deployment weave/default with its task-run states and the artifact keys (via the client)."""
    code = """
import asyncio, json
from prefect.client.orchestration import get_client
from prefect.client.schemas.filters import FlowRunFilter, FlowRunFilterId
from prefect.client.schemas.sorting import FlowRunSort

async def main():
    async with get_client() as c:
        dep = await c.read_deployment_by_name("weave/default")
        runs = await c.read_flow_runs(sort=FlowRunSort.START_TIME_ASC)
        out = []
        for r in runs:
            if r.deployment_id != dep.id:
                continue
            tasks = await c.read_task_runs(flow_run_filter=FlowRunFilter(id=FlowRunFilterId(any_=[r.id])))
            out.append({"state": r.state.name if r.state else None, "parameters": r.parameters,
                        "tasks": sorted(t.state.name if t.state else "Pending" for t in tasks)})
        arts = await c.read_artifacts()
        print(json.dumps({"runs": out, "artifacts": sorted({a.key for a in arts if a.key})}))

asyncio.run(main())
"""
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_deployment_runs_the_dag_and_a_second_run_is_cached(tmp_path: Path, server: dict[str, str]) -> None:
    dag = write_dag(tmp_path / "project", units=2)
    serve_log = open(tmp_path / "serve.log", "w")
    serve = subprocess.Popen([str(BIN / "weave"), "serve", "--dag", str(dag)], env=server, stdout=serve_log,
                             stderr=subprocess.STDOUT, start_new_session=True)
    try:
        def registered() -> bool:
            probe = subprocess.run([str(BIN / "prefect"), "deployment", "inspect", "weave/default"], env=server,
                                   capture_output=True, text=True, timeout=60)
            return probe.returncode == 0

        _wait("weave serve to register weave/default", registered, 180, [serve])
        run = [str(BIN / "prefect"), "deployment", "run", "weave/default", "--param", "until=double",
               "--watch", "--watch-timeout", "300"]
        first = subprocess.run(run, env=server, capture_output=True, text=True, timeout=400)
        assert first.returncode == 0, first.stdout + first.stderr
        store = dag.parent / "artifacts"
        assert sorted(p.name for p in (store / "source").iterdir()) == ["u000", "u001"]
        assert sorted(p.name for p in (store / "double").iterdir()) == ["u000", "u001"]
        assert not (store / "total").exists()  # until=double: the dataset stage did not run

        second = subprocess.run(run, env=server, capture_output=True, text=True, timeout=400)
        assert second.returncode == 0, second.stdout + second.stderr

        # the API records task states asynchronously: wait (bounded) until the second run's are final
        deadline = time.monotonic() + 60
        while True:
            seen = _flow_runs(server)
            runs = seen["runs"]
            if (len(runs) == 2 and not {"Pending", "Running"} & set(runs[1]["tasks"])) or time.monotonic() > deadline:
                break
            time.sleep(0.5)
        assert [r["state"] for r in runs] == ["Completed", "Completed"]
        assert all(r["parameters"].get("until") == "double" for r in runs)
        assert runs[0]["tasks"] == ["Completed"] * 4  # source and double, two units each
        assert runs[1]["tasks"] == ["Cached"] * 4
        assert {"source-metrics", "double-metrics"} <= set(seen["artifacts"])
    finally:
        _stop(serve)
        serve_log.close()
    assert serve.poll() is not None
