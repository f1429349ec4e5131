"""The step rules of masp/envs/shuttle/dynamics.py on hand-built states, each rule at its boundary
(docs/mutation.md): counted distance and occupancy, the served list, abandonment, the published env's
duplicate arrivals, and guidance of a full shuttle."""

from __future__ import annotations

from masp.envs.shuttle.config import build_config
from masp.envs.shuttle.dynamics import (
    FORWARD_ACTION,
    LEFT_ACTION,
    STAY_ACTION,
    abandon,
    move,
    release,
    serve,
    update_guidance,
)
from masp.envs.shuttle.types import ABANDONED, ONBOARD, SERVED, WAITING, EpisodeState, Passenger, Shuttle


def passenger(index=0, origin=(0, 0), destination=(3, 0), request_time=0, **kwargs):
    return Passenger(index, origin, destination, request_time, **kwargs)


def test_distance_counts_each_cell_driven_and_nothing_else():
    shuttle = Shuttle(0, 0, 0, heading=0)  # north = +y
    move(shuttle, FORWARD_ACTION, 5, 5)
    move(shuttle, FORWARD_ACTION, 5, 5)
    assert (shuttle.cell, shuttle.distance) == ((0, 2), 2)
    move(shuttle, STAY_ACTION, 5, 5)
    move(shuttle, LEFT_ACTION, 5, 5)  # faces west: x = -1 is off the grid, the turn alone happens
    assert (shuttle.cell, shuttle.heading, shuttle.distance) == ((0, 2), 3, 2)


def test_occupancy_adds_up_the_passengers_onboard_over_steps():
    rider = passenger(destination=(4, 4), status=ONBOARD, pickup_time=0)
    shuttle = Shuttle(0, 1, 1, heading=0, onboard=[rider])
    state = EpisodeState(t=1, passengers=[rider], shuttles=[shuttle])
    config = build_config()
    serve(state, config)
    serve(state, config)
    assert shuttle.load_steps == 2


def test_a_drop_off_puts_the_passenger_on_the_served_list():
    rider = passenger(destination=(1, 1), status=ONBOARD, pickup_time=0)
    state = EpisodeState(t=3, passengers=[rider], shuttles=[Shuttle(0, 1, 1, heading=0, onboard=[rider])])
    boarded, alighted = serve(state, build_config())
    assert state.served == [rider] and alighted == [[rider]] and boarded == [[]]
    assert (rider.status, rider.dropoff_time) == (SERVED, 3)


def test_abandonment_counts_the_wait_from_the_request():
    late = passenger(request_time=5, max_wait=3, status=WAITING)
    state = EpisodeState(t=7, passengers=[late], shuttles=[], waiting=[late])
    abandon(state)  # waited 2 of 3
    assert state.waiting == [late] and late.status == WAITING
    state.t = 8  # waited 3 of 3
    abandon(state)
    assert state.waiting == [] and late.status == ABANDONED


def test_duplicate_arrivals_list_each_request_twice_from_the_first_step():
    faithful = build_config(duplicate_arrivals=True)
    first, second = passenger(0, request_time=0), passenger(1, request_time=1)
    state = EpisodeState(t=0, passengers=[first, second], shuttles=[])
    release(state, faithful)
    assert state.waiting == [first]  # the published env inserts the initial requests once
    state.t = 1
    release(state, faithful)
    assert state.waiting == [first, second, second] and state.next_release == 2


def test_a_full_shuttle_is_guided_by_its_drop_offs_alone():
    config = build_config(capacity=1)
    rider = passenger(0, destination=(0, 4), status=ONBOARD, pickup_time=0)  # north of the shuttle
    waiting = passenger(1, origin=(4, 0), destination=(4, 4), status=WAITING)  # east of it
    shuttle = Shuttle(0, 0, 0, heading=0, onboard=[rider])
    state = EpisodeState(t=1, passengers=[rider, waiting], shuttles=[shuttle], waiting=[waiting])
    update_guidance(state, config, now=1)
    assert shuttle.guidance.pickup_target is None and shuttle.guidance.dropoff_target is rider
    assert shuttle.guidance.allows(0, 1) and not shuttle.guidance.allows(1, 0)
    roomy = Shuttle(0, 0, 0, heading=0, onboard=[rider])
    update_guidance(EpisodeState(t=1, passengers=[], shuttles=[roomy], waiting=[waiting]), build_config(), now=1)
    assert roomy.guidance.pickup_target is waiting and roomy.guidance.allows(1, 0)
