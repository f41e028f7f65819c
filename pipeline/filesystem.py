"""Store filesystems: opening a store URL and the exclusive create of object stores.

A store root is a local folder or any fsspec URL (``s3://bucket/weave``,
``file://``, ``memory://``); see ``docs/architecture.md`` for the layout.
"""

from __future__ import annotations

import inspect
from typing import Any

import fsspec
from fsspec.registry import known_implementations

__all__ = ["StoreError", "open_filesystem", "exclusive_create_supported", "create_exclusive"]


class StoreError(RuntimeError):
    """The store cannot be used as configured (unknown protocol, missing filesystem package, ...)."""


def open_filesystem(url: str) -> tuple[Any, str]:
    """``(filesystem, root path)`` for a store URL or folder.

    Raises:
        StoreError: one line naming the URL and, for a known protocol whose
            package is missing, the command that installs it.
    """
    try:
        return fsspec.core.url_to_fs(url)
    except ImportError as e:
        proto = url.split("://", 1)[0]
        known = known_implementations.get(proto, {})
        pkg = str(known.get("class", "")).split(".", 1)[0]
        if pkg:
            raise StoreError(f"store {url}: the '{proto}' filesystem needs the '{pkg}' package: "
                             f"pip install {pkg}") from e
        raise StoreError(f"store {url}: {e}") from e
    except ValueError as e:
        raise StoreError(f"store {url}: {e}") from e


def exclusive_create_supported(fs: Any) -> bool:
    """Whether the backend's ``pipe_file`` takes ``mode="create"`` (write only if absent)."""
    impl = getattr(type(fs), "_pipe_file", None) or type(fs).pipe_file
    try:
        return "mode" in inspect.signature(impl).parameters
    except (TypeError, ValueError):
        return False


def create_exclusive(fs: Any, path: str, data: bytes) -> bool:
    """Write ``path`` only if it does not exist; False if it did.

    Exclusive where the backend supports ``mode="create"``; otherwise a check
    followed by a write (two writers may then both write: same key, same content).
    """
    if exclusive_create_supported(fs):
        try:
            fs.pipe_file(path, data, mode="create")
            return True
        except FileExistsError:
            return False
    if fs.exists(path):
        return False
    fs.pipe_file(path, data)
    return True
