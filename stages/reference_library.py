"""Stage ``reference_library`` (whole dataset): the index of all annotated references.

Input: every ``annotate`` artifact that exists (rejected walk-ups have none).
Output (`schemas.reference_library.ReferenceLibrary`) tables: ``references`` (one row per reference: unit, clip,
split, object, frames, fps, duration_s, seam_s, backend, label fractions) and
``objects`` (per object and split: reference count, hours, clips), plus
``reference_library.png``: per-object reference counts and durations by split
(the paper's dataset-distribution figure). Splits are by captured sequence
(``annotate``'s ``test_clips``), so a clip's references are all train or all test.
"""

from __future__ import annotations

import logging

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from pipeline.stage import Inputs, Metrics, StageError, StageParams
from pipeline.store import ArtifactWriter
from schemas import SchemaError
from schemas.reference import Reference
from schemas.reference_library import ReferenceLibrary

__all__ = ["Params", "run", "HEADLINE", "SCHEMA", "index_table", "object_table", "plot_library"]

log = logging.getLogger(__name__)

SCHEMA = ReferenceLibrary.SCHEMA
HEADLINE = ("references", "train_references", "test_references", "hours")
SPLITS = ("train", "test")


class Params(StageParams):
    pass


def index_table(arts: dict) -> pd.DataFrame:
    """One row per ``annotate`` artifact: its attrs (read through `schemas.reference.Reference`) and metrics."""
    rows = []
    for unit, art in sorted(arts.items()):
        try:
            a = Reference.read(art, only=())
        except SchemaError as e:
            raise StageError(f"reference_library: {e}") from e
        m = art.metrics
        rows.append({"unit": unit, "clip": a.clip, "split": a.split, "object": a.object,
                     "frames": int(m["frames"]), "fps": float(a.fps), "duration_s": float(m["duration_s"]),
                     "seam_s": float(a.seam_index) / float(a.fps), "backend": a.backend,
                     "label_contact_frac": float(m["label_contact_frac"]),
                     "left_hand_contact_frac": float(m["left_hand_contact_frac"]),
                     "right_hand_contact_frac": float(m["right_hand_contact_frac"])})
    return pd.DataFrame(rows)


def object_table(idx: pd.DataFrame) -> pd.DataFrame:
    g = idx.groupby(["object", "split"])
    t = pd.DataFrame({"references": g.size(), "hours": g.duration_s.sum() / 3600.0, "clips": g.clip.nunique()})
    return t.reset_index()


def plot_library(objs: pd.DataFrame, path) -> None:
    """Bar plot: per-object reference counts (left) and durations in minutes (right), by split."""
    names_ = sorted(objs.object.unique())
    x = np.arange(len(names_))
    fig = Figure(figsize=(9, 3.6))
    axes = fig.subplots(1, 2)
    for ax, col, scale, label in ((axes[0], "references", 1.0, "references"),
                                  (axes[1], "hours", 60.0, "duration (min)")):
        for j, split in enumerate(SPLITS):
            v = [float(objs[(objs.object == o) & (objs.split == split)][col].sum()) * scale for o in names_]
            ax.bar(x + (j - 0.5) * 0.38, v, 0.38, label=split)
        ax.set_xticks(x, names_, rotation=30, ha="right")
        ax.set_ylabel(label)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend()
    fig.suptitle("Reference library: per-object references by split")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def run(inputs: Inputs, params: Params, out: ArtifactWriter) -> Metrics:
    arts = inputs.all("annotate")
    if not arts:
        raise StageError("reference_library: no annotate artifacts to index")
    idx = index_table(arts)
    leak = idx.groupby("clip").split.nunique()
    if (leak > 1).any():
        raise StageError(f"reference_library: clips in both splits: {list(leak[leak > 1].index)}")
    objs = object_table(idx)
    ReferenceLibrary(references=idx, objects=objs, figure=lambda path: plot_library(objs, path),
                     splits=list(SPLITS), object_names=sorted(idx.object.unique())).write(out)
    m: Metrics = {"references": int(len(idx)), "hours": float(idx.duration_s.sum() / 3600.0),
                  "objects": int(idx.object.nunique())}
    for s in SPLITS:
        m[f"{s}_references"] = int((idx.split == s).sum())
        m[f"{s}_hours"] = float(idx[idx.split == s].duration_s.sum() / 3600.0)
    log.info("reference_library: %s", m)
    return m
