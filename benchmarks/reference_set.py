"""The bundled default references for benchmarks: the current ``annotate`` artifacts of the DAG.

If the DAG's current artifacts are missing (code changed since the last ``make
run``), falls back to the newest existing artifact of each annotate unit in
the store and says so; run ``make run`` first for the exact current set.

With ``overrides`` (``stage.param=value``, as ``weave run --set`` takes them)
the references are those of the DAG with the overrides, e.g.
``approach.carry=walk``; they must have been computed (``weave run --until
annotate --set ...``): there is no fallback.
"""

from __future__ import annotations

import logging
from pathlib import Path

from pipeline import store as store_api
from pipeline.dag import DagError, parse_set
from pipeline.plan import build_plan, default_dag_path

log = logging.getLogger(__name__)

__all__ = ["annotate_artifacts"]


def annotate_artifacts(overrides: list[str] | None = None) -> dict:
    if overrides:
        try:
            plan = build_plan(default_dag_path(), overrides=parse_set(overrides))
        except DagError as e:
            raise SystemExit(f"--references: {e}") from None
        keys = plan.stage("annotate").keys
        found = {u: plan.store.open("annotate", u, k) for u, k in keys.items() if plan.store.exists("annotate", u, k)}
        if not found:
            raise SystemExit(f"no annotate artifacts for {' '.join(overrides)}: run "
                             f"`weave run --until annotate --set {' --set '.join(overrides)}` first")
        return found
    arts = store_api.open_all("annotate")
    if arts:
        return arts
    plan = build_plan(default_dag_path())
    st = plan.store
    root = Path(st.path("annotate", "x", "y")).parent.parent
    found = {}
    for unit_dir in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
        mans = sorted(unit_dir.glob("*/manifest.json"), key=lambda p: p.stat().st_mtime)
        if mans:
            found[unit_dir.name] = st.open("annotate", unit_dir.name, mans[-1].parent.name)
    if not found:
        raise SystemExit("no annotate artifacts in the store: run `make run` first")
    log.warning("annotate artifacts are not current for this code; using the newest stored ones (%d units)", len(found))
    return found
