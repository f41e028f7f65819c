"""``weave render`` and ``weave report``: MuJoCo videos of artifacts and the run report.

Plugged into the ``weave`` CLI through the ``weave.commands`` entry point. This
module is the glue between the store (``pipeline``), the artifact schemas
(``schemas``: which artifact holds a robot trajectory, which the rollout
dataset), the renderer (``viz.video``) and the report (``apps.report_sections``
on the domain-free ``pipeline.report`` engine).
Nothing heavy is imported at module level: loading the plugin must not import
``mujoco`` nor choose a GL backend for other commands. Each command imports
``viz.video`` first, which selects the GL backend (OSMesa on CPU, EGL
with an NVIDIA GPU, or ``MUJOCO_GL``) before anything imports ``mujoco``.

    weave render annotate --unit sub3_largebox_003__az0 --out ref.mp4 --seconds 5
    weave render export --unit sub3_largebox_003__az0__r0 --out rollout.mp4
    weave report --out report.html
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Annotated, Any

import typer

log = logging.getLogger(__name__)

DagOpt = Annotated[Path | None, typer.Option("--dag", help="DAG file (default: $WEAVE_DAG or dag.yaml)")]
ProfileOpt = Annotated[str | None, typer.Option("--profile", help="profile from dag.yaml")]
QualityOpt = Annotated[str, typer.Option("--quality", help="auto | fast (no shadows/reflections) | full")]
UnitOpt = Annotated[str | None, typer.Option("--unit", help="unit (reference) or, for export, an episode")]

CONTACT_FORCE_N = 5.0  # a clip window opens shortly before the first frame with this much total hand force


def _plan(dag: Path | None, profile: str | None):
    from pipeline.dag import DagError
    from pipeline.plan import build_plan, default_dag_path
    from pipeline.stage import StageError

    try:
        return build_plan((dag or default_dag_path()).resolve(), profile=profile).settle_dataset_keys()
    except (DagError, StageError) as e:
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(2) from e


def _fail(msg: str) -> None:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(2)


def _schemas():
    """The schema classes ``render`` tells apart (importing them registers every robot-trajectory layout)."""
    from schemas.approach import Approach
    from schemas.export import Rollouts
    from schemas.plan import Plan
    from schemas.reference import Reference
    from schemas.refine_hands import RefinedHands
    from schemas.retarget import Retargeted
    from schemas.trajectory import BodyTrajectory

    return BodyTrajectory, Rollouts, (Plan, Reference, Approach, RefinedHands, Retargeted)


def trajectory_of(art: Any):
    """The robot trajectory ``art`` holds (any `schemas.trajectory.BodyTrajectory` layout) as a
    ``viz.video.Trajectory``; raises ``schemas.SchemaError`` when it holds none."""
    from viz import video as rv  # noqa: I001  (first: it selects the GL backend)
    from schemas.plan import Plan

    body, _, kinds = _schemas()
    title = str(getattr(art, "unit", ""))
    if art.attrs.get("schema") == Plan.SCHEMA:  # the executed plan, its kinematic reference as the ghost
        return rv.plan_trajectory(Plan.read(art), title=title)
    return rv.reference_trajectory(body.read_any(art, kinds=kinds), title=title)


def reference_for(plan_or_store: Any, art: Any, reference: str):
    """The reference trajectory an episode of ``art`` tracked: the input artifact (named in
    ``art``'s manifest) whose unit is ``reference``; None when it is not in the store."""
    from schemas import SchemaError

    store = getattr(plan_or_store, "store", plan_or_store)
    for stage, units in art.manifest.get("inputs", {}).items():
        key = units.get(reference)
        if key and store.exists(stage, reference, key):
            try:
                return trajectory_of(store.open(stage, reference, key))
            except SchemaError:
                continue
    log.warning("reference %s of %s is not in the store: no ghost", reference, art)
    return None


def clip_start(traj: Any, seconds: float) -> float:
    """Start (s) of an informative window: a third of ``seconds`` before the first frame whose total
    hand contact force exceeds ``CONTACT_FORCE_N``, else 0."""
    import numpy as np

    if traj.contact_force is None:
        return 0.0
    total = np.linalg.norm(traj.contact_force, axis=-1).sum(axis=-1)
    hit = np.flatnonzero(total > CONTACT_FORCE_N)
    if len(hit) == 0:
        return 0.0
    return max(0.0, min(hit[0] / traj.fps - seconds / 3.0, traj.duration_s - seconds))


class RolloutClips:
    """``apps.report_sections.MediaFn``: short MP4 clips (with a JPEG poster) of export episodes.

    One ``VideoRenderer`` per object, kept for the clips that follow; ``close()`` releases them.
    """

    def __init__(self, store: Any, *, seconds: float = 3.0, fps: float = 15.0, width: int = 480, height: int = 360,
                 quality: str = "auto", reference_lookup: Any = None):
        self.store, self.seconds, self.fps = store, seconds, fps
        self.width, self.height, self.quality = width, height, quality
        self.reference_lookup = reference_lookup or (lambda art, ref: reference_for(self.store, art, ref))
        self._renderers: dict[Any, Any] = {}
        self.stats: list[Any] = []

    def __enter__(self) -> RolloutClips:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __call__(self, art: Any, row: dict[str, Any]):
        from pipeline.report import Media
        from viz import video as rv

        ref = self.reference_lookup(art, row.get("reference")) if row.get("reference") else None
        traj = rv.episode_trajectory(art, row, reference=ref)
        name = traj.object_name
        if name not in self._renderers:
            self._renderers[name] = rv.VideoRenderer(name, self.width, self.height, quality=self.quality)
        start = clip_start(traj, self.seconds)
        stats = rv.RenderStats()
        frames = list(self._renderers[name].frames(traj, fps=self.fps, seconds=self.seconds, start_s=start,
                                                   stats=stats))
        self.stats.append(stats)
        data = rv.encode_mp4(frames, self.fps)
        poster = rv.encode_image(frames[len(frames) // 2])
        cap = (f"{row.get('episode')} · {name} · {row.get('split', '')} · t = {start:.1f}–"
               f"{start + (len(frames) - 1) / self.fps:.1f} s of {traj.duration_s:.1f} s"
               f"{' · ghost: reference' if ref is not None else ''} · arrows: contact force, 1 cm/N")
        return Media(mime="video/mp4", data=data, poster=poster, poster_mime="image/jpeg", caption=cap)


def _trajectory(plan: Any, art: Any, stage: str, unit: str, episode: str | None, ghost: bool) -> Any:
    """What ``render`` draws: an episode of a rollout dataset, or the robot trajectory of ``art``."""
    from schemas import Schema, SchemaError
    from viz import video as rv

    body, rollouts, _ = _schemas()
    try:
        kind = Schema.lookup(art)
    except SchemaError as e:
        _fail(f"{e}: neither a robot trajectory nor a rollout dataset")
    if issubclass(kind, rollouts):
        try:
            idx = rollouts.read_index(art).episodes
        except SchemaError as e:
            _fail(str(e))
        if episode is None or episode == art.unit:
            ok = idx[idx["success"].astype(bool)]
            if ok.empty:
                _fail(f"{art}: no episodes")
            episode = str(ok.iloc[0]["episode"])
            typer.echo(f"rendering episode {episode}", err=True)
        sel = idx[idx["episode"] == episode]
        if sel.empty:
            _fail(f"{art}: no episode {episode!r} (e.g. {', '.join(map(str, idx['episode'].head(3)))})")
        row = sel.iloc[0].to_dict()
        ref = reference_for(plan, art, row["reference"]) if ghost else None
        try:
            return rv.episode_trajectory(art, row, reference=ref)
        except (ValueError, KeyError) as e:
            _fail(f"{art}: episode {episode}: {e}")
    if not issubclass(kind, body):
        _fail(f"{art} holds {kind.SCHEMA}: neither a robot trajectory nor a rollout dataset")
    if episode is not None:
        _fail(f"stage '{stage}' has no unit '{unit}'")
    try:
        return trajectory_of(art)
    except (ValueError, KeyError) as e:
        _fail(f"{art}: {e}")


def locate_trajectory(stage: str, unit: str | None, ghost: bool, dag: Path | None, profile: str | None) -> Any:
    """The trajectory ``weave render`` / ``weave view`` show for ``stage`` and ``--unit`` (a reference unit
    or, for a dataset stage, an episode), with the reference as ghost if asked; one-line errors otherwise."""
    from pipeline.report import find_artifact

    plan = _plan(dag, profile)
    try:
        sp = plan.stage(stage)
    except Exception as e:
        _fail(str(e))
    if unit is None and len(sp.units) == 1:
        unit = next(iter(sp.units))
    if unit is None:
        _fail(f"--unit is required for stage '{stage}' (e.g. {', '.join(list(sp.units)[:3])})")
    if unit in sp.units:
        art, state = find_artifact(plan, stage, unit)
        episode = None
    else:
        art, state = find_artifact(plan, stage)  # a dataset stage: --unit names an episode
        episode = unit
    if art is None:
        _fail(state)
    if state == "stale":
        typer.echo(f"note: {stage}/{art.unit} is stale (showing {art.key[:12]}); `weave run` refreshes it", err=True)
    return _trajectory(plan, art, stage, unit, episode, ghost)


def render(
    stage: Annotated[str, typer.Argument(help="stage: a reference stage (annotate, approach, ...) or export")],
    unit: UnitOpt = None,
    out: Annotated[Path, typer.Option("--out", help="MP4 file to write")] = Path("render.mp4"),
    fps: Annotated[float, typer.Option("--fps", help="video frame rate")] = 25.0,
    width: Annotated[int, typer.Option("--width")] = 640,
    height: Annotated[int, typer.Option("--height")] = 480,
    seconds: Annotated[float | None, typer.Option("--seconds", help="clip length (default: all)")] = None,
    start: Annotated[float, typer.Option("--start", help="clip start (s)")] = 0.0,
    camera: Annotated[str, typer.Option("--camera", help="follow | fixed | a camera name of the model")] = "follow",
    ghost: Annotated[bool, typer.Option("--ghost/--no-ghost", help="draw the reference as a translucent ghost")] = True,
    forces: Annotated[bool, typer.Option("--forces/--no-forces", help="draw contact forces as arrows")] = True,
    quality: QualityOpt = "auto",
    dag: DagOpt = None,
    profile: ProfileOpt = None,
) -> None:
    """Render a reference or a rollout episode to MP4 (H.264): robot, object, ghost, contact arrows."""
    from viz import video as rv  # first: selects the GL backend before mujoco is imported

    try:
        import imageio  # noqa: F401
        import imageio_ffmpeg  # noqa: F401
    except ImportError as e:
        _fail(f"MP4 writing needs imageio and imageio-ffmpeg ({e}): pip install imageio imageio-ffmpeg")
    traj = locate_trajectory(stage, unit, ghost, dag, profile)
    try:
        stats = rv.render_video(traj, out, fps=fps, width=width, height=height, seconds=seconds, start_s=start,
                                camera=camera, ghost=ghost, forces=forces, quality=quality)
    except ValueError as e:
        _fail(str(e))
    typer.echo(f"wrote {out}  ({stats.frames} frames {width}x{height} @ {fps:g} fps, rendered at "
               f"{stats.fps:.1f} frames/s; ghost geoms {stats.ghost_geoms}, force arrows {stats.arrows})")


def report(
    out: Annotated[Path, typer.Option("--out", help="HTML file to write")] = Path("report.html"),
    dag: DagOpt = None,
    profile: ProfileOpt = None,
    rollouts: Annotated[int, typer.Option("--rollouts", help="episodes to embed as clips (0: none)")] = 3,
    clip_seconds: Annotated[float, typer.Option("--clip-seconds")] = 3.0,
    clip_fps: Annotated[float, typer.Option("--clip-fps")] = 15.0,
    clip_width: Annotated[int, typer.Option("--clip-width")] = 480,
    clip_height: Annotated[int, typer.Option("--clip-height")] = 360,
    quality: QualityOpt = "auto",
) -> None:
    """Write one self-contained HTML page: stage metrics, training curves, evaluation, dataset, rollout clips."""
    from dataclasses import replace

    if rollouts > 0:
        try:
            from viz import video as _rv  # noqa: F401 - selects the GL backend before mujoco is imported
        except Exception as e:
            typer.echo(f"warning: rendering unavailable ({e}); the report has no clips", err=True)
            rollouts = 0
    from apps.report_sections import ReportConfig, write_weave_report
    from pipeline.artifacts import DATA
    from pipeline.report import find_artifact
    from schemas import SchemaError
    from schemas.export import Rollouts

    plan = _plan(dag, profile)
    cfg = replace(ReportConfig(), rollouts=rollouts)
    clips = RolloutClips(plan.store, seconds=clip_seconds, fps=clip_fps, width=clip_width, height=clip_height,
                         quality=quality) if rollouts > 0 else None
    try:
        res = write_weave_report(plan, out, media=clips, config=cfg, profile=profile)
    finally:
        if clips is not None:
            clips.close()
    missing = {k: v for k, v in res.sections.items() if v != "ok"}
    typer.echo(f"wrote {res.path}  ({res.bytes / 1e6:.2f} MB, {res.media} clips)")
    art, state = find_artifact(plan, cfg.export_stage)
    if art is not None and state == "fresh":
        try:
            ds = Rollouts.read_index(art)
        except SchemaError as e:
            typer.echo(f"  dataset: {e}", err=True)
        else:
            typer.echo(f"dataset:   {art.path}/{DATA} (+ episodes.parquet)\n"
                       f"data card: {ds.datacard.location}\nLeRobot:   {ds.lerobot.location}")
    for k, v in missing.items():
        typer.echo(f"  {k}: {v}", err=True)
