"""Reading a committed artifact: arrays, tables, files and attrs, with damage reported by file.

Every read that fails on damaged content raises :class:`ArtifactCorrupt`
naming the file, never a decoder's traceback.
"""

from __future__ import annotations

from collections.abc import Iterator
from functools import cached_property
from typing import Any

import numpy as np

from .filesystem import StoreError
from .integrity import DATA
from .store_view import StoreView

__all__ = ["ArtifactMissing", "ArtifactCorrupt", "Artifact"]


class ArtifactMissing(LookupError):
    """No complete artifact for the requested stage/unit/key."""


class ArtifactCorrupt(StoreError):
    """An artifact folder is damaged; ``problems`` name each bad file and what is wrong."""

    def __init__(self, path: str, problems: tuple[str, ...] | list[str]):
        self.path = path
        self.problems = tuple(problems) or (f"{path}: damaged",)
        super().__init__("corrupt artifact: " + "; ".join(self.problems))


class Artifact:
    """A complete artifact opened for reading (arrays are read lazily).

    Reading damaged content raises :class:`ArtifactCorrupt` naming the file.
    """

    def __init__(self, store: StoreView, stage: str, unit: str, key: str,
                 manifest: dict[str, Any] | None = None):
        self.store, self.stage, self.unit, self.key = store, stage, unit, key
        self.path = store.path(stage, unit, key)
        if manifest is not None:
            self.__dict__["manifest"] = manifest

    def __repr__(self) -> str:
        return f"Artifact({self.stage}/{self.unit}/{self.key[:12]})"

    @cached_property
    def manifest(self) -> dict[str, Any]:
        return self.store.manifest(self.stage, self.unit, self.key)

    @property
    def metrics(self) -> dict[str, Any]:
        return dict(self.manifest.get("metrics", {}))

    def _corrupt(self, what: str, e: BaseException) -> ArtifactCorrupt:
        return ArtifactCorrupt(f"{self.path}/{what}", [f"{self.path}/{what}: cannot be read: {type(e).__name__}: {e}"])

    @cached_property
    def group(self):
        """The root Zarr group, read-only."""
        import zarr

        url = f"{self.path}/{DATA}" if self.store.local else self.store.fs.unstrip_protocol(f"{self.path}/{DATA}")
        try:
            return zarr.open_group(url, mode="r", zarr_format=3)
        except Exception as e:
            raise self._corrupt(DATA, e) from e

    @property
    def attrs(self) -> dict[str, Any]:
        return dict(self.group.attrs)

    def array_names(self) -> list[str]:
        return list(self.manifest.get("arrays", []))

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self.array_names():
            raise KeyError(f"{self}: no array '{name}' (arrays: {self.array_names()})")
        try:
            return self.group[name][...]
        except ArtifactCorrupt:
            raise
        except Exception as e:
            raise self._corrupt(f"{DATA}/{name}", e) from e

    def __contains__(self, name: str) -> bool:
        return name in self.array_names()

    def array_attrs(self, name: str) -> dict[str, Any]:
        try:
            return dict(self.group[name].attrs)
        except ArtifactCorrupt:
            raise
        except Exception as e:
            raise self._corrupt(f"{DATA}/{name}", e) from e

    def ragged(self, name: str) -> Iterator[np.ndarray]:
        values, offsets = self[name], self[f"{name}_offsets"]
        for a, b in zip(offsets[:-1], offsets[1:]):
            yield values[a:b]

    def table_names(self) -> list[str]:
        return list(self.manifest.get("tables", []))

    def table(self, name: str):
        import pandas as pd

        if name not in self.table_names():
            raise KeyError(f"{self}: no table '{name}' (tables: {self.table_names()})")
        try:
            with self.store.fs.open(f"{self.path}/{name}.parquet", "rb") as f:
                return pd.read_parquet(f)
        except Exception as e:
            raise self._corrupt(f"{name}.parquet", e) from e

    def file(self, name: str) -> str:
        """Path (local) or URL (remote) of an extra file."""
        p = f"{self.path}/{name}"
        return p if self.store.local else self.store.fs.unstrip_protocol(p)
