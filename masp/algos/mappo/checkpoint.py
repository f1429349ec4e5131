"""The MAPPO checkpoint file: writing it, reading it back without unpickling, converting an older masp's.

A checkpoint is a torch.save of a dict of tensors and plain containers, which weights_only loading
accepts; config and update records are JSON strings (so no numpy scalar slips in). Version 1 (no
"format" key) also held numpy arrays and cloudpickled env snapshots: see ``convert_legacy_checkpoint``.
Convert such a file once (its numpy arrays are rebuilt, nothing else in it is unpickled and its env snapshots
are dropped unread)::

    python -m masp.algos.mappo.checkpoint convert-mappo OLD.pt NEW.pt

The generic loaders (``masp.core.checkpoints``) know nothing of this format: MAPPO owns its converter.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from masp.core import validation
from masp.core.outputs import atomic_write

try:
    from numpy._core import multiarray as _multiarray
except ImportError:  # numpy 1
    from numpy.core import multiarray as _multiarray

from masp.core.checkpoints import (
    PickledObjectsError,
    PlainPickleError,
    existing_file,
    load_tensors,
    one_line,
)

from .vec_env import EnvSpec

CHECKPOINT_FORMAT, CHECKPOINT_VERSION = "masp-mappo", 2
CONVERT_HINT = "python -m masp.algos.mappo.checkpoint convert-mappo OLD.pt NEW.pt"
# What a version 1 checkpoint pickled besides tensors: numpy arrays and scalars (its rollout's last
# observations, its counters). These rebuild numbers from bytes and run nothing else; any other object
# (the ``object`` dtype included) is refused by torch's weights-only loader.
_LEGACY_GLOBALS = [
    np.ndarray,
    np.dtype,
    *(type(np.dtype(code)) for code in "?bBhHiIlLqQefdgFDG"),
    *(
        (getattr(_multiarray, name), f"{module}.{name}")  # the name numpy 1 or numpy 2 pickled them under
        for module in ("numpy.core.multiarray", "numpy._core.multiarray")
        for name in ("_reconstruct", "scalar")
    ),
]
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
        checkpoint = load_tensors(path, what="MAPPO checkpoint")
    except PlainPickleError as err:  # no masp ever wrote one: nothing to convert
        raise ValueError(str(err)) from None
    except PickledObjectsError as err:
        raise ValueError(
            f"{err}. A MAPPO checkpoint of an older masp holds numpy arrays: "
            f"convert it with {CONVERT_HINT} (which refuses any other object unread)"
        ) from None
    if not isinstance(checkpoint, dict) or "format" not in checkpoint:
        raise ValueError(
            f"{path}: not a MAPPO checkpoint of this masp (if it is an older masp's, convert it with {CONVERT_HINT})"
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
        spec = EnvSpec(**{**checkpoint["spec"], "agents": tuple(checkpoint["spec"]["agents"])})
    except (TypeError, KeyError) as err:
        raise ValueError(f"checkpoint {path} is damaged ({one_line(err)})") from None
    for name, minimum in (("obs_dim", 1), ("n_actions", 1), ("state_dim", 0)):
        validation.integer(f"checkpoint {path}: spec.{name}", getattr(spec, name), minimum)
    return spec


def convert_legacy_checkpoint(old: str | Path, new: str | Path) -> None:
    """Rewrite a checkpoint of an older masp (format version 1) as this version's. Its numpy arrays and
    scalars are rebuilt; anything else it pickled is refused unread (no code in the file runs), and its
    cloudpickled env snapshots are dropped undecoded (a resume restarts episodes). Its update records are
    read back from the ``mappo_curves.csv`` beside it, where there is one."""
    old = existing_file(old, "checkpoint")
    with torch.serialization.safe_globals(_LEGACY_GLOBALS):
        try:
            legacy = load_tensors(old, what="MAPPO checkpoint")
        except PickledObjectsError as err:
            raise ValueError(
                f"{err}; a MAPPO checkpoint of an older masp holds only tensors and numpy arrays"
            ) from None
    if not isinstance(legacy, dict):
        raise ValueError(f"{old}: not a legacy (version 1) MAPPO checkpoint")
    if "format" in legacy:
        raise ValueError(f"{old}: already a checkpoint of format {legacy['format']!r}, nothing to convert")
    missing = [k for k in CHECKPOINT_KEYS if k != "history" and k not in legacy]
    if missing:
        raise ValueError(f"{old}: not a MAPPO checkpoint (no {', '.join(missing)})")
    history = _curve_records(old.parent / "mappo_curves.csv", int(legacy["counters"]["n_updates"]))
    write_checkpoint(new, {**{k: legacy[k] for k in CHECKPOINT_KEYS if k != "history"}, "history": history})


def _curve_records(curves: Path, n_updates: int) -> list[dict]:
    """The update records up to ``n_updates`` that ``masp.algos.mappo.fleet.write_mappo_curves`` wrote to ``curves``."""
    if not curves.exists():
        return []
    with open(curves, newline="") as handle:
        records = [
            {k: int(v) if k in ("update", "global_step") else float(v) for k, v in row.items() if v != ""}
            for row in csv.DictReader(handle)
        ]
    return [r for r in records if r.get("update", n_updates + 1) <= n_updates]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m masp.algos.mappo.checkpoint",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    convert = sub.add_parser(
        "convert-mappo",
        help="rewrite a MAPPO checkpoint of an older masp as one masp loads without unpickling (its numpy "
        "arrays are rebuilt; any other pickled object is refused unread)",
    )
    convert.add_argument("old")
    convert.add_argument("new")
    args = parser.parse_args(argv)
    try:
        convert_legacy_checkpoint(args.old, args.new)
    except ValueError as exc:
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    print(f"wrote {args.new}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
