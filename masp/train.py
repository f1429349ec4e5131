"""``masp train --config X.yaml``: one entry point for the three trainers.

A training config is YAML with a ``trainer`` key (``gail`` is the default: the paper's GAIL->PPO
schedule; ``mappo``; ``ippo``), an ``env`` mapping of env options, and the trainer's own section
(``mappo:`` fields of ``MAPPOConfig``, ``ippo:`` fields of ``IPPOConfig``; GAIL configs are
``masp.algos.gail.TrainConfig`` documents).
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, fields
from pathlib import Path

from masp.yaml_config import load_yaml

TRAINERS = ("gail", "mappo", "ippo")


SECTIONS = {"mappo": ("trainer", "env", "mappo", "pretrain"), "ippo": ("trainer", "env", "ippo")}


def check_config(path: str | Path) -> str:
    """Validate a training config without training (unknown keys, bad values, a bad env); returns
    the trainer's name. ``train_from_yaml`` runs the same checks first."""
    return _check(load_yaml(path), path)


def _check(data: dict, path: str | Path) -> str:
    trainer = data.get("trainer", "gail")
    if trainer not in TRAINERS:
        raise ValueError(f"{path}: trainer must be one of {TRAINERS}, got {trainer!r}")
    if trainer == "gail":
        from masp.algos.gail import TrainConfig

        TrainConfig.from_dict(data, str(path))
        return trainer
    unknown = sorted(set(data) - set(SECTIONS[trainer]))
    if unknown:
        raise ValueError(f"{path}: unknown section(s) {', '.join(unknown)} (a {trainer} config has "
                         f"{', '.join(SECTIONS[trainer])})")
    try:
        shuttle_env_factory(data.get("env", {}))
        if trainer == "mappo":
            from masp.algos.mappo import MAPPOConfig

            _build(MAPPOConfig, data.get("mappo", {}), "mappo")
            if data.get("pretrain"):
                _build(FleetPretrainConfig, data["pretrain"], "pretrain")
        else:
            from masp.algos.ippo import IPPOConfig

            _build(IPPOConfig, {**data.get("ippo", {}), "env": data.get("env", {})}, "ippo")
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{path}: {exc}") from None
    return trainer


def train_from_yaml(path: str | Path, run_dir: str | Path | None = None, resume_from: str | None = None,
                    progress: bool = True) -> Path:
    data = load_yaml(path)
    trainer = _check(data, path)
    run_dir = Path(run_dir or Path("runs") / Path(path).stem)
    if trainer != "gail":  # gail.train checks its own run folder and resume
        _check_run_dir(trainer, run_dir, resume_from)
    run_dir.mkdir(parents=True, exist_ok=True)
    if trainer == "gail":
        from masp.algos.gail import TrainConfig, train

        return train(TrainConfig.from_dict(data, str(path)), run_dir, resume_from=resume_from, progress=progress)
    if trainer == "mappo":
        return train_mappo(data, run_dir, resume_from, progress)
    from masp.algos.ippo import IPPOConfig, train_ippo

    return train_ippo(_build(IPPOConfig, {**data.get("ippo", {}), "env": data.get("env", {})}, "ippo"), run_dir,
                      progress=progress)


# What a MAPPO or IPPO run writes into its folder, which a new run there would overwrite.
RUN_OUTPUTS = {"mappo": ("update_*.pt", "last.pt", "mappo_final.pt", "pretrain.json", "mappo_curves.csv"),
               "ippo": ("ippo_final.zip",)}
RUN_NAMES = {"mappo": "a MAPPO", "ippo": "an IPPO"}


def _check_run_dir(trainer: str, run_dir: Path, resume_from: str | None) -> None:
    """Refuse, before any work, to start a run over an earlier one's outputs (or to resume IPPO)."""
    if resume_from is not None:
        if trainer == "ippo":
            raise ValueError("IPPO training cannot resume: train it into a new run dir")
        return
    found = sorted(p.name for pattern in RUN_OUTPUTS[trainer] for p in run_dir.glob(pattern))
    if found:
        latest = (["last.pt"] if "last.pt" in found else [n for n in found if n.startswith("update_")])[-1:]
        advice = f"pass --resume {run_dir / latest[0]} to continue it, or " if trainer == "mappo" and latest else ""
        raise ValueError(f"{run_dir} already holds {RUN_NAMES[trainer]} run ({', '.join(found[:3])}"
                         f"{', ...' if len(found) > 3 else ''}); {advice}choose another run dir")


def _build(cls, values: dict, section: str):
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ValueError(f"unknown {section} option(s): {', '.join(unknown)}")
    return cls(**values)


def shuttle_env_factory(env_kwargs: dict):
    """A picklable zero-argument env constructor (subprocess workers rebuild envs from it)."""
    from functools import partial

    from masp.envs.shuttle.env import ShuttleParallelEnv

    ShuttleParallelEnv(**env_kwargs)  # fail on a bad env config now, not inside a worker
    return partial(ShuttleParallelEnv, **env_kwargs)


@dataclass
class FleetPretrainConfig:
    """Warm start of the MAPPO actor: clone a planner's fleet episodes, then DAgger rounds (the actor
    drives, the planner labels every shuttle's action, clone again on all data so far)."""

    expert: str = "nearest"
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
    workers: int = 1  # processes recording the expert's own episodes (same data for any number)

    def __post_init__(self) -> None:
        from masp.algos.demonstrations import EXPERTS

        if self.expert not in EXPERTS:
            raise ValueError(f"pretrain.expert must be one of {sorted(EXPERTS)}, got {self.expert!r}")
        for name in ("n_episodes", "epochs", "batch_size", "dagger_episodes", "dagger_epochs", "workers"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"pretrain.{name} must be an integer >= 1, got {value!r}")
        for name in ("dagger_rounds", "seed"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise ValueError(f"pretrain.{name} must be an integer >= 0, got {value!r}")
        if not (isinstance(self.noise, int | float) and 0 <= self.noise < 1):
            raise ValueError(f"pretrain.noise must be in [0, 1), got {self.noise!r}")
        if not (isinstance(self.learning_rate, int | float) and self.learning_rate > 0):
            raise ValueError(f"pretrain.learning_rate must be > 0, got {self.learning_rate!r}")
        if not isinstance(self.anneal_lr, bool):
            raise ValueError(f"pretrain.anneal_lr must be true or false, got {self.anneal_lr!r}")


def pretrain_mappo(trainer, config: FleetPretrainConfig, env_kwargs: dict, progress: bool) -> tuple[dict, dict]:
    """Clone ``config.expert`` into ``trainer``'s actor (plus DAgger rounds); returns the record and
    the data set (``obs``, ``masks``, ``actions``) it was fitted on."""
    import numpy as np
    from tqdm.auto import tqdm

    from masp.algos.demonstrations import record_fleet
    from masp.eval.methods import CheckpointedPolicy

    data = record_fleet(env_kwargs, config.expert, config.n_episodes, config.seed, config.noise,
                        workers=config.workers, progress=progress)
    record = {"expert": config.expert, "expert_mean_service": float(np.mean(data["mean_service"])),
              "agreement": trainer.clone(data["obs"], data["masks"], data["actions"], config.epochs,
                                         config.batch_size, config.learning_rate, config.anneal_lr), "rounds": []}
    for k in tqdm(range(config.dagger_rounds), desc="dagger", unit="round", disable=not progress):
        learner = CheckpointedPolicy("mappo", trainer.policy(deterministic=True))
        seed = config.seed + config.n_episodes + k * config.dagger_episodes
        visited = record_fleet(env_kwargs, config.expert, config.dagger_episodes, seed, config.noise, learner,
                               progress=progress)
        data = {key: np.concatenate([data[key], visited[key]]) for key in ("obs", "masks", "actions")}
        agreement = trainer.clone(data["obs"], data["masks"], data["actions"], config.dagger_epochs,
                                  config.batch_size, config.learning_rate, config.anneal_lr)
        record["rounds"].append({"driven_mean_service": float(np.mean(visited["mean_service"])),
                                 "agreement": agreement, "samples": int(data["actions"].size)})
    return record, {key: data[key] for key in ("obs", "masks", "actions")}


def train_mappo(data: dict, run_dir: Path, resume_from: str | None, progress: bool) -> Path:
    import numpy as np

    from masp.algos.checkpoints import load_arrays
    from masp.algos.mappo import MAPPO, MAPPOConfig

    values = {**data.get("mappo", {}), "log_dir": str(run_dir / "tb"), "checkpoint_dir": str(run_dir),
              "progress_bar": progress}
    config = _build(MAPPOConfig, values, "mappo")
    pretrain = _build(FleetPretrainConfig, data["pretrain"], "pretrain") if data.get("pretrain") else None
    trainer = MAPPO(shuttle_env_factory(data.get("env", {})), config)
    try:
        if pretrain is not None and resume_from is None:
            record, clone_data = pretrain_mappo(trainer, pretrain, data.get("env", {}), progress)
            (run_dir / "pretrain.json").write_text(json.dumps(record, indent=2))
            np.savez_compressed(run_dir / "pretrain_data.npz", **clone_data)
        elif pretrain is not None and config.bc_coef:  # the checkpoint holds the cloned actor, not its data
            saved = Path(resume_from).parent / "pretrain_data.npz"
            if not saved.exists():
                raise ValueError(f"bc_coef > 0: resuming needs the clone's data set, {saved} is missing")
            clone_data = load_arrays(saved, ("obs", "masks", "actions"), "clone data set")
            trainer.clone(clone_data["obs"], clone_data["masks"], clone_data["actions"], 0, 1, 1.0)
        # The records of the whole run: after a resume, the checkpoint's followed by the new ones.
        history = trainer.train(resume_from=resume_from)
        final = run_dir / "mappo_final.pt"
        trainer.save(final)
    finally:
        trainer.close()
    write_curves(history, run_dir / "mappo_curves")
    (run_dir / "config.json").write_text(json.dumps(data, indent=2))
    return final


def write_curves(history: list[dict], stem: Path) -> None:
    """Training records as CSV, and a PNG of episode return (and W+IV when the env reports it)."""
    if not history:
        return
    keys = sorted({k for record in history for k, v in record.items() if isinstance(v, int | float)})
    with open(stem.with_suffix(".csv"), "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=keys, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(history)
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    step_key = next((k for k in ("global_step", "timesteps", "step") if k in keys), None)
    plotted = [k for k in keys if k.endswith(("return", "mean_service"))]
    if step_key is None or not plotted:
        return
    fig, axes = plt.subplots(1, len(plotted), figsize=(5 * len(plotted), 3.6), squeeze=False)
    for ax, key in zip(axes[0], plotted):
        points = [(r[step_key], r[key]) for r in history if isinstance(r.get(key), int | float)]
        if points:
            xs, ys = zip(*points)
            ax.plot(xs, ys, lw=1, alpha=0.35, label="per update")
            window = max(1, len(ys) // 20)  # per-update episode means are noisy: show the trend too
            if window > 1:
                trend = np.convolve(ys, np.ones(window) / window, mode="valid")
                ax.plot(xs[window - 1:], trend, lw=2, label=f"mean of {window} updates")
                ax.legend(fontsize=8)
        ax.set_xlabel(step_key)
        ax.set_title(key)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(stem.with_suffix(".png"), dpi=110)
    plt.close(fig)
