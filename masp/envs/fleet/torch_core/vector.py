"""The batched face on torch tensors: ``TorchFleetVectorEnv``, ``FleetVectorEnv``'s episodes (the same seeding,
auto-reset, partial resets and infos) with the state, the step and the observations on one torch device.

>>> from masp.envs.fleet.torch_core import TorchFleetVectorEnv
>>> envs = TorchFleetVectorEnv(task="fleet_n4", num_envs=8, device="cpu")
>>> observations, _ = envs.reset(seed=0)  # copy b plays what vector_env(...).reset(seed=0)'s copy b plays
>>> observations["observation"].dtype, observations["action_mask"].shape
(torch.float32, torch.Size([8, 4, 12]))
>>> observations, rewards, terminations, truncations, infos = envs.step(observations["action_mask"].argmax(-1))
>>> rewards.dtype, terminations.shape
(torch.float64, torch.Size([8, 4]))

Observations, masks, rewards and dones are tensors on the device; ``infos["ended"]`` (numpy indices) and the
episode records are on the CPU, as the numpy face's. It plays the grid's fleets (a road network is the numpy
core's alone). Demand is drawn on the CPU from each copy's numpy generator at its reset, so both faces play the
same episodes; on the CPU their observations, rewards and dones are equal (``tests/test_fleet_torch_core.py``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from ...shuttle.tasks import on_network
from ..vector import FleetVectorEnv
from . import dynamics, observation
from .state import TorchFleetState


def checked_device(device: Any) -> torch.device:
    """``device`` as a torch device that exists here; a one-line error otherwise."""
    try:
        device = torch.device(device)
    except (RuntimeError, TypeError) as error:
        raise ValueError(f"device must be a torch device such as 'cpu' or 'cuda', got {device!r}") from error
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device is {str(device)!r}, but torch sees no CUDA device here (use device='cpu')")
    return device


class TorchFleetVectorEnv(FleetVectorEnv):
    """``num_envs`` copies of the grid fleet that ``core_config(task, **options)`` describes, on ``device``."""

    _dynamics = dynamics
    _observation = observation

    def __init__(
        self, task: str | None = None, num_envs: int = 1, device: Any = "cpu", autoreset: bool = True, **options: Any
    ) -> None:
        self.device = checked_device(device)
        for name in ("network", "start_nodes", "others_observed", "node_demand"):
            if options.get(name) is not None:
                raise ValueError(f"{name}: the torch core plays the grid's fleets (a road network: vector_env)")
        if on_network(task):
            raise ValueError(f"task {task!r} drives on a road network: the torch core plays the grid's fleets")
        super().__init__(task=task, num_envs=num_envs, autoreset=autoreset, **options)
        self._next_position = torch.tensor(self._motion.next_position, dtype=torch.int64, device=self.device)

    def _new_state(self, config, copies: int, places) -> TorchFleetState:
        return TorchFleetState(config, copies, self.device)

    def _advance(self, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        state = self._state
        return dynamics.step(state, self.config, self._next_position, dynamics.aimed(state, actions))

    def _finished_rows(self, ended: np.ndarray) -> tuple[Any, np.ndarray]:
        return self._state.finished_rows(torch.as_tensor(ended, device=self.device)), np.arange(len(ended))

    @staticmethod
    def _mask(targets: torch.Tensor) -> torch.Tensor:
        return (targets >= 0).to(torch.int8)

    @staticmethod
    def _indices(mask: torch.Tensor) -> np.ndarray:
        return mask.nonzero()[:, 0].cpu().numpy()

    @staticmethod
    def _copied(value: torch.Tensor) -> torch.Tensor:
        return value.clone()

    def _per_vehicle(self, value: torch.Tensor) -> torch.Tensor:
        return value[:, None].repeat(1, self.config.n_shuttles)

    def _checked(self, actions: Any) -> torch.Tensor:
        """``actions`` [B, N] as int64 on the device: a tensor (checked on its device) or anything numpy reads."""
        if not isinstance(actions, torch.Tensor):
            return torch.as_tensor(super()._checked(actions), device=self.device)
        shape, n = (self.num_envs, self.config.n_shuttles), self.config.n_actions
        integral = not (actions.is_floating_point() or actions.is_complex() or actions.dtype == torch.bool)
        if tuple(actions.shape) != shape or not integral:
            got = f"{actions.dtype} of shape {tuple(actions.shape)}"
            raise ValueError(f"actions must be integers of shape {shape}, got {got}")
        actions = actions.to(self.device, torch.int64)
        low, high = int(actions.min()), int(actions.max())
        if low < 0 or high >= n:
            raise ValueError(f"actions must be in [0, {n}), got values from {low} to {high}")
        return actions
