"""Episodes in the LeRobot v3.0 dataset layout (the one LeRobot >= 0.4 reads), the ``lerobot/`` folder of ``export``.

Layout under ``root``::

    meta/info.json                          codebase_version "v3.0", fps, features, counts, path templates
    meta/tasks.parquet                      index: task string; column task_index
    meta/episodes/chunk-000/file-000.parquet  one row per episode: episode_index, tasks, length,
                                            data/chunk_index, data/file_index, dataset_from_index,
                                            dataset_to_index, stats/<feature>/<stat>,
                                            meta/episodes/chunk_index, meta/episodes/file_index,
                                            weave_episode, weave_source
    meta/stats.json                         dataset-wide {feature: {min, max, mean, std, count, q01..q99}}
    data/chunk-000/file-000.parquet         the frames of consecutive episodes; a new file when one passes
                                            ``DATA_FILE_SIZE_MB``, a new chunk after ``CHUNKS_SIZE`` files

Features per frame (`FEATURE_KEYS`): ``observation.state`` (robot qpos + qvel),
``observation.object`` (object pose + velocity, 13), ``observation.contact``
(hand-link contact flags), ``observation.contact_force`` (their force
magnitudes, N), ``action`` (PD targets, rad), ``reference.contact_label`` (per
tracked link), plus the LeRobot bookkeeping columns ``timestamp`` (s),
``frame_index``, ``episode_index``, ``index``, ``task_index``. Vector features
are Arrow fixed-size lists, as LeRobot's own writer stores them. No videos.
The folder is loaded by LeRobot's ``LeRobotDataset`` in a test
(``tests/stages/test_lerobot_loader.py``, in ``.venv-lerobot``).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from schemas.export import EpisodeFrames

__all__ = ["write_lerobot", "features", "FEATURE_KEYS", "CHUNKS_SIZE", "CODEBASE_VERSION", "DATA_PATH",
           "EPISODES_PATH", "TASKS_PATH", "QUANTILES"]

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000  # files per chunk folder
DATA_FILE_SIZE_MB = 100  # a data file is closed once it holds this much (LeRobot's default)
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
TASKS_PATH = "meta/tasks.parquet"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
FEATURE_KEYS = ("observation.state", "observation.object", "observation.contact", "observation.contact_force",
                "action", "reference.contact_label", "timestamp", "frame_index", "episode_index", "index", "task_index")
_ARROW = {"float32": pa.float32(), "int8": pa.int8(), "int64": pa.int64()}


def _state_names(joints: Sequence[str]) -> list[str]:
    root_q = ["root_x", "root_y", "root_z", "root_qw", "root_qx", "root_qy", "root_qz"]
    root_v = ["root_vx", "root_vy", "root_vz", "root_wx", "root_wy", "root_wz"]
    return root_q + list(joints) + root_v + [f"{j}_vel" for j in joints]


def features(joints: Sequence[str], actuators: Sequence[str], hand_links: Sequence[str],
             links: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``meta/info.json``'s features for a robot with hinge ``joints`` (after a free root joint), ``actuators``,
    ``hand_links`` (contact columns) and tracked ``links`` (reference label columns)."""
    state = _state_names(joints)
    return {
        "observation.state": {"dtype": "float32", "shape": [len(state)], "names": state},
        "observation.object": {"dtype": "float32", "shape": [13],
                               "names": ["x", "y", "z", "qw", "qx", "qy", "qz", "vx", "vy", "vz", "wx", "wy", "wz"]},
        "observation.contact": {"dtype": "float32", "shape": [len(hand_links)], "names": list(hand_links)},
        "observation.contact_force": {"dtype": "float32", "shape": [len(hand_links)], "names": list(hand_links)},
        "action": {"dtype": "float32", "shape": [len(actuators)], "names": list(actuators)},
        "reference.contact_label": {"dtype": "int8", "shape": [len(links)], "names": list(links)},
        "timestamp": {"dtype": "float32", "shape": [1], "names": None},
        "frame_index": {"dtype": "int64", "shape": [1], "names": None},
        "episode_index": {"dtype": "int64", "shape": [1], "names": None},
        "index": {"dtype": "int64", "shape": [1], "names": None},
        "task_index": {"dtype": "int64", "shape": [1], "names": None},
    }


def _columns(ep: EpisodeFrames) -> dict[str, np.ndarray]:
    return {
        "observation.state": np.concatenate([ep.robot_qpos, ep.robot_qvel], axis=1).astype(np.float32),
        "observation.object": np.concatenate([ep.object_pose, ep.object_vel], axis=1).astype(np.float32),
        "observation.contact": np.asarray(ep.contact_flags, np.float32),
        "observation.contact_force": np.asarray(ep.contact_force_norm, np.float32),
        "action": np.asarray(ep.joint_targets, np.float32),
        "reference.contact_label": np.asarray(ep.ref_contact_label, np.int8),
    }


def _stats(x: np.ndarray) -> dict[str, list]:
    """Per-dimension statistics of ``x`` (frames first), LeRobot's keys; quantiles exact (linear interpolation)."""
    x = x.reshape(len(x), -1).astype(np.float64)
    out: dict[str, list] = {"min": x.min(0).tolist(), "max": x.max(0).tolist(), "mean": x.mean(0).tolist(),
                            "std": x.std(0).tolist(), "count": [int(len(x))]}
    for q, v in zip(QUANTILES, np.quantile(x, QUANTILES, axis=0), strict=True):
        out[f"q{round(q * 100):02d}"] = v.tolist()
    return out


def _schema(feature_table: dict[str, dict[str, Any]]) -> pa.Schema:
    """Arrow schema of the data files: scalars for shape ``[1]``, fixed-size lists otherwise."""
    def arrow(spec: dict[str, Any]) -> pa.DataType:
        t = _ARROW[spec["dtype"]]
        return t if spec["shape"] == [1] else pa.list_(t, spec["shape"][0])
    return pa.schema([pa.field(k, arrow(spec)) for k, spec in feature_table.items()])


def _table(cols: dict[str, np.ndarray], schema: pa.Schema) -> pa.Table:
    """Arrow table of one episode's frames (``cols[name]``: (F,) or (F, D)) in ``schema``."""
    arrays = []
    for f in schema:
        if pa.types.is_fixed_size_list(f.type):
            v = np.asarray(cols[f.name]).astype(f.type.value_type.to_pandas_dtype())
            arrays.append(pa.FixedSizeListArray.from_arrays(pa.array(v.reshape(-1)), f.type.list_size))
        else:
            arrays.append(pa.array(np.asarray(cols[f.name]).astype(f.type.to_pandas_dtype()), type=f.type))
    return pa.Table.from_arrays(arrays, schema=schema)


class _DataFiles:
    """Appends episodes to ``data/chunk-CCC/file-FFF.parquet``, rolling to the next file past the size limit."""

    def __init__(self, root: Path, schema: pa.Schema):
        self.root, self.schema = root, schema
        self.chunk = self.file = 0
        self.writer: pq.ParquetWriter | None = None
        self.bytes = 0

    def append(self, table: pa.Table) -> tuple[int, int]:
        if self.writer is not None and self.bytes + table.nbytes > DATA_FILE_SIZE_MB * 1024 * 1024:
            self.close()
            self.file += 1
            if self.file == CHUNKS_SIZE:
                self.chunk, self.file = self.chunk + 1, 0
        if self.writer is None:
            path = self.root / DATA_PATH.format(chunk_index=self.chunk, file_index=self.file)
            path.parent.mkdir(parents=True, exist_ok=True)
            self.writer, self.bytes = pq.ParquetWriter(path, self.schema), 0
        self.writer.write_table(table)
        self.bytes += table.nbytes
        return self.chunk, self.file

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


def write_lerobot(root: Path, episodes: Sequence[EpisodeFrames], index: pd.DataFrame, fps: float,
                  feature_table: dict[str, dict[str, Any]]) -> Path:
    """Write ``episodes`` under ``root``; ``index`` is the ``export`` episodes table in the same order (its
    ``episode``, ``source`` and ``object`` columns name each episode, its origin and its task),
    ``feature_table`` from `features`."""
    root = Path(root)
    (root / "meta").mkdir(parents=True, exist_ok=True)
    objects = [str(o) for o in index["object"]] if len(index) else []
    tasks = sorted({f"carry the {o}" for o in objects}) or ["track the reference"]
    task_id = {t: i for i, t in enumerate(tasks)}
    schema = _schema(feature_table)
    data = _DataFiles(root, schema)
    rows: list[dict[str, Any]] = []
    all_cols: dict[str, list[np.ndarray]] = {k: [] for k in feature_table}
    g = 0
    try:
        for i, ep in enumerate(episodes):
            cols = _columns(ep)
            n = len(cols["action"])
            task = f"carry the {objects[i]}"
            cols.update(timestamp=(np.arange(n) / fps).astype(np.float32), frame_index=np.arange(n),
                        episode_index=np.full(n, i), index=np.arange(g, g + n),
                        task_index=np.full(n, task_id[task]))
            chunk, file = data.append(_table(cols, schema))
            row: dict[str, Any] = {"episode_index": i, "tasks": [task], "length": n, "data/chunk_index": chunk,
                                   "data/file_index": file, "dataset_from_index": g, "dataset_to_index": g + n}
            for k in feature_table:
                for s, v in _stats(cols[k]).items():
                    row[f"stats/{k}/{s}"] = v
                all_cols[k].append(cols[k])
            row.update({"meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0,
                        "weave_episode": str(index["episode"].iloc[i]), "weave_source": str(index["source"].iloc[i])})
            rows.append(row)
            g += n
    finally:
        data.close()
    ep_path = root / EPISODES_PATH.format(chunk_index=0, file_index=0)
    ep_path.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_parquet(ep_path, index=False)
    pd.DataFrame({"task_index": list(task_id.values())}, index=pd.Index(tasks, name=None)).to_parquet(root / TASKS_PATH)
    info = {
        "codebase_version": CODEBASE_VERSION, "robot_type": "unitree_g1_inspire", "total_episodes": len(episodes),
        "total_frames": g, "total_tasks": len(tasks), "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILE_SIZE_MB, "video_files_size_in_mb": 200,
        "fps": int(fps) if float(fps).is_integer() else fps,
        "splits": {"train": f"0:{len(episodes)}"}, "data_path": DATA_PATH, "video_path": None,
        "features": feature_table,
    }
    (root / "meta" / "info.json").write_text(json.dumps(info, indent=2))
    stats = {k: _stats(np.concatenate(v)) for k, v in all_cols.items() if v}
    (root / "meta" / "stats.json").write_text(json.dumps(stats, indent=2))
    return root
