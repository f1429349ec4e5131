"""One step of the world: moves, guidance, drop-offs and pickups, abandonment, new requests.

The order within a step follows the published env (docs/published-env.md, "Step order"): the clock
advances first, so every event of step ``t`` is stamped ``t``; a request made at ``t`` appears at the
end of the step and can board from ``t + 1``. Multi-shuttle rules the paper never needed: all shuttles
move at once, cells may be shared, and when several shuttles stand on a waiting passenger's origin the
lowest-indexed one with a free seat boards them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .guidance import UNRESTRICTED, guidance_for
from .types import ABANDONED, FORWARD, ONBOARD, SERVED, WAITING, EpisodeState, Passenger, Shuttle

if TYPE_CHECKING:  # the config imports the observation sizes, and they this module: only its type is named here
    from .config import ShuttleConfig

FORWARD_ACTION, LEFT_ACTION, RIGHT_ACTION, STAY_ACTION = 0, 1, 2, 3


def target_cell(shuttle: Shuttle, action: int) -> tuple[int, tuple[int, int]]:
    """The heading after ``action`` and the cell the shuttle then tries to enter."""
    heading = shuttle.heading
    if action == LEFT_ACTION:
        heading = (heading - 1) % 4
    elif action == RIGHT_ACTION:
        heading = (heading + 1) % 4
    dx, dy = FORWARD[heading]
    return heading, (shuttle.x + dx, shuttle.y + dy)


def move(shuttle: Shuttle, action: int, width: int, height: int) -> None:
    """Turn, then step forward if the cell is on the grid and allowed; a turn happens even if blocked. A step
    driven with nobody onboard (the load as the move begins: boarding comes after it) counts as empty."""
    if action == STAY_ACTION:
        return
    heading, (nx, ny) = target_cell(shuttle, action)
    shuttle.heading = heading
    if 0 <= nx < width and 0 <= ny < height and shuttle.guidance.allows(nx, ny):
        shuttle.x, shuttle.y = nx, ny
        shuttle.distance += 1
        if not shuttle.onboard:
            shuttle.empty_distance += 1


def update_guidance(state: EpisodeState, config: ShuttleConfig, now: int) -> None:
    if config.guidance == "off":
        for shuttle in state.shuttles:
            shuttle.guidance = UNRESTRICTED
        return
    plus = config.quirks.dropoff_cost_plus
    for shuttle in state.shuttles:
        # A full shuttle cannot board anyone, so only its drop-offs can guide it.
        waiting = state.waiting if len(shuttle.onboard) < config.capacity else []
        shuttle.guidance = guidance_for(shuttle, waiting, now, plus)


def serve(state: EpisodeState, config: ShuttleConfig) -> tuple[list[list[Passenger]], list[list[Passenger]]]:
    """Drop off, then board, at every shuttle's cell. Returns (boarded, alighted) per shuttle."""
    t = state.t
    boarded: list[list[Passenger]] = [[] for _ in state.shuttles]
    alighted: list[list[Passenger]] = [[] for _ in state.shuttles]
    ghosts_served = False
    for shuttle in state.shuttles:
        cell = shuttle.cell
        leaving = [p for p in shuttle.onboard if p.destination == cell]
        for p in leaving:
            shuttle.onboard.remove(p)
            p.status, p.dropoff_time = SERVED, t
            state.served.append(p)
        if leaving:
            alighted[shuttle.index] = leaving
            ghosts_served = config.quirks.duplicate_arrivals
    if ghosts_served:  # ghosts leave the waiting list at their passenger's drop-off
        state.waiting = [p for p in state.waiting if p.status != SERVED]
    for shuttle in state.shuttles:
        cell = shuttle.cell
        for p in state.waiting:
            if p.status == WAITING and p.origin == cell and len(shuttle.onboard) < config.capacity:
                p.status, p.pickup_time, p.shuttle = ONBOARD, t, shuttle.index
                shuttle.onboard.append(p)
                boarded[shuttle.index].append(p)
        if boarded[shuttle.index]:
            _remove_one_entry_each(state.waiting, boarded[shuttle.index])
    for shuttle in state.shuttles:
        shuttle.load_steps += len(shuttle.onboard)
    return boarded, alighted


def _remove_one_entry_each(waiting: list[Passenger], boarded: list[Passenger]) -> None:
    # With duplicate arrivals a passenger is listed twice; like the published env, boarding removes
    # one entry and the other stays behind as a ghost until the drop-off.
    for p in boarded:
        waiting.remove(p)


def abandon(state: EpisodeState) -> None:
    """Waiting requests whose ``max_wait`` has run out leave unserved."""
    t = state.t
    leaving = [
        p for p in state.waiting if p.status == WAITING and p.max_wait is not None and t - p.request_time >= p.max_wait
    ]
    for p in leaving:
        p.status = ABANDONED
    if leaving:
        state.waiting = [p for p in state.waiting if p.status != ABANDONED]


def release(state: EpisodeState, config: ShuttleConfig) -> None:
    """Requests made at or before the current time join the waiting list."""
    passengers, i, t = state.passengers, state.next_release, state.t
    copies = 2 if config.quirks.duplicate_arrivals and t > 0 else 1
    while i < len(passengers) and passengers[i].request_time <= t:
        p = passengers[i]
        p.status = WAITING
        state.waiting.extend([p] * copies)
        i += 1
    state.next_release = i


def all_released(state: EpisodeState) -> bool:
    return state.next_release == len(state.passengers)


def nobody_left(state: EpisodeState) -> bool:
    return not state.waiting and not any(s.onboard for s in state.shuttles)
