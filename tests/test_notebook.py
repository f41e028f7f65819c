"""``docs/notebooks/inspect.ipynb`` runs, in a real Jupyter kernel, on the artifacts of a small run.

The run is the project's own DAG (``dag.yaml``, copied with one real clip as its source and a ``tiny``
profile: two PPO iterations, one reference planned with a 5 s budget) from ``load`` to ``export``, made
by ``weave run`` in a temporary folder; the notebook then opens that store through ``WEAVE_DAG`` and
``WEAVE_PROFILE`` and must execute every cell without an error, drawing its figures. The committed
notebook carries no outputs.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
NOTEBOOK = REPO / "docs" / "notebooks" / "inspect.ipynb"
CLIP = "sub3_largebox_003"


def test_committed_notebook_has_no_outputs() -> None:
    import nbformat

    nb = nbformat.read(NOTEBOOK, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(not c.outputs and c.execution_count is None for c in code)


def _tiny_dag(tmp_path: Path) -> Path:
    from models.assets import omomo_demo_dir

    clips = tmp_path / "clips"
    clips.mkdir()
    shutil.copy(omomo_demo_dir() / f"{CLIP}.pt", clips / f"{CLIP}.pt")
    dag = yaml.safe_load((REPO / "dag.yaml").read_text())
    dag["store"] = {"root": "artifacts"}
    dag["stages"]["load"]["params"]["source"] = str(clips)
    smoke = dag["profiles"]["smoke"]
    dag["profiles"]["tiny"] = {
        "feasible": {"select": [f"{CLIP}__az0"], "samples": 8, "time_budget_s": 5},
        "train": {**smoke["train"], "worlds": 8, "iterations": 2, "checkpoint_every": 1},
        "export": {"keep": "all"},
    }
    path = tmp_path / "dag.yaml"
    path.write_text(yaml.safe_dump(dag, sort_keys=False))
    return path


def test_inspect_notebook_runs_on_a_small_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import nbformat
    from nbclient import NotebookClient

    dag = _tiny_dag(tmp_path)
    monkeypatch.delenv("WEAVE_ARTIFACTS", raising=False)
    run = subprocess.run([str(Path(sys.executable).parent / "weave"), "run", "--dag", str(dag), "--profile", "tiny"],
                         capture_output=True, text=True, timeout=1200, cwd=tmp_path)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    for stage in ("load", "retarget", "refine_hands", "annotate", "feasible", "train", "export"):
        assert (tmp_path / "artifacts" / stage).is_dir(), stage

    monkeypatch.setenv("WEAVE_DAG", str(dag))
    monkeypatch.setenv("WEAVE_PROFILE", "tiny")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.execution_count for c in code)
    errors = [o for c in code for o in c.outputs if o.output_type == "error"]
    assert not errors
    figures = sum(1 for c in code for o in c.outputs if "image/png" in o.get("data", {}))
    assert figures >= 6  # keypoints, labels, grasp quality, plan, curves, rollout
