"""Offscreen videos: ``weave render`` on a fake reference and a fake rollout, and the report's clips.

Rendering runs in a subprocess: MuJoCo picks its GL backend when it is first
imported, and other tests in this session import it without ``MUJOCO_GL``. The
subprocess builds a toy DAG whose ``annotate`` and ``export`` stages hold
artifacts written through the real stages' schemas (straight to the store under
the planned keys), then drives the ``render`` command through Typer and renders
a clip the way ``weave report`` does. This process decodes the MP4s.
"""

from __future__ import annotations

import ctypes.util
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from models.robot import names

REPO = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(
    not os.environ.get("MUJOCO_GL") and ctypes.util.find_library("OSMesa") is None,
    reason="no OSMesa for offscreen rendering (apt-get install libosmesa6, or set MUJOCO_GL=egl)",
)

STAGE = '''
from pipeline.stage import StageParams, UnitPlan


class Params(StageParams):
    pass


def units(params, upstream):
    return [UnitPlan(name="ref_a", clip="ref_a", inputs={})]


def run(inputs, params, out):
    raise NotImplementedError("artifacts are written by the test")
'''

DATASET_STAGE = '''
from pipeline.stage import StageParams


class Params(StageParams):
    pass


def run(inputs, params, out):
    raise NotImplementedError("artifacts are written by the test")
'''

SCRIPT = r'''
import json, sys, time
from pathlib import Path

from viz import video as rv  # selects the GL backend before mujoco is imported

import numpy as np
import pandas as pd
import typer
from typer.testing import CliRunner

from pipeline.plan import build_plan
from apps.render_cli import RolloutClips, render, report
from apps.view_cli import view
from models.robot import names
from models.robot.g1 import home_qpos
from schemas.export import Rollouts
from schemas.reference import Reference

root = Path(sys.argv[1])
dag = root / "dag.yaml"
plan = build_plan(dag)
store = plan.store
fps, T = 50.0, 25  # a 0.5 s reference
home = home_qpos()
t = np.arange(T) / fps
qpos = np.tile(np.r_[home[:7], home[list(names.BODY_QPOS_INDEX)]], (T, 1))
qpos[:, 0] = 0.2 * t  # walking forward
qpos[:, 7 + names.BODY_JOINTS.index("left_shoulder_pitch_joint")] = -0.8 * t
finger = np.tile(home[list(names.HAND_QPOS_INDEX)], (T, 1))
obj = np.tile([0.6, 0.0, 0.15, 1.0, 0.0, 0.0, 0.0], (T, 1))

ref_key = plan.stage("annotate").keys["ref_a"]
w = store.writer("annotate", "ref_a", ref_key)
z = np.zeros
nl, ns = len(names.TRACKED_LINKS), 12
Reference(qpos=qpos, qvel=z((T, 35)), finger_qpos=finger, finger_qvel=z((T, 24)), object_pose=obj,
          object_vel=z((T, 6)), link_pos=z((T, nl, 3)), link_quat=z((T, nl, 4)), site_pos=z((T, ns, 3)),
          contact_label=z((T, nl)), hand_expected_contact=z((T, 2)), fps=fps, object="smallbox", clip="ref_a",
          split="train", links=list(names.TRACKED_LINKS)).write(w)
w.commit({"key": ref_key, "stage": "annotate", "unit": "ref_a", "metrics": {}, "created": "2026-01-01T00:00:00"})

F = T
nh = len(names.HAND_CONTACT_LINKS)
robot = np.tile(home, (F, 1))
robot[:, 0] = 0.2 * t + 0.05  # the rollout lags behind: the ghost is visible
force = np.zeros((F, nh, 3), np.float32)
force[:, 0] = (0.0, 0.0, -12.0)  # one link pushes down with 12 N: an arrow of 12 cm
force[:, nh // 2] = (3.0, 0.0, 0.0)
anchors = np.tile(np.array([0.35, 0.15, 0.9], np.float32), (F, nh, 1))
plan = build_plan(dag).settle_dataset_keys()
exp_key = plan.stage("export").keys["all"]
w = store.writer("export", "all", exp_key)
frames = {k: z((F, 1)) for k in Rollouts.frame_fields()}
frames.update(robot_qpos=robot, object_pose=obj, contact_force=force, hand_link_pos=anchors,
              ref_contact_label=np.ones((F, nl), np.int8),
              rewards=np.stack([np.linspace(0.0, 1.0, F), np.full(F, -0.1)], 1).astype(np.float32))
frames["rewards"][0] = 0.0  # row 0: no step led to it
episodes = pd.DataFrame({"episode": ["ref_a__r0"], "reference": ["ref_a"], "clip": ["ref_a"], "object": ["smallbox"],
                         "split": ["train"], "rollout": [0], "seed": [0], "randomized": [False], "start": [0],
                         "stop": [F], "frames": [F], "duration_s": [(F - 1) / fps], "success": [True],
                         "progress": [1.0], "termination": ["end_of_reference"], "policy_key": ["p" * 64],
                         "source": ["policy"]})
Rollouts(**frames, episode_offsets=np.array([0, F]), episodes=episodes, datacard="# card\n",
         lerobot=lambda p: (p.mkdir(), (p / "info.json").write_text("{}")), fps=fps, policy_key="p" * 64,
         keep="success", reward_names=["track", "effort"]).write(w)
w.commit({"key": exp_key, "stage": "export", "unit": "all", "inputs": {"annotate": {"ref_a": ref_key}},
          "metrics": {"episodes": 1}, "created": "2026-01-01T00:00:01"})

app = typer.Typer()
app.command("render")(render)
app.command("view")(view)
runner = CliRunner()
small = ["--fps", "20", "--width", "160", "--height", "120", "--dag", str(dag)]
res = {}
t0 = time.perf_counter()
r1 = runner.invoke(app, ["render", "annotate", "--unit", "ref_a", "--out", str(root / "ref.mp4"), *small])
r2 = runner.invoke(app, ["render", "export", "--unit", "ref_a__r0", "--out", str(root / "ep.mp4"), *small])
r3 = runner.invoke(app, ["render", "export", "--unit", "nope", "--out", str(root / "x.mp4"), *small])
res["cli_s"] = time.perf_counter() - t0
r4 = runner.invoke(app, ["view", "export", "--unit", "ref_a__r0", "--out", str(root / "ep.rrd"), "--dag", str(dag)])
for k, r in (("reference", r1), ("episode", r2), ("bad_episode", r3), ("view", r4)):
    res[k] = {"code": r.exit_code, "output": r.output + (repr(r.exception) if r.exit_code and r.exception else "")}

t0 = time.perf_counter()
art = store.open("export", "all", exp_key)
with RolloutClips(store, seconds=0.4, fps=10, width=160, height=120) as clips:
    media = clips(art, art.table("episodes").iloc[0].to_dict())
    st = clips.stats[0]
    no_anchors = rv.episode_trajectory(art, "ref_a__r0")  # no ghost; arrow anchors by forward kinematics
    no_anchors.hand_link_pos = None
    s2 = rv.RenderStats()
    list(clips._renderers["smallbox"].frames(no_anchors, fps=10, seconds=0.2, stats=s2))
    res["fk_arrows"], res["fk_ghost"] = s2.arrows, s2.ghost_geoms
(root / "clip.mp4").write_bytes(media.data)
res["clip"] = {"mime": media.mime, "poster": len(media.poster or b""), "caption": media.caption,
               "ghost_geoms": st.ghost_geoms, "arrows": st.arrows, "frames": st.frames}
res["clip_s"] = time.perf_counter() - t0

app.command("report")(report)
r4 = runner.invoke(app, ["report", "--out", str(root / "report.html"), "--dag", str(dag), "--rollouts", "1",
                         "--clip-seconds", "0.3", "--clip-fps", "10", "--clip-width", "160", "--clip-height", "120"])
res["report"] = {"code": r4.exit_code, "output": r4.output + (repr(r4.exception) if r4.exit_code else "")}
print("RESULT " + json.dumps(res))
'''


def _decode(path: Path) -> tuple[list[np.ndarray], str]:
    """All frames of a video and its codec (the reader's len() is inf: iterate, never list())."""
    import imageio.v2 as iio

    r = iio.get_reader(str(path), format="FFMPEG")
    try:
        codec = r.get_meta_data().get("codec", "")
        frames = [np.asarray(f) for f in r]
    finally:
        r.close()
    return frames, codec


def _frames(path: Path) -> tuple[int, tuple[int, ...], str]:
    frames, codec = _decode(path)
    return len(frames), frames[0].shape, codec


def _rrd_entities(path: Path) -> tuple[dict[str, int], set[str]]:
    """Rows on the ``frame`` timeline per entity, and the entities with static data, of a Rerun recording."""
    import rerun.chunk as rc

    rows: dict[str, int] = {}
    static: set[str] = set()
    for c in rc.RrdReader(path).stream():
        if c.is_static:
            static.add(c.entity_path)
        elif "frame" in c.timeline_names:
            rows[c.entity_path] = rows.get(c.entity_path, 0) + c.num_rows
    return rows, static


def test_render_reference_and_rollout(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    pkg = tmp_path / "fakestages"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "annotate.py").write_text(STAGE)
    (pkg / "export.py").write_text(DATASET_STAGE)
    (tmp_path / "dag.yaml").write_text(textwrap.dedent("""\
        store: {root: artifacts}
        stages:
          annotate: {module: fakestages.annotate}
          export: {module: fakestages.export, kind: dataset, inputs: [annotate]}
        """))
    script = tmp_path / "script.py"
    script.write_text(SCRIPT)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(REPO)])}
    env.pop("WEAVE_ARTIFACTS", None)
    proc = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True, env=env,
                          cwd=REPO, timeout=300)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, f"render script failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    res = json.loads(lines[-1][len("RESULT "):])

    assert res["reference"]["code"] == 0, res["reference"]["output"]
    assert "ghost geoms 0" in res["reference"]["output"]  # a reference is drawn alone
    n, shape, codec = _frames(tmp_path / "ref.mp4")
    assert n == 10 and shape == (120, 160, 3) and codec == "h264"  # 25 frames at 50 fps = 0.48 s: 10 at 20 fps

    assert res["episode"]["code"] == 0, res["episode"]["output"]
    out = res["episode"]["output"]
    ghost = int(out.split("ghost geoms ")[1].split(",")[0])
    arrows = int(out.split("force arrows ")[1].split(")")[0])
    assert ghost > 10 * 20 and arrows == 2 * 10  # the ghost robot each frame, two links pushing
    n, shape, _ = _frames(tmp_path / "ep.mp4")
    assert n == 10 and shape == (120, 160, 3)
    img = _decode(tmp_path / "ep.mp4")[0][-1]
    assert img.std() > 5.0  # not a blank frame

    assert res["bad_episode"]["code"] == 2 and "no episode 'nope'" in res["bad_episode"]["output"]
    # `weave view`: the same episode as a Rerun recording, read back with the Rerun SDK
    assert res["view"]["code"] == 0, res["view"]["output"]
    rows, static = _rrd_entities(tmp_path / "ep.rrd")
    robot = {e for e in static if e.startswith("/world/robot/")}
    ghost = {e for e in static if e.startswith("/world/ghost/")}
    obj = {e for e in static if e.startswith("/world/object/object/")}
    assert len(robot) > 40 and obj and len(ghost) == len(robot) + len(obj)  # the ghost carries its object too
    frames = {rows[e] for e in robot | ghost | obj}
    assert len(frames) == 1 and frames.pop() == rows["/scalars/pelvis_error_m"] > 1
    assert rows["/scalars/contact_force_n/left"] == rows["/scalars/pelvis_error_m"]
    labels = {e: n for e, n in rows.items() if e.startswith("/scalars/contact_label/")}
    assert len(labels) == len(names.TRACKED_LINKS) and set(labels.values()) == {rows["/scalars/pelvis_error_m"]}
    assert rows["/world/contact_points"] == rows["/world/contact_forces"] == rows["/scalars/pelvis_error_m"]
    rewards = {e: n for e, n in rows.items() if e.startswith("/scalars/reward/")}
    want = rows["/scalars/pelvis_error_m"] - 1  # every frame but the first, which no step rewarded
    assert rewards == {f"/scalars/reward/{k}": want for k in ("track", "effort", "total")}

    clip = res["clip"]
    assert clip["mime"] == "video/mp4" and clip["poster"] > 0 and "ghost: reference" in clip["caption"]
    assert clip["ghost_geoms"] > 0 and clip["arrows"] > 0 and clip["frames"] == 5
    n, shape, _ = _frames(tmp_path / "clip.mp4")
    assert n == 5 and shape == (120, 160, 3)
    assert res["fk_arrows"] == 2 * 3 and res["fk_ghost"] == 0

    assert res["report"]["code"] == 0, res["report"]["output"]  # `weave report` with a rendered clip
    page = (tmp_path / "report.html").read_text()
    assert page.count("data:video/mp4;base64,") == 1 and "ref_a__r0" in page and "1 clips" in res["report"]["output"]


def test_frame_indices_and_trajectory_checks(monkeypatch):
    for k in ("MUJOCO_GL", "PYOPENGL_PLATFORM"):  # importing render_video selects a GL backend: undo it after
        if k in os.environ:
            monkeypatch.setenv(k, os.environ[k])
        else:
            monkeypatch.delenv(k, raising=False)
    from viz import video as rv

    idx = rv.frame_indices(26, 50.0, 25.0)
    assert idx[0] == 0 and idx[-1] == 24 and len(idx) == 13
    assert list(rv.frame_indices(100, 50.0, 10.0, seconds=0.5, start_s=1.0)) == [50, 55, 60, 65, 70, 75]
    with pytest.raises(ValueError, match="robot_qpos"):
        rv.Trajectory(robot_qpos=np.zeros((3, 36)), object_pose=None, fps=50.0)
    with pytest.raises(ValueError, match="contact_force"):
        rv.Trajectory(robot_qpos=np.zeros((3, 60)), object_pose=None, fps=50.0, contact_force=np.zeros((3, 2, 3)))
