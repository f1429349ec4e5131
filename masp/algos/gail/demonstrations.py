"""Expert demonstrations for GAIL: record a planner or a human, save and load them, import the published files.

Every demonstration is an ``imitation.data.types.TrajectoryWithRew``: ``obs`` has T+1 rows (the
observation each action was taken in, then the last one), ``acts``/``rews``/``infos`` have T, and
``terminal`` says whether the episode ended by termination (True) or was cut by the step limit.

On-disk format (``save_demonstrations``): two files side by side, ``NAME.npz`` and ``NAME.json``.

* ``NAME.npz`` (``numpy.savez_compressed``; no pickled objects, so loading it cannot run code):

  ============  ========================  ==========================================================
  key           shape, dtype              meaning
  ============  ========================  ==========================================================
  ``obs``       (sum(T_i + 1), D) float32  every trajectory's T_i + 1 observations, back to back
  ``acts``      (sum(T_i),) int64          actions, back to back
  ``rews``      (sum(T_i),) float32        env rewards, back to back
  ``lengths``   (n,) int64                 T_i, the number of actions of trajectory i
  ``terminal``  (n,) bool                  trajectory i ended by termination
  ``infos``     (n,) str                   trajectory i's T_i info dicts, as one JSON list
  ============  ========================  ==========================================================

* ``NAME.json``, the sidecar: ``{"format": "masp-demonstrations", "version": 1,
  "observation_size": D, "n_actions": A, "n_trajectories": n, "n_transitions": sum(T_i),
  "env": {...ShuttleGymEnv kwargs, or null for imported files...}, ...caller metadata...}``.

``load_demonstrations(path, env_kwargs)`` checks the files against each other and against the env
they are meant for, and raises ``ValueError`` naming the problem (missing sidecar, corrupt or
truncated arrays, observation size, action count or env config mismatch).

Observations are stored as the policy sees them: with ``action_masks=True`` the env's dict
observation is reduced to its ``"observation"`` array (the mask is derived from the env state).
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from imitation.data.types import TrajectoryWithRew

from masp.algos.cloning.recording import LabellingPolicy, make_expert, observation_array, observation_space_part
from masp.core import strict_json
from masp.core.checkpoints import load_arrays
from masp.core.episode import Policy, Step, play_episode
from masp.core.outputs import atomic_write, check_output_file
from masp.core.validation import read_json
from masp.envs.gym import ShuttleGymEnv
from masp.envs.shuttle.config import build_config
from masp.envs.shuttle.env import ShuttleParallelEnv

FORMAT_NAME = "masp-demonstrations"
FORMAT_VERSION = 1


def observation_size(env: ShuttleGymEnv) -> int:
    return int(np.prod(observation_space_part(env.observation_space).shape))


# --------------------------------------------------------------------------------------------------
# Rolling a policy
# --------------------------------------------------------------------------------------------------


def rollout_policy(
    env_kwargs: dict,
    policy: Policy,
    n_episodes: int,
    seed: int,
    env: ShuttleGymEnv | None = None,
    noise: float = 0.0,
    executor: Policy | None = None,
) -> list[TrajectoryWithRew]:
    """Play ``n_episodes`` episodes (seeds ``seed``, ``seed + 1``, ...) of one shuttle with a policy.

    Each action is stored with the observation it was taken in (the published recorder paired it with
    the next one; docs/published-env.md); infos are ``ShuttleGymEnv``'s (with ``action_mask``), the final one holds
    the episode report (``info["episode"]["metrics"]``). ``noise`` and ``executor``: see
    ``LabellingPolicy`` (``policy`` labels); rewards are those of the executed actions. The noise draws
    from one generator seeded ``seed`` for all the episodes.
    """
    if not isinstance(n_episodes, int) or n_episodes < 1:
        raise ValueError(f"n_episodes must be a positive integer, got {n_episodes!r}")
    driver = LabellingPolicy(policy, executor, noise, np.random.default_rng(seed))
    parallel = (env or ShuttleGymEnv(**env_kwargs)).parallel
    return [_trajectory(parallel, driver, seed + episode) for episode in range(n_episodes)]


def _trajectory(env: ShuttleParallelEnv, driver: LabellingPolicy, seed: int) -> TrajectoryWithRew:
    """One episode of ``driver`` in a one-shuttle env, as a trajectory of the labels."""
    agent = env.possible_agents[0]
    observations, actions, rewards, infos, terminated = [], [], [], [], [False]

    def on_step(step: Step) -> None:
        observations.append(observation_array(step.next_observations[agent]))
        actions.append(driver.labels[agent])
        rewards.append(step.rewards[agent])
        infos.append({**step.next_infos[agent], "action_mask": env.action_masks()[agent]})
        terminated.append(step.terminations[agent])

    play_episode(
        env,
        driver,
        seed,
        on_step=on_step,
        on_reset=lambda first, _: observations.append(observation_array(first[agent])),
    )
    return TrajectoryWithRew(
        obs=np.stack(observations),
        acts=np.asarray(actions, dtype=np.int64),
        infos=np.array(infos, dtype=object),
        terminal=bool(terminated[-1]),
        rews=np.asarray(rewards, dtype=np.float32),
    )


def record_expert(
    env_kwargs: dict, policy: Policy | str, n_episodes: int, seed: int, noise: float = 0.0
) -> list[TrajectoryWithRew]:
    """Demonstrations of a planner (a Policy or a planner's name) in ``ShuttleGymEnv(**env_kwargs)``;
    ``noise``: see ``LabellingPolicy``."""
    if isinstance(policy, str):
        policy = make_expert(policy)
    return rollout_policy(env_kwargs, policy, n_episodes, seed, noise=noise)


def episode_metrics(trajectories: Sequence[TrajectoryWithRew]) -> list[dict]:
    """The env's end-of-episode metrics of each trajectory that carries them."""
    out = []
    for traj in trajectories:
        final = traj.infos[-1] if traj.infos is not None and len(traj.infos) else {}
        if "episode" in final:
            out.append(final["episode"]["metrics"])
    return out


def summarize(trajs: Sequence[TrajectoryWithRew]) -> dict:
    """Means over episodes of the env's per-episode metrics (W, IV, W+IV are per served passenger)."""
    metrics = episode_metrics(trajs)
    out = {"episodes": len(metrics)}
    for key in ("mean_wait", "mean_in_vehicle", "mean_service", "served", "unserved", "episode_length"):
        values = [m[key] for m in metrics if m[key] is not None and not math.isnan(m[key])]
        out[key] = float(np.mean(values)) if values else math.nan
    out["all_served_share"] = float(np.mean([m["unserved"] == 0 for m in metrics])) if metrics else math.nan
    return out


# --------------------------------------------------------------------------------------------------
# Save and load
# --------------------------------------------------------------------------------------------------


def _paths(path: str | Path) -> tuple[Path, Path]:
    path = Path(path)
    stem = path.with_suffix("") if path.suffix in (".npz", ".json") else path
    return stem.with_name(stem.name + ".npz"), stem.with_name(stem.name + ".json")


def check_demonstration_path(path: str | Path, flag: str = "--out") -> Path:
    """The ``.npz`` file that ``save_demonstrations(path)`` writes (its ``.json`` sidecar beside it), or a
    ValueError when ``path`` is a folder, has another suffix or cannot be written."""
    check_output_file(path, (".npz", ""), what="demonstration file", flag=flag)
    for target in _paths(path):
        if target.is_dir():
            raise ValueError(f"{flag} {path}: {target} is a folder")
    return _paths(path)[0]


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot store a {type(value).__name__} in a demonstration's infos")


def env_spaces(env_kwargs: dict) -> tuple[int, int]:
    """(observation size, number of actions) of ``ShuttleGymEnv(**env_kwargs)``."""
    env = ShuttleGymEnv(**env_kwargs)
    return observation_size(env), int(env.action_space.n)


def save_demonstrations(path: str | Path, trajs: Sequence[TrajectoryWithRew], metadata: dict | None = None) -> Path:
    """Write ``PATH.npz`` and ``PATH.json`` (format in the module docstring); returns the .npz path.

    ``metadata`` is copied into the sidecar; its ``"env"`` entry (the env kwargs the demonstrations
    were recorded in) is what ``load_demonstrations`` checks a target env against.
    """
    if not trajs:
        raise ValueError("no trajectories to save")
    metadata = dict(metadata or {})
    sizes = {t.obs.shape[1:] for t in trajs}
    if len(sizes) != 1 or len(next(iter(sizes))) != 1:
        raise ValueError(f"trajectories must share one flat observation shape, got {sorted(sizes)}")
    obs_size = next(iter(sizes))[0]
    for i, t in enumerate(trajs):
        if len(t.obs) != len(t.acts) + 1:
            raise ValueError(f"trajectory {i}: {len(t.obs)} observations for {len(t.acts)} actions (need T+1)")
    env = metadata.get("env")
    if env is not None:
        env_obs, n_actions = env_spaces(env)
        if env_obs != obs_size:
            raise ValueError(f"observations have size {obs_size} but env {env} observes {env_obs} values")
    else:
        n_actions = int(max(int(t.acts.max(initial=0)) for t in trajs) + 1)
    arrays = {
        "obs": np.concatenate([t.obs for t in trajs]).astype(np.float32),
        "acts": np.concatenate([t.acts for t in trajs]).astype(np.int64),
        "rews": np.concatenate([np.asarray(t.rews, np.float32) for t in trajs]),
        "lengths": np.array([len(t.acts) for t in trajs], dtype=np.int64),
        "terminal": np.array([bool(t.terminal) for t in trajs]),
        "infos": np.array(
            [
                strict_json.dumps(list(t.infos) if t.infos is not None else [{}] * len(t.acts), default=_json_default)
                for t in trajs
            ]
        ),
    }
    sidecar = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "observation_size": int(obs_size),
        "n_actions": n_actions,
        "n_trajectories": len(trajs),
        "n_transitions": int(arrays["lengths"].sum()),
        **metadata,
        "env": env,
    }
    npz_path, json_path = _paths(path)

    # np.savez appends ".npz" to names without it, so give it an open file instead of the temp name.
    def write_npz(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)

    atomic_write(npz_path, write_npz)
    atomic_write(json_path, lambda tmp: tmp.write_text(strict_json.dumps(sidecar, indent=2, default=_json_default)))
    return npz_path


def _comparable_config(env_kwargs: dict) -> dict:
    cfg = dataclasses.asdict(build_config(**{k: v for k, v in env_kwargs.items() if k != "render_mode"}))
    cfg.pop("render_mode")
    return cfg


def check_env_match(metadata: dict, env_kwargs: dict, source: str) -> None:
    """Raise ValueError if demonstrations described by ``metadata`` do not fit ``ShuttleGymEnv(**env_kwargs)``."""
    obs_size, n_actions = env_spaces(env_kwargs)
    if metadata["observation_size"] != obs_size:
        raise ValueError(
            f"{source}: demonstrations have observations of size {metadata['observation_size']}, "
            f"but the target env observes {obs_size} values (env {env_kwargs})"
        )
    if metadata["n_actions"] > n_actions:
        raise ValueError(
            f"{source}: demonstrations use {metadata['n_actions']} actions, the target env has {n_actions}"
        )
    if metadata.get("env") is not None:
        recorded, target = _comparable_config(metadata["env"]), _comparable_config(env_kwargs)
        diff = sorted(k for k in recorded if recorded[k] != target[k])
        if diff:
            details = "; ".join(f"{k}: recorded {recorded[k]!r}, target {target[k]!r}" for k in diff)
            raise ValueError(f"{source}: demonstrations were recorded in another env config ({details})")


def load_demonstrations(path: str | Path, env_kwargs: dict | None = None) -> tuple[list[TrajectoryWithRew], dict]:
    """Read what ``save_demonstrations`` wrote: (trajectories, sidecar metadata).

    With ``env_kwargs``, also check that the demonstrations fit that env (observation size, actions,
    and, if the sidecar records one, the env config).
    """
    npz_path, json_path = _paths(path)
    if not npz_path.exists():
        raise ValueError(f"demonstration file {npz_path} does not exist")
    metadata = read_json(json_path, f"the sidecar of {npz_path.name},")
    if not isinstance(metadata, dict) or metadata.get("format") != FORMAT_NAME:
        raise ValueError(f"{json_path}: not a {FORMAT_NAME} sidecar")
    if metadata.get("version") != FORMAT_VERSION:
        raise ValueError(f"{json_path}: format version {metadata.get('version')!r}, this code reads {FORMAT_VERSION}")
    arrays = load_arrays(npz_path, ("obs", "acts", "rews", "lengths", "terminal", "infos"), "demonstration file")
    lengths = arrays["lengths"]
    n, total = len(lengths), int(lengths.sum())
    consistent = (
        arrays["obs"].ndim == 2
        and len(arrays["obs"]) == total + n
        and len(arrays["acts"]) == total
        and len(arrays["rews"]) == total
        and len(arrays["terminal"]) == n
        and len(arrays["infos"]) == n
        and n == metadata.get("n_trajectories")
        and arrays["obs"].shape[1] == metadata.get("observation_size")
    )
    if not consistent:
        raise ValueError(f"{npz_path}: arrays do not match each other or the sidecar (truncated or mixed files?)")
    if env_kwargs is not None:
        check_env_match(metadata, env_kwargs, str(npz_path))
    obs_split = np.split(arrays["obs"], np.cumsum(lengths + 1)[:-1])
    step_split = np.cumsum(lengths)[:-1]
    try:
        infos = [np.array(json.loads(i), dtype=object) for i in arrays["infos"]]
    except json.JSONDecodeError as exc:
        raise ValueError(f"{npz_path}: corrupt info records ({exc})") from None
    trajectories = [
        TrajectoryWithRew(obs=o, acts=a, infos=i, terminal=bool(term), rews=r)
        for o, a, r, term, i in zip(
            obs_split,
            np.split(arrays["acts"], step_split),
            np.split(arrays["rews"], step_split),
            arrays["terminal"],
            infos,
        )
    ]
    return trajectories, metadata


# --------------------------------------------------------------------------------------------------
# The published demonstrations (docs/published-env.md, "Published training scripts and demonstrations")
# --------------------------------------------------------------------------------------------------

MISALIGNMENT_WARNING = (
    "{source}: the published recorder stored each action with the observation *after* it (states == "
    "next_states in every row), so these (s, a) pairs are shifted by one step; pass realign=True to pair "
    "each action with the observation it was taken in (the first action of each episode is dropped)"
)
OLD_OBSERVATION_WARNING = (
    "{source}: observation dims 7-10 equal the shuttle position (dims 4-5) in {share:.0%} of rows: these "
    "demonstrations come from the older env, where dims 7-10 did not name the target passenger and "
    "drop-off as the committed env does; a discriminator separates them from the env's own observations"
)


def _published_episode(
    states: np.ndarray, actions: np.ndarray, rewards: np.ndarray, realign: bool
) -> TrajectoryWithRew:
    states = np.asarray(states, np.float32)
    actions = np.asarray(actions, np.int64).reshape(-1)
    rewards = np.asarray(rewards, np.float32).reshape(-1)
    if realign:
        # states[i] is the observation after action i, i.e. the one action i + 1 was taken in.
        obs, acts, rews = states, actions[1:], rewards[1:]
    else:
        # Keep the published pairing; the last observation is repeated to give T + 1 rows.
        obs, acts, rews = np.concatenate([states, states[-1:]]), actions, rewards
    return TrajectoryWithRew(obs=obs, acts=acts, infos=None, terminal=True, rews=rews)


def _read_h5(path: Path) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    import h5py  # only needed for the published HDF5 files

    try:
        with h5py.File(path, "r") as f:
            groups = sorted((k for k in f if k.startswith("trajectory_")), key=lambda k: int(k.split("_")[1]))
            if not groups:
                raise ValueError(f"{path}: no trajectory_* group")
            return [(f[g]["states"][()], f[g]["actions"][()], f[g]["rewards"][()]) for g in groups]
    except (OSError, KeyError) as exc:
        raise ValueError(f"{path}: not a published demonstration HDF5 file ({exc})") from None


def _read_published_npz(path: Path) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    arrays = load_arrays(path, ("observations", "actions", "rewards", "dones"), "published demonstration .npz")
    obs, acts, rews, dones = (arrays[k] for k in ("observations", "actions", "rewards", "dones"))
    if not (len(obs) == len(acts) == len(rews) == len(dones)) or len(obs) == 0:
        raise ValueError(f"{path}: arrays of different lengths")
    ends = np.flatnonzero(dones) + 1
    if len(ends) == 0 or ends[-1] != len(obs):
        raise ValueError(f"{path}: the last episode has no done flag (truncated file?)")
    starts = np.concatenate([[0], ends[:-1]])
    return [(obs[s:e], acts[s:e], rews[s:e]) for s, e in zip(starts, ends)]


def import_published(path: str | Path, realign: bool = False) -> list[TrajectoryWithRew]:
    """Read the published demonstrations: one ``.h5`` file, a folder of them, or ``expert_demonstration.npz``.

    HDF5: group ``trajectory_1`` with ``states, actions, rewards, next_states, dones``; NPZ: ``observations,
    actions, rewards, next_observations, dones`` (episodes split at ``dones``). Rewards are those of the
    older env. Warns about the one-step misalignment (unless ``realign``) and the older observation.
    """
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob("*.h5"))
        if not files:
            raise ValueError(f"{path}: no .h5 files")
        episodes = [ep for f in files for ep in _read_h5(f)]
    elif path.suffix in (".h5", ".hdf5"):
        episodes = _read_h5(path)
    elif path.suffix == ".npz":
        episodes = _read_published_npz(path)
    elif not path.exists():
        raise ValueError(f"{path} does not exist")
    else:
        raise ValueError(f"{path}: expected a .h5 file, a folder of them, or a .npz file")
    if realign and any(len(a) < 2 for _, a, _ in episodes):
        raise ValueError(f"{path}: an episode has fewer than 2 steps, nothing is left after realigning it")
    trajectories = [_published_episode(s, a, r, realign) for s, a, r in episodes]
    if not realign:
        warnings.warn(MISALIGNMENT_WARNING.format(source=path), stacklevel=2)
    states = np.concatenate([s for s, _, _ in episodes])
    if states.shape[1] == 11:
        position = states[:, 4:6]
        old = np.all(np.isclose(states[:, 7:9], position) & np.isclose(states[:, 9:11], position), axis=1)
        if old.mean() > 0.5:
            warnings.warn(OLD_OBSERVATION_WARNING.format(source=path, share=old.mean()), stacklevel=2)
    return trajectories


# --------------------------------------------------------------------------------------------------
# A human at the keyboard
# --------------------------------------------------------------------------------------------------

KEYS = {"w": 0, "up": 0, "a": 1, "left": 1, "d": 2, "right": 2, "s": 3, "stay": 3}


class QuitRecording(Exception):
    """The human pressed q (or closed the input)."""


class KeyboardPolicy:
    """A Policy whose actions come from a person: shows the ansi rendering, reads one command per step."""

    name = "human"

    def __init__(self, read_key: Callable[[], str], write: Callable[[str], None]) -> None:
        self.read_key, self.write = read_key, write

    def help(self) -> str:
        stay = ", s = stay" if self.n_actions == 4 else ""
        return f"keys: w = forward, a = left, d = right{stay}, q = quit (Enter after each)"

    def reset(self, env, seed: int | None = None) -> None:
        self.env = env
        self.n_actions = env.config.n_actions
        self.write(self.help())

    def act(self, observations: dict, infos: dict) -> dict[str, int]:
        self.write(self.env.render())
        while True:
            try:
                key = self.read_key().strip().lower()
            except EOFError:
                key = "q"
            if key == "q":
                raise QuitRecording
            action = KEYS.get(key)
            if action is not None and action < self.n_actions:
                return {agent: action for agent in self.env.agents}
            self.write(f"unknown key {key!r}; {self.help()}")


def play(
    env_kwargs: dict,
    out_path: str | Path,
    n_episodes: int,
    seed: int,
    read_key: Callable[[], str] | None = None,
    write: Callable[[str], None] = print,
) -> list[TrajectoryWithRew]:
    """Drive the shuttle from the keyboard and record the episodes in the demonstration format.

    Each step shows the ansi rendering and reads one command (``read_key``, by default ``input()``).
    The file is rewritten after every finished episode, so quitting (q, Ctrl-D) or a crash keeps the
    episodes already played; an unfinished episode is dropped. ``out_path`` names the ``.npz`` file written
    exactly (or a name without suffix, to which ``.npz`` is added), never a folder; it is checked before the
    first episode. Returns the recorded trajectories.
    """
    check_demonstration_path(out_path)  # before the human plays: a bad path must not lose the recording
    env_kwargs = {k: v for k, v in env_kwargs.items() if k != "render_mode"}
    env = ShuttleGymEnv(render_mode="ansi", **env_kwargs)
    human = KeyboardPolicy(read_key or (lambda: input("> ")), write)
    metadata = {"env": env_kwargs, "expert": "human", "seed": seed}
    recorded: list[TrajectoryWithRew] = []
    for episode in range(n_episodes):
        try:
            (trajectory,) = rollout_policy(env_kwargs, human, 1, seed + episode, env=env)
        except QuitRecording:
            write(f"quit: {len(recorded)} episode(s) recorded")
            break
        recorded.append(trajectory)
        save_demonstrations(out_path, recorded, metadata)
        metrics = trajectory.infos[-1]["episode"]["metrics"]
        write(
            f"episode {episode + 1} done: served {metrics['served']}, W {metrics['mean_wait']:.2f}, "
            f"IV {metrics['mean_in_vehicle']:.2f}; {len(recorded)} saved to {_paths(out_path)[0]}"
        )
    return recorded
