"""The content-addressed artifact store (DESIGN.md §3).

Layout::

    <root>/<stage>/<unit>/<key>/
        manifest.json   written last: its presence marks a complete artifact
        data.zarr/      arrays (Zarr v3) with attrs
        *.parquet       tables
        <other files>   figures, reports

``root`` is a local folder or any fsspec URL (``s3://bucket/weave``, ``file://``,
``memory://``). Writes are atomic: an artifact is built in a temporary folder
(a sibling on local disks, so the final step is one ``os.replace``; a local
scratch folder for remote stores, uploaded with the manifest last). A crash
leaves at most a ``.tmp-*`` folder, never one that looks complete.

In a notebook::

    from pipeline import store
    a = store.open("load", "sub3_largebox_003")      # latest for the current dag.yaml
    a["joints"], a.attrs["fps"], a.table("frames"), a.manifest["metrics"]
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
import uuid
from collections.abc import Iterator, Mapping
from datetime import UTC, datetime
from functools import cached_property
from importlib import metadata
from pathlib import Path
from typing import Any

import fsspec
import numpy as np

__all__ = [
    "MANIFEST",
    "SCHEMA_VERSION",
    "ArtifactStore",
    "ArtifactWriter",
    "Artifact",
    "ArtifactMissing",
    "open",
    "open_all",
    "library_versions",
]

log = logging.getLogger(__name__)

MANIFEST = "manifest.json"
DATA = "data.zarr"
SCHEMA_VERSION = 1
_TRACKED_LIBS = ("numpy", "mujoco", "torch", "zarr", "pyarrow", "prefect", "pydantic", "trimesh", "scipy", "mink", "smplx")


class ArtifactMissing(LookupError):
    """No complete artifact for the requested stage/unit/key."""


def library_versions() -> dict[str, str]:
    """Versions of the libraries that shape results (read from metadata, not imported)."""
    out = {}
    for lib in _TRACKED_LIBS:
        try:
            out[lib] = metadata.version(lib)
        except metadata.PackageNotFoundError:
            pass
    return out


def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


class ArtifactStore:
    """A store rooted at a local folder or an fsspec URL."""

    def __init__(self, root: str | os.PathLike[str]):
        self.url = str(root)
        self.fs, self.root = fsspec.core.url_to_fs(self.url)
        self.local = isinstance(self.fs, fsspec.implementations.local.LocalFileSystem)

    def __repr__(self) -> str:
        return f"ArtifactStore({self.url!r})"

    def _join(self, *parts: str) -> str:
        return "/".join([self.root.rstrip("/"), *parts])

    def path(self, stage: str, unit: str, key: str) -> str:
        return self._join(stage, unit, key)

    def exists(self, stage: str, unit: str, key: str) -> bool:
        return self.fs.exists(self._join(stage, unit, key, MANIFEST))

    def keys(self, stage: str, unit: str) -> list[str]:
        """Complete artifacts' keys for (stage, unit), newest first."""
        base = self._join(stage, unit)
        if not self.fs.exists(base):
            return []
        found = []
        for p in self.fs.ls(base, detail=False):
            name = p.rstrip("/").rsplit("/", 1)[-1]
            if name.startswith(".") or not self.fs.exists(f"{p.rstrip('/')}/{MANIFEST}"):
                continue
            found.append((self.manifest(stage, unit, name).get("created", ""), name))
        return [k for _, k in sorted(found, reverse=True)]

    def units(self, stage: str) -> list[str]:
        base = self._join(stage)
        if not self.fs.exists(base):
            return []
        return sorted(p.rstrip("/").rsplit("/", 1)[-1] for p in self.fs.ls(base, detail=False) if self.fs.isdir(p))

    def manifest(self, stage: str, unit: str, key: str) -> dict[str, Any]:
        p = self._join(stage, unit, key, MANIFEST)
        try:
            with self.fs.open(p, "r") as f:
                return json.load(f)
        except FileNotFoundError as e:
            raise ArtifactMissing(f"no artifact {stage}/{unit}/{key[:12]} in {self.url}") from e

    def open(self, stage: str, unit: str, key: str) -> "Artifact":
        if not self.exists(stage, unit, key):
            raise ArtifactMissing(f"no artifact {stage}/{unit}/{key[:12]} in {self.url}")
        return Artifact(self, stage, unit, key)

    def writer(self, stage: str, unit: str, key: str) -> "ArtifactWriter":
        return ArtifactWriter(self, stage, unit, key)

    def delete(self, stage: str, unit: str, key: str) -> None:
        p = self.path(stage, unit, key)
        if self.fs.exists(p):
            self.fs.rm(p, recursive=True)


class ArtifactWriter:
    """Builds one artifact in a temporary folder; ``commit`` publishes it atomically."""

    def __init__(self, store: ArtifactStore, stage: str, unit: str, key: str):
        self.store, self.stage, self.unit, self.key = store, stage, unit, key
        if store.local:
            parent = Path(store.path(stage, unit, key)).parent
            parent.mkdir(parents=True, exist_ok=True)
            self.dir = parent / f".tmp-{key[:12]}-{uuid.uuid4().hex[:8]}"
            self.dir.mkdir()
        else:
            self.dir = Path(tempfile.mkdtemp(prefix=f"weave-{stage}-{unit}-"))
        self._group = None
        self._arrays: list[str] = []
        self._tables: list[str] = []
        self._closed = False
        self._scratch: Path | None = None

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
        """Write an array (Blosc-zstd + shuffle) with optional attrs (units, dims, names)."""
        from zarr.codecs import BloscCodec

        data = np.ascontiguousarray(data)
        if data.dtype.kind == "f" and not np.all(np.isfinite(data)):
            raise ValueError(f"{self.stage}/{self.unit}: array '{name}' contains NaN or Inf")
        arr = self.group.create_array(
            name,
            shape=data.shape,
            dtype=data.dtype,
            chunks=chunks or data.shape or (1,),
            compressors=[BloscCodec(cname="zstd", clevel=5, shuffle="shuffle")],
            overwrite=True,
        )
        arr[...] = data
        if attrs:
            arr.attrs.update(_jsonable(dict(attrs)))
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
                p = Path(self.store.path(self.stage, self.unit, self.key)).parent / f".scratch-{self.key[:16]}"
            else:
                p = Path(tempfile.gettempdir()) / "weave-scratch" / self.stage / self.unit / self.key[:16]
            p.mkdir(parents=True, exist_ok=True)
            self._scratch = p
        return self._scratch

    # -- publication ------------------------------------------------------
    def commit(self, manifest: Mapping[str, Any]) -> str:
        """Write the manifest last and publish; returns the artifact path."""
        if self._closed:
            raise RuntimeError("writer already closed")
        body = _jsonable(
            {**manifest, "arrays": self._arrays, "tables": self._tables, "schema_version": SCHEMA_VERSION}
        )
        final = self.store.path(self.stage, self.unit, self.key)
        (self.dir / MANIFEST).write_text(json.dumps(body, indent=2, sort_keys=True))
        if self.store.local:
            if Path(final).exists():
                if (Path(final) / MANIFEST).exists():
                    log.info("artifact %s already published concurrently; keeping it", final)
                    shutil.rmtree(self.dir, ignore_errors=True)
                    self._closed = True
                    return final
                shutil.rmtree(final)
            os.replace(self.dir, final)
        else:
            fs = self.store.fs
            for src in sorted(self.dir.rglob("*")):
                if src.is_file() and src.name != MANIFEST:
                    fs.put_file(str(src), f"{final}/{src.relative_to(self.dir).as_posix()}")
            fs.put_file(str(self.dir / MANIFEST), f"{final}/{MANIFEST}")
            shutil.rmtree(self.dir, ignore_errors=True)
        self._closed = True
        if self._scratch is not None:
            shutil.rmtree(self._scratch, ignore_errors=True)
        return final

    def abort(self) -> None:
        """Discard everything written (nothing becomes visible)."""
        if not self._closed:
            shutil.rmtree(self.dir, ignore_errors=True)
            self._closed = True


class Artifact:
    """A complete artifact opened for reading (arrays are read lazily)."""

    def __init__(self, store: ArtifactStore, stage: str, unit: str, key: str):
        self.store, self.stage, self.unit, self.key = store, stage, unit, key
        self.path = store.path(stage, unit, key)

    def __repr__(self) -> str:
        return f"Artifact({self.stage}/{self.unit}/{self.key[:12]})"

    @cached_property
    def manifest(self) -> dict[str, Any]:
        return self.store.manifest(self.stage, self.unit, self.key)

    @property
    def metrics(self) -> dict[str, Any]:
        return dict(self.manifest.get("metrics", {}))

    @cached_property
    def group(self):
        """The root Zarr group, read-only."""
        import zarr

        if self.store.local:
            return zarr.open_group(f"{self.path}/{DATA}", mode="r", zarr_format=3)
        url = self.store.fs.unstrip_protocol(f"{self.path}/{DATA}")
        return zarr.open_group(url, mode="r", zarr_format=3)

    @property
    def attrs(self) -> dict[str, Any]:
        return dict(self.group.attrs)

    def array_names(self) -> list[str]:
        return list(self.manifest.get("arrays", []))

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self.array_names():
            raise KeyError(f"{self}: no array '{name}' (arrays: {self.array_names()})")
        return self.group[name][...]

    def __contains__(self, name: str) -> bool:
        return name in self.array_names()

    def array_attrs(self, name: str) -> dict[str, Any]:
        return dict(self.group[name].attrs)

    def ragged(self, name: str) -> Iterator[np.ndarray]:
        values, offsets = self[name], self[f"{name}_offsets"]
        for a, b in zip(offsets[:-1], offsets[1:]):
            yield values[a:b]

    def table_names(self) -> list[str]:
        return list(self.manifest.get("tables", []))

    def table(self, name: str):
        import pandas as pd

        with self.store.fs.open(f"{self.path}/{name}.parquet", "rb") as f:
            return pd.read_parquet(f)

    def file(self, name: str) -> str:
        """Path (local) or URL (remote) of an extra file."""
        p = f"{self.path}/{name}"
        return p if self.store.local else self.store.fs.unstrip_protocol(p)


def _utc_now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def open(stage: str, unit: str | None = None, *, key: str | None = None, dag: str | None = None,
         profile: str | None = None) -> Artifact:
    """Open an artifact: by ``key``, or the one matching the current DAG's key.

    Args:
        stage: stage name.
        unit: unit name; may be omitted when the stage has exactly one unit.
        key: an explicit content key (any version, not only the current one).
        dag: path of the DAG file (default: $WEAVE_DAG or the project's dag.yaml).
        profile: DAG profile whose params define "current".
    """
    from .plan import build_plan, default_dag_path

    plan = build_plan(dag or default_dag_path(), profile=profile).settle_dataset_keys()
    store = plan.store
    sp = plan.stage(stage)
    if unit is None:
        if len(sp.units) != 1:
            raise ArtifactMissing(f"stage '{stage}' has {len(sp.units)} units; pass unit= one of {list(sp.units)}")
        unit = next(iter(sp.units))
    if key is None:
        if unit not in sp.keys:
            raise ArtifactMissing(f"stage '{stage}' has no unit '{unit}' (units: {list(sp.units)})")
        key = sp.keys[unit]
    return store.open(stage, unit, key)


def open_all(stage: str, *, dag: str | None = None, profile: str | None = None) -> dict[str, Artifact]:
    """All current artifacts of a stage, by unit (units without a current artifact are left out)."""
    from .plan import build_plan, default_dag_path

    plan = build_plan(dag or default_dag_path(), profile=profile).settle_dataset_keys()
    sp = plan.stage(stage)
    return {u: plan.store.open(stage, u, k) for u, k in sp.keys.items() if plan.store.exists(stage, u, k)}
