"""The actor an RLlib run trains, as a file masp can read safely and a ``Policy`` the evaluator plays.

RLlib's own checkpoints hold cloudpickled state (loading one can run code), so a run also writes
``masp_policy.pt`` beside each of them: the shared actor's weights and a JSON header, a ``torch.save``
that ``masp.core.checkpoints.load_tensors`` reads without unpickling. ``rllib:PATH`` names that file,
or the run or checkpoint folder that holds it. The networks are built here, for RLlib's module and for
the evaluator alike, so both hold the same layers.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from masp.core.checkpoints import check_network_size, load_tensors, one_line
from masp.core.outputs import atomic_write

POLICY_FILE = "masp_policy.pt"
POLICY_FORMAT, POLICY_VERSION = "masp-rllib-policy", 1
ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh}


def mlp(in_dim: int, out_dim: int, hidden_sizes: tuple[int, ...], activation: str) -> nn.Sequential:
    layers, width = [], in_dim
    for hidden in hidden_sizes:
        layers += [nn.Linear(width, hidden), ACTIVATIONS[activation]()]
        width = hidden
    return nn.Sequential(*layers, nn.Linear(width, out_dim))


def masked_logits(logits: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """The logits with forbidden actions (mask 0) at the lowest float: their probability is 0."""
    return torch.where(mask.bool(), logits, torch.finfo(logits.dtype).min)


def write_policy(folder: str | Path, actor: dict[str, torch.Tensor], header: dict) -> Path:
    """``folder/masp_policy.pt``: the actor's state dict and ``header`` (obs_dim, n_actions, hidden_sizes,
    activation), as tensors and a JSON string."""
    blob = {"format": POLICY_FORMAT, "version": POLICY_VERSION, "header": json.dumps(header), "actor": actor}
    return atomic_write(Path(folder) / POLICY_FILE, lambda tmp: torch.save(blob, tmp))


def policy_file(path: str | Path) -> Path:
    """The policy file that ``rllib:PATH`` names: the file itself, or the folder that holds it."""
    path = Path(path)
    try:
        if path.is_dir():
            path = path / POLICY_FILE
        if not path.is_file():
            raise ValueError(f"{path} does not exist: rllib:PATH names an RLlib run's {POLICY_FILE} or its folder")
    except OSError as exc:  # a folder above it that cannot be read
        raise ValueError(f"policy file {path} cannot be read ({exc.strerror or exc})") from None
    return path


def read_policy(path: str | Path) -> tuple[nn.Sequential, dict]:
    """The actor and header of a policy file, read without unpickling."""
    path = policy_file(path)
    blob = load_tensors(path, what="masp RLlib policy file")
    if not isinstance(blob, dict) or blob.get("format") != POLICY_FORMAT:
        raise ValueError(f"{path}: not an RLlib policy file of masp")
    if blob.get("version") != POLICY_VERSION:
        raise ValueError(f"{path}: version {blob.get('version')!r}; this code reads version {POLICY_VERSION}")
    try:
        header = json.loads(blob["header"])
        layers = [header["obs_dim"], *header["hidden_sizes"], header["n_actions"]]
    except (KeyError, TypeError, ValueError) as err:
        raise ValueError(f"policy file {path} is damaged ({one_line(err)})") from None
    check_network_size(f"policy file {path}", {"actor": layers})  # before the layers are allocated
    try:
        actor = mlp(header["obs_dim"], header["n_actions"], tuple(header["hidden_sizes"]), header["activation"])
        actor.load_state_dict(blob["actor"])
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise ValueError(f"policy file {path} is damaged ({one_line(err)})") from None
    return actor.eval(), header


class RLlibPolicy:
    """The shared actor driving every live shuttle: masked argmax (or, not ``deterministic``, a masked sample)."""

    def __init__(self, actor: nn.Sequential, header: dict, deterministic: bool = True) -> None:
        self.actor, self.header, self.deterministic = actor, header, deterministic
        self.rng = torch.Generator().manual_seed(0)

    @classmethod
    def load(cls, path: str | Path, deterministic: bool = True) -> RLlibPolicy:
        return cls(*read_policy(path), deterministic=deterministic)

    def reset(self, env: Any, seed: int | None = None) -> None:
        self.env = env
        self.rng.manual_seed(0 if seed is None else seed)

    @torch.no_grad()
    def act(self, observations: dict, infos: dict) -> dict[str, int]:
        agents = [agent for agent in self.env.agents if agent in observations]
        obs, mask = zip(*(self._read(agent, observations[agent]) for agent in agents))
        logits = masked_logits(self.actor(torch.as_tensor(np.stack(obs))), torch.as_tensor(np.stack(mask)))
        if self.deterministic:
            actions = logits.argmax(-1)
        else:
            actions = torch.multinomial(torch.softmax(logits, -1), 1, generator=self.rng).squeeze(-1)
        return {agent: int(action) for agent, action in zip(agents, actions.tolist())}

    def _read(self, agent: str, observation: Any) -> tuple[np.ndarray, np.ndarray]:
        n_actions = self.header["n_actions"]
        mask = np.ones(n_actions, dtype=bool)
        if isinstance(observation, dict):  # action masks on
            mask = np.asarray(observation["action_mask"]).reshape(-1) != 0
            observation = observation["observation"]
        flat = np.asarray(observation, dtype=np.float32).reshape(-1)
        if flat.size != self.header["obs_dim"] or mask.size != n_actions:
            raise ValueError(
                f"agent {agent!r}: the env gives {flat.size} observation values and {mask.size} actions, the "
                f"policy was trained on {self.header['obs_dim']} and {n_actions}: evaluate it on its training env"
            )
        return flat, mask
