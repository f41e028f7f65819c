"""Content keys: sha256 over canonical JSON (docs/architecture.md).

``key = sha256(canonical_json({stage, unit, code, params, inputs, extra}))``

Canonical JSON sorts keys, uses no whitespace and rejects NaN/Inf, so the same
logical content always hashes to the same key on every machine.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from typing import Any

__all__ = ["canonical_json", "sha256_hex", "content_key", "file_digest"]


def canonical_json(obj: Any) -> str:
    """Deterministic JSON text of ``obj`` (sorted keys, compact, no NaN)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)


def sha256_hex(data: str | bytes) -> str:
    """Hex sha256 of text (UTF-8) or bytes."""
    if isinstance(data, str):
        data = data.encode("utf-8")
    return hashlib.sha256(data).hexdigest()


def file_digest(path: str, chunk: int = 1 << 20) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def content_key(
    *,
    stage: str,
    unit: str,
    code: str,
    params: Mapping[str, Any],
    inputs: Mapping[str, Mapping[str, str]],
    extra: Mapping[str, Any] | None = None,
) -> str:
    """The content key of one (stage, unit).

    Args:
        stage: stage name in the DAG.
        unit: unit name (clip, reference, or ``all`` for whole-dataset stages).
        code: code fingerprint of the stage module and its project imports.
        params: the stage's validated params, JSON-serialisable.
        inputs: ``{upstream stage: {unit: key}}`` of the input artifacts.
        extra: unit-specific content that is not an artifact (e.g. the digest
            of a source file read by ``load``).
    """
    payload = {
        "stage": stage,
        "unit": unit,
        "code": code,
        "params": dict(params),
        "inputs": {s: dict(sorted(u.items())) for s, u in sorted(inputs.items())},
        "extra": dict(extra or {}),
    }
    return sha256_hex(canonical_json(payload))
