"""``masp train --config X.yaml``: one entry point for the five trainers.

A training config is YAML with a ``trainer`` key (``gail`` is the default: the paper's GAIL->PPO
schedule; ``mappo``; ``ippo``; ``rllib``: RLlib's multi-agent PPO; ``adp``: the value of the value-guided
dispatcher), an ``env`` mapping of env options, and the trainer's own section (``mappo:`` fields of
``MAPPOConfig``, ``ippo:`` fields of ``IPPOConfig``, ``rllib:`` fields of ``RLlibConfig``, ``adp:`` fields of
``ADPConfig``; GAIL configs are ``masp.algos.gail.config.TrainConfig`` documents). This module reads and checks
the config and hands it to its trainer (``masp.algos.gail``, ``masp.algos.mappo.fleet``, ``masp.algos.ippo``,
``masp.algos.rllib``, ``masp.algos.value``).
"""

from __future__ import annotations

from pathlib import Path

from masp.algos.mappo.fleet import FleetPretrainConfig, check_mappo_memory, shuttle_env_factory, train_mappo
from masp.core import validation
from masp.core.extras import require
from masp.core.outputs import check_masp_folder, check_output_folder, empty_folder, mark_output
from masp.core.validation import build_section
from masp.core.yaml_config import load_yaml

TRAINERS = ("gail", "mappo", "ippo", "rllib", "adp")
# the extra each trainer needs
EXTRA = {"gail": "gail", "mappo": "learn", "ippo": "learn", "rllib": "rllib", "adp": "learn"}


SECTIONS = {
    "mappo": ("trainer", "env", "mappo", "pretrain"),
    "ippo": ("trainer", "env", "ippo"),
    "rllib": ("trainer", "env", "rllib"),
    "adp": ("trainer", "env", "adp"),
}


def check_config(path: str | Path) -> str:
    """Validate a training config without training (unknown keys, bad values, a bad env); returns
    the trainer's name. ``train_from_yaml`` runs the same checks first."""
    return check_data(load_yaml(path), path)


def check_data(data: dict, path: str | Path) -> str:
    """``check_config`` of a config already read (``path`` names it in errors: its file, or a sweep's trial)."""
    trainer = data.get("trainer", "gail")
    try:
        validation.choice("trainer", trainer, TRAINERS)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    require(EXTRA[trainer], f"masp train with trainer {trainer!r}")
    if trainer == "gail":
        from masp.algos.gail.config import TrainConfig

        TrainConfig.from_dict(data, str(path))
        return trainer
    unknown = sorted(set(data) - set(SECTIONS[trainer]))
    if unknown:
        raise ValueError(
            f"{path}: unknown section(s) {', '.join(unknown)} (a {trainer} config has {', '.join(SECTIONS[trainer])})"
        )
    try:
        shuttle_env_factory(data.get("env", {}))
        if trainer == "mappo":
            from masp.algos.mappo import MAPPOConfig
            from masp.algos.mappo.batched import fleet_batched_factory

            mappo = build_section(MAPPOConfig, data.get("mappo", {}), "mappo")
            check_mappo_memory(mappo, data.get("env", {}))
            fleet_batched_factory(data.get("env", {}), mappo.env_backend, mappo.device)  # "core" or "torch" refusals
            if data.get("pretrain"):
                build_section(FleetPretrainConfig, data["pretrain"], "pretrain")
        elif trainer == "rllib":
            from masp.algos.rllib.config import RLlibConfig

            build_section(RLlibConfig, data.get("rllib", {}), "rllib")
        elif trainer == "adp":
            _adp_config(data)
        else:
            from masp.algos.ippo import IPPOConfig

            build_section(IPPOConfig, {**data.get("ippo", {}), "env": data.get("env", {})}, "ippo")
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{path}: {exc}") from None
    return trainer


def train_from_yaml(
    path: str | Path,
    run_dir: str | Path | None = None,
    resume_from: str | None = None,
    progress: bool = True,
    address: str | None = None,
    force: bool = False,
) -> Path:
    """Train config ``path`` in ``run_dir``; ``address``: the Ray cluster an RLlib run joins (rllib only).
    ``run_dir`` must be new, empty or masp's own without an earlier run (``prepare_run_dir``); ``force``
    replaces it whatever it holds."""
    data = load_yaml(path)
    trainer = check_data(data, path)
    if address is not None and trainer != "rllib":
        raise ValueError(f"--address joins a Ray cluster, which only trainer 'rllib' uses (this is {trainer!r})")
    run_dir = Path(run_dir or Path("runs") / Path(path).stem)
    prepare_run_dir(trainer, run_dir, resume_from, force)
    if trainer == "gail":
        from masp.algos.gail.config import TrainConfig
        from masp.algos.gail.training import train

        return train(TrainConfig.from_dict(data, str(path)), run_dir, resume_from=resume_from, progress=progress)
    if trainer == "mappo":
        return train_mappo(data, run_dir, resume_from, progress)
    if trainer == "rllib":
        return _train_rllib(data, run_dir, resume_from, progress, address)
    if trainer == "adp":
        from masp.algos.value.training import train_adp

        return train_adp(_adp_config(data), data.get("env", {}), run_dir, progress)
    from masp.algos.ippo import IPPOConfig, train_ippo

    return train_ippo(
        build_section(IPPOConfig, {**data.get("ippo", {}), "env": data.get("env", {})}, "ippo"),
        run_dir,
        progress=progress,
    )


def _train_rllib(data: dict, run_dir: Path, resume_from: str | None, progress: bool, address: str | None) -> Path:
    from masp.algos.rllib.config import RLlibConfig
    from masp.algos.rllib.trainer import train_rllib

    config = build_section(RLlibConfig, data.get("rllib", {}), "rllib")
    return train_rllib(config, data.get("env", {}), run_dir, resume_from, progress, address)


def _adp_config(data: dict):
    """The ``adp:`` section, for an env on the grid (the value reads grid cells)."""
    from masp.algos.value.config import ADPConfig
    from masp.envs.shuttle.tasks import on_network

    if on_network(data.get("env", {}).get("task")):
        raise ValueError(f"env.task: the adp trainer plays on the grid only, not {data['env']['task']!r}")
    return build_section(ADPConfig, data.get("adp", {}), "adp")


# What a run writes into its folder, which a new run there would overwrite.
RUN_OUTPUTS = {
    "gail": ("progress.json", "stage_*.zip", "ppo_final.zip"),
    "mappo": ("update_*.pt", "last.pt", "mappo_final.pt", "pretrain.json", "mappo_curves.csv"),
    "ippo": ("ippo_final.zip",),
    "rllib": ("checkpoint_*", "masp_policy.pt", "rllib_curves.csv"),
    "adp": ("adp_value.pt", "adp_last.pt", "adp_curves.csv", "adp_summary.json"),
}
RUN_NAMES = {"gail": "a GAIL/PPO", "mappo": "a MAPPO", "ippo": "an IPPO", "rllib": "an RLlib", "adp": "an ADP"}
# the checkpoint a resume continues from: its usual name, else the newest of those with this prefix
LATEST = {"mappo": ("last.pt", "update_"), "rllib": ("checkpoint_final", "checkpoint_")}


def prepare_run_dir(trainer: str, run_dir: Path, resume_from: str | None, force: bool = False) -> None:
    """Check ``run_dir`` before any work and make it a marked masp folder. A resume from a checkpoint inside it
    continues there; otherwise it must be writable, hold no earlier run and no files masp did not write, or
    ``force`` empties it first."""
    if resume_from is not None and trainer in ("ippo", "adp"):
        raise ValueError(f"{RUN_NAMES[trainer].split()[1]} training cannot resume: train it into a new run dir")
    if resume_from is not None and Path(resume_from).resolve().is_relative_to(run_dir.resolve()):
        check_output_folder(run_dir)  # the run's own folder, perhaps an older masp's without the marker
    elif force:
        empty_folder(run_dir, "masp train", force=True)
        return
    else:
        if resume_from is None:
            _check_earlier_run(trainer, run_dir)
        check_masp_folder(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    mark_output(run_dir, "masp train")


def _check_earlier_run(trainer: str, run_dir: Path) -> None:
    """Refuse to start a run over an earlier one's outputs, naming the checkpoint to resume from."""
    found = sorted(p.name for pattern in RUN_OUTPUTS[trainer] for p in run_dir.glob(pattern))
    if found:
        last, prefix = LATEST.get(trainer, (None, None))
        latest = ([last] if last in found else [n for n in found if prefix and n.startswith(prefix)])[-1:]
        advice = f"pass --resume {run_dir / latest[0]} to continue it, or " if latest else ""
        raise ValueError(
            f"{run_dir} already holds {RUN_NAMES[trainer]} run ({', '.join(found[:3])}"
            f"{', ...' if len(found) > 3 else ''}); {advice}choose another run dir, or pass --force to replace it"
        )
