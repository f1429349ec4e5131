"""The array core's state (``masp/envs/fleet/state.py``: the same arrays, axes and meaning) as torch tensors on
one device. A reset draws each copy's demand on the CPU from its own numpy generator, exactly as the numpy core
does, and moves the new rows to the device in one copy per array: an episode's requests cross once, its steps
never."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import torch

from ...shuttle.config import ShuttleConfig
from ..state import REQUEST_ARRAYS, TALLIES, VIEW_ARRAYS, bytes_per_copy, check_memory, episode_requests, grid_places

_VEHICLE_COUNTS = ("distance", "empty_distance", "load", "load_steps")
_RECORD_ARRAYS = ("n_requests", "released", "tallies", "last_dropoff", "t", "detours", "abandoned", "returns")
_RECORD_ARRAYS += _VEHICLE_COUNTS


def check_device_memory(config: ShuttleConfig, copies: int, requests: int, device: torch.device) -> None:
    """``check_memory``'s bound, and on a CUDA device the device's free memory: a one-line error naming
    ``num_envs`` before any allocation there."""
    check_memory(config, copies, requests)
    if device.type != "cuda":
        return
    free, _ = torch.cuda.mem_get_info(device)
    needed = copies * bytes_per_copy(config, requests)
    if needed > free:
        raise ValueError(
            f"num_envs={copies}: the torch core's arrays would take about {needed / 2**30:.2f} GiB on {device}, "
            f"which has {free / 2**30:.2f} GiB free (lower num_envs)"
        )


class TorchFleetState:
    """The arrays of ``copies`` copies of ``config``'s fleet on the grid, on ``device``."""

    def __init__(self, config: ShuttleConfig, copies: int, device: torch.device) -> None:
        check_device_memory(config, copies, max(1, config.initial_requests), device)  # before any allocation
        n = config.n_shuttles
        self.config, self.device = config, device
        self.places = places = grid_places(config)

        def full(shape: tuple[int, ...], value: int = 0, dtype: torch.dtype = torch.int64) -> torch.Tensor:
            return torch.full(shape, value, dtype=dtype, device=device)

        for name in ("t", "n_requests", "released", "n_waiting", "abandoned"):
            setattr(self, name, full((copies,)))
        self.tallies = full((copies, len(TALLIES)))  # [B, 5]: added to in one call per step
        self.detours = full((copies,), 0, torch.float64)
        self.last_dropoff = full((copies,), -1)
        for name in ("position", *_VEHICLE_COUNTS):
            setattr(self, name, full((copies, n)))
        self.returns = full((copies, n), 0, torch.float64)
        self.seats = full((copies, n, config.capacity), -1)
        for name in ("waiting", "due", *REQUEST_ARRAYS):
            setattr(self, name, full((copies, 0)))
        self._grow_requests(1)  # one column at least, so that every gather has something to read
        self.targets = full((copies, n, config.n_actions), -1)
        self.home = torch.as_tensor(places.home, device=device)
        self.start_position = torch.as_tensor(places.start_position, device=device)
        self.copy_index = torch.arange(copies, device=device)

    @property
    def copies(self) -> int:
        return len(self.t)

    @property
    def request_columns(self) -> int:
        return self.origin.shape[1]

    @property
    def due_span(self) -> int:
        return self.config.max_cycles + 2

    def rows(self, copies: np.ndarray) -> TorchFleetState:
        """A new state of ``copies``' rows alone (the arrays the observations read)."""
        part = object.__new__(TorchFleetState)
        part.config, part.device, part.places = self.config, self.device, self.places
        part.home, part.start_position = self.home, self.start_position
        for name in VIEW_ARRAYS:
            setattr(part, name, getattr(self, name)[copies])
        part.copy_index = torch.arange(len(copies), device=self.device)
        return part

    def finished_rows(self, copies: torch.Tensor) -> SimpleNamespace:
        """The arrays ``masp/envs/fleet/metrics.py`` reads, of ``copies``' rows, as numpy arrays on the CPU (the
        tallies under their names): the episode records are the numpy core's, from one copy per array."""
        rows = {name: getattr(self, name)[copies].cpu().numpy() for name in _RECORD_ARRAYS}
        rows.update(zip(TALLIES, rows.pop("tallies").T))
        return SimpleNamespace(**rows)

    def reset(self, copies: np.ndarray, generators: list[np.random.Generator]) -> None:
        """Start a new episode in each of ``copies`` (numpy indices), its demand drawn from its own generator."""
        cfg = self.config
        drawn = [episode_requests(cfg, self.places, generator) for generator in generators]
        self._grow_requests(max((len(times) for times, _, _ in drawn), default=0))
        never = cfg.max_cycles + 1
        rows = {name: np.full((len(copies), self.request_columns), -1, np.int64) for name in REQUEST_ARRAYS}
        due = np.repeat(copies[:, None] * self.due_span + never, self.request_columns, 1)
        for i, (times, origins, destinations) in enumerate(drawn):
            k = len(times)
            for name, values in zip(("request_time", "origin", "destination"), (times, origins, destinations)):
                rows[name][i, :k] = values
            due[i, :k] += np.minimum(times, never) - never
        index = torch.as_tensor(copies, device=self.device)
        for name, values in rows.items():
            getattr(self, name)[index] = torch.as_tensor(values, device=self.device)
        self.due[index] = torch.as_tensor(due, device=self.device)
        self.n_requests[index] = torch.as_tensor([len(times) for times, _, _ in drawn], device=self.device)
        for name in ("released", "n_waiting", "t", "tallies", "abandoned", *_VEHICLE_COUNTS):
            getattr(self, name)[index] = 0
        self.last_dropoff[index] = -1
        self.waiting[index] = -1
        self.seats[index] = -1
        self.position[index] = self.start_position
        self.returns[index] = 0.0
        self.detours[index] = 0.0

    def _grow_requests(self, columns: int) -> None:
        """At least ``columns`` request columns in every copy (new ones past every copy's requests)."""
        extra = columns - self.request_columns
        if extra <= 0:
            return
        copies = self.copies
        check_device_memory(self.config, copies, columns, self.device)
        for name in ("waiting", *REQUEST_ARRAYS):
            pad = torch.full((copies, extra), -1, dtype=torch.int64, device=self.device)
            setattr(self, name, torch.cat([getattr(self, name), pad], 1))
        never = torch.arange(copies, device=self.device)[:, None] * self.due_span + self.config.max_cycles + 1
        self.due = torch.cat([self.due, never.expand(copies, extra)], 1)
