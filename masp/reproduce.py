"""``masp reproduce``: the paper end to end.

1. expert demonstrations from the best online planner in the paper's env, recorded as trajectories;
2. GAIL then PPO with the Table 1 schedule (``configs/paper.yaml``; ``--quick``: ``paper_quick.yaml``);
3. evaluation of the trained policy, the offline DARP, the online baselines and the exact bound on the
   paper's logged validation episodes (Table 2 rows 11-20) and on seeded episodes;
4. the paper's Tables 2-5 and Figures 3-5, box plots and training curves, all under one output folder.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from rich.console import Console

from masp.core.yaml_config import config_path

COMPARED = ["nearest", "wait_aware", "dispatch", "rolling_exact", "guided", "exact_bound", "offline_darp"]


def reproduce(
    quick: bool = False,
    out: str | Path | None = None,
    episodes: int | None = None,
    workers: int = 2,
    force: bool = False,
) -> dict:
    """Everything goes under ``out``: the training run in ``training/``, the curves, and the evaluations in
    ``paper_episodes/`` and ``seeded/``. The folder is built under a temporary name and replaces ``out`` only
    once complete, so an earlier reproduction there stays whole until a new one has finished. ``out`` must be
    absent, empty or a folder masp wrote, unless ``force``."""
    from masp.algos.gail.config import TrainConfig
    from masp.algos.gail.training import train
    from masp.core.outputs import replacing_folder
    from masp.eval import episodes_from_seeds, evaluate, write_report
    from masp.eval.paper import paper_side_by_side, paper_validation_episodes
    from masp.eval.report import print_results

    console = Console(highlight=False)
    name = "paper_quick" if quick else "paper"
    config = TrainConfig.from_yaml(config_path(name))
    out = Path(out or Path("results") / f"reproduce_{name}")
    episodes = episodes if episodes is not None else (100 if quick else 1000)
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")

    with replacing_folder(out, force=force, written_by="masp reproduce") as results:
        console.rule(f"[bold]1-2. demonstrations and GAIL -> PPO ({name})")
        final = train(config, results / "training")
        for suffix in (".csv", ".png"):  # the trainer's curves.csv / curves.png
            shutil.copy(results / "training" / f"curves{suffix}", results / f"training_curves{suffix}")
        model = str(out / final.relative_to(results))  # where the model will be once the folder is in place

        env_kwargs = dict(config.env)
        methods = [f"learned=policy:{final}", *COMPARED]
        console.rule("[bold]3a. the paper's logged validation episodes (Table 2 rows 11-20)")
        rows = evaluate(methods, env_kwargs, paper_validation_episodes(), workers=workers)
        summary = write_report(
            rows,
            results / "paper_episodes",
            subject="learned",
            baseline="offline_darp",
            meta={"env": env_kwargs, "episodes": "paper rows 11-20", "model": model},
        )
        paired = [r for r in rows if r["method"] in ("learned", "offline_darp", "exact_bound")]
        paper_side_by_side(paired, results / "paper_episodes")
        print_results(summary, console)  # fits the terminal; the wide tables are in the folder's .md files

        console.rule(f"[bold]3b. {episodes} seeded episodes")
        rows = evaluate(methods, env_kwargs, episodes_from_seeds(episodes, base_seed=config.eval.seed), workers=workers)
        summary = write_report(
            rows,
            results / "seeded",
            subject="learned",
            baseline="offline_darp",
            meta={"env": env_kwargs, "episodes": episodes, "base_seed": config.eval.seed, "model": model},
        )
        print_results(summary, console)
    console.print(f"[bold green]done[/]: model {model}; tables, figures and curves in {out}/")
    return summary
