"""Every config reports a bad value in one shape, ``<section>.<field> must be <what>, got <value>``, on
one line (masp.validation): the env's, GAIL's sections, MAPPO's, IPPO's, the fleet pretraining's and
the DARP solver's."""

import re

import pytest

from masp import validation
from masp.algos.darp.solver import DarpSolverConfig
from masp.algos.fleet import FleetPretrainConfig
from masp.algos.gail import TrainConfig
from masp.algos.ippo import IPPOConfig
from masp.algos.mappo import MAPPOConfig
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
