"""A sweep config: its sections checked as dataclasses, the trials it describes (each one's training config
built and checked before Ray starts), and the Tune search space.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from masp.core import validation
from masp.core.yaml_config import config_path, load_yaml
from masp.train import check_data

SEED_FIELDS = {"gail": "seed", "mappo": "mappo.seed", "ippo": "ippo.seed"}  # where `seeds:` go, per trainer
MODEL_METHODS = {"gail": "policy", "mappo": "mappo", "ippo": "ippo"}  # the evaluator's method for its model
LEARNED = "learned"  # the trained model's label in the evaluation
METRICS = ("mean_service", "mean_wait", "mean_in_vehicle", "end_time", "distance")
DISTRIBUTIONS = ("choice", "uniform", "loguniform", "randint")  # `search:` samplers, Tune's names

# fields that change where and how the trials run, not what they compute: a sweep may resume under new values
RUNTIME_FIELDS = ("storage_path", "name", "resources_per_trial", "max_concurrent_trials", "max_failures")


@dataclass
class EvaluationConfig:
    """How each trial's model is scored: ``episodes`` seeded ``seed``, ``seed + 1``, ... (``masp evaluate
    --episodes E --seed S``), beside the evaluator's other ``methods`` (planners) on the same episodes."""

    episodes: int = 100
    seed: int = 1_000_000  # apart from the training seeds
    methods: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        from masp.eval import MethodSpec

        validation.integer("evaluation.episodes", self.episodes, 1, validation.EPISODES)
        validation.seed("evaluation.seed", self.seed)
        if not isinstance(self.methods, list) or not all(isinstance(m, str) for m in self.methods):
            validation.fail("evaluation.methods", "a list of method names", self.methods)
        titles = [MethodSpec.parse(m).title for m in self.methods]
        if LEARNED in titles or len(set(titles)) != len(titles):
            validation.fail("evaluation.methods", f"distinct methods, none labelled {LEARNED!r}", self.methods)


@dataclass
class SweepConfig:
    """A sweep config file's fields (see the module's docstring); checked when made."""

    base: str | list[str] | None = None  # required; None only so that a missing one fails like a bad one
    grid: dict[str, list] = field(default_factory=dict)
    search: dict[str, dict] = field(default_factory=dict)
    num_samples: int = 1
    search_seed: int = 0  # the random search's own seed: the same config samples the same values
    seeds: list[int] = field(default_factory=lambda: [0])
    overrides: dict[str, Any] = field(default_factory=dict)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)
    metric: str = "mean_service"
    mode: str = "min"
    resources_per_trial: dict[str, float] = field(default_factory=lambda: {"cpu": 1})
    max_concurrent_trials: int | None = None  # None: as many as the resources allow
    max_failures: int = 0  # Tune's retries of a failed trial before it is reported as an error
    storage_path: str = "runs/sweeps"  # a local folder, shared storage, or a URI such as s3://bucket/sweeps
    name: str = ""  # the experiment's folder in storage_path; default: the sweep config's name

    def __post_init__(self) -> None:
        if isinstance(self.evaluation, dict):
            self.evaluation = validation.build_section(EvaluationConfig, self.evaluation, "evaluation")
        bases = self.base if isinstance(self.base, list) else [self.base]
        if not bases or not all(isinstance(b, str) and b for b in bases):
            validation.fail("base", "a training config's name or path, or a list of them", self.base)
        _check_grid(self.grid)
        _check_search(self.search)
        validation.mapping("overrides", self.overrides)
        if not (isinstance(self.seeds, list) and self.seeds):
            validation.fail("seeds", "a non-empty list of integers", self.seeds)
        for k, seed in enumerate(self.seeds):
            validation.seed(f"seeds.{k}", seed)
        swept = [*self.grid, *self.search]
        for name in (*swept, *self.overrides):
            if not isinstance(name, str) or not all(name.split(".")):
                validation.fail("grid, search and overrides fields", "dotted paths such as mappo.actor_lr", name)
        for section in ("grid", "search", "overrides"):
            for name, value in getattr(self, section).items():
                if name in SEED_FIELDS.values():  # seeds: [...] sets it in every trial
                    validation.fail(f"{section}.{name}", "left out: seeds: [...] sets the training seed", value)
        validation.integer("num_samples", self.num_samples, 1, validation.TRIALS)
        validation.seed("search_seed", self.search_seed)
        self._check_trial_count()
        validation.choice("mode", self.mode, ("min", "max"))
        validation.choice("metric", self.metric, trial_metrics(self.evaluation))
        _check_resources(self.resources_per_trial)
        validation.integer("max_concurrent_trials", self.max_concurrent_trials, 1, validation.WORKERS, optional=True)
        validation.integer("max_failures", self.max_failures, 0, validation.TRIALS)
        for name in ("storage_path", "name"):
            if not isinstance(getattr(self, name), str):
                validation.fail(name, "a string", getattr(self, name))

    def _check_trial_count(self) -> None:
        """The trials Tune runs, and the configs ``load_sweep`` checks first (every grid point with each
        searched field at both ends), are at most ``validation.TRIALS``: counted, not listed."""
        points = len(self.bases) * math.prod(len(values) for values in self.grid.values()) * len(self.seeds)
        checked = points * math.prod(len(_ends(spec)) for spec in self.search.values())
        for count, what in ((points * self.num_samples, "trials"), (checked, "configs to check")):
            if count > validation.TRIALS.value:
                raise ValueError(
                    f"base, grid, search, seeds and num_samples make {count} {what}, more than "
                    f"{validation.TRIALS.value} (masp's limit on {validation.TRIALS.counts})"
                )

    @property
    def bases(self) -> list[str]:
        return self.base if isinstance(self.base, list) else [self.base]

    @property
    def fields(self) -> list[str]:
        """The swept fields, in the order results list them; ``seed`` is the trainer's seed field."""
        return [*(["base"] if len(self.bases) > 1 else []), *self.grid, *self.search, "seed"]


def trial_metrics(evaluation: EvaluationConfig) -> list[str]:
    """What a trial reports: its model's (``mean_service``, ...), then each other method's (``dispatch.end_time``)."""
    from masp.eval import MethodSpec

    names = [*METRICS, "served_rate"]
    return [*names, *(f"{MethodSpec.parse(m).title}.{name}" for m in evaluation.methods for name in names)]


def _check_grid(grid: Any) -> None:
    validation.mapping("grid", grid)
    for name, values in grid.items():
        if not (isinstance(values, list) and values):
            validation.fail(f"grid.{name}", "a non-empty list of values", values)


def _check_search(search: Any) -> None:
    validation.mapping("search", search)
    for name, spec in search.items():
        where = f"search.{name}"
        if not (isinstance(spec, dict) and len(spec) == 1 and next(iter(spec)) in DISTRIBUTIONS):
            validation.fail(where, f"one of {{{', '.join(f'{d}: ...' for d in DISTRIBUTIONS)}}}", spec)
        kind, args = next(iter(spec.items()))
        if kind == "choice":
            if not (isinstance(args, list) and args):
                validation.fail(f"{where}.choice", "a non-empty list of values", args)
            continue
        is_bound = validation.is_int if kind == "randint" else validation.is_number
        if not (isinstance(args, list) and len(args) == 2 and all(map(is_bound, args)) and args[0] < args[1]):
            what = "integers" if kind == "randint" else "numbers"
            validation.fail(f"{where}.{kind}", f"[low, high]: two {what}, low < high", args)
        if kind == "loguniform" and args[0] <= 0:
            validation.fail(f"{where}.loguniform", "[low, high] with low > 0", args)


def _check_resources(resources: Any) -> None:
    validation.mapping("resources_per_trial", resources)
    for name, amount in resources.items():
        validation.number(f"resources_per_trial.{name}", amount, 0)
    validation.number("resources_per_trial.cpu", resources.get("cpu"), 0, open_low=True)


def set_field(data: dict, dotted: str, value: Any) -> None:
    """``data`` with ``a.b.c`` set to ``value`` (missing mappings on the way are made)."""
    *sections, key = dotted.split(".")
    for section in sections:
        if not isinstance(data.get(section), dict):
            data[section] = {}
        data = data[section]
    data[key] = value


@dataclass
class SweepPlan:
    """What every trial needs, read once on the driver: the base configs' contents (trials may run on other
    machines, where the config files are not), the fixed overrides and the evaluation."""

    bases: dict[str, dict]
    overrides: dict[str, Any]
    evaluation: EvaluationConfig

    def trial_config(self, params: dict) -> dict:
        """The training config of the trial with swept values ``params`` (``base``, ``seed``, fields)."""
        base = params.get("base", next(iter(self.bases)))
        data = json.loads(json.dumps(self.bases[base]))  # a deep copy of plain YAML data
        for name, value in {**self.overrides, **params}.items():
            if name not in ("base", "seed"):
                set_field(data, name, _plain(value))
        trainer = data.get("trainer", "gail")
        validation.choice("trainer", trainer, SEED_FIELDS)  # the trainers a trial runs in its own process
        set_field(data, SEED_FIELDS[trainer], params["seed"])
        return data


def _plain(value: Any) -> Any:
    """Tune's samplers give numpy scalars; configs hold Python values."""
    return value.item() if hasattr(value, "item") else value


def load_sweep(path: str | Path) -> tuple[SweepConfig, SweepPlan]:
    """Read and check a sweep config, and build and check every trial's training config, before any Ray work."""
    path = config_path(path)
    data = load_yaml(path)
    try:
        sweep = validation.build_section(SweepConfig, data, "sweep")
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    sweep.name = sweep.name or path.stem
    plan = SweepPlan(
        {name: load_yaml(_base_path(path, name)) for name in sweep.bases}, sweep.overrides, sweep.evaluation
    )
    for params in _trials_to_check(sweep):
        where = f"{path} (trial {', '.join(f'{k}={v}' for k, v in params.items())})"
        try:
            data = plan.trial_config(params)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
        check_data(data, where)  # also requires the trainer's extra
        _check_methods(sweep.evaluation, data.get("env", {}), where)
    return sweep, plan


def _check_methods(evaluation: EvaluationConfig, env_kwargs: dict, where: str) -> None:
    """The evaluation's planners can run in this trial's env (an offline solver's extra, its fleet size)."""
    from masp.eval import MethodSpec, episodes_from_seeds
    from masp.eval.runner import check_method

    for method in evaluation.methods:
        try:
            check_method(MethodSpec.parse(method), env_kwargs, episodes_from_seeds(1, evaluation.seed)[0])
        except ValueError as exc:
            raise ValueError(f"{where}: evaluation.methods: {exc}") from None


def _base_path(sweep_path: Path, base: str) -> Path:
    """A base config beside the sweep file, else a shipped config of that name (``mappo_n2``)."""
    beside = sweep_path.parent / base
    return beside if beside.is_file() else config_path(base)


def _trials_to_check(sweep: SweepConfig) -> list[dict]:
    """Every combination of the grid with each searched field at the ends of its range (or each choice)."""

    values = {
        **({"base": sweep.bases} if len(sweep.bases) > 1 else {}),
        **sweep.grid,
        **{name: _ends(spec) for name, spec in sweep.search.items()},
        "seed": sweep.seeds,
    }
    return [dict(zip(values, combination)) for combination in itertools.product(*values.values())]


def _ends(spec: dict) -> list:
    """A searched field's values checked before the sweep: each choice, or both ends of its range."""
    kind, args = next(iter(spec.items()))
    return list(args) if kind != "randint" else [args[0], args[1] - 1]  # randint's high is exclusive


def param_space(sweep: SweepConfig) -> dict:
    """Tune's search space: grid fields (and ``base``, ``seed``) as ``grid_search``, the rest sampled."""
    from ray import tune

    space = {"base": tune.grid_search(sweep.bases)} if len(sweep.bases) > 1 else {}
    space.update({name: tune.grid_search(values) for name, values in sweep.grid.items()})
    for name, spec in sweep.search.items():
        kind, args = next(iter(spec.items()))
        space[name] = tune.choice(args) if kind == "choice" else getattr(tune, kind)(*args)
    space["seed"] = tune.grid_search(sweep.seeds)
    return space
