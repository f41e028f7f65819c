"""Writing one artifact: a build folder filled by a stage, then an atomic, idempotent commit.

Locally the build folder is a sibling of the final one and publishing is one
``os.replace``; on object stores the files are uploaded and the manifest last
(see :mod:`pipeline.artifacts` for the guarantees).
"""

from __future__ import annotations

import errno
import json
import logging
import os
import shutil
from collections.abc import Mapping
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from .filesystem import StoreError, create_exclusive
from .hygiene import remote_build_root, tmp_name
from .integrity import DATA, MANIFEST, record_files
from .store_view import StoreView

__all__ = ["SCHEMA_VERSION", "ArtifactWriter", "library_versions", "utc_now"]

log = logging.getLogger(__name__)

SCHEMA_VERSION = 2
"""Artifact layout version: 2 records every file's size and sha256 in the manifest."""
_TRACKED_LIBS = ("numpy", "mujoco", "torch", "zarr", "pyarrow", "prefect", "pydantic", "trimesh", "scipy", "mink",
                 "smplx")
_RENAME_CLASH = {errno.ENOTEMPTY, errno.EEXIST, errno.EISDIR, errno.ENOTDIR}


def library_versions() -> dict[str, str]:
    """Versions of the libraries that shape results (read from metadata, not imported)."""
    out = {}
    for lib in _TRACKED_LIBS:
        try:
            out[lib] = metadata.version(lib)
        except metadata.PackageNotFoundError:
            pass
    return out


def utc_now() -> str:
    """The current UTC time, ISO 8601 with milliseconds (manifests' ``created``)."""
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, np.generic):
        return _jsonable(x.item())
    if isinstance(x, Path):
        return str(x)
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


class ArtifactWriter:
    """Builds one artifact in a build folder; ``commit`` publishes it atomically."""

    def __init__(self, store: StoreView, stage: str, unit: str, key: str):
        self.store, self.stage, self.unit, self.key = store, stage, unit, key
        if store.local:
            parent = Path(store.unit_dir(stage, unit))
            parent.mkdir(parents=True, exist_ok=True)
            self.dir = parent / tmp_name(key)
        else:
            parent = remote_build_root()
            parent.mkdir(parents=True, exist_ok=True)
            self.dir = parent / tmp_name(key)
        self.dir.mkdir()
        self._group = None
        self._arrays: list[str] = []
        self._tables: list[str] = []
        self._closed = False
        self._scratch: Path | None = None
        self.published: bool | None = None
        """After commit: True when this writer published the artifact, False when an intact one
        with the same key was already there (this copy was discarded)."""

    # -- content ----------------------------------------------------------
    @property
    def group(self):
        """The artifact's root Zarr v3 group (created on first use)."""
        if self._group is None:
            import zarr

            self._group = zarr.open_group(str(self.dir / DATA), mode="w", zarr_format=3)
            self._group.attrs["schema_version"] = SCHEMA_VERSION
        return self._group

    def array(
        self,
        name: str,
        data: np.ndarray,
        *,
        attrs: Mapping[str, Any] | None = None,
        chunks: tuple[int, ...] | None = None,
    ) -> None:
        """Write an array (Blosc-zstd + shuffle, crc32c-checked chunks) with optional attrs."""
        from zarr.codecs import BloscCodec, Crc32cCodec

        data = np.ascontiguousarray(data)
        if data.dtype.kind == "f" and not np.all(np.isfinite(data)):
            raise ValueError(f"{self.stage}/{self.unit}: array '{name}' contains NaN or Inf")
        arr = self.group.create_array(
            name,
            shape=data.shape,
            dtype=data.dtype,
            chunks=chunks or data.shape or (1,),
            compressors=[BloscCodec(cname="zstd", clevel=5, shuffle="shuffle"), Crc32cCodec()],
            overwrite=True,
        )
        arr[...] = data
        if attrs:
            arr.attrs.update(_jsonable(dict(attrs)))
        if name not in self._arrays:
            self._arrays.append(name)

    def ragged(self, name: str, parts: list[np.ndarray], *, attrs: Mapping[str, Any] | None = None) -> None:
        """Write a list of arrays (same trailing shape) as ``name`` plus ``name_offsets`` (len+1)."""
        offsets = np.zeros(len(parts) + 1, dtype=np.int64)
        offsets[1:] = np.cumsum([len(p) for p in parts])
        values = np.concatenate(parts, axis=0) if parts else np.zeros((0,))
        self.array(name, values, attrs=attrs)
        self.array(f"{name}_offsets", offsets)

    def attrs(self, **kv: Any) -> None:
        """Update the root group's attrs (fps, joint names, units, ...)."""
        self.group.attrs.update(_jsonable(kv))

    def table(self, name: str, table: Any) -> None:
        """Write a table (pandas DataFrame or dict of columns) as ``<name>.parquet``."""
        import pandas as pd

        df = table if isinstance(table, pd.DataFrame) else pd.DataFrame(table)
        df.to_parquet(self.dir / f"{name}.parquet", index=False)
        if name not in self._tables:
            self._tables.append(name)

    def file(self, name: str) -> Path:
        """A local path inside the artifact for an extra file (PNG, HTML, MJCF)."""
        if "/" in name or name in (MANIFEST, DATA) or name.startswith("."):
            raise ValueError(f"bad artifact file name {name!r}")
        return self.dir / name

    def scratch_dir(self) -> Path:
        """A local folder keyed by this artifact's content key that survives a crashed or killed
        run and is deleted when the artifact is committed: resumable stages (training) keep their
        checkpoints here, so re-running the same key continues where the last attempt stopped."""
        if self._scratch is None:
            if self.store.local:
                p = Path(self.store.unit_dir(self.stage, self.unit)) / f".scratch-{self.key[:16]}"
            else:
                p = remote_build_root().parent / "weave-scratch" / self.stage / self.unit / self.key[:16]
            p.mkdir(parents=True, exist_ok=True)
            self._scratch = p
        return self._scratch

    # -- publication ------------------------------------------------------
    def commit(self, manifest: Mapping[str, Any]) -> str:
        """Record every file's digest in the manifest, write it last and publish; returns the artifact path.

        :attr:`published` then says whether this writer's copy became the artifact.
        """
        if self._closed:
            raise RuntimeError("writer already closed")
        for field, mine in (("key", self.key), ("stage", self.stage), ("unit", self.unit)):
            if field in manifest and manifest[field] != mine:
                raise ValueError(f"manifest {field} {manifest[field]!r} differs from the writer's {mine!r}")
        body = _jsonable({
            **manifest, "key": self.key, "stage": self.stage, "unit": self.unit,
            "arrays": self._arrays, "tables": self._tables, "schema_version": SCHEMA_VERSION,
            "files": record_files(self.dir),
        })
        text = json.dumps(body, indent=2, sort_keys=True)
        final = self.store.path(self.stage, self.unit, self.key)
        (self.dir / MANIFEST).write_text(text)
        try:
            self.published = self._publish_local(final) if self.store.local else self._publish_remote(final, text)
        except BaseException:
            self.abort()
            raise
        self._closed = True
        if self._scratch is not None:
            shutil.rmtree(self._scratch, ignore_errors=True)
        return final

    def _discard(self, final: str) -> bool:
        log.info("artifact %s already published by another writer; discarding this copy", final)
        shutil.rmtree(self.dir, ignore_errors=True)
        return False

    def _publish_local(self, final: str) -> bool:
        for _ in range(5):
            try:
                os.replace(self.dir, final)
                return True
            except OSError as e:
                if e.errno not in _RENAME_CLASH:
                    raise
            c = self.store.check(self.stage, self.unit, self.key)
            if c.ok:
                return self._discard(final)
            if c.state != "missing":
                self.store.quarantine(self.stage, self.unit, self.key)
        raise StoreError(f"{final}: could not publish (the folder kept being replaced by other writers)")

    def _publish_remote(self, final: str, text: str) -> bool:
        fs = self.store.fs
        if self.store.check(self.stage, self.unit, self.key).ok:
            return self._discard(final)
        for src in sorted(self.dir.rglob("*")):
            if src.is_file() and src.name != MANIFEST:
                fs.put_file(str(src), f"{final}/{src.relative_to(self.dir).as_posix()}")
        target = f"{final}/{MANIFEST}"
        if not create_exclusive(fs, target, text.encode()):
            if self.store.check(self.stage, self.unit, self.key).ok:
                return self._discard(final)
            fs.pipe_file(target, text.encode())  # the manifest in the way was damaged: ours replaces it
        shutil.rmtree(self.dir, ignore_errors=True)
        return True

    def abort(self) -> None:
        """Discard everything written (nothing becomes visible)."""
        if not self._closed:
            shutil.rmtree(self.dir, ignore_errors=True)
            self._closed = True
