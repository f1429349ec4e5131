"""The paper's guidance: a shuttle may only move closer to its chosen pickup or drop-off target.

The published env enumerates every shortest path to both targets (exponential in the distance) and
blocks every cell not on one. On an open grid the cells on shortest paths between two cells are
exactly their bounding rectangle, so the same blocked set is two rectangle tests (see
docs/published-env.md, "Guidance").
"""

from __future__ import annotations

from .types import ONBOARD, WAITING, Cell, Guidance, Passenger, Shuttle, spanning_rect

UNRESTRICTED = Guidance(unrestricted=True)


def pickup_target(cell: Cell, waiting: list[Passenger], now: int) -> Passenger | None:
    """The waiting passenger with the lowest ``distance - elapsed wait``; ties to the first listed.

    A ghost (an entry left behind by the published env's double insertion, already onboard) keeps
    the elapsed wait it had on the step before its pickup, as in the published code.
    """
    best, best_cost = None, None
    x, y = cell
    for p in waiting:
        if p.status == WAITING:
            elapsed = now - p.request_time
        elif p.status == ONBOARD:  # ghost
            elapsed = p.pickup_time - 1 - p.request_time
        else:
            continue
        cost = abs(x - p.origin[0]) + abs(y - p.origin[1]) - elapsed
        if best_cost is None or cost < best_cost:
            best, best_cost = p, cost
    return best


def dropoff_target(cell: Cell, onboard: list[Passenger], now: int, plus_sign: bool) -> Passenger | None:
    """The onboard passenger with the lowest ``distance -/+ ride time``; ties to the earliest boarded.

    The published code adds the ride time (``plus_sign``), which favours whoever boarded last; the
    fix subtracts it, so a passenger who has ridden longer is dropped off first.
    """
    best, best_cost = None, None
    x, y = cell
    sign = 1 if plus_sign else -1
    for p in onboard:
        cost = abs(x - p.destination[0]) + abs(y - p.destination[1]) + sign * (now - p.pickup_time)
        if best_cost is None or cost < best_cost:
            best, best_cost = p, cost
    return best


def guidance_for(shuttle: Shuttle, waiting: list[Passenger], now: int, plus_sign: bool) -> Guidance:
    cell = shuttle.cell
    tp = pickup_target(cell, waiting, now)
    td = dropoff_target(cell, shuttle.onboard, now, plus_sign)
    rects = []
    # A target on the shuttle's own cell contributes no cell at all (the published path search
    # returns one empty path), so reaching a target with no other one blocks the next move.
    if tp is not None and tp.origin != cell:
        rects.append(spanning_rect(cell, tp.origin))
    if td is not None and td.destination != cell:
        rects.append(spanning_rect(cell, td.destination))
    return Guidance(tuple(rects), unrestricted=False, pickup_target=tp, dropoff_target=td)
