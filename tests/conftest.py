"""Shared fixtures: the installed `weave` executable and an isolated Prefect home."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def prefect_home(tmp_path_factory) -> Path:
    """One Prefect home for every subprocess of the session (the DB is created once)."""
    return tmp_path_factory.mktemp("prefect-home")


@pytest.fixture
def weave(prefect_home):
    """Run `weave ...` in a subprocess; returns CompletedProcess (text)."""
    exe = Path(sys.executable).with_name("weave")

    def _run(*args: str, env: dict[str, str] | None = None, cwd: Path | None = None, check: bool = False):
        e = {**os.environ, "PREFECT_HOME": str(prefect_home), "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
             "PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS": "180", "COLUMNS": "200"}
        e.pop("PREFECT_API_URL", None)
        e.update(env or {})
        proc = subprocess.run([str(exe), *args], capture_output=True, text=True, env=e, cwd=cwd, timeout=600)
        if check and proc.returncode != 0:
            raise AssertionError(f"weave {' '.join(args)} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
        return proc

    return _run
