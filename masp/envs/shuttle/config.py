"""Validated configuration of the shuttle environment, its presets and the published env's quirks.

Every keyword argument of ``shuttle_v0.parallel_env`` lands here. ``build_config(**kwargs)`` starts
from a preset, applies the overrides, and checks every field, so a bad value fails at construction
with a ``ValueError`` that names it, not at the first step: a bad value reads
``env.<option> must be <what>, got <value>`` (``masp.core.validation``'s one shape).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from masp.core import validation
from masp.core.validation import Limit
from masp.core.validation import is_int as _is_int

from .observation import observation_size, state_size
from .tasks import on_network, task_options

Cell = tuple[int, int]

HEADINGS = ("north", "east", "south", "west")
OBSERVATIONS = ("paper", "full")
OBSERVATION_FRAMES = ("grid", "heading")
ACTION_MODES = ("turn", "stop")
GUIDANCES = ("paper", "off")
REWARDS = ("paper", "service")
REWARD_SHARING = ("individual", "team")
DEMANDS = ("paper", "poisson", "scenario")
PRESETS = ("paper", "default")
# Bounds on the demand a config may define: every request is drawn at reset and scanned every step,
# so an unbounded one (poisson_rate=1e9) would hang reset() instead of failing here.
MAX_REQUESTS = 100_000  # requests in one episode's paper schedule, or in one Poisson draw (longer draws are cut)
MAX_EXPECTED_POISSON_REQUESTS = MAX_REQUESTS // 2  # so the cut (70 standard deviations up) never shapes a draw
MAX_POISSON_HORIZON = 100_000  # steps of Poisson arrivals drawn at reset
# Bounds on the fleet, the grid and what is listed, far above the paper (1 shuttle, 10x10) and the city-scale
# work to come (hundreds of shuttles): a slip (an extra zero) is refused here, not by exhausting memory.
# docs/env.md lists them; ShuttleConfig._check_memory bounds what they allocate together.
MAX_SHUTTLES = Limit(4096, "shuttles in one env")
MAX_GRID_SIDE = Limit(1024, "cells along one side of the grid")
MAX_CAPACITY = Limit(1024, "passengers one shuttle carries")
MAX_STEPS = Limit(1_000_000, "steps of one episode")  # max_cycles, and the durations counted in steps
MAX_LISTED = Limit(1024, "requests one observation lists")
MAX_FUTURE = Limit(10_000, "requests to come that state() lists")
MAX_SCENARIO = Limit(10_000, "requests of one scenario")


@dataclass(frozen=True)
class Quirks:
    """Behaviours of the published env that masp fixes unless asked to reproduce them.

    Each field is True when the published behaviour is kept (``faithful=True`` sets all of them).
    ``docs/published-env.md`` describes each one.
    """

    stale_guidance_after_reset: bool = False  # the blocked set survives reset()
    duplicate_arrivals: bool = False  # P4..P6 inserted twice into the waiting list (ghosts)
    dropoff_cost_plus: bool = False  # drop-off priority = distance + ride time (favours LIFO)
    terminate_when_current_served: bool = False  # ends once all *generated so far* are served
    time_limit_as_termination: bool = False  # the step limit reported as terminated
    guidance_from_previous_step: bool = False  # guidance uses the lists before this step's events

    @classmethod
    def all_on(cls) -> Quirks:
        return cls(**{f.name: True for f in fields(cls)})


@dataclass(frozen=True)
class ShuttleConfig:
    """Everything that defines an episode. Defaults are the paper's setting with the quirks fixed."""

    n_shuttles: int = 1
    grid_size: Cell = (10, 10)
    capacity: int = 6
    start_cells: tuple[Cell, ...] | None = None  # None: every shuttle at the grid centre
    start_headings: tuple[str, ...] | None = None  # None: every shuttle facing north
    max_cycles: int = 500
    # demand
    demand: str = "paper"
    initial_requests: int = 3  # paper schedule: requests at t = 0 ...
    request_interval: int = 10  # ... then one every `request_interval` steps ...
    total_requests: int = 6  # ... until this many were made (at most MAX_REQUESTS)
    poisson_rate: float = 0.3  # Poisson demand: expected requests per step ...
    # ... for steps 1..horizon (plus `initial_requests` at t = 0). Bounded so that reset() ends: the
    # horizon by MAX_POISSON_HORIZON (100,000 steps), the expected count initial_requests + poisson_rate *
    # poisson_horizon by MAX_EXPECTED_POISSON_REQUESTS (50,000), a draw by MAX_REQUESTS (100,000)
    poisson_horizon: int = 100
    scenario: tuple[dict, ...] | None = None  # explicit requests, each before max_cycles (demand.parse_scenario)
    max_wait: int | None = None  # a waiting request leaves after this many steps
    max_ride: int | None = None  # ride time above this counts as a violation in the metrics
    # interface
    observation: str = "paper"
    max_waiting_observed: int = 8  # "full" observation and state(): waiting requests listed
    max_onboard_observed: int = 6  # "full" observation and state(): onboard requests listed
    other_onboard_observed: int = 0  # "full" observation: each other shuttle's k next drop-offs (nearest first)
    # state() only, never an observation: the next k requests not yet made, so that a centralized
    # critic can condition its baseline on the demand to come (an input-driven baseline, Mao et al. 2019)
    state_future_requests: int = 0
    other_targets_observed: bool = False  # "full" + "stop" actions: the stop each other shuttle's last action named
    observation_frame: str = "grid"  # "full" observation: offsets in grid axes or (ahead, right) of the heading
    action_masks: bool = False
    # "turn": forward / left / right (/ stay), the paper's actions. "stop": each action names where to
    # drive (hold, home, one of the listed onboard drop-offs or waiting pickups) and the env steers
    # one step along a shortest way there; see observation.stop_targets.
    action_mode: str = "turn"
    stay_action: bool = False
    guidance: str = "paper"
    reward: str = "paper"
    reward_sharing: str = "individual"
    service_reward_scale: float = 0.1  # "service" reward: minus this per passenger per step
    render_mode: str | None = None
    quirks: Quirks = field(default_factory=Quirks)

    # -- derived ------------------------------------------------------------------------------
    @property
    def width(self) -> int:
        return self.grid_size[0]

    @property
    def height(self) -> int:
        return self.grid_size[1]

    @property
    def n_actions(self) -> int:
        if self.action_mode == "stop":
            return 2 + self.max_onboard_observed + self.max_waiting_observed
        return 4 if self.stay_action else 3

    def shuttle_starts(self) -> list[tuple[Cell, int]]:
        cells = self.start_cells or ((self.width // 2, self.height // 2),) * self.n_shuttles
        headings = self.start_headings or ("north",) * self.n_shuttles
        return [(tuple(c), HEADINGS.index(h)) for c, h in zip(cells, headings)]

    # -- validation ---------------------------------------------------------------------------
    def __post_init__(self) -> None:
        validation.plain_fields(self)  # numpy scalars taken as Python ones, and kept so
        self._check_fleet()
        self._check_demand()
        self._check_interface()
        self._check_rewards()
        self._check_memory()

    def _check_fleet(self) -> None:
        _check_int(self, "n_shuttles", 1, MAX_SHUTTLES)
        if not (isinstance(self.grid_size, tuple) and len(self.grid_size) == 2):
            validation.fail("env.grid_size", "an int or a (width, height) pair", self.grid_size)
        if not all(_is_int(side) and side >= 2 for side in self.grid_size):
            validation.fail("env.grid_size", "a pair of integers >= 2", self.grid_size)
        if max(self.grid_size) > MAX_GRID_SIDE.value:
            validation.fail(
                "env.grid_size",
                f"a pair of integers in [2, {MAX_GRID_SIDE.value}] (masp's limit on {MAX_GRID_SIDE.counts})",
                self.grid_size,
            )
        _check_int(self, "capacity", 1, MAX_CAPACITY)
        _check_int(self, "max_cycles", 1, MAX_STEPS)
        self._check_start_cells()
        self._check_start_headings()

    def _check_start_cells(self) -> None:
        if self.start_cells is None:
            return
        if not isinstance(self.start_cells, tuple):
            validation.fail("env.start_cells", "a list of (x, y) cells, one per shuttle", self.start_cells)
        if len(self.start_cells) != self.n_shuttles:
            validation.fail("env.start_cells", f"{self.n_shuttles} cells, one per shuttle", self.start_cells)
        for k, cell in enumerate(self.start_cells):
            if not (isinstance(cell, tuple) and len(cell) == 2 and all(_is_int(v) for v in cell)):
                validation.fail(f"env.start_cells[{k}]", "a pair of integers (x, y)", cell)
            if not (0 <= cell[0] < self.width and 0 <= cell[1] < self.height):
                raise ValueError(f"start cell {cell!r} is outside the {self.width}x{self.height} grid")

    def _check_start_headings(self) -> None:
        if self.start_headings is None:
            return
        if not isinstance(self.start_headings, tuple):
            validation.fail("env.start_headings", "a list of headings, one per shuttle", self.start_headings)
        if len(self.start_headings) != self.n_shuttles:
            validation.fail("env.start_headings", f"{self.n_shuttles} headings, one per shuttle", self.start_headings)
        for k, heading in enumerate(self.start_headings):
            validation.choice(f"env.start_headings[{k}]", heading, HEADINGS)

    def _check_demand(self) -> None:
        _check_choice(self, "demand", DEMANDS)
        for name in ("initial_requests", "total_requests"):
            _check_int(self, name, 0, MAX_REQUESTS)
        _check_int(self, "request_interval", 1, MAX_STEPS)
        _check_int(self, "poisson_horizon", 0, MAX_POISSON_HORIZON)
        _check_number(self, "poisson_rate", 0.0, strict=False)
        for name in ("max_wait", "max_ride"):
            if getattr(self, name) is not None:
                _check_int(self, name, 1, MAX_STEPS)
        if self.scenario is not None:
            check_scenario_length("env.scenario", self.scenario)
        if self.demand == "paper" and self.initial_requests > self.total_requests:
            raise ValueError("initial_requests must not exceed total_requests")
        if self.demand == "poisson":
            expected = self.initial_requests + self.poisson_rate * self.poisson_horizon
            if expected > MAX_EXPECTED_POISSON_REQUESTS:
                raise ValueError(
                    f"poisson demand expects initial_requests + poisson_rate * poisson_horizon = {expected:g} "
                    f"requests per episode, more than the {MAX_EXPECTED_POISSON_REQUESTS} allowed"
                )
        if self.demand == "scenario" and self.scenario is None:
            raise ValueError("demand='scenario' needs a scenario (a list of requests or a JSON file path)")
        if self.demand != "scenario" and self.scenario is not None:
            raise ValueError(
                f"a scenario is given but demand={self.demand!r} would ignore it: "
                "use demand='scenario' (or leave demand out)"
            )

    def _check_interface(self) -> None:
        for name in ("max_waiting_observed", "max_onboard_observed"):
            _check_int(self, name, 1, MAX_LISTED)
        _check_int(self, "other_onboard_observed", 0, MAX_LISTED)
        _check_int(self, "state_future_requests", 0, MAX_FUTURE)
        for name in ("other_targets_observed", "action_masks", "stay_action"):
            _check_flag(self, name)
        _check_choice(self, "observation", OBSERVATIONS)
        _check_choice(self, "observation_frame", OBSERVATION_FRAMES)
        if self.observation != "full" and (self.observation_frame != "grid" or self.other_onboard_observed):
            raise ValueError(
                "observation_frame and other_onboard_observed need observation='full' "
                "(the paper's 11 floats have a fixed layout)"
            )
        _check_choice(self, "action_mode", ACTION_MODES)
        if self.other_targets_observed and self.action_mode != "stop":
            raise ValueError(
                "other_targets_observed needs action_mode='stop' (only a stop action names where a shuttle is going)"
            )
        if self.action_mode == "stop" and (self.observation != "full" or not self.stay_action):
            raise ValueError(
                "action_mode='stop' needs observation='full' (its actions name the listed stops) "
                "and stay_action=True (holding and arriving both stay)"
            )
        _check_choice(self, "guidance", GUIDANCES)
        validation.choice("env.render_mode", self.render_mode, (None, "human", "rgb_array", "ansi"))

    def _check_rewards(self) -> None:
        _check_choice(self, "reward", REWARDS)
        _check_choice(self, "reward_sharing", REWARD_SHARING)
        _check_number(self, "service_reward_scale", 0.0, strict=True)

    def _check_memory(self) -> None:
        """What the env allocates from these options (every shuttle's observation space, with its two
        bound arrays, and one step's observations and state, all float32) must fit in validation.MAX_BYTES."""
        floats = 3 * self.n_shuttles * observation_size(self) + state_size(self)
        sizes = ("n_shuttles", "max_waiting_observed", "max_onboard_observed", "state_future_requests")
        sizes += ("other_onboard_observed",) if self.observation == "full" else ()
        validation.within_memory(
            "the observation spaces and one step's observations and state",
            4 * floats,
            {f"env.{name}": getattr(self, name) for name in sizes if getattr(self, name)},
        )


# What reset(options=...) may hold. "options" is PettingZoo's probe: its parallel_api_test calls
# reset(options={"options": 1}) to check that reset takes options, and ignores the episode.
RESET_OPTIONS = ("scenario", "options")


def reset_scenario(seed: Any, options: Any) -> list | tuple | None:
    """``reset``'s ``seed`` (None or an integer >= 0) and ``options`` (None or a mapping of ``RESET_OPTIONS``)
    checked, so a typo is refused rather than playing the configured demand; the scenario they name, if any."""
    validation.integer("seed", seed, 0, optional=True)
    if options is None:
        return None
    validation.mapping("reset options", options)
    validation.reject_unknown("reset", options, RESET_OPTIONS)  # a typo would play the configured demand
    scenario = validation.plain(options.get("scenario"))  # parse_scenario takes Python ints
    check_scenario_length("options['scenario']", scenario)
    return scenario


def check_scenario_length(where: str, scenario: Any) -> None:
    """A scenario holds at most ``MAX_SCENARIO`` requests (every one is checked, and scanned every step)."""
    if isinstance(scenario, list | tuple) and len(scenario) > MAX_SCENARIO.value:
        raise ValueError(
            f"{where} must hold at most {MAX_SCENARIO.value} requests (masp's limit on {MAX_SCENARIO.counts}), "
            f"got {len(scenario)}"
        )


def _check_int(cfg: ShuttleConfig, name: str, minimum: int, maximum: int | Limit | None = None) -> None:
    validation.integer(f"env.{name}", getattr(cfg, name), minimum, maximum)


def _check_number(cfg: ShuttleConfig, name: str, minimum: float, strict: bool) -> None:
    validation.number(f"env.{name}", getattr(cfg, name), minimum, open_low=strict)


def _check_flag(cfg: ShuttleConfig, name: str) -> None:
    validation.flag(f"env.{name}", getattr(cfg, name))


def _check_choice(cfg: ShuttleConfig, name: str, choices: tuple[str, ...]) -> None:
    validation.choice(f"env.{name}", getattr(cfg, name), choices)


# The paper's setting (preprint §5.3-5.6) is the dataclass default; "default" is kept as an alias
# so configs can say what they mean. A preset never sets quirks: `faithful` does.
_PRESET_OVERRIDES: dict[str, dict[str, Any]] = {"paper": {}, "default": {}}
_QUIRK_NAMES = tuple(f.name for f in fields(Quirks))
_CONFIG_NAMES = tuple(f.name for f in fields(ShuttleConfig) if f.name != "quirks")


def build_config(task: str | None = None, **options: Any) -> ShuttleConfig:
    """A validated config from a named benchmark task's settings (``tasks.TASKS``) and the options given,
    which override the task's:

    >>> build_config(task="fleet_n4", poisson_rate=0.6).poisson_rate
    0.6

    A task that places its shuttles needs as many places for another fleet, or none (all at the centre):

    >>> build_config(task="fleet_n4", n_shuttles=8, start_cells=None).n_shuttles
    8
    """
    if task is not None:
        options = {**task_options(task), **options}
        if on_network(task):
            raise ValueError(
                f"task {task!r} drives on a road network, which only the array core plays: "
                f"shuttle_v0.parallel_env(task={task!r}) or vector_env(task={task!r})"
            )
    return _build(**options)


def _build(preset: str = "paper", faithful: bool = False, **overrides: Any) -> ShuttleConfig:
    """A validated config from a preset, the ``faithful`` switch, quirk switches and field overrides.

    ``faithful=True`` turns every quirk on; single quirks can still be set by name, e.g.
    ``build_config(duplicate_arrivals=True)``.
    """
    validation.choice("env.preset", preset, tuple(_PRESET_OVERRIDES))
    validation.flag("env.faithful", faithful)
    validation.reject_unknown("shuttle env", overrides, _CONFIG_NAMES + _QUIRK_NAMES)
    quirks = Quirks.all_on() if faithful else Quirks()
    quirk_overrides = {k: overrides.pop(k) for k in list(overrides) if k in _QUIRK_NAMES}
    for name, value in quirk_overrides.items():
        validation.flag(f"env.{name}", value)
    quirks = dataclasses.replace(quirks, **quirk_overrides)
    values = {**_PRESET_OVERRIDES[preset], **overrides}
    values = _normalise(values)
    return ShuttleConfig(quirks=quirks, **values)


def _normalise(values: dict[str, Any]) -> dict[str, Any]:
    """Turn user-friendly forms (int grid, lists, a scenario path) into the dataclass's types.

    Only the forms named here are converted; anything else reaches the checks as given, so that
    their error shows the value the user wrote (a float cell is never rounded, a string never split).
    """
    out = dict(values)
    grid = out.get("grid_size")
    if _is_int(grid):
        out["grid_size"] = (grid, grid)
    elif isinstance(grid, list):
        out["grid_size"] = tuple(grid)
    cells = out.get("start_cells")
    if isinstance(cells, list | tuple):
        out["start_cells"] = tuple(tuple(c) if isinstance(c, list | tuple) else c for c in cells)
    if isinstance(out.get("start_headings"), list):
        out["start_headings"] = tuple(out["start_headings"])
    scenario = out.get("scenario")
    if scenario is not None:
        if isinstance(scenario, str | Path):
            scenario = load_scenario_file(scenario)
        if not isinstance(scenario, list | tuple):
            validation.fail("env.scenario", "a list of request objects or a path to a JSON file with one", scenario)
        out["scenario"] = tuple(scenario)
        out.setdefault("demand", "scenario")
    return out


def load_scenario_file(path: str | Path) -> list[dict]:
    """Read a scenario JSON file: a list of {origin, destination, request_time[, max_wait, max_ride]}."""
    path = Path(path)
    data = validation.read_json(path, "scenario file")
    if isinstance(data, dict) and "requests" in data:
        data = data["requests"]
    if not isinstance(data, list):
        raise ValueError(f"scenario file {path} must hold a list of requests (or {{'requests': [...]}})")
    return data
