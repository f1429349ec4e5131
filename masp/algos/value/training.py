"""Fitting the dispatcher's value by approximate dynamic programming on its own decisions.

The score of a candidate plan at step t is ``remaining + V``: the passenger-steps the plan still charges the
passengers known now (each drop-off's ETA minus t) plus the value of the vehicles' post-decision states (the
passenger-steps still to come that the plan does not count). Driving a plan for one step costs ``c_t``, the
passengers waiting or riding during it (their W+IV accrues one step each), so the Bellman equation of the
chosen plan is

    remaining_t + V(post_t)  =  E[ c_t + ... + c_{t+n-1}  +  min over the plans at t+n of (remaining + V) ]

and the n-step TD target of ``V(post_t)`` is the realised costs plus the target net's best score at t + n,
minus ``remaining_t`` (zero after the episode's end). Decisions go to a replay buffer (the newest
``replay_size``); each update fits a minibatch by Huber loss, and every ``target_every`` updates the target
net takes the net's weights. Exploration: a random candidate plan with probability epsilon (``dispatcher``).
With no new request and every plan followed, the target is the next step's value exactly: with nothing to
come, V = 0 is the fixed point, and the value learns what the requests still to come will cost.
"""

from __future__ import annotations

import copy
import csv
import json
import time
from pathlib import Path

import numpy as np
import torch

from masp.algos.planners.registry import PLANNER_ENV
from masp.algos.value.config import ADPConfig
from masp.algos.value.dispatcher import Decision, ValueDispatcher
from masp.algos.value.features import FEATURES
from masp.algos.value.model import ValueFunction, ValueNet, save_model
from masp.core import validation
from masp.core.episode import play_episode
from masp.envs.shuttle.types import ABANDONED, EpisodeState


def step_cost(world: EpisodeState, t: int) -> int:
    """Passenger-steps step ``t`` cost, read from the world after it: the passengers made by ``t`` and not
    dropped off by then (a drop-off in the step is stamped ``t + 1``) nor gone."""
    return sum(
        1
        for p in world.passengers[: world.next_release]
        if p.request_time <= t and p.status != ABANDONED and (p.dropoff_time is None or p.dropoff_time > t)
    )


def n_step_costs(costs: list[int], n: int) -> tuple[np.ndarray, np.ndarray]:
    """For each step i of an episode: the sum of costs i .. i+n-1 (to the end if sooner) and the step whose
    decision bootstraps the target (i + n, or -1 where the episode ends first)."""
    padded = np.concatenate([[0], np.cumsum(costs)])
    steps = len(costs)
    index = np.arange(steps)
    ends = np.minimum(index + n, steps)
    return (padded[ends] - padded[index]).astype(np.float64), np.where(index + n < steps, index + n, -1)


def td_targets(
    cost_n: torch.Tensor, next_scores: torch.Tensor, has_next: torch.Tensor, chosen_remaining: torch.Tensor
) -> torch.Tensor:
    """The value's TD targets (passenger-steps): the n steps' cost, plus the least of the next decision's
    plan scores (``(batch, plans)``, +inf where a plan is missing) where there is one, minus the passenger-steps
    the chosen plan already counted."""
    best = next_scores.min(dim=1).values
    return cost_n + torch.where(has_next, best, torch.zeros_like(best)) - chosen_remaining


class Replay:
    """The newest ``size`` decisions: the chosen plan's features and remaining cost, every candidate plan's
    (for the decisions others bootstrap from), the n-step cost and which decision bootstraps it."""

    def __init__(self, size: int, plans: int, vehicles: int) -> None:
        width = len(FEATURES)
        validation.within_memory(
            "the ADP replay buffer (float32 features of every candidate plan)",
            4.0 * size * (plans + 1) * vehicles * width,
            {"adp.replay_size": size, "adp.orders": plans},
        )
        self.size, self.plans, self.count = size, plans, 0
        self.chosen_rows = np.zeros((size, vehicles, width), np.float32)
        self.chosen_remaining = np.zeros(size)
        self.rows = np.zeros((size, plans, vehicles, width), np.float32)
        self.remaining = np.full((size, plans), np.inf)
        self.cost_n = np.zeros(size)
        self.next = np.full(size, -1, np.int64)  # the bootstrapping decision's count, -1: none

    def add_episode(self, decisions: list[Decision], costs: list[int], n: int) -> None:
        cost_n, nexts = n_step_costs(costs, n)
        first = self.count
        for i, d in enumerate(decisions):
            slot = self.count % self.size
            self.chosen_rows[slot] = d.rows[d.chosen]
            self.chosen_remaining[slot] = d.remaining[d.chosen]
            plans = min(d.greedy, self.plans)  # a greedy decision's plans only: the noisy one is exploration
            self.rows[slot, :plans] = d.rows[:plans]
            self.remaining[slot] = np.inf
            self.remaining[slot, :plans] = d.remaining[:plans]
            self.cost_n[slot] = cost_n[i]
            self.next[slot] = first + nexts[i] if nexts[i] >= 0 else -1
            self.count += 1

    def __len__(self) -> int:
        return min(self.count, self.size)

    def sample(self, rng: np.random.Generator, batch: int) -> dict[str, torch.Tensor]:
        slots = rng.integers(len(self), size=batch)
        nexts = self.next[slots]
        next_slots = np.where(nexts >= 0, nexts % self.size, 0)
        return {
            "rows": torch.from_numpy(self.chosen_rows[slots]),
            "chosen_remaining": torch.from_numpy(self.chosen_remaining[slots]),
            "cost_n": torch.from_numpy(self.cost_n[slots]),
            "has_next": torch.from_numpy(nexts >= 0),
            "next_rows": torch.from_numpy(self.rows[next_slots]),
            "next_remaining": torch.from_numpy(self.remaining[next_slots]),
        }


def update(net: ValueNet, target: ValueNet, optimiser: torch.optim.Optimizer, batch: dict) -> float:
    """One gradient step of the Huber loss between the chosen plans' values and their TD targets."""
    with torch.no_grad():
        next_values = target(batch["next_rows"]).sum(dim=-1).double() * target.scale
        targets = td_targets(
            batch["cost_n"], batch["next_remaining"] + next_values, batch["has_next"], batch["chosen_remaining"]
        )
    predicted = net(batch["rows"]).sum(dim=-1)
    loss = torch.nn.functional.smooth_l1_loss(predicted, (targets / net.scale).float())
    optimiser.zero_grad()
    loss.backward()
    optimiser.step()
    return loss.item()


def play(env, dispatcher: ValueDispatcher, seed: int, record: bool) -> tuple[dict, list[Decision], list[int]]:
    """One episode: its metrics, and (``record``) its decisions and each step's cost."""
    dispatcher.record = [] if record else None
    costs: list[int] = []
    on_step = (lambda step: costs.append(step_cost(env.world, step.t))) if record else None
    result = play_episode(env, dispatcher, seed=seed, on_step=on_step)
    decisions, dispatcher.record = dispatcher.record or [], None
    return result.report["metrics"], decisions, costs


def evaluate(env, value: ValueFunction, config: ADPConfig, seeds: range) -> list[dict]:
    """The greedy dispatcher's metrics on each seed, with its mean decision milliseconds."""
    dispatcher = ValueDispatcher(value, config.orders, exact_plan=config.exact_plan)
    out = []
    for seed in seeds:
        start = time.perf_counter()
        metrics, _, _ = play(env, dispatcher, seed, record=False)
        out.append({**metrics, "ms": 1000 * (time.perf_counter() - start) / max(metrics["episode_length"], 1)})
    return out


def _mean(rows: list[dict], key: str) -> float:
    return float(np.mean([row[key] for row in rows]))


class _Learner:
    """The net, its target copy, the optimiser and the replay of one run; ``learn`` takes an episode."""

    def __init__(self, config: ADPConfig, vehicles: int) -> None:
        self.config = config
        self.rng = np.random.default_rng(config.seed)
        self.replay = Replay(config.replay_size, config.orders + config.exact_plan, vehicles)
        self.net = ValueNet(config.hidden, config.scale)
        self.target = copy.deepcopy(self.net)
        self.optimiser = torch.optim.Adam(self.net.parameters(), lr=config.learning_rate)
        self.updates, self.losses = 0, []

    def learn(self, decisions: list[Decision], costs: list[int]) -> None:
        config = self.config
        self.replay.add_episode(decisions, costs, config.n_step)
        if len(self.replay) < max(config.warmup, 1):
            return
        for _ in range(config.updates_per_episode):
            self.losses.append(
                update(self.net, self.target, self.optimiser, self.replay.sample(self.rng, config.batch_size))
            )
            self.updates += 1
            if self.updates % config.target_every == 0:
                self.target.load_state_dict(self.net.state_dict())

    def recent_loss(self) -> float:
        recent = self.losses[-self.config.eval_every * max(self.config.updates_per_episode, 1) :]
        return float(np.mean(recent)) if recent else float("nan")


def train_adp(config: ADPConfig, env_options: dict, run_dir: Path, progress: bool = True) -> Path:
    """Train the value for the env ``env_options`` (a task's, driven as the planners drive it) in ``run_dir``:
    ``adp_curves.csv`` (one row per validation), ``adp_summary.json``, the value with the best validation W+IV
    at the best of ``value_weights`` as ``adp_value.pt`` (returned; the value switched off, a zero net, where no
    validation beat it) and the last as ``adp_last.pt``."""
    from masp.envs import shuttle_v0

    torch.set_num_threads(config.torch_threads)
    torch.manual_seed(config.seed)
    env = shuttle_v0.parallel_env(**{**env_options, **PLANNER_ENV})
    env.reset(seed=config.train_seed)
    learner = _Learner(config, len(env.world.shuttles))
    settings = {"orders": config.orders, "exact_plan": config.exact_plan, "env": dict(env_options)}
    val_seeds = range(config.val_seed, config.val_seed + config.val_episodes)
    started = time.perf_counter()
    baseline = evaluate(env, ValueFunction.zero(), config, val_seeds)
    curves = [_curve_row(0, 0.0, float("nan"), baseline, baseline, started)]
    best = {"val_w_iv": curves[0]["val_w_iv"], "episode": -1, "state": None}
    if progress:
        print(f"value off, validation W+IV {best['val_w_iv']:.3f} on {config.val_episodes} episodes", flush=True)
    for episode in range(config.episodes):
        epsilon = config.epsilon(episode)
        dispatcher = ValueDispatcher(
            ValueFunction.of(learner.net),
            config.orders,
            epsilon,
            config.vehicle_noise,
            config.seed,
            exact_plan=config.exact_plan,
        )
        _, decisions, costs = play(env, dispatcher, config.train_seed + episode, record=True)
        learner.learn(decisions, costs)
        if (episode + 1) % config.eval_every == 0 or episode + 1 == config.episodes:
            rows = evaluate(env, ValueFunction.of(learner.net), config, val_seeds)
            curves.append(_curve_row(episode + 1, epsilon, learner.recent_loss(), rows, baseline, started))
            if curves[-1]["val_w_iv"] < best["val_w_iv"]:
                best = {"val_w_iv": curves[-1]["val_w_iv"], "episode": episode + 1, "state": learner.net.state_dict()}
                best["state"] = copy.deepcopy(best["state"])
            if progress:
                print(_progress_line(curves[-1], config.episodes), flush=True)
    save_model(run_dir / "adp_last.pt", learner.net, settings)
    chosen = ValueNet(config.hidden, config.scale)  # zero: the value switched off, unless one beat it
    weights = []
    if best["state"] is not None:
        chosen.load_state_dict(best["state"])
        weights = [
            (w, _mean(evaluate(env, ValueFunction.of(chosen, w), config, val_seeds), "mean_service"))
            for w in config.value_weights
        ]
    weight = min(weights, key=lambda pair: pair[1])[0] if weights else 1.0
    if progress and weights:
        print("value weights on validation: " + ", ".join(f"{w:g}: {m:.3f}" for w, m in weights), flush=True)
    save_model(run_dir / "adp_value.pt", chosen, {**settings, "weight": weight})
    summary = {"best_val_w_iv": best["val_w_iv"], "best_episode": best["episode"], "weight": weight}
    summary["weights_val_w_iv"] = [list(pair) for pair in weights]
    _write_outputs(run_dir, curves, config, summary, time.perf_counter() - started, learner.updates)
    return run_dir / "adp_value.pt"


def _progress_line(row: dict, episodes: int) -> str:
    return (
        f"episode {row['episode']}/{episodes}: epsilon {row['epsilon']:.3f}, loss {row['loss']:.4f}, validation "
        f"W+IV {row['val_w_iv']:.3f} ({row['vs_value_off']:+.3f} vs value off), {row['wall_s']:.0f} s"
    )


def _curve_row(episode, epsilon, loss, rows, baseline, started) -> dict:
    differences = [r["mean_service"] - b["mean_service"] for r, b in zip(rows, baseline)]
    return {
        "episode": episode,
        "epsilon": epsilon,
        "loss": loss,
        "val_w_iv": _mean(rows, "mean_service"),
        "vs_value_off": float(np.mean(differences)),
        "vs_value_off_se": float(np.std(differences, ddof=1) / np.sqrt(len(differences))) if len(rows) > 1 else 0.0,
        "served": int(sum(r["served"] for r in rows)),
        "ms_per_decision": _mean(rows, "ms"),
        "wall_s": time.perf_counter() - started,
    }


def _write_outputs(run_dir: Path, curves: list[dict], config: ADPConfig, found: dict, wall_s: float, updates: int):
    with open(run_dir / "adp_curves.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(curves[0]))
        writer.writeheader()
        writer.writerows(curves)
    summary = {
        **found,  # best_episode -1: the value switched off stayed best
        "value_off_val_w_iv": curves[0]["val_w_iv"],
        "train_wall_s": wall_s,
        "updates": updates,
        "config": {key: list(v) if isinstance(v, tuple) else v for key, v in vars(config).items()},
    }
    (run_dir / "adp_summary.json").write_text(json.dumps(summary, indent=2) + "\n")
