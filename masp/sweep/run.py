"""Running a sweep on Ray Tune: one trial (train, then evaluate), the experiment folder (resumed when it holds
the same sweep), the tuner, and the gathered results at the end (``masp.sweep.results``).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

from masp.core import strict_json
from masp.core.extras import require
from masp.core.outputs import check_replaceable, mark_output, replacing_folder
from masp.sweep.config import (
    LEARNED,
    METRICS,
    MODEL_METHODS,
    RUNTIME_FIELDS,
    EvaluationConfig,
    SweepConfig,
    SweepPlan,
    load_sweep,
    param_space,
)
from masp.sweep.results import gather, write_results
from masp.train import train_from_yaml

SWEEP_FILE = "masp_sweep.json"  # in the experiment folder: what it is a sweep of, to refuse resuming another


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
