"""ONNX export of the deterministic actor with baked-in normalisation: parity and metadata."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from policies import ActorCritic, ActorCriticConfig, NetworkConfig
from policies.export import export_actor_onnx


@pytest.mark.parametrize(("kind", "dynamo"), [("simbav2", True), ("mlp", False)])
def test_onnx_matches_torch_actor(tmp_path, kind, dynamo):
    torch.manual_seed(0)
    groups = {"joint_pos": 6, "ref": 4}
    net = NetworkConfig(kind, hidden=32, blocks=2, latent=16)
    model = ActorCritic(groups, {"priv": 3}, 5, ActorCriticConfig(actor=net, critic=net))
    model.update_normalizers({"joint_pos": torch.randn(200, 6) * 3 + 1, "ref": torch.randn(200, 4) * 0.1 - 2},
                             {"priv": torch.randn(200, 3)})
    with torch.no_grad():
        model.actor.head.mean.weight.mul_(100)  # make the output non-trivial
    meta = {"joint_order": ["a", "b", "c", "d", "e"], "action_scale": [0.25] * 5,
            "pd_gains": {"kp": [40.0] * 5, "kd": [1.0] * 5},
            "observation_layout": "joint_pos(6), ref(4)"}
    path = export_actor_onnx(model, tmp_path / "actor.onnx", meta, dynamo=dynamo)

    obs = {"joint_pos": torch.randn(7, 6) * 3 + 1, "ref": torch.randn(7, 4) * 0.1 - 2}
    with torch.no_grad():
        expected = model.act_deterministic(obs).numpy()
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    assert [i.name for i in sess.get_inputs()] == ["joint_pos", "ref"]
    (got,) = sess.run(["actions"], {k: v.numpy() for k, v in obs.items()})
    np.testing.assert_allclose(got, expected, atol=1e-4, rtol=0)
    assert np.abs(expected).max() > 1e-2

    props = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    assert json.loads(props["pd_gains"])["kp"] == [40.0] * 5
    assert json.loads(props["joint_order"]) == meta["joint_order"]
    assert props["observation_layout"] == meta["observation_layout"]
    assert json.loads(props["actor_obs_groups"]) == groups


def test_export_writes_nothing_to_the_console(tmp_path):
    """The exporter's own warnings and log lines reach this project's logger at DEBUG, not the console (a fresh
    process: torch says some of them only on its first export)."""
    code = textwrap.dedent(f"""
        import logging, sys
        from policies import ActorCritic
        from policies.export import export_actor_onnx
        records = []
        class Keep(logging.Handler):
            def emit(self, r): records.append(r)
        logging.getLogger("policies.export").addHandler(Keep())
        logging.getLogger("policies.export").setLevel(logging.DEBUG)
        logging.getLogger("policies.export").propagate = False
        export_actor_onnx(ActorCritic({{"a": 5, "b": 3}}, {{"c": 4}}, 2), {str(tmp_path / "a.onnx")!r})
        print(sum(r.levelno == logging.DEBUG and "torch.onnx" in r.getMessage() for r in records))
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and res.stderr == "", res.stderr[-2000:]
    assert int(res.stdout.strip()) > 0  # the messages were there, routed to DEBUG
