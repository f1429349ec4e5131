"""Run a set of methods on the same seeded demand realizations (common random numbers).

Episode ``i`` of every method is played from ``env.reset(seed=seeds[i])`` (or on ``scenarios[i]``),
so all methods face the same passengers. Work is split into chunks of episodes per method and run
in this process, in a process pool, or on Ray.
"""

from __future__ import annotations

import math
import multiprocessing
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass

import numpy as np

from masp.core.episode import Policy, play_episode
from masp.core.extras import require
from masp.envs import shuttle_v0
from masp.envs.fleet.parallel import FleetParallelEnv
from masp.envs.shuttle.env import ShuttleParallelEnv

from .methods import OFFLINE, ONLINE, MethodSpec, OfflineSchedule, check_offline, method_env, schedule_metrics


@dataclass(frozen=True)
class Episode:
    """One episode to play: a seed, or an explicit scenario (then ``seed`` only names it)."""

    index: int
    seed: int
    scenario: tuple | None = None


def episodes_from_seeds(n: int, base_seed: int = 0) -> list[Episode]:
    return [Episode(i, base_seed + i) for i in range(n)]


def episodes_from_scenarios(scenarios: Sequence[list[dict]]) -> list[Episode]:
    return [Episode(i, i, tuple(s)) for i, s in enumerate(scenarios)]


def _env_for(env_kwargs: dict, spec: MethodSpec, same_env: bool) -> ShuttleParallelEnv | FleetParallelEnv:
    """The env ``spec`` plays in: the per-object env on the grid, the array core's face on a road network."""
    overrides = {} if same_env else method_env(spec, shuttle_v0.drives_on_network(env_kwargs))
    return shuttle_v0.parallel_env(**{**env_kwargs, **overrides})


def _options(episode: Episode) -> dict | None:
    return {"scenario": list(episode.scenario)} if episode.scenario is not None else None


def _reset(env: ShuttleParallelEnv, episode: Episode):
    return env.reset(seed=episode.seed, options=_options(episode))


# Columns that measure this machine's wall time, not the method: the only ones a rerun may change.
WALL_TIME_COLUMNS = ("seconds", "decision_ms", "decision_ms_p99")


class _TimedPolicy:
    """The policy it wraps, with the wall time of each decision (one ``act`` call) recorded."""

    def __init__(self, policy: Policy) -> None:
        self.policy, self.seconds = policy, []

    def reset(self, env, seed: int | None = None) -> None:
        self.seconds = []
        self.policy.reset(env, seed)

    def act(self, observations: dict, infos: dict) -> dict:
        start = time.perf_counter()
        actions = self.policy.act(observations, infos)
        self.seconds.append(time.perf_counter() - start)
        return actions


def _decision_times(seconds: list[float]) -> dict:
    """Mean and 99th-percentile milliseconds per decision over one episode."""
    ms = 1000 * np.asarray(seconds) if seconds else np.full(1, np.nan)
    return {"decision_ms": float(ms.mean()), "decision_ms_p99": float(np.percentile(ms, 99))}


# What a row keeps of each passenger when asked to (``keep_passengers``): enough for the per-hour numbers.
PASSENGER_FIELDS = ("request_time", "pickup_time", "dropoff_time", "status")


def run_online(env: ShuttleParallelEnv, policy: Policy, episode: Episode, keep_passengers: bool = False) -> dict:
    timed = _TimedPolicy(policy)
    report = play_episode(env, timed, seed=episode.seed, options=_options(episode)).report
    metrics = dict(report["metrics"])
    metrics["return"] = report["r"]
    if keep_passengers:
        metrics["passengers"] = [{key: p[key] for key in PASSENGER_FIELDS} for p in report["passengers"]]
    return {**metrics, **_decision_times(timed.seconds)}


def run_offline(env: ShuttleParallelEnv, solve, options: dict, episode: Episode) -> dict:
    from masp.algos.darp.exact import InfeasibleError
    from masp.algos.darp.problem import DarpSolveError

    _reset(env, episode)
    world = env.world
    passengers, starts = world.passengers, [vehicle.cell for vehicle in world.shuttles]
    start = time.perf_counter()
    try:
        schedule = solve(passengers, env.config, options, world.travel, starts)
    except (DarpSolveError, InfeasibleError) as exc:
        schedule = OfflineSchedule(None, None, math.nan, status=f"no solution: {exc}")
    metrics = schedule_metrics(passengers, schedule, world.travel)
    metrics["status"] = schedule.status
    return {**metrics, **_decision_times([time.perf_counter() - start])}  # one decision: the whole schedule


def _online_policy(spec: MethodSpec):
    return ONLINE[spec.name][0](spec.options)


def check_method(spec: MethodSpec, env_kwargs: dict, episode: Episode, same_env: bool = False) -> None:
    """Build the method and its env and start one episode, so that what cannot run says so now."""
    env = _env_for(env_kwargs, spec, same_env)
    _reset(env, episode)
    if spec.name in ONLINE:
        _online_policy(spec).reset(env, episode.seed)
    else:
        check_offline(spec.name, env.config)


def run_chunk(
    spec: MethodSpec,
    env_kwargs: dict,
    episodes: list[Episode],
    same_env: bool = False,
    keep_passengers: bool = False,
) -> list[dict]:
    """Play ``episodes`` with one method; one row per episode (an online method's with its ``passengers``'
    ``PASSENGER_FIELDS`` where ``keep_passengers``)."""
    env = _env_for(env_kwargs, spec, same_env)
    policy = _online_policy(spec) if spec.name in ONLINE else None
    if "torch" in sys.modules:  # a learned policy: its forward passes are tiny, extra threads only contend
        sys.modules["torch"].set_num_threads(1)
    rows = []
    for episode in episodes:
        start = time.perf_counter()
        if policy is not None:
            metrics = run_online(env, policy, episode, keep_passengers)
            metrics["status"] = "ok"
            if hasattr(policy, "fallbacks"):  # re-plans that found no solution in time this episode
                metrics["replan_fallbacks"], policy.fallbacks = policy.fallbacks, 0
        else:
            metrics = run_offline(env, OFFLINE[spec.name], spec.options, episode)
        rows.append(
            {
                "method": spec.title,
                "episode": episode.index,
                "seed": episode.seed,
                **metrics,
                "seconds": time.perf_counter() - start,
            }
        )
    return rows


def evaluate(
    methods: Sequence[str | MethodSpec],
    env_kwargs: dict,
    episodes: Sequence[Episode],
    *,
    workers: int = 1,
    backend: str = "process",
    chunk_size: int = 25,
    same_env: bool = False,
    progress: bool = True,
    keep_passengers: bool = False,
) -> list[dict]:
    """Rows of per-episode metrics for every method on every episode, ordered by method then episode.
    ``keep_passengers``: an online method's rows hold their passengers' times and status (``passengers``), for
    ``write_report``'s per-hour numbers.

    ``backend`` is "process" (a local process pool when ``workers > 1``) or "ray" (needs the
    ``ray`` extra; uses the running cluster, or starts a local one). Planners drive with their
    default env overrides (guidance off, turn actions) and shipped models in the options their entry
    names (``methods.method_env``); ``same_env=True`` runs every method in exactly ``env_kwargs``.
    """
    specs = [MethodSpec.parse(m) for m in methods]
    titles = [s.title for s in specs]
    episodes = list(episodes)
    if not specs:
        raise ValueError("no methods to evaluate")
    if not episodes:
        raise ValueError("no episodes to evaluate")
    if len(set(titles)) != len(titles):
        raise ValueError(f"method labels must be unique, got {titles}")
    if workers < 1 or chunk_size < 1:
        raise ValueError(f"workers and chunk_size must be at least 1, got {workers} and {chunk_size}")
    for spec in specs:  # a bad env config, model file or method/env mismatch fails here, before any work
        check_method(spec, env_kwargs, episodes[0], same_env)
    jobs = [(spec, episodes[i : i + chunk_size]) for spec in specs for i in range(0, len(episodes), chunk_size)]
    rows: list[dict] = []
    with _progress(progress, total=len(specs) * len(episodes)) as advance:
        if backend == "ray":
            rows = _run_ray(jobs, env_kwargs, same_env, keep_passengers, advance)
        elif backend != "process":
            raise ValueError(f"backend must be 'process' or 'ray', got {backend!r}")
        elif workers <= 1:
            for spec, chunk in jobs:
                rows += run_chunk(spec, env_kwargs, chunk, same_env, keep_passengers)
                advance(len(chunk))
        else:
            # spawn, not fork: checking the methods may have started torch's threads in this process,
            # and a forked child of a threaded parent can deadlock
            with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
                futures = [
                    pool.submit(run_chunk, spec, env_kwargs, chunk, same_env, keep_passengers) for spec, chunk in jobs
                ]
                for future in as_completed(futures):
                    chunk_rows = future.result()
                    rows += chunk_rows
                    advance(len(chunk_rows))
    order = {title: i for i, title in enumerate(titles)}
    rows.sort(key=lambda r: (order[r["method"]], r["episode"]))
    return rows


def _run_ray(jobs, env_kwargs, same_env, keep_passengers, advance) -> list[dict]:
    require("ray", "backend='ray'")
    import ray

    if not ray.is_initialized():
        ray.init(ignore_reinit_error=True, log_to_driver=False)
    remote_chunk = ray.remote(run_chunk)
    pending = [remote_chunk.remote(spec, env_kwargs, chunk, same_env, keep_passengers) for spec, chunk in jobs]
    rows: list[dict] = []
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        chunk_rows = ray.get(done[0])
        rows += chunk_rows
        advance(len(chunk_rows))
    return rows


class _progress:
    """A rich progress bar over episodes, or nothing."""

    def __init__(self, enabled: bool, total: int) -> None:
        self.enabled, self.total = enabled, total

    def __enter__(self):
        if not self.enabled:
            return lambda n: None
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

        self.bar = Progress(
            "[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(), TimeRemainingColumn()
        )
        self.bar.start()
        task = self.bar.add_task("episodes", total=self.total)
        return lambda n: self.bar.advance(task, n)

    def __exit__(self, *exc) -> None:
        if self.enabled:
            self.bar.stop()
