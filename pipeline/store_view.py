"""What the artifact reader and writer need from a store (:class:`pipeline.artifacts.ArtifactStore` provides it).

A structural protocol, so that ``reader`` and ``writer`` depend on this
interface rather than on the store module that builds on them (no import
cycle). Paths are strings in the store's filesystem (local paths or
protocol-stripped object-store paths); layout in docs/architecture.md.
"""

from __future__ import annotations

from typing import Any, Protocol

import fsspec

from .integrity import Check

__all__ = ["StoreView"]


class StoreView(Protocol):
    """What :class:`~pipeline.reader.Artifact` and :class:`~pipeline.writer.ArtifactWriter` call on a store."""

    fs: fsspec.AbstractFileSystem
    local: bool

    def path(self, stage: str, unit: str, key: str) -> str:
        """The artifact folder of ``(stage, unit, key)``."""
        ...

    def unit_dir(self, stage: str, unit: str) -> str:
        """The folder holding every key of ``(stage, unit)``."""
        ...

    def manifest(self, stage: str, unit: str, key: str) -> dict[str, Any]:
        """The artifact's checked manifest."""
        ...

    def check(self, stage: str, unit: str, key: str, *, full: bool = False) -> Check:
        """The cheap (sizes) or ``full`` (sha256) integrity check of the artifact."""
        ...

    def quarantine(self, stage: str, unit: str, key: str, *, full: bool = False) -> str | None:
        """Move a damaged artifact aside; where it went, or None when it was intact."""
        ...
