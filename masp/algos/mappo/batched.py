"""The rollout's env copies on the fleet's array core: ``shuttle_v0.vector_env`` behind the interface
``SyncParallelVecEnv`` gives the trainer (``reset(seeds)`` -> observations, masks, states; ``step(actions)`` ->
``VecStep``; ``close()``), every copy stepped at once as arrays, with no Python loop over copies.

``fleet_batched_factory`` picks it from ``mappo.env_backend``: ``"core"`` demands it, ``"torch"`` demands it on
torch tensors on ``mappo.device`` (``masp.envs.fleet.torch_core``, the grid's fleets; the steps then stay on that
device, tensors in and out), ``"auto"`` takes it where the core covers the env's options
(``masp.envs.fleet.spec.core_config``, on the grid or a road network), ``"objects"`` keeps the per-object
PettingZoo copies. Copy b of the batched face plays what
``parallel_env`` plays with seed s + b, and after an auto-reset draws on from its own generator as an unseeded
``reset()`` does: the copies the trainer resets with consecutive seeds play the same episodes on either backend.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from masp.core import validation
from masp.envs.fleet.vector import FleetVectorEnv

from .vec_env import EnvSpec, VecStep

ENV_BACKENDS = ("auto", "core", "torch", "objects")


def _float32(values: Any) -> Any:
    return values.astype(np.float32) if isinstance(values, np.ndarray) else values.float()


def _on_cpu(values: Any) -> np.ndarray:
    return values if isinstance(values, np.ndarray) else values.cpu().numpy()


class BatchedFleetVecEnv:
    """``n_envs`` copies of the fleet of ``env_kwargs`` (``parallel_env``'s options) on the array core, with the
    trainer's vec-env interface and the episode records ``SyncParallelVecEnv`` writes; with ``device`` on the torch
    core there (its steps take and give tensors: ``takes_tensors``)."""

    def __init__(self, env_kwargs: dict, n_envs: int, spec: EnvSpec, device: str | None = None):
        # Without auto-reset a copy that ends keeps its final state, which the critic bootstraps a truncated
        # episode from, until the step restarts it.
        self.takes_tensors = device is not None
        self.envs = self.face(env_kwargs, n_envs, device)
        self.spec = spec
        sizes = {
            "agents": tuple(self.envs.possible_agents),
            "obs_dim": int(np.prod(self.envs.single_observation_space["observation"].shape)),
            "n_actions": int(self.envs.single_action_space.n),
            "state_dim": int(np.prod(self.envs.state_space.shape)),
        }
        differing = {name: value for name, value in sizes.items() if value != getattr(spec, name)}
        if differing or not spec.has_action_mask:
            raise ValueError(f"the array core's env differs from the per-object env's spec {spec}: {differing}")
        self.ep_returns = np.zeros((n_envs, spec.n_agents), dtype=np.float64)
        self.ep_lengths = np.zeros(n_envs, dtype=np.int64)

    @staticmethod
    def face(env_kwargs: dict, n_envs: int, device: str | None) -> FleetVectorEnv:
        """The batched face without auto-reset: numpy's, or with ``device`` the torch core's there."""
        if device is None:
            return FleetVectorEnv(num_envs=n_envs, autoreset=False, **env_kwargs)
        from masp.envs.fleet.torch_core import TorchFleetVectorEnv  # torch only when asked for

        return TorchFleetVectorEnv(num_envs=n_envs, device=device, autoreset=False, **env_kwargs)

    def reset(self, seeds: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Copy b starts from ``seeds[b]``; the face seeds copy b with s + b, so the seeds must be consecutive."""
        seeds = np.asarray(seeds, dtype=np.int64)
        if seeds.shape != (self.envs.num_envs,) or (seeds != seeds[0] + np.arange(len(seeds))).any():
            raise ValueError(f"seeds: the batched face needs {self.envs.num_envs} consecutive seeds s, s + 1, ...")
        observations, _ = self.envs.reset(seed=int(seeds[0]))
        self.ep_returns[:] = 0.0
        self.ep_lengths[:] = 0
        return (*self._read(observations), self.envs.state())

    def step(self, actions: np.ndarray) -> VecStep:
        observations, rewards, terminations, truncations, infos = self.envs.step(actions)
        rewards = _float32(rewards)  # as the per-object copies read them, so the sums agree
        self.ep_lengths += 1
        self.ep_returns += _on_cpu(rewards)
        ended = infos["ended"]
        final_obs, final_states = observations["observation"], self.envs.state()
        if ended.size:  # restart the copies that ended (new arrays: the final ones stay as they are)
            observations, _ = self.envs.reset(copies=ended)
        obs, masks = self._read(observations)
        states = self.envs.state() if ended.size else final_states
        episodes = [
            {
                "env": int(b),
                "return": float(self.ep_returns[b].mean()),
                "length": int(self.ep_lengths[b]),
                "metrics": _numeric(episode["metrics"]),
            }
            for b, episode in zip(ended, infos["episode"])
        ]
        self.ep_returns[ended] = 0.0
        self.ep_lengths[ended] = 0
        return VecStep(
            obs,
            masks,
            states,
            rewards,
            terminations[:, 0],  # the face's new [B, N] arrays: the views are the trainer's alone
            truncations[:, 0],
            final_obs,
            final_states,
            episodes,
        )

    def _read(self, observations: dict) -> tuple[np.ndarray, np.ndarray]:
        masks = observations["action_mask"] != 0
        stuck = ~masks.any(-1)
        if stuck.any():
            copy, agent = divmod(int(stuck.reshape(-1).nonzero()[0][0]), self.spec.n_agents)  # numpy or torch
            raise ValueError(f"env copy {copy}: action mask of agent {self.spec.agents[agent]!r} forbids every action")
        return observations["observation"], masks

    def close(self) -> None:
        self.envs.close()


def _numeric(metrics: dict) -> dict[str, float]:
    """The numeric episode metrics, as floats (``SyncParallelVecEnv`` logs those)."""
    return {key: float(value) for key, value in metrics.items() if isinstance(value, (int, float, np.number))}


def fleet_batched_factory(
    env_kwargs: dict, backend: str, device: str = "cpu"
) -> Callable[[int, EnvSpec], BatchedFleetVecEnv] | None:
    """The trainer's batched copies of the fleet of ``env_kwargs`` under ``mappo.env_backend=backend``: a factory
    ``(n_envs, spec) -> BatchedFleetVecEnv``, or None for the per-object copies (``"objects"``, or ``"auto"``
    where the core does not cover the options); ``"torch"`` puts them on ``device`` (``mappo.device``). ``"core"``
    or ``"torch"`` on options the core does not cover: the core's one-line ValueError, naming them."""
    validation.choice("mappo.env_backend", backend, ENV_BACKENDS)
    if backend == "objects":
        return None
    on_device = device if backend == "torch" else None
    try:
        BatchedFleetVecEnv.face(env_kwargs, 1, on_device).close()
    except (ValueError, ImportError) as error:
        if backend in ("core", "torch"):
            raise ValueError(f"mappo.env_backend={backend!r}: {error}") from None
        return None
    return lambda n_envs, spec: BatchedFleetVecEnv(env_kwargs, n_envs, spec, on_device)
