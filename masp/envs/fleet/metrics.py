"""The episode metrics of finished copies, from the sums the step tallied as passengers alighted
(``state.py``): ``masp/envs/shuttle/metrics.py``'s ``episode_metrics``, key for key and value for value (the
same Python types, NaN means and a None end time when nobody was served)."""

from __future__ import annotations

import math

import numpy as np

from ..shuttle.config import ShuttleConfig
from .state import FleetState


def episode_metrics(state: FleetState, config: ShuttleConfig, copies: np.ndarray) -> list[dict]:
    """One metrics dict per copy in ``copies``, in that order, from the sums tallied as passengers alighted."""
    requests, released, count = state.n_requests[copies], state.released[copies], state.served[copies]
    waits, rides = state.wait_steps[copies], state.ride_steps[copies]
    end, trips, violations = state.last_dropoff[copies], state.trip_cells[copies], state.late_rides[copies]
    distance, load_steps, t = state.distance[copies], state.load_steps[copies], state.t[copies]
    empty, detours, abandoned = state.empty_distance[copies], state.detours[copies], state.abandoned[copies]
    out = []
    for i in range(len(copies)):  # one dict per finished copy, of Python numbers
        n_served = int(count[i])

        def mean(total: np.integer, n_served: int = n_served) -> float:
            return int(total) / n_served if n_served else math.nan

        out.append(
            {
                "requests": int(requests[i]),
                "released": int(released[i]),
                "unreleased": int(requests[i] - released[i]),
                "ended_early": bool(released[i] < requests[i]),
                "served": n_served,
                "abandoned": int(abandoned[i]),
                "unserved": int(requests[i]) - n_served,
                "mean_wait": mean(waits[i]),
                "mean_in_vehicle": mean(rides[i]),
                "mean_service": mean(waits[i] + rides[i]),
                "end_time": int(end[i]) if n_served else None,
                "episode_length": int(t[i]),
                "distance": int(distance[i].sum()),
                "distance_per_shuttle": distance[i].tolist(),
                "empty_distance": int(empty[i].sum()),
                "empty_distance_per_shuttle": empty[i].tolist(),
                "mean_occupancy": int(load_steps[i].sum()) / (max(int(t[i]), 1) * config.n_shuttles),
                "ride_time_violations": int(violations[i]),
                "cumulative_trip_distance": int(trips[i]),
                "mean_detour": float(detours[i]) / n_served if n_served else math.nan,
            }
        )
    return out
