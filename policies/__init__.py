"""Learning: networks, PPO with an asymmetric actor-critic, optimisers, checkpoints.

Knows nothing of MuJoCo: consumes and returns tensors.
"""
