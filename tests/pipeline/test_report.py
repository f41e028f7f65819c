"""``pipeline.report``: the self-contained HTML page, checked in headless Chromium.

A toy DAG (no robot code) with per-unit ``annotate`` and whole-dataset
``reference_library``, ``train``, ``evaluate`` and ``export`` stages; their
artifacts are written straight to the store under the planned keys, in the
layouts of the real stages (figure files, Parquet tables, manifests). One unit
and one stage are left uncomputed on purpose.
"""

from __future__ import annotations

import io
import re
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.plan import build_plan
from pipeline.report import NOT_COMPUTED, Media, build_report, write_report

PER_UNIT = '''
from pipeline.stage import StageParams, UnitPlan

HEADLINE = ("duration_s", "label_contact_frac")


class Params(StageParams):
    pass


def units(params, upstream):
    return [UnitPlan(name=n, clip=n, inputs={}) for n in ("ref_a", "ref_b")]


def run(inputs, params, out):
    raise NotImplementedError
'''

DATASET = '''
from pipeline.stage import StageParams

HEADLINE = {headline!r}


class Params(StageParams):
    pass


def run(inputs, params, out):
    raise NotImplementedError
'''

ERRORS = ["E_anchor_p_cm", "E_anchor_R_deg", "E_body_p_cm", "E_body_R_deg", "E_joint_q", "E_joint_qd",
          "E_obj_p_cm", "E_obj_R_deg"]


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "chromium-headless-shell", "headless_shell", "google-chrome",
                 "google-chrome-stable", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.fixture
def project(tmp_path, monkeypatch):
    pkg = tmp_path / "reportstages"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "annotate.py").write_text(PER_UNIT)
    for name, head in (("reference_library", ("references",)), ("train", ("iterations", "reward_per_step")),
                       ("evaluate", ("success_rate_train",)), ("export", ("episodes", "hours", "success_fraction"))):
        (pkg / f"{name}.py").write_text(DATASET.format(headline=head))
    (tmp_path / "dag.yaml").write_text(textwrap.dedent("""\
        store: {root: artifacts}
        stages:
          annotate: {module: reportstages.annotate}
          reference_library: {module: reportstages.reference_library, kind: dataset, inputs: [annotate]}
          train: {module: reportstages.train, kind: dataset, inputs: [annotate]}
          evaluate: {module: reportstages.evaluate, kind: dataset, inputs: [train, annotate]}
          export: {module: reportstages.export, kind: dataset, inputs: [train, annotate]}
        """))
    monkeypatch.syspath_prepend(str(tmp_path))
    for name in [m for m in sys.modules if m == "reportstages" or m.startswith("reportstages.")]:
        monkeypatch.delitem(sys.modules, name)  # each test imports its own copy of the toy stages
    monkeypatch.delenv("WEAVE_ARTIFACTS", raising=False)
    return tmp_path


def _commit(w, stage, unit, key, metrics, inputs=None):
    w.commit({"key": key, "stage": stage, "unit": unit, "metrics": metrics, "inputs": inputs or {},
              "created": "2026-01-01T00:00:00", "duration_s": 1.5})


def _png() -> bytes:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 2.5), dpi=80)
    ax = fig.subplots()
    it = np.arange(30)
    ax.plot(it, 1 - np.exp(-it / 8), label="reward")
    ax.legend()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _write_artifacts(root: Path) -> None:
    dag = root / "dag.yaml"
    plan = build_plan(dag)
    store = plan.store
    key_a = plan.stage("annotate").keys["ref_a"]
    w = store.writer("annotate", "ref_a", key_a)
    w.attrs(fps=50.0)
    _commit(w, "annotate", "ref_a", key_a, {"duration_s": 4.0, "label_contact_frac": 0.25})  # ref_b stays missing

    plan = build_plan(dag).settle_dataset_keys()
    k = plan.stage("train").keys["all"]
    w = store.writer("train", "all", k)
    w.file("training_curves.png").write_bytes(_png())
    w.table("curves", pd.DataFrame({"iteration": np.arange(30), "reward_per_step": np.linspace(0, 1, 30),
                                    "episode_length_s": np.linspace(1, 4, 30), "kl": np.full(30, 0.01)}))
    _commit(w, "train", "all", k, {"iterations": 30, "minutes": 2.5, "reward_per_step": 0.9137})

    plan = build_plan(dag).settle_dataset_keys()
    k = plan.stage("evaluate").keys["all"]
    w = store.writer("evaluate", "all", k)
    rows = []
    for pol in ("trained", "untrained"):
        for split in ("train", "test"):
            r = {"policy": pol, "split": split, "references": 3,
                 "success_rate": 0.875 if pol == "trained" else 0.0, "progress_rate": 0.9, "reward_per_step": 0.7}
            r.update({e: 1.25 for e in ERRORS})
            rows.append(r)
    summary = pd.DataFrame(rows)
    per_obj = pd.concat([summary.assign(object="largebox"), summary.assign(object="woodchair", success_rate=0.5)])
    w.table("summary", summary)
    w.table("per_object", per_obj)
    _commit(w, "evaluate", "all", k, {"success_rate_train": 0.875})

    plan = build_plan(dag).settle_dataset_keys()
    k = plan.stage("export").keys["all"]
    w = store.writer("export", "all", k)
    n = 6
    w.table("episodes", pd.DataFrame({
        "episode": [f"ep_{i}" for i in range(n)], "reference": ["ref_a"] * n,
        "object": ["largebox", "largebox", "woodchair", "woodchair", "largebox", "woodchair"],
        "split": ["train", "test"] * 3, "start": np.arange(n) * 100, "stop": np.arange(1, n + 1) * 100,
        "frames": [100] * n, "duration_s": [1.98] * n, "success": [True, False, True, True, True, False],
        "progress": [1.0, 0.4, 1.0, 1.0, 1.0, 0.2]}))
    w.file("DATACARD.md").write_text("# Weave rollout dataset\n\n* episodes kept: **6**\n")
    _commit(w, "export", "all", k, {"episodes": n, "hours": n * 1.98 / 3600, "success_fraction": 0.667,
                                    "episodes_per_object": {"largebox": 3, "woodchair": 3}})


def _media(calls: list[str]):
    """A stand-in for the MuJoCo renderer: a 12-frame colour sweep as MP4 (PNG without imageio-ffmpeg)."""
    def media(art, row):
        calls.append(row["episode"])
        frames = [np.full((64, 96, 3), (20 * i, 120, 255 - 20 * i), np.uint8) for i in range(12)]
        from PIL import Image

        buf = io.BytesIO()
        Image.fromarray(frames[6]).save(buf, format="PNG")
        try:
            import imageio.v2 as iio
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            return Media(mime="image/png", data=buf.getvalue(), caption=f"clip {row['episode']}")
        with tempfile.TemporaryDirectory() as d:
            path = Path(d) / "clip.mp4"
            w = iio.get_writer(str(path), format="FFMPEG", fps=12, codec="libx264", pixelformat="yuv420p",
                               macro_block_size=16)
            for f in frames:
                w.append_data(f)
            w.close()
            data = path.read_bytes()
        return Media(mime="video/mp4", data=data, poster=buf.getvalue(), poster_mime="image/png",
                     caption=f"clip {row['episode']}")
    return media


def test_empty_store_gives_notices(project):
    plan = build_plan(project / "dag.yaml").settle_dataset_keys()
    page, res = build_report(plan, media=_media([]))
    assert set(res.sections) == {"stages", "library", "training", "evaluation", "dataset", "rollouts"}
    assert all(v != "ok" for k, v in res.sections.items() if k != "stages"), res.sections
    assert page.count(NOT_COMPUTED) >= 5


def test_report_renders_in_headless_chromium(project, tmp_path):
    _write_artifacts(project)
    plan = build_plan(project / "dag.yaml").settle_dataset_keys()
    calls: list[str] = []
    out = write_report(plan, tmp_path / "out" / "report.html", media=_media(calls))
    page = out.path.read_text()
    assert calls == ["ep_0", "ep_2", "ep_3"]  # the first three successful episodes
    assert out.media == 3 and out.bytes < 20e6
    assert {k: v for k, v in out.sections.items() if v != "ok"} == {"library": f"reference_library/all: {NOT_COMPUTED}"}
    assert not re.search(r"(src|href)=\"(https?:)?//", page) and "http://" not in page and "https://" not in page
    assert page.count("data:image/png;base64,") >= 3  # curves, dataset plot, posters
    assert "ref_b" in page and "state-missing" in page

    exe = _chromium()
    if exe is None:
        pytest.skip("no chromium binary (apt-get install chromium) to check the page in a browser")
    url = out.path.resolve().as_uri()
    common = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--hide-scrollbars",
              f"--user-data-dir={tmp_path / 'chrome-profile'}", "--no-first-run", "--mute-audio"]
    dom = subprocess.run([*common, "--virtual-time-budget=3000", "--dump-dom", url], capture_output=True, text=True,
                         timeout=120)
    assert dom.returncode == 0, dom.stderr[-2000:]
    html = dom.stdout
    assert html.count("<table") >= 8, html[:2000]
    for text in ("Pipeline stages", "Training curves", "Evaluation per split and object", "Dataset statistics",
                 "Rollouts", "success_rate", "E_obj_R_deg", "woodchair", "0.875", "0.9137", NOT_COMPUTED.split(":")[0]):
        assert text in html, text
    mp4 = "data:video/mp4;base64," in page  # the stand-in renderer falls back to PNG without imageio-ffmpeg
    assert html.count("<video") == (3 if mp4 else 0)

    shot = tmp_path / "shot.png"
    proc = subprocess.run([*common, f"--screenshot={shot}", "--window-size=1280,2000", url], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0 and shot.exists(), proc.stderr[-2000:]
    from PIL import Image

    img = np.asarray(Image.open(shot).convert("RGB"))
    assert img.shape[:2] == (2000, 1280)
    assert img.std() > 20.0  # not blank: header, tables, figures
    colours = len(np.unique(img.reshape(-1, 3)[::37], axis=0))
    assert colours > 50, colours
    dark_header = img[:40, :200].mean()
    assert dark_header < 90  # the header bar was painted (CSS applied)
