"""Every method the evaluator can run, by name.

Online methods drive the env step by step through the shared policy interface. Offline methods see
the whole episode's demand in advance and are scored on their solver's schedule (free moves: no
headings, no guidance), as the paper scores its DARP. Methods are given by name (plus options), so a
worker process can rebuild them: ``MethodSpec("policy", {"path": "runs/x/ppo_final.zip"})`` or the
string ``"policy:runs/x/ppo_final.zip"``.
"""

from __future__ import annotations

import difflib
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from masp.algos.darp.requests import GridRequest
from masp.algos.planners.registry import PLANNER_ENV, PLANNERS, make_planner
from masp.core.episode import Policy
from masp.core.extras import require
from masp.data import pretrained_env, pretrained_model
from masp.envs.shuttle.config import ShuttleConfig
from masp.envs.shuttle.types import Cell, Passenger
from masp.networks.travel import MANHATTAN, Travel


@dataclass(frozen=True)
class MethodSpec:
    name: str
    options: dict = field(default_factory=dict)
    label: str | None = None  # how reports call it; defaults to the name

    @property
    def title(self) -> str:
        return self.label or self.name

    @staticmethod
    def parse(text: str | MethodSpec) -> MethodSpec:
        """``"nearest"``, ``"policy:path.zip"`` or ``"label=policy:path.zip"``."""
        if isinstance(text, MethodSpec):
            return text
        label, sep, rest = text.partition("=")
        if not sep or ":" in label:  # the "=" is inside a path or an argument, not after a label
            label, rest = None, text
        elif not label:
            raise ValueError(f"method {text!r} has an empty label before '='")
        name, has_arg, arg = rest.partition(":")
        if name not in ONLINE and name not in OFFLINE:
            close = difflib.get_close_matches(name, available_methods(), n=1)
            guess = f"; did you mean {close[0]!r}?" if close else ""
            raise ValueError(
                f"unknown method {name!r} in {text!r}{guess} (available: {', '.join(available_methods())})"
            )
        if has_arg and name not in TAKES_PATH:
            raise ValueError(f"method {name!r} takes no argument, got {text!r}")
        if name in TAKES_PATH and not arg:
            raise ValueError(f"method {name!r} needs a model path: {name}:{TAKES_PATH[name]}")
        if arg.startswith(PRETRAINED):  # a shipped model's name is checked now, before any model is loaded
            pretrained_model(arg.removeprefix(PRETRAINED), name)
        return MethodSpec(name, {"path": arg} if arg else {}, label)


@dataclass(frozen=True)
class OfflineSchedule:
    """An offline method's answer: per-request times, or why there is none."""

    pickup: list[int] | None
    dropoff: list[int] | None
    distance: float
    status: str = "ok"


def _planner(name: str, options: dict) -> Policy:
    try:
        return make_planner(name, **options)
    except TypeError:
        raise ValueError(f"method {name!r} takes no option(s) {sorted(options)}") from None


# methods whose argument is a trained model's file, with an example of it
TAKES_PATH = {
    "policy": "runs/<run>/ppo_final.zip",
    "mappo": "runs/<run>/mappo_final.pt",
    "ippo": "runs/<run>/ippo_final.zip",
    "rllib": "runs/<run>/masp_policy.pt",
    "adp": "runs/<run>/adp_value.pt",
}


def _needs_path(name: str, options: dict) -> str:
    require("learn", f"method {name}")
    if "path" not in options:
        raise ValueError(f"method '{name}' needs a model path: {name}:{TAKES_PATH[name]}")
    path = options["path"]
    if path.startswith(PRETRAINED):
        return str(pretrained_model(path.removeprefix(PRETRAINED), name))
    return path


PRETRAINED = "pretrained:"  # a model that ships with masp, by name: policy:pretrained:paper_full


def _learned(options: dict) -> Policy:
    from masp.algos.sb3.policy import LearnedPolicy

    path = _needs_path("policy", options)
    return LearnedPolicy.load(path, deterministic=options.get("deterministic", True))


class _SharedSB3:
    """An IPPO model: one SB3 policy applied to every live shuttle's observation."""

    name = "ippo"

    def __init__(self, model, deterministic: bool) -> None:
        self.model, self.deterministic = model, deterministic

    def reset(self, env, seed: int | None = None) -> None:
        self.env = env

    def act(self, observations: dict, infos: dict) -> dict[str, int]:
        from masp.algos.ippo import shared_actions

        return shared_actions(self.model, observations, self.env.agents, self.deterministic)


def _mappo(options: dict) -> Policy:
    from masp.algos.mappo import MAPPOPolicy

    path = _needs_path("mappo", options)
    return MAPPOPolicy.from_checkpoint(path, deterministic=options.get("deterministic", True))


def _rllib(options: dict) -> Policy:
    from masp.algos.rllib.policy import RLlibPolicy  # reads masp's policy file, never RLlib's pickles

    path = _needs_path("rllib", options)
    return RLlibPolicy.load(path, deterministic=options.get("deterministic", True))


def _ippo(options: dict) -> Policy:
    from masp.core.checkpoints import load_ppo  # reads the file without unpickling it

    path = _needs_path("ippo", options)
    return _SharedSB3(load_ppo(path), options.get("deterministic", True))


def _adp(options: dict) -> Policy:
    """``weight`` (default 1) scales the learned value: 0 is the same dispatcher with the value switched off."""
    from masp.algos.value.dispatcher import ValueDispatcher  # reads the file with weights_only loading

    return ValueDispatcher.load(_needs_path("adp", options), options.get("weight", 1.0))


# name -> (factory, env overrides): every planner of the registry, then the trained models
ONLINE: dict[str, tuple[Callable[[dict], Policy], dict]] = {
    **{name: (functools.partial(_planner, name), planner.env) for name, planner in PLANNERS.items()},
    "policy": (_learned, {}),
    "mappo": (_mappo, {}),
    "ippo": (_ippo, {}),
    "rllib": (_rllib, {}),
    "adp": (_adp, PLANNER_ENV),  # a planner with a learned value: it drives as the planners do
}


def _requests(passengers: list[Passenger], env_clock: bool) -> list[GridRequest]:
    # In the env a request made at t can board from t + 1; the published DARP lets it board at t.
    shift = 1 if env_clock else 0
    return [GridRequest(p.origin, p.destination, p.request_time + shift, p.max_wait, p.max_ride) for p in passengers]


def _solver_config(options: dict, lns_iterations: int):
    """The offline solvers' search budget from a method's options: a step count, so the same demand always
    gets the same tour (``time_limit_s``: an optional cap that breaks that when it binds)."""
    from masp.algos.darp.problem import DarpSolverConfig

    return DarpSolverConfig(
        lns_iterations=options.get("lns_iterations", lns_iterations),
        solution_limit=options.get("solution_limit"),
        time_limit_s=options.get("time_limit_s"),
        scale=1,
    )


def _starts(config: ShuttleConfig, starts: list[Cell] | None) -> list[Cell]:
    """Where the vehicles start: ``starts`` (the world's places at its reset), else the config's grid cells."""
    return [cell for cell, _ in config.shuttle_starts()] if starts is None else list(starts)


def offline_darp(
    passengers: list[Passenger], config: ShuttleConfig, options: dict, travel: Travel = MANHATTAN, starts=None
) -> OfflineSchedule:
    """The paper's DARP: minimum route distance, closed routes, waiting free, release = request time."""
    from masp.algos.darp.grid import GRID_CONFIG, paper_darp, solve_grid_darp

    requests = _requests(passengers, env_clock=False)
    solver_config = _solver_config(options, GRID_CONFIG.lns_iterations)
    starts = _starts(config, starts)
    if travel is MANHATTAN and config.n_shuttles == 1 and starts[0] == (5, 5) and config.capacity == 6:
        solution = paper_darp(requests, solver_config)
    else:
        solution = solve_grid_darp(
            requests, starts, config.capacity, objective="distance", config=solver_config, travel=travel
        )
    return OfflineSchedule(solution.pickup_time, solution.dropoff_time, solution.route_distance)


def offline_service(
    passengers: list[Passenger], config: ShuttleConfig, options: dict, travel: Travel = MANHATTAN, starts=None
) -> OfflineSchedule:
    """OR-Tools on total passenger service time, open routes, on the env's clock, any fleet size."""
    from masp.algos.darp.grid import SERVICE_LNS_ITERATIONS, solve_grid_darp

    solver_config = _solver_config(options, SERVICE_LNS_ITERATIONS)
    solution = solve_grid_darp(
        _requests(passengers, env_clock=True),
        _starts(config, starts),
        config.capacity,
        objective="service_time",
        open_routes=True,
        config=solver_config,
        travel=travel,
    )
    return OfflineSchedule(solution.pickup_time, solution.dropoff_time, solution.route_distance)


def exact_bound(
    passengers: list[Passenger], config: ShuttleConfig, options: dict, travel: Travel = MANHATTAN, starts=None
) -> OfflineSchedule:
    """The perfect-information optimum of total service time for one shuttle with free moves, on
    the env's clock: no online policy in the env can do better on the same demand."""
    from masp.algos.darp.exact import solve_exact

    if config.n_shuttles != 1:
        raise ValueError("exact_bound solves single-shuttle instances only")
    solution = solve_exact(
        _requests(passengers, env_clock=True),
        _starts(config, starts)[0],
        config.capacity,
        objective=options.get("objective", "service_time"),
        travel=travel,
    )
    return OfflineSchedule(list(solution.pickup_times), list(solution.dropoff_times), solution.distance)


# (passengers, config, options, travel, starts) -> the schedule; ``travel`` and ``starts`` are the world's
OFFLINE: dict[str, Callable[..., OfflineSchedule]] = {
    "offline_darp": offline_darp,
    "offline_service": offline_service,
    "exact_bound": exact_bound,
}


def method_env(spec: MethodSpec, on_network: bool = False) -> dict:
    """The env options a method drives in over the evaluated env's: a planner's defaults, or those a shipped
    model was trained in (its entry's ``env`` in ``models.json``, e.g. stop actions). On a road network a
    planner drives with the task's stop actions (the array core has no guidance and no turn actions)."""
    if spec.name in OFFLINE or (on_network and spec.name in PLANNERS):
        return {}
    path = spec.options.get("path", "")
    if path.startswith(PRETRAINED):
        return pretrained_env(path.removeprefix(PRETRAINED), spec.name)
    return ONLINE[spec.name][1]


def available_methods() -> list[str]:
    return [*ONLINE, *OFFLINE]


def check_offline(name: str, config: ShuttleConfig) -> None:
    """Refuse, before any episode, a config the offline method cannot solve (or a missing extra)."""
    if name != "exact_bound":
        require("darp", f"method {name}")
    if name == "exact_bound" and config.n_shuttles != 1:
        raise ValueError(f"exact_bound solves single-shuttle instances only (this env has {config.n_shuttles})")


def schedule_metrics(
    passengers: list[Passenger], schedule: OfflineSchedule, travel: Travel = MANHATTAN
) -> dict[str, Any]:
    """The env's episode metrics for an offline schedule, with the same definitions (an offline method
    sees every request of the episode, so none is left unreleased); trips timed by ``travel``."""
    n = len(passengers)
    trips = sum(travel.time(p.origin, p.destination) for p in passengers)
    known = {"requests": n, "released": n, "ended_early": False}
    if schedule.pickup is None:
        nan = math.nan
        return {
            **known,
            "served": 0,
            "unserved": n,
            "mean_wait": nan,
            "mean_in_vehicle": nan,
            "mean_service": nan,
            "end_time": nan,
            "distance": nan,
            "cumulative_trip_distance": trips,
        }
    waits = [pick - p.request_time for p, pick in zip(passengers, schedule.pickup)]
    rides = [drop - pick for pick, drop in zip(schedule.pickup, schedule.dropoff)]
    mean = lambda values: sum(values) / n if n else math.nan  # noqa: E731 - an episode may have no requests
    return {
        **known,
        "served": n,
        "unserved": 0,
        "mean_wait": mean(waits),
        "mean_in_vehicle": mean(rides),
        "mean_service": mean([w + r for w, r in zip(waits, rides)]),
        "end_time": max(schedule.dropoff, default=math.nan),
        "distance": schedule.distance,
        "cumulative_trip_distance": trips,
    }
