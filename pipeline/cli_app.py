"""The ``weave`` Typer app and what its command modules share: console, options, one-line messages."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape

from .cli_errors import OneLineErrorsGroup, fail
from .plan import default_dag_path

app = typer.Typer(add_completion=False, no_args_is_help=True, cls=OneLineErrorsGroup,
                  pretty_exceptions_enable=False, help="Weave: HOI clips to G1 loco-manipulation skills.")
console = Console(stderr=True, width=None if sys.stderr.isatty() else 140)
out = Console()

DagOpt = Annotated[Path | None, typer.Option("--dag", help="DAG file (default: $WEAVE_DAG or the project's dag.yaml)")]
ProfileOpt = Annotated[str | None, typer.Option("--profile", help="profile from dag.yaml")]
SetOpt = Annotated[list[str] | None, typer.Option("--set", help="override: stage.param=value (repeatable)")]


def dag_path(dag: Path | None) -> Path:
    """The DAG file to use, absolute (``--dag``, else $WEAVE_DAG or the project's dag.yaml)."""
    return (dag or default_dag_path()).resolve()


def fail_usage(msg: str, code: int = 2) -> None:
    """Exit with one line on stderr (code 2: usage or configuration)."""
    fail(msg, code)


def line(msg: str) -> None:
    """One unwrapped line on stderr (messages may hold brackets: no markup)."""
    console.print(escape(msg), soft_wrap=True, highlight=False)
