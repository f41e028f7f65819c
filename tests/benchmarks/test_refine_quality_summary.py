"""``benchmarks/refine_quality.py --all``: the per-object summary (an object holds when every clip holds)."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def rq(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))
    return importlib.import_module("refine_quality")


def _clip(obj: str, hold: float, qfc: float, pen: float, tip: float = 3.0) -> dict:
    return {"object": obj, "hold_rate": hold, "qfc_positive_frac": qfc, "retarget_penetration_frac": pen,
            "tip_dist_mean_mm": tip}


def test_an_object_holds_only_when_every_clip_holds(rq):
    res = {"a0": _clip("box", 0.9, 0.95, 0.01), "a1": _clip("box", 0.8, 1.0, 0.0),
           "b0": _clip("lamp", 0.95, 0.2, 0.0), "b1": _clip("lamp", 0.79, 0.3, 0.06, tip=9.0),
           "c0": _clip("chair", 0.0, 0.0, 0.47)}
    out = rq.summary(res)
    assert out["objects"] == 3 and out["objects_holding"] == 1  # box: 0.9 and 0.8 (>= 0.8) holds
    assert out["per_object"]["box"]["holds"] and not out["per_object"]["lamp"]["holds"]
    assert out["per_object"]["lamp"]["min_hold_rate"] == 0.79 and out["per_object"]["lamp"]["clips"] == 2
    assert out["per_object"]["lamp"]["max_tip_dist_mean_mm"] == 9.0
    assert out["min_hold_rate"] == 0.0 and out["min_qfc_positive_frac"] == 0.0
    assert out["max_retarget_penetration_frac"] == 0.47 and out["clips"] is res
