"""The TorchRL face of the batched core: ``TorchRLFleetEnv``, a TorchRL ``EnvBase`` over ``FleetVectorEnv``
(``shuttle_v0.torchrl_env``). Needs the ``torchrl`` extra (``pip install "masp[torchrl]"``).

>>> from masp.envs import shuttle_v0
>>> env = shuttle_v0.torchrl_env(task="fleet_n4", num_envs=8)
>>> td = env.reset()
>>> td["agents", "observation"].shape, td["agents", "action_mask"].shape, td["state"].shape
(torch.Size([8, 4, 69]), torch.Size([8, 4, 12]), torch.Size([8, 129]))
>>> td = env.rand_step(td)
>>> td["next", "agents", "reward"].shape, td["next", "done"].shape
(torch.Size([8, 4, 1]), torch.Size([8, 1]))

The keys are those of TorchRL's multi-agent envs (VMAS, BenchMARL): batch size [B]; the vehicles form one group,
``"agents"``, with batch size [B, N]: ``("agents", "observation")`` [B, N, F] float32, ``("agents",
"action_mask")`` [B, N, A] bool, ``("agents", "action")`` [B, N] integers (categorical, no one-hot),
``("agents", "reward")`` [B, N, 1] float32, ``("agents", "done" | "terminated" | "truncated")`` [B, N, 1] bool,
and at the root ``"done" | "terminated" | "truncated"`` [B, 1] bool and ``"state"`` [B, state_size] float32
(``FleetVectorEnv.state()``, for a centralized critic). ``done`` is ``terminated`` (every request served) or
``truncated`` (out of time); a copy's vehicles end together.

With ``backend="torch"`` the core itself runs on ``device`` (``masp.envs.fleet.torch_core``: the same episodes,
equal on the CPU), so that on a GPU a step sends the CPU only what it decides on there (how many copies ended,
how wide the waiting lists are).

The core runs without auto-reset: the step that ends a copy returns its final observation, and TorchRL's
``reset`` with a partial ``"_reset"`` mask (at the root or in the group; the collectors pass both) restarts only
the copies named, drawing each one's next demand from its own generator, the others keeping their episodes.
``set_seed(s)`` makes copy b's generator ``default_rng(s + b)`` at the next reset (of the copies it restarts), as
``vector_env(...).reset(seed=s)`` does, so that the TorchRL face and the numpy face play the same episodes. With
the default ``backend="numpy"`` the core's arrays stay on the CPU: ``device`` is where the tensors are put (one
copy each way per step).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from masp.core import validation

from .fleet.torch_core.vector import TorchFleetVectorEnv, checked_device
from .fleet.vector import FleetVectorEnv

BACKENDS = ("numpy", "torch")  # the core the env steps: numpy on the CPU, or torch tensors on ``device``
GROUP = "agents"  # the group key of TorchRL's multi-agent envs (VMAS, BenchMARL)
_DONE_KEYS = ("done", "terminated", "truncated")


class TorchRLFleetEnv(EnvBase):
    """``num_envs`` copies of ``task``'s stop-action fleet (``FleetVectorEnv``'s ``task``, ``network`` and
    options) as a TorchRL env of batch size [num_envs] on ``device``."""

    def __init__(
        self, task: str | None = None, num_envs: int = 1, device: Any = "cpu", backend: str = "numpy", **options: Any
    ) -> None:
        device = checked_device(device)
        validation.choice("backend", backend, BACKENDS)
        if backend == "torch":
            core = TorchFleetVectorEnv(task=task, num_envs=num_envs, device=device, autoreset=False, **options)
        else:  # checks every option
            core = FleetVectorEnv(task=task, num_envs=num_envs, autoreset=False, **options)
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.core, self.backend = core, backend
        self.n_agents = core.config.n_shuttles
        self._seed: int | None = None  # set_seed's seed, used by the next reset
        self._make_specs()

    def _make_specs(self) -> None:
        b, n, device = self.core.num_envs, self.n_agents, self.device
        features = self.core.single_observation_space["observation"].shape[-1]
        actions = self.core.single_action_space.n
        states = self.core.state_space.shape[-1]
        group = (b, n)

        def dones(shape: tuple[int, ...]) -> dict[str, Categorical]:
            return {key: Categorical(2, (*shape, 1), device=device, dtype=torch.bool) for key in _DONE_KEYS}

        self.full_observation_spec = Composite(
            {
                GROUP: Composite(
                    observation=Unbounded((*group, features), device=device, dtype=torch.float32),
                    action_mask=Binary(actions, (*group, actions), device=device, dtype=torch.bool),
                    shape=group,
                ),
                "state": Unbounded((b, states), device=device, dtype=torch.float32),
            },
            shape=(b,),
        )
        self.full_action_spec = Composite(
            {GROUP: Composite(action=Categorical(actions, group, device=device, dtype=torch.int64), shape=group)},
            shape=(b,),
        )
        self.full_reward_spec = Composite(
            {GROUP: Composite(reward=Unbounded((*group, 1), device=device, dtype=torch.float32), shape=group)},
            shape=(b,),
        )
        self.full_done_spec = Composite({**dones((b,)), GROUP: Composite(dones(group), shape=group)}, shape=(b,))

    # -- TorchRL's hooks -------------------------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> None:
        validation.seed("seed", seed, optional=True)
        self._seed = seed

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        copies = self._copies_to_reset(tensordict)
        seed, self._seed = self._seed, None
        if copies is None:
            observations, _ = self.core.reset(seed=seed)
        else:
            observations, _ = self.core.reset(seed=seed, copies=copies)
        false = np.zeros((self.core.num_envs, self.n_agents), bool)  # no copy is done after its reset
        return self._tensordict(observations, None, false, false)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = tensordict.get((GROUP, "action"))
        if self.backend == "numpy":
            actions = actions.numpy(force=True)
        observations, rewards, terminated, truncated, _ = self.core.step(actions)
        return self._tensordict(observations, rewards, terminated, truncated)

    # -- internals ---------------------------------------------------------------------------------------
    def _copies_to_reset(self, tensordict: TensorDictBase | None) -> np.ndarray | None:
        """[B] the copies a partial ``"_reset"`` names (at the root or in the group), None for every copy."""
        if tensordict is None:
            return None
        masks = [tensordict.get(key, None) for key in ("_reset", (GROUP, "_reset"))]
        masks = [mask.reshape(self.core.num_envs, -1).any(-1) for mask in masks if mask is not None]
        if not masks:
            return None
        copies = torch.stack(masks).any(0).numpy(force=True)
        return None if copies.all() else copies  # a numpy mask: both cores' reset(copies=...) read it

    def _tensordict(self, observations: dict, rewards: Any, terminated: Any, truncated: Any) -> TensorDict:
        """The step's (or with ``rewards`` None the reset's) outputs: the core's [B, N] arrays (numpy, or tensors
        of the torch core) as tensors on the device."""
        b, n, device = self.core.num_envs, self.n_agents, self.device
        terminated, truncated = torch.as_tensor(terminated)[..., None], torch.as_tensor(truncated)[..., None]
        group = {"terminated": terminated, "truncated": truncated}
        group["done"] = group["terminated"] | group["truncated"]  # [B, N, 1]
        group["observation"] = torch.as_tensor(observations["observation"])
        group["action_mask"] = torch.as_tensor(observations["action_mask"]).bool()
        if rewards is not None:
            group["reward"] = torch.as_tensor(rewards).float()[..., None]
        root = {key: value[:, 0] for key, value in group.items() if key in _DONE_KEYS}  # [B, 1]: copies end whole
        root["state"] = torch.as_tensor(self.core.state())
        root[GROUP] = TensorDict(group, batch_size=(b, n))
        return TensorDict(root, batch_size=(b,)).to(device)
