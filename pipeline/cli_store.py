"""``weave verify`` and ``weave gc``: checking the store against its digests, removing what interrupted runs left.

Registered on the app by :mod:`pipeline.cli`.
"""

from __future__ import annotations

import json
import sys
from typing import Annotated, Any

import typer

from .artifacts import ArtifactStore
from .cli_app import DagOpt, ProfileOpt, dag_path, fail_usage, line
from .cli_errors import FAILED
from .dag import load_dag
from .integrity import Check
from .maintenance import collect, verify_store


def _check_row(c: Check) -> dict[str, Any]:
    parts = c.path.rstrip("/").rsplit("/", 3)[-3:]
    return {"stage": parts[0], "unit": parts[1], "key": parts[2], "state": c.state, "path": c.path,
            "files": c.files, "bytes": c.bytes, "problems": list(c.problems)}


def verify(
    stage: Annotated[str | None, typer.Argument(help="stage name (default: every stage of the DAG)")] = None,
    dag: DagOpt = None,
    profile: ProfileOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="one JSON document on stdout")] = False,
) -> None:
    """Check every artifact of the store (every key, current or not) against its manifest's sizes and sha256.

    Reads only. Lists every damaged artifact with each bad file and exits 1 if there is one; artifacts written
    before digests were recorded are listed as unverifiable. `weave run` recomputes damaged current
    artifacts (moving the damaged copy aside); `weave gc --corrupt` deletes moved-aside copies.
    """
    d = load_dag(dag_path(dag), profile=profile, validate_params=False)
    if stage is not None and stage not in d.order:
        fail_usage(f"unknown stage '{stage}' (stages: {d.order})")
    store = ArtifactStore(d.store_root)
    checks = verify_store(store, [stage] if stage else d.order, full=True)
    bad = [c for c in checks if not c.ok]
    summary = {"store": store.url, "artifacts": len(checks), "intact": sum(c.state == "ok" for c in checks),
               "unverifiable": sum(c.state == "legacy" for c in checks), "damaged": len(bad),
               "files": sum(c.files for c in checks), "bytes": sum(c.bytes for c in checks)}
    if as_json:
        doc = {**summary, "problems": [_check_row(c) for c in bad],
               "unverifiable_artifacts": [c.path for c in checks if c.state == "legacy"]}
        sys.stdout.write(json.dumps(doc, indent=2) + "\n")
    else:
        for c in bad:
            for p in c.problems:
                line(f"{c.state}: {p}")
        line(f"verified {summary['artifacts']} artifacts ({summary['files']} files, {summary['bytes'] / 1e6:.1f} MB) "
              f"in {store.url}: {summary['intact']} intact, {summary['damaged']} damaged, "
              f"{summary['unverifiable']} unverifiable (no digests)")
    if bad:
        raise typer.Exit(FAILED)


def gc(
    dag: DagOpt = None,
    corrupt: Annotated[bool, typer.Option("--corrupt", help="also delete damaged artifacts that runs moved "
                                          "aside (.corrupt-*)")] = False,
    older_than: Annotated[float, typer.Option("--older-than", min=0.0, help="hours after which build folders of "
                                              "other hosts and interrupted uploads count as abandoned")] = 24.0,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="list what would be removed, remove nothing")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="one JSON document on stdout")] = False,
) -> None:
    """Remove what interrupted runs left in the store: build folders whose writer is gone (.tmp-*), and
    with --corrupt the damaged artifacts moved aside. Intact artifacts are never touched."""
    d = load_dag(dag_path(dag), validate_params=False)
    store = ArtifactStore(d.store_root)
    rep = collect(store, corrupt=corrupt, max_age_s=older_than * 3600.0, dry_run=dry_run)
    if as_json:
        doc = {"store": store.url, "dry_run": dry_run, "bytes_removed": rep.bytes_removed,
               "removed": [{"path": i.path, "kind": i.kind, "bytes": i.bytes} for i in rep.removed],
               "kept": [{"path": i.path, "kind": i.kind, "bytes": i.bytes, "stale": i.stale} for i in rep.kept]}
        sys.stdout.write(json.dumps(doc, indent=2) + "\n")
        return
    verb = "would remove" if dry_run else "removed"
    for i in rep.removed:
        line(f"{verb} {i.kind}: {i.path}")
    kept_corrupt = [i for i in rep.kept if i.kind == "corrupt"]
    live = [i for i in rep.kept if i.kind != "corrupt"]
    line(f"{verb} {len(rep.removed)} folder(s), {rep.bytes_removed / 1e6:.1f} MB, in {store.url}"
          + (f"; kept {len(kept_corrupt)} damaged artifact(s) moved aside (--corrupt deletes them)"
             if kept_corrupt else "")
          + (f"; kept {len(live)} build folder(s) of running writers" if live else ""))
