"""Rewards: "paper" pays exactly what the published env pays (docs/published-env.md); "service" charges time.

Paper: a pickup pays 0.20 plus a speed bonus that falls with the wait relative to 1.75x the trip
length, a drop-off 0.15 plus a bonus on the ride relative to 2.5x the trip length, and the episode's
end pays 0.01 per step left. The paper's vicinity reward and exploration penalty are dead code in the
published env and are not paid. Service: minus ``service_reward_scale`` per passenger per step spent
waiting or riding, so maximising it minimises total passenger time (the W+IV the paper reports).

Sharing: "individual" pays each shuttle for its own pickups and drop-offs plus the completion bonus
(paper), or charges it for its own riders plus an equal 1/N share of the waiting requests (service);
"team" pays every shuttle the fleet's total, the completion bonus counted once.
"""

from __future__ import annotations

from .config import ShuttleConfig
from .types import WAITING, EpisodeState, Passenger

PICKUP_BASE, DROPOFF_BASE = 0.20, 0.15
MAX_WAIT_FACTOR, MAX_RIDE_FACTOR = 1.75, 2.5
COMPLETION_RATE = 0.01


def speed_bonus(elapsed: int, allowance: float, base: float) -> float:
    if elapsed <= 0:
        return 0.0
    return max(0.0, base * (2.0 - elapsed / allowance))


def paper_event_reward(t: int, boarded: list[Passenger], alighted: list[Passenger]) -> float:
    reward = 0.0
    for p in boarded:
        reward += PICKUP_BASE + speed_bonus(t - p.request_time, MAX_WAIT_FACTOR * p.trip_distance, PICKUP_BASE)
    for p in alighted:
        reward += DROPOFF_BASE + speed_bonus(t - p.pickup_time, MAX_RIDE_FACTOR * p.trip_distance, DROPOFF_BASE)
    return reward


def step_rewards(
    state: EpisodeState,
    config: ShuttleConfig,
    boarded: list[list[Passenger]],
    alighted: list[list[Passenger]],
    episode_over: bool,
) -> list[float]:
    """One reward per shuttle; with team sharing every shuttle gets the fleet's total."""
    n = len(state.shuttles)
    if config.reward == "paper":
        events = [
            paper_event_reward(state.t, boarded[i], alighted[i]) if boarded[i] or alighted[i] else 0.0 for i in range(n)
        ]
        common = COMPLETION_RATE * (config.max_cycles - state.t) if episode_over else 0.0
    else:
        scale = config.service_reward_scale
        events = [-scale * len(s.onboard) for s in state.shuttles]
        common_total = -scale * sum(1 for p in state.waiting if p.status == WAITING)
        common = common_total / n if config.reward_sharing == "individual" else common_total
    if config.reward_sharing == "team":
        total = sum(events) + common
        return [total] * n
    return [e + common for e in events]
