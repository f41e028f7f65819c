"""``weave view``: a reference, a plan or a rollout episode as a Rerun recording (``.rrd``).

Plugged into the ``weave`` CLI through the ``weave.commands`` entry point; it finds the trajectory the
way ``weave render`` does (:func:`apps.render_cli.locate_trajectory`) and writes it with
:func:`viz.recording.write_recording`. Open the file with the Rerun viewer (``rerun file.rrd``).

    weave view annotate --unit sub3_largebox_003__az0 --out ref.rrd
    weave view export --unit sub3_largebox_003__az0__r0 --out rollout.rrd
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from apps.render_cli import DagOpt, ProfileOpt, UnitOpt, _fail, locate_trajectory


def view(
    stage: Annotated[str, typer.Argument(help="stage: a reference stage (annotate, feasible, ...) or export")],
    unit: UnitOpt = None,
    out: Annotated[Path, typer.Option("--out", help="Rerun recording to write (.rrd)")] = Path("view.rrd"),
    ghost: Annotated[bool, typer.Option("--ghost/--no-ghost", help="log the reference as a translucent ghost")] = True,
    forces: Annotated[bool, typer.Option("--forces/--no-forces", help="log contact forces as arrows")] = True,
    dag: DagOpt = None,
    profile: ProfileOpt = None,
) -> None:
    """Write a reference, plan or rollout episode to a Rerun recording: posed meshes, ghost, forces, scalars."""
    try:
        import rerun  # noqa: F401
    except ImportError as e:
        _fail(f"weave view needs the Rerun SDK ({e}): pip install rerun-sdk")
    from viz import trajectory  # noqa: F401  (first: the GL choice precedes mujoco's import)
    from viz.recording import write_recording

    traj = locate_trajectory(stage, unit, ghost, dag, profile)
    try:
        stats = write_recording(traj, out, ghost=ghost, forces=forces)
    except (ValueError, OSError) as e:
        _fail(f"{out}: {e}")
    typer.echo(f"wrote {out}  ({stats.frames} frames; {stats.robot_geoms} robot and {stats.object_geoms} object "
               f"geoms{', ghost' if stats.ghost else ''}{', contact forces' if stats.forces else ''}); "
               f"open it with `rerun {out}`")
