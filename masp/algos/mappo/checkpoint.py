"""The MAPPO checkpoint file: writing it, reading it back without unpickling, converting an older masp's.

A checkpoint is a torch.save of a dict of tensors and plain containers, which weights_only loading
accepts; config and update records are JSON strings (so no numpy scalar slips in). Version 1 (no
"format" key) also held numpy arrays and cloudpickled env snapshots: see ``convert_legacy_checkpoint``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from masp.outputs import atomic_write

from ..checkpoints import CONVERT_HINT, PickledObjectsError, existing_file, load_tensors, one_line
from .vec_env import EnvSpec

CHECKPOINT_FORMAT, CHECKPOINT_VERSION = "masp-mappo", 2
CHECKPOINT_KEYS = (
    "config",
    "spec",
    "actor",
    "critic",
    "actor_optimizer",
    "critic_optimizer",
    "value_normalizer",
    "rng",
    "counters",
    "history",
)


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def write_checkpoint(path: str | Path, checkpoint: dict) -> None:
    checkpoint = {
        **checkpoint,
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "config": json.dumps(checkpoint["config"], default=_plain),
        "history": json.dumps(checkpoint["history"], default=_plain),
    }
    atomic_write(path, lambda tmp: torch.save(checkpoint, tmp))  # a kill mid-save leaves the previous one


def read_checkpoint(path: str | Path) -> dict:
    """A checkpoint ``MAPPO.save`` wrote, read without unpickling; config and records decoded."""
    try:
        checkpoint = load_tensors(existing_file(path, "checkpoint"))
    except PickledObjectsError as err:
        raise ValueError(
            f"{err}. A MAPPO checkpoint of an older masp holds such objects: if you trust the "
            f"file, convert it with {CONVERT_HINT}"
        ) from None
    if not isinstance(checkpoint, dict) or "format" not in checkpoint:
        raise ValueError(
            f"{path}: not a MAPPO checkpoint of this masp (if it is an older masp's and you "
            f"trust it, convert it with {CONVERT_HINT})"
        )
    if checkpoint["format"] != CHECKPOINT_FORMAT or checkpoint.get("version") != CHECKPOINT_VERSION:
        raise ValueError(
            f"{path}: format {checkpoint['format']!r} version {checkpoint.get('version')!r}; "
            f"this code reads {CHECKPOINT_FORMAT!r} version {CHECKPOINT_VERSION}"
        )
    missing = [k for k in CHECKPOINT_KEYS if k not in checkpoint]
    if missing:
        raise ValueError(f"checkpoint {path} is damaged (no {', '.join(missing)})")
    try:
        config, history = json.loads(checkpoint["config"]), json.loads(checkpoint["history"])
    except (TypeError, json.JSONDecodeError) as err:
        raise ValueError(f"checkpoint {path} is damaged ({one_line(err)})") from None
    if not isinstance(config, dict) or not isinstance(history, list):
        raise ValueError(f"checkpoint {path} is damaged (its config or update records have the wrong type)")
    return {**checkpoint, "config": config, "history": history}


def checkpoint_spec(checkpoint: dict, path: str | Path) -> EnvSpec:
    try:
        return EnvSpec(**{**checkpoint["spec"], "agents": tuple(checkpoint["spec"]["agents"])})
    except (TypeError, KeyError) as err:
        raise ValueError(f"checkpoint {path} is damaged ({one_line(err)})") from None


def convert_legacy_checkpoint(old: str | Path, new: str | Path) -> None:
    """Rewrite a checkpoint of an older masp (format version 1) as this version's. This unpickles
    ``old``, which runs any code stored in it: convert only files you trust. Its env snapshots are
    dropped (a resume restarts episodes), and its update records are read back from the
    ``mappo_curves.csv`` beside it, where there is one."""
    old = existing_file(old, "checkpoint")
    try:
        legacy = torch.load(old, map_location="cpu", weights_only=False)
    except Exception as err:  # any unpickling failure: the file is not what it claims
        raise ValueError(f"{old}: not a readable torch checkpoint ({one_line(err)})") from None
    if not isinstance(legacy, dict) or "format" in legacy:
        raise ValueError(f"{old}: not a legacy (version 1) MAPPO checkpoint")
    missing = [k for k in CHECKPOINT_KEYS if k != "history" and k not in legacy]
    if missing:
        raise ValueError(f"{old}: not a MAPPO checkpoint (no {', '.join(missing)})")
    history = _curve_records(old.parent / "mappo_curves.csv", int(legacy["counters"]["n_updates"]))
    write_checkpoint(new, {**{k: legacy[k] for k in CHECKPOINT_KEYS if k != "history"}, "history": history})


def _curve_records(curves: Path, n_updates: int) -> list[dict]:
    """The update records up to ``n_updates`` that ``masp.algos.fleet.write_mappo_curves`` wrote to ``curves``."""
    if not curves.exists():
        return []
    with open(curves, newline="") as handle:
        records = [
            {k: int(v) if k in ("update", "global_step") else float(v) for k, v in row.items() if v != ""}
            for row in csv.DictReader(handle)
        ]
    return [r for r in records if r.get("update", n_updates + 1) <= n_updates]
