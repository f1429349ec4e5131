"""Every config reports a bad value in one shape, ``<section>.<field> must be <what>, got <value>``, on
one line (masp.core.validation): the env's, GAIL's sections, MAPPO's, IPPO's, the fleet pretraining's and
the DARP solver's."""

import json
import re

import numpy as np
import pytest

from masp.algos.darp.problem import DarpSolverConfig
from masp.algos.gail.config import TrainConfig
from masp.algos.ippo import IPPOConfig
from masp.algos.mappo import MAPPOConfig
from masp.algos.mappo.fleet import FleetPretrainConfig
from masp.algos.rllib.config import RLlibConfig
from masp.core import validation
from masp.envs import shuttle_v0

GAIL = {"expert": {"policy": "nearest"}, "stages": [{"algo": "ppo", "timesteps": 10}]}


@pytest.mark.parametrize(
    "make, where, what, got",
    [
        (lambda: shuttle_v0.parallel_env(capacity=0), "env.capacity", "an integer >= 1", "0"),
        (lambda: TrainConfig.from_dict({**GAIL, "n_envs": 0}), "n_envs", "an integer >= 1", "0"),
        (
            lambda: TrainConfig.from_dict({**GAIL, "stages": [{"algo": "ppo", "timesteps": 10, "gamma": 0}]}),
            "stages.0.gamma",
            "a finite number in (0, 1]",
            "0",
        ),
        (
            lambda: TrainConfig.from_dict({**GAIL, "policy": {"net_arch": [64.0]}}),
            "policy.net_arch",
            "a non-empty list of integers >= 1",
            "[64.0]",
        ),
        (lambda: MAPPOConfig(actor_lr=-1), "mappo.actor_lr", "a finite number > 0", "-1"),
        (lambda: IPPOConfig(n_envs=0), "ippo.n_envs", "an integer >= 1", "0"),
        (lambda: FleetPretrainConfig(noise=1.0), "pretrain.noise", "a finite number in [0, 1)", "1.0"),
        (lambda: DarpSolverConfig(scale=0.5), "darp.scale", "an integer >= 1", "0.5"),
    ],
)
def test_every_config_reports_a_bad_value_in_one_shape(make, where, what, got):
    with pytest.raises(ValueError) as error:
        make()
    message = str(error.value)
    assert "\n" not in message
    assert re.search(rf"(^|: ){re.escape(where)} must be {re.escape(what)}, got {re.escape(got)}$", message), message


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: shuttle_v0.parallel_env(colour="red"), "unknown shuttle env option(s): colour"),
        (lambda: TrainConfig.from_dict({**GAIL, "gail": {"horizn": 5}}), "config: unknown gail option(s): horizn"),
        (
            lambda: validation.build_section(MAPPOConfig, {"lr": 1, "actor_lr": 1e-3}, "mappo"),
            "unknown mappo option(s): lr",
        ),
    ],
)
def test_an_unknown_key_is_named_in_one_shape(make, message):
    with pytest.raises(ValueError) as error:
        make()
    assert str(error.value) == message


def test_the_checks():
    validation.integer("s.n", 3, 1, 3)
    validation.number("s.x", 1, 0, 1)
    validation.integer("s.n", None, 1, optional=True)
    for check, args, text in [
        (validation.integer, ("s.n", True, 0), "s.n must be an integer >= 0, got True"),
        (validation.integer, ("s.n", 4, 1, 3), "s.n must be an integer in [1, 3], got 4"),
        (validation.number, ("s.x", float("inf"), 0), "s.x must be a finite number >= 0, got inf"),
        (validation.number, ("s.x", "1", 0), "s.x must be a finite number >= 0, got '1'"),
        (validation.choice, ("s.c", "c", ("a", "b")), "s.c must be one of 'a', 'b', got 'c'"),
        (validation.flag, ("s.f", 1), "s.f must be True or False, got 1"),
        (validation.widths, ("s.w", []), "s.w must be a non-empty list of integers >= 1, got []"),
        (validation.mapping, ("s", [1]), "s must be a mapping of options, got [1]"),
    ]:
        with pytest.raises(ValueError) as error:
            check(*args)
        assert str(error.value) == text


def gail(**changes):
    return lambda: TrainConfig.from_dict({**GAIL, **changes})


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: MAPPOConfig(n_envs=10**7), "mappo.n_envs must be an integer in [1, 1024] (masp's limit on env copies"),
        (lambda: MAPPOConfig(n_steps=10**9), "mappo.n_steps must be an integer in [1, 1000000] (masp's limit on"),
        (lambda: MAPPOConfig(total_timesteps=10**12), "mappo.total_timesteps must be an integer in [1, 100000000000]"),
        (lambda: MAPPOConfig(n_epochs=10**6), "mappo.n_epochs must be an integer in [1, 10000] (masp's limit on"),
        (lambda: MAPPOConfig(n_minibatches=10**9), "mappo.n_minibatches must be an integer in [1, 10000000]"),
        (lambda: MAPPOConfig(n_workers=10**5), "mappo.n_workers must be None or an integer in [1, 1024]"),
        (lambda: MAPPOConfig(hidden_sizes=[10**9]), "mappo.hidden_sizes must be at most 64 layers of at most 16384"),
        (
            lambda: MAPPOConfig(hidden_sizes=[16384, 16384]),
            "mappo.hidden_sizes=(16384, 16384): the network's weights, gradients and Adam's two moments (float32) "
            "would take about 4 GiB, more than masp's limit of 2 GiB",
        ),
        (lambda: MAPPOConfig(seed=2**32), "mappo.seed must be an integer in [0, 4294967295] (masp's limit on seeds"),
        (gail(n_envs=10**7), "config: n_envs must be an integer in [1, 1024] (masp's limit on env copies"),
        (gail(policy={"net_arch": [10**9]}), "policy.net_arch must be at most 64 layers of at most 16384 units"),
        (gail(gail={"reward_hidden_sizes": [1] * 65}), "gail.reward_hidden_sizes must be at most 64 layers"),
        (gail(stages=[{"algo": "ppo", "timesteps": 10**12}]), "stages.0.timesteps must be an integer in [1, 10"),
        (gail(stages=[{"algo": "ppo", "timesteps": 9, "batch_size": 10**9}]), "stages.0.batch_size must be an"),
        (
            gail(expert={"policy": "nearest", "n_episodes": 10**8}),
            "expert.n_episodes must be an integer in [1, 1000000]",
        ),
        (gail(eval={"n_episodes": 10**8}), "eval.n_episodes must be an integer in [0, 1000000]"),
        (gail(gail={"horizon": 10**9}), "gail.horizon must be None or an integer in [1, 1000000]"),
        (
            gail(n_envs=1024, stages=[{"algo": "ppo", "timesteps": 9, "n_steps": 10**6}]),
            "stages.0.n_steps=1000000, n_envs=1024: SB3's rollout buffer would take about 137 GiB",
        ),
        (lambda: IPPOConfig(hidden_sizes=[10**9]), "ippo.hidden_sizes must be at most 64 layers"),
        (lambda: IPPOConfig(batch_size=10**9), "ippo.batch_size must be an integer in [1, 10000000]"),
        (
            lambda: IPPOConfig(env={"task": "fleet_n16"}, n_envs=1024, n_steps=10**4),
            "ippo.n_steps=10000, ippo.n_envs=1024, env.n_shuttles=16: SB3's rollout buffer would take about",
        ),
        (lambda: FleetPretrainConfig(n_episodes=10**8), "pretrain.n_episodes must be an integer in [1, 1000000]"),
        (lambda: FleetPretrainConfig(workers=10**5), "pretrain.workers must be an integer in [1, 1024]"),
        (lambda: FleetPretrainConfig(dagger_rounds=10**6), "pretrain.dagger_rounds must be an integer in [0, 10000]"),
        (lambda: RLlibConfig(num_env_runners=10**6), "rllib.num_env_runners must be an integer in [0, 1024]"),
        (lambda: RLlibConfig(train_batch_size=10**9), "rllib.train_batch_size must be an integer in [1, 10000000]"),
        (lambda: RLlibConfig(num_cpus=10**6), "rllib.num_cpus must be None or an integer in [1, 4096]"),
    ],
)
def test_every_size_a_config_sets_is_bounded_by_name_and_why(make, message):
    with pytest.raises(ValueError) as error:
        make()
    assert message in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize(
    "make, where",
    [
        (lambda: MAPPOConfig(seed=-1), "mappo.seed"),  # copy i resets its env with seed + i
        (gail(seed=-1), "seed"),
        (gail(expert={"policy": "nearest", "seed": -1}), "expert.seed"),
        (gail(eval={"seed": -1}), "eval.seed"),
        (lambda: IPPOConfig(seed=-1), "ippo.seed"),
        (lambda: FleetPretrainConfig(seed=-1), "pretrain.seed"),
    ],
)
def test_a_negative_seed_is_refused_by_name(make, where):
    with pytest.raises(ValueError) as error:
        make()
    assert re.search(rf"(^|: ){re.escape(where)} must be an integer >= 0, got -1$", str(error.value)), error.value


def test_numpy_numbers_are_taken_wherever_python_ones_are_and_kept_as_python_ones():
    configs = [
        (MAPPOConfig(n_envs=np.int64(2), seed=np.int64(3), actor_lr=np.float32(0.5)), ("n_envs", "seed", "actor_lr")),
        (MAPPOConfig(hidden_sizes=[np.int64(32), 32]), ("hidden_sizes",)),
        (IPPOConfig(n_envs=np.int64(2), seed=np.uint32(5), hidden_sizes=(np.int64(8),)), ("n_envs", "seed")),
        (FleetPretrainConfig(n_episodes=np.int64(3), noise=np.float64(0.1)), ("n_episodes", "noise")),
        (RLlibConfig(seed=np.int64(1), lr=np.float32(0.25)), ("seed", "lr")),
    ]
    for config, names in configs:
        for name in names:
            value = getattr(config, name)
            assert all(type(v) in (int, float) for v in (value if isinstance(value, tuple) else [value])), (name, value)
    train = TrainConfig.from_dict(
        {**GAIL, "n_envs": np.int64(2), "seed": np.int64(4), "env": {"capacity": np.int64(3)}}
    )
    assert type(train.n_envs) is int and type(train.seed) is int and type(train.env["capacity"]) is int
    json.dumps(train.as_dict(for_json=True))  # what a run writes beside its model


def test_plain_turns_numpy_scalars_into_python_ones_inside_containers():
    value = validation.plain({"a": [np.int64(1), (np.float32(0.5), "x")], np.int64(2): None, "b": True})
    assert value == {"a": [1, (0.5, "x")], 2: None, "b": True}
    assert [type(v) for v in (value["a"][0], value["a"][1][0])] == [int, float]


def test_a_file_too_big_to_read_whole_is_refused_by_its_size(tmp_path):
    path = tmp_path / "scenario.json"
    with path.open("wb") as file:
        file.truncate(validation.FILE_BYTES.value + 1)  # sparse: no disk used
    with pytest.raises(ValueError) as error:
        validation.read_json(path, "scenario file")
    assert str(error.value) == (
        f"scenario file {path} holds 67108865 bytes, more than masp's limit of 67108864 on a file read whole"
    )
    with pytest.raises(ValueError, match="is a folder, not a file"):
        validation.read_json(tmp_path, "scenario file")
    with pytest.raises(ValueError, match="/dev/zero is not a regular file"):  # it would never end
        validation.read_json("/dev/zero", "scenario file")
