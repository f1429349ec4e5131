"""A GAIL -> PPO run's config: its sections as dataclasses, each checked at construction (``TrainConfig`` is
the whole document, ``configs/paper.yaml`` its Table 1 instance), and the names of its stages' files.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Collection, Mapping
from dataclasses import InitVar, dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

from masp.algos.sb3.ppo_settings import PPOSettings, check_rollout_memory
from masp.core import validation
from masp.core.yaml_config import load_yaml
from masp.envs.shuttle.config import MAX_STEPS, build_config
from masp.envs.shuttle.observation import observation_size


def _integer(
    minimum: int | None = None, limit: validation.Limit | None = None, optional: bool = False
) -> Callable[[str, Any], Any]:
    def check(where: str, value: Any) -> Any:
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        validation.integer(where, value, minimum, limit, optional=optional)
        return None if value is None else int(value)  # a numpy integer kept as a Python one

    return check


_seed = _integer(0, validation.SEED)  # SB3 seeds numpy's legacy generator, which takes 32 bits


def _real(low: float | None = None, high: float | None = None, **bounds: bool) -> Callable[[str, Any], float]:
    def check(where: str, value: Any) -> float:
        validation.number(where, value, low, high, **bounds)
        return float(value)

    return check


def _one_of(*choices: str) -> Callable[[str, Any], str]:
    def check(where: str, value: Any) -> str:
        validation.choice(where, value, choices)
        return value

    return check


def _flag(where: str, value: Any) -> bool:
    validation.flag(where, value)
    return value


def _widths(where: str, value: Any) -> list[int]:  # a hidden layer's width is an integer >= 1, not 64.0 or "64"
    validation.widths(where, value)
    return list(value)


@dataclass
class _Section:
    """A config section: ``_CHECKS`` maps each field to its check, which returns the value to keep.
    ``section`` names the section in error messages (``stages.0``); it is not a field."""

    _CHECKS: ClassVar[dict[str, Callable[[str, Any], Any]]] = {}
    section: InitVar[str] = field(default="", kw_only=True)

    def __post_init__(self, section: str) -> None:
        for name, check in self._CHECKS.items():
            setattr(self, name, check(f"{section}.{name}" if section else name, getattr(self, name)))

    def as_dict(self, for_json: bool = False, exclude: Collection[str] = ()) -> dict:
        """The fields as a dict, sections nested (``for_json``: paths as strings, tuples as lists)."""
        return {f.name: _dump(getattr(self, f.name), for_json) for f in fields(self) if f.name not in exclude}


def _dump(value: Any, for_json: bool) -> Any:
    if isinstance(value, _Section):
        return value.as_dict(for_json)
    if isinstance(value, dict):
        return {key: _dump(item, for_json) for key, item in value.items()}
    if isinstance(value, list) or (for_json and isinstance(value, tuple)):
        return [_dump(item, for_json) for item in value]
    return str(value) if for_json and isinstance(value, Path) else value


_UNSET: Any = type("Unset", (), {"__repr__": lambda self: "<unset>"})()  # a stage's timesteps not given


@dataclass
class StageConfig(PPOSettings, _Section):
    """One training stage: its PPO fields (``PPOSettings``) and its own. Defaults are SB3's PPO defaults;
    configs set theirs in ``stage_defaults``.

    ``bc`` (behaviour cloning on the demonstrations) uses ``n_epochs``, ``batch_size``,
    ``learning_rate`` and ``gamma`` (the critic's return targets) and ignores ``timesteps``.
    ``dagger`` runs ``dagger_rounds`` rounds of: play ``dagger_episodes`` episodes with the current
    policy, label every visited state with the expert planner's action, add them to the data, clone
    again (as ``bc``). It needs ``expert`` (a planner to ask) and ignores ``timesteps``.
    """

    algo: str = field(kw_only=True)  # "bc", "dagger", "gail" or "ppo"
    timesteps: int = _UNSET  # rounded up to whole rollouts of n_steps * n_envs; 1 for bc and dagger
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    dagger_rounds: int = 4
    dagger_episodes: int = 200
    section: InitVar[str] = field(default="stage", kw_only=True)

    _CHECKS: ClassVar = {
        "algo": _one_of("bc", "dagger", "gail", "ppo"),
        "timesteps": _integer(1, validation.TIMESTEPS),
        "learning_rate": _real(0, open_low=True),
        "n_steps": _integer(2, validation.ROLLOUT_STEPS),
        "batch_size": _integer(2, validation.BATCH),
        "n_epochs": _integer(1, validation.EPOCHS),
        "gamma": _real(0, 1, open_low=True),
        "gae_lambda": _real(0, 1),
        "clip_range": _real(0, open_low=True),
        "ent_coef": _real(0),
        "vf_coef": _real(0),
        "max_grad_norm": _real(0, open_low=True),
        "dagger_rounds": _integer(1, validation.ROUNDS),
        "dagger_episodes": _integer(1, validation.EPISODES),
    }

    def __post_init__(self, section: str) -> None:
        if self.timesteps is _UNSET:
            if self.algo in ("gail", "ppo"):
                raise ValueError(f"{section}: a {self.algo} stage needs `timesteps`")
            self.timesteps = 1
        super().__post_init__(section)


@dataclass
class ExpertConfig(_Section):
    """Record the demonstrations from a planner: ``n_episodes`` seeded ``seed``, ``seed + 1``, ..."""

    policy: str  # "guided", "nearest", "wait_aware", "dispatch", "reinsert" or "rolling_exact"
    n_episodes: int = 125
    noise: float = 0.0  # DART: executed actions randomised with this probability
    seed: int = 10_000  # apart from training (config.seed) and evaluation seeds
    section: InitVar[str] = field(default="expert", kw_only=True)

    _CHECKS: ClassVar = {
        "policy": _one_of("guided", "nearest", "wait_aware", "dispatch", "reinsert", "rolling_exact"),
        "n_episodes": _integer(1, validation.EPISODES),
        "noise": _real(0, 1, open_high=True),
        "seed": _seed,
    }


@dataclass
class GailConfig(_Section):
    demo_batch_size: int = 512  # expert samples per discriminator batch (as many generator ones)
    n_disc_updates_per_round: int = 2
    disc_learning_rate: float = 1e-4  # the published script's value
    reward_hidden_sizes: list[int] = field(default_factory=lambda: [32, 32])  # imitation's BasicRewardNet default
    normalize_input: bool = True  # RunningNorm on the discriminator input, as published
    fixed_horizon: bool = False  # see the package docstring (masp.algos.gail)
    horizon: int | None = None  # fixed-horizon episode length; None: the env's max_cycles
    section: InitVar[str] = field(default="gail", kw_only=True)

    _CHECKS: ClassVar = {
        "demo_batch_size": _integer(1, validation.BATCH),
        "n_disc_updates_per_round": _integer(1, validation.EPOCHS),
        "disc_learning_rate": _real(0, open_low=True),
        "reward_hidden_sizes": _widths,
        "normalize_input": _flag,
        "fixed_horizon": _flag,
        "horizon": _integer(1, MAX_STEPS, optional=True),
    }


@dataclass
class PolicyConfig(_Section):
    net_arch: list[int] = field(default_factory=lambda: [64, 64])  # separate actor and critic MLPs (SB3 MlpPolicy)
    activation: str = "tanh"  # or "relu"
    section: InitVar[str] = field(default="policy", kw_only=True)

    _CHECKS: ClassVar = {"net_arch": _widths, "activation": _one_of("tanh", "relu")}


@dataclass
class EvalConfig(_Section):
    n_episodes: int = 100  # 0 skips the evaluation
    seed: int = 1_000_000
    deterministic: bool = True
    section: InitVar[str] = field(default="eval", kw_only=True)

    _CHECKS: ClassVar = {"n_episodes": _integer(0, validation.EPISODES), "seed": _seed, "deterministic": _flag}


def _subsection(cls: type[_Section], value: Any, section: str, optional: bool = False) -> Any:
    """``value`` as the section ``cls``: built from a mapping (unknown keys refused), kept if it is one."""
    if isinstance(value, cls) or (optional and value is None):
        return value
    if not isinstance(value, Mapping):
        validation.fail(section, f"{'None or ' if optional else ''}a mapping of options", value)
    return validation.build_section(cls, value, section, section=section)


@dataclass
class TrainConfig(_Section):
    env: dict[str, Any] = field(default_factory=dict)  # ShuttleGymEnv keyword arguments
    seed: int = 0
    n_envs: int = 8
    expert: ExpertConfig | None = None
    demonstrations: Path | None = None  # a save_demonstrations file instead of recording an expert
    stage_defaults: dict[str, Any] = field(default_factory=dict)  # merged into every stage before its checks
    stages: list[StageConfig] = field(default_factory=list)  # at least one
    gail: GailConfig = field(default_factory=GailConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    # Intra-op threads for torch. The networks are tiny, so extra threads only add synchronisation:
    # with 2 threads on a busy 2-core machine one softmax on a 4x3 tensor took 1.8 ms instead of 11 us.
    torch_threads: int = 1

    _CHECKS: ClassVar = {
        "seed": _seed,
        "n_envs": _integer(1, validation.ENV_COPIES),
        "torch_threads": _integer(1, validation.THREADS),
    }

    def __post_init__(self, section: str) -> None:
        super().__post_init__(section)
        self._build_sections()
        env = build_config(**self.env)  # its errors name the env option (``env.capacity ...``)
        for k, stage in enumerate(self.stages):
            if stage.algo in ("gail", "ppo"):
                check_rollout_memory(
                    stage.n_steps * self.n_envs,
                    observation_size(env),
                    {f"stages.{k}.n_steps": stage.n_steps, "n_envs": self.n_envs},
                )
        if any(s.algo in ("bc", "gail") for s in self.stages) and (self.expert is None) == (
            self.demonstrations is None
        ):
            raise ValueError(
                "a BC or GAIL stage needs exactly one of `expert` (record a planner) or `demonstrations` (a file)"
            )
        if any(s.algo == "dagger" for s in self.stages) and self.expert is None:
            raise ValueError("a DAgger stage needs `expert`: the planner that labels the visited states")

    def _build_sections(self) -> None:
        """The nested sections from their mappings; ``stage_defaults`` merged under every stage's own keys."""
        validation.mapping("env", self.env)
        validation.mapping("stage_defaults", self.stage_defaults)
        self.env, self.stage_defaults = validation.plain(dict(self.env)), dict(self.stage_defaults)
        if not (isinstance(self.demonstrations, str | Path) or self.demonstrations is None):
            validation.fail("demonstrations", "None or a file path", self.demonstrations)
        self.demonstrations = None if self.demonstrations is None else Path(self.demonstrations)
        if not (isinstance(self.stages, list) and self.stages):
            validation.fail("stages", "a non-empty list of stages", self.stages)
        self.stages = [
            _subsection(StageConfig, {**self.stage_defaults, **s} if isinstance(s, Mapping) else s, f"stages.{k}")
            for k, s in enumerate(self.stages)
        ]
        self.expert = _subsection(ExpertConfig, self.expert, "expert", optional=True)
        self.gail = _subsection(GailConfig, self.gail, "gail")
        self.policy = _subsection(PolicyConfig, self.policy, "policy")
        self.eval = _subsection(EvalConfig, self.eval, "eval")

    @classmethod
    def from_dict(cls, data: dict, source: str = "config") -> TrainConfig:
        try:
            return validation.build_section(cls, data, "config")
        except (ValueError, TypeError) as exc:
            raise ValueError(f"{source}: {exc}") from None

    @classmethod
    def from_yaml(cls, path: str | Path) -> TrainConfig:
        return cls.from_dict(load_yaml(path), str(path))

    def horizon(self) -> int:
        return self.gail.horizon or build_config(**self.env).max_cycles


STAGE_FILE = re.compile(r"stage_(\d+)_(bc|dagger|gail|ppo)\.zip$")


def stage_name(index: int, stage: StageConfig) -> str:
    return f"stage_{index}_{stage.algo}"


def config_dump(config: TrainConfig) -> dict:
    return config.as_dict(for_json=True, exclude={"stage_defaults"})
