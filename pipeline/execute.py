"""Execute one (stage, unit): reuse its artifact if the key exists, else run and commit.

This is the whole of what a Prefect task does; it is plain Python so that it
is tested without Prefect and runs the same on a thread, a process or a Dask
worker (a :class:`UnitJob` is small and picklable).
"""

from __future__ import annotations

import logging
import os
import platform
import socket
import time
import traceback
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

from .stage import Inputs, StageError, UnitPlan, UnitRejected, load_stage_module
from .store import ArtifactStore, _utc_now, library_versions

__all__ = ["UnitJob", "UnitResult", "execute_unit"]

log = logging.getLogger(__name__)

Status = Literal["computed", "cached", "failed", "skipped", "rejected", "dropped"]
"""skipped: an input failed; rejected: a quality gate said no (UnitRejected); dropped: an input was rejected."""


@dataclass(frozen=True)
class UnitJob:
    """Everything needed to execute one unit, independent of the process it runs in."""

    stage: str
    module: str
    kind: str
    unit: UnitPlan
    params: Mapping[str, Any]
    code: str
    key: str
    store_url: str
    input_keys: Mapping[str, Mapping[str, str]]


@dataclass
class UnitResult:
    stage: str
    unit: str
    key: str
    status: Status
    seconds: float = 0.0
    metrics: dict[str, Any] = field(default_factory=dict)
    error: str | None = None
    path: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def execute_unit(job: UnitJob) -> UnitResult:
    """Run ``job`` unless its artifact exists; never raises for stage failures."""
    store = ArtifactStore(job.store_url)
    t0 = time.perf_counter()
    if job.unit.error:
        return UnitResult(job.stage, job.unit.name, job.key, "failed", error=job.unit.error)
    if store.exists(job.stage, job.unit.name, job.key):
        man = store.manifest(job.stage, job.unit.name, job.key)
        return UnitResult(job.stage, job.unit.name, job.key, "cached", time.perf_counter() - t0,
                          metrics=man.get("metrics", {}), path=store.path(job.stage, job.unit.name, job.key))
    writer = None
    try:
        mod = load_stage_module(job.module)
        params = mod.Params.model_validate(dict(job.params))
        artifacts = {
            s: {u: store.open(s, u, k) for u, k in sorted(units.items())} for s, units in job.input_keys.items()
        }
        writer = store.writer(job.stage, job.unit.name, job.key)
        metrics = mod.run(Inputs(job.unit, artifacts), params, writer) or {}
        seconds = time.perf_counter() - t0
        manifest = {
            "key": job.key,
            "stage": job.stage,
            "unit": job.unit.name,
            "clip": job.unit.clip,
            "kind": job.kind,
            "module": job.module,
            "params": params.model_dump(mode="json"),
            "inputs": {s: dict(u) for s, u in job.input_keys.items()},
            "unit_facts": dict(job.unit.key_extra),
            "code_fingerprint": job.code,
            "versions": {"python": platform.python_version(), **library_versions()},
            "host": socket.gethostname(),
            "pid": os.getpid(),
            "created": _utc_now(),
            "duration_s": round(seconds, 4),
            "metrics": dict(metrics),
        }
        path = writer.commit(manifest)
        log.info("%s/%s computed in %.2fs", job.stage, job.unit.name, seconds)
        return UnitResult(job.stage, job.unit.name, job.key, "computed", seconds, metrics=dict(metrics), path=path)
    except UnitRejected as e:
        if writer is not None:
            writer.abort()
        log.warning("%s/%s rejected: %s", job.stage, job.unit.name, e)
        return UnitResult(job.stage, job.unit.name, job.key, "rejected", time.perf_counter() - t0, error=str(e))
    except Exception as e:  # noqa: BLE001 - one unit's failure must not stop the run
        if writer is not None:
            writer.abort()
        msg = str(e) if isinstance(e, (StageError, ValueError, FileNotFoundError)) else f"{type(e).__name__}: {e}"
        log.error("%s/%s failed: %s", job.stage, job.unit.name, msg)
        log.debug("%s", traceback.format_exc())
        return UnitResult(job.stage, job.unit.name, job.key, "failed", time.perf_counter() - t0, error=msg)
