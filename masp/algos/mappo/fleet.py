"""MAPPO on masp's shuttle fleet, from a training config: the env factory the workers rebuild envs from, and
the MAPPO run with its optional warm start (cloning a planner into the actor, then DAgger rounds;
``masp.algos.cloning.fitting``). The rest of this package knows only the PettingZoo contract; this module
is where it meets masp's env and planners."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from masp.core import strict_json, validation
from masp.core.outputs import atomic_write, write_curves
from masp.core.validation import build_section

SAMPLE_KEYS = ("obs", "masks", "actions")  # what a fleet recording holds per joint step


def shuttle_env_factory(env_kwargs: dict):
    """A picklable zero-argument env constructor (subprocess workers rebuild envs from it): the per-object env
    on the grid, the array core's PettingZoo face on a road network (``shuttle_v0.parallel_env``)."""
    from masp.envs import shuttle_v0

    shuttle_v0.parallel_env(**env_kwargs).close()  # fail on a bad env config now, not inside a worker
    return partial(shuttle_v0.parallel_env, **env_kwargs)


@dataclass
class FleetPretrainConfig:
    """Warm start of the MAPPO actor: clone a planner's fleet episodes, then DAgger rounds (the actor
    drives, the planner labels every shuttle's action, clone again on all data so far)."""

    expert: str = "nearest"
    expert_options: dict = field(default_factory=dict)  # the planner's options, e.g. {scenarios: 4}
    n_episodes: int = 300
    noise: float = 0.2  # DART: executed actions randomised with this probability, labels the expert's
    seed: int = 10_000  # apart from training (mappo.seed) and evaluation seeds
    epochs: int = 30
    batch_size: int = 1024
    learning_rate: float = 1e-3
    anneal_lr: bool = False  # each fit's learning rate falls linearly to 0 over its epochs
    dagger_rounds: int = 0
    dagger_episodes: int = 100
    dagger_epochs: int = 10
    workers: int = 1  # processes recording the expert's and the DAgger rounds' episodes (same data for any number)

    def __post_init__(self) -> None:
        from masp.algos.cloning.recording import make_expert
        from masp.algos.planners.registry import PLANNERS

        validation.plain_fields(self)  # numpy scalars kept as Python ones (pretrain.json holds them)
        validation.choice("pretrain.expert", self.expert, sorted(PLANNERS))
        validation.mapping("pretrain.expert_options", self.expert_options)
        try:
            make_expert(self.expert, self.expert_options)  # a bad option fails here, not in a worker
        except (TypeError, ValueError) as error:
            raise ValueError(f"pretrain.expert_options: {error}") from None
        for name, limit in (
            ("n_episodes", validation.EPISODES),
            ("epochs", validation.EPOCHS),
            ("batch_size", validation.BATCH),
            ("dagger_episodes", validation.EPISODES),
            ("dagger_epochs", validation.EPOCHS),
            ("workers", validation.WORKERS),
        ):
            validation.integer(f"pretrain.{name}", getattr(self, name), 1, limit)
        validation.integer("pretrain.dagger_rounds", self.dagger_rounds, 0, validation.ROUNDS)
        validation.seed("pretrain.seed", self.seed)
        validation.number("pretrain.noise", self.noise, 0, 1, open_high=True)
        validation.number("pretrain.learning_rate", self.learning_rate, 0, open_low=True)
        validation.flag("pretrain.anneal_lr", self.anneal_lr)


def pretrain_mappo(trainer, config: FleetPretrainConfig, env_kwargs: dict, progress: bool) -> tuple[dict, dict]:
    """Clone ``config.expert`` into ``trainer``'s actor (plus DAgger rounds); returns the record and
    the data set (``obs``, ``masks``, ``actions``) it was fitted on."""
    from masp.algos.cloning import fitting
    from masp.algos.cloning.recording import record_fleet

    options = config.expert_options

    def clone(data: dict, epochs: int) -> float:
        return trainer.clone(
            data["obs"],
            data["masks"],
            data["actions"],
            epochs,
            config.batch_size,
            config.learning_rate,
            config.anneal_lr,
        )

    def record(learner, episodes: int, seed: int) -> dict:
        return record_fleet(
            env_kwargs,
            config.expert,
            episodes,
            seed,
            config.noise,
            learner,
            workers=config.workers,
            progress=progress,
            expert_options=options,
        )

    data = record_fleet(
        env_kwargs,
        config.expert,
        config.n_episodes,
        config.seed,
        config.noise,
        workers=config.workers,
        progress=progress,
        expert_options=options,
    )
    record_of_run = {
        "expert": config.expert,
        "expert_options": config.expert_options,
        "expert_mean_service": float(np.mean(data["mean_service"])),
        "agreement": clone(data, config.epochs),
    }
    data, record_of_run["rounds"] = fitting.dagger(
        data,
        config.dagger_rounds,
        config.dagger_episodes,
        config.seed + config.n_episodes,
        learner=lambda: trainer.policy(deterministic=True),
        record=record,
        aggregate=lambda data, visited: {key: np.concatenate([data[key], visited[key]]) for key in SAMPLE_KEYS},
        refit=lambda data, _: {"agreement": clone(data, config.dagger_epochs), "samples": int(data["actions"].size)},
        driven_service=lambda visited: float(np.mean(visited["mean_service"])),
        progress=progress,
    )
    return record_of_run, {key: data[key] for key in SAMPLE_KEYS}


def train_mappo(data: dict, run_dir: Path, resume_from: str | None, progress: bool) -> Path:
    """The MAPPO run of config ``data`` in ``run_dir``: warm start (or, resuming with ``bc_coef``, the
    clone's saved data set), training, ``mappo_final.pt``, ``mappo_curves.csv``/``.png``, ``config.json``."""
    from masp.algos.mappo import MAPPO, MAPPOConfig
    from masp.algos.mappo.batched import fleet_batched_factory
    from masp.core.checkpoints import load_arrays

    values = {
        **data.get("mappo", {}),
        "log_dir": str(run_dir / "tb"),
        "checkpoint_dir": str(run_dir),
        "progress_bar": progress,
    }
    config = build_section(MAPPOConfig, values, "mappo")
    pretrain = build_section(FleetPretrainConfig, data["pretrain"], "pretrain") if data.get("pretrain") else None
    check_mappo_memory(config, data.get("env", {}))
    env_kwargs = data.get("env", {})
    batched = fleet_batched_factory(env_kwargs, config.env_backend, config.device)
    trainer = MAPPO(shuttle_env_factory(env_kwargs), config, batched)
    try:
        if pretrain is not None and resume_from is None:
            record, clone_data = pretrain_mappo(trainer, pretrain, data.get("env", {}), progress)
            _write_json(run_dir / "pretrain.json", record)
            atomic_write(run_dir / "pretrain_data.npz", lambda tmp: _savez(tmp, clone_data))
        elif pretrain is not None and config.bc_coef:  # the checkpoint holds the cloned actor, not its data
            saved = Path(resume_from).parent / "pretrain_data.npz"
            if not saved.exists():
                raise ValueError(f"bc_coef > 0: resuming needs the clone's data set, {saved} is missing")
            clone_data = load_arrays(saved, SAMPLE_KEYS, "clone data set")
            trainer.clone(clone_data["obs"], clone_data["masks"], clone_data["actions"], 0, 1, 1.0)
        # The records of the whole run: after a resume, the checkpoint's followed by the new ones.
        history = trainer.train(resume_from=resume_from)
        final = run_dir / "mappo_final.pt"
        trainer.save(final)
    finally:
        trainer.close()
    write_mappo_curves(history, run_dir / "mappo_curves")
    _write_json(run_dir / "config.json", data)
    return final


def _write_json(path: Path, data) -> None:
    atomic_write(path, lambda tmp: tmp.write_text(strict_json.dumps(data, indent=2)))


def _savez(path: Path, arrays: dict) -> None:
    with open(path, "wb") as handle:  # np.savez adds ".npz" to a name that lacks it: give it the file
        np.savez_compressed(handle, **arrays)


def check_mappo_memory(config, env_kwargs: dict) -> None:
    """MAPPO's rollout buffers for the env of ``env_kwargs`` fit in ``validation.MAX_BYTES``
    (``MAPPOConfig``'s check, given the sizes of that env), before any env copy is made."""
    from masp.algos.mappo.config import check_rollout_memory
    from masp.envs.shuttle.config import build_config
    from masp.envs.shuttle.observation import observation_size, state_size
    from masp.envs.shuttle_v0 import drives_on_network

    if drives_on_network(env_kwargs):
        spec = _network_spec(env_kwargs)  # the network core's sizes: read from one copy's spaces
        check_rollout_memory(config, spec.n_agents, spec.obs_dim, spec.state_dim, spec.n_actions)
        return
    env = build_config(**env_kwargs)
    check_rollout_memory(config, env.n_shuttles, observation_size(env), state_size(env), env.n_actions)


def _network_spec(env_kwargs: dict):
    from masp.algos.mappo.vec_env import inspect_env
    from masp.envs import shuttle_v0

    env = shuttle_v0.parallel_env(**env_kwargs)
    try:
        return inspect_env(env)
    finally:
        env.close()


def write_mappo_curves(history: list[dict], stem: Path) -> None:
    """MAPPO's update records as CSV, and a PNG of episode return (and W+IV when the env reports it)."""
    keys = {key for record in history for key in record}
    step = next((key for key in ("global_step", "timesteps", "step") if key in keys), None)
    panels = sorted(key for key in keys if key.endswith(("return", "mean_service"))) if step else []
    write_curves(history, stem, step, panels)
