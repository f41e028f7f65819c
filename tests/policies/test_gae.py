"""GAE against a hand-computed example with a termination and a time-out bootstrap."""

from __future__ import annotations

import torch

from policies.gae import compute_gae


def test_gae_hand_computed():
    g = lam = 0.5
    # env 0: terminated at t=1; env 1: truncated at t=0 (final-state value 4.0)
    rewards = torch.tensor([[1.0, 0.0], [1.0, 2.0], [1.0, 0.0]])
    values = torch.tensor([[0.5, 1.0], [0.5, 1.0], [0.5, 1.0]])
    terminated = torch.tensor([[False, False], [True, False], [False, False]])
    truncated = torch.tensor([[False, True], [False, False], [False, False]])
    final_values = torch.tensor([[0.0, 4.0], [0.0, 0.0], [0.0, 0.0]])
    last_values = torch.tensor([2.0, 0.0])
    adv, ret = compute_gae(rewards, values, terminated, truncated, last_values, final_values, g, lam)
    # env 0: d2 = 1 + .5*2 - .5 = 1.5; d1 = 1 - .5 = .5 (terminal); d0 = 1 + .25 - .5 = .75, A0 = .75 + .25*.5
    # env 1: d2 = -1; d1 = 2 + .5 - 1 = 1.5, A1 = 1.5 - .25; d0 = 0 + .5*4 - 1 = 1 (bootstrap, trace cut)
    expected = torch.tensor([[0.875, 1.0], [0.5, 1.25], [1.5, -1.0]])
    torch.testing.assert_close(adv, expected)
    torch.testing.assert_close(ret, expected + values)


def test_gae_lambda_one_no_dones_is_discounted_return():
    T, N, g = 5, 3, 0.9
    r = torch.rand(T, N)
    v = torch.rand(T, N)
    last = torch.rand(N)
    f = torch.zeros(T, N, dtype=torch.bool)
    _, ret = compute_gae(r, v, f, f, last, torch.zeros(T, N), g, 1.0)
    expected = last.clone()
    for t in reversed(range(T)):
        expected = r[t] + g * expected
    torch.testing.assert_close(ret[0], expected)
