"""Behaviour cloning and DAgger, written once for any policy that gives action log-probabilities.

``fit`` is the cloning: minibatch cross-entropy of the expert's actions (action masks honoured by the
policy), for some epochs, at a fixed or linearly annealed learning rate, then the share of the expert's
actions the policy's most likely action matches. A policy takes part through ``Clonable``: a function
from observation tensors (and masks) to normalised log-probabilities, and the parameters to optimise.
The single shuttle's SB3 PPO policy (``gail``'s bc and dagger stages, with its critic fitted alongside
through ``extra_loss``) and the fleet's shared MAPPO actor are both fitted this way.

``dagger`` is the DAgger loop (Ross et al. 2011): the learner drives, the expert labels the states it
reaches (``recording.LabellingPolicy``, with DART noise on the executed actions), the labels join
the data, and the policy is fitted again on all of it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Protocol, TypeVar

import torch as th
from torch import nn
from tqdm.auto import tqdm

from masp.core.episode import Policy

Data = TypeVar("Data")


class Clonable(Protocol):
    def log_probabilities(self, observations: th.Tensor, masks: th.Tensor | None) -> th.Tensor:
        """(N, n_actions) normalised log-probabilities; a masked-out action gets (close to) minus infinity."""
        ...

    def parameters(self) -> Iterable[nn.Parameter]: ...


@dataclass(frozen=True)
class FitSettings:
    epochs: int
    batch_size: int
    learning_rate: float
    max_grad_norm: float
    anneal_lr: bool = False  # the rate falls linearly to 0 over the fit's batches
    adam_eps: float = 1e-8
    progress: bool = False  # a bar over epochs


def fit(
    model: Clonable,
    observations: th.Tensor,
    masks: th.Tensor | None,
    actions: th.Tensor,
    settings: FitSettings,
    generator: th.Generator,
    extra_loss: Callable[[th.Tensor], th.Tensor] | None = None,
) -> float:
    """Fit ``model`` to the expert's ``actions`` by maximum likelihood (a fresh Adam; ``generator``
    shuffles the samples every epoch) and return the agreement afterwards. ``extra_loss(batch)``, a
    loss on the same minibatch's sample indices, is added to the cross-entropy (SB3's critic)."""
    optimizer = th.optim.Adam(model.parameters(), lr=settings.learning_rate, eps=settings.adam_eps)
    batches = math.ceil(len(actions) / settings.batch_size)
    for epoch in tqdm(range(settings.epochs), desc="clone", unit="epoch", disable=not settings.progress, leave=False):
        order = th.randperm(len(actions), generator=generator, device=actions.device)
        for k, batch in enumerate(order.split(settings.batch_size)):
            if settings.anneal_lr:
                done = (epoch * batches + k) / (settings.epochs * batches)
                optimizer.param_groups[0]["lr"] = settings.learning_rate * (1 - done)
            log_probabilities = model.log_probabilities(observations[batch], None if masks is None else masks[batch])
            loss = -log_probabilities.gather(1, actions[batch, None]).mean()
            if extra_loss is not None:
                loss = loss + extra_loss(batch)
            optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(model.parameters(), settings.max_grad_norm)
            optimizer.step()
    return agreement(model, observations, masks, actions)


@th.no_grad()
def agreement(model: Clonable, observations: th.Tensor, masks: th.Tensor | None, actions: th.Tensor) -> float:
    """The share of ``actions`` that ``model``'s most likely action matches."""
    return float((model.log_probabilities(observations, masks).argmax(-1) == actions).float().mean())


def dagger(
    data: Data,
    rounds: int,
    episodes: int,
    first_seed: int,
    learner: Callable[[], Policy],
    record: Callable[[Policy, int, int], Data],
    aggregate: Callable[[Data, Data], Data],
    refit: Callable[[Data, int], dict],
    driven_service: Callable[[Data], float],
    progress: bool,
) -> tuple[Data, list[dict]]:
    """``rounds`` DAgger rounds from ``data``; returns the grown data and a record per round.

    Round ``k``: ``record(learner(), episodes, first_seed + k * episodes)`` plays that many episodes
    with the current policy driving and the expert labelling; ``aggregate`` adds them to the data and
    ``refit(data, k)`` fits the policy again, its record joined with the W+IV of the driven episodes.
    """
    history = []
    for k in tqdm(range(rounds), desc="dagger", unit="round", disable=not progress):
        visited = record(learner(), episodes, first_seed + k * episodes)
        data = aggregate(data, visited)
        history.append({"driven_mean_service": driven_service(visited), **refit(data, k)})
    return data, history
