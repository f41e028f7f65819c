"""Loads a LeRobot dataset folder with LeRobot's own ``LeRobotDataset`` and prints what it sees as JSON.

Run by ``test_export_stage.py`` with the interpreter of ``.venv-lerobot`` (``lerobot-dataset``, whose
package is ``ledataset``), never imported by the project's own environment::

    .venv-lerobot/bin/python tests/stages/lerobot_probe.py ROOT INDEX [INDEX ...]

Output: episode and frame counts, fps, tasks, each feature's shape and dtype as loaded, the episodes
metadata's bookkeeping columns, and the frames at the given global indices (every feature as a list).
"""

from __future__ import annotations

import json
import sys

from ledataset.datasets.lerobot_dataset import LeRobotDataset


def main() -> None:
    root, indices = sys.argv[1], [int(i) for i in sys.argv[2:]]
    ds = LeRobotDataset("weave/rollouts", root=root)
    first = ds[0]
    cols = ("episode_index", "length", "dataset_from_index", "dataset_to_index", "data/chunk_index",
            "data/file_index", "weave_episode", "weave_source", "tasks")
    out = {
        "num_episodes": ds.num_episodes, "num_frames": ds.num_frames, "fps": ds.fps,
        "tasks": {str(t): int(i) for t, i in zip(ds.meta.tasks.index, ds.meta.tasks.task_index, strict=True)},
        "shapes": {k: list(getattr(v, "shape", ())) for k, v in first.items() if k != "task"},
        "dtypes": {k: str(v.dtype) for k, v in first.items() if hasattr(v, "dtype")},
        "episodes": [{c: ds.meta.episodes[i][c] for c in cols} for i in range(ds.num_episodes)],
        "stats_keys": sorted(ds.meta.stats["action"]),
        "frames": {str(i): {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in ds[i].items()} for i in indices},
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
