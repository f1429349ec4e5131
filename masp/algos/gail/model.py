"""The SB3 PPO model and GAIL's discriminator: building them, loading them without unpickling, applying a
stage's hyper-parameters (and reading back the ones the model really uses), and the probe of its action
probabilities that ``progress.json`` records.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np
import torch as th
from imitation.algorithms.adversarial.gail import RewardNetFromDiscriminatorLogit
from imitation.rewards.reward_nets import BasicRewardNet
from imitation.util.networks import RunningNorm
from stable_baselines3 import PPO
from stable_baselines3.common.utils import get_schedule_fn
from stable_baselines3.common.vec_env import VecEnv
from torch import nn

from masp.algos.cloning.recording import observation_array
from masp.algos.gail.config import StageConfig, TrainConfig
from masp.algos.gail.wrappers import make_venv
from masp.algos.sb3.ppo_settings import ppo_settings
from masp.core.checkpoints import load_ppo, load_tensors
from masp.envs.gym import ShuttleGymEnv

ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU}


def build_model(config: TrainConfig, venv: VecEnv) -> PPO:
    """The one PPO model of the run, with the first stage's hyper-parameters (each stage resets them)."""
    first = config.stages[0]
    arch = list(config.policy.net_arch)
    return PPO(
        "MlpPolicy",
        venv,
        **ppo_settings(first, extra=("vf_coef", "max_grad_norm")),
        policy_kwargs={"net_arch": {"pi": arch, "vf": arch}, "activation_fn": ACTIVATIONS[config.policy.activation]},
        seed=config.seed,
        device="cpu",
        verbose=0,
    )


def build_discriminator(
    config: TrainConfig, observation_space: gymnasium.Space, action_space: gymnasium.Space
) -> BasicRewardNet:
    """D(s, a) logits; GAIL pays the generator ``-log(1 - D)`` (preprint Eq. 8)."""
    return BasicRewardNet(
        observation_space,
        action_space,
        hid_sizes=tuple(config.gail.reward_hidden_sizes),
        normalize_input_layer=RunningNorm if config.gail.normalize_input else None,
    )


def discriminator_reward(reward_net: BasicRewardNet, obs: np.ndarray, acts: np.ndarray) -> np.ndarray:
    """The GAIL reward ``-log(1 - D(s, a))`` of each (s, a) pair (higher = more expert-like)."""
    processed = RewardNetFromDiscriminatorLogit(reward_net)
    dones = np.zeros(len(obs), dtype=bool)
    with th.no_grad():
        return processed.predict(np.asarray(obs, np.float32), np.asarray(acts), np.asarray(obs, np.float32), dones)


def load_discriminator(path: str | Path, config: TrainConfig) -> BasicRewardNet:
    venv = make_venv(config, [0.0], for_gail=False)
    net = build_discriminator(config, venv.observation_space, venv.action_space)
    net.load_state_dict(load_tensors(path)["reward_net"])
    return net.eval()


def apply_stage(model: PPO, stage: StageConfig) -> None:
    """Make ``stage``'s hyper-parameters the ones SB3 uses from the next update on.

    SB3 recomputes the optimizer's lr from ``lr_schedule`` at every update and calls ``clip_range``
    as a schedule, so both are replaced by constant schedules; the rollout buffer is sized by
    ``n_steps`` and holds ``gamma``/``gae_lambda`` at creation, so it is rebuilt.
    """
    model.learning_rate = stage.learning_rate
    model.lr_schedule = get_schedule_fn(stage.learning_rate)
    model.clip_range = get_schedule_fn(stage.clip_range)
    model.ent_coef = stage.ent_coef
    model.vf_coef = stage.vf_coef
    model.max_grad_norm = stage.max_grad_norm
    model.batch_size = stage.batch_size
    model.n_epochs = stage.n_epochs
    model.gamma = stage.gamma  # also used when bootstrapping truncated episodes in collect_rollouts
    model.gae_lambda = stage.gae_lambda
    model.n_steps = stage.n_steps
    model.rollout_buffer = model.rollout_buffer_class(
        stage.n_steps,
        model.observation_space,
        model.action_space,
        device=model.device,
        gamma=stage.gamma,
        gae_lambda=stage.gae_lambda,
        n_envs=model.n_envs,
        **model.rollout_buffer_kwargs,
    )


def effective_hyperparameters(model: PPO) -> dict:
    """What the model actually uses now (read back from SB3's objects, not from the config)."""
    return {
        "learning_rate": model.policy.optimizer.param_groups[0]["lr"],
        "ent_coef": float(model.ent_coef),
        "clip_range": float(model.clip_range(1.0)),
        "n_steps": int(model.rollout_buffer.buffer_size),
        "batch_size": int(model.batch_size),
        "n_epochs": int(model.n_epochs),
        "gamma": float(model.rollout_buffer.gamma),
        "gae_lambda": float(model.rollout_buffer.gae_lambda),
        "vf_coef": float(model.vf_coef),
        "max_grad_norm": float(model.max_grad_norm),
    }


def action_probabilities(model: PPO, obs: np.ndarray) -> np.ndarray:
    with th.no_grad():
        dist = model.policy.get_distribution(th.as_tensor(obs, dtype=th.float32, device=model.device))
        return dist.distribution.probs.cpu().numpy()


def probe_observations(config: TrainConfig, n: int = 32) -> np.ndarray:
    """Fixed observations (resets with seeds 0..n-1) on which progress.json records action probabilities."""
    env = ShuttleGymEnv(**config.env)
    return np.stack([observation_array(env.reset(seed=s)[0]) for s in range(n)])


def load_model(path: str | Path, venv: VecEnv | None = None) -> PPO:
    """A saved PPO model, read without unpickling (``checkpoints.load_ppo``); with ``venv``, on its spaces."""
    if venv is None:
        return load_ppo(path)
    return load_ppo(path, venv.observation_space, venv.action_space)
