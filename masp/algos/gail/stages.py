"""The cloning stages (``bc``, ``dagger``: ``masp.algos.cloning.fitting`` on the SB3 policy, its critic fitted
alongside) and the per-rollout monitor of the learning stages (curves, progress, probes).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Sequence

import numpy as np
import torch as th
from imitation.data.types import TrajectoryWithRew
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from masp.algos.cloning import fitting
from masp.algos.cloning.recording import make_expert
from masp.algos.gail import demonstrations as demos
from masp.algos.gail.config import StageConfig, TrainConfig
from masp.algos.gail.model import action_probabilities
from masp.algos.sb3.policy import LearnedPolicy


class _ClonedSB3Policy:
    """An SB3 actor-critic policy as ``fitting.Clonable``: its action distribution's log-probabilities."""

    def __init__(self, policy) -> None:
        self.policy = policy

    def parameters(self):
        return self.policy.parameters()

    def log_probabilities(self, observations: th.Tensor, masks: th.Tensor | None) -> th.Tensor:
        return self.policy.get_distribution(observations).distribution.logits


def behaviour_clone(model: PPO, trajectories: Sequence[TrajectoryWithRew], stage: StageConfig, seed: int) -> dict:
    """Fit the policy to the demonstrations by maximum likelihood, and its critic to their discounted
    returns (``stage.gamma``), so a following PPO stage starts from the expert's behaviour with a
    critic that roughly values it. Returns the fit's statistics.

    imitation's ``BC`` trains the actor only; PPO started with an untrained critic would first undo
    much of the cloned behaviour, so both heads are fitted here, in one loss.
    """
    obs = th.as_tensor(np.concatenate([t.obs[:-1] for t in trajectories]), dtype=th.float32)
    acts = th.as_tensor(np.concatenate([t.acts for t in trajectories]), dtype=th.int64)
    returns = th.as_tensor(np.concatenate([_discounted(t.rews, stage.gamma) for t in trajectories]), dtype=th.float32)
    policy = model.policy

    def critic_loss(batch: th.Tensor) -> th.Tensor:
        return stage.vf_coef * ((policy.predict_values(obs[batch]).flatten() - returns[batch]) ** 2).mean()

    settings = fitting.FitSettings(stage.n_epochs, stage.batch_size, stage.learning_rate, stage.max_grad_norm)
    policy.set_training_mode(True)
    agreement = fitting.fit(
        _ClonedSB3Policy(policy), obs, None, acts, settings, th.Generator().manual_seed(seed), critic_loss
    )
    policy.set_training_mode(False)
    return {"transitions": len(obs), "action_agreement": agreement}


def dagger(
    model: PPO, data: list[TrajectoryWithRew], stage: StageConfig, config: TrainConfig, index: int, progress: bool
) -> tuple[list[TrajectoryWithRew], dict]:
    """DAgger rounds (``fitting.dagger``): cloning alone trains on the expert's own states only; a
    clone's small mistakes lead it to states the expert never showed it, where its mistakes compound.
    Returns the grown data set and, per round, the clone's fit and the W+IV of the episodes it drove.
    Stage ``index``'s episodes follow the expert's recorded ones; evaluation seeds (1,000,000 on) are
    far away."""
    expert = make_expert(config.expert.policy)

    def record(learner: LearnedPolicy, episodes: int, seed: int) -> list[TrajectoryWithRew]:
        return demos.rollout_policy(config.env, expert, episodes, seed, noise=config.expert.noise, executor=learner)

    first_seed = config.expert.seed + config.expert.n_episodes + 10_000 * index
    data, rounds = fitting.dagger(
        data,
        stage.dagger_rounds,
        stage.dagger_episodes,
        first_seed,
        learner=lambda: LearnedPolicy(model, deterministic=True),
        record=record,
        aggregate=operator.add,
        refit=lambda data, k: behaviour_clone(model, data, stage, config.seed + 1000 * index + k),
        driven_service=lambda visited: demos.summarize(visited)["mean_service"],
        progress=progress,
    )
    return data, {**rounds[-1], "rounds": rounds}


def _discounted(rewards: np.ndarray, gamma: float) -> np.ndarray:
    out, running = np.empty(len(rewards), np.float32), 0.0
    for i in range(len(rewards) - 1, -1, -1):
        running = rewards[i] + gamma * running
        out[i] = running
    return out


CURVE_FIELDS = (
    "stage",
    "algo",
    "timesteps",
    "episodes",
    "ep_reward",
    "ep_length",
    "mean_wait",
    "mean_in_vehicle",
    "mean_service",
    "served",
    "learner_reward",
)

# Episode env reward and length, W+IV per passenger, and the reward the learner sees per step.
CURVE_PANELS = ("ep_reward", "ep_length", "mean_service", "learner_reward")


class StageMonitor(BaseCallback):
    """Called by SB3 during one stage (all its GAIL rounds or its PPO learn call).

    At the end of every rollout it appends a row to ``curves``: the env-reward statistics and env
    metrics of the episodes that ended in the rollout, and the mean reward the learner was trained on
    (the discriminator's in GAIL stages). At the end of the stage's first rollout, right before its
    first update, it records the action probabilities on the probe observations.
    """

    def __init__(
        self, stage_index: int, algo: str, curves: list[dict], probe: np.ndarray, on_rollout: Callable[[int], None]
    ) -> None:
        super().__init__()
        self.stage_index, self.algo, self.curves, self.probe = stage_index, algo, curves, probe
        self.on_rollout = on_rollout
        self.episodes: list[dict] = []
        self.rollouts = 0
        self.probe_before_first_update: np.ndarray | None = None
        self.rollout_steps: list[int] = []
        self._start_timesteps = 0

    def _on_rollout_start(self) -> None:
        self._start_timesteps = self.model.num_timesteps

    def _on_step(self) -> bool:
        self.episodes += [info["episode"] for info in self.locals["infos"] if "episode" in info]
        return True

    def _on_rollout_end(self) -> None:
        self.rollouts += 1
        steps = self.model.num_timesteps - self._start_timesteps
        self.rollout_steps.append(steps)
        if self.probe_before_first_update is None:
            self.probe_before_first_update = action_probabilities(self.model, self.probe)
        metrics = [e["metrics"] for e in self.episodes if "metrics" in e]

        def mean(values: list) -> float:
            values = [v for v in values if v is not None and not math.isnan(v)]
            return float(np.mean(values)) if values else math.nan

        row = {
            "stage": self.stage_index,
            "algo": self.algo,
            "timesteps": self.model.num_timesteps,
            "episodes": len(self.episodes),
            "ep_reward": mean([e["r"] for e in self.episodes]),
            "ep_length": mean([e["l"] for e in self.episodes]),
            **{k: mean([m[k] for m in metrics]) for k in ("mean_wait", "mean_in_vehicle", "mean_service", "served")},
            "learner_reward": float(self.model.rollout_buffer.rewards.mean()),
        }
        self.curves.append(row)
        self.episodes = []
        self.on_rollout(steps)
