"""Nothing the `weave` process starts outlives it: the lifeline, and the temporary Prefect server."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from pipeline import hygiene


def gone(pid: int, within_s: float) -> bool:
    """Whether ``pid`` stops running (exits; a zombie of an exited child of ours counts) within ``within_s``."""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        if not hygiene.running(pid):
            return True
        time.sleep(0.1)
    return False


PARENT = textwrap.dedent("""\
    import os, subprocess, sys, time
    child = subprocess.Popen([sys.executable, "-m", "pipeline.lifeline", str(os.getpid()), "--",
                              sys.executable, "-c", "import time; time.sleep(600)"])
    print(child.pid, flush=True)
    time.sleep(600)
    """)


def test_lifeline_command_dies_with_a_killed_parent():
    parent = subprocess.Popen([sys.executable, "-c", PARENT], stdout=subprocess.PIPE, text=True)
    try:
        child = int(parent.stdout.readline())
        time.sleep(0.5)  # the lifeline arms itself, then becomes the command
        assert not gone(child, 0.2)
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        assert gone(child, 30), f"process {child} outlived its killed parent"
    finally:
        parent.kill()


def test_lifeline_does_not_start_a_command_for_a_dead_parent():
    r = subprocess.run([sys.executable, "-m", "pipeline.lifeline", "1", "--", sys.executable, "-c", "print('ran')"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "ran" not in r.stdout


SERVER = textwrap.dedent("""\
    import os, time
    from pipeline.prefect_server import TemporaryServer
    s = TemporaryServer().start()
    print(s.process.pid, os.environ["PREFECT_API_URL"], flush=True)
    time.sleep(600)
    """)


@pytest.mark.slow
def test_temporary_prefect_server_dies_with_a_killed_weave(tmp_path):
    env = {**os.environ, "PREFECT_HOME": str(tmp_path / "prefect"), "PREFECT_SERVER_ANALYTICS_ENABLED": "false"}
    env.pop("PREFECT_API_URL", None)
    parent = subprocess.Popen([sys.executable, "-c", SERVER], stdout=subprocess.PIPE, text=True, env=env)
    try:
        pid, url = parent.stdout.readline().split()
        import urllib.request

        with urllib.request.urlopen(f"{url}/health", timeout=10) as r:
            assert r.status == 200
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        assert gone(int(pid), 60), "the Prefect server outlived the killed process that started it"
    finally:
        parent.kill()
