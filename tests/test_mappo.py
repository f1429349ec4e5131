"""Tests for masp.algos.mappo on a tiny deterministic cooperative env (agents walk to targets on a line)."""

from __future__ import annotations

import functools
import math
from typing import ClassVar

import numpy as np
import pytest
import torch
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from masp.algos.mappo import (
    MAPPO,
    EnvSpec,
    MAPPOConfig,
    MAPPOPolicy,
    ValueNormalizer,
    compute_gae,
    evaluate_policy,
    inspect_env,
    standardize_advantages,
)
from masp.core.episode import RandomPolicy, play_episode

LEFT, STAY, RIGHT = 0, 1, 2


class LineTargets(ParallelEnv):
    """Each agent sits on a cell of a line and must reach its own target cell.

    Shared reward each step: minus the mean distance to target (scaled to [-1, 0]); +1 and termination
    once every agent is on its target; truncation after ``max_steps``. With ``masked``, observations are
    dicts and the mask forbids walking off the line and standing still off target. With
    ``strict_masks`` a masked action raises, so a trainer that ignores masks fails loudly.
    """

    metadata: ClassVar[dict] = {"name": "line_targets_v0"}

    def __init__(self, n_agents=2, size=5, max_steps=10, masked=False, strict_masks=False, forbid_all=None):
        self.possible_agents = [f"agent_{i}" for i in range(n_agents)]
        self.size, self.max_steps = size, max_steps
        self.masked, self.strict_masks = masked, strict_masks
        self.forbid_all = forbid_all  # (agent, episode step) whose mask forbids everything
        self.np_random, _ = seeding.np_random(None)
        obs_box = spaces.Box(0.0, 1.0, (2 * size,), np.float32)
        self._obs_space = (
            spaces.Dict({"observation": obs_box, "action_mask": spaces.MultiBinary(3)}) if masked else obs_box
        )
        self.state_space = spaces.Box(0.0, 1.0, (2 * size * n_agents,), np.float32)
        self.agents = []

    def observation_space(self, agent):
        return self._obs_space

    def action_space(self, agent):
        return spaces.Discrete(3)

    def _mask(self, k, agent):
        mask = np.ones(3, dtype=np.int8)
        mask[LEFT] = self.pos[k] > 0
        mask[RIGHT] = self.pos[k] < self.size - 1
        mask[STAY] = self.pos[k] == self.target[k]
        if self.forbid_all == (agent, self.t):
            mask[:] = 0
        return mask

    def _observations(self):
        out = {}
        for k, agent in enumerate(self.possible_agents):
            obs = np.zeros(2 * self.size, dtype=np.float32)
            obs[self.pos[k]] = 1.0
            obs[self.size + self.target[k]] = 1.0
            out[agent] = {"observation": obs, "action_mask": self._mask(k, agent)} if self.masked else obs
        return out

    def state(self):
        obs = self._observations()
        return np.concatenate([obs[a]["observation"] if self.masked else obs[a] for a in self.possible_agents])

    def reset(self, seed=None, options=None):
        if seed is not None:
            self.np_random, _ = seeding.np_random(seed)
        n = len(self.possible_agents)
        self.pos = self.np_random.integers(0, self.size, n)
        self.target = self.np_random.integers(0, self.size, n)
        while np.array_equal(self.pos, self.target):
            self.target = self.np_random.integers(0, self.size, n)
        self.t = 0
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {} for a in self.agents}

    def step(self, actions):
        for k, agent in enumerate(self.possible_agents):
            if self.strict_masks and not self._mask(k, agent)[actions[agent]]:
                raise AssertionError(f"masked action {actions[agent]} taken by {agent} at step {self.t}")
            self.pos[k] = np.clip(self.pos[k] + actions[agent] - 1, 0, self.size - 1)
        self.t += 1
        success = bool(np.array_equal(self.pos, self.target))
        reward = -float(np.abs(self.pos - self.target).mean()) / (self.size - 1) + (1.0 if success else 0.0)
        truncated = not success and self.t >= self.max_steps
        obs = self._observations()
        infos = {a: {} for a in self.agents}
        if success or truncated:
            for k, agent in enumerate(self.agents):
                infos[agent]["episode"] = {
                    "metrics": {"on_target": float(self.pos[k] == self.target[k]), "note": "not numeric, not logged"}
                }
            self.agents = []
        names = self.possible_agents
        return (
            obs,
            dict.fromkeys(names, reward),
            dict.fromkeys(names, success),
            dict.fromkeys(names, truncated),
            infos,
        )


def small_config(**overrides):
    base = {"total_timesteps": 4 * 8 * 16, "n_envs": 4, "n_steps": 16, "n_epochs": 4, "seed": 3, "progress_bar": False}
    return MAPPOConfig(**{**base, **overrides})


def params(trainer):
    return [p.detach().clone() for p in [*trainer.actor.parameters(), *trainer.critic.parameters()]]


def without_timing(history):
    """Training records minus the throughput figures, which vary from run to run."""
    return [{k: v for k, v in record.items() if "per_s" not in k} for record in history]


# --------------------------------------------------------------------------------------------------
# Learning
# --------------------------------------------------------------------------------------------------


def test_learns_to_beat_random_policy():
    env_fn = functools.partial(LineTargets, n_agents=2, size=5, max_steps=10)
    config = MAPPOConfig(total_timesteps=12_000, n_envs=8, n_steps=25, n_epochs=10, seed=0, progress_bar=False)
    trainer = MAPPO(env_fn, config)
    trainer.train()
    trainer.close()
    random_return = evaluate_policy(env_fn, RandomPolicy(), n_episodes=100, seed=1000)
    trained_return = evaluate_policy(env_fn, trainer.policy(deterministic=True), n_episodes=100, seed=1000)
    # Random walkers rarely meet their targets (about -3.3); walking straight there scores about +0.3.
    assert trained_return > random_return + 2.0, (random_return, trained_return)


def test_learns_with_action_masks_agent_ids_and_agent_specific_critic():
    env_fn = functools.partial(LineTargets, masked=True, strict_masks=True)
    config = MAPPOConfig(
        total_timesteps=8_000,
        n_envs=8,
        n_steps=25,
        n_epochs=10,
        seed=1,
        progress_bar=False,
        critic_input="agent_specific",
        actor_agent_id=True,
        activation="tanh",
    )
    trainer = MAPPO(env_fn, config)
    trainer.train()
    trainer.close()
    random_return = evaluate_policy(env_fn, RandomPolicy(), n_episodes=100, seed=1000)
    trained_return = evaluate_policy(env_fn, trainer.policy(deterministic=False), n_episodes=100, seed=1000)
    assert trained_return > random_return + 1.0, (random_return, trained_return)


# --------------------------------------------------------------------------------------------------
# Reproducibility and checkpoints
# --------------------------------------------------------------------------------------------------


def test_same_seed_gives_identical_runs_and_other_seed_differs():
    runs = []
    for seed in (5, 5, 6):
        trainer = MAPPO(LineTargets, small_config(seed=seed))
        runs.append((trainer.train(), params(trainer)))
        trainer.close()
    (hist_a, params_a), (hist_b, params_b), (_, params_c) = runs
    assert without_timing(hist_a) == without_timing(hist_b)
    assert all(torch.equal(p, q) for p, q in zip(params_a, params_b))
    assert not all(torch.equal(p, q) for p, q in zip(params_a, params_c))


def test_resume_restores_the_trainer_and_restarts_episodes_at_a_seed_of_the_update(tmp_path):
    # Checkpoints hold no env state, so a resumed run equals an uninterrupted one whose episodes restart
    # (close() drops the env copies) at the same update: everything else is restored exactly.
    config = small_config(total_timesteps=4 * 4 * 16, anneal_lr=True)
    straight = MAPPO(LineTargets, config)
    straight.train(total_timesteps=2 * 4 * 16)
    straight.close()
    straight_history = straight.train()
    straight.close()

    first = MAPPO(LineTargets, config)
    first.train(total_timesteps=2 * 4 * 16)
    first.save(tmp_path / "half.pt")
    first.close()

    resumed = MAPPO(LineTargets, config)
    resumed_history = resumed.train(resume_from=tmp_path / "half.pt")
    resumed.close()

    assert all(torch.equal(p, q) for p, q in zip(params(straight), params(resumed)))
    assert resumed.global_step == straight.global_step == 4 * 4 * 16
    assert resumed.n_updates == 4
    # The records of the whole run, the first two from the checkpoint.
    assert [r["update"] for r in resumed_history] == [1, 2, 3, 4]
    assert without_timing(resumed_history) == without_timing(straight_history)


def test_save_load_round_trip_restores_everything(tmp_path):
    trainer = MAPPO(LineTargets, small_config())
    trainer.train()
    trainer.save(tmp_path / "ckpt.pt")
    trainer.close()

    restored = MAPPO(LineTargets, small_config())
    restored.load(tmp_path / "ckpt.pt")
    assert all(torch.equal(p, q) for p, q in zip(params(trainer), params(restored)))
    for opt_a, opt_b in (
        (trainer.actor_optimizer, restored.actor_optimizer),
        (trainer.critic_optimizer, restored.critic_optimizer),
    ):
        state_a, state_b = opt_a.state_dict()["state"], opt_b.state_dict()["state"]
        assert state_a.keys() == state_b.keys()
        for key in state_a:
            assert all(torch.equal(state_a[key][k], state_b[key][k]) for k in state_a[key])
    assert restored.value_normalizer.state_dict() == trainer.value_normalizer.state_dict()
    assert (restored.global_step, restored.n_updates, restored.n_episodes) == (
        trainer.global_step,
        trainer.n_updates,
        trainer.n_episodes,
    )
    assert torch.equal(restored.rng.get_state(), trainer.rng.get_state())

    # The checkpoint alone (no env, no trainer) gives the same greedy actions.
    env = LineTargets()
    observations, infos = env.reset(seed=0)
    from_file = MAPPOPolicy.from_checkpoint(tmp_path / "ckpt.pt", deterministic=True)
    assert from_file.act(observations, infos) == trainer.policy(deterministic=True).act(observations, infos)
    restored.close()


def test_load_rejects_a_checkpoint_from_another_config(tmp_path):
    trainer = MAPPO(LineTargets, small_config())
    trainer.save(tmp_path / "ckpt.pt")
    with pytest.raises(ValueError, match="hidden_sizes"):
        MAPPO(LineTargets, small_config(hidden_sizes=(32,))).load(tmp_path / "ckpt.pt")
    # Runtime fields such as the budget may change between runs.
    MAPPO(LineTargets, small_config(total_timesteps=10_000)).load(tmp_path / "ckpt.pt")


def test_sync_and_subprocess_vectorization_give_identical_results():
    histories = []
    for vectorization in ("sync", "subproc"):
        trainer = MAPPO(LineTargets, small_config(vectorization=vectorization, n_workers=2, total_timesteps=2 * 4 * 16))
        try:
            histories.append(([h["losses/value_loss"] for h in trainer.train()], params(trainer)))
        finally:
            trainer.close()
    assert histories[0][0] == histories[1][0]
    assert all(torch.equal(p, q) for p, q in zip(histories[0][1], histories[1][1]))


# --------------------------------------------------------------------------------------------------
# Action masks
# --------------------------------------------------------------------------------------------------


def test_masked_actions_are_never_sampled():
    # strict_masks makes the env itself raise on any masked action during the rollouts.
    trainer = MAPPO(functools.partial(LineTargets, masked=True, strict_masks=True), small_config())
    trainer.train()
    rollout = trainer.collect_rollout()
    assert rollout.masks[torch.arange(len(rollout.actions)), rollout.actions].all()
    trainer.close()

    env = LineTargets(masked=True, strict_masks=True)
    policy = trainer.policy(deterministic=False)
    for episode in range(20):
        play_episode(env, policy, seed=episode)


def test_mask_that_forbids_every_action_raises_naming_agent_and_step():
    trainer = MAPPO(functools.partial(LineTargets, masked=True, forbid_all=("agent_1", 3)), small_config())
    with pytest.raises(ValueError, match=r"episode step 3.*agent_1.*forbids every action"):
        trainer.collect_rollout()
    trainer.close()


# --------------------------------------------------------------------------------------------------
# GAE, value normalisation, truncation bootstrap
# --------------------------------------------------------------------------------------------------


def test_compute_gae_matches_hand_computation():
    gamma, lam = 0.9, 0.8
    rewards = torch.tensor([1.0, 0.0, 2.0])
    values = torch.tensor([0.5, 0.4, 0.3])
    dones = torch.tensor([False, True, False])  # the episode ends with transition 1
    last_value = torch.tensor(0.2)
    # t=2: delta = 2 + 0.9*0.2 - 0.3 = 1.88                     A2 = 1.88
    # t=1: done, so delta = 0 - 0.4 and nothing flows back       A1 = -0.4
    # t=0: delta = 1 + 0.9*0.4 - 0.5 = 0.86                     A0 = 0.86 + 0.9*0.8*(-0.4) = 0.572
    advantages = compute_gae(rewards, values, dones, last_value, gamma, lam)
    assert torch.allclose(advantages, torch.tensor([0.572, -0.4, 1.88]))

    # Batched axes broadcast: two envs, the second never done.
    rewards2 = torch.stack([rewards, rewards], dim=1)
    values2 = torch.stack([values, values], dim=1)
    dones2 = torch.stack([dones, torch.zeros(3, dtype=torch.bool)], dim=1)
    adv2 = compute_gae(rewards2, values2, dones2, torch.tensor([0.2, 0.2]), gamma, lam)
    assert torch.allclose(adv2[:, 0], advantages)
    d2, d1, d0 = 1.88, 0.0 + 0.9 * 0.3 - 0.4, 0.86
    assert torch.allclose(adv2[:, 1], torch.tensor([d0 + 0.72 * (d1 + 0.72 * d2), d1 + 0.72 * d2, d2]))


def test_value_normalizer_matches_hand_computation():
    norm = ValueNormalizer()
    norm.update(torch.tensor([1.0, 2.0, 3.0]))
    assert norm.mean == pytest.approx(2.0) and norm.var == pytest.approx(2 / 3)
    norm.update(torch.tensor([5.0]))
    # All four returns: mean 2.75, population variance (3.0625 + 0.5625 + 0.0625 + 5.0625) / 4 = 2.1875.
    assert norm.mean == pytest.approx(2.75) and norm.var == pytest.approx(2.1875) and norm.count == 4
    x = torch.tensor([5.0, -1.0], dtype=torch.float64)
    assert torch.allclose(norm.normalize(x), (x - 2.75) / math.sqrt(2.1875 + 1e-8))
    assert torch.allclose(norm.denormalize(norm.normalize(x)), x)
    off = ValueNormalizer(enabled=False)
    off.update(x)
    assert torch.equal(off.normalize(x), x) and torch.equal(off.denormalize(x), x)


def test_standardize_advantages_matches_hand_computation():
    advantages = torch.tensor([1.0, 2.0, 3.0, 6.0])  # mean 3, sample variance (4 + 1 + 0 + 9) / 3
    expected = (advantages - 3.0) / (math.sqrt(14 / 3) + 1e-8)
    assert torch.allclose(standardize_advantages(advantages), expected)


@pytest.mark.parametrize("n_minibatches", [1, 2])
@pytest.mark.parametrize("normalize", [True, False])
def test_policy_loss_is_the_clipped_surrogate_of_the_advantages_standardized_over_the_rollout(normalize, n_minibatches):
    # One epoch over a rollout whose advantages and policy ratios (new / old probability of the action
    # taken) are set by hand, so the policy loss the update reports follows from PPO's formula alone.
    # A critic warm-up update leaves the actor as it is, so every mini-batch sees those ratios.
    config = small_config(
        n_envs=1,
        n_steps=4,
        n_epochs=1,
        n_minibatches=n_minibatches,
        critic_warmup_updates=1,
        normalize_advantages=normalize,
    )
    trainer = MAPPO(LineTargets, config)
    rollout = trainer.collect_rollout()
    trainer.close()
    advantages = torch.tensor([3.0, -1.0, 0.5, 2.0, -4.0, 1.0, 6.0, -2.5])
    ratios = torch.tensor([0.5, 0.9, 1.0, 1.1, 1.5, 0.7, 1.3, 1.0])  # some outside the clip range [0.8, 1.2]
    with torch.no_grad():
        log_probs = torch.log_softmax(trainer.actor(rollout.actor_inputs, rollout.masks), -1)
    taken = log_probs.gather(-1, rollout.actions.unsqueeze(-1)).squeeze(-1)
    rollout = rollout._replace(log_probs=taken - ratios.log(), advantages=advantages)
    # The update's mini-batches: the first permutation its generator draws.
    order = torch.randperm(len(advantages), generator=torch.Generator().set_state(trainer.rng.get_state()))

    used = (advantages - advantages.mean()) / advantages.std() if normalize else advantages
    low, high = 1 - config.clip_coef, 1 + config.clip_coef
    expected = np.mean(
        [
            -torch.min(ratios[idx] * used[idx], ratios[idx].clamp(low, high) * used[idx]).mean().item()
            for idx in torch.tensor_split(order, n_minibatches)
        ]
    )
    assert trainer.learn(rollout)["policy_loss"] == pytest.approx(expected, rel=1e-5)


class ZeroReward(LineTargets):
    """Reward 0 always, constant global state, episode ends by truncation or by termination at max_steps."""

    def __init__(self, end_by="truncation"):
        super().__init__(max_steps=4)
        self.end_by = end_by

    def state(self):
        return np.ones(self.state_space.shape, dtype=np.float32)

    def step(self, actions):
        obs, _, _, _, infos = super().step({a: STAY for a in actions})
        end = self.t >= self.max_steps
        self.agents = [] if end else self.agents
        names = self.possible_agents
        return (
            obs,
            dict.fromkeys(names, 0.0),
            dict.fromkeys(names, end and self.end_by == "termination"),
            dict.fromkeys(names, end and self.end_by == "truncation"),
            infos,
        )


@pytest.mark.parametrize("end_by", ["truncation", "termination"])
def test_rollout_denormalises_values_and_bootstraps_only_at_truncation(end_by):
    trainer = MAPPO(functools.partial(ZeroReward, end_by), small_config(n_steps=10, gamma=0.9))
    trainer.value_normalizer.load_state_dict({"mean": 3.0, "var": 4.0, "count": 100})
    rollout = trainer.collect_rollout()
    trainer.close()
    with torch.no_grad():
        raw = trainer.critic(rollout.critic_inputs)
        constant_state_value = trainer.critic(torch.ones(1, trainer.spec.state_dim)).item()
    std = math.sqrt(4.0 + 1e-8)
    assert torch.allclose(rollout.values, raw * std + 3.0)  # GAE sees values in return units

    ended = rollout.dones.unsqueeze(-1).expand_as(rollout.rewards)
    assert ended.sum() == 4 * 2 * 2  # steps 4 and 8 of each env copy, both agents
    assert torch.all(rollout.rewards[~ended] == 0.0)
    expected = 0.9 * (constant_state_value * std + 3.0) if end_by == "truncation" else 0.0
    assert torch.allclose(rollout.rewards[ended], torch.full((16,), expected))


# --------------------------------------------------------------------------------------------------
# Logging, policy wrapper, schedule
# --------------------------------------------------------------------------------------------------


def test_tensorboard_logs_losses_episodes_and_numeric_info_metrics(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    trainer = MAPPO(LineTargets, small_config(log_dir=str(tmp_path / "tb")))
    trainer.train()
    trainer.close()
    tags = set(EventAccumulator(str(tmp_path / "tb")).Reload().Tags()["scalars"])
    for tag in (
        "episode/return",
        "episode/length",
        "losses/policy_loss",
        "losses/value_loss",
        "losses/entropy",
        "losses/approx_kl",
        "losses/clip_fraction",
        "losses/explained_variance",
        "episode_metrics/on_target",
        "charts/env_steps_per_s",
    ):
        assert tag in tags, tag
    assert "episode_metrics/note" not in tags


def test_policy_wrapper_and_evaluation_interface():
    trainer = MAPPO(LineTargets, small_config(actor_agent_id=True))
    env = LineTargets()
    observations, infos = env.reset(seed=0)
    greedy = trainer.policy(deterministic=True)
    actions = greedy.act(observations, infos)
    assert set(actions) == set(env.possible_agents) and all(isinstance(a, int) for a in actions.values())
    sampled = trainer.policy(deterministic=False)
    sampled.reset(env, 7)
    first = [sampled.act(observations, infos) for _ in range(10)]
    sampled.reset(env, 7)
    assert first == [sampled.act(observations, infos) for _ in range(10)]
    value = evaluate_policy(LineTargets, greedy, n_episodes=3)
    assert isinstance(value, float) and -10.0 <= value <= 1.0
    assert value == evaluate_policy(LineTargets, greedy, n_episodes=3)


def test_linear_lr_decay():
    trainer = MAPPO(LineTargets, small_config(anneal_lr=True, total_timesteps=4 * 4 * 16, actor_lr=1e-3))
    lrs = [h["charts/actor_lr"] for h in trainer.train()]
    trainer.close()
    assert lrs == pytest.approx([1e-3, 0.75e-3, 0.5e-3, 0.25e-3])


# --------------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "field, value",
    [
        ("total_timesteps", 0),
        ("n_envs", 0),
        ("n_steps", -1),
        ("n_epochs", 1.5),
        ("n_minibatches", 0),
        ("vectorization", "threads"),
        ("n_workers", 0),
        ("torch_threads", 0),
        ("start_method", "teleport"),
        ("gamma", 1.5),
        ("gae_lambda", -0.1),
        ("clip_coef", 0.0),
        ("value_clip_coef", -1.0),
        ("huber_delta", 0.0),
        ("ent_coef", -0.01),
        ("max_grad_norm", 0.0),
        ("actor_lr", float("nan")),
        ("critic_lr", 0.0),
        ("adam_eps", 0.0),
        ("hidden_sizes", ()),
        ("hidden_sizes", (64, 0)),
        ("activation", "gelu"),
        ("critic_input", "obs"),
        ("actor_agent_id", 1),
        ("seed", "zero"),
        ("seed", -1),  # env copy i resets with seed + i
        ("n_envs", 10**7),
        ("n_steps", 10**9),
        ("hidden_sizes", (10**9,)),
        ("checkpoint_every", -1),
        ("device", "abacus"),
        ("anneal_lr", "yes"),
    ],
)
def test_bad_config_values_raise_naming_the_field(field, value):
    with pytest.raises(ValueError, match=rf"^mappo\.{field} must be .*, got "):
        MAPPOConfig(**{field: value})


def test_a_rollout_too_big_for_memory_is_refused_before_the_trainer_is_built(tmp_path, monkeypatch):
    from masp.algos.mappo.fleet import train_mappo

    monkeypatch.setattr("masp.algos.mappo.MAPPO", lambda *a, **k: pytest.fail("the trainer was built"))
    data = {"trainer": "mappo", "env": {"task": "fleet_n16"}, "mappo": {"n_envs": 1024, "n_steps": 10_000}}
    with pytest.raises(ValueError) as error:
        train_mappo(data, tmp_path, None, progress=False)
    assert str(error.value).startswith(
        "mappo.n_steps=10000, mappo.n_envs=1024, env.n_shuttles=16: one update's rollout buffers would take about"
    )
    assert str(error.value).endswith("more than masp's limit of 2 GiB (lower one of them)")


def test_a_config_whose_rollout_is_too_big_for_memory_is_refused_by_its_check():
    from masp.train import check_data

    data = {"trainer": "mappo", "env": {"task": "fleet_n16"}, "mappo": {"n_envs": 1024, "n_steps": 10_000}}
    with pytest.raises(ValueError, match=r"^big\.yaml: mappo\.n_steps=10000, mappo\.n_envs=1024, env\.n_shuttles=16: "):
        check_data(data, "big.yaml")
    data["mappo"]["n_steps"] = 16
    assert check_data(data, "small.yaml") == "mappo"


def test_numpy_config_values_are_kept_as_python_ones():
    config = MAPPOConfig(n_envs=np.int64(4), n_steps=np.int32(16), seed=np.uint8(3), gamma=np.float32(0.5))
    assert [type(v) for v in (config.n_envs, config.n_steps, config.seed, config.gamma)] == [int, int, int, float]


def test_too_many_minibatches_for_the_batch_raises():
    with pytest.raises(ValueError, match="n_minibatches"):
        MAPPO(LineTargets, small_config(n_steps=2, n_envs=1, n_minibatches=5))


class NoAgents(LineTargets):
    def __init__(self):
        super().__init__(n_agents=0)


class MismatchedObservations(LineTargets):
    def observation_space(self, agent):
        return spaces.Box(0.0, 1.0, (3 if agent == "agent_1" else 10,), np.float32)


class HeterogeneousActions(LineTargets):
    def action_space(self, agent):
        return spaces.Discrete(4 if agent == "agent_1" else 3)


class ContinuousActions(LineTargets):
    def action_space(self, agent):
        return spaces.Box(-1.0, 1.0, (1,), np.float32)


class WrongObservationSizeAtRuntime(LineTargets):
    def reset(self, seed=None, options=None):
        observations, infos = super().reset(seed, options)
        observations["agent_1"] = observations["agent_1"][:4]
        return observations, infos


class SomeAgentsTerminate(LineTargets):
    def step(self, actions):
        obs, rewards, terms, truncs, infos = super().step(actions)
        return obs, rewards, {**terms, "agent_0": True}, truncs, infos


@pytest.mark.parametrize(
    "env_cls, message",
    [
        (NoAgents, "zero agents"),
        (MismatchedObservations, r"observation size mismatch.*agent_1.: 3"),
        (HeterogeneousActions, "heterogeneous action spaces"),
        (ContinuousActions, "Discrete action spaces; agent 'agent_0'"),
    ],
)
def test_unsupported_env_raises_at_construction(env_cls, message):
    with pytest.raises(ValueError, match=message):
        MAPPO(env_cls, small_config())


@pytest.mark.parametrize(
    "env_cls, message",
    [
        (WrongObservationSizeAtRuntime, "observation of agent 'agent_1' has 4 values, expected 10"),
        (SomeAgentsTerminate, "only some agents have terminated"),
    ],
)
def test_env_breaking_the_contract_at_runtime_raises(env_cls, message):
    trainer = MAPPO(env_cls, small_config())
    with pytest.raises(ValueError, match=message):
        trainer.collect_rollout()
    trainer.close()


def test_inspect_env_reads_sizes():
    assert inspect_env(LineTargets(n_agents=3, size=4, masked=True)) == EnvSpec(
        agents=("agent_0", "agent_1", "agent_2"), obs_dim=8, n_actions=3, state_dim=24, has_action_mask=True
    )


@pytest.mark.slow
def test_learns_pettingzoo_simple_spread():
    simple_spread_v3 = pytest.importorskip("pettingzoo.mpe.simple_spread_v3")  # MPE needs pygame
    env_fn = functools.partial(simple_spread_v3.parallel_env, N=3, max_cycles=25, continuous_actions=False)
    trainer = MAPPO(env_fn, MAPPOConfig(total_timesteps=80_000, n_envs=32, n_steps=25, progress_bar=False))
    trainer.train()
    trainer.close()
    random_return = evaluate_policy(env_fn, RandomPolicy(), n_episodes=50, seed=1000)
    trained_return = evaluate_policy(env_fn, trainer.policy(deterministic=True), n_episodes=50, seed=1000)
    # About -26.5 for random; the full benchmark (400k steps) reaches about -18.
    assert trained_return > random_return + 3.0, (random_return, trained_return)
