"""``masp`` command line: each subcommand is a thin call into the library.

masp evaluate   run methods on the same seeded demand; write CSV/JSON, paper tables and figures
masp render     play one episode with a method and write it as a GIF
masp train      train from a YAML config (GAIL->PPO or MAPPO)
masp sweep      train and evaluate a config over a grid or random search of its fields, on Ray Tune
masp reproduce  the paper end to end: demonstrations, training, evaluation, tables and figures
masp play       drive the shuttle from the keyboard and record demonstrations
"""

from __future__ import annotations

import argparse
import sys

from masp.core import strict_json, validation
from masp.core.extras import MissingExtraError, require


def _parse_value(item: str, text: str):
    """``KEY=VALUE`` values are read as YAML 1.2 (numbers, booleans, lists; ``010`` is ten)."""
    from masp.core.yaml_config import parse_yaml

    try:
        return parse_yaml(text)
    except Exception as exc:
        raise ValueError(f"--env {item}: cannot read the value ({' '.join(str(exc).split())})") from None


def _env_section(path: str) -> dict:
    """The env options of a YAML file: its ``env:`` section (a training config) or the whole file."""
    from masp.core.yaml_config import load_yaml

    data = load_yaml(path)
    env = data.get("env", data)
    if not isinstance(env, dict):
        raise ValueError(f"{path}: the env section must be a mapping of options, got {type(env).__name__}")
    return dict(env)


def env_kwargs_from_args(args: argparse.Namespace) -> dict:
    """The env options: the task's, then the env config's, then each ``--env`` (later ones override)."""
    kwargs = {"task": args.task} if args.task else {}
    kwargs.update(_env_section(args.env_config) if args.env_config else {})
    for item in args.env or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--env takes KEY=VALUE, got {item!r}")
        kwargs[key] = _parse_value(item, value)
    return kwargs


def _integer_in(minimum: int, limit: validation.Limit):
    """An argument's parser: an integer from ``minimum`` to ``limit`` (masp's bound on what it counts)."""

    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {value}")
        if value > limit.value:
            raise argparse.ArgumentTypeError(
                f"must be at most {limit.value} (masp's limit on {limit.counts}), got {value}"
            )
        return value

    parse.__name__ = f"integer in [{minimum}, {limit.value}]"
    return parse


def _add_env_args(parser: argparse.ArgumentParser) -> None:
    from masp.envs.shuttle.tasks import TASKS

    parser.add_argument("--task", choices=list(TASKS), help="a named benchmark task's env (docs/tasks.md)")
    parser.add_argument("--env-config", help="YAML file with env options (top level or under 'env:')")
    parser.add_argument(
        "--env",
        action="append",
        metavar="KEY=VALUE",
        help="env option, e.g. --env faithful=true --env n_shuttles=4 (repeatable)",
    )


def _evaluation_plan(args: argparse.Namespace) -> tuple[list[str], list]:
    """The methods and episodes to run, with every argument checked before any episode is played."""
    from masp.envs.shuttle.tasks import TASKS
    from masp.eval import MethodSpec, episodes_from_seeds
    from masp.eval.tasks import table_methods

    task = TASKS[args.task] if args.task else None
    if args.methods is None:
        methods = table_methods(args.task) if task else DEFAULT_METHODS.split(",")
    else:
        methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    if args.policy:
        methods.insert(0, f"learned=policy:{args.policy}")
    if not methods:
        raise ValueError("--methods names no method")
    titles = [MethodSpec.parse(m).title for m in methods]
    for flag, name in (("--baseline", args.baseline), ("--subject", args.subject)):
        if name is not None and name not in titles:
            raise ValueError(f"{flag} {name!r} is not among the evaluated methods {titles}")
    if args.scenarios == "paper":
        from masp.eval.paper import paper_validation_episodes  # pandas: only for the logged episodes

        for flag, value in (("--episodes", args.episodes), ("--seed", args.seed)):
            if value is not None:
                raise ValueError(f"{flag} does not apply to --scenarios paper (its 10 logged episodes)")
        return methods, paper_validation_episodes()
    episodes = args.episodes or (task.episodes if task else 1000)
    seed = args.seed if args.seed is not None else (task.seed if task else 0)
    return methods, episodes_from_seeds(episodes, seed)


def cmd_evaluate(args: argparse.Namespace) -> int:
    require("eval", "masp evaluate")
    env_kwargs = env_kwargs_from_args(args)
    methods, episodes = _evaluation_plan(args)  # a misspelt method is refused now, before the heavy imports
    from masp.core.outputs import replacing_folder
    from masp.eval import evaluate, write_report
    from masp.eval.maps import episode_clock
    from masp.eval.paper import paper_side_by_side
    from masp.eval.report import print_results

    clock = episode_clock(env_kwargs)  # steps of a known length: the report's numbers per quarter hour
    with replacing_folder(args.out, force=args.force, written_by="masp evaluate") as staging:
        rows = evaluate(
            methods,
            env_kwargs,
            episodes,
            workers=args.workers,
            backend=args.backend,
            same_env=args.same_env,
            progress=not args.quiet,
            keep_passengers=clock is not None,
        )
        meta = {
            "env": env_kwargs,
            "methods": methods,
            "episodes": len(episodes),
            "base_seed": episodes[0].seed if args.scenarios == "seeded" else None,
            "scenarios": args.scenarios,
            "same_env": args.same_env,
        }
        summary = write_report(rows, staging, baseline=args.baseline, subject=args.subject, meta=meta, clock=clock)
        if clock is not None:
            _subject_map(methods, summary["subject"], env_kwargs, episodes[0].seed, staging, args.same_env, clock)
        side_by_side = paper_side_by_side(rows, staging) if args.scenarios == "paper" else ""
    console = print_results(summary)  # in the terminal's width; every column stays in the files
    if side_by_side:
        console.print(f"the paper's Table 2 rows 11-20 beside masp's: {args.out}/paper_rows_11_20.md", markup=False)
    console.print(
        f"wrote {args.out}/ (results.md with every column, episodes.csv, summary.json, tables, figures); "
        f"baseline = {summary['baseline']}",
        markup=False,
    )
    return 0


def _subject_map(methods: list, subject: str, env_kwargs: dict, seed: int, out, same_env: bool, clock) -> None:
    """A city's report draws its subject's first episode on the map (``map.gif``, ``map.png``), a frame a minute."""
    from masp.eval.maps import write_method_map
    from masp.eval.methods import ONLINE, MethodSpec

    method = next(m for m in methods if MethodSpec.parse(m).title == subject)
    if MethodSpec.parse(method).name in ONLINE:  # an offline schedule drives no episode
        write_method_map(env_kwargs, method, out / "map.gif", seed, same_env, stride=max(1, round(60 / clock[0])))


def cmd_render(args: argparse.Namespace) -> int:
    require("render", "masp render")
    from masp.core.outputs import atomic_write, check_output_file
    from masp.envs import shuttle_v0
    from masp.envs.shuttle.viewer import record_episode
    from masp.eval.methods import ONLINE, MethodSpec, method_env

    method = args.method if not args.policy else f"policy:{args.policy}"
    spec = MethodSpec.parse(method)
    if spec.name not in ONLINE:
        raise ValueError(f"render needs an online method (one that drives the env), got {spec.name!r}")
    out = check_output_file(args.out, (".gif",), what="GIF file")  # exactly the file named, checked first
    env_kwargs = env_kwargs_from_args(args)
    if shuttle_v0.drives_on_network(env_kwargs):  # the map of the streets, and a still beside the GIF
        from masp.eval.maps import write_method_map

        map_episode = write_method_map(
            env_kwargs, method, out, args.seed, args.same_env, stride=args.stride, credit=args.credit
        )
        report, wrote = map_episode.report, f"{args.out} and {out.with_suffix('.png')}"
    else:
        overrides = {} if args.same_env else method_env(spec)  # the env evaluate drives the method in
        policy = ONLINE[spec.name][0](spec.options)
        env = shuttle_v0.parallel_env(**{**env_kwargs, **overrides, "render_mode": "rgb_array"})
        reports = []
        atomic_write(out, lambda tmp: reports.append(record_episode(env, policy, tmp, seed=args.seed, method=method)))
        report, wrote = reports[0], args.out
    print(strict_json.dumps(report["metrics"] if report else {}, indent=2, default=str))
    print(f"wrote {wrote}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    require("learn", "masp train")  # every trainer; GAIL configs also need the 'gail' extra (checked next)
    from masp.train import train_from_yaml

    final = train_from_yaml(
        args.config,
        args.run_dir,
        resume_from=args.resume,
        progress=not args.quiet,
        address=args.address,
        force=args.force,
    )
    print(f"final model: {final}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    require("learn", "masp sweep")  # the trials train; run_sweep checks the 'ray' extra after the config
    from masp.sweep.run import run_sweep

    summary = run_sweep(args.config, args.out, address=args.address, force=args.force)
    failed = summary["failed"]
    for row in failed:
        print(f"trial {row['trial']} failed: {row['error']}", file=sys.stderr)
    where = args.out or f"results/sweeps/{summary['sweep']}"
    print(f"wrote {where}/ (results.csv, results.json, settings.csv, {summary['metric']}.png)")
    if failed:
        print(f"{len(failed)} of {len(summary['trials'])} trials failed: run the same command again to retry them")
    return 1 if failed else 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    for extra in ("gail", "darp", "eval"):
        require(extra, "masp reproduce")
    from masp.reproduce import reproduce

    reproduce(quick=args.quick, out=args.out, episodes=args.episodes, workers=args.workers, force=args.force)
    return 0


def cmd_play(args: argparse.Namespace) -> int:
    require("gail", "masp play")  # it records GAIL demonstrations
    from masp.algos.gail.demonstrations import play

    play(env_kwargs_from_args(args), args.out, n_episodes=args.episodes, seed=args.seed)
    return 0


def _add_force_arg(parser: argparse.ArgumentParser, flag: str) -> None:
    parser.add_argument(
        "--force",
        action="store_true",
        help=f"replace {flag} even if it holds files masp did not write (default: only an empty folder or one "
        "masp wrote is replaced)",
    )


DEFAULT_METHODS = "rolling_exact,dispatch,nearest,wait_aware,guided,exact_bound,offline_darp"


class _DefaultsFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Adds "(default: ...)" to an option's help unless the help already says it or there is none."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        no_default = action.default is None or action.default is False or action.default == argparse.SUPPRESS
        if no_default or "default" in (action.help or ""):
            return action.help
        return super()._get_help_string(action)


class _ParserWithDefaults(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, formatter_class=_DefaultsFormatter, **kwargs)


def build_parser() -> argparse.ArgumentParser:
    from masp import __version__
    from masp.eval.methods import available_methods

    parser = argparse.ArgumentParser(
        prog="masp", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--version", action="version", version=f"masp {__version__}")
    # every subcommand's help shows its defaults
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_ParserWithDefaults)

    ev = sub.add_parser("evaluate", help="run methods on common seeded demand and write the report")
    _add_env_args(ev)
    ev.add_argument(
        "--methods",
        help=f"comma-separated; available: {', '.join(available_methods())}; "
        "'policy:PATH' or 'label=policy:PATH' for a trained model "
        f"(default: a --task's table methods, else {DEFAULT_METHODS})",
    )
    ev.add_argument("--policy", help="a trained SB3 model (.zip) to evaluate first, labelled 'learned'")
    ev.add_argument(
        "--episodes",
        type=_integer_in(1, validation.EPISODES),
        help="seeded episodes (default: a --task's count, else 1000)",
    )
    ev.add_argument(
        "--seed",
        type=_integer_in(0, validation.SEED),
        help="episode i uses seed SEED + i (default: a --task's table seed, else 0)",
    )
    ev.add_argument(
        "--scenarios",
        choices=["seeded", "paper"],
        default="seeded",
        help="'paper': the logged demands of the paper's Table 2 rows 11-20",
    )
    ev.add_argument(
        "--baseline", help="method the paired comparisons and paper tables are against (default: the last one)"
    )
    ev.add_argument("--subject", help="method in the paper tables' DRL columns (default: the first)")
    ev.add_argument(
        "--same-env",
        action="store_true",
        help="run planners and shipped models in exactly the given env (default: planners with the paper's "
        "guidance off, shipped models in the action interface they were trained in)",
    )
    ev.add_argument(
        "--workers",
        type=_integer_in(1, validation.WORKERS),
        default=1,
        help="processes (or Ray tasks) playing episodes",
    )
    ev.add_argument("--backend", choices=["process", "ray"], default="process", help="where the workers run")
    ev.add_argument("--out", default="results/evaluate", help="the results folder, replaced once complete")
    _add_force_arg(ev, "--out")
    ev.add_argument("--quiet", action="store_true", help="no progress bar")
    ev.set_defaults(func=cmd_evaluate)

    rd = sub.add_parser("render", help="write one episode as a GIF")
    _add_env_args(rd)
    rd.add_argument("--method", default="rolling_exact")
    rd.add_argument("--policy", help="a trained SB3 model (.zip) instead of --method")
    rd.add_argument("--seed", type=_integer_in(0, validation.SEED), default=0)
    rd.add_argument(
        "--same-env",
        action="store_true",
        help="drive the method in exactly the given env (default: as evaluate does, planners with the paper's "
        "guidance off, shipped models in the action interface they were trained in)",
    )
    rd.add_argument("--out", default="results/episode.gif", help="the GIF file to write (it must end in .gif)")
    rd.add_argument(
        "--stride",
        type=_integer_in(1, validation.ROLLOUT_STEPS),
        default=1,
        help="on a road network: a map frame every this many steps",
    )
    rd.add_argument(
        "--credit",
        help="on a road network: the map's credit line (default: the task's, '© OpenStreetMap contributors, ODbL "
        "1.0' on the city tasks; none on other networks)",
    )
    rd.set_defaults(func=cmd_render)

    tr = sub.add_parser("train", help="train from a YAML config")
    tr.add_argument("--config", required=True)
    tr.add_argument("--run-dir", help="default: runs/<config name>")
    _add_force_arg(tr, "--run-dir")
    tr.add_argument(
        "--resume",
        help="a checkpoint of this run to resume from: a GAIL/PPO stage .zip, a MAPPO "
        "update .pt (MAPPO resumes with fresh episodes, seeded by the update) or an RLlib checkpoint_* folder",
    )
    tr.add_argument(
        "--address", help="trainer rllib: a running Ray cluster, 'auto' or ray://HOST:PORT (default: start one here)"
    )
    tr.add_argument("--quiet", action="store_true", help="no progress bars")
    tr.set_defaults(func=cmd_train)

    sw = sub.add_parser("sweep", help="train and evaluate a config over many settings and seeds (Ray Tune)")
    sw.add_argument("--config", required=True, help="a sweep config, e.g. configs/sweep_smoke.yaml (docs/sweeps.md)")
    sw.add_argument("--address", help="a running Ray cluster: 'auto' or ray://HOST:PORT (default: start one here)")
    sw.add_argument("--out", help="the results folder, replaced once complete (default: results/sweeps/<name>)")
    _add_force_arg(sw, "--out")
    sw.set_defaults(func=cmd_sweep)

    rp = sub.add_parser("reproduce", help="demonstrations -> GAIL -> PPO -> evaluation -> tables and figures")
    rp.add_argument("--quick", action="store_true", help="small step counts (about 5 minutes)")
    rp.add_argument(
        "--out",
        default=None,
        help="one folder for everything it writes: the training run under "
        "training/, the tables and figures beside it "
        "(default: results/reproduce_paper or results/reproduce_paper_quick)",
    )
    rp.add_argument(
        "--episodes",
        type=_integer_in(1, validation.EPISODES),
        default=None,
        help="seeded evaluation episodes (default 1000; 100 with --quick)",
    )
    rp.add_argument(
        "--workers", type=_integer_in(1, validation.WORKERS), default=2, help="processes playing evaluation episodes"
    )
    _add_force_arg(rp, "--out")
    rp.set_defaults(func=cmd_reproduce)

    pl = sub.add_parser("play", help="drive the shuttle from the keyboard and record demonstrations")
    _add_env_args(pl)
    pl.add_argument(
        "--out", default="demos/human.npz", help="the demonstration file to write (.npz; its .json sidecar beside it)"
    )
    pl.add_argument("--episodes", type=_integer_in(1, validation.EPISODES), default=1, help="episodes to drive")
    pl.add_argument("--seed", type=_integer_in(0, validation.SEED), default=0)
    pl.set_defaults(func=cmd_play)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, MissingExtraError) as exc:  # bad input or a missing extra: one line, no traceback
        print(f"masp {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
