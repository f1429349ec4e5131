"""The ADP trainer's settings: every knob of ``configs/adp_*.yaml``'s ``adp:`` section, checked in one line each.

The seed blocks keep training, tuning and reporting apart: episodes ``train_seed + i`` are played to learn,
``val_seed + i`` to pick the best value seen (never the task's table seeds, which only the final report reads).
"""

from __future__ import annotations

from dataclasses import dataclass

from masp.core import validation
from masp.core.validation import EPISODES, THREADS, UPDATES, Limit

DECISIONS = Limit(2_000_000, "decisions one replay buffer holds")


@dataclass(frozen=True)
class ADPConfig:
    """Approximate dynamic programming of the value-guided dispatcher (``masp.algos.value.training``)."""

    episodes: int = 1500  # training episodes, seeds train_seed + i
    train_seed: int = 20_000_000
    val_seed: int = 7_000_000  # validation block: the best value by its W+IV is kept
    val_episodes: int = 50
    eval_every: int = 250  # training episodes between two validations
    orders: int = 6  # insertion orders per decision (the candidate plans)
    exact_plan: bool = False  # one shuttle: the exact re-plan of the present requests is one more candidate
    epsilon_start: float = 0.2  # exploration: a random candidate plan with this probability, falling ...
    epsilon_end: float = 0.05  # ... linearly to this over the run
    vehicle_noise: float = 0.3  # an exploring decision's extra plan: each request to a random vehicle this often
    hidden: tuple[int, ...] = (64, 64)  # the value net's hidden widths; none: a value linear in the features
    scale: float = 100.0  # passenger-steps per unit of the network's output
    learning_rate: float = 1e-3
    batch_size: int = 256
    replay_size: int = 60_000  # decisions kept for replay (the newest)
    warmup: int = 2_000  # decisions stored before the first update
    updates_per_episode: int = 20
    target_every: int = 250  # updates between two copies of the net into the target net
    n_step: int = 5  # TD target: the next n steps' realised cost, then the target net's best score
    value_weights: tuple[float, ...] = (1.0,)  # the best value's weights tried on validation; the best is kept
    seed: int = 0  # the net's initialisation, the replay's sampling and the exploration
    torch_threads: int = 1

    def __post_init__(self) -> None:
        validation.integer("adp.episodes", self.episodes, 1, EPISODES)
        validation.seed("adp.train_seed", self.train_seed)
        validation.seed("adp.val_seed", self.val_seed)
        validation.integer("adp.val_episodes", self.val_episodes, 1, EPISODES)
        validation.integer("adp.eval_every", self.eval_every, 1, EPISODES)
        validation.integer("adp.orders", self.orders, 1, 64)
        validation.flag("adp.exact_plan", self.exact_plan)
        validation.number("adp.epsilon_start", self.epsilon_start, 0.0, 1.0)
        validation.number("adp.epsilon_end", self.epsilon_end, 0.0, 1.0)
        validation.number("adp.vehicle_noise", self.vehicle_noise, 0.0, 1.0)
        validation.widths("adp.hidden", self.hidden, empty_ok=True)
        object.__setattr__(self, "hidden", tuple(self.hidden))  # YAML gives a list
        validation.number("adp.scale", self.scale, 0.0, open_low=True)
        validation.number("adp.learning_rate", self.learning_rate, 0.0, 1.0, open_low=True)
        validation.integer("adp.batch_size", self.batch_size, 1, validation.BATCH)
        validation.integer("adp.replay_size", self.replay_size, 1, DECISIONS)
        validation.integer("adp.warmup", self.warmup, 0, DECISIONS)
        validation.integer("adp.updates_per_episode", self.updates_per_episode, 0, UPDATES)
        validation.integer("adp.target_every", self.target_every, 1, UPDATES)
        validation.integer("adp.n_step", self.n_step, 1, 10_000)
        if not (isinstance(self.value_weights, list | tuple) and self.value_weights):
            validation.fail("adp.value_weights", "a non-empty list of numbers in (0, 10]", self.value_weights)
        for weight in self.value_weights:
            validation.number("adp.value_weights", weight, 0.0, 10.0, open_low=True)
        object.__setattr__(self, "value_weights", tuple(self.value_weights))
        validation.seed("adp.seed", self.seed)
        validation.integer("adp.torch_threads", self.torch_threads, 1, THREADS)
        if self.train_seed < self.val_seed + self.val_episodes and self.val_seed < self.train_seed + self.episodes:
            raise ValueError(
                f"adp.train_seed's block {self.train_seed}.. overlaps adp.val_seed's {self.val_seed}..: "
                "training and validation episodes must differ"
            )

    def epsilon(self, episode: int) -> float:
        """The exploration probability of training episode ``episode`` (0-based)."""
        fraction = episode / max(self.episodes - 1, 1)
        return self.epsilon_start + (self.epsilon_end - self.epsilon_start) * fraction
