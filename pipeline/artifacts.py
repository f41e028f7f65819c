"""The content-addressed artifact store (``docs/architecture.md``): layout, atomic commit, checked reads.

Layout::

    <root>/<stage>/<unit>/<key>/
        manifest.json   written last; records every other file's size and sha256
        data.zarr/      arrays (Zarr v3, Blosc-zstd + shuffle, a crc32c per chunk) with attrs
        *.parquet       tables
        <other files>   figures, reports

``root`` is a local folder or any fsspec URL (``s3://bucket/weave``,
``file://``, ``memory://``).

Guarantees:

* **Atomic publication.** An artifact is built in a folder named after its
  writer (:mod:`pipeline.hygiene`, :mod:`pipeline.writer`). On local disks the build folder is a
  sibling of the final one and publishing is one ``os.replace``: a reader
  sees no folder or the whole artifact. Object stores have no rename: the
  artifact is built locally, its files are uploaded, and the manifest is
  uploaded last (with an exclusive create where the backend offers one), so a
  folder without a manifest is never taken for an artifact.
* **Idempotent commit under races.** When the final folder already holds an
  intact artifact with the same key, the later writer discards its copy and
  :attr:`ArtifactWriter.published` is False (same key means same content by
  construction). A damaged folder in the way is moved aside, then the commit
  retries.
* **Checked reads.** Every open, listing and reuse runs the cheap check of
  :mod:`pipeline.integrity` (manifest valid, every recorded file present with
  its size); ``verify=True`` / :meth:`ArtifactStore.check` with ``full``
  also compares digests, and every Zarr chunk carries its own crc32c, so a
  flipped byte in array data fails the read instead of returning a wrong value.
  Damage surfaces as :class:`ArtifactCorrupt` naming the file, never as a
  decoder's traceback.
* **Nothing is deleted silently.** A damaged artifact is moved aside to
  ``.corrupt-<key>-<time>-<rand>`` in its unit folder (:meth:`ArtifactStore.quarantine`).
"""

from __future__ import annotations

import logging
import os
import shutil
from typing import Any

import fsspec

from .filesystem import StoreError, open_filesystem
from .hygiene import corrupt_name
from .integrity import DATA, MANIFEST, Check, check_artifact
from .reader import Artifact, ArtifactCorrupt, ArtifactMissing
from .writer import SCHEMA_VERSION, ArtifactWriter, library_versions, utc_now

__all__ = [
    "MANIFEST",
    "DATA",
    "SCHEMA_VERSION",
    "StoreError",
    "ArtifactMissing",
    "ArtifactCorrupt",
    "ArtifactStore",
    "ArtifactWriter",
    "Artifact",
    "Check",
    "library_versions",
    "utc_now",
]

log = logging.getLogger(__name__)


class ArtifactStore:
    """A store rooted at a local folder or an fsspec URL."""

    def __init__(self, root: str | os.PathLike[str]):
        self.url = str(root)
        self.fs, self.root = open_filesystem(self.url)
        self.local = isinstance(self.fs, fsspec.implementations.local.LocalFileSystem)

    def __repr__(self) -> str:
        return f"ArtifactStore({self.url!r})"

    def _join(self, *parts: str) -> str:
        return "/".join([self.root.rstrip("/"), *parts])

    def path(self, stage: str, unit: str, key: str) -> str:
        return self._join(stage, unit, key)

    def unit_dir(self, stage: str, unit: str) -> str:
        return self._join(stage, unit)

    def _isdir(self, p: str) -> bool:
        return os.path.isdir(p) if self.local else bool(self.fs.isdir(p))

    def _names(self, p: str, dirs_only: bool = True) -> list[str]:
        """Entry names of a folder (empty when missing or not a folder)."""
        if self.local:
            try:
                with os.scandir(p) as it:
                    return sorted(e.name for e in it if not dirs_only or e.is_dir(follow_symlinks=False))
            except (FileNotFoundError, NotADirectoryError):
                return []
        try:
            infos = self.fs.ls(p, detail=True)
        except (FileNotFoundError, NotADirectoryError):
            return []
        return sorted(i["name"].rstrip("/").rsplit("/", 1)[-1] for i in infos
                      if not dirs_only or i.get("type") == "directory")

    # -- reading ------------------------------------------------------------
    def check(self, stage: str, unit: str, key: str, *, full: bool = False) -> Check:
        """The state of one artifact (cheap: manifest and sizes; ``full``: also digests)."""
        return check_artifact(self.fs, self.path(stage, unit, key), stage, unit, key, local=self.local, full=full)

    def exists(self, stage: str, unit: str, key: str, *, full: bool = False) -> bool:
        """Whether a complete, intact artifact exists (the cheap check, or the ``full`` one)."""
        return self.check(stage, unit, key, full=full).ok

    def stages(self) -> list[str]:
        """Stage folders in the store."""
        return [n for n in self._names(self.root.rstrip("/") or "/") if not n.startswith(".")]

    def units(self, stage: str) -> list[str]:
        return [n for n in self._names(self._join(stage)) if not n.startswith(".")]

    def key_folders(self, stage: str, unit: str) -> list[str]:
        """Names of every key folder of (stage, unit), intact or not (build and moved-aside folders excluded)."""
        return [n for n in self._names(self._join(stage, unit), dirs_only=False) if not n.startswith(".")]

    def keys(self, stage: str, unit: str) -> list[str]:
        """Intact artifacts' keys for (stage, unit), newest first."""
        found = []
        for name in self.key_folders(stage, unit):
            c = self.check(stage, unit, name)
            if c.ok and c.manifest is not None:
                created = c.manifest.get("created")
                found.append((created if isinstance(created, str) else "", name))
        return [k for _, k in sorted(found, reverse=True)]

    def manifest(self, stage: str, unit: str, key: str) -> dict[str, Any]:
        """The validated manifest; raises :class:`ArtifactMissing` or :class:`ArtifactCorrupt`."""
        c = self.check(stage, unit, key)
        if c.ok and c.manifest is not None:
            return c.manifest
        if c.state in ("missing", "incomplete"):
            raise ArtifactMissing(f"no artifact {stage}/{unit}/{key[:12]} in {self.url}")
        raise ArtifactCorrupt(c.path, c.problems)

    def open(self, stage: str, unit: str, key: str, *, verify: bool = False) -> Artifact:
        """Open a complete artifact (checked cheaply, or fully with ``verify``)."""
        c = self.check(stage, unit, key, full=verify)
        if c.state in ("missing", "incomplete"):
            raise ArtifactMissing(f"no artifact {stage}/{unit}/{key[:12]} in {self.url}")
        if not c.ok:
            raise ArtifactCorrupt(c.path, c.problems)
        return Artifact(self, stage, unit, key, manifest=c.manifest)

    # -- writing and repair ---------------------------------------------------
    def writer(self, stage: str, unit: str, key: str) -> ArtifactWriter:
        return ArtifactWriter(self, stage, unit, key)

    def delete(self, stage: str, unit: str, key: str) -> None:
        p = self.path(stage, unit, key)
        if self.fs.exists(p):
            self.fs.rm(p, recursive=True)

    def quarantine(self, stage: str, unit: str, key: str, *, full: bool = False) -> str | None:
        """Move a damaged artifact folder aside (never delete it); returns where it went.

        Returns None when there was nothing damaged to move: the folder vanished
        (another process moved it first) or it turned out to be an intact
        artifact published meanwhile (it is then left, or put back, in place).
        """
        src = self.path(stage, unit, key)
        dst = f"{self.unit_dir(stage, unit)}/{corrupt_name(key)}"
        if not self.local:
            if not self.fs.exists(src):
                return None
            self.fs.mv(src, dst, recursive=True)
            log.warning("%s: damaged artifact moved aside to %s", src, dst)
            return dst
        try:
            os.rename(src, dst)
        except FileNotFoundError:
            return None
        moved = check_artifact(self.fs, dst, stage, unit, key, local=True, full=full)
        if moved.ok:  # an intact artifact replaced the damaged one between our check and the rename
            try:
                os.rename(dst, src)
            except OSError:
                shutil.rmtree(dst, ignore_errors=True)  # an equal artifact (same key) is in place
            return None
        log.warning("%s: damaged artifact moved aside to %s", src, dst)
        return dst
