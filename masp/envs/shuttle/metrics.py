"""Per-passenger records and episode metrics, reported in ``infos[agent]["episode"]`` at the end.

Counts, over every request the episode's demand defines (the paper schedule's ``total_requests``,
a Poisson draw, a scenario's length), made or not when the episode ended:

* ``requests``: all of them. An episode can end before some were made: the faithful env stops once
  every request made *so far* is served (``terminate_when_current_served``), and any env stops at
  ``max_cycles``; those requests still count, so such an episode never looks fully served.
* ``released``: those made (released into the waiting list) before the episode ended.
* ``unreleased``: ``requests - released``, never made; ``ended_early``: ``unreleased > 0``.
* ``served``: those dropped off. ``abandoned``: those that left after waiting ``max_wait`` steps.
* ``unserved``: ``requests - served``: abandoned, unreleased, or still waiting or onboard at the end.

Means are over served passengers, as the paper's tables are; wait = pickup - request, in-vehicle =
drop-off - pickup, service = W + IV = drop-off - request; detour = in-vehicle / the trip's shortest travel
time (``trip_distance``: 1 for a passenger driven the shortest way, 2 for one who rode twice as long), summed
in drop-off order; end time = the last drop-off. An episode with no request (a valid one: a low Poisson rate,
an empty scenario), or none served, has NaN means and no end time (None). The report's ``passengers`` holds
the released requests only.

Driving: ``distance`` the cells driven (on a road network, steps along edges); ``empty_distance`` those of
them driven empty: a step counts as empty when nobody was onboard as the move began (the step's drop-offs and
pickups come after its move, so the step that carries a passenger to their destination is loaded, and the
step that drives to a pickup is empty).
"""

from __future__ import annotations

import functools
import math
import operator

from masp.networks.travel import MANHATTAN, Travel

from .types import ABANDONED, SERVED, UNRELEASED, EpisodeState, Passenger


def _place(place: tuple[int, int] | int) -> list[int] | int:
    """A place as JSON writes it: an (x, y) cell as a list, a network's node id as itself."""
    return list(place) if isinstance(place, tuple) else place


def passenger_record(p: Passenger, travel: Travel = MANHATTAN) -> dict:
    """``trip_distance``: the trip's shortest travel time (the Manhattan distance on the grid)."""
    record = {
        "name": p.name,
        "origin": _place(p.origin),
        "destination": _place(p.destination),
        "request_time": p.request_time,
        "pickup_time": p.pickup_time,
        "dropoff_time": p.dropoff_time,
        "shuttle": p.shuttle,
        "status": p.status,
        "trip_distance": travel.time(p.origin, p.destination),
    }
    if p.status == SERVED:
        record.update(
            wait=p.pickup_time - p.request_time,
            in_vehicle=p.dropoff_time - p.pickup_time,
            service=p.dropoff_time - p.request_time,
        )
    return record


def _mean(values: list[int]) -> float:
    return sum(values) / len(values) if values else math.nan


def _float_mean(values: list[float]) -> float:
    """The mean of floats added left to right, as the array core adds them (Python 3.12's ``sum`` compensates
    the rounding of floats, which would part the two in the last bit)."""
    return functools.reduce(operator.add, values, 0.0) / len(values) if values else math.nan


def episode_metrics(state: EpisodeState) -> dict:
    served = [p for p in state.passengers if p.status == SERVED]
    released = sum(1 for p in state.passengers if p.status != UNRELEASED)
    requests = len(state.passengers)
    waits = [p.pickup_time - p.request_time for p in served]
    rides = [p.dropoff_time - p.pickup_time for p in served]
    steps = max(state.t, 1)
    n = len(state.shuttles)
    return {
        "requests": requests,
        "released": released,
        "unreleased": requests - released,
        "ended_early": released < requests,
        "served": len(served),
        "abandoned": sum(1 for p in state.passengers if p.status == ABANDONED),
        "unserved": requests - len(served),
        "mean_wait": _mean(waits),
        "mean_in_vehicle": _mean(rides),
        "mean_service": _mean([w + r for w, r in zip(waits, rides)]),
        "end_time": max((p.dropoff_time for p in served), default=None),
        "episode_length": state.t,
        "distance": sum(s.distance for s in state.shuttles),
        "distance_per_shuttle": [s.distance for s in state.shuttles],
        "empty_distance": sum(s.empty_distance for s in state.shuttles),
        "empty_distance_per_shuttle": [s.empty_distance for s in state.shuttles],
        "mean_occupancy": sum(s.load_steps for s in state.shuttles) / (steps * n),
        "ride_time_violations": sum(
            1 for p in served if p.max_ride is not None and p.dropoff_time - p.pickup_time > p.max_ride
        ),
        "cumulative_trip_distance": sum(state.travel.time(p.origin, p.destination) for p in served),
        "mean_detour": _float_mean(
            [(p.dropoff_time - p.pickup_time) / state.travel.time(p.origin, p.destination) for p in state.served]
        ),
    }


def episode_report(state: EpisodeState) -> dict:
    return {
        "passengers": [passenger_record(p, state.travel) for p in state.passengers if p.status != UNRELEASED],
        "metrics": episode_metrics(state),
    }
