"""Leftovers of interrupted writes: naming them, telling stale from live, removing them.

A writer builds its artifact in a folder named after itself::

    .tmp-<key[:12]>-<random>-<pid>-<host>

(a sibling of the final folder on local stores; under ``$TMPDIR/weave-build/``
for object stores). Such a folder is *stale* when its writer is gone:

* written on this host by a process that no longer runs (or whose pid now
  belongs to a process started after the folder was last written), or
* written on another host and older than a caller-given age (no process table
  to ask there), or
* an unnamed legacy ``.tmp-*`` folder older than the current process.

A live writer's folder is never stale, so a second ``weave run`` on the same
store (or a Dask worker) never loses another run's work in progress.

Damaged artifacts are moved aside, not deleted, to ``.corrupt-<key>-<utc>-<random>``
in their unit folder; only ``weave gc --corrupt`` deletes those.
"""

from __future__ import annotations

import logging
import os
import shutil
import socket
import tempfile
import time
import uuid
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

__all__ = [
    "TMP_PREFIX",
    "CORRUPT_PREFIX",
    "SCRATCH_PREFIX",
    "Leftover",
    "tmp_name",
    "corrupt_name",
    "remote_build_root",
    "is_stale",
    "running",
    "child_pids",
    "find_leftovers",
    "remove",
]

log = logging.getLogger(__name__)

TMP_PREFIX = ".tmp-"
CORRUPT_PREFIX = ".corrupt-"
SCRATCH_PREFIX = ".scratch-"
_HOST = socket.gethostname()


def _boot_time() -> float | None:
    try:
        for line in Path("/proc/stat").read_text().splitlines():
            if line.startswith("btime "):
                return float(line.split()[1])
    except OSError:
        pass
    return None


_BOOT = _boot_time()
_TICKS = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") and "SC_CLK_TCK" in os.sysconf_names else 100


def process_start_time(pid: int) -> float | None:
    """Start time (Unix seconds) of process ``pid`` where the OS tells it (Linux ``/proc``), else None."""
    if _BOOT is None:
        return None
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[-1].split()
    try:
        return _BOOT + int(fields[19]) / _TICKS
    except (IndexError, ValueError):
        return None


_SELF_START = process_start_time(os.getpid()) or time.time()


def pid_alive(pid: int) -> bool:
    """Whether a process with this id exists on this host."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return True


def _stat_fields(pid: int) -> list[str] | None:
    """The fields of ``/proc/<pid>/stat`` after the command name (Linux), None when unreadable."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[-1].split()
    except OSError:
        return None


def running(pid: int) -> bool:
    """Whether ``pid`` exists and is not a zombie (Linux ``/proc``; elsewhere: whether it exists)."""
    if not pid_alive(pid):
        return False
    fields = _stat_fields(pid)
    return fields is None or (bool(fields) and fields[0] != "Z")


def child_pids(pid: int) -> list[int]:
    """Ids of the processes whose parent is ``pid`` (Linux ``/proc``; empty elsewhere)."""
    out = []
    proc = Path("/proc")
    if not proc.is_dir():
        return out
    for d in proc.iterdir():
        if d.name.isdigit():
            fields = _stat_fields(int(d.name))
            if fields and len(fields) > 1 and fields[1].isdigit() and int(fields[1]) == pid:
                out.append(int(d.name))
    return out


def tmp_name(key: str) -> str:
    """A fresh build-folder name naming its writer (this process on this host)."""
    return f"{TMP_PREFIX}{key[:12]}-{uuid.uuid4().hex[:8]}-{os.getpid()}-{_HOST}"


def corrupt_name(key: str) -> str:
    """A fresh name for a damaged artifact moved aside."""
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    return f"{CORRUPT_PREFIX}{key}-{stamp}-{uuid.uuid4().hex[:6]}"


def remote_build_root() -> Path:
    """Where writers to object stores build artifacts before uploading them."""
    return Path(tempfile.gettempdir()) / "weave-build"


def _owner(name: str) -> tuple[int, str] | None:
    """``(pid, host)`` from a build-folder name, None for unnamed (legacy) ones."""
    parts = name[len(TMP_PREFIX):].split("-", 3)
    if len(parts) != 4 or not parts[2].isdigit():
        return None
    return int(parts[2]), parts[3]


def is_stale(name: str, mtime: float, *, max_age_s: float | None = None, now: float | None = None) -> bool:
    """Whether the build folder ``name`` (last modified at ``mtime``) belongs to a writer that is gone."""
    now = time.time() if now is None else now
    owner = _owner(name)
    if owner is None:
        return mtime < _SELF_START
    pid, host = owner
    if host == _HOST:
        if pid == os.getpid():
            return False
        if not pid_alive(pid):
            return True
        started = process_start_time(pid)
        return started is not None and started > mtime + 1.0
    return max_age_s is not None and now - mtime > max_age_s


@dataclass(frozen=True)
class Leftover:
    """A folder left by an interrupted write or a repair."""

    path: str
    kind: str  # "tmp" | "corrupt" | "incomplete"
    mtime: float
    bytes: int
    stale: bool


def _size(fs: Any, path: str, local: bool) -> int:
    if local:
        total = 0
        for dirpath, _, names in os.walk(path):
            for n in names:
                try:
                    total += os.lstat(os.path.join(dirpath, n)).st_size
                except OSError:
                    pass
        return total
    try:
        return int(sum(int(i.get("size") or 0) for i in fs.find(path, detail=True).values()))
    except OSError:
        return 0


def _entries(fs: Any, folder: str, local: bool) -> Iterator[tuple[str, str, float, bool]]:
    """``(name, path, mtime, is_dir)`` of a folder's entries (nothing when it is missing)."""
    if local:
        try:
            with os.scandir(folder) as it:
                for e in it:
                    try:
                        st = e.stat(follow_symlinks=False)
                    except OSError:
                        continue
                    yield e.name, e.path, st.st_mtime, e.is_dir(follow_symlinks=False)
        except (FileNotFoundError, NotADirectoryError):
            return
        return
    try:
        infos = fs.ls(folder, detail=True)
    except (FileNotFoundError, NotADirectoryError):
        return
    for i in infos:
        p = i["name"].rstrip("/")
        m = i.get("mtime") or i.get("LastModified") or i.get("last_modified") or 0
        mtime = m.timestamp() if hasattr(m, "timestamp") else float(m or 0)
        yield p.rsplit("/", 1)[-1], p, mtime, i.get("type") == "directory"


def find_leftovers(
    fs: Any,
    unit_folders: Iterable[str],
    *,
    local: bool,
    max_age_s: float | None = None,
    incomplete: bool = False,
) -> list[Leftover]:
    """Build folders and moved-aside copies in the given unit folders (and, for object stores, the local
    build root); with ``incomplete``, also manifest-less key folders on object stores older than
    ``max_age_s`` (interrupted uploads)."""
    out: list[Leftover] = []
    now = time.time()
    for folder in unit_folders:
        for name, path, mtime, is_dir in _entries(fs, folder, local):
            if name.startswith(TMP_PREFIX):
                out.append(Leftover(path, "tmp", mtime, _size(fs, path, local),
                                    is_stale(name, mtime, max_age_s=max_age_s, now=now)))
            elif name.startswith(CORRUPT_PREFIX):
                out.append(Leftover(path, "corrupt", mtime, _size(fs, path, local), True))
            elif incomplete and not local and is_dir and not name.startswith("."):
                if not fs.exists(f"{path}/manifest.json") and max_age_s is not None and now - mtime > max_age_s:
                    out.append(Leftover(path, "incomplete", mtime, _size(fs, path, local), True))
    if not local:
        root = remote_build_root()
        for name, path, mtime, _ in _entries(None, str(root), True):
            if name.startswith(TMP_PREFIX):
                out.append(Leftover(path, "tmp", mtime, _size(None, path, True),
                                    is_stale(name, mtime, max_age_s=max_age_s, now=now)))
    return out


def remove(fs: Any, item: Leftover, *, local: bool) -> bool:
    """Delete one leftover; False when it vanished or could not be removed (logged)."""
    in_build_root = Path(item.path).is_relative_to(remote_build_root()) if not local else False
    try:
        if local or in_build_root:
            shutil.rmtree(item.path)
        else:
            fs.rm(item.path, recursive=True)
    except FileNotFoundError:
        return False
    except OSError as e:
        log.warning("could not remove %s: %s", item.path, e)
        return False
    return True
