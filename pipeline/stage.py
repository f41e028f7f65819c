"""The stage contract (docs/architecture.md).

A stage is a module exposing::

    class Params(pydantic.BaseModel): ...            # extra="forbid"
    def run(inputs: Inputs, params: Params, out: ArtifactWriter) -> Metrics

and, for per-unit stages whose units are not one-to-one with their first
input's units, ``def units(params, upstream) -> list[UnitPlan]``. Source
stages (no inputs, e.g. ``load``) must define ``units``. A stage may also set
``HEADLINE = ("metric", ...)``: the metrics the CLI summary shows.

The pipeline reaches stages only through this contract and the module names
in dag.yaml; it knows nothing of what they compute.
"""

from __future__ import annotations

import hashlib
import importlib
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import ModuleType
from typing import TYPE_CHECKING, Any, Protocol

from pydantic import BaseModel, ConfigDict

if TYPE_CHECKING:
    from .artifacts import Artifact, ArtifactWriter

__all__ = [
    "UNIT_NAME_RE",
    "Metrics",
    "UnitPlan",
    "Inputs",
    "StageParams",
    "StageModule",
    "StageError",
    "UnitRejected",
    "check_unit_name",
    "placeholder_name",
    "load_stage_module",
]

UNIT_NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")
Metrics = dict[str, float | int | str | bool | None]


class StageError(RuntimeError):
    """A stage failed on one unit; the message names the unit/file and the problem."""


class UnitRejected(StageError):
    """A quality gate rejected this unit: an expected outcome, not a failure.

    The unit gets no artifact and its downstream units are dropped; the run
    lists it as rejected (with this message) but does not fail because of it.
    """


class StageParams(BaseModel):
    """Base class for stage params: unknown keys and non-finite numbers (NaN, ±inf, ``1e400``) are errors."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def check_unit_name(name: str) -> str:
    """Unit names become path parts: only ``[A-Za-z0-9_.-]``, not ``.``/``..``."""
    if not UNIT_NAME_RE.match(name) or name in (".", ".."):
        raise StageError(f"unit name {name!r} is not allowed (only [A-Za-z0-9_.-])")
    return name


def placeholder_name(source: str) -> str:
    """A unit name for an input rejected at planning, derived from what was rejected (e.g. its path).

    Distinct inputs get distinct names (``rejected-`` and 12 hex digits of a
    sha256), so one bad file never hides another in the failure list.
    """
    return "rejected-" + hashlib.sha256(source.encode("utf-8", "surrogateescape")).hexdigest()[:12]


@dataclass(frozen=True)
class UnitPlan:
    """One unit of a stage, as planned before anything runs.

    Attributes:
        name: unit name (a path part of the artifact).
        clip: the captured clip this unit derives from (``--clips`` filters on it).
        inputs: ``{upstream stage: [unit names]}`` this unit consumes.
        meta: JSON-able facts for the stage (e.g. a source path); not hashed.
        key_extra: JSON-able content that is not an artifact but changes the
            output (e.g. a source file's digest, an azimuth index); hashed.
        error: set when the unit is rejected at planning (bad id, unreadable
            file); the unit then fails without running.
    """

    name: str
    clip: str
    inputs: Mapping[str, Sequence[str]] = field(default_factory=dict)
    meta: Mapping[str, Any] = field(default_factory=dict)
    key_extra: Mapping[str, Any] = field(default_factory=dict)
    error: str | None = None


class Inputs:
    """What a stage's ``run`` receives about its inputs.

    ``inputs.one("load")`` is the single upstream artifact of a per-unit stage;
    ``inputs.all("retarget")`` maps unit name to artifact for whole-dataset stages.
    """

    def __init__(self, unit: UnitPlan, artifacts: Mapping[str, Mapping[str, Artifact]]):
        self.unit = unit
        self._artifacts = artifacts

    @property
    def stages(self) -> list[str]:
        return list(self._artifacts)

    def all(self, stage: str) -> dict[str, Artifact]:
        if stage not in self._artifacts:
            raise KeyError(f"stage '{stage}' is not an input here (inputs: {self.stages})")
        return dict(self._artifacts[stage])

    def one(self, stage: str) -> Artifact:
        arts = self.all(stage)
        if len(arts) != 1:
            raise KeyError(f"expected one '{stage}' input for unit '{self.unit.name}', got {len(arts)}")
        return next(iter(arts.values()))


class StageModule(Protocol):
    Params: type[StageParams]

    def run(self, inputs: Inputs, params: Any, out: ArtifactWriter) -> Metrics: ...


UnitsFn = Callable[[Any, Mapping[str, Sequence[UnitPlan]]], list[UnitPlan]]


def load_stage_module(module: str) -> ModuleType:
    """Import a stage module and check it honours the contract."""
    try:
        mod = importlib.import_module(module)
    except ImportError as e:
        raise StageError(f"stage module '{module}' cannot be imported: {e}") from e
    params = getattr(mod, "Params", None)
    if not (isinstance(params, type) and issubclass(params, BaseModel)):
        raise StageError(f"stage module '{module}' has no pydantic `Params` class")
    if params.model_config.get("extra") != "forbid":
        raise StageError(f"stage module '{module}': Params must forbid unknown keys (extra='forbid')")
    if not callable(getattr(mod, "run", None)):
        raise StageError(f"stage module '{module}' has no `run(inputs, params, out)` function")
    return mod
