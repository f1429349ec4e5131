"""Reading the files users hand to masp (policies, checkpoints, demonstrations) without running code.

A pickle can run any code while it is loaded, and both SB3's ``.zip`` files (cloudpickled entries in
their ``data``) and ``torch.save`` files are pickles. Every masp loader goes through this module:

* ``load_tensors``: ``torch.load(weights_only=True)``, which accepts tensors and plain containers
  (dict, list, tuple, str, numbers, None) and refuses anything else without unpickling it.
* ``load_ppo``: an SB3 PPO ``.zip`` rebuilt from the JSON readable part of its ``data`` (the
  cloudpickled entries are never decoded: masp knows what they hold for the models it trains) and
  its ``.pth`` state dicts read by ``load_tensors``.
* ``load_arrays``: a ``.npz`` read with ``allow_pickle=False``.

Each raises a one-line ``ValueError`` naming the file and what is wrong with it. What a file may make
masp allocate is bounded before it is read or its networks are built: the file's size, each zip entry's
inflated size (``ZipInfo.file_size``) and the parameters of the networks its header describes
(``MAX_*`` below).

A trainer whose older files held more than these loaders accept converts them with a command of its own
(MAPPO: ``masp.algos.mappo.checkpoint``): this module knows no trainer's format.
"""

from __future__ import annotations

import io
import itertools
import json
import pickle
import pickletools
import re
import reprlib
import warnings
import zipfile
import zlib
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import torch
from torch import nn

from masp.core.validation import LAYERS, is_int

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
_SB3_HINT = "to evaluate it, use policy:PATH (one shuttle) or ippo:PATH (every shuttle)"
_TORCH_HINT = "a MAPPO checkpoint is evaluated with mappo:PATH, an RLlib policy file with rllib:PATH"

# What a file may make masp allocate, checked before it is read or its networks are built. masp's models
# are a few MiB (the shipped ones under 3 MiB): these leave room for networks a hundred times larger,
# and refuse a damaged or crafted file in one line before it exhausts memory.
MIB, GIB = 2**20, 2**30
MAX_NETWORK_BYTES = 512 * MIB  # the float32 parameters of the networks one file describes (validation.MAX_BYTES
# bounds a configured network's parameters, gradients and Adam moments: the same 512 MiB of parameters)
MAX_LAYERS = LAYERS.value  # hidden layers of one network: the limit a config is held to
MAX_FILE_BYTES = 2 * GIB  # a model file, read whole
MAX_ZIP_ENTRY_BYTES = 1 * GIB  # one entry of a model zip, inflated: a 512 MiB network's two Adam moments
MAX_ZIP_BYTES = 2 * GIB  # all the entries of a model zip, inflated
MAX_ARRAYS_BYTES = 16 * GIB  # all the arrays of a .npz (recorded data sets are bigger than models)


class PickledObjectsError(ValueError):
    """The file holds pickled objects, which masp refuses to load (loading them could run code)."""


class PlainPickleError(PickledObjectsError):
    """The file is a pickle, not a ``torch.save`` file (so not a checkpoint of any masp)."""


def one_line(exc: BaseException) -> str:
    """``Type: message`` of an exception on one line, cut short, for one-line error messages."""
    return " ".join(f"{type(exc).__name__}: {exc}".split())[:300]


def size_text(n_bytes: int) -> str:
    return f"{n_bytes / GIB:.1f} GiB" if n_bytes >= GIB else f"{n_bytes / MIB:.1f} MiB"


def existing_file(path: str | Path, what: str) -> Path:
    """``path`` if it is a file this process can open; else a one-line ValueError naming ``what`` and why."""
    path = Path(path)
    try:
        if path.is_dir():
            raise ValueError(f"{what} {path} is a folder, not a file")
        if not path.is_file():
            raise ValueError(f"{what} {path} is not a file" if path.exists() else f"{what} {path} does not exist")
        with open(path, "rb"):
            pass
    except OSError as exc:  # no read permission, or an unreadable folder above it
        raise ValueError(f"{what} {path} cannot be read ({exc.strerror or one_line(exc)})") from None
    return path


def read_bytes(path: str | Path, what: str) -> bytes:
    """The content of a model file, refused unread when it is over ``MAX_FILE_BYTES``."""
    path = existing_file(path, what)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ValueError(
                f"{what} {path} is {size_text(size)}, over masp's limit of {size_text(MAX_FILE_BYTES)} for a model file"
            )
        return path.read_bytes()
    except OSError as exc:
        raise ValueError(f"{what} {path} cannot be read ({exc.strerror or one_line(exc)})") from None


def check_zip_sizes(
    archive: zipfile.ZipFile, name: str, entry_limit: int = MAX_ZIP_ENTRY_BYTES, total_limit: int = MAX_ZIP_BYTES
) -> None:
    """Refuse a zip whose entries would inflate past the limits, from the sizes its directory declares
    (Python's zipfile and torch's reader never inflate an entry past its declared size)."""
    infos = archive.infolist()
    for info in infos:
        if info.file_size > entry_limit:
            raise ValueError(
                f"{name}: its entry {info.filename!r} inflates to {size_text(info.file_size)}, over masp's limit "
                f"of {size_text(entry_limit)} per entry (the file is damaged or not one masp wrote)"
            )
    total = sum(info.file_size for info in infos)
    if total > total_limit:
        raise ValueError(
            f"{name}: its entries inflate to {size_text(total)} in all, over masp's limit of {size_text(total_limit)}"
        )


def check_network_size(source: str, networks: dict[str, list]) -> None:
    """Refuse, before any is built, networks (name -> layer widths from input to output) with more than
    ``MAX_LAYERS`` hidden layers or more than ``MAX_NETWORK_BYTES`` of float32 parameters in all."""
    for name, widths in networks.items():
        if len(widths) - 2 > MAX_LAYERS:
            raise ValueError(
                f"{source}: its {name} has {len(widths) - 2} hidden layers, over masp's limit of {MAX_LAYERS}"
            )
        if not all(is_int(w) and w >= 1 for w in widths):
            raise ValueError(f"{source}: its {name} layer widths must be integers >= 1, got {reprlib.repr(widths)}")
    n_params = sum((int(a) + 1) * int(b) for widths in networks.values() for a, b in itertools.pairwise(widths))
    if 4 * n_params > MAX_NETWORK_BYTES:
        raise ValueError(
            f"{source}: its spec asks for networks of {n_params:,} parameters ({size_text(4 * n_params)}), over "
            f"masp's limit of {size_text(MAX_NETWORK_BYTES)} (the file is damaged or not one masp wrote)"
        )


def _is_sb3_zip(archive: zipfile.ZipFile) -> bool:
    names = set(archive.namelist())
    return "data" in names and "policy.pth" in names


def _refused_object(message: str) -> str:
    """What torch's weights-only loader refused, from its message: a global's name or a class."""
    found = re.search(r"Unsupported global: GLOBAL (\S+)|but got (<class '[^']+'>)", message)
    return next(group for group in found.groups() if group) if found else "objects other than tensors"


def _pickle_globals(data: bytes) -> list[str] | None:
    """The globals (classes, functions) a pickle names, read from its opcodes without executing any (the
    names are followed through the memo as far as messages need); None when ``data`` is no whole pickle."""
    found, strings, memo = [], [], {}
    try:
        for opcode, arg, _ in pickletools.genops(io.BytesIO(data)):
            if opcode.name in ("GLOBAL", "INST"):
                found.append(arg.replace(" ", "."))
            elif opcode.name == "STACK_GLOBAL":
                found.append(".".join(map(str, strings[-2:])))
            elif opcode.name == "MEMOIZE":
                memo[len(memo)] = strings[-1] if strings else None
            elif opcode.name in ("PUT", "BINPUT", "LONG_BINPUT"):
                memo[arg] = strings[-1] if strings else None
            elif opcode.name in ("GET", "BINGET", "LONG_BINGET"):
                strings.append(memo.get(arg))
            elif isinstance(arg, str):
                strings.append(arg)
    except (ValueError, EOFError, UnicodeDecodeError):  # pickletools' errors on what is not a pickle
        return None
    return sorted(set(found))


def load_tensors(source: str | Path | bytes, name: str | None = None, what: str = "torch.save file") -> Any:
    """``torch.load`` of a file (or its bytes, then ``name`` names it) that may hold only tensors and
    plain containers; anything else is refused unread. ``what``: the kind of file expected, for messages."""
    name = name or str(source)
    if not isinstance(source, bytes):
        source = read_bytes(source, what)
    if zipfile.is_zipfile(io.BytesIO(source)):  # torch.save's format, or another zip given in its place
        try:
            with zipfile.ZipFile(io.BytesIO(source)) as archive:
                check_zip_sizes(archive, name)
                if _is_sb3_zip(archive):
                    raise ValueError(f"{name} is a Stable-Baselines3 model, not a {what}; {_SB3_HINT}")
                if not any(entry.endswith("data.pkl") for entry in archive.namelist()):  # torch.save's pickle
                    raise ValueError(f"{name} is a zip archive but not a {what} (it holds no data.pkl)")
        except (zipfile.BadZipFile, zlib.error, OSError, EOFError) as exc:
            raise ValueError(f"{name}: corrupt or truncated ({one_line(exc)})") from None
    try:
        with warnings.catch_warnings():  # torch warns of a pickle protocol it did not write, then refuses it
            warnings.filterwarnings("ignore", "Detected pickle protocol", UserWarning)
            return torch.load(io.BytesIO(source), map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        if "Unsupported operand" not in str(exc):  # the pickle was read up to an object torch does not allow
            raise PickledObjectsError(
                f"{name} holds pickled objects other than tensors and plain containers, which masp will not "
                f"load ({_refused_object(str(exc))}): unpickling them could run code"
            ) from None
        names = _pickle_globals(source)  # an opcode torch.save never writes: a plain pickle, or not a pickle
        if names is None:
            raise ValueError(f"{name}: corrupt or truncated (not a {what} torch.load can read)") from None
        raise PlainPickleError(
            f"{name} is a plain pickle, not a {what}: it holds pickled objects, which masp will not load"
            f"{' (' + ', '.join(names[:3]) + ')' if names else ''}: unpickling them could run code"
        ) from None
    except (EOFError, RuntimeError, OSError, ValueError, TypeError, IndexError) as exc:
        raise ValueError(f"{name}: corrupt or truncated ({one_line(exc)})") from None


def load_arrays(path: str | Path, keys: tuple[str, ...], what: str) -> dict[str, np.ndarray]:
    """The arrays ``keys`` of a ``.npz`` file, read without unpickling (object arrays are refused)."""
    path = existing_file(path, what)
    try:
        with np.load(path, allow_pickle=False) as data:
            if isinstance(data, np.lib.npyio.NpzFile):
                check_zip_sizes(data.zip, str(path), MAX_ARRAYS_BYTES, MAX_ARRAYS_BYTES)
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
    content = read_bytes(path, "checkpoint")
    path = Path(path)
    try:
        with zipfile.ZipFile(io.BytesIO(content)) as archive:
            check_zip_sizes(archive, str(path))  # before any entry is inflated
            names = set(archive.namelist())
            if "data" not in names:
                torch_file = any(n.endswith("/data.pkl") for n in names)
                raise ValueError(
                    f"{path} is a torch.save file, not a Stable-Baselines3 model; {_TORCH_HINT}"
                    if torch_file
                    else f"{path}: not an SB3 checkpoint (no `data` entry in the zip)"
                )
            data = json.loads(archive.read("data").decode())
            if not isinstance(data, dict):
                raise ValueError(f"{path}: not an SB3 checkpoint (its `data` is not a JSON object)")
            missing = [f"{n}.pth" for n in _PPO_STATE_DICTS if f"{n}.pth" not in names]
            if missing:
                raise ValueError(f"{path}: not an SB3 PPO checkpoint (no {', '.join(missing)} in the zip)")
            data = _plain_ppo_data(data, path, observation_space, action_space)  # sizes checked: then the weights
            params = {n: load_tensors(archive.read(f"{n}.pth"), f"{path}:{n}.pth") for n in _PPO_STATE_DICTS}
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a readable SB3 checkpoint ({one_line(exc)})") from None
    return _build_ppo(data, params, path)


def _serialized(item: Any) -> bool:
    return isinstance(item, dict) and ":serialized:" in item


def _plain_ppo_data(data: dict, path: Path, observation_space, action_space) -> dict:
    """``data`` with every cloudpickled entry replaced by masp's own object; unknown ones are refused."""
    plain = {k: v for k, v in data.items() if not _serialized(v)}
    for key in _REBUILT_AS_NONE:
        plain[key] = None
    plain["clip_range"] = 0.2  # SB3's default; masp's training stages set their own
    unknown = sorted(k for k, v in data.items() if _serialized(v) and k not in _REBUILT)
    if unknown:
        raise ValueError(
            f"{path}: holds pickled entries masp does not rebuild ({', '.join(unknown)}); "
            "masp does not unpickle them, since loading them could run code"
        )
    plain["policy_kwargs"] = _policy_kwargs(data.get("policy_kwargs", {}), path)
    plain["action_space"] = _action_space(data.get("action_space"), path, action_space)
    _check_ppo_size(
        plain["policy_kwargs"], _stored_shape(data.get("observation_space"), path), plain["action_space"], path
    )
    plain["observation_space"] = _observation_space(data.get("observation_space"), path, observation_space)
    return plain


def _check_ppo_size(kwargs: dict, obs_shape: tuple[int, ...], action_space, path: Path) -> None:
    """The policy and value networks a file describes, bounded before any is built (SB3's MlpPolicy: an
    MLP per head over the flattened observation, then the action logits and the value)."""
    arch = kwargs.get("net_arch", {"pi": [64, 64], "vf": [64, 64]})  # SB3's default for PPO
    heads = arch if isinstance(arch, dict) else {"pi": arch, "vf": arch}
    if not (isinstance(heads.get("pi", []), list) and isinstance(heads.get("vf", []), list)):
        raise ValueError(f"{path}: policy_kwargs.net_arch must be a list of widths or pi/vf lists, got {arch!r}")
    n_inputs = int(np.prod(obs_shape, dtype=object))  # Python ints: a crafted shape cannot overflow
    check_network_size(
        str(path),
        {
            "policy network": [n_inputs, *heads.get("pi", []), int(action_space.n)],
            "value network": [n_inputs, *heads.get("vf", []), 1],
        },
    )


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


def _stored_shape(stored: Any, path: Path) -> tuple[int, ...]:
    if _stored_type(stored) != str(gymnasium.spaces.Box) or not isinstance(stored.get("_shape"), list):
        raise ValueError(
            f"{path}: observation space {_stored_type(stored)} is not a Box (masp loads Box observations only)"
        )
    if not all(is_int(n) and n >= 1 for n in stored["_shape"]):
        raise ValueError(f"{path}: its observation shape must be integers >= 1, got {stored['_shape']!r}")
    return tuple(stored["_shape"])


def _observation_space(stored: Any, path: Path, given: gymnasium.spaces.Box | None) -> gymnasium.spaces.Box:
    shape = _stored_shape(stored, path)
    if stored.get("dtype") not in ("float32", "float64"):
        raise ValueError(f"{path}: observations of dtype {stored.get('dtype')!r} (masp loads float32 or float64)")
    dtype = np.dtype(stored["dtype"])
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
