"""``masp train --config X.yaml``: one entry point for the three trainers.

A training config is YAML with a ``trainer`` key (``gail`` is the default: the paper's GAIL->PPO
schedule; ``mappo``; ``ippo``), an ``env`` mapping of env options, and the trainer's own section
(``mappo:`` fields of ``MAPPOConfig``, ``ippo:`` fields of ``IPPOConfig``; GAIL configs are
``masp.algos.gail.TrainConfig`` documents). This module reads and checks the config and hands it to
its trainer (``masp.algos.gail``, ``masp.algos.fleet``, ``masp.algos.ippo``).
"""

from __future__ import annotations

from pathlib import Path

from masp import validation
from masp.algos.fleet import FleetPretrainConfig, build_section, shuttle_env_factory, train_mappo
from masp.extras import require
from masp.yaml_config import load_yaml

TRAINERS = ("gail", "mappo", "ippo")
EXTRA = {"gail": "gail", "mappo": "learn", "ippo": "learn"}  # the extra each trainer needs


SECTIONS = {"mappo": ("trainer", "env", "mappo", "pretrain"), "ippo": ("trainer", "env", "ippo")}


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
        from masp.algos.gail import TrainConfig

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

            build_section(MAPPOConfig, data.get("mappo", {}), "mappo")
            if data.get("pretrain"):
                build_section(FleetPretrainConfig, data["pretrain"], "pretrain")
        else:
            from masp.algos.ippo import IPPOConfig

            build_section(IPPOConfig, {**data.get("ippo", {}), "env": data.get("env", {})}, "ippo")
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{path}: {exc}") from None
    return trainer


def train_from_yaml(
    path: str | Path, run_dir: str | Path | None = None, resume_from: str | None = None, progress: bool = True
) -> Path:
    data = load_yaml(path)
    trainer = check_data(data, path)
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

    return train_ippo(
        build_section(IPPOConfig, {**data.get("ippo", {}), "env": data.get("env", {})}, "ippo"),
        run_dir,
        progress=progress,
    )


# What a MAPPO or IPPO run writes into its folder, which a new run there would overwrite.
RUN_OUTPUTS = {
    "mappo": ("update_*.pt", "last.pt", "mappo_final.pt", "pretrain.json", "mappo_curves.csv"),
    "ippo": ("ippo_final.zip",),
}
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
        raise ValueError(
            f"{run_dir} already holds {RUN_NAMES[trainer]} run ({', '.join(found[:3])}"
            f"{', ...' if len(found) > 3 else ''}); {advice}choose another run dir"
        )
