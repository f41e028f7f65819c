"""Process-wide defaults for Prefect, set before Prefect is imported.

``PREFECT_HOME`` defaults to ``<dag folder>/.prefect`` (not the user's home),
analytics are off, and results are not persisted by Prefect: the project's
artifact store owns every result.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

__all__ = ["configure_prefect_env", "configure_logging"]


def configure_prefect_env(root_dir: Path, verbose: bool = False) -> None:
    env = {
        "PREFECT_HOME": str(Path(root_dir) / ".prefect"),
        "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
        "DO_NOT_TRACK": "1",
        "PREFECT_RESULTS_PERSIST_BY_DEFAULT": "false",
        "PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS": "120",
        "PREFECT_SERVER_UI_SHOW_PROMOTIONAL_CONTENT": "false",
        "PREFECT_LOGGING_LEVEL": "INFO" if verbose else "WARNING",
    }
    for k, v in env.items():
        os.environ.setdefault(k, v)


def configure_logging(verbose: bool = False) -> None:
    from rich.logging import RichHandler

    logging.basicConfig(
        level=logging.INFO if verbose else logging.WARNING,
        format="%(message)s",
        datefmt="[%X]",
        handlers=[RichHandler(rich_tracebacks=True, show_path=False)],
        force=True,
    )
    for noisy in ("distributed", "prefect", "httpx"):
        logging.getLogger(noisy).setLevel(logging.INFO if verbose else logging.WARNING)
