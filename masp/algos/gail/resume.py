"""Resuming a GAIL -> PPO run from a stage checkpoint: the checkpoint and its run's records checked against
the config, then its model, discriminator and DAgger data read back.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from imitation.data.types import TrajectoryWithRew
from stable_baselines3 import PPO

from masp.algos.gail import demonstrations as demos
from masp.algos.gail.config import STAGE_FILE, TrainConfig, config_dump, stage_name
from masp.algos.gail.model import load_model
from masp.algos.gail.wrappers import make_venv
from masp.core.checkpoints import load_tensors


def resume_state(resume_from: Path, config: TrainConfig) -> tuple[int, list[dict]]:
    """(index of the checkpointed stage, its run's completed-stage records up to it); checks the config."""
    match = STAGE_FILE.search(resume_from.name)
    if match is None:
        raise ValueError(f"resume_from must be a stage_{{k}}_{{algo}}.zip checkpoint, got {resume_from}")
    index = int(match.group(1))
    if index >= len(config.stages) or config.stages[index].algo != match.group(2):
        raise ValueError(f"{resume_from} is stage {index} ({match.group(2)}), which this config does not have")
    try:
        progress = json.loads((resume_from.parent / "progress.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError) as exc:
        raise ValueError(f"{resume_from.parent}/progress.json is missing or corrupt ({exc})") from None
    done = [s for s in progress["stages"] if s["index"] <= index]
    if len(done) != index + 1:
        raise ValueError(f"{resume_from.parent}/progress.json does not list stages 0..{index} as completed")
    old, new = progress["config"], config_dump(config)
    for key in ("env", "seed", "n_envs", "policy", "gail", "expert", "demonstrations"):
        if old[key] != new[key]:
            raise ValueError(f"{resume_from} was trained with another `{key}`: {old[key]!r} != {new[key]!r}")
    for k in range(index + 1):
        if old["stages"][k] != new["stages"][k]:
            raise ValueError(
                f"{resume_from}: stage {k} differs from this config's: {old['stages'][k]} != {new['stages'][k]}"
            )
    return index, done


def load_resume(
    resume_from: Path, config: TrainConfig, clock: list[float]
) -> tuple[int, list[dict], PPO, dict | None, list[TrajectoryWithRew] | None]:
    """(first stage to run, completed-stage records, model, discriminator state, DAgger data set) of a
    resume from ``resume_from``; refuses one that would silently lose what the checkpoint carries."""
    last, completed = resume_state(resume_from, config)
    model = load_model(resume_from, make_venv(config, clock, for_gail=False))
    disc_file = resume_from.with_name(resume_from.stem + "_discriminator.pt")
    if "discriminator" in completed[-1] and not disc_file.exists():
        raise ValueError(
            f"{disc_file} is missing: {resume_from.name} was saved with a GAIL discriminator, and "
            "resuming without it would start a fresh one"
        )
    disc_state = load_tensors(disc_file) if disc_file.exists() else None
    aggregated = [
        resume_from.parent / f"{stage_name(k, config.stages[k])}_demonstrations.npz"
        for k in range(last + 1)
        if config.stages[k].algo == "dagger"
    ]
    # Resuming after a DAgger stage: its data set, not the first recording.
    dagger_data = demos.load_demonstrations(aggregated[-1], config.env)[0] if aggregated else None
    return last + 1, completed, model, disc_state, dagger_data


def previous_curves(source: Path, last_stage: int) -> list[dict]:
    """The curve rows of stages up to ``last_stage`` (drops those of stages about to be re-run)."""
    if not source.exists():
        return []
    with open(source, newline="") as f:
        return [r for r in csv.DictReader(f) if int(r["stage"]) <= last_stage]
