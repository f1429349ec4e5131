"""The networks and the value normaliser: a shared actor (masked logits), a centralized critic, both
orthogonally initialised MLPs, and the running statistics the critic's targets are normalised with."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

# A logit this low gives an action probability of exactly 0 in float32 while staying finite, so the
# entropy term p * log p is 0 * (finite) = 0 instead of NaN.
MASKED_LOGIT = -1e9


def _mlp(in_dim: int, hidden: Sequence[int], out_dim: int, activation: str, out_gain: float) -> nn.Sequential:
    """Orthogonally initialised MLP: gain sqrt(2) (ReLU) or 5/3 (tanh) on hidden layers, zero biases."""
    act_cls = nn.ReLU if activation == "relu" else nn.Tanh
    hidden_gain = nn.init.calculate_gain(activation)
    layers, width = [], in_dim
    for h in hidden:
        layers += [_orthogonal(nn.Linear(width, h), hidden_gain), act_cls()]
        width = h
    layers.append(_orthogonal(nn.Linear(width, out_dim), out_gain))
    return nn.Sequential(*layers)


def _orthogonal(layer: nn.Linear, gain: float) -> nn.Linear:
    nn.init.orthogonal_(layer.weight, gain)
    nn.init.zeros_(layer.bias)
    return layer


class Actor(nn.Module):
    """Shared policy: per-agent input -> masked action logits. A small output gain (0.01) starts the
    policy near uniform, which the paper's code also does."""

    def __init__(self, in_dim: int, n_actions: int, hidden: Sequence[int], activation: str):
        super().__init__()
        self.net = _mlp(in_dim, hidden, n_actions, activation, out_gain=0.01)

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        return self.net(x).masked_fill(~mask, MASKED_LOGIT)


class Critic(nn.Module):
    """Centralized value function: critic input -> one (normalised) value per agent."""

    def __init__(self, in_dim: int, hidden: Sequence[int], activation: str):
        super().__init__()
        self.net = _mlp(in_dim, hidden, 1, activation, out_gain=1.0)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).squeeze(-1)


class ValueNormalizer:
    """Running mean and variance of value targets (all returns seen so far, exact parallel update).

    The critic regresses normalised returns, so its output scale stays near 1 whatever the reward scale;
    ``denormalize`` turns its outputs back into returns for GAE and bootstrapping. Disabled, it is the
    identity.
    """

    def __init__(self, enabled: bool = True, eps: float = 1e-8):
        self.enabled = enabled
        self.eps = eps
        self.mean = 0.0
        self.var = 1.0
        self.count = 0

    def update(self, x: torch.Tensor) -> None:
        if not self.enabled:
            return
        x = x.detach().double().reshape(-1)
        n, batch_mean, batch_var = x.numel(), x.mean().item(), x.var(unbiased=False).item()
        total = self.count + n
        delta = batch_mean - self.mean
        # Chan et al.'s pairwise combination of (count, mean, M2); exact for any batch split.
        m2 = self.var * self.count + batch_var * n + delta * delta * self.count * n / total
        self.mean += delta * n / total
        self.var = m2 / total
        self.count = total

    @property
    def std(self) -> float:
        return math.sqrt(self.var + self.eps)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std if self.enabled else x

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.std + self.mean if self.enabled else x

    def state_dict(self) -> dict:
        return {"mean": self.mean, "var": self.var, "count": self.count}

    def load_state_dict(self, state: dict) -> None:
        self.mean, self.var, self.count = state["mean"], state["var"], state["count"]
