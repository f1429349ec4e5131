"""The RLModule every shuttle shares: a masked actor on the shuttle's observation, a centralized critic.

Each observation RLlib sees is ``{"observation", "action_mask", "state"}`` (``trainer.ShuttleFleetEnv``):
the actor reads the shuttle's own observation and masks forbidden actions' logits, so they are never
sampled and their log-probabilities never enter the PPO loss; the critic reads the global ``env.state()``
beside the shuttle's observation (MAPPO's agent-specific global state). Env runners build the module
``inference_only``, without the critic.
"""

from __future__ import annotations

import numpy as np
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis import InferenceOnlyAPI, ValueFunctionAPI
from ray.rllib.core.rl_module.torch import TorchRLModule

from .policy import masked_logits, mlp


class SharedMaskedModule(TorchRLModule, ValueFunctionAPI, InferenceOnlyAPI):
    """``model_config``: ``hidden_sizes`` and ``activation``, the actor's and the critic's."""

    def setup(self) -> None:
        obs_dim = int(np.prod(self.observation_space["observation"].shape))
        state_dim = int(np.prod(self.observation_space["state"].shape))
        hidden_sizes, activation = tuple(self.model_config["hidden_sizes"]), self.model_config["activation"]
        self.actor = mlp(obs_dim, int(self.action_space.n), hidden_sizes, activation)
        self.critic = mlp(state_dim + obs_dim, 1, hidden_sizes, activation)

    def _forward(self, batch: dict, **kwargs) -> dict:
        obs = batch[Columns.OBS]
        return {Columns.ACTION_DIST_INPUTS: masked_logits(self.actor(obs["observation"]), obs["action_mask"])}

    def compute_values(self, batch: dict, embeddings=None) -> torch.Tensor:
        obs = batch[Columns.OBS]
        return self.critic(torch.cat([obs["state"], obs["observation"]], dim=-1)).squeeze(-1)

    def get_non_inference_attributes(self) -> list[str]:
        return ["critic"]
