"""Guards on the planners that one-sided tests let through: the look-ahead planner's scenarios (K different
sampled futures, the same ones for the same seed) and the exact bound's values (equal to a brute-force
optimum on the env's clock, and to the cost of the schedule it returns, not merely below what online
policies score)."""

import numpy as np
import pytest

from masp.algos.darp.check import check_routes
from masp.algos.darp.instance import DarpInstance
from masp.algos.planners.registry import PLANNERS, make_planner
from masp.core.episode import play_episode
from masp.envs import shuttle_v0
from masp.envs.shuttle.config import build_config
from masp.envs.shuttle.types import Passenger
from masp.eval.methods import exact_bound, schedule_metrics

# -- the look-ahead planner's scenarios --------------------------------------------------------------------


def trip(p: Passenger) -> tuple:
    return (p.request_time, p.origin, p.destination)


def record_futures(policy) -> list[tuple[int, tuple]]:
    """Wrap ``policy``'s planning call: every future it plans, as (step, its requests)."""
    seen = []
    plan = policy._plan

    def recording(world, future):
        seen.append((world.t, tuple(trip(p) for p in future)))
        return plan(world, future)

    policy._plan = recording
    return seen


FLEET = dict(n_shuttles=2, grid_size=8, demand="poisson", poisson_rate=0.5, poisson_horizon=60, capacity=3)
FLEET.update(max_cycles=100, observation="full", stay_action=True, guidance="off")
LOOKAHEADS = [
    pytest.param("lookahead_insert", FLEET, id="fleet-poisson"),
    pytest.param("lookahead_exact", {"preset": "paper", **PLANNERS["rolling_exact"].env}, id="one-shuttle-paper"),
]


def play_recorded(name: str, env_options: dict, rule: str, scenarios: int, seed: int, steps: int):
    env = shuttle_v0.parallel_env(**env_options)
    policy = make_planner(name, scenarios=scenarios, rule=rule)
    seen = record_futures(policy)
    actions = []
    play_episode(env, policy, seed=seed, max_steps=steps, on_step=lambda step: actions.append(step.actions))
    return seen, actions, env


@pytest.mark.parametrize(("name", "env_options"), LOOKAHEADS)
@pytest.mark.parametrize("rule", ["consensus", "expectation"])
def test_the_look_ahead_plans_k_different_futures_at_every_step(name, env_options, rule):
    scenarios = 5
    seen, _, _ = play_recorded(name, env_options, rule, scenarios, seed=3, steps=6)
    by_step: dict[int, set] = {}
    for t, future in seen:
        by_step.setdefault(t, set()).add(future)
    assert sorted(by_step) == list(range(6)) or sorted(by_step) == list(range(1, 7))  # "expectation" plans at t + 1
    for t, futures in by_step.items():
        assert len(futures) == scenarios, (t, futures)  # one per scenario, each its own draw
        assert all(future for future in futures)  # demand is still to come: every scenario holds some


@pytest.mark.parametrize(("name", "env_options"), LOOKAHEADS)
def test_the_same_seed_gives_the_same_scenarios_and_actions(name, env_options):
    first = play_recorded(name, env_options, "consensus", 4, seed=11, steps=5)
    again = play_recorded(name, env_options, "consensus", 4, seed=11, steps=5)
    assert first[0] == again[0] and first[1] == again[1]
    assert len({future for t, future in first[0] if t == 0}) == 4  # and not one future four times


def test_the_sampled_futures_are_not_the_episodes_own():
    seen, _, env = play_recorded("lookahead_insert", FLEET, "consensus", 5, seed=5, steps=4)
    real = {trip(p) for p in env.world.passengers}
    for _, future in seen:
        assert not set(future) <= real  # drawn from the demand model, not read from the episode


# -- the exact bound: two-sided, on the env's clock ----------------------------------------------------------


def manhattan(a, b) -> int:
    return abs(a[0] - b[0]) + abs(a[1] - b[1])


def orders(n: int, capacity: int):
    """Every pickup/drop-off order of ``n`` requests, each pickup before its drop-off, at most ``capacity`` on board."""

    def extend(prefix, waiting, onboard):
        if not waiting and not onboard:
            yield prefix
        for j in sorted(waiting):
            if len(onboard) < capacity:
                yield from extend((*prefix, (j, "pickup")), waiting - {j}, onboard | {j})
        for j in sorted(onboard):
            yield from extend((*prefix, (j, "dropoff")), waiting, onboard - {j})

    yield from extend((), frozenset(range(n)), frozenset())


def brute_force_service(passengers: list[Passenger], start, capacity: int) -> int:
    """The least total service time (drop-off - request time) over every order, each served as early as the env
    allows: one cell per step from ``start`` at t = 0, a request made at t boarding from t + 1."""
    best = None
    for order in orders(len(passengers), capacity):
        time, here, total = 0, start, 0
        for j, kind in order:
            p = passengers[j]
            cell = p.origin if kind == "pickup" else p.destination
            time += manhattan(here, cell)
            here = cell
            if kind == "pickup":
                time = max(time, p.request_time + 1)
            else:
                total += time - p.request_time
        best = total if best is None else min(best, total)
    return best


def passengers_of(*requests) -> list[Passenger]:
    return [Passenger(i, origin, destination, t) for i, (origin, destination, t) in enumerate(requests)]


PAPER = build_config(preset="paper")  # one shuttle at (5, 5), capacity 6


@pytest.mark.parametrize(
    ("requests", "service"),
    [
        # made at t = 0 where the shuttle stands: it boards at t = 1 (not 0), rides one cell
        ([((5, 5), (5, 6), 0)], [2]),
        # two cells away: the shuttle is there at t = 2, after the request could board (t = 1)
        ([((5, 7), (5, 9), 0)], [4]),
        # made at t = 3 next door: the shuttle waits there, boards at t = 4, drops off at t = 5
        ([((5, 6), (6, 6), 3)], [2]),
        # a shared ride: P1 boards at t = 1, P2 (made at t = 1) as the shuttle passes at t = 2, both off at t = 3
        ([((5, 6), (5, 8), 0), ((5, 7), (5, 8), 1)], [3, 2]),
    ],
)
def test_the_exact_bound_has_the_hand_computed_values(requests, service):
    passengers = passengers_of(*requests)
    schedule = exact_bound(passengers, PAPER, {})
    assert [drop - p.request_time for p, drop in zip(passengers, schedule.dropoff)] == service
    assert schedule_metrics(passengers, schedule)["mean_service"] == pytest.approx(np.mean(service))


def random_instances(count: int, n_max: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        n = int(rng.integers(1, n_max + 1))
        requests = []
        for _ in range(n):
            origin = tuple(int(v) for v in rng.integers(3, 8, 2))  # near the start, so releases bind
            destination = origin
            while destination == origin:
                destination = tuple(int(v) for v in rng.integers(3, 8, 2))
            requests.append((origin, destination, int(rng.integers(0, 8))))
        yield passengers_of(*requests)


@pytest.mark.parametrize("capacity", [1, 2, 6])
def test_the_exact_bound_equals_a_brute_force_optimum_on_the_env_clock(capacity):
    config = build_config(preset="paper", capacity=capacity)
    for passengers in random_instances(25, 4, seed=capacity):
        schedule = exact_bound(passengers, config, {})
        value = sum(drop - p.request_time for p, drop in zip(passengers, schedule.dropoff))
        assert value == brute_force_service(passengers, (5, 5), capacity), passengers


def tight_instance(passengers: list[Passenger], start, capacity: int, pickup, dropoff) -> DarpInstance:
    """A DARP instance whose time windows are the schedule's own event times: the checker accepts a route
    exactly when the shuttle can reach every event at its time. Open route: the end depot is 0 away from all."""
    n, big = len(passengers), 1e9
    cells = [start] + [p.origin for p in passengers] + [p.destination for p in passengers] + [start]
    distance = np.array([[manhattan(a, b) for b in cells] for a in cells], float)
    distance[:, -1] = distance[-1, :] = 0.0
    times = np.array([0.0, *pickup, *dropoff, big])
    return DarpInstance(
        name="bound",
        n_vehicles=1,
        n_requests=n,
        max_route_duration=big,
        capacity=capacity,
        max_ride_time=big,
        coords=np.array(cells, float),
        service_time=np.zeros(2 * n + 2),
        load=np.array([0] + [1] * n + [-1] * n + [0]),
        tw_start=np.concatenate([[0.0], times[1:-1], [0.0]]),
        tw_end=times,
        start_depot=0,
        end_depot=2 * n + 1,
        distance=distance,
    )


def test_the_exact_bound_is_the_cost_of_a_schedule_the_darp_checker_accepts():
    config = build_config(preset="paper", capacity=2)
    for passengers in random_instances(20, 5, seed=7):
        schedule = exact_bound(passengers, config, {})
        n = len(passengers)
        assert all(pick >= p.request_time + 1 for p, pick in zip(passengers, schedule.pickup))  # the env's clock
        events = sorted(
            [(drop, 0, n + 1 + j) for j, drop in enumerate(schedule.dropoff)]
            + [(pick, 1, 1 + j) for j, pick in enumerate(schedule.pickup)]
        )  # at one time, drop-offs before pickups
        instance = tight_instance(passengers, (5, 5), 2, schedule.pickup, schedule.dropoff)
        assert check_routes(instance, [[node for _, _, node in events]]) == pytest.approx(schedule.distance)
        metrics = schedule_metrics(passengers, schedule)
        services = [drop - p.request_time for p, drop in zip(passengers, schedule.dropoff)]
        assert metrics["mean_service"] == pytest.approx(np.mean(services))
        assert sum(services) == brute_force_service(passengers, (5, 5), 2)


def test_a_schedule_the_shuttle_cannot_keep_is_refused_by_the_tight_instance():
    """The check above can fail: a drop-off one step too early is out of reach."""
    passengers = passengers_of(((5, 7), (5, 9), 0))
    instance = tight_instance(passengers, (5, 5), 1, [2], [3])
    with pytest.raises(ValueError, match="time window violated"):
        check_routes(instance, [[1, 2]])
