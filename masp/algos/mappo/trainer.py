"""The MAPPO trainer, in the order one update runs: collect a rollout from the env copies, GAE on it,
then PPO epochs over it (clipped policy and value losses); behaviour cloning, the training loop and
checkpoints follow."""

from __future__ import annotations

import copy
import dataclasses
import math
import multiprocessing as mp
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F
from tqdm.auto import tqdm

from masp.algos.cloning import fitting
from masp.core.checkpoints import one_line

from .checkpoint import checkpoint_spec, read_checkpoint, write_checkpoint
from .config import RUNTIME_FIELDS, MAPPOConfig
from .networks import Actor, Critic, ValueNormalizer
from .policy import MAPPOPolicy
from .vec_env import EnvFn, EnvSpec, SubprocParallelVecEnv, SyncParallelVecEnv, inspect_env

# The batched copies of an env that has an array face: ``(n_envs, spec)`` -> an object with
# SyncParallelVecEnv's ``reset(seeds)``, ``step(actions)`` and ``close()`` (``batched.BatchedFleetVecEnv``).
BatchedEnvFn = Callable[[int, EnvSpec], Any]


def compute_gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    dones: torch.Tensor,
    last_values: torch.Tensor,
    gamma: float,
    gae_lambda: float,
) -> torch.Tensor:
    """Generalised advantage estimates, time on axis 0.

    ``dones[t]`` says the episode ended with transition t (its reward already holds any truncation
    bootstrap), so neither the next value nor later advantages flow back across it. ``values`` and
    ``last_values`` are in return units (denormalised).
    """
    advantages = torch.zeros_like(rewards)
    next_advantage = torch.zeros_like(last_values)
    next_value = last_values
    for t in reversed(range(rewards.shape[0])):
        not_done = 1.0 - dones[t].to(rewards.dtype)
        delta = rewards[t] + gamma * next_value * not_done - values[t]
        next_advantage = delta + gamma * gae_lambda * not_done * next_advantage
        advantages[t] = next_advantage
        next_value = values[t]
    return advantages


def standardize_advantages(advantages: torch.Tensor) -> torch.Tensor:
    """Zero mean and unit standard deviation over the whole rollout, as in the paper's code (not per
    mini-batch), so the size of a policy step does not depend on the reward scale."""
    return (advantages - advantages.mean()) / (advantages.std() + 1e-8)


def clipped_policy_loss(ratio: torch.Tensor, advantages: torch.Tensor, clip_coef: float) -> torch.Tensor:
    """PPO's clipped surrogate, negated to be minimised: the mean of
    ``-min(ratio * A, clip(ratio, 1 - clip_coef, 1 + clip_coef) * A)``. The clipped term is the smaller one
    only for a ratio above the range on a positive advantage or below it on a negative one: there the
    loss stops rewarding a further move."""
    clipped = ratio.clamp(1 - clip_coef, 1 + clip_coef)
    return -torch.min(ratio * advantages, clipped * advantages).mean()


def value_loss(
    values: torch.Tensor,
    old_values: torch.Tensor,
    targets: torch.Tensor,
    clip_coef: float | None,
    huber_delta: float | None,
) -> torch.Tensor:
    """The critic's loss, averaged: Huber with ``huber_delta`` (half the squared error when None) of values -
    targets. With ``clip_coef`` (value clipping) each sample takes the larger of that and the loss of the old
    value moved toward the new one by at most ``clip_coef``, so one update gains nothing by moving far."""
    loss = _error_loss(values - targets, huber_delta)
    if clip_coef is not None:
        clipped = old_values + (values - old_values).clamp(-clip_coef, clip_coef)
        loss = torch.max(loss, _error_loss(clipped - targets, huber_delta))
    return loss.mean()


def _error_loss(error: torch.Tensor, huber_delta: float | None) -> torch.Tensor:
    if huber_delta is None:
        return 0.5 * error.pow(2)
    return F.huber_loss(error, torch.zeros_like(error), reduction="none", delta=huber_delta)


class Rollout(NamedTuple):
    """One rollout, flattened to samples (n_steps * n_envs * n_agents) for the update."""

    actor_inputs: torch.Tensor
    masks: torch.Tensor
    critic_inputs: torch.Tensor
    actions: torch.Tensor
    log_probs: torch.Tensor
    values: torch.Tensor  # critic estimates in return units
    advantages: torch.Tensor
    returns: torch.Tensor  # advantages + values: the value targets
    rewards: torch.Tensor  # [n_steps, n_envs, n_agents], with truncation bootstraps folded in
    dones: torch.Tensor  # [n_steps, n_envs]
    episodes: list[dict]


class _MaskedActor:
    """The shared actor as ``cloning`` sees it: log-probabilities of its masked logits."""

    def __init__(self, actor: Actor) -> None:
        self.actor = actor

    def log_probabilities(self, observations: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
        return torch.log_softmax(self.actor(observations, masks), -1)

    def parameters(self):
        return self.actor.parameters()


class MAPPO:
    """MAPPO trainer. ``train()`` alternates ``collect_rollout()`` and ``learn()``.

    ``batched_env_fn``: the env's batched copies, which ``config.env_backend`` "auto" and "core" step in place
    of ``env_fn``'s copies (``batched.fleet_batched_factory`` makes the fleet's); ``env_fn`` still gives the spec.
    """

    def __init__(self, env_fn: EnvFn, config: MAPPOConfig | None = None, batched_env_fn: BatchedEnvFn | None = None):
        self.env_fn = env_fn
        self.config = cfg = config if config is not None else MAPPOConfig()
        if cfg.env_backend in ("core", "torch") and batched_env_fn is None:
            backend = cfg.env_backend
            raise ValueError(f"mappo.env_backend={backend!r} needs the env's batched face, and this env has none")
        self.batched_env_fn = batched_env_fn if cfg.env_backend != "objects" else None
        probe = env_fn()
        try:
            self.spec = inspect_env(probe)
        finally:
            probe.close()
        batch = cfg.n_steps * cfg.n_envs * self.spec.n_agents
        if cfg.n_minibatches > batch:
            raise ValueError(
                f"MAPPOConfig.n_minibatches ({cfg.n_minibatches}) exceeds the samples per "
                f"update (n_steps * n_envs * n_agents = {batch})"
            )
        self.device = torch.device(cfg.device)
        if cfg.torch_threads is not None:
            torch.set_num_threads(cfg.torch_threads)

        torch.manual_seed(cfg.seed)  # network initialisation
        # A private generator drives action sampling and mini-batch shuffling, so results do not depend
        # on whatever else uses torch's global RNG, and its state can go into checkpoints.
        self.rng = torch.Generator(device=self.device).manual_seed(cfg.seed)
        actor_in = self.spec.obs_dim + (self.spec.n_agents if cfg.actor_agent_id else 0)
        self.critic_dim = self.spec.state_dim + (
            self.spec.n_agents + self.spec.obs_dim if cfg.critic_input == "agent_specific" else 0
        )
        self.actor = Actor(actor_in, self.spec.n_actions, cfg.hidden_sizes, cfg.activation).to(self.device)
        self.critic = Critic(self.critic_dim, cfg.hidden_sizes, cfg.activation).to(self.device)
        # Separate optimisers as in the paper: each net has its own lr and gradient-norm budget.
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr, eps=cfg.adam_eps)
        self.critic_optimizer = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_lr, eps=cfg.adam_eps)
        self.value_normalizer = ValueNormalizer(cfg.value_normalization)
        self.agent_ids = torch.eye(self.spec.n_agents, device=self.device)

        self.global_step = 0  # env steps, summed over copies
        self.n_updates = 0
        self.n_episodes = 0
        self.demonstrations: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None  # set by clone()
        self.history: list[dict] = []  # one record per update since update 1 (restored by load)
        self.vec_env: Any = None  # SyncParallelVecEnv, SubprocParallelVecEnv or batched_env_fn's copies
        self._next: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # obs, masks, states

    # ---- inputs ---------------------------------------------------------------------------------

    def _actor_input(self, obs: torch.Tensor) -> torch.Tensor:
        """obs [..., A, obs_dim] -> actor input, with the agent one-hot appended if configured."""
        if not self.config.actor_agent_id:
            return obs
        return torch.cat([obs, self.agent_ids.expand(*obs.shape[:-1], -1)], dim=-1)

    def _critic_input(self, states: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        """states [..., state_dim], obs [..., A, obs_dim] -> critic input [..., A, critic_dim]."""
        shared = states.unsqueeze(-2).expand(*obs.shape[:-1], -1)
        if self.config.critic_input == "state":
            return shared
        return torch.cat([shared, self.agent_ids.expand(*obs.shape[:-1], -1), obs], dim=-1)

    def _tensor(self, x: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(x, device=self.device)

    # ---- environments ---------------------------------------------------------------------------

    def _make_vec_env(self) -> Any:
        cfg = self.config
        if self.batched_env_fn is not None:
            return self.batched_env_fn(cfg.n_envs, self.spec)
        if cfg.vectorization == "subproc":
            n_workers = cfg.n_workers or min(cfg.n_envs, mp.cpu_count())
            return SubprocParallelVecEnv(self.env_fn, cfg.n_envs, self.spec, n_workers, cfg.start_method)
        return SyncParallelVecEnv(self.env_fn, cfg.n_envs, self.spec)

    def _ensure_envs(self) -> None:
        cfg = self.config
        if self.vec_env is None:
            self.vec_env = self._make_vec_env()
        if self._next is None:
            # Copy i starts from seed + i. Checkpoints hold no env state (it could only be restored by
            # unpickling), so after a resume, or close(), episodes restart at first + i, first derived from
            # (seed, update): reproducible, though not the episodes an uninterrupted run was in. Consecutive
            # seeds both backends take (the batched face seeds copy i with s + i).
            first = (
                cfg.seed
                if self.n_updates == 0
                else int(np.random.SeedSequence([cfg.seed, self.n_updates]).generate_state(1)[0])
            )
            self._next = self.vec_env.reset([first + i for i in range(cfg.n_envs)])

    def close(self) -> None:
        if self.vec_env is not None:
            self.vec_env.close()
            self.vec_env = None
            self._next = None

    # ---- rollout --------------------------------------------------------------------------------

    @torch.no_grad()
    def collect_rollout(self) -> Rollout:
        """Step all env copies n_steps times with the current policy, then compute GAE."""
        cfg, spec = self.config, self.spec
        self._ensure_envs()
        steps, n_envs, n_agents = cfg.n_steps, cfg.n_envs, spec.n_agents
        obs_buf = torch.zeros(steps, n_envs, n_agents, spec.obs_dim, device=self.device)
        mask_buf = torch.zeros(steps, n_envs, n_agents, spec.n_actions, dtype=torch.bool, device=self.device)
        critic_buf = torch.zeros(steps, n_envs, n_agents, self.critic_dim, device=self.device)
        action_buf = torch.zeros(steps, n_envs, n_agents, dtype=torch.long, device=self.device)
        logp_buf = torch.zeros(steps, n_envs, n_agents, device=self.device)
        value_buf = torch.zeros(steps, n_envs, n_agents, device=self.device)
        reward_buf = torch.zeros(steps, n_envs, n_agents, device=self.device)
        done_buf = torch.zeros(steps, n_envs, dtype=torch.bool, device=self.device)
        episodes = []

        obs, masks, states = (self._tensor(x) for x in self._next)
        for t in range(steps):
            critic_in = self._critic_input(states, obs)
            logits = self.actor(self._actor_input(obs), masks)
            probs = torch.softmax(logits, dim=-1)
            actions = torch.multinomial(probs.reshape(-1, spec.n_actions), 1, generator=self.rng)
            actions = actions.reshape(n_envs, n_agents)
            obs_buf[t], mask_buf[t], critic_buf[t], action_buf[t] = obs, masks, critic_in, actions
            logp_buf[t] = torch.log_softmax(logits, dim=-1).gather(-1, actions.unsqueeze(-1)).squeeze(-1)
            value_buf[t] = self.critic(critic_in)

            # a vec env on tensors takes them where they are (on a GPU: no copy to the CPU and back)
            on_tensors = getattr(self.vec_env, "takes_tensors", False)
            result = self.vec_env.step(actions if on_tensors else actions.cpu().numpy())
            rewards = self._tensor(result.rewards)
            # A time limit is not part of the task: the return goes on past it, so the critic's value of
            # the state the episode was cut at is folded into the last reward. A termination has no future.
            cut = result.truncated & ~result.terminated
            if cut.any():
                final_in = self._critic_input(
                    self._tensor(result.final_states[cut]), self._tensor(result.final_obs[cut])
                )
                rewards[self._tensor(cut)] += cfg.gamma * self.value_normalizer.denormalize(self.critic(final_in))
            reward_buf[t] = rewards
            done_buf[t] = self._tensor(result.terminated | result.truncated)
            episodes.extend(result.episodes)
            self.global_step += n_envs
            obs, masks, states = self._tensor(result.obs), self._tensor(result.masks), self._tensor(result.states)
        self._next = (obs.cpu().numpy(), masks.cpu().numpy(), states.cpu().numpy())
        self.n_episodes += len(episodes)

        # GAE runs in return units, so the normalised critic outputs are mapped back first.
        values = self.value_normalizer.denormalize(value_buf)
        last_values = self.value_normalizer.denormalize(self.critic(self._critic_input(states, obs)))
        advantages = compute_gae(reward_buf, values, done_buf.unsqueeze(-1), last_values, cfg.gamma, cfg.gae_lambda)

        def flat(x: torch.Tensor) -> torch.Tensor:  # [steps, envs, agents, ...] -> [samples, ...]
            return x.reshape(steps * n_envs * n_agents, *x.shape[3:])

        return Rollout(
            flat(self._actor_input(obs_buf)),
            flat(mask_buf),
            flat(critic_buf),
            flat(action_buf),
            flat(logp_buf),
            flat(values),
            flat(advantages),
            flat(advantages + values),
            reward_buf,
            done_buf,
            episodes,
        )

    # ---- update ---------------------------------------------------------------------------------

    def learn(self, rollout: Rollout) -> dict[str, float]:
        """PPO epochs over one rollout. Returns the update's mean losses and diagnostics."""
        cfg = self.config
        # Targets are normalised with statistics that include this rollout's returns. The old value
        # predictions (for value clipping) are re-expressed under the same statistics so that the clip
        # compares like with like.
        self.value_normalizer.update(rollout.returns)
        targets = self.value_normalizer.normalize(rollout.returns)
        old_values = self.value_normalizer.normalize(rollout.values)
        advantages = standardize_advantages(rollout.advantages) if cfg.normalize_advantages else rollout.advantages
        value_clip = cfg.value_clip_coef if cfg.clip_value_loss else None

        sums = defaultdict(float)
        n_batches = 0
        for _ in range(cfg.n_epochs):
            order = torch.randperm(len(advantages), generator=self.rng, device=self.device)
            for idx in torch.tensor_split(order, cfg.n_minibatches):
                logits = self.actor(rollout.actor_inputs[idx], rollout.masks[idx])
                log_probs_all = torch.log_softmax(logits, dim=-1)
                log_probs = log_probs_all.gather(-1, rollout.actions[idx].unsqueeze(-1)).squeeze(-1)
                entropy = -(log_probs_all.exp() * log_probs_all).sum(-1).mean()
                log_ratio = log_probs - rollout.log_probs[idx]
                ratio = log_ratio.exp()
                adv = advantages[idx]
                policy_loss = clipped_policy_loss(ratio, adv, cfg.clip_coef)
                actor_loss = policy_loss - cfg.ent_coef * entropy
                if cfg.bc_coef:
                    demo = torch.randint(
                        len(self.demonstrations[2]), (len(idx),), generator=self.rng, device=self.device
                    )
                    bc_loss = F.cross_entropy(
                        self.actor(self.demonstrations[0][demo], self.demonstrations[1][demo]),
                        self.demonstrations[2][demo],
                    )
                    actor_loss = actor_loss + cfg.bc_coef * bc_loss
                    sums["bc_loss"] += bc_loss.item()
                self.actor_optimizer.zero_grad()
                actor_loss.backward()
                actor_grad = nn.utils.clip_grad_norm_(self.actor.parameters(), cfg.max_grad_norm)
                if self.n_updates >= cfg.critic_warmup_updates:
                    self.actor_optimizer.step()

                values = self.critic(rollout.critic_inputs[idx])
                critic_loss = value_loss(values, old_values[idx], targets[idx], value_clip, cfg.huber_delta)
                self.critic_optimizer.zero_grad()
                critic_loss.backward()
                critic_grad = nn.utils.clip_grad_norm_(self.critic.parameters(), cfg.max_grad_norm)
                self.critic_optimizer.step()

                with torch.no_grad():
                    sums["policy_loss"] += policy_loss.item()
                    sums["value_loss"] += critic_loss.item()
                    sums["entropy"] += entropy.item()
                    sums["approx_kl"] += ((ratio - 1) - log_ratio).mean().item()  # Schulman's k3 estimator
                    sums["clip_fraction"] += ((ratio - 1).abs() > cfg.clip_coef).float().mean().item()
                    sums["actor_grad_norm"] += actor_grad.item()
                    sums["critic_grad_norm"] += critic_grad.item()
                n_batches += 1
        stats = {key: value / n_batches for key, value in sums.items()}
        return_var = rollout.returns.var().item()
        stats["explained_variance"] = (
            float("nan") if return_var == 0 else 1.0 - (rollout.returns - rollout.values).var().item() / return_var
        )
        return stats

    def clone(
        self,
        observations: np.ndarray,
        masks: np.ndarray,
        actions: np.ndarray,
        epochs: int,
        batch_size: int,
        lr: float,
        anneal_lr: bool = False,
    ) -> float:
        """Behaviour cloning: fit the shared actor to an expert's actions by maximum likelihood.

        ``observations`` (steps, agents, obs_dim), ``masks`` (steps, agents, n_actions) and
        ``actions`` (steps, agents), one row per joint step. Returns the share of the expert's
        actions the actor's most likely action matches afterwards. The actor's PPO optimiser is
        untouched: cloning uses its own. ``anneal_lr``: the rate falls linearly to 0 over the epochs.
        """
        obs, mask, target = self._demonstration_tensors(observations, masks, actions)
        if not (len(obs) == len(mask) == len(target)):
            raise ValueError(f"clone: {len(obs)} observations, {len(mask)} masks and {len(target)} actions")
        if not bool(mask.gather(1, target[:, None]).all()):
            raise ValueError("clone: some expert actions are forbidden by their action mask")
        self.demonstrations = (obs, mask, target)  # for the bc_coef loss
        settings = fitting.FitSettings(
            epochs,
            batch_size,
            lr,
            self.config.max_grad_norm,
            anneal_lr=anneal_lr,
            adam_eps=self.config.adam_eps,
            progress=self.config.progress_bar,
        )
        return fitting.fit(_MaskedActor(self.actor), obs, mask, target, settings, self.rng)

    def agreement(self, observations: np.ndarray, masks: np.ndarray, actions: np.ndarray) -> float:
        """The share of ``actions`` (shaped as for ``clone``) that the actor's most likely action matches."""
        return self._agreement(*self._demonstration_tensors(observations, masks, actions))

    def _demonstration_tensors(self, observations, masks, actions) -> tuple[torch.Tensor, ...]:
        """(steps, agents, ...) arrays as flat per-sample actor inputs, masks and targets."""
        return (
            self._actor_input(self._tensor(np.asarray(observations, np.float32))).flatten(0, 1),
            self._tensor(np.asarray(masks, bool)).flatten(0, 1),
            self._tensor(np.asarray(actions, np.int64)).flatten(),
        )

    def _agreement(self, obs: torch.Tensor, mask: torch.Tensor, target: torch.Tensor) -> float:
        return fitting.agreement(_MaskedActor(self.actor), obs, mask, target)

    # ---- training loop --------------------------------------------------------------------------

    @property
    def steps_per_update(self) -> int:
        return self.config.n_steps * self.config.n_envs

    def train(self, total_timesteps: int | None = None, resume_from: str | Path | None = None) -> list[dict]:
        """Train until ``total_timesteps`` env steps (default: config.total_timesteps).

        ``resume_from`` loads a checkpoint first and continues from its counters and weights, with fresh
        episodes (see ``_ensure_envs``). The learning-rate schedule always spans config.total_timesteps,
        so stopping early and resuming follows the same schedule. Returns one record per update of the
        whole run (losses, diagnostics, episode statistics), those before a resume from the checkpoint.
        """
        cfg = self.config
        if resume_from is not None:
            self.load(resume_from)
        if cfg.bc_coef and self.demonstrations is None:
            raise ValueError("MAPPOConfig.bc_coef > 0 needs demonstrations: call clone() before train()")
        total = cfg.total_timesteps if total_timesteps is None else total_timesteps
        end_update = math.ceil(total / self.steps_per_update)
        schedule_updates = math.ceil(cfg.total_timesteps / self.steps_per_update)
        writer = _summary_writer(cfg.log_dir)
        bar = tqdm(
            total=end_update * self.steps_per_update,
            initial=self.global_step,
            unit="step",
            disable=not cfg.progress_bar,
            dynamic_ncols=True,
        )
        try:
            while self.n_updates < end_update:
                if cfg.anneal_lr:
                    fraction = max(0.0, 1.0 - self.n_updates / schedule_updates)
                    self.actor_optimizer.param_groups[0]["lr"] = fraction * cfg.actor_lr
                    self.critic_optimizer.param_groups[0]["lr"] = fraction * cfg.critic_lr
                start = time.perf_counter()
                rollout = self.collect_rollout()
                rollout_end = time.perf_counter()
                stats = self.learn(rollout)
                self.n_updates += 1
                record = self._record(stats, rollout, rollout_end - start, time.perf_counter() - rollout_end)
                self.history.append(record)
                if writer is not None:
                    for key, value in record.items():
                        if key not in ("update", "global_step"):
                            writer.add_scalar(key, value, self.global_step)
                bar.update(self.steps_per_update)
                if "episode/return" in record:
                    bar.set_postfix(ret=f"{record['episode/return']:.2f}", kl=f"{stats['approx_kl']:.4f}")
                if cfg.checkpoint_dir and cfg.checkpoint_every and self.n_updates % cfg.checkpoint_every == 0:
                    self.save(Path(cfg.checkpoint_dir) / f"update_{self.n_updates:06d}.pt")
            if cfg.checkpoint_dir:
                self.save(Path(cfg.checkpoint_dir) / "last.pt")
        finally:
            bar.close()
            if writer is not None:
                writer.close()
        return self.history

    def _record(self, stats: dict, rollout: Rollout, rollout_time: float, learn_time: float) -> dict:
        record = {"update": self.n_updates, "global_step": self.global_step}
        record.update({f"losses/{k}": v for k, v in stats.items()})
        record["charts/actor_lr"] = self.actor_optimizer.param_groups[0]["lr"]
        record["charts/env_steps_per_s"] = self.steps_per_update / rollout_time  # while collecting
        # Agent-steps trained on per second of the whole update (collection + PPO epochs).
        record["charts/samples_per_s"] = len(rollout.advantages) / (rollout_time + learn_time)
        if rollout.episodes:
            record["episode/return"] = float(np.mean([ep["return"] for ep in rollout.episodes]))
            record["episode/length"] = float(np.mean([ep["length"] for ep in rollout.episodes]))
            metrics = defaultdict(list)
            for ep in rollout.episodes:
                for key, value in ep["metrics"].items():
                    metrics[key].append(value)
            record.update({f"episode_metrics/{k}": float(np.mean(v)) for k, v in metrics.items()})
        return record

    # ---- checkpoints ----------------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        """Write networks, optimisers, value normaliser, counters, RNG and the update records, as tensors
        and plain containers only (``CHECKPOINT_FORMAT``), so that loading it cannot run code."""
        write_checkpoint(
            path,
            {
                "config": dataclasses.asdict(self.config),
                "spec": dataclasses.asdict(self.spec),
                "actor": self.actor.state_dict(),
                "critic": self.critic.state_dict(),
                "actor_optimizer": self.actor_optimizer.state_dict(),
                "critic_optimizer": self.critic_optimizer.state_dict(),
                "value_normalizer": self.value_normalizer.state_dict(),
                "rng": self.rng.get_state(),
                "counters": {
                    "global_step": self.global_step,
                    "n_updates": self.n_updates,
                    "n_episodes": self.n_episodes,
                },
                "history": self.history,
            },
        )

    def load(self, path: str | Path) -> None:
        """Restore a checkpoint written by ``save``; the config must match except runtime fields. The env
        copies restart their episodes (checkpoints hold no env state)."""
        checkpoint = read_checkpoint(path)
        mine = dataclasses.asdict(self.config)
        theirs = checkpoint["config"]
        differing = sorted(
            k for k in mine if k not in RUNTIME_FIELDS and _as_tuple(mine[k]) != _as_tuple(theirs.get(k))
        )
        if differing:
            raise ValueError(
                f"checkpoint {path} was trained with a different config: "
                + ", ".join(f"{k}={theirs.get(k)!r} (here {mine[k]!r})" for k in differing)
            )
        if checkpoint_spec(checkpoint, path) != self.spec:
            raise ValueError(f"checkpoint {path} was trained on a different environment: {checkpoint['spec']}")
        try:
            self.actor.load_state_dict(checkpoint["actor"])
            self.critic.load_state_dict(checkpoint["critic"])
            self.actor_optimizer.load_state_dict(checkpoint["actor_optimizer"])
            self.critic_optimizer.load_state_dict(checkpoint["critic_optimizer"])
            self.value_normalizer.load_state_dict(checkpoint["value_normalizer"])
            self.rng.set_state(checkpoint["rng"])
            counters = checkpoint["counters"]
            self.global_step, self.n_updates, self.n_episodes = (
                int(counters["global_step"]),
                int(counters["n_updates"]),
                int(counters["n_episodes"]),
            )
        except (RuntimeError, KeyError, TypeError, ValueError) as err:
            raise ValueError(f"checkpoint {path} is damaged ({one_line(err)})") from None
        self.history = list(checkpoint["history"])
        self.close()

    def policy(self, deterministic: bool = False) -> MAPPOPolicy:
        """A frozen copy of the current actor, wrapped for evaluation."""
        return MAPPOPolicy(copy.deepcopy(self.actor).cpu(), self.spec, self.config.actor_agent_id, deterministic)


def _as_tuple(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def _summary_writer(log_dir: str | None) -> Any:
    if log_dir is None:
        return None
    from torch.utils.tensorboard import SummaryWriter  # imported lazily: it is slow and optional

    return SummaryWriter(log_dir)
