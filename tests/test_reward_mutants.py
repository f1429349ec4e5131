"""The paper's speed bonus at its boundaries (docs/mutation.md): nothing without a wait, the full rate
from the first step of one."""

from __future__ import annotations

import pytest

from masp.envs.shuttle.reward import DROPOFF_BASE, PICKUP_BASE, speed_bonus


def test_no_bonus_without_elapsed_time():
    assert speed_bonus(0, 7.0, PICKUP_BASE) == 0.0
    assert speed_bonus(-2, 7.0, PICKUP_BASE) == 0.0


def test_the_bonus_falls_with_the_time_taken_from_the_first_step():
    assert speed_bonus(1, 7.0, PICKUP_BASE) == pytest.approx(PICKUP_BASE * (2 - 1 / 7))
    assert speed_bonus(5, 10.0, DROPOFF_BASE) == pytest.approx(DROPOFF_BASE * 1.5)
    assert speed_bonus(25, 10.0, DROPOFF_BASE) == 0.0  # past twice the allowance: no bonus, never a charge
