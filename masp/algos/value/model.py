"""The learned value of a vehicle's post-decision state: a small MLP over ``features.FEATURES``.

``ValueNet`` is the torch module the trainer fits; ``ValueFunction`` is the same network read into numpy
for deciding, where a forward pass over four rows costs microseconds instead of torch's per-call overhead.
A fleet's value is the sum of its vehicles' (as in NeurADP), in passenger-steps still to come: the cost the
plans in hand do not count yet (the requests still to be made, and plans changed by them).

A model file is a ``torch.save`` of tensors and plain containers (``load_tensors`` reads it with
``weights_only=True``): the format's name, the feature names, the hidden widths, the scale of the outputs,
the dispatcher's settings it was trained with and the state dict.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from masp.algos.value.features import FEATURES
from masp.core import validation

FORMAT = "masp-adp-value-1"


class ValueNet(nn.Module):
    """Per-vehicle value: features -> hidden tanh layers -> one number, times ``scale`` passenger-steps (no
    hidden layer: linear in the features). The last layer starts at zero, so an untrained net values every
    state at 0: the myopic dispatcher."""

    def __init__(self, hidden: tuple[int, ...] = (64, 64), scale: float = 100.0) -> None:
        super().__init__()
        validation.widths("value.hidden", list(hidden), empty_ok=True)
        validation.number("value.scale", scale, 0, open_low=True)
        self.hidden, self.scale = tuple(hidden), float(scale)
        layers: list[nn.Module] = []
        width = len(FEATURES)
        for units in hidden:
            layers += [nn.Linear(width, units), nn.Tanh()]
            width = units
        last = nn.Linear(width, 1)
        nn.init.zeros_(last.weight)
        nn.init.zeros_(last.bias)
        self.body = nn.Sequential(*layers, last)

    def forward(self, rows: torch.Tensor) -> torch.Tensor:
        """(..., len(FEATURES)) -> (...): each row's value in units of ``scale``."""
        return self.body(rows).squeeze(-1)


class ValueFunction:
    """``ValueNet``'s forward pass in numpy, in passenger-steps; ``weight`` multiplies it (0: no value)."""

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray]], scale: float, weight: float = 1.0) -> None:
        self.layers, self.scale, self.weight = layers, scale, weight

    @staticmethod
    def of(net: ValueNet, weight: float = 1.0) -> ValueFunction:
        linears = [m for m in net.body if isinstance(m, nn.Linear)]
        layers = [(m.weight.detach().double().numpy().T, m.bias.detach().double().numpy()) for m in linears]
        return ValueFunction(layers, net.scale, weight)

    @staticmethod
    def zero() -> ValueFunction:
        """Values every state at 0: the dispatcher is then the myopic one."""
        return ValueFunction([], 0.0, 0.0)

    def __call__(self, rows: np.ndarray) -> np.ndarray:
        """Each row's value (passenger-steps), weighted."""
        if not self.layers or self.weight == 0.0:
            return np.zeros(len(rows))
        h = rows.astype(np.float64)
        for w, b in self.layers[:-1]:
            h = np.tanh(h @ w + b)
        w, b = self.layers[-1]
        return (h @ w + b)[:, 0] * (self.scale * self.weight)


def save_model(path: str | Path, net: ValueNet, settings: dict) -> None:
    """``net`` and the dispatcher ``settings`` it was trained with (plain values) as a tensors-only file."""
    state = {key: value.detach().clone() for key, value in net.state_dict().items()}
    torch.save(
        {
            "format": FORMAT,
            "features": list(FEATURES),
            "hidden": list(net.hidden),
            "scale": net.scale,
            "settings": dict(settings),
            "state_dict": state,
        },
        path,
    )


def load_model(path: str | Path) -> tuple[ValueNet, dict]:
    """The net and settings ``save_model`` wrote; a one-line ValueError for another file or other features."""
    from masp.core.checkpoints import load_tensors

    data = load_tensors(path, what="ADP value model")
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path} is not an ADP value model (no format {FORMAT!r})")
    if data["features"] != list(FEATURES):
        raise ValueError(f"{path}: its features {data['features']} are not this masp's {list(FEATURES)}")
    net = ValueNet(tuple(data["hidden"]), data["scale"])
    net.load_state_dict(data["state_dict"])
    return net, dict(data["settings"])
