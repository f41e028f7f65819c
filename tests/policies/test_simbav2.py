"""SimBaV2 structure: hyperspherical embedder and blocks, scaler inits, weight renormalisation."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from policies.networks.simbav2 import HyperDense, HyperEmbedder, HyperLERPBlock, SimBaV2Trunk


def test_embedder_appends_shift_and_is_unit_norm():
    torch.manual_seed(0)
    emb = HyperEmbedder(in_dim=7, hidden=64, shift=3.0)
    assert emb.w.weight.shape == (64, 8)
    x = torch.randn(11, 7) * 5
    manual = torch.cat([x, torch.full((11, 1), 3.0)], -1)
    manual = F.normalize(manual, dim=-1)
    manual = F.normalize(emb.scaler.effective() * (manual @ emb.w.weight.T), dim=-1)
    y = emb(x)
    torch.testing.assert_close(y, manual)
    torch.testing.assert_close(y.norm(dim=-1), torch.ones(11))


def test_scaler_inits():
    h, blocks = 64, 3
    emb = HyperEmbedder(5, h)
    s = math.sqrt(2 / h)
    torch.testing.assert_close(emb.scaler.effective(), torch.full((h,), s))
    torch.testing.assert_close(emb.scaler.scaler.detach(), torch.full((h,), s))  # stored as scale * 1
    block = HyperLERPBlock(h, num_blocks=blocks, expansion=4)
    torch.testing.assert_close(block.alpha.effective(), torch.full((h,), 1 / (blocks + 1)))
    torch.testing.assert_close(block.alpha.scaler.detach(), torch.full((h,), 1 / math.sqrt(h)))
    torch.testing.assert_close(block.mlp.scaler.effective(), torch.full((4 * h,), s / 2))
    assert block.mlp.w1.weight.shape == (4 * h, h) and block.mlp.w2.weight.shape == (h, 4 * h)


def test_block_output_unit_norm_and_lerp_formula():
    torch.manual_seed(1)
    h = 32
    block = HyperLERPBlock(h, num_blocks=2)
    x = F.normalize(torch.randn(9, h), dim=-1)
    y = block(x)
    torch.testing.assert_close(y.norm(dim=-1), torch.ones(9))
    m = block.mlp
    inner = F.normalize(m.w2(F.relu(m.scaler(m.w1(x))) + 1e-8), dim=-1)
    torch.testing.assert_close(y, F.normalize(x + block.alpha.effective() * (inner - x), dim=-1))


def test_hyperdense_orthogonal_unit_rows_no_bias():
    d = HyperDense(16, 8)
    assert d.bias is None
    torch.testing.assert_close(d.weight @ d.weight.T, torch.eye(8), atol=1e-5, rtol=0)


def test_rows_unit_norm_after_optimizer_step_and_renormalize():
    torch.manual_seed(2)
    trunk = SimBaV2Trunk(in_dim=6, hidden=32, blocks=2)
    dense = [m for m in trunk.modules() if isinstance(m, HyperDense)]
    assert len(dense) == 5  # embedder + 2 x (W1, W2)
    hidden = [p for n, p in trunk.named_parameters() if "blocks" in n and p.ndim == 2]
    rest = [p for n, p in trunk.named_parameters() if not ("blocks" in n and p.ndim == 2)]
    opts = [torch.optim.Muon(hidden, lr=0.05), torch.optim.AdamW(rest, lr=0.05)]
    loss = (trunk(torch.randn(20, 6)) * torch.randn(20, 32)).sum()
    loss.backward()
    for o in opts:
        o.step()
    norms = torch.cat([m.weight.norm(dim=1) for m in dense])
    assert (norms - 1).abs().max() > 1e-3  # the step moved them off the sphere
    trunk.renormalize_()
    for m in dense:
        torch.testing.assert_close(m.weight.norm(dim=1), torch.ones(m.weight.shape[0]))
