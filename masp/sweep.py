"""``masp sweep --config X.yaml``: one training config run over a grid or a random search, on Ray Tune.

A sweep config names a base training config (or several: ``base`` as a list sweeps over them) and the
fields to vary, as dotted paths into it (``env.poisson_rate``, ``mappo.actor_lr``, ``trainer``)::

    base: mappo_n2
    overrides: {pretrain: null, mappo.total_timesteps: 500}   # every trial
    grid: {mappo.actor_lr: [1.0e-4, 1.0e-3]}                  # every combination
    search: {mappo.ent_coef: {loguniform: [1.0e-4, 1.0e-2]}}  # sampled, num_samples times
    seeds: [0, 1]                                             # the trainer's seed field, swept too
    evaluation: {episodes: 100, seed: 1000000, methods: [dispatch]}

Each trial trains one config (``masp.train.train_from_yaml``) and scores the model with masp's evaluator
(``masp.eval.evaluate`` and ``write_report``, as ``masp evaluate`` does) on seeded episodes, then reports the
metrics with its run folder as a Tune checkpoint. Tune does the rest: scheduling trials on the cluster's
resources, retrying failures, copying checkpoints to ``storage_path``, and resuming an interrupted sweep
(``Tuner.restore``) without redoing a finished trial. The gathered results are written by
``masp.sweep_results``.

Every trial's config is built and checked before Ray starts, so a bad field fails in a second.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from masp.core import strict_json, validation
from masp.core.extras import require
from masp.core.outputs import check_replaceable, mark_output, replacing_folder
from masp.core.yaml_config import config_path, load_yaml
from masp.train import check_data, train_from_yaml

SEED_FIELDS = {"gail": "seed", "mappo": "mappo.seed", "ippo": "ippo.seed"}  # where `seeds:` go, per trainer
MODEL_METHODS = {"gail": "policy", "mappo": "mappo", "ippo": "ippo"}  # the evaluator's method for its model
LEARNED = "learned"  # the trained model's label in the evaluation
METRICS = ("mean_service", "mean_wait", "mean_in_vehicle", "end_time", "distance")
DISTRIBUTIONS = ("choice", "uniform", "loguniform", "randint")  # `search:` samplers, Tune's names
# fields that change where and how the trials run, not what they compute: a sweep may resume under new values
RUNTIME_FIELDS = ("storage_path", "name", "resources_per_trial", "max_concurrent_trials", "max_failures")
SWEEP_FILE = "masp_sweep.json"  # in the experiment folder: what it is a sweep of, to refuse resuming another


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


def run_trial(params: dict, plan: SweepPlan) -> None:
    """One trial, in a Tune worker: train, evaluate, report the numbers with the run folder as checkpoint."""
    from ray import tune

    saved = tune.get_checkpoint()
    if saved is not None:  # restored after its final report: report those numbers again, train nothing
        with saved.as_directory() as folder:
            metrics = json.loads((Path(folder) / "metrics.json").read_text())
            tune.report({name: math.nan if value is None else value for name, value in metrics.items()})  # JSON null
        return
    data = plan.trial_config(params)
    with tempfile.TemporaryDirectory(prefix="masp_trial_") as folder:
        run_dir = Path(folder)
        mark_output(run_dir, "masp sweep")  # masp's own run folder, which train_from_yaml then writes into
        config = run_dir / "config.yaml"  # the trial's whole config: `masp train --config` it to rerun it alone
        config.write_text(_yaml(data))
        started = time.time()
        final = train_from_yaml(config, run_dir, progress=False)
        trained = time.time()
        metrics = evaluate_model(data, final, plan.evaluation, run_dir / "evaluation")
        metrics.update(
            training_started=started, train_seconds=trained - started, evaluate_seconds=time.time() - trained
        )
        (run_dir / "metrics.json").write_text(strict_json.dumps(metrics, indent=2))
        tune.report(metrics, checkpoint=tune.Checkpoint.from_directory(run_dir))


def _yaml(data: dict) -> str:
    import yaml

    return yaml.safe_dump(data, sort_keys=False)


def evaluate_model(data: dict, model: Path, evaluation: EvaluationConfig, out: Path) -> dict:
    """Score ``model`` as ``masp evaluate --env-config <config> --methods learned=<method>:<model>,<methods>
    --episodes E --seed S`` does, writing its report into ``out``; the trial's metrics from its summary."""
    from masp.eval import MethodSpec, episodes_from_seeds, evaluate, write_report

    method = f"{LEARNED}={MODEL_METHODS[data.get('trainer', 'gail')]}:{model}"
    methods = [method, *evaluation.methods]
    env_kwargs = data.get("env", {})
    episodes = episodes_from_seeds(evaluation.episodes, evaluation.seed)
    rows = evaluate(methods, env_kwargs, episodes, progress=False)
    summary = write_report(rows, out, meta={"env": env_kwargs, "methods": methods, "base_seed": evaluation.seed})
    metrics = {}
    for spec in map(MethodSpec.parse, methods):
        entry = summary["methods"][spec.title]
        prefix = "" if spec.title == LEARNED else f"{spec.title}."
        metrics.update({f"{prefix}{name}": entry[name]["mean"] for name in METRICS})
        metrics[f"{prefix}served_rate"] = entry["served_rate"]
    return metrics


def run_sweep(path: str | Path, out: str | Path | None = None, address: str | None = None, force: bool = False) -> dict:
    """The sweep of config ``path`` on Ray (``address``: a running cluster, ``auto`` or ``ray://host:port``;
    None: a local instance on this machine's cores), resumed if its experiment folder already holds it;
    its results written into ``out`` (default ``results/sweeps/<name>``), which must be absent, empty or a
    folder masp wrote, unless ``force``. Returns the gathered summary."""
    sweep, plan = load_sweep(path)
    require("ray", "masp sweep")
    out = check_replaceable(out or Path("results") / "sweeps" / sweep.name, force)
    experiment = experiment_path(sweep)
    resuming = _resumable(experiment, _describe(sweep, plan))  # another sweep's folder is refused here
    _start_ray(address)
    grid = _tuner(sweep, plan, experiment, resuming).fit()
    from masp.sweep_results import gather, write_results

    rows = gather(grid, sweep)
    with replacing_folder(out, force=force, written_by="masp sweep") as staging:
        return write_results(rows, sweep, staging)


def _start_ray(address: str | None) -> None:
    import ray

    if ray.is_initialized():  # a caller's own Ray session
        return
    if address is None:  # a local instance, which Ray sizes to this machine's cores (container limits included)
        ray.init(include_dashboard=False)
        return
    try:
        ray.init(address=address)
    except ConnectionError as exc:  # no cluster there: one line, as for any bad argument
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"--address {address}: cannot connect to a Ray cluster ({reason})") from None


def experiment_path(sweep: SweepConfig) -> str:
    """Where Tune keeps the sweep: ``storage_path/name`` (a relative folder is taken from here)."""
    storage = sweep.storage_path
    if "://" not in storage:
        storage = str(Path(storage).resolve())
    return f"{storage.rstrip('/')}/{sweep.name}"


def _resumable(experiment: str, described: str) -> bool:
    """Whether ``experiment`` holds this sweep, interrupted or finished; a ValueError if it holds another."""
    from ray import tune

    if not tune.Tuner.can_restore(experiment):
        _check_new_experiment(experiment)
        _write_text(f"{experiment}/{SWEEP_FILE}", described)
        return False
    if _read_text(f"{experiment}/{SWEEP_FILE}") != described:
        raise ValueError(
            f"{experiment} holds another sweep (its config or base configs have changed since it ran): "
            "remove that folder to start it anew, or give this sweep another name (name: in its config)"
        )
    return True


def _check_new_experiment(experiment: str) -> None:
    """A new sweep's experiment folder is absent, empty or masp's (a sweep stopped before Tune saved it holds
    ``SWEEP_FILE``): Tune never writes among files masp did not write."""
    from pyarrow import fs

    filesystem, where = fs.FileSystem.from_uri(experiment)
    kind = filesystem.get_file_info(where).type
    if kind == fs.FileType.NotFound:
        return
    if kind != fs.FileType.Directory:
        raise ValueError(f"{experiment}: the sweep's experiment folder is a file")
    names = {info.base_name for info in filesystem.get_file_info(fs.FileSelector(where))}
    if names and SWEEP_FILE not in names:
        raise ValueError(
            f"{experiment} holds files masp did not write: give this sweep another name or storage_path in its config"
        )


def _tuner(sweep: SweepConfig, plan: SweepPlan, experiment: str, resuming: bool):
    """A new Tuner, or the interrupted one restored: finished trials are kept, the rest run (errored ones anew)."""
    from ray import tune
    from ray.tune.search import BasicVariantGenerator

    # Tune saves its experiment state every 10 s or more by default; trials take minutes, so saving it each
    # second costs nothing and a kill forgets at most a second of finished trials.
    os.environ.setdefault("TUNE_GLOBAL_CHECKPOINT_S", "1")
    trainable = tune.with_resources(tune.with_parameters(run_trial, plan=plan), sweep.resources_per_trial)
    if resuming:
        return tune.Tuner.restore(experiment, trainable, resume_unfinished=True, restart_errored=True)
    return tune.Tuner(
        trainable,
        param_space=param_space(sweep),
        tune_config=tune.TuneConfig(
            metric=sweep.metric,
            mode=sweep.mode,
            num_samples=sweep.num_samples,
            max_concurrent_trials=sweep.max_concurrent_trials,
            # each sample of the searched fields runs with every grid value and seed, so that its seeds can
            # be averaged (Tune's default draws new values for every grid combination)
            search_alg=BasicVariantGenerator(constant_grid_search=True, random_state=sweep.search_seed),
            trial_dirname_creator=trial_folder_name,
        ),
        run_config=tune.RunConfig(
            name=sweep.name,
            storage_path=experiment.rsplit("/", 1)[0],
            failure_config=tune.FailureConfig(max_failures=sweep.max_failures),
            verbose=1,
        ),
    )


def trial_folder_name(trial) -> str:
    """A trial's folder in the experiment: its id (Tune's default name also holds every swept value)."""
    return f"trial_{trial.trial_id}"


def _describe(sweep: SweepConfig, plan: SweepPlan) -> str:
    """What decides the trials and their numbers (not where they run, on what, or how many at once)."""
    what = {key: value for key, value in asdict(sweep).items() if key not in RUNTIME_FIELDS}
    return json.dumps({"sweep": what, "bases": plan.bases}, indent=2, sort_keys=True)


def _write_text(uri: str, text: str) -> None:
    from pyarrow import fs

    filesystem, where = fs.FileSystem.from_uri(uri)
    filesystem.create_dir(where.rsplit("/", 1)[0], recursive=True)
    with filesystem.open_output_stream(where) as stream:
        stream.write(text.encode())


def _read_text(uri: str) -> str | None:
    from pyarrow import fs

    filesystem, where = fs.FileSystem.from_uri(uri)
    if filesystem.get_file_info(where).type == fs.FileType.NotFound:
        return None
    with filesystem.open_input_stream(where) as stream:
        return stream.read().decode()
