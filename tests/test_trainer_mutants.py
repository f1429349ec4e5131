"""MAPPO's advantage standardisation on hand-worked tensors (docs/mutation.md); tests/test_ppo_loss.py covers the
losses and GAE."""

from __future__ import annotations

import math

import pytest
import torch

from masp.algos.mappo.trainer import standardize_advantages


def test_advantages_get_zero_mean_and_unit_standard_deviation():
    # mean 2.5, sample standard deviation sqrt(5/3)
    out = standardize_advantages(torch.tensor([1.0, 2.0, 3.0, 4.0]))
    scale = math.sqrt(5 / 3)
    assert out.tolist() == pytest.approx([-1.5 / scale, -0.5 / scale, 0.5 / scale, 1.5 / scale], rel=1e-6)


def test_equal_advantages_standardise_to_zero_not_to_nan():
    out = standardize_advantages(torch.full((3, 2), 7.0))
    assert torch.equal(out, torch.zeros(3, 2))


def test_a_tiny_spread_is_scaled_by_it_and_the_guard_alone():
    out = standardize_advantages(torch.tensor([0.0, 2e-8]))  # std 1.414e-8, guard 1e-8
    assert out.tolist() == pytest.approx([-1e-8 / (math.sqrt(2) * 1e-8 + 1e-8), 1e-8 / (math.sqrt(2) * 1e-8 + 1e-8)])


def test_the_huber_value_loss_takes_its_delta_and_the_larger_loss_per_sample():
    from masp.algos.mappo.trainer import value_loss

    new, old = torch.tensor([2.0, 2.0]), torch.tensor([0.0, 0.0])
    targets = torch.tensor([1.0, 3.0])
    # delta 0.5, clip 0.5 (clipped values 0.5): sample 1: the new value's error 1 -> 0.5 * (1 - 0.25) = 0.375
    # beats the clipped 0.125; sample 2: the clipped error 2.5 -> 0.5 * (2.5 - 0.25) = 1.125 beats 0.375
    assert value_loss(new, old, targets, 0.5, 0.5).item() == pytest.approx((0.375 + 1.125) / 2)
    assert value_loss(new[:1], old[:1], targets[:1], 0.5, 0.5).item() == pytest.approx(0.375)
