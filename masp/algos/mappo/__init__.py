"""MAPPO: multi-agent PPO with a shared actor and a centralized critic, for PettingZoo ParallelEnvs.

Follows Yu et al. 2022, "The Surprising Effectiveness of PPO in Cooperative Multi-Agent Games":
one actor shared by all agents (parameter sharing) acting on each agent's own observation, one critic
that sees the global state, GAE, clipped policy and value losses, value normalisation, advantage
normalisation, orthogonal initialisation, gradient clipping, and the paper's defaults (15 epochs, one
mini-batch, lr 5e-4, hidden 64).

Reading order, one file at a time:
  * ``config``: ``MAPPOConfig``, every knob of the trainer;
  * ``vec_env``: the environment contract (``inspect_env``, ``EnvSpec``, ``read_observations``) and
    the vectorised env copies, stepped in this process or in worker processes;
  * ``networks``: the actor, the critic and the value normaliser;
  * ``trainer``: ``MAPPO``, top to bottom: rollout, GAE, update, then cloning, the loop, checkpoints;
  * ``checkpoint``: the checkpoint file format, read without unpickling;
  * ``policy``: ``MAPPOPolicy`` (a trained actor behind the ``masp.core.episode`` policy contract) and
    ``evaluate_policy``;
  * ``fleet``: the run on masp's shuttle fleet from a training config, with its warm start from a planner
    (not imported here: it needs the planners);
  * ``batched``: the fleet's copies on the array core's batched face, behind the vec-env interface
    (``mappo.env_backend``; not imported here either).
"""

from .checkpoint import CHECKPOINT_FORMAT, CHECKPOINT_VERSION, convert_legacy_checkpoint
from .config import MAPPOConfig
from .networks import MASKED_LOGIT, Actor, Critic, ValueNormalizer
from .policy import MAPPOPolicy, evaluate_policy
from .trainer import MAPPO, Rollout, compute_gae, standardize_advantages
from .vec_env import EnvFn, EnvSpec, SubprocParallelVecEnv, SyncParallelVecEnv, VecStep, inspect_env, read_observations

__all__ = [
    "CHECKPOINT_FORMAT",
    "CHECKPOINT_VERSION",
    "MAPPO",
    "MASKED_LOGIT",
    "Actor",
    "Critic",
    "EnvFn",
    "EnvSpec",
    "MAPPOConfig",
    "MAPPOPolicy",
    "Rollout",
    "SubprocParallelVecEnv",
    "SyncParallelVecEnv",
    "ValueNormalizer",
    "VecStep",
    "compute_gae",
    "convert_legacy_checkpoint",
    "evaluate_policy",
    "inspect_env",
    "read_observations",
    "standardize_advantages",
]
