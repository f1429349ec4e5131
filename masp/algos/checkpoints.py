"""Reading the files users hand to masp (policies, checkpoints, demonstrations) without running code.

A pickle can run any code while it is loaded, and both SB3's ``.zip`` files (cloudpickled entries in
their ``data``) and ``torch.save`` files are pickles. Every masp loader goes through this module:

* ``load_tensors``: ``torch.load(weights_only=True)``, which accepts tensors and plain containers
  (dict, list, tuple, str, numbers, None) and refuses anything else without unpickling it.
* ``load_ppo``: an SB3 PPO ``.zip`` rebuilt from the JSON readable part of its ``data`` (the
  cloudpickled entries are never decoded: masp knows what they hold for the models it trains) and
  its ``.pth`` state dicts read by ``load_tensors``.
* ``load_arrays``: a ``.npz`` read with ``allow_pickle=False``.

Each raises a one-line ``ValueError`` naming the file and what is wrong with it.

MAPPO checkpoints written before this module existed hold numpy arrays and cloudpickled env
snapshots. If you trust such a file, convert it once (this unpickles it, on your request only)::

    python -m masp.algos.checkpoints convert-mappo OLD.pt NEW.pt
"""

from __future__ import annotations

import argparse
import io
import json
import pickle
import zipfile
import zlib
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import torch
from torch import nn

CONVERT_HINT = "python -m masp.algos.checkpoints convert-mappo OLD.pt NEW.pt"

# SB3's "data" entries that are cloudpickled in the files masp trains, with how each is rebuilt.
# Entries SB3 itself recreates (schedules, rollout buffer class, last observations, episode buffers)
# become None or a constant: evaluation never reads them, and training resets them (masp's stages
# set lr and clip range, set_env resets the observations).
_REBUILT_AS_NONE = (
    "lr_schedule",
    "rollout_buffer_class",
    "_last_obs",
    "_last_episode_starts",
    "_last_original_obs",
    "ep_info_buffer",
    "ep_success_buffer",
)
_REBUILT = {*_REBUILT_AS_NONE, "clip_range", "policy_kwargs", "observation_space", "action_space", "policy_class"}
_ACTIVATIONS = {str(cls): cls for cls in (nn.Tanh, nn.ReLU)}
_PPO_STATE_DICTS = ("policy", "policy.optimizer")


class PickledObjectsError(ValueError):
    """The file holds pickled objects, which masp refuses to load (loading them could run code)."""


def one_line(exc: BaseException) -> str:
    """``Type: message`` of an exception on one line, cut short, for one-line error messages."""
    return " ".join(f"{type(exc).__name__}: {exc}".split())[:300]


def existing_file(path: str | Path, what: str) -> Path:
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{what} {path} does not exist" if not path.exists() else f"{what} {path} is not a file")
    return path


def load_tensors(source: str | Path | bytes, name: str | None = None) -> Any:
    """``torch.load`` of a file (or its bytes, then ``name`` names it) that may hold only tensors and
    plain containers; anything else is refused unread."""
    name = name or str(source)
    if not isinstance(source, bytes):
        source = existing_file(source, "file").read_bytes()
    try:
        return torch.load(io.BytesIO(source), map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        if "Unsupported global" not in str(exc):  # an opcode torch does not expect: not a torch file
            raise ValueError(f"{name}: corrupt or truncated (not a torch file torch.load can read)") from None
        raise PickledObjectsError(
            f"{name} holds pickled objects other than tensors and plain containers; masp "
            "does not unpickle them, since loading them could run code"
        ) from None
    except (EOFError, RuntimeError, OSError, ValueError, TypeError, IndexError) as exc:
        raise ValueError(f"{name}: corrupt or truncated ({one_line(exc)})") from None


def load_arrays(path: str | Path, keys: tuple[str, ...], what: str) -> dict[str, np.ndarray]:
    """The arrays ``keys`` of a ``.npz`` file, read without unpickling (object arrays are refused)."""
    path = existing_file(path, what)
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in keys}
    except ValueError as exc:
        if "allow_pickle" in str(exc):
            raise PickledObjectsError(f"{path}: holds pickled object arrays, which masp does not load") from None
        raise ValueError(f"{path}: corrupt or truncated {what} ({one_line(exc)})") from None
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, KeyError) as exc:
        raise ValueError(f"{path}: corrupt or truncated {what} ({one_line(exc)})") from None


# --------------------------------------------------------------------------------------------------
# SB3 PPO models
# --------------------------------------------------------------------------------------------------


def load_ppo(
    path: str | Path,
    observation_space: gymnasium.spaces.Box | None = None,
    action_space: gymnasium.spaces.Discrete | None = None,
):
    """An SB3 PPO model (``MlpPolicy``, Box observations, Discrete actions) read without unpickling.

    ``observation_space``/``action_space``: the env's, to train on (SB3 compares spaces exactly); they
    must have the file's sizes. Without them the model gets a Box of the file's shape and dtype with
    infinite bounds, which is all that acting with a Discrete policy reads.
    """
    path = existing_file(path, "checkpoint")
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            if "data" not in names:
                raise ValueError(f"{path}: not an SB3 checkpoint (no `data` entry in the zip)")
            data = json.loads(archive.read("data").decode())
            missing = [f"{n}.pth" for n in _PPO_STATE_DICTS if f"{n}.pth" not in names]
            if missing:
                raise ValueError(f"{path}: not an SB3 PPO checkpoint (no {', '.join(missing)} in the zip)")
            params = {n: load_tensors(archive.read(f"{n}.pth"), f"{path}:{n}.pth") for n in _PPO_STATE_DICTS}
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a readable SB3 checkpoint ({one_line(exc)})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: not an SB3 checkpoint (its `data` is not a JSON object)")
    data = _plain_ppo_data(data, path, observation_space, action_space)
    return _build_ppo(data, params, path)


def _serialized(item: Any) -> bool:
    return isinstance(item, dict) and ":serialized:" in item


def _plain_ppo_data(data: dict, path: Path, observation_space, action_space) -> dict:
    """``data`` with every cloudpickled entry replaced by masp's own object; unknown ones are refused."""
    plain = {k: v for k, v in data.items() if not _serialized(v)}
    for key in _REBUILT_AS_NONE:
        plain[key] = None
    plain["clip_range"] = 0.2  # SB3's default; masp's training stages set their own
    plain["policy_kwargs"] = _policy_kwargs(data.get("policy_kwargs", {}), path)
    plain["observation_space"] = _observation_space(data.get("observation_space"), path, observation_space)
    plain["action_space"] = _action_space(data.get("action_space"), path, action_space)
    unknown = sorted(k for k, v in data.items() if _serialized(v) and k not in _REBUILT)
    if unknown:
        raise ValueError(
            f"{path}: holds pickled entries masp does not rebuild ({', '.join(unknown)}); "
            "masp does not unpickle them, since loading them could run code"
        )
    return plain


def _policy_kwargs(stored: Any, path: Path) -> dict:
    if not isinstance(stored, dict):
        raise ValueError(f"{path}: policy_kwargs is not a mapping")
    kwargs = {k: v for k, v in stored.items() if not k.startswith(":") and k != "device"}
    unsupported = sorted(set(kwargs) - {"net_arch", "activation_fn"})
    if unsupported:
        raise ValueError(f"{path}: policy option(s) {', '.join(unsupported)} are not supported by masp's loader")
    if "activation_fn" in kwargs:
        if kwargs["activation_fn"] not in _ACTIVATIONS:
            raise ValueError(
                f"{path}: unsupported activation {kwargs['activation_fn']!r} (masp loads {', '.join(_ACTIVATIONS)})"
            )
        kwargs["activation_fn"] = _ACTIVATIONS[kwargs["activation_fn"]]
    return kwargs


def _stored_type(stored: Any) -> str:
    return stored.get(":type:", "?") if isinstance(stored, dict) else type(stored).__name__


def _observation_space(stored: Any, path: Path, given: gymnasium.spaces.Box | None) -> gymnasium.spaces.Box:
    if _stored_type(stored) != str(gymnasium.spaces.Box) or not isinstance(stored.get("_shape"), list):
        raise ValueError(
            f"{path}: observation space {_stored_type(stored)} is not a Box (masp loads Box observations only)"
        )
    if stored.get("dtype") not in ("float32", "float64"):
        raise ValueError(f"{path}: observations of dtype {stored.get('dtype')!r} (masp loads float32 or float64)")
    shape, dtype = tuple(stored["_shape"]), np.dtype(stored["dtype"])
    if given is None:
        return gymnasium.spaces.Box(-np.inf, np.inf, shape, dtype)
    if given.shape != shape:
        raise ValueError(f"{path} was trained for observations of shape {shape}, but this env observes {given.shape}")
    return given


def _action_space(stored: Any, path: Path, given: gymnasium.spaces.Discrete | None) -> gymnasium.spaces.Discrete:
    if _stored_type(stored) != str(gymnasium.spaces.Discrete):
        raise ValueError(
            f"{path}: action space {_stored_type(stored)} is not Discrete (masp loads Discrete actions only)"
        )
    try:
        n, start = int(stored["n"]), int(stored.get("start", 0))
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"{path}: its Discrete action space has no readable size") from None
    if given is None:
        return gymnasium.spaces.Discrete(n, start=start)
    if (int(given.n), int(given.start)) != (n, start):
        raise ValueError(f"{path} was trained for {n} actions, but this env has {given.n}")
    return given


def _build_ppo(data: dict, params: dict, path: Path):
    """What ``PPO.load`` does after reading the file, on the rebuilt data."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.policies import ActorCriticPolicy

    try:
        model = PPO(policy=ActorCriticPolicy, env=None, device="cpu", _init_setup_model=False)
        model.__dict__.update(data)
        model.policy_class = ActorCriticPolicy
        model._setup_model()
        model.set_parameters(params, exact_match=True, device="cpu")
    except (ValueError, TypeError, KeyError, AttributeError, RuntimeError, AssertionError) as exc:
        raise ValueError(f"{path}: not a readable SB3 PPO checkpoint ({one_line(exc)})") from None
    return model


# --------------------------------------------------------------------------------------------------
# Converting old trusted files
# --------------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m masp.algos.checkpoints",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    convert = sub.add_parser(
        "convert-mappo",
        help="rewrite a trusted MAPPO checkpoint of an older masp "
        "(this unpickles it) as one masp loads without unpickling",
    )
    convert.add_argument("old")
    convert.add_argument("new")
    args = parser.parse_args(argv)
    from masp.algos.mappo import convert_legacy_checkpoint

    try:
        convert_legacy_checkpoint(args.old, args.new)
    except ValueError as exc:
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    print(f"wrote {args.new}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
