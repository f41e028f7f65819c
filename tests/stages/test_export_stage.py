"""Stage `export`: ragged Zarr episodes, the Parquet index, the data card and the LeRobot v3.0 folder (read by
LeRobot's own loader and lerobot-doctor from ``.venv-lerobot``)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from standing_store import standing_store, train_tiny

from env.config import EnvConfig, RandomizationConfig, ResetConfig
from env.episodes import run_episodes
from env.references import ReferenceBank, read_references
from env.tracking import TrackingEnv
from models.kinematics import RobotKinematics
from models.robot import names
from pipeline.local import run_unit
from pipeline.stage import UnitPlan
from policies.io import load_policy
from schemas import lerobot
from schemas.export import Rollouts
from schemas.lerobot import FEATURE_KEYS, features
from schemas.train import TrainedPolicy
from stages import export

ROOT = Path(__file__).resolve().parents[2]
LEROBOT_PYTHON = Path(os.environ.get("WEAVE_LEROBOT_PYTHON", ROOT / ".venv-lerobot/bin/python"))
PROBE = Path(__file__).with_name("lerobot_probe.py")


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    store, refs = standing_store(tmp_path_factory.mktemp("store"))
    tr = train_tiny(store, refs, key="x" * 64)
    art = run_unit(export, export.Params(keep="all", rollouts_per_reference=2), UnitPlan("all", "all"),
                   {"train": {"all": tr}, "annotate": refs}, store, "y" * 64)
    return art, refs, tr


def test_ragged_fields_and_index(exported):
    art, refs, tr = exported
    idx = art.table("episodes")
    assert len(idx) == 6 and sorted(set(idx.reference)) == sorted(refs)
    assert set(idx.rollout) == {0, 1} and idx[idx.rollout == 1].randomized.all()
    assert not idx[idx.rollout == 0].randomized.any()
    off = art["episode_offsets"]
    assert off.tolist() == [0] + idx.stop.tolist() and (idx.stop - idx.start == idx.frames).all()
    f = int(off[-1])
    shapes = {"robot_qpos": (60,), "robot_qvel": (59,), "actions": (41,), "joint_targets": (41,), "object_pose": (7,),
              "object_vel": (6,), "link_pos": (16, 3), "link_quat": (16, 4), "hand_link_pos": (24, 3),
              "contact_flags": (24,), "contact_force": (24, 3), "contact_force_norm": (24,), "ref_contact_label": (16,)}
    for k, s in shapes.items():
        assert art[k].shape == (f,) + s, k
    np.testing.assert_allclose(np.linalg.norm(art["contact_force"], axis=-1), art["contact_force_norm"], atol=1e-4)
    fk = RobotKinematics(links=names.HAND_CONTACT_LINKS, sites=())(art["robot_qpos"][:5].astype(np.float64))
    np.testing.assert_allclose(fk.link_pos, art["hand_link_pos"][:5], atol=1e-5)
    # frame 0 of every episode is the reference's first frame (no noise in rollout 0)
    ref0 = refs["a_train"]
    e0 = idx[(idx.reference == "a_train") & (idx.rollout == 0)].iloc[0]
    np.testing.assert_allclose(art["object_pose"][e0.start], ref0["object_pose"][0], atol=1e-5)
    assert (idx.policy_key == tr.key).all()
    assert art.metrics["episodes"] == 6 and art.metrics["rolled_out"] == 6
    assert 0.0 <= art.metrics["success_fraction"] <= 1.0


def test_read_back_through_the_schema(exported):
    art, refs, _ = exported
    ds = Rollouts.read(art)
    idx = ds.episodes
    assert ds.fps == 50.0 and ds.joint_names == list(names.ROBOT_JOINTS) and ds.keep == "all"
    np.testing.assert_array_equal(ds.episode_offsets, art["episode_offsets"])
    row = idx.iloc[3]
    ep = Rollouts.read_episode(art, int(row.start), int(row.stop))
    assert ep.frames == row.frames
    for name in Rollouts.frame_fields():
        np.testing.assert_array_equal(getattr(ep, name), getattr(ds, name)[row.start:row.stop], err_msg=name)
    assert ds.datacard.read_text().startswith("# Weave rollout dataset")


def test_datacard(exported):
    art, refs, tr = exported
    card = Path(art.file("DATACARD.md")).read_text()
    assert "episodes kept: **6**" in card and tr.key in card and "| `contact_force` | N | world |" in card
    for a in refs.values():
        assert a.key in card


def _run_lerobot(cmd: list[str], home: Path) -> dict:
    """Run a program of ``.venv-lerobot`` (created by ``make test``) offline; its JSON output."""
    if not LEROBOT_PYTHON.exists():
        pytest.fail(f"{LEROBOT_PYTHON} missing: `make test` creates .venv-lerobot (LeRobot's own loader)")
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_HOME": str(home)}
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    return json.loads(res.stdout)


def _load_with_lerobot(root: Path, frames: list[int], home: Path) -> dict:
    """What ``LeRobotDataset`` sees in ``root`` (``lerobot_probe.py``), with the frames at global ``frames``."""
    return _run_lerobot([str(LEROBOT_PYTHON), str(PROBE), str(root), *map(str, frames)], home)


def test_lerobot_dataset_loads_it(exported, tmp_path):
    """LeRobot's own ``LeRobotDataset`` (lerobot-dataset 0.4.4) reads the v3.0 folder: counts, shapes, frames."""
    art, _, _ = exported
    root = Path(art.file("lerobot"))
    ds = Rollouts.read(art)
    idx = ds.episodes
    probe = [0, int(idx.start.iloc[3]) + 2, int(idx.stop.iloc[-1]) - 1]
    got = _load_with_lerobot(root, probe, tmp_path)
    info = json.loads((root / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and tuple(info["features"]) == FEATURE_KEYS
    assert got["num_episodes"] == len(idx) == 6 and got["num_frames"] == int(idx.frames.sum()) and got["fps"] == 50
    feats = features(names.ROBOT_JOINTS, names.ACTUATORS, names.HAND_CONTACT_LINKS, names.TRACKED_LINKS)
    for k, spec in feats.items():
        assert got["shapes"][k] == ([] if spec["shape"] == [1] else spec["shape"]), k
    assert got["shapes"]["observation.state"] == [names.NQ_ROBOT + names.NV_ROBOT]
    assert [e["length"] for e in got["episodes"]] == idx.frames.tolist()
    assert [e["dataset_from_index"] for e in got["episodes"]] == idx.start.tolist()
    assert [e["weave_episode"] for e in got["episodes"]] == idx.episode.tolist()
    assert [e["weave_source"] for e in got["episodes"]] == idx.source.tolist()
    assert set(got["tasks"]) == {f"carry the {o}" for o in idx.object}
    assert got["stats_keys"] == ["count", "max", "mean", "min", "q01", "q10", "q50", "q90", "q99", "std"]
    for g in probe:
        f = got["frames"][str(g)]
        e = int(np.searchsorted(idx.stop.to_numpy(), g, side="right"))
        fi = g - int(idx.start.iloc[e])
        assert f["episode_index"] == e and f["frame_index"] == fi and f["index"] == g
        assert f["task"] == f"carry the {idx.object.iloc[e]}"
        np.testing.assert_allclose(f["timestamp"], fi / 50.0, atol=1e-6)
        np.testing.assert_array_equal(np.float32(f["observation.state"]),
                                      np.concatenate([ds.robot_qpos[g], ds.robot_qvel[g]]))
        np.testing.assert_array_equal(np.float32(f["observation.object"]),
                                      np.concatenate([ds.object_pose[g], ds.object_vel[g]]))
        np.testing.assert_array_equal(np.float32(f["action"]), ds.joint_targets[g])
        np.testing.assert_array_equal(np.float32(f["observation.contact_force"]), ds.contact_force_norm[g])
        np.testing.assert_array_equal(f["reference.contact_label"], ds.ref_contact_label[g])


def test_lerobot_files_roll_over_and_still_load(exported, tmp_path, monkeypatch):
    """Past the data-file size limit episodes go to the next file; LeRobot follows the episodes' file indices."""
    art, _, _ = exported
    ds = Rollouts.read(art)
    frames = [Rollouts.read_episode(art, int(r.start), int(r.stop)) for r in ds.episodes.itertuples()]
    monkeypatch.setattr(lerobot, "DATA_FILE_SIZE_MB", 1e-6)  # every episode in a file of its own
    root = lerobot.write_lerobot(tmp_path / "ds", frames, ds.episodes, 50.0, features(
        names.ROBOT_JOINTS, names.ACTUATORS, names.HAND_CONTACT_LINKS, names.TRACKED_LINKS))
    assert len(list((root / "data/chunk-000").glob("file-*.parquet"))) == len(frames)
    last = int(ds.episodes.stop.iloc[-1]) - 1
    got = _load_with_lerobot(root, [0, last], tmp_path / "hf")
    assert [e["data/file_index"] for e in got["episodes"]] == list(range(len(frames)))
    np.testing.assert_array_equal(np.float32(got["frames"][str(last)]["action"]), ds.joint_targets[last])


def test_lerobot_doctor_finds_no_failure(exported, tmp_path):
    """lerobot-doctor 0.2.0, an independent v2/v3 validator: format, timestamps and features pass, nothing fails."""
    art, _, _ = exported
    doctor = LEROBOT_PYTHON.parent / "lerobot-doctor"
    report = _run_lerobot([str(doctor), "check", "--json", str(art.file("lerobot"))], tmp_path)
    assert report["codebase_version"] == "v3.0" and report["total_episodes"] == 6
    checks = {c["name"]: c["severity"] for c in report["checks"]}
    assert all(v != "FAIL" for v in checks.values()), checks
    for name in ("Metadata & Format Compliance", "Temporal Consistency", "Feature Consistency"):
        assert checks[name] == "PASS", (name, checks)


def test_rewards_are_the_environments(exported):
    """Each exported frame's reward terms sum to the reward the environment returned for that step (an
    independent run of the same deterministic rollout with ``keep_rewards``); frame 0 carries none."""
    art, refs, tr = exported
    ds = Rollouts.read(art)
    assert ds.reward_names == export.reward_names() == list(EnvConfig().rewards)
    bank = ReferenceBank.from_references(read_references(refs))
    model, _ = load_policy(TrainedPolicy.stored_policy(tr, "trained"))
    env = TrackingEnv(bank, EnvConfig(backend="cpu", threads=2, seed=0, auto_reset=False, reset=ResetConfig.none(),
                                      randomization=RandomizationConfig(enabled=False)),
                      world_refs=list(range(bank.num_references)))
    try:
        trace = run_episodes(env, model.act_deterministic, keep_rewards=True).rewards.numpy()
    finally:
        env.close()
    for w, unit in enumerate(bank.units):
        row = ds.episodes[(ds.episodes.reference == unit) & (ds.episodes.rollout == 0)].iloc[0]
        r = ds.rewards[row.start:row.stop]
        assert r.shape == (row.frames, len(ds.reward_names)) and not r[0].any()
        want = trace[w][~np.isnan(trace[w])]
        np.testing.assert_allclose(r[1:].sum(1), want, rtol=1e-5, atol=1e-5)
