"""Which entries of a source folder are clip files, in which format, and whether they can be read.

A clip file is ``<clip id>.pt`` (InterMimic tensors) or ``<clip id>.npz``
(SMPL-X parameters), except the ``*.object.npz`` object-track sidecars.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from motion.object_track import SIDECAR_SUFFIXES

__all__ = ["Format", "SUFFIX_FORMAT", "unreadable_reason", "clip_files"]

Format = Literal["intermimic_pt", "smplx_npz"]
#: File suffix -> clip format.
SUFFIX_FORMAT: dict[str, Format] = {".pt": "intermimic_pt", ".npz": "smplx_npz"}


def unreadable_reason(path: Path, src: Path) -> str | None:
    """Why ``path`` (an entry of the source folder ``src``) cannot be read as a file of it, or None."""
    if path.is_symlink():
        target = path.resolve()
        if not target.is_relative_to(src):
            return f"a symlink to {target}, outside the source folder {src}; refused"
        if not target.exists():
            return f"a symlink to {target}, which does not exist"
    if path.is_dir():
        return "a folder, not a clip file"
    if not path.is_file():
        return "not a regular file"
    return None


def clip_files(src: Path, fmt: str) -> list[tuple[Path, Format, str | None]]:
    """``(file, format, problem)`` of every clip-named entry of ``src`` in format ``fmt`` (or ``"auto"``: both),
    sorted by name; ``problem`` is None for readable files."""
    out: list[tuple[Path, Format, str | None]] = []
    for f in sorted(src.iterdir()):
        kind = SUFFIX_FORMAT.get(f.suffix)
        if kind is None or any(f.name.endswith(s) for s in SIDECAR_SUFFIXES):
            continue
        if fmt in ("auto", kind):
            out.append((f, kind, unreadable_reason(f, src)))
    return out
