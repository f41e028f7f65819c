"""Running observation statistics against numpy."""

from __future__ import annotations

import numpy as np
import torch

from policies.normalizer import GroupNormalizer, RunningNormalizer


def test_running_stats_match_numpy():
    rng = np.random.default_rng(0)
    batches = [rng.normal(3.0, 2.0, size=(n, 4)) * np.array([1, 10, 0.1, 1]) for n in (7, 50, 1, 300)]
    norm = RunningNormalizer(4)
    for b in batches:
        norm.update(torch.as_tensor(b, dtype=torch.float32))
    allx = np.concatenate(batches).astype(np.float32).astype(np.float64)
    np.testing.assert_allclose(norm.mean.numpy(), allx.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(norm.var.numpy(), allx.var(0), rtol=1e-5)
    assert norm.count.item() == len(allx)
    x = torch.as_tensor(batches[1], dtype=torch.float32)
    expected = (batches[1] - allx.mean(0)) / (np.sqrt(allx.var(0)) + norm.eps)
    np.testing.assert_allclose(norm(x).numpy(), expected, rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(norm.denormalize(norm(x)), x, rtol=1e-4, atol=1e-4)


def test_group_normalizer_state_dict_and_clip():
    g = GroupNormalizer({"a": 2, "b": 3}, clip=5.0)
    g.update({"a": torch.randn(100, 2), "b": torch.randn(100, 3) + 10})
    out = g({"a": torch.full((1, 2), 1e3), "b": torch.full((1, 3), 10.0)})
    assert out["a"].max().item() == 5.0
    h = GroupNormalizer({"a": 2, "b": 3}, clip=5.0)
    h.load_state_dict(g.state_dict())
    torch.testing.assert_close(h.norms["b"].mean, g.norms["b"].mean)
    off = GroupNormalizer({"a": 2}, enabled=False)
    off.update({"a": torch.randn(10, 2) + 5})
    x = torch.randn(3, 2)
    torch.testing.assert_close(off({"a": x})["a"], x)
