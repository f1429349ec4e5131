"""masp/core/checkpoints.py's safe loaders on small files made here, with every limit at its boundary and
every refusal's whole message (docs/mutation.md); tests/test_safe_loading.py runs them on trained models."""

from __future__ import annotations

import collections
import io
import json
import pickle
import re
import warnings
import zipfile

import gymnasium
import numpy as np
import pytest
import torch

from masp.algos.mappo import checkpoint as mappo_checkpoint
from masp.core import checkpoints
from masp.core.checkpoints import (
    GIB,
    MAX_LAYERS,
    MIB,
    PickledObjectsError,
    check_network_size,
    check_zip_sizes,
    existing_file,
    load_arrays,
    load_tensors,
    one_line,
    read_bytes,
    size_text,
)

BOX = str(gymnasium.spaces.Box)
DISCRETE = str(gymnasium.spaces.Discrete)


def exactly(message: str) -> str:
    return "^" + re.escape(message) + "$"


def zip_of(path, entries: dict[str, bytes]):
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in entries.items():
            archive.writestr(name, data)
    return path


def test_one_line_joins_lines_and_cuts_long_messages():
    assert one_line(ValueError("bad\n   value ")) == "ValueError: bad value"
    assert one_line(OSError("x" * 400)) == "OSError: " + "x" * 291


def test_sizes_read_in_mib_below_a_gib_and_in_gib_from_one():
    assert size_text(GIB) == "1.0 GiB"
    assert size_text(GIB - MIB) == "1023.0 MiB"
    assert size_text(3 * MIB // 2) == "1.5 MiB"
    assert size_text(5 * GIB // 2) == "2.5 GiB"


def test_existing_file_says_why_a_path_is_not_one(tmp_path, monkeypatch):
    (tmp_path / "folder").mkdir()
    with pytest.raises(ValueError, match=exactly(f"model {tmp_path / 'folder'} is a folder, not a file")):
        existing_file(tmp_path / "folder", "model")
    with pytest.raises(ValueError, match=exactly(f"model {tmp_path / 'gone.pt'} does not exist")):
        existing_file(tmp_path / "gone.pt", "model")
    with pytest.raises(ValueError, match=exactly("model /dev/null is not a file")):
        existing_file("/dev/null", "model")
    path = tmp_path / "model.pt"
    path.write_bytes(b"x")
    assert existing_file(str(path), "model") == path

    def refused(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(checkpoints, "open", refused, raising=False)
    with pytest.raises(ValueError, match=exactly(f"model {path} cannot be read (Permission denied)")):
        existing_file(path, "model")


def test_a_file_over_the_size_limit_is_refused_unread(tmp_path, monkeypatch):
    monkeypatch.setattr(checkpoints, "MAX_FILE_BYTES", 2 * MIB)
    path = tmp_path / "model.pt"
    path.write_bytes(b"x" * (2 * MIB))
    assert read_bytes(path, "model") == b"x" * (2 * MIB)  # at the limit: read
    path.write_bytes(b"x" * (2 * MIB + 1))
    with pytest.raises(
        ValueError, match=exactly(f"model {path} is 2.0 MiB, over masp's limit of 2.0 MiB for a model file")
    ):
        read_bytes(path, "model")


def test_zip_entries_are_bounded_one_by_one_and_in_all(tmp_path):
    path = zip_of(tmp_path / "m.zip", {"a": b"x" * 100, "b": b"y" * 50})
    with zipfile.ZipFile(path) as archive:
        check_zip_sizes(archive, "m.zip", entry_limit=100, total_limit=150)  # both at their limit
        with pytest.raises(ValueError) as entry:
            check_zip_sizes(archive, "m.zip", entry_limit=99, total_limit=150)
        with pytest.raises(ValueError) as total:
            check_zip_sizes(archive, "m.zip", entry_limit=100, total_limit=149)
    assert str(entry.value) == (
        "m.zip: its entry 'a' inflates to 0.0 MiB, over masp's limit of 0.0 MiB per entry "
        "(the file is damaged or not one masp wrote)"
    )
    assert str(total.value) == "m.zip: its entries inflate to 0.0 MiB in all, over masp's limit of 0.0 MiB"


def test_network_sizes_are_counted_before_any_is_built(monkeypatch):
    networks = {"policy network": [3, 4, 2]}  # (3 + 1) * 4 + (4 + 1) * 2 = 26 parameters, 104 bytes
    monkeypatch.setattr(checkpoints, "MAX_NETWORK_BYTES", 104)
    check_network_size("m.pt", networks)
    monkeypatch.setattr(checkpoints, "MAX_NETWORK_BYTES", 103)
    with pytest.raises(ValueError) as big:
        check_network_size("m.pt", networks)
    assert str(big.value) == (
        "m.pt: its spec asks for networks of 26 parameters (0.0 MiB), over masp's limit of 0.0 MiB "
        "(the file is damaged or not one masp wrote)"
    )
    monkeypatch.setattr(checkpoints, "MAX_NETWORK_BYTES", 2**40)
    check_network_size("m.pt", {"policy network": [3, *[1] * MAX_LAYERS, 2]})  # as deep as allowed
    deep = [3, *[1] * (MAX_LAYERS + 1), 2]
    with pytest.raises(
        ValueError,
        match=exactly(f"m.pt: its critic has {MAX_LAYERS + 1} hidden layers, over masp's limit of {MAX_LAYERS}"),
    ):
        check_network_size("m.pt", {"critic": deep})
    for widths in ([3, 0, 2], [3, 2.5, 2], [3, True, 2]):
        with pytest.raises(ValueError, match=r"^m.pt: its actor layer widths must be integers >= 1, got \[3, "):
            check_network_size("m.pt", {"actor": widths})
    check_network_size("m.pt", {"actor": [np.int64(3), 1, 2]})  # numpy integers are integers


def test_tensors_and_plain_containers_load(tmp_path):
    path = tmp_path / "weights.pt"
    torch.save({"w": torch.ones(2), "steps": [1, 2], "name": "x"}, path)
    loaded = load_tensors(path)
    assert torch.equal(loaded["w"], torch.ones(2)) and loaded["steps"] == [1, 2] and loaded["name"] == "x"
    assert load_tensors(path.read_bytes(), name="given")["name"] == "x"


def test_an_sb3_zip_is_named_for_what_it_is(tmp_path):
    path = zip_of(tmp_path / "policy.zip", {"data": b"{}", "policy.pth": b""})
    with pytest.raises(ValueError) as refused:
        load_tensors(path, what="MAPPO checkpoint")
    assert str(refused.value) == (
        f"{path} is a Stable-Baselines3 model, not a MAPPO checkpoint; "
        "to evaluate it, use policy:PATH (one shuttle) or ippo:PATH (every shuttle)"
    )
    only_data = zip_of(tmp_path / "other.zip", {"data": b"{}"})  # a zip, but neither SB3's nor torch's
    with pytest.raises(
        ValueError, match=exactly(f"{only_data} is a zip archive but not a MAPPO checkpoint (it holds no data.pkl)")
    ):
        load_tensors(only_data, what="MAPPO checkpoint")


def test_a_zip_entry_over_the_limit_is_refused_before_torch_reads_it(tmp_path, monkeypatch):
    path = tmp_path / "weights.pt"
    torch.save({"w": torch.zeros(1000)}, path)
    bounded = checkpoints.check_zip_sizes  # the limits as if masp allowed entries of 100 bytes
    monkeypatch.setattr(checkpoints, "check_zip_sizes", lambda archive, name: bounded(archive, name, 100, 10**6))
    with pytest.raises(ValueError, match=rf"^{re.escape(str(path))}: its entry '[^']+' inflates to 0\.0 MiB, over"):
        load_tensors(path)


class Payload:
    def __reduce__(self):
        return (print, ("ran",))


def test_pickled_objects_are_refused_and_named(tmp_path, capsys):
    path = tmp_path / "objects.pt"
    torch.save({"ordered": collections.OrderedDict(a=1), "payload": Payload()}, path)
    with pytest.raises(PickledObjectsError) as refused:
        load_tensors(path, what="MAPPO checkpoint")
    message = str(refused.value)
    assert message.startswith(f"{path} holds pickled objects other than tensors and plain containers, which masp ")
    assert message.endswith("load (print): unpickling them could run code")
    assert capsys.readouterr().out == ""


@pytest.mark.parametrize(("protocol", "builtins"), [(0, "__builtin__"), (4, "builtins")])
def test_a_plain_pickle_is_called_one_and_its_globals_named(tmp_path, capsys, protocol, builtins):
    path = tmp_path / f"plain{protocol}.pt"
    path.write_bytes(pickle.dumps([collections.OrderedDict(), Payload(), Payload()], protocol=protocol))
    with pytest.raises(PickledObjectsError) as refused:
        load_tensors(path, what="MAPPO checkpoint")
    assert str(refused.value) == (
        f"{path} is a plain pickle, not a MAPPO checkpoint: it holds pickled objects, which masp will not "
        f"load ({builtins}.print, collections.OrderedDict): unpickling them could run code"
    )
    assert capsys.readouterr().out == ""


def test_bytes_that_are_no_pickle_are_corrupt(tmp_path):
    path = tmp_path / "noise.pt"
    path.write_bytes(b"\x80\x04\x95garbage that is not a pickle at all")
    with pytest.raises(
        ValueError, match=exactly(f"{path}: corrupt or truncated (not a checkpoint torch.load can read)")
    ):
        load_tensors(path, what="checkpoint")
    truncated = tmp_path / "half.pt"
    buffer = io.BytesIO()
    torch.save({"w": torch.ones(3)}, buffer)
    truncated.write_bytes(buffer.getvalue()[:100])
    with pytest.raises(ValueError, match=r"^\S+half.pt: corrupt or truncated \("):
        load_tensors(truncated)


def test_refused_objects_are_named_from_torchs_message():
    assert checkpoints._refused_object("Unsupported global: GLOBAL os.system was not an allowed global") == "os.system"
    assert checkpoints._refused_object("Expected a tensor but got <class 'set'> instead") == "<class 'set'>"
    assert checkpoints._refused_object("something else") == "objects other than tensors"


def test_arrays_load_without_pickles(tmp_path):
    path = tmp_path / "demos.npz"
    np.savez(path, obs=np.arange(3), actions=np.ones(2))
    loaded = load_arrays(path, ("obs",), "demonstrations")
    assert list(loaded) == ["obs"] and loaded["obs"].tolist() == [0, 1, 2]
    with pytest.raises(
        ValueError,
        match=exactly(f"{path}: corrupt or truncated demonstrations (KeyError: 'masks is not a file in the archive')"),
    ):
        load_arrays(path, ("masks",), "demonstrations")
    objects = tmp_path / "objects.npz"
    np.savez(objects, obs=np.array([{"a": 1}], dtype=object))
    with pytest.raises(
        PickledObjectsError, match=exactly(f"{objects}: holds pickled object arrays, which masp does not load")
    ):
        load_arrays(objects, ("obs",), "demonstrations")
    noise = tmp_path / "noise.npz"
    noise.write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(ValueError, match=r"^\S+noise.npz: corrupt or truncated demonstrations \("):
        load_arrays(noise, ("obs",), "demonstrations")


def test_the_arrays_of_a_npz_are_bounded(tmp_path, monkeypatch):
    path = tmp_path / "demos.npz"
    np.savez(path, obs=np.zeros(1000))
    monkeypatch.setattr(checkpoints, "MAX_ARRAYS_BYTES", 1000)
    with pytest.raises(ValueError, match=r"demos.npz: its entry 'obs.npy' inflates to"):
        load_arrays(path, ("obs",), "demonstrations")


# -- the readable part of an SB3 zip ----------------------------------------------------------------


def box(shape=(11,), dtype="float32"):
    return {":type:": BOX, "_shape": list(shape), "dtype": dtype}


def discrete(n=4, **extra):
    return {":type:": DISCRETE, "n": n, **extra}


def plain(data, observation_space=None, action_space=None):
    return checkpoints._plain_ppo_data(data, "m.zip", observation_space, action_space)


def test_pickled_entries_are_rebuilt_and_unknown_ones_refused():
    data = {
        "lr_schedule": {":serialized:": "gAR..."},
        "clip_range": {":serialized:": "gAR..."},
        "n_steps": 8,
        "observation_space": box(),
        "action_space": discrete(),
        "policy_kwargs": {"net_arch": [8], ":serialized:": "x", "device": "cpu", "activation_fn": str(torch.nn.ReLU)},
    }
    rebuilt = plain(data)
    assert rebuilt["lr_schedule"] is None and rebuilt["_last_obs"] is None and rebuilt["clip_range"] == 0.2
    assert rebuilt["n_steps"] == 8
    assert rebuilt["policy_kwargs"] == {"net_arch": [8], "activation_fn": torch.nn.ReLU}
    assert rebuilt["observation_space"] == gymnasium.spaces.Box(-np.inf, np.inf, (11,), np.float32)
    assert rebuilt["action_space"] == gymnasium.spaces.Discrete(4)
    with pytest.raises(ValueError) as refused:
        plain({**data, "env": {":serialized:": "x"}, "zz": {":serialized:": "y"}})
    assert str(refused.value) == (
        "m.zip: holds pickled entries masp does not rebuild (env, zz); masp does not unpickle them, since "
        "loading them could run code"
    )


def test_policy_options_masp_cannot_build_are_refused():
    with pytest.raises(ValueError, match=exactly("m.zip: policy_kwargs is not a mapping")):
        checkpoints._policy_kwargs([1], "m.zip")
    with pytest.raises(
        ValueError, match=exactly("m.zip: policy option(s) a, ortho_init are not supported by masp's loader")
    ):
        checkpoints._policy_kwargs({"ortho_init": False, "a": 1, "net_arch": []}, "m.zip")
    with pytest.raises(ValueError) as activation:
        checkpoints._policy_kwargs({"activation_fn": "<class 'torch.nn.GELU'>"}, "m.zip")
    assert str(activation.value) == (
        "m.zip: unsupported activation \"<class 'torch.nn.GELU'>\" (masp loads "
        "<class 'torch.nn.modules.activation.Tanh'>, <class 'torch.nn.modules.activation.ReLU'>)"
    )
    assert checkpoints._policy_kwargs({}, "m.zip") == {}


def test_observation_spaces_are_boxes_of_the_envs_shape():
    with pytest.raises(
        ValueError, match=exactly("m.zip: observation space ? is not a Box (masp loads Box observations only)")
    ):
        checkpoints._stored_shape({"_shape": [3]}, "m.zip")
    with pytest.raises(
        ValueError, match=exactly("m.zip: observation space list is not a Box (masp loads Box observations only)")
    ):
        checkpoints._stored_shape([3], "m.zip")
    with pytest.raises(ValueError, match=re.escape(f"m.zip: observation space {BOX} is not a Box")):
        checkpoints._stored_shape({":type:": BOX, "_shape": "3"}, "m.zip")
    with pytest.raises(ValueError, match=exactly("m.zip: its observation shape must be integers >= 1, got [3, 0]")):
        checkpoints._stored_shape(box((3, 0)), "m.zip")
    assert checkpoints._stored_shape(box((2, 1)), "m.zip") == (2, 1)
    with pytest.raises(
        ValueError, match=exactly("m.zip: observations of dtype 'int8' (masp loads float32 or float64)")
    ):
        checkpoints._observation_space(box(dtype="int8"), "m.zip", None)
    assert checkpoints._observation_space(box(dtype="float64"), "m.zip", None).dtype == np.float64
    env_space = gymnasium.spaces.Box(0, 1, (11,), np.float32)
    assert checkpoints._observation_space(box(), "m.zip", env_space) is env_space
    with pytest.raises(
        ValueError, match=exactly("m.zip was trained for observations of shape (11,), but this env observes (12,)")
    ):
        checkpoints._observation_space(box(), "m.zip", gymnasium.spaces.Box(0, 1, (12,), np.float32))


def test_action_spaces_are_discrete_of_the_envs_size():
    with pytest.raises(
        ValueError, match=exactly(f"m.zip: action space {BOX} is not Discrete (masp loads Discrete actions only)")
    ):
        checkpoints._action_space(box(), "m.zip", None)
    for stored in ({":type:": DISCRETE}, discrete(n=None), discrete(n="four")):
        with pytest.raises(ValueError, match=exactly("m.zip: its Discrete action space has no readable size")):
            checkpoints._action_space(stored, "m.zip", None)
    assert checkpoints._action_space(discrete(5, start=1), "m.zip", None) == gymnasium.spaces.Discrete(5, start=1)
    env_space = gymnasium.spaces.Discrete(4)
    assert checkpoints._action_space(discrete(4), "m.zip", env_space) is env_space
    with pytest.raises(ValueError, match=exactly("m.zip was trained for 4 actions, but this env has 5")):
        checkpoints._action_space(discrete(4), "m.zip", gymnasium.spaces.Discrete(5))
    with pytest.raises(ValueError, match=exactly("m.zip was trained for 4 actions, but this env has 4")):
        checkpoints._action_space(discrete(4), "m.zip", gymnasium.spaces.Discrete(4, start=1))


def test_the_networks_an_sb3_file_describes_are_bounded(monkeypatch):
    # 11 inputs, pi [8], vf [8, 8], 4 actions: (12 * 8 + 9 * 4) + (12 * 8 + 9 * 8 + 9 * 1) = 132 + 177 = 309
    kwargs = {"net_arch": {"pi": [8], "vf": [8, 8]}}
    monkeypatch.setattr(checkpoints, "MAX_NETWORK_BYTES", 4 * 309)
    checkpoints._check_ppo_size(kwargs, (11,), gymnasium.spaces.Discrete(4), "m.zip")
    monkeypatch.setattr(checkpoints, "MAX_NETWORK_BYTES", 4 * 309 - 1)
    with pytest.raises(ValueError, match="networks of 309 parameters"):
        checkpoints._check_ppo_size(kwargs, (11,), gymnasium.spaces.Discrete(4), "m.zip")
    # a list is both heads' widths; SB3's default is [64, 64] for each
    with pytest.raises(ValueError, match=f"networks of {2 * (12 * 8 + 9 * 8) + 9 * 4 + 9:,} parameters"):
        checkpoints._check_ppo_size({"net_arch": [8, 8]}, (11,), gymnasium.spaces.Discrete(4), "m.zip")
    default = 12 * 64 + 65 * 64 + 65 * 4 + 12 * 64 + 65 * 64 + 65
    with pytest.raises(ValueError, match=f"networks of {default:,} parameters"):
        checkpoints._check_ppo_size({}, (11,), gymnasium.spaces.Discrete(4), "m.zip")
    monkeypatch.setattr(checkpoints, "MAX_NETWORK_BYTES", 4 * 65 - 1)
    with pytest.raises(ValueError, match="networks of 65 parameters"):  # 2 x 3 x 2 = 12 inputs: 13 * 4 + 13 * 1
        checkpoints._check_ppo_size({"net_arch": []}, (2, 3, 2), gymnasium.spaces.Discrete(4), "m.zip")
    with pytest.raises(
        ValueError,
        match=exactly("m.zip: policy_kwargs.net_arch must be a list of widths or pi/vf lists, got {'pi': 8}"),
    ):
        checkpoints._check_ppo_size({"net_arch": {"pi": 8}}, (11,), gymnasium.spaces.Discrete(4), "m.zip")
    with pytest.raises(ValueError, match="pi/vf lists"):
        checkpoints._check_ppo_size({"net_arch": {"vf": 8}}, (11,), gymnasium.spaces.Discrete(4), "m.zip")


# -- what the messages name, and the sizes a crafted header may claim ---------------------------------------


def test_pickle_globals_are_followed_through_the_memo():
    crafted = (
        b"\x80\x04"
        + b"\x8c\x02os" + b"q\x00"  # 'os', BINPUT 0
        + b"\x8c\x06system" + b"r\x01\x00\x00\x00"  # 'system', LONG_BINPUT 1
        + b"\x93"  # STACK_GLOBAL: os.system
        + b"\x8c\x05posix" + b"p2\n"  # 'posix', PUT 2
        + b"h\x01" + b"\x93"  # BINGET 1 ('system'): posix.system
        + b"g2\n" + b"\x8c\x06getcwd" + b"\x93"  # GET 2 ('posix'): posix.getcwd
        + b"j\x00\x00\x00\x00" + b"\x8c\x06getpid" + b"\x94" + b"\x93"  # LONG_BINGET 0 ('os'), MEMOIZE: os.getpid
        + b"h\x03" + b"\x8c\x04kill" + b"\x93"  # BINGET 3 (memoized 'getpid'): getpid.kill
        + b"."
    )  # fmt: skip
    assert checkpoints._pickle_globals(crafted) == [
        "getpid.kill",
        "os.getpid",
        "os.system",
        "posix.getcwd",
        "posix.system",
    ]
    assert checkpoints._pickle_globals(b"(ios\nsystem\n.") == ["os.system"]  # INST, protocol 0
    assert checkpoints._pickle_globals(b"not a pickle") is None


def test_a_plain_pickle_names_classes_met_again_through_the_memo(tmp_path):
    path = tmp_path / "plain.pt"
    path.write_bytes(pickle.dumps([collections.OrderedDict(), collections.Counter()], protocol=4))
    with pytest.raises(PickledObjectsError, match=re.escape("(collections.Counter, collections.OrderedDict)")):
        load_tensors(path)


def test_the_size_of_a_refused_network_is_given(monkeypatch):
    monkeypatch.setattr(checkpoints, "MAX_NETWORK_BYTES", 4 * MIB - 1)
    with pytest.raises(ValueError) as big:
        check_network_size("m.pt", {"actor": [1023, 1024]})  # 1024 * 1024 parameters, 4 MiB
    assert str(big.value) == (
        "m.pt: its spec asks for networks of 1,048,576 parameters (4.0 MiB), over masp's limit of 4.0 MiB "
        "(the file is damaged or not one masp wrote)"
    )


def test_an_sb3_headers_networks_are_named_and_a_huge_observation_cannot_overflow(monkeypatch):
    discrete4 = gymnasium.spaces.Discrete(4)
    deep = [1] * (MAX_LAYERS + 1)
    with pytest.raises(
        ValueError,
        match=exactly(
            f"m.zip: its policy network has {MAX_LAYERS + 1} hidden layers, over masp's limit of {MAX_LAYERS}"
        ),
    ):
        checkpoints._check_ppo_size({"net_arch": {"pi": deep}}, (3,), discrete4, "m.zip")
    with pytest.raises(ValueError, match=r"^m.zip: its value network layer widths must be integers >= 1"):
        checkpoints._check_ppo_size({"net_arch": {"pi": [], "vf": [0]}}, (3,), discrete4, "m.zip")
    monkeypatch.setattr(checkpoints, "MAX_NETWORK_BYTES", 4 * (4 * 4 + 4 * 8 + 9) - 1)
    with pytest.raises(ValueError, match=r"^m.zip: its spec asks for networks of 57 parameters"):  # vf only
        checkpoints._check_ppo_size({"net_arch": {"vf": [8]}}, (3,), discrete4, "m.zip")
    monkeypatch.setattr(checkpoints, "MAX_NETWORK_BYTES", 4 * (4 * 8 + 9 * 4 + 4) - 1)
    with pytest.raises(ValueError, match=r"^m.zip: its spec asks for networks of 72 parameters"):  # pi only
        checkpoints._check_ppo_size({"net_arch": {"pi": [8]}}, (3,), discrete4, "m.zip")
    monkeypatch.setattr(checkpoints, "MAX_NETWORK_BYTES", 512 * MIB)
    with pytest.raises(ValueError, match="over masp's limit"):  # 2**64 inputs: int64 would wrap to 0
        checkpoints._check_ppo_size({"net_arch": []}, (2**32, 2**32), discrete4, "m.zip")


def test_the_rebuilt_data_names_the_file_in_every_refusal(monkeypatch):
    good = {"observation_space": box(), "action_space": discrete(), "policy_class": {":serialized:": "x"}}
    rebuilt = plain(good)  # no policy_kwargs: SB3's defaults
    assert rebuilt["policy_kwargs"] == {} and "policy_class" not in rebuilt
    assert rebuilt["observation_space"].dtype == np.float32
    cases = [
        ({**good, "policy_kwargs": {"ortho_init": 1}}, {}, "m.zip: policy option(s) ortho_init are not supported"),
        ({**good, "action_space": box()}, {}, "m.zip: action space"),
        ({**good, "observation_space": discrete()}, {}, "m.zip: observation space"),
        (good, {"action_space": gymnasium.spaces.Discrete(5)}, "m.zip was trained for 4 actions, but this env has 5"),
        (
            good,
            {"observation_space": gymnasium.spaces.Box(0, 1, (3,), np.float32)},
            "m.zip was trained for observations of shape (11,), but this env observes (3,)",
        ),
    ]
    for data, spaces_given, message in cases:
        with pytest.raises(ValueError, match="^" + re.escape(message)):
            plain(data, **spaces_given)
    with pytest.raises(
        ValueError, match=exactly("m.zip: observations of dtype 'int8' (masp loads float32 or float64)")
    ):
        plain({**good, "observation_space": box(dtype="int8")})
    monkeypatch.setattr(checkpoints, "MAX_NETWORK_BYTES", 100)
    with pytest.raises(ValueError, match=r"^m.zip: its spec asks for networks of"):
        plain(good)


def test_arrays_are_bounded_in_all_and_a_missing_file_is_named(tmp_path, monkeypatch):
    path = tmp_path / "demos.npz"
    np.savez(path, obs=np.zeros(100), actions=np.zeros(100))  # two entries of 928 bytes
    monkeypatch.setattr(checkpoints, "MAX_ARRAYS_BYTES", 1500)
    with pytest.raises(ValueError, match=r"demos.npz: its entries inflate to 0\.0 MiB in all"):
        load_arrays(path, ("obs",), "demonstrations")
    with pytest.raises(ValueError, match=exactly(f"demonstrations {tmp_path / 'gone.npz'} does not exist")):
        load_arrays(tmp_path / "gone.npz", ("obs",), "demonstrations")


# -- SB3 PPO zips, read without unpickling ------------------------------------------------------------------


@pytest.fixture(scope="module")
def ppo_zip(tmp_path_factory):
    from stable_baselines3 import PPO

    env = gymnasium.make("CartPole-v1")
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, policy_kwargs={"net_arch": [8]}, seed=0, device="cpu")
    path = tmp_path_factory.mktemp("sb3") / "ppo.zip"
    model.save(path)
    return path, model


def rewritten(source, target, **entries):
    """``source``'s zip with some entries replaced (bytes) or left out (None)."""
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            if name not in entries:
                new.writestr(name, old.read(name))
        for name, data in entries.items():
            if data is not None:
                new.writestr(name, data)
    return target


def test_an_sb3_model_loads_with_its_weights_and_acts_as_trained(ppo_zip):
    path, model = ppo_zip
    loaded = checkpoints.load_ppo(path)
    for name, tensor in model.policy.state_dict().items():
        assert torch.equal(loaded.policy.state_dict()[name], tensor), name
    observations = np.random.default_rng(0).normal(size=(16, 4)).astype(np.float32)
    assert (
        loaded.predict(observations, deterministic=True)[0] == model.predict(observations, deterministic=True)[0]
    ).all()
    assert loaded.observation_space.shape == (4,) and loaded.action_space == gymnasium.spaces.Discrete(2)
    env_space = gymnasium.spaces.Box(-5, 5, (4,), np.float32)
    assert checkpoints.load_ppo(path, env_space, gymnasium.spaces.Discrete(2)).observation_space is env_space


def test_an_sb3_model_loads_on_the_cpu_where_a_gpu_is_present(ppo_zip, monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)  # SB3's device "auto" would pick the GPU
    assert checkpoints.load_ppo(ppo_zip[0]).device.type == "cpu"


def test_files_that_are_no_sb3_model_say_what_they_are(ppo_zip, tmp_path):
    path, _ = ppo_zip
    torch_file = zip_of(tmp_path / "mappo.pt", {"mappo/data.pkl": b"", "mappo/version": b"3"})
    cases = [
        (torch_file, f"{torch_file} is a torch.save file, not a Stable-Baselines3 model; {checkpoints._TORCH_HINT}"),
        (
            zip_of(tmp_path / "other.zip", {"x": b""}),
            f"{tmp_path / 'other.zip'}: not an SB3 checkpoint (no `data` entry in the zip)",
        ),
        (
            rewritten(path, tmp_path / "list.zip", data=b"[1]"),
            f"{tmp_path / 'list.zip'}: not an SB3 checkpoint (its `data` is not a JSON object)",
        ),
        (
            rewritten(path, tmp_path / "half.zip", **{"policy.optimizer.pth": None}),
            f"{tmp_path / 'half.zip'}: not an SB3 PPO checkpoint (no policy.optimizer.pth in the zip)",
        ),
    ]
    for file, message in cases:
        with pytest.raises(ValueError, match=exactly(message)):
            checkpoints.load_ppo(file)
    for file, problem in [
        (rewritten(path, tmp_path / "text.zip", data=b"{not json"), "JSONDecodeError"),
        (tmp_path / "noise.zip", "BadZipFile"),
    ]:
        if not file.exists():
            file.write_bytes(b"not a zip at all")
        with pytest.raises(ValueError, match=re.escape(f"{file}: not a readable SB3 checkpoint ({problem}: ")):
            checkpoints.load_ppo(file)


def test_weights_that_do_not_fit_the_described_networks_are_refused(ppo_zip, tmp_path):
    path, _ = ppo_zip
    buffer = io.BytesIO()
    torch.save({"mlp_extractor.policy_net.0.weight": torch.zeros(3, 3)}, buffer)
    broken = rewritten(path, tmp_path / "broken.zip", **{"policy.pth": buffer.getvalue()})
    with pytest.raises(ValueError, match=re.escape(f"{broken}: not a readable SB3 PPO checkpoint (")):
        checkpoints.load_ppo(broken)


def test_convert_mappo_names_the_file_it_wrote_or_why_it_could_not(tmp_path, monkeypatch, capsys):
    with pytest.raises(SystemExit) as failed:
        mappo_checkpoint.main(["convert-mappo", str(tmp_path / "old.pt"), str(tmp_path / "new.pt")])
    assert failed.value.code == 2
    assert capsys.readouterr().err == (
        f"python -m masp.algos.mappo.checkpoint: error: checkpoint {tmp_path / 'old.pt'} does not exist\n"
    )
    converted = []
    monkeypatch.setattr(mappo_checkpoint, "convert_legacy_checkpoint", lambda old, new: converted.append((old, new)))
    assert mappo_checkpoint.main(["convert-mappo", "old.pt", "new.pt"]) == 0
    assert converted == [("old.pt", "new.pt")] and capsys.readouterr().out == "wrote new.pt\n"
    with pytest.raises(SystemExit) as usage:
        mappo_checkpoint.main([])
    assert usage.value.code == 2 and "convert-mappo" in capsys.readouterr().err


# -- load_tensors' defaults and the rest of its messages ---------------------------------------------------


def test_weights_only_holds_even_when_the_environment_turns_torchs_default_off(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD", "1")  # torch then unpickles when not told otherwise
    path = tmp_path / "payload.pt"
    torch.save(Payload(), path)
    with pytest.raises(PickledObjectsError):
        load_tensors(path)
    assert capsys.readouterr().out == ""


def test_a_file_saved_on_a_gpu_loads_on_the_cpu(tmp_path, monkeypatch):
    path = tmp_path / "gpu.pt"
    monkeypatch.setattr(torch.serialization, "location_tag", lambda storage: "cuda:0")  # as a GPU's save tags it
    torch.save({"w": torch.ones(2)}, path)
    monkeypatch.undo()
    assert load_tensors(path)["w"].device.type == "cpu"


def test_a_checkpoint_of_an_unusual_pickle_protocol_warns_of_nothing(tmp_path):
    path = tmp_path / "protocol4.pt"
    torch.save({"w": torch.ones(1)}, path, pickle_protocol=4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(
            ValueError, match=exactly(f"{path}: corrupt or truncated (not a torch.save file torch.load can read)")
        ):
            load_tensors(path)


def test_load_tensors_names_the_kind_of_file_it_expected_by_default(tmp_path):
    with pytest.raises(ValueError, match=exactly(f"torch.save file {tmp_path / 'gone.pt'} does not exist")):
        load_tensors(tmp_path / "gone.pt")
    with pytest.raises(PickledObjectsError, match=exactly(
        "p0 is a plain pickle, not a torch.save file: it holds pickled objects, which masp will not load: "
        "unpickling them could run code"
    )):  # fmt: skip
        load_tensors(pickle.dumps([1, 2], protocol=0), name="p0")  # no global named: no list of names


def test_a_plain_pickle_names_three_of_its_globals(tmp_path):
    crowd = [collections.OrderedDict(), collections.Counter(), collections.defaultdict(int), collections.deque()]
    with pytest.raises(
        PickledObjectsError, match=re.escape(" (builtins.int, collections.Counter, collections.OrderedDict): ")
    ):
        load_tensors(pickle.dumps(crowd, protocol=4), name="crowd")


def test_a_truncated_file_says_what_torch_found(tmp_path):
    truncated = tmp_path / "half.pt"
    buffer = io.BytesIO()
    torch.save({"w": torch.ones(3)}, buffer)
    truncated.write_bytes(buffer.getvalue()[: len(buffer.getvalue()) // 2])
    with pytest.raises(ValueError) as refused:
        load_tensors(truncated)
    assert re.fullmatch(re.escape(f"{truncated}: corrupt or truncated (") + r"[A-Za-z]+Error: .+\)", str(refused.value))


def test_an_unreadable_file_says_why(tmp_path, monkeypatch):
    path = tmp_path / "model.pt"
    path.write_bytes(b"x")
    with pytest.raises(ValueError, match=exactly(f"model {tmp_path / 'gone.pt'} does not exist")):
        read_bytes(tmp_path / "gone.pt", "model")
    for error, why in [
        (PermissionError(13, "Permission denied"), "Permission denied"),
        (OSError("odd"), "OSError: odd"),
    ]:

        def fail(*args, error=error, **kwargs):
            raise error

        with monkeypatch.context() as patch:
            patch.setattr(type(path), "read_bytes", fail)
            with pytest.raises(ValueError, match=exactly(f"model {path} cannot be read ({why})")):
                read_bytes(path, "model")
        with monkeypatch.context() as patch:
            patch.setattr(checkpoints, "open", fail, raising=False)
            with pytest.raises(ValueError, match=exactly(f"model {path} cannot be read ({why})")):
                existing_file(path, "model")


def test_the_observation_space_names_the_file():
    with pytest.raises(
        ValueError,
        match=exactly(f"m.zip: observation space {DISCRETE} is not a Box (masp loads Box observations only)"),
    ):
        checkpoints._observation_space(discrete(), "m.zip", None)


def test_an_sb3_zip_is_refused_in_one_line_naming_it(ppo_zip, tmp_path, monkeypatch):
    path, _ = ppo_zip
    with pytest.raises(ValueError, match=exactly(f"checkpoint {tmp_path / 'gone.zip'} does not exist")):
        checkpoints.load_ppo(tmp_path / "gone.zip")
    bare = rewritten(path, tmp_path / "bare.zip", **{"policy.pth": None, "policy.optimizer.pth": None})
    with pytest.raises(
        ValueError, match=exactly(f"{bare}: not an SB3 PPO checkpoint (no policy.pth, policy.optimizer.pth in the zip)")
    ):
        checkpoints.load_ppo(bare)
    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    crafted = rewritten(path, tmp_path / "env.zip", data=json.dumps({**data, "env": {":serialized:": "x"}}).encode())
    with pytest.raises(
        ValueError, match="^" + re.escape(f"{crafted}: holds pickled entries masp does not rebuild (env)")
    ):
        checkpoints.load_ppo(crafted)
    with pytest.raises(ValueError, match=exactly(f"{path} was trained for 2 actions, but this env has 3")):
        checkpoints.load_ppo(path, None, gymnasium.spaces.Discrete(3))
    payload = rewritten(path, tmp_path / "payload.zip", **{"policy.pth": pickle.dumps(Payload(), protocol=2)})
    with pytest.raises(PickledObjectsError, match="^" + re.escape(f"{payload}:policy.pth ")):
        checkpoints.load_ppo(payload)
    bounded = checkpoints.check_zip_sizes
    monkeypatch.setattr(checkpoints, "check_zip_sizes", lambda archive, name: bounded(archive, name, 100, 10**9))
    with pytest.raises(ValueError, match="^" + re.escape(f"{path}: its entry ")):
        checkpoints.load_ppo(path)


def test_an_sb3_zip_missing_some_weights_is_refused(ppo_zip, tmp_path):
    path, model = ppo_zip
    buffer = io.BytesIO()
    torch.save(dict(list(model.policy.state_dict().items())[:2]), buffer)  # the first two tensors only
    partial = rewritten(path, tmp_path / "partial.zip", **{"policy.pth": buffer.getvalue()})
    with pytest.raises(ValueError) as refused:
        checkpoints.load_ppo(partial)
    assert str(refused.value).startswith(f"{partial}: not a readable SB3 PPO checkpoint (RuntimeError: ")


def test_a_zip_whose_directory_is_damaged_is_corrupt(tmp_path):
    buffer = io.BytesIO()
    torch.save({"w": torch.ones(3)}, buffer)
    data = bytearray(buffer.getvalue())
    start = data.rfind(b"PK\x01\x02")  # the last central directory header
    data[start : start + 4] = b"XX\x01\x02"
    with pytest.raises(
        ValueError, match=exactly("damaged: corrupt or truncated (BadZipFile: Bad magic number for central directory)")
    ):
        load_tensors(bytes(data), name="damaged")


def test_convert_mappos_help_and_usage(capsys):
    with pytest.raises(SystemExit) as usage:
        mappo_checkpoint.main([])
    assert usage.value.code == 2
    assert capsys.readouterr().err.endswith("error: the following arguments are required: command\n")
    with pytest.raises(SystemExit):
        mappo_checkpoint.main(["--help"])
    shown = capsys.readouterr().out
    assert (
        "\n    python -m masp.algos.mappo.checkpoint convert-mappo OLD.pt NEW.pt\n" in shown
    )  # the docstring, as laid out
    assert (
        "rewrite a MAPPO checkpoint of an older masp as one masp loads without unpickling (its numpy arrays are "
        "rebuilt; any other pickled object is refused unread)"
    ) in " ".join(shown.split())
