"""The ``weave`` command line.

Core commands (``run``, ``status``, ``show``, ``verify``, ``gc``, ``serve``)
live here and know nothing of robots. Domain commands (``weave model``, ...)
are plugged in from the ``weave.commands`` entry-point group declared in
pyproject.toml, so ``pipeline`` never imports ``sim`` or ``policies``.

Every error is one line on stderr (:mod:`pipeline.cli_errors`): exit 2 for
usage and configuration, 1 for failed units, damaged artifacts or a run with
nothing to do. No store content, however damaged, produces a traceback:
``status`` and ``show`` report damaged artifacts as ``corrupt`` with the path
and the problem, ``run`` moves them aside and recomputes them.
"""

from __future__ import annotations

import json
import os
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape
from rich.table import Table

from .cli_app import DagOpt, ProfileOpt, SetOpt, app, console, dag_path, fail_usage, line, out
from .cli_errors import FAILED
from .cli_store import gc, verify
from .dag import parse_set
from .plan import Plan, build_plan
from .settings import configure_logging, configure_prefect_env


def _plan(dag: Path | None, profile: str | None, set_: list[str] | None) -> Plan:
    return build_plan(dag_path(dag), profile=profile, overrides=parse_set(set_ or [])).settle_dataset_keys()


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


@app.command()
def run(
    dag: DagOpt = None,
    profile: ProfileOpt = None,
    set_: SetOpt = None,
    clips: Annotated[str | None, typer.Option("--clips", help="glob on clip ids")] = None,
    until: Annotated[str | None, typer.Option("--until", help="run this stage and its ancestors")] = None,
    only: Annotated[str | None, typer.Option("--only", help="run only this stage (inputs must exist)")] = None,
    runner: Annotated[str, typer.Option("--runner", help="local | dask")] = "local",
    address: Annotated[str | None, typer.Option("--address", help="Dask scheduler address (dask runner)")] = None,
    workers: Annotated[int | None, typer.Option("--workers", min=1, help="local threads / dask workers")] = None,
    verify: Annotated[bool, typer.Option("--verify", help="check every reused artifact and input against its "
                                         "digests first (damaged ones are moved aside and recomputed)")] = False,
    verbose: Annotated[bool, typer.Option("--verbose", "-v")] = False,
) -> None:
    """Run the DAG (cached units return at once); prints a summary table.

    Exit 0 when every unit is computed, cached or rejected by a quality gate;
    1 when a unit failed or nothing was selected; 2 for a configuration error.
    """
    path = dag_path(dag)
    configure_prefect_env(path.parent, verbose)
    configure_logging(verbose)
    if runner not in ("local", "dask"):
        fail_usage(f"--runner must be local or dask, not {runner!r}")
    if runner == "dask" and not os.environ.get("PREFECT_API_URL"):
        fail_usage(
            "--runner dask needs a running Prefect server: in ephemeral mode every Dask worker would start its own "
            "temporary server on the same database. Start one with `prefect server start --host 127.0.0.1` and "
            "set PREFECT_API_URL=http://127.0.0.1:4200/api"
        )
    overrides = set_ or []
    plan = build_plan(path, profile=profile, overrides=parse_set(overrides), clips=clips)
    selected = plan.selected(until=until, only=only)
    why = plan.nothing_to_run(selected)
    if why is not None:
        fail_usage(f"nothing to run: {why}", FAILED)

    if os.environ.get("PREFECT_API_URL"):
        _run_flow(plan, path, profile, overrides, clips, until, only, runner, address, workers, verify)
        return
    from .prefect_server import TemporaryServer

    with TemporaryServer():
        _run_flow(plan, path, profile, overrides, clips, until, only, runner, address, workers, verify)


def _run_flow(plan: Plan, path: Path, profile: str | None, overrides: list[str], clips: str | None,
              until: str | None, only: str | None, runner: str, address: str | None, workers: int | None,
              verify: bool) -> None:
    from prefect.settings import PREFECT_API_URL, temporary_settings
    from prefect.task_runners import ThreadPoolTaskRunner

    from . import flow as flow_mod

    if runner == "dask":
        from prefect_dask import DaskTaskRunner

        task_runner = (
            DaskTaskRunner(address=address)
            if address
            else DaskTaskRunner(cluster_kwargs={"n_workers": workers or os.cpu_count() or 2, "threads_per_worker": 1})
        )
    else:
        task_runner = ThreadPoolTaskRunner(max_workers=workers or os.cpu_count() or 2)

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    progress = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                        TimeElapsedColumn(), console=console, transient=False)
    tasks: dict[str, Any] = {}

    def hook(event: str, payload: Any) -> None:
        if event == "stage":
            name, n = payload
            tasks[name] = progress.add_task(name, total=n)
        elif event == "unit":
            progress.advance(tasks[payload.stage])

    flow_mod.set_progress_hook(hook)
    t0 = time.perf_counter()
    try:
        with progress, temporary_settings(updates={PREFECT_API_URL: os.environ["PREFECT_API_URL"]}):
            summary_d = flow_mod.weave_flow.with_options(task_runner=task_runner)(
                dag=str(path), profile=profile, set=overrides, clips=clips, until=until, only=only, verify=verify
            )
    finally:
        flow_mod.set_progress_hook(None)
        _drain_prefect_logs()
    summary = flow_mod.RunSummary.from_dict(summary_d)
    _print_summary(plan, summary, time.perf_counter() - t0)
    notes = [r for r in summary.results if r.note]
    if notes:
        console.print("[bold yellow]recomputed damaged artifacts (the damaged copies were kept):[/]")
        for r in notes:
            line(f"  {r.stage}/{r.unit}: {r.note}")
    if summary.rejected:
        console.print("[bold yellow]rejected by quality gates (no artifact; downstream dropped):[/]")
        for r in summary.rejected:
            if r.status == "rejected":
                line(f"  {r.stage}/{r.unit}: {r.error}")
    if summary.failed:
        console.print("[bold red]failed units:[/]")
        for r in summary.failed:
            line(f"  {r.stage}/{r.unit}: {r.error}")
        raise typer.Exit(FAILED)


def _drain_prefect_logs() -> None:
    """Send Prefect's queued log records now, while the API server is still up (an interrupted run
    would otherwise try after the temporary server stopped, and print a connection error)."""
    try:
        from prefect.logging.handlers import APILogWorker

        APILogWorker.drain_all(timeout=5)
    except Exception:  # best effort: the run's outcome is already decided
        pass


def _print_summary(plan, summary, seconds: float) -> None:
    table = Table(title=f"weave run — {seconds:.1f}s", show_lines=False)
    for col in ("stage", "units", "computed", "cached", "rejected", "failed", "seconds", "headline metrics"):
        table.add_column(col, justify="right" if col not in ("stage", "headline metrics") else "left")
    by_stage: dict[str, list] = {}
    for r in summary.results:
        by_stage.setdefault(r.stage, []).append(r)
    for stage, rs in by_stage.items():
        head = plan.stage(stage).headline
        ok = [r for r in rs if r.status in ("computed", "cached")]
        parts = []
        for m in head:
            vals = [r.metrics[m] for r in ok if isinstance(r.metrics.get(m), (int, float))]
            words = sorted({r.metrics[m] for r in ok if isinstance(r.metrics.get(m), str)})
            if vals:
                parts.append(f"{m}={_fmt(sum(vals) / len(vals))}")
            elif words:
                parts.append(f"{m}={'/'.join(words)}")
        table.add_row(
            stage, str(len(rs)),
            str(sum(r.status == "computed" for r in rs)), str(sum(r.status == "cached" for r in rs)),
            str(sum(r.status in ("rejected", "dropped") for r in rs)),
            str(sum(r.status in ("failed", "skipped") for r in rs)),
            f"{sum(r.seconds for r in rs):.2f}", " ".join(parts),
        )
    console.print(table)


def _status_rows(plan: Plan) -> list[dict[str, Any]]:
    rows = []
    for stage in plan.order:
        sp = plan.stage(stage)
        existing_units = set(plan.store.units(stage))
        for name, unit in sp.units.items():
            key = sp.keys.get(name)
            if unit.error:
                rows.append({"stage": stage, "unit": name, "state": "invalid", "key": None, "error": unit.error})
                continue
            keys = plan.store.keys(stage, name) if name in existing_units else []
            row: dict[str, Any] = {"stage": stage, "unit": name, "key": key, "existing_keys": keys}
            if key in keys:
                row["state"] = "fresh"
            else:
                c = plan.store.check(stage, name, key) if key and name in existing_units else None
                if c is not None and c.state == "corrupt":
                    row.update(state="corrupt", path=c.path, error=c.problem, brief=c.brief())
                else:
                    row["state"] = "stale" if keys else "missing"
            rows.append(row)
    return rows


@app.command()
def status(
    dag: DagOpt = None,
    profile: ProfileOpt = None,
    set_: SetOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="one JSON list on stdout")] = False,
) -> None:
    """For every stage and unit: fresh (current key exists intact), stale (only an older one does),
    missing, corrupt (the current key's folder is damaged: path and problem shown) or invalid."""
    plan = _plan(dag, profile, set_)
    rows = _status_rows(plan)
    if as_json:
        sys.stdout.write(json.dumps(rows, indent=2) + "\n")
        return
    table = Table(title="weave status")
    for c in ("stage", "unit", "state", "key", "problem"):
        table.add_column(c, overflow="fold")
    colors = {"fresh": "green", "stale": "yellow", "missing": "red", "invalid": "red", "corrupt": "bold red"}
    for r in rows:
        table.add_row(r["stage"], r["unit"], f"[{colors[r['state']]}]{r['state']}[/]", (r["key"] or "")[:12],
                      escape(r.get("brief", r.get("error", ""))))
    out.print(table)


@app.command()
def show(
    stage: Annotated[str, typer.Argument(help="stage name")],
    unit: Annotated[str | None, typer.Option("--unit", help="unit name (default: all units)")] = None,
    dag: DagOpt = None,
    profile: ProfileOpt = None,
    set_: SetOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="JSON on stdout (a list when several units)")] = False,
) -> None:
    """The manifest of a stage's current artifacts: key, params, inputs, code fingerprint, metrics, paths.

    A damaged artifact is shown as ``corrupt`` with what is wrong (no manifest fields are trusted).
    """
    plan = _plan(dag, profile, set_)
    sp = plan.stage(stage)
    names = [unit] if unit else list(sp.keys)
    if unit and unit not in sp.keys:
        fail_usage(f"stage '{stage}' has no unit '{unit}' (units: {list(sp.keys)})")
    docs = []
    for name in names:
        key = sp.keys[name]
        c = plan.store.check(stage, name, key)
        base = {"stage": stage, "unit": name, "key": key, "path": c.path}
        if c.ok and c.manifest is not None:
            docs.append({**c.manifest, **base, "state": "fresh"})
        elif c.state == "corrupt":
            docs.append({**base, "state": "corrupt", "problems": list(c.problems)})
        else:
            docs.append({**base, "state": "missing"})
    if as_json:
        payload = docs[0] if unit else docs
        sys.stdout.write(json.dumps(payload, indent=2, sort_keys=True) + "\n")
        return
    for d in docs:
        t = Table(title=f"{stage}/{d['unit']} [{d['state']}]", show_header=False)
        t.add_column("field")
        t.add_column("value")
        t.add_row("key", d["key"])
        t.add_row("path", escape(d["path"]))
        for p in d.get("problems", []):
            t.add_row("problem", escape(p))
        for field in ("code_fingerprint", "created", "duration_s"):
            if field in d:
                t.add_row(field, str(d[field]))
        for k, v in d.get("params", {}).items():
            t.add_row(f"param {escape(str(k))}", escape(json.dumps(v)))
        for s, us in d.get("inputs", {}).items():
            for u, k in us.items():
                t.add_row(f"input {escape(s)}/{escape(u)}", k[:12])
        for k, v in d.get("metrics", {}).items():
            t.add_row(f"metric {escape(str(k))}", escape(_fmt(v)))
        out.print(t)


@app.command()
def serve(
    dag: DagOpt = None,
    profile: ProfileOpt = None,
    name: Annotated[str, typer.Option("--name", help="deployment name")] = "default",
) -> None:
    """Serve deployment ``weave/<name>``; then ``prefect deployment run weave/<name>`` runs the DAG."""
    path = dag_path(dag)
    configure_prefect_env(path.parent)
    configure_logging(False)
    if not os.environ.get("PREFECT_API_URL"):
        fail_usage(
            "weave serve needs a Prefect server: run `prefect server start --host 127.0.0.1` and set "
            "PREFECT_API_URL=http://127.0.0.1:4200/api (without it Prefect is ephemeral and deployments vanish)"
        )
    from prefect import serve as prefect_serve

    from .flow import weave_flow

    dep = weave_flow.to_deployment(name=name, parameters={"dag": str(path), "profile": profile})
    console.print(f"serving deployment [bold]weave/{name}[/] (dag {path}); Ctrl-C to stop")
    prefect_serve(dep)


app.command()(verify)
app.command()(gc)


def _load_plugins() -> None:
    for ep in metadata.entry_points(group="weave.commands"):
        try:
            obj = ep.load()
        except Exception as e:
            console.print(f"[yellow]warning:[/] command plugin '{ep.name}' failed to load: {e}")
            continue
        if isinstance(obj, typer.Typer):
            app.add_typer(obj, name=ep.name)
        else:
            app.command(name=ep.name)(obj)


_load_plugins()


def main() -> None:
    app()
