"""GAIL -> PPO routing of one shuttle (Kim & Dimitrijevic 2026, §5.2 and Table 1), with imitation + SB3.

One SB3 PPO model is the generator of the GAIL stages and the learner of the PPO stages, so the
weights learnt by imitation are the ones PPO refines. A run is a list of stages, each with its own
hyper-parameters; ``configs/paper.yaml`` is Table 1.

What differs from the published scripts (docs/published-env.md), and why:

* Every stage's hyper-parameters take effect. The published ``RL.py`` passed ``learning_rate`` to
  ``PPO.load``, which SB3 overrides with the saved schedule at every update; here each stage sets
  ``lr_schedule`` (what SB3 reads), ``clip_range`` as a schedule, ``ent_coef``, ``batch_size``,
  ``n_epochs``, ``gamma``/``gae_lambda``, and rebuilds the rollout buffer for its ``n_steps``.
  ``progress.json`` records the values the model really used (the optimizer's lr after the stage's
  updates, the rollout buffer's size, ...), so this can be checked after the fact.
* Seeds everywhere: the model, the discriminator, the demonstrations and every env copy are seeded
  from ``config.seed``. Each stage starts by re-seeding (``seed + 1000 * stage``) and resetting the
  envs, so a stage depends only on the weights it starts from: resuming from a stage checkpoint gives
  the same weights as an uninterrupted run.
* Demonstrations pair each action with the observation it was taken in (the published ones are
  shifted by one step; see ``demonstrations.import_published``).
* ``gail.fixed_horizon``: GAIL's reward ``-log(1 - D)`` is always positive, so with episodes that end
  when the work is done, the generator is paid for *not* finishing, and the episode length itself tells
  the discriminator which data is the expert's (imitation's "variable horizon" warning). With
  ``fixed_horizon: true`` every GAIL episode lasts exactly ``gail.horizon`` steps: after the real end
  the env sits in an absorbing state (``seals.util.AbsorbAfterDoneWrapper``: the last observation,
  reward 0) until a ``TimeLimit`` cuts it, and expert trajectories are padded the same way (last
  observation repeated, uniformly random actions, so the discriminator cannot use the action there).
  PPO stages always run the plain env. The published GAIL ran with ``allow_variable_horizon=True``,
  which is what ``fixed_horizon: false`` reproduces.

* ``algo: bc`` stages clone the demonstrations into the model (actor by likelihood, critic on the
  discounted returns) before GAIL or PPO; with ``expert.noise`` the expert's episodes are recorded
  with randomly perturbed executed actions (DART), so the clone has seen recoveries. The corrected
  env with the full observation needs this warm start (``configs/corrected_full.yaml``).
* ``algo: dagger`` stages continue the clone with DAgger rounds: the policy drives, the expert planner
  labels the states it reaches, and the policy is cloned again on all data so far. The expert must act
  on the present state only (``nearest``, ``reinsert``, ``rolling_exact``): a planner that keeps its own
  routes (``dispatch``) gives labels that depend on a history the learner never had, and DAgger with it
  made the clone worse (W+IV 28.5 -> 39.3 on 100 episodes).

Reading order: configuration -> environments -> expert data -> model and discriminator -> stage
hyper-parameters -> cloning stages (``masp.algos.cloning.fitting``) and the per-rollout monitor -> ``train``
(resume, discriminator, expert data, the stage loop, final save and evaluation) -> ``LearnedPolicy``
and evaluation.

Outputs of ``train(config, run_dir)``: ``config.yaml``; ``demonstrations.npz/.json``;
``stage_{k}_{algo}.zip`` (+ ``stage_{k}_{algo}_discriminator.pt`` once a GAIL stage ran);
``progress.json``; ``curves.csv`` and ``curves.png``; ``tensorboard/stage_{k}_{algo}/``;
``ppo_final.zip``; ``eval.json``.
"""

from __future__ import annotations

import csv
import json
import math
import operator
import re
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import InitVar, dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

import gymnasium
import numpy as np
import torch as th
import yaml
from imitation.algorithms.adversarial.gail import GAIL, RewardNetFromDiscriminatorLogit
from imitation.data.types import TrajectoryWithRew
from imitation.rewards.reward_nets import BasicRewardNet
from imitation.util import logger as imitation_logger
from imitation.util.networks import RunningNorm
from seals.util import AbsorbAfterDoneWrapper
from stable_baselines3 import PPO
from stable_baselines3.common import logger as sb3_logger
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.utils import get_schedule_fn
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv
from torch import nn
from tqdm.auto import tqdm

from masp.algos import demonstrations as demos
from masp.algos.cloning import fitting
from masp.algos.cloning.recording import make_expert, observation_array, observation_part, observation_space_part
from masp.algos.sb3.policy import LearnedPolicy
from masp.algos.sb3.ppo_settings import check_rollout_memory, ppo_settings
from masp.core import strict_json, validation
from masp.core.checkpoints import load_ppo, load_tensors
from masp.core.outputs import atomic_write, write_curves
from masp.core.yaml_config import load_yaml
from masp.envs.gym import ShuttleGymEnv
from masp.envs.shuttle.config import MAX_STEPS, build_config
from masp.envs.shuttle.observation import observation_size

# --------------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------------


# Every section is a dataclass checked at construction by masp.core.validation, so a bad value fails with the
# one error shape, ``<where> must be <what>, got <value>``, naming its place in the config (``stages.1.algo``,
# ``gail.reward_hidden_sizes``, ``n_envs``). As the YAML gives them, an integral float is read as an integer
# (``10.0`` -> 10) and an integer as a float (``1`` -> 1.0); strings and bools are never numbers.


def _integer(
    minimum: int | None = None, limit: validation.Limit | None = None, optional: bool = False
) -> Callable[[str, Any], Any]:
    def check(where: str, value: Any) -> Any:
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        validation.integer(where, value, minimum, limit, optional=optional)
        return None if value is None else int(value)  # a numpy integer kept as a Python one

    return check


_seed = _integer(0, validation.SEED)  # SB3 seeds numpy's legacy generator, which takes 32 bits


def _real(low: float | None = None, high: float | None = None, **bounds: bool) -> Callable[[str, Any], float]:
    def check(where: str, value: Any) -> float:
        validation.number(where, value, low, high, **bounds)
        return float(value)

    return check


def _one_of(*choices: str) -> Callable[[str, Any], str]:
    def check(where: str, value: Any) -> str:
        validation.choice(where, value, choices)
        return value

    return check


def _flag(where: str, value: Any) -> bool:
    validation.flag(where, value)
    return value


def _widths(where: str, value: Any) -> list[int]:  # a hidden layer's width is an integer >= 1, not 64.0 or "64"
    validation.widths(where, value)
    return list(value)


@dataclass
class _Section:
    """A config section: ``_CHECKS`` maps each field to its check, which returns the value to keep.
    ``section`` names the section in error messages (``stages.0``); it is not a field."""

    _CHECKS: ClassVar[dict[str, Callable[[str, Any], Any]]] = {}
    section: InitVar[str] = field(default="", kw_only=True)

    def __post_init__(self, section: str) -> None:
        for name, check in self._CHECKS.items():
            setattr(self, name, check(f"{section}.{name}" if section else name, getattr(self, name)))

    def as_dict(self, for_json: bool = False, exclude: Collection[str] = ()) -> dict:
        """The fields as a dict, sections nested (``for_json``: paths as strings, tuples as lists)."""
        return {f.name: _dump(getattr(self, f.name), for_json) for f in fields(self) if f.name not in exclude}


def _dump(value: Any, for_json: bool) -> Any:
    if isinstance(value, _Section):
        return value.as_dict(for_json)
    if isinstance(value, dict):
        return {key: _dump(item, for_json) for key, item in value.items()}
    if isinstance(value, list) or (for_json and isinstance(value, tuple)):
        return [_dump(item, for_json) for item in value]
    return str(value) if for_json and isinstance(value, Path) else value


_UNSET: Any = type("Unset", (), {"__repr__": lambda self: "<unset>"})()  # a stage's timesteps not given


@dataclass
class StageConfig(_Section):
    """One training stage. Defaults are SB3's PPO defaults; configs set theirs in ``stage_defaults``.

    ``bc`` (behaviour cloning on the demonstrations) uses ``n_epochs``, ``batch_size``,
    ``learning_rate`` and ``gamma`` (the critic's return targets) and ignores ``timesteps``.
    ``dagger`` runs ``dagger_rounds`` rounds of: play ``dagger_episodes`` episodes with the current
    policy, label every visited state with the expert planner's action, add them to the data, clone
    again (as ``bc``). It needs ``expert`` (a planner to ask) and ignores ``timesteps``.
    """

    algo: str  # "bc", "dagger", "gail" or "ppo"
    timesteps: int = _UNSET  # rounded up to whole rollouts of n_steps * n_envs; 1 for bc and dagger
    learning_rate: float = 3e-4
    n_steps: int = 2048
    batch_size: int = 64
    n_epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    dagger_rounds: int = 4
    dagger_episodes: int = 200
    section: InitVar[str] = field(default="stage", kw_only=True)

    _CHECKS: ClassVar = {
        "algo": _one_of("bc", "dagger", "gail", "ppo"),
        "timesteps": _integer(1, validation.TIMESTEPS),
        "learning_rate": _real(0, open_low=True),
        "n_steps": _integer(2, validation.ROLLOUT_STEPS),
        "batch_size": _integer(2, validation.BATCH),
        "n_epochs": _integer(1, validation.EPOCHS),
        "gamma": _real(0, 1, open_low=True),
        "gae_lambda": _real(0, 1),
        "clip_range": _real(0, open_low=True),
        "ent_coef": _real(0),
        "vf_coef": _real(0),
        "max_grad_norm": _real(0, open_low=True),
        "dagger_rounds": _integer(1, validation.ROUNDS),
        "dagger_episodes": _integer(1, validation.EPISODES),
    }

    def __post_init__(self, section: str) -> None:
        if self.timesteps is _UNSET:
            if self.algo in ("gail", "ppo"):
                raise ValueError(f"{section}: a {self.algo} stage needs `timesteps`")
            self.timesteps = 1
        super().__post_init__(section)


@dataclass
class ExpertConfig(_Section):
    """Record the demonstrations from a planner: ``n_episodes`` seeded ``seed``, ``seed + 1``, ..."""

    policy: str  # "guided", "nearest", "wait_aware", "dispatch", "reinsert" or "rolling_exact"
    n_episodes: int = 125
    noise: float = 0.0  # DART: executed actions randomised with this probability
    seed: int = 10_000  # apart from training (config.seed) and evaluation seeds
    section: InitVar[str] = field(default="expert", kw_only=True)

    _CHECKS: ClassVar = {
        "policy": _one_of("guided", "nearest", "wait_aware", "dispatch", "reinsert", "rolling_exact"),
        "n_episodes": _integer(1, validation.EPISODES),
        "noise": _real(0, 1, open_high=True),
        "seed": _seed,
    }


@dataclass
class GailConfig(_Section):
    demo_batch_size: int = 512  # expert samples per discriminator batch (as many generator ones)
    n_disc_updates_per_round: int = 2
    disc_learning_rate: float = 1e-4  # the published script's value
    reward_hidden_sizes: list[int] = field(default_factory=lambda: [32, 32])  # imitation's BasicRewardNet default
    normalize_input: bool = True  # RunningNorm on the discriminator input, as published
    fixed_horizon: bool = False  # see the module docstring
    horizon: int | None = None  # fixed-horizon episode length; None: the env's max_cycles
    section: InitVar[str] = field(default="gail", kw_only=True)

    _CHECKS: ClassVar = {
        "demo_batch_size": _integer(1, validation.BATCH),
        "n_disc_updates_per_round": _integer(1, validation.EPOCHS),
        "disc_learning_rate": _real(0, open_low=True),
        "reward_hidden_sizes": _widths,
        "normalize_input": _flag,
        "fixed_horizon": _flag,
        "horizon": _integer(1, MAX_STEPS, optional=True),
    }


@dataclass
class PolicyConfig(_Section):
    net_arch: list[int] = field(default_factory=lambda: [64, 64])  # separate actor and critic MLPs (SB3 MlpPolicy)
    activation: str = "tanh"  # or "relu"
    section: InitVar[str] = field(default="policy", kw_only=True)

    _CHECKS: ClassVar = {"net_arch": _widths, "activation": _one_of("tanh", "relu")}


@dataclass
class EvalConfig(_Section):
    n_episodes: int = 100  # 0 skips the evaluation
    seed: int = 1_000_000
    deterministic: bool = True
    section: InitVar[str] = field(default="eval", kw_only=True)

    _CHECKS: ClassVar = {"n_episodes": _integer(0, validation.EPISODES), "seed": _seed, "deterministic": _flag}


def _subsection(cls: type[_Section], value: Any, section: str, optional: bool = False) -> Any:
    """``value`` as the section ``cls``: built from a mapping (unknown keys refused), kept if it is one."""
    if isinstance(value, cls) or (optional and value is None):
        return value
    if not isinstance(value, Mapping):
        validation.fail(section, f"{'None or ' if optional else ''}a mapping of options", value)
    return validation.build_section(cls, value, section, section=section)


@dataclass
class TrainConfig(_Section):
    env: dict[str, Any] = field(default_factory=dict)  # ShuttleGymEnv keyword arguments
    seed: int = 0
    n_envs: int = 8
    expert: ExpertConfig | None = None
    demonstrations: Path | None = None  # a save_demonstrations file instead of recording an expert
    stage_defaults: dict[str, Any] = field(default_factory=dict)  # merged into every stage before its checks
    stages: list[StageConfig] = field(default_factory=list)  # at least one
    gail: GailConfig = field(default_factory=GailConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    # Intra-op threads for torch. The networks are tiny, so extra threads only add synchronisation:
    # with 2 threads on a busy 2-core machine one softmax on a 4x3 tensor took 1.8 ms instead of 11 us.
    torch_threads: int = 1

    _CHECKS: ClassVar = {
        "seed": _seed,
        "n_envs": _integer(1, validation.ENV_COPIES),
        "torch_threads": _integer(1, validation.THREADS),
    }

    def __post_init__(self, section: str) -> None:
        super().__post_init__(section)
        self._build_sections()
        env = build_config(**self.env)  # its errors name the env option (``env.capacity ...``)
        for k, stage in enumerate(self.stages):
            if stage.algo in ("gail", "ppo"):
                check_rollout_memory(
                    stage.n_steps * self.n_envs,
                    observation_size(env),
                    {f"stages.{k}.n_steps": stage.n_steps, "n_envs": self.n_envs},
                )
        if any(s.algo in ("bc", "gail") for s in self.stages) and (self.expert is None) == (
            self.demonstrations is None
        ):
            raise ValueError(
                "a BC or GAIL stage needs exactly one of `expert` (record a planner) or `demonstrations` (a file)"
            )
        if any(s.algo == "dagger" for s in self.stages) and self.expert is None:
            raise ValueError("a DAgger stage needs `expert`: the planner that labels the visited states")

    def _build_sections(self) -> None:
        """The nested sections from their mappings; ``stage_defaults`` merged under every stage's own keys."""
        validation.mapping("env", self.env)
        validation.mapping("stage_defaults", self.stage_defaults)
        self.env, self.stage_defaults = validation.plain(dict(self.env)), dict(self.stage_defaults)
        if not (isinstance(self.demonstrations, str | Path) or self.demonstrations is None):
            validation.fail("demonstrations", "None or a file path", self.demonstrations)
        self.demonstrations = None if self.demonstrations is None else Path(self.demonstrations)
        if not (isinstance(self.stages, list) and self.stages):
            validation.fail("stages", "a non-empty list of stages", self.stages)
        self.stages = [
            _subsection(StageConfig, {**self.stage_defaults, **s} if isinstance(s, Mapping) else s, f"stages.{k}")
            for k, s in enumerate(self.stages)
        ]
        self.expert = _subsection(ExpertConfig, self.expert, "expert", optional=True)
        self.gail = _subsection(GailConfig, self.gail, "gail")
        self.policy = _subsection(PolicyConfig, self.policy, "policy")
        self.eval = _subsection(EvalConfig, self.eval, "eval")

    @classmethod
    def from_dict(cls, data: dict, source: str = "config") -> TrainConfig:
        try:
            return validation.build_section(cls, data, "config")
        except (ValueError, TypeError) as exc:
            raise ValueError(f"{source}: {exc}") from None

    @classmethod
    def from_yaml(cls, path: str | Path) -> TrainConfig:
        return cls.from_dict(load_yaml(path), str(path))

    def horizon(self) -> int:
        return self.gail.horizon or build_config(**self.env).max_cycles


# --------------------------------------------------------------------------------------------------
# Environments
# --------------------------------------------------------------------------------------------------


class ObservationOnly(gymnasium.ObservationWrapper):
    """With ``action_masks=True`` the env observes a dict; the MLP policy takes its ``"observation"``."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self.observation_space = observation_space_part(env.observation_space)

    def observation(self, observation: dict) -> np.ndarray:
        return observation_part(observation)


class EnvClock(gymnasium.Wrapper):
    """Adds the wall time spent inside the env (reset and step) to ``clock[0]``, for the profile."""

    def __init__(self, env: gymnasium.Env, clock: list[float]) -> None:
        super().__init__(env)
        self.clock = clock

    def reset(self, **kwargs):
        start = time.perf_counter()
        out = self.env.reset(**kwargs)
        self.clock[0] += time.perf_counter() - start
        return out

    def step(self, action):
        start = time.perf_counter()
        out = self.env.step(action)
        self.clock[0] += time.perf_counter() - start
        return out


def make_venv(config: TrainConfig, clock: list[float], for_gail: bool) -> VecEnv:
    """``n_envs`` copies in one process: the env runs ~25k steps/s, so subprocesses would only add IPC."""

    def make() -> gymnasium.Env:
        env: gymnasium.Env = EnvClock(ShuttleGymEnv(**config.env), clock)
        if isinstance(env.observation_space, gymnasium.spaces.Dict):
            env = ObservationOnly(env)
        if for_gail and config.gail.fixed_horizon:
            env = gymnasium.wrappers.TimeLimit(AbsorbAfterDoneWrapper(env), config.horizon())
        return env

    return DummyVecEnv([make] * config.n_envs)


# --------------------------------------------------------------------------------------------------
# Expert data
# --------------------------------------------------------------------------------------------------


def expert_demonstrations(config: TrainConfig, run_dir: Path) -> list[TrajectoryWithRew]:
    """Load ``run_dir``'s copy, else the configured file or a fresh recording (saved into ``run_dir``)."""
    local = run_dir / "demonstrations.npz"
    if local.exists():
        return demos.load_demonstrations(local, config.env)[0]
    if config.demonstrations is not None:
        trajs, metadata = demos.load_demonstrations(config.demonstrations, config.env)
    else:
        expert = config.expert
        trajs = demos.record_expert(config.env, expert.policy, expert.n_episodes, expert.seed, expert.noise)
        metadata = {"env": config.env, "expert": expert.policy, "seed": expert.seed, "noise": expert.noise}
    demos.save_demonstrations(local, trajs, metadata)
    return trajs


def pad_to_horizon(
    trajs: Sequence[TrajectoryWithRew], horizon: int, n_actions: int, rng: np.random.Generator
) -> list[TrajectoryWithRew]:
    """Expert trajectories as the fixed-horizon env would show them: cut at ``horizon`` steps, or
    continued in the absorbing state (last observation, random action, reward 0) up to it."""
    out = []
    for t in trajs:
        steps = min(len(t.acts), horizon)
        pad = horizon - steps
        obs = np.concatenate([t.obs[: steps + 1], np.repeat(t.obs[steps : steps + 1], pad, axis=0)])
        acts = np.concatenate([t.acts[:steps], rng.integers(n_actions, size=pad)])
        rews = np.concatenate([t.rews[:steps], np.zeros(pad, np.float32)])
        infos = None if t.infos is None else np.array(list(t.infos[:steps]) + [{}] * pad, dtype=object)
        out.append(TrajectoryWithRew(obs=obs, acts=acts, infos=infos, terminal=True, rews=rews))
    return out


# --------------------------------------------------------------------------------------------------
# Model and discriminator
# --------------------------------------------------------------------------------------------------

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


# --------------------------------------------------------------------------------------------------
# Stage hyper-parameters
# --------------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------------
# Cloning stages, and the per-rollout monitor: curves, progress, probes
# --------------------------------------------------------------------------------------------------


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
        driven_service=lambda visited: summarize(visited)["mean_service"],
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


# --------------------------------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------------------------------

STAGE_FILE = re.compile(r"stage_(\d+)_(bc|dagger|gail|ppo)\.zip$")


def stage_name(index: int, stage: StageConfig) -> str:
    return f"stage_{index}_{stage.algo}"


def _write_json(path: Path, data: Any) -> None:
    atomic_write(path, lambda tmp: tmp.write_text(strict_json.dumps(data, indent=2)))


def _config_dump(config: TrainConfig) -> dict:
    return config.as_dict(for_json=True, exclude={"stage_defaults"})


def load_model(path: str | Path, venv: VecEnv | None = None) -> PPO:
    """A saved PPO model, read without unpickling (``checkpoints.load_ppo``); with ``venv``, on its spaces."""
    if venv is None:
        return load_ppo(path)
    return load_ppo(path, venv.observation_space, venv.action_space)


def _resume_state(resume_from: Path, config: TrainConfig) -> tuple[int, list[dict]]:
    """(index of the checkpointed stage, its run's completed-stage records up to it); checks the config."""
    match = STAGE_FILE.search(resume_from.name)
    if match is None:
        raise ValueError(f"resume_from must be a stage_{{k}}_{{algo}}.zip checkpoint, got {resume_from}")
    index = int(match.group(1))
    if index >= len(config.stages) or config.stages[index].algo != match.group(2):
        raise ValueError(f"{resume_from} is stage {index} ({match.group(2)}), which this config does not have")
    try:
        progress = json.loads((resume_from.parent / "progress.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError) as exc:
        raise ValueError(f"{resume_from.parent}/progress.json is missing or corrupt ({exc})") from None
    done = [s for s in progress["stages"] if s["index"] <= index]
    if len(done) != index + 1:
        raise ValueError(f"{resume_from.parent}/progress.json does not list stages 0..{index} as completed")
    old, new = progress["config"], _config_dump(config)
    for key in ("env", "seed", "n_envs", "policy", "gail", "expert", "demonstrations"):
        if old[key] != new[key]:
            raise ValueError(f"{resume_from} was trained with another `{key}`: {old[key]!r} != {new[key]!r}")
    for k in range(index + 1):
        if old["stages"][k] != new["stages"][k]:
            raise ValueError(
                f"{resume_from}: stage {k} differs from this config's: {old['stages'][k]} != {new['stages'][k]}"
            )
    return index, done


def _resume(
    resume_from: Path, config: TrainConfig, clock: list[float]
) -> tuple[int, list[dict], PPO, dict | None, list[TrajectoryWithRew] | None]:
    """(first stage to run, completed-stage records, model, discriminator state, DAgger data set) of a
    resume from ``resume_from``; refuses one that would silently lose what the checkpoint carries."""
    last, completed = _resume_state(resume_from, config)
    model = load_model(resume_from, make_venv(config, clock, for_gail=False))
    disc_file = resume_from.with_name(resume_from.stem + "_discriminator.pt")
    if "discriminator" in completed[-1] and not disc_file.exists():
        raise ValueError(
            f"{disc_file} is missing: {resume_from.name} was saved with a GAIL discriminator, and "
            "resuming without it would start a fresh one"
        )
    disc_state = load_tensors(disc_file) if disc_file.exists() else None
    aggregated = [
        resume_from.parent / f"{stage_name(k, config.stages[k])}_demonstrations.npz"
        for k in range(last + 1)
        if config.stages[k].algo == "dagger"
    ]
    # Resuming after a DAgger stage: its data set, not the first recording.
    dagger_data = demos.load_demonstrations(aggregated[-1], config.env)[0] if aggregated else None
    return last + 1, completed, model, disc_state, dagger_data


def _training_data(
    config: TrainConfig, run_dir: Path, dagger_data: list[TrajectoryWithRew] | None, n_actions: int
) -> tuple[list[TrajectoryWithRew], list[TrajectoryWithRew]]:
    """(the demonstrations BC and DAgger stages fit, those GAIL's discriminator sees: padded to the
    horizon with ``gail.fixed_horizon``)."""
    expert = expert_demonstrations(config, run_dir) if dagger_data is None else dagger_data
    if not config.gail.fixed_horizon:
        return expert, expert
    return expert, pad_to_horizon(expert, config.horizon(), n_actions, np.random.default_rng(config.seed))


def _previous_curves(source: Path, last_stage: int) -> list[dict]:
    """The curve rows of stages up to ``last_stage`` (drops those of stages about to be re-run)."""
    if not source.exists():
        return []
    with open(source, newline="") as f:
        return [r for r in csv.DictReader(f) if int(r["stage"]) <= last_stage]


@dataclass
class _Run:
    """What the stages of one run share and change."""

    config: TrainConfig
    run_dir: Path
    model: PPO
    probe: np.ndarray  # fixed observations whose action probabilities progress.json records
    start: int = 0  # the first stage to run
    completed: list[dict] = field(default_factory=list)  # progress.json's stage records
    curves: list[dict] = field(default_factory=list)  # curves.csv's rows
    clock: list[float] = field(default_factory=lambda: [0.0])  # seconds inside the envs
    reward_net: BasicRewardNet | None = None
    disc_state: dict | None = None  # the discriminator and its optimiser after the last GAIL stage
    expert: list[TrajectoryWithRew] | None = None  # what bc and dagger stages fit (grown by DAgger)
    gail_expert: list[TrajectoryWithRew] | None = None  # what GAIL's discriminator sees


def train(
    config: TrainConfig | str | Path, run_dir: str | Path, resume_from: str | Path | None = None, progress: bool = True
) -> Path:
    """Run the stages of ``config`` in order; returns the path of ``run_dir/ppo_final.zip``.

    ``resume_from``: a ``stage_{k}_{algo}.zip`` of an earlier run of the same config (possibly in
    ``run_dir`` itself); training continues with stage k + 1 from its weights and discriminator.
    """
    if not isinstance(config, TrainConfig):
        config = TrainConfig.from_yaml(config)
    run_dir = Path(run_dir)
    if resume_from is None and (run_dir / "progress.json").exists():
        raise ValueError(
            f"{run_dir} already holds a run (progress.json); resume it with resume_from="
            f"{run_dir}/stage_{{k}}_{{algo}}.zip or choose another run_dir"
        )
    th.set_num_threads(config.torch_threads)
    run = _start_run(config, run_dir, None if resume_from is None else Path(resume_from))
    _add_discriminator(run)
    if any(s.algo in ("bc", "dagger", "gail") for s in config.stages):
        run.expert, run.gail_expert = _training_data(config, run_dir, run.expert, int(run.model.action_space.n))
    for index in range(run.start, len(config.stages)):
        stage_run = _cloning_stage if config.stages[index].algo in ("bc", "dagger") else _learning_stage
        run.completed.append(stage_run(run, index, progress))
        # After every stage, so that a resume from its checkpoint finds the curves up to it.
        write_curves(run.curves, run_dir / "curves", "timesteps", CURVE_PANELS, CURVE_FIELDS, phase="algo")
        _write_json(run_dir / "progress.json", {"config": _config_dump(config), "stages": run.completed})
    final = atomic_write(run_dir / "ppo_final.zip", run.model.save)
    if config.eval.n_episodes:
        _write_json(run_dir / "eval.json", evaluate(config, final))
    return final


def _start_run(config: TrainConfig, run_dir: Path, resume_from: Path | None) -> _Run:
    """A fresh run, or one resumed from ``resume_from`` (read and checked in full before anything in
    ``run_dir`` is written); writes ``config.yaml``."""
    probe = probe_observations(config)
    clock = [0.0]
    if resume_from is not None:
        start, completed, model, disc_state, dagger_data = _resume(resume_from, config, clock)
        run = _Run(
            config,
            run_dir,
            model,
            probe,
            start,
            completed,
            clock=clock,
            disc_state=disc_state,
            expert=dagger_data,
            curves=_previous_curves(resume_from.parent / "curves.csv", start - 1),
        )
    else:
        (run_dir / "curves.csv").unlink(missing_ok=True)
        run = _Run(config, run_dir, build_model(config, make_venv(config, clock, for_gail=False)), probe, clock=clock)
    run_dir.mkdir(parents=True, exist_ok=True)
    dump = yaml.safe_dump(_config_dump(config), sort_keys=False)
    atomic_write(run_dir / "config.yaml", lambda tmp: tmp.write_text(dump))
    return run


def _add_discriminator(run: _Run) -> None:
    """The run's discriminator, if a stage is GAIL's: the same initial one whatever ran before (resume),
    then the checkpoint's weights."""
    if not any(s.algo == "gail" for s in run.config.stages):
        return
    with th.random.fork_rng():
        th.manual_seed(run.config.seed)
        run.reward_net = build_discriminator(run.config, run.model.observation_space, run.model.action_space)
    if run.disc_state is not None:
        run.reward_net.load_state_dict(run.disc_state["reward_net"])


def _learning_stage(run: _Run, index: int, progress: bool) -> dict:
    """Run gail or ppo stage ``index`` and save its checkpoint (and discriminator); returns its record."""
    config, model, stage = run.config, run.model, run.config.stages[index]
    name = stage_name(index, stage)
    per_round = stage.n_steps * config.n_envs
    rounds = math.ceil(stage.timesteps / per_round)
    apply_stage(model, stage)
    # Fresh env copies for every stage: the faithful env keeps state across resets (its stale
    # guidance), so reusing them would make a stage depend on how the previous one ended.
    venv = make_venv(config, run.clock, for_gail=stage.algo == "gail")
    bar = _progress_bar(progress, name, rounds * per_round)
    monitor = StageMonitor(index, stage.algo, run.curves, run.probe, on_rollout=bar.update)
    tb_dir = run.run_dir / "tensorboard" / name
    env_before, wall_before, steps_before = run.clock[0], time.perf_counter(), model.num_timesteps
    if stage.algo == "gail":
        _gail_stage(run, index, venv, monitor, tb_dir, rounds * per_round)
    else:
        model.set_env(venv)
        model.set_random_seed(config.seed + 1000 * index)
        model.set_logger(sb3_logger.configure(str(tb_dir), ["tensorboard", "csv"]))
        model.learn(rounds * per_round, callback=monitor, reset_num_timesteps=False)
    bar.close()
    venv.close()
    checkpoint = atomic_write(run.run_dir / f"{name}.zip", model.save)
    record = {
        "index": index,
        "algo": stage.algo,
        "checkpoint": checkpoint.name,
        "timesteps": model.num_timesteps - steps_before,
        "total_timesteps": model.num_timesteps,
        "rollouts": monitor.rollouts,
        "steps_per_rollout": sorted(set(monitor.rollout_steps)),
        "wall_s": time.perf_counter() - wall_before,
        "env_s": run.clock[0] - env_before,
        "requested": stage.as_dict(),
        "effective": effective_hyperparameters(model),
        "probe_before_first_update": monitor.probe_before_first_update.tolist(),
        "probe_end": action_probabilities(model, run.probe).tolist(),
    }
    if run.disc_state is not None:
        atomic_write(run.run_dir / f"{name}_discriminator.pt", lambda tmp: th.save(run.disc_state, tmp))
        record["discriminator"] = f"{name}_discriminator.pt"
    return record


def _gail_stage(run: _Run, index: int, venv: VecEnv, monitor: StageMonitor, tb_dir: Path, timesteps: int) -> None:
    config = run.config
    trainer = GAIL(
        demonstrations=run.gail_expert,
        demo_batch_size=config.gail.demo_batch_size,
        venv=venv,
        gen_algo=run.model,
        reward_net=run.reward_net,
        n_disc_updates_per_round=config.gail.n_disc_updates_per_round,
        disc_opt_kwargs={"lr": config.gail.disc_learning_rate},
        allow_variable_horizon=not config.gail.fixed_horizon,
        log_dir=tb_dir,
        custom_logger=imitation_logger.configure(tb_dir, ["tensorboard", "csv"]),
    )
    if run.disc_state is not None:
        # imitation builds a fresh Adam per trainer; carry its moments over from the last GAIL stage.
        trainer._disc_opt.load_state_dict(run.disc_state["optimizer"])
    trainer.gen_callback = CallbackList([trainer.gen_callback, monitor])
    run.model.set_random_seed(config.seed + 1000 * index)  # after GAIL set the env, so it seeds that one
    trainer.train(timesteps)
    run.disc_state = {"reward_net": run.reward_net.state_dict(), "optimizer": trainer._disc_opt.state_dict()}


def _cloning_stage(run: _Run, index: int, progress: bool) -> dict:
    """Run bc or dagger stage ``index`` (DAgger grows ``run.expert``) and save its checkpoint; returns
    the stage's record."""
    config, model, stage = run.config, run.model, run.config.stages[index]
    name = stage_name(index, stage)
    wall_before = time.perf_counter()
    apply_stage(model, stage)
    if stage.algo == "bc":
        fit = behaviour_clone(model, run.expert, stage, config.seed + 1000 * index)
    else:
        run.expert, fit = dagger(model, run.expert, stage, config, index, progress)
        demos.save_demonstrations(
            run.run_dir / f"{name}_demonstrations.npz",
            run.expert,
            {"env": config.env, "expert": config.expert.policy, "dagger_stage": index},
        )
    checkpoint = atomic_write(run.run_dir / f"{name}.zip", model.save)
    return {
        "index": index,
        "algo": stage.algo,
        "checkpoint": checkpoint.name,
        **fit,
        "wall_s": time.perf_counter() - wall_before,
        "requested": stage.as_dict(),
        "probe_end": action_probabilities(model, run.probe).tolist(),
    }


def _progress_bar(enabled: bool, name: str, total: int):
    """A bar counting the stage's env steps (a no-op when disabled). In GAIL stages imitation 1.0.1
    also draws its own bar of rounds, which it offers no switch for."""
    return tqdm(total=total, desc=name, unit="step", disable=not enabled)


# --------------------------------------------------------------------------------------------------
# The trained policy, and its evaluation
# --------------------------------------------------------------------------------------------------


def summarize(trajs: Sequence[TrajectoryWithRew]) -> dict:
    """Means over episodes of the env's per-episode metrics (W, IV, W+IV are per served passenger)."""
    metrics = demos.episode_metrics(trajs)
    out = {"episodes": len(metrics)}
    for key in ("mean_wait", "mean_in_vehicle", "mean_service", "served", "unserved", "episode_length"):
        values = [m[key] for m in metrics if m[key] is not None and not math.isnan(m[key])]
        out[key] = float(np.mean(values)) if values else math.nan
    out["all_served_share"] = float(np.mean([m["unserved"] == 0 for m in metrics])) if metrics else math.nan
    return out


def evaluate(config: TrainConfig, model_path: str | Path) -> dict:
    """The trained policy, and the expert planner if there is one, on the same seeded episodes."""
    ev = config.eval
    policy = LearnedPolicy.load(model_path, deterministic=ev.deterministic)
    result = {
        "seed": ev.seed,
        "n_episodes": ev.n_episodes,
        "policy": summarize(demos.rollout_policy(config.env, policy, ev.n_episodes, ev.seed)),
    }
    if config.expert is not None:
        expert = make_expert(config.expert.policy)
        result["expert"] = {
            "name": config.expert.policy,
            **summarize(demos.rollout_policy(config.env, expert, ev.n_episodes, ev.seed)),
        }
    return result
