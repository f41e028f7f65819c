"""The ``export`` artifact: physically executed rollouts of the trained policy, as a dataset.

One row per executed frame (frame 0 the initial state), ragged over episodes:
episode ``e`` is rows ``episode_offsets[e] : episode_offsets[e + 1]`` of every
per-frame array (Blosc-zstd + shuffle, chunks of `CHUNK_ROWS` frames). World
frame z up, metres, seconds, radians, quaternions (w, x, y, z). Joint columns
follow ``joint_names`` (the robot's qpos order), actuator columns
``actuators``, tracked links ``links``, hand contact links ``hand_links``.
Table ``episodes``: one row per episode (its rows ``start:stop``, reference,
object, split, rollout, seed, success, progress, termination, errors).
Files: ``DATACARD.md`` and ``lerobot/`` (the same episodes in the LeRobot v3.0
layout, `schemas.lerobot`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from schemas.base import ArtifactSource, Schema, array, attr, file, ragged_offsets, table

__all__ = ["Rollouts", "EpisodeFrames", "CHUNK_ROWS", "EPISODE_COLUMNS"]

F32 = np.float32
CHUNK_ROWS = 4096
EPISODE_COLUMNS = ("episode", "source", "reference", "clip", "object", "split", "rollout", "seed", "randomized",
                   "start", "stop", "frames", "duration_s", "success", "progress", "termination", "policy_key")


def _frames(dtype: Any, units: str, frame: str, description: str) -> Any:
    return array(dtype, attrs={"units": units, "frame": frame, "description": description}, chunk_rows=CHUNK_ROWS,
                 doc=description)


@dataclass
class EpisodeFrames:
    """One episode's per-frame arrays (``F`` frames), named, shaped and in the units of `Rollouts`' arrays."""

    robot_qpos: np.ndarray
    robot_qvel: np.ndarray
    actions: np.ndarray
    joint_targets: np.ndarray
    object_pose: np.ndarray
    object_vel: np.ndarray
    link_pos: np.ndarray
    link_quat: np.ndarray
    contact_flags: np.ndarray
    contact_force: np.ndarray
    contact_force_norm: np.ndarray
    ref_contact_label: np.ndarray
    hand_link_pos: np.ndarray | None = None
    rewards: np.ndarray | None = None

    @property
    def frames(self) -> int:
        return len(self.robot_qpos)


@dataclass(kw_only=True)
class Rollouts(Schema):
    SCHEMA = "weave.export/1"

    robot_qpos: np.ndarray = _frames(F32, "m, wxyz, rad", "world",
                                     "root position, root orientation, names.ROBOT_JOINTS")
    robot_qvel: np.ndarray = _frames(F32, "m/s, rad/s", "root linear world, angular pelvis",
                                     "MuJoCo free-joint convention")
    actions: np.ndarray = _frames(F32, "1", "-", "policy outputs (clipped), names.ACTUATORS; row 0 is zero")
    joint_targets: np.ndarray = _frames(F32, "rad", "joint", "PD targets sent to the 41 actuators")
    object_pose: np.ndarray = _frames(F32, "m, wxyz", "world", "object position and orientation")
    object_vel: np.ndarray = _frames(F32, "m/s, rad/s", "world", "object linear and angular velocity")
    link_pos: np.ndarray = _frames(F32, "m", "world", "names.TRACKED_LINKS frame positions")
    link_quat: np.ndarray = _frames(F32, "wxyz", "world", "names.TRACKED_LINKS frame orientations")
    hand_link_pos: np.ndarray = _frames(F32, "m", "world", "names.HAND_CONTACT_LINKS frame positions")
    contact_flags: np.ndarray = _frames(bool, "bool", "-", "hand link touches the object (MuJoCo contact sensor)")
    contact_force: np.ndarray = _frames(F32, "N", "world", "net force each hand link exerts on the object")
    contact_force_norm: np.ndarray = _frames(F32, "N", "-", "magnitude of contact_force")
    ref_contact_label: np.ndarray = _frames(np.int8, "{-1,0,1}", "-",
                                            "reference per-link contact labels (names.TRACKED_LINKS)")
    rewards: np.ndarray = _frames(F32, "1", "-", "weighted reward terms (reward_names) of the step into this "
                                  "frame; zero in row 0 and in planner episodes (no policy was rewarded)")
    episode_offsets: np.ndarray = array(np.int64, doc="(E + 1,) episode e is rows offsets[e]:offsets[e + 1]")

    episodes: Any = table(EPISODE_COLUMNS, doc="one row per episode; error columns follow")
    datacard: Any = file("DATACARD.md", doc="counts, hours, per-object table, fields, provenance")
    lerobot: Any = file("lerobot", doc="the episodes in the LeRobot v3.0 layout (a folder)")

    fps: float = attr(doc="control rate (Hz)")
    joint_names: list = attr([], doc="robot joints (qpos order)")
    actuators: list = attr([], doc="actuated joints (action order)")
    links: list = attr([], doc="tracked links")
    hand_links: list = attr([], doc="hand contact links")
    reward_names: list = attr([], doc="reward terms (rewards' columns; their sum is the step's reward)")
    policy_key: str = attr(doc="content key of the train artifact")
    keep: str = attr(doc="success | all")
    quat_convention: str = attr("wxyz")
    frame: str = attr("world, z up, metres")

    INDEX: ClassVar[tuple[str, ...]] = ("episodes", "datacard", "lerobot")

    @classmethod
    def frame_fields(cls) -> tuple[str, ...]:
        """The per-frame arrays (every array but ``episode_offsets``), in declaration order; `EpisodeFrames`
        has one field of each name."""
        return tuple(n for n in cls.array_names() if n != "episode_offsets")

    @classmethod
    def concat(cls, episodes: Sequence[EpisodeFrames], empty: EpisodeFrames) -> dict[str, np.ndarray]:
        """The per-frame arrays of ``episodes`` concatenated, plus ``episode_offsets``; with no episodes, the
        zero-row arrays of ``empty`` (which gives each array's trailing shape)."""
        parts = list(episodes) or [empty]
        out: dict[str, np.ndarray] = {}
        for n in cls.frame_fields():
            vs = [getattr(e, n) for e in parts]
            if any(v is None for v in vs):
                raise ValueError(f"{cls.SCHEMA}: an episode lacks {n!r}")
            out[n] = np.concatenate([np.asarray(v) for v in vs], axis=0)
        out["episode_offsets"] = ragged_offsets(e.frames for e in episodes)
        return out

    @classmethod
    def read_index(cls, art: ArtifactSource) -> Rollouts:
        """The attrs, the ``episodes`` table and the files, without the per-frame arrays."""
        return cls.read(art, only=cls.INDEX)

    @classmethod
    def read_episode(cls, art: ArtifactSource, start: int, stop: int) -> EpisodeFrames:
        """Rows ``start:stop`` of every per-frame array (one episode), read without loading the whole dataset."""
        rows = cls.read_rows(art, cls.frame_fields(), start, stop)
        return EpisodeFrames(**rows)
