"""IPPO: independent PPO with one parameter-shared policy for every shuttle, on SuperSuit + SB3.

Each shuttle's observation is one sample of a shared SB3 ``PPO`` learner: SuperSuit turns the
parallel env into a vector env with one slot per shuttle and concatenates ``n_envs`` copies. The
critic sees only the shuttle's own observation (no centralized state), which is what separates it
from MAPPO. SB3's PPO has no action masking, so masked observations are reduced to their
``"observation"`` part.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

from masp.algos.cloning.recording import observation_part, observation_space_part
from masp.algos.sb3.ppo_settings import PPOSettings, check_rollout_memory, ppo_settings
from masp.core import validation
from masp.core.outputs import atomic_write
from masp.envs.shuttle.config import build_config
from masp.envs.shuttle.env import ShuttleParallelEnv
from masp.envs.shuttle.observation import observation_size


@dataclass
class IPPOConfig(PPOSettings):
    """The ``ippo:`` section: the PPO fields (``PPOSettings``; ``n_steps`` counts per vector slot, i.e. per
    shuttle of each env copy), with IPPO's defaults where they differ from SB3's, and the run's own."""

    n_steps: int = 256
    batch_size: int = 1024
    ent_coef: float = 0.01
    env: dict = field(default_factory=dict)
    total_timesteps: int = 200_000  # shuttle-steps (samples), as SB3 counts them
    n_envs: int = 4
    hidden_sizes: tuple[int, ...] = (64, 64)
    seed: int = 0

    def __post_init__(self) -> None:
        validation.plain_fields(self)  # numpy scalars kept as Python ones (ippo_config.json holds them)
        if isinstance(self.hidden_sizes, list):  # YAML gives lists
            self.hidden_sizes = tuple(self.hidden_sizes)
        validation.widths("ippo.hidden_sizes", self.hidden_sizes, empty_ok=True)  # []: a linear policy
        for name, limit in (
            ("total_timesteps", validation.TIMESTEPS),
            ("n_envs", validation.ENV_COPIES),
            ("n_steps", validation.ROLLOUT_STEPS),
            ("batch_size", validation.BATCH),
            ("n_epochs", validation.EPOCHS),
        ):
            validation.integer(f"ippo.{name}", getattr(self, name), 1, limit)
        validation.seed("ippo.seed", self.seed)
        for name in ("learning_rate", "clip_range"):
            validation.number(f"ippo.{name}", getattr(self, name), 0, open_low=True)
        validation.number("ippo.gamma", self.gamma, 0, 1, open_low=True)
        validation.number("ippo.gae_lambda", self.gae_lambda, 0, 1)
        validation.mapping("ippo.env", self.env)
        env = build_config(**self.env)
        check_rollout_memory(  # one vector slot per shuttle of each env copy
            self.n_steps * self.n_envs * env.n_shuttles,
            observation_size(env),
            {"ippo.n_steps": self.n_steps, "ippo.n_envs": self.n_envs, "env.n_shuttles": env.n_shuttles},
        )


class ObservationOnly(BaseParallelWrapper):
    """Drop the action mask from dict observations (SB3's PPO cannot use it)."""

    def observation_space(self, agent):
        return observation_space_part(self.env.observation_space(agent))

    def _strip(self, observations: dict) -> dict:
        return {agent: observation_part(observation) for agent, observation in observations.items()}

    def reset(self, seed=None, options=None):
        observations, infos = self.env.reset(seed=seed, options=options)
        return self._strip(observations), infos

    def step(self, actions):
        observations, *rest = self.env.step(actions)
        return (self._strip(observations), *rest)


def make_vec_env(config: IPPOConfig):
    import supersuit as ss

    env = ObservationOnly(ShuttleParallelEnv(**config.env))
    vec = ss.pettingzoo_env_to_vec_env_v1(env)
    return ss.concat_vec_envs_v1(vec, config.n_envs, num_cpus=0, base_class="stable_baselines3")


def train_ippo(config: IPPOConfig, run_dir: str | Path, progress: bool = True) -> Path:
    """Train and save ``run_dir/ippo_final.zip`` (an SB3 PPO model, loadable with ``policy:PATH``)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed

    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    vec = make_vec_env(config)
    # SuperSuit's ConcatVecEnv has no seed(), which PPO(seed=...) calls: seed the libraries and the
    # env copies directly.
    set_random_seed(config.seed)
    vec.venv.reset(seed=config.seed)
    model = PPO(
        "MlpPolicy",
        vec,
        **ppo_settings(config),
        policy_kwargs={"net_arch": list(config.hidden_sizes)},
        tensorboard_log=str(run_dir / "tb"),
        verbose=0,
    )
    model.learn(total_timesteps=config.total_timesteps, progress_bar=progress, tb_log_name="ippo")
    path = atomic_write(run_dir / "ippo_final.zip", model.save)
    atomic_write(run_dir / "ippo_config.json", lambda tmp: tmp.write_text(json.dumps(asdict(config), indent=2)))
    vec.close()
    return path


def shared_actions(model, observations: dict, agents: list[str], deterministic: bool = True) -> dict[str, int]:
    """One batched forward pass of the shared policy for every live shuttle."""
    batch = np.stack([observation_part(observations[a]) for a in agents])
    actions, _ = model.predict(batch, deterministic=deterministic)
    return {a: int(x) for a, x in zip(agents, actions)}
