"""An RLlib PPO run on the shuttle fleet: the env through RLlib's PettingZoo wrapper, one shared policy
(``module.SharedMaskedModule``), env runners and learners as the ``rllib:`` section says, RLlib's
checkpoints with masp's safe policy file beside each, and resuming from one of those checkpoints."""

from __future__ import annotations

import csv
import math
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import ray
from gymnasium import spaces
from pettingzoo.utils.wrappers import BaseParallelWrapper
from ray.rllib.algorithms.algorithm import Algorithm
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
from ray.rllib.utils.metrics import ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME

from masp.algos.mappo.vec_env import _episode_metrics, inspect_env
from masp.core.outputs import replacing_folder, write_curves
from masp.envs.shuttle.env import ShuttleParallelEnv

from .config import RLlibConfig
from .module import SharedMaskedModule
from .policy import write_policy

POLICY = "shuttle"  # the one policy every shuttle maps to
CURVES = "rllib_curves"


class WithState(BaseParallelWrapper):
    """Every observation as ``{"observation", "action_mask", "state"}``: the env's own observation, its
    action mask (all ones when the env has none) and the global ``env.state()`` for the critic."""

    def __init__(self, env) -> None:
        super().__init__(env)
        self.spec = inspect_env(env)  # MAPPO's checks: one Discrete action set, one observation size, a state
        state_space = env.state_space
        self.space = spaces.Dict(
            {
                "observation": spaces.Box(-np.inf, np.inf, (self.spec.obs_dim,), np.float32),
                "action_mask": spaces.Box(0.0, 1.0, (self.spec.n_actions,), np.float32),
                "state": spaces.Box(-np.inf, np.inf, (int(np.prod(state_space.shape)),), np.float32),
            }
        )

    def observation_space(self, agent: str) -> spaces.Dict:
        return self.space

    def reset(self, seed: int | None = None, options: dict | None = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        return self._with_state(observations), infos

    def step(self, actions: dict):
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        return self._with_state(observations), rewards, terminations, truncations, infos

    def _with_state(self, observations: dict) -> dict:
        state = np.asarray(self.env.state(), dtype=np.float32).reshape(-1)
        return {agent: self._one(observation, state) for agent, observation in observations.items()}

    def _one(self, observation, state: np.ndarray) -> dict:
        mask = np.ones(self.spec.n_actions, dtype=np.float32)
        if self.spec.has_action_mask:
            mask = np.asarray(observation["action_mask"], dtype=np.float32).reshape(-1)
            observation = observation["observation"]
        return {
            "observation": np.asarray(observation, dtype=np.float32).reshape(-1),
            "action_mask": mask,
            "state": state,
        }


class ShuttleFleetEnv(ParallelPettingZooEnv):
    """The masp env as RLlib's ``MultiAgentEnv``; ``config``: the env options of the training config."""

    def __init__(self, config: dict) -> None:
        super().__init__(WithState(ShuttleParallelEnv(**dict(config))))


def shared_policy(agent_id, episode, **kwargs) -> str:
    return POLICY


def log_episode_metrics(episode, metrics_logger, **kwargs) -> None:
    """The env's end-of-episode metrics (W+IV: ``mean_service``, served, ...) into RLlib's results."""
    infos = episode.get_infos(-1)
    for key, value in _episode_metrics(infos, list(infos)).items():
        metrics_logger.log_value(key, value, reduce="mean", window=100)


def ppo_config(config: RLlibConfig, env_options: dict) -> PPOConfig:
    module = RLModuleSpec(
        module_class=SharedMaskedModule,
        model_config={"hidden_sizes": list(config.hidden_sizes), "activation": config.activation},
    )
    learners = max(1, config.num_learners)  # 0: the driver is the one learner
    return (
        PPOConfig()
        .environment(ShuttleFleetEnv, env_config=env_options)
        .multi_agent(policies={POLICY}, policy_mapping_fn=shared_policy)
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={POLICY: module}))
        .env_runners(
            num_env_runners=config.num_env_runners,
            num_envs_per_env_runner=config.num_envs_per_env_runner,
            num_cpus_per_env_runner=config.num_cpus_per_env_runner,
        )
        .learners(num_learners=config.num_learners, num_gpus_per_learner=config.num_gpus_per_learner)
        .training(
            train_batch_size_per_learner=math.ceil(config.train_batch_size / learners),
            minibatch_size=config.minibatch_size,
            num_epochs=config.num_epochs,
            lr=config.lr,
            gamma=config.gamma,
            lambda_=config.gae_lambda,
            clip_param=config.clip_coef,
            vf_clip_param=config.vf_clip,
            vf_loss_coeff=config.vf_coef,
            entropy_coeff=config.ent_coef,
            use_kl_loss=config.kl_coef > 0,
            kl_coeff=config.kl_coef,
            grad_clip=config.max_grad_norm,
        )
        .callbacks(on_episode_end=log_episode_metrics)
        .debugging(seed=config.seed)
    )


def train_rllib(
    config: RLlibConfig, env_options: dict, run_dir: Path, resume_from: str | None, progress: bool, address: str | None
) -> Path:
    """Train in ``run_dir`` (on the Ray cluster at ``address``, or a local Ray); returns the final policy file."""
    with _ray(address, config.num_cpus):
        algo = ppo_config(config, env_options).build_algo()
        try:
            if resume_from is not None:
                algo.restore_from_path(Path(resume_from).resolve())
            history = _train(algo, config, env_options, run_dir, progress)
            save_checkpoint(algo, config, env_options, run_dir / "checkpoint_final")
            final = write_policy(run_dir, *_policy(algo, config, env_options))
        finally:
            algo.stop()
    write_curves(
        _with_earlier(history, run_dir / f"{CURVES}.csv"), run_dir / CURVES, "env_steps", ["return", "mean_service"]
    )
    return final


@contextmanager
def _ray(address: str | None, num_cpus: int | None):
    """Ray for one run: the cluster at ``address`` or a local one, shut down after; one already started (a
    caller's, or a Ray Tune trial's) is used as it is and left running."""
    if ray.is_initialized():
        yield
        return
    ray.init(address=address, num_cpus=None if address else num_cpus, include_dashboard=False)
    try:
        yield
    finally:
        ray.shutdown()


def _train(algo: Algorithm, config: RLlibConfig, env_options: dict, run_dir: Path, progress: bool) -> list[dict]:
    history = []
    steps = int(algo.metrics.peek((ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME), default=0))
    while steps < config.total_timesteps:
        start, before = time.perf_counter(), steps
        result = algo.train()
        seconds = time.perf_counter() - start
        steps = int(result[ENV_RUNNER_RESULTS][NUM_ENV_STEPS_SAMPLED_LIFETIME])  # RLlib sums it as a float
        record = _record(result, steps, seconds, (steps - before) / seconds)
        history.append(record)
        if progress:
            print(", ".join(f"{key} {_short(value)}" for key, value in record.items()), flush=True)
        if config.checkpoint_every and record["iteration"] % config.checkpoint_every == 0:
            save_checkpoint(algo, config, env_options, run_dir / f"checkpoint_{record['iteration']:06d}")
    return history


def _record(result: dict, steps: int, seconds: float, env_steps_per_s: float) -> dict:
    """One iteration: its env steps so far, its seconds (sampling and update), the env's episode metrics."""
    runners = result[ENV_RUNNER_RESULTS]
    record = {"iteration": result["training_iteration"], "env_steps": steps, "iteration_s": seconds}
    record["env_steps_per_s"] = env_steps_per_s
    for key, name in (("episode_return_mean", "return"), ("mean_service", "mean_service"), ("served", "served")):
        if key in runners and math.isfinite(runners[key]):  # NaN: no episode ended in this iteration
            record[name] = float(runners[key])
    return record


def _short(value: float) -> str:
    return str(value) if isinstance(value, int) else f"{value:.4g}"


def save_checkpoint(algo: Algorithm, config: RLlibConfig, env_options: dict, folder: Path) -> Path:
    """RLlib's checkpoint in ``folder`` (what a resume reads) and masp's policy file beside it, staged and
    moved into place whole: a kill while saving leaves the previous checkpoints as they were."""
    with replacing_folder(folder, force=True, written_by="masp train (rllib)") as staging:
        algo.save_to_path(staging.resolve())
        write_policy(staging, *_policy(algo, config, env_options))
    return folder


def _policy(algo: Algorithm, config: RLlibConfig, env_options: dict) -> tuple[dict, dict]:
    """The shared actor's weights (the learner's) and the header the evaluator rebuilds it from."""
    actor = algo.get_module(POLICY).actor
    header = {
        "obs_dim": int(actor[0].in_features),
        "n_actions": int(actor[-1].out_features),
        "hidden_sizes": list(config.hidden_sizes),
        "activation": config.activation,
        "env": env_options,
    }
    return {name: tensor.detach().clone() for name, tensor in actor.state_dict().items()}, header


def _with_earlier(history: list[dict], curves: Path) -> list[dict]:
    """After a resume: the run's earlier records (from its curves file) before the new ones."""
    if not history or not curves.exists():
        return history
    with open(curves, newline="") as handle:
        earlier = [
            {k: int(v) if k in ("iteration", "env_steps") else float(v) for k, v in row.items() if v != ""}
            for row in csv.DictReader(handle)
        ]
    return [row for row in earlier if row.get("iteration", math.inf) < history[0]["iteration"]] + history
