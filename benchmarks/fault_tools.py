"""Helpers shared by the store fault-injection experiments: tallies, ``weave`` subprocesses, /proc.

Linux only (processes are found through ``/proc``).
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

from pipeline.hygiene import running

WEAVE = str(Path(sys.executable).with_name("weave"))
TRACEBACK = "Traceback (most recent call last)"


@dataclass
class Tally:
    """Counts of one experiment, for the table and the JSON line."""

    counts: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def add(self, name: str, n: int = 1) -> None:
        self.counts[name] = self.counts.get(name, 0) + n

    def __getitem__(self, name: str) -> int:
        return self.counts.get(name, 0)


def child_env(prefect_home: Path, **extra: str) -> dict[str, str]:
    """The environment of a ``weave`` subprocess: its own Prefect home, no outside store or API."""
    env = {**os.environ, "PREFECT_HOME": str(prefect_home), "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
           "PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS": "180", "COLUMNS": "200"}
    env.pop("PREFECT_API_URL", None)
    env.pop("WEAVE_ARTIFACTS", None)
    env.update(extra)
    return env


def weave(args: list[str], env: dict[str, str], timeout: float = 900) -> subprocess.CompletedProcess[str]:
    """Run the ``weave`` CLI of this interpreter's environment to completion."""
    return subprocess.run([WEAVE, *args], capture_output=True, text=True, env=env, timeout=timeout)


def tracebacks(*texts: str) -> int:
    """How many Python tracebacks the texts contain."""
    return sum(t.count(TRACEBACK) for t in texts)


def servers_of(prefect_home: Path) -> list[int]:
    """Live uvicorn processes started with this PREFECT_HOME (whoever their parent is)."""
    needle = f"PREFECT_HOME={prefect_home}".encode()
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            if b"uvicorn" in (d / "cmdline").read_bytes() and needle in (d / "environ").read_bytes().split(b"\0"):
                if running(int(d.name)):
                    out.append(int(d.name))
        except OSError:
            continue
    return out
