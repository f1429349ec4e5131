"""Mutation score of one core module at a time, with mutmut (``pip install -e .[dev]``; docs/mutation.md).

Each module is mutated alone, against only the test files that cover it (``TESTS_BY_MODULE``), so a module
takes minutes rather than the whole suite times every mutant. Every module gets its own scratch root,
``mutants/<module>/``, holding mutmut's cache (``mutants/<module>/mutants/``): a second run of the same
module re-tests only the functions that changed since. The base settings are ``[tool.mutmut]`` in
pyproject.toml; this script adds the module and its tests. Survivors argued equivalent are listed in
``benchmarks/mutation_equivalent.json`` (mutant name -> the mutated line and why); an entry whose line no
longer matches its mutant is stale and counts as a survivor.

    python benchmarks/mutation.py masp/eval/stats.py [masp/core/outputs.py ...] [--max-children 1]
    python benchmarks/mutation.py --all          # every module of TESTS_BY_MODULE, in order
    python benchmarks/mutation.py --list

Writes ``results/mutation/<module>.json`` (counts, score, survivors with their diffs) and appends a row to
``results/mutation/scores.csv``; prints the row.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRATCH = ROOT / "mutants"
RESULTS = ROOT / "results" / "mutation"
EQUIVALENT_FILE = ROOT / "benchmarks" / "mutation_equivalent.json"

# module -> the test files (or node ids) that exercise it and run in seconds; mutmut runs, per mutant, only
# those of them that call the mutated function
ENV_TESTS = [
    "tests/test_env_rules.py",
    "tests/test_env_reference.py",
    "tests/test_env_inputs.py",
    "tests/test_env_properties.py",
]
CHECKER_TESTS = [
    f"tests/test_darp_cordeau.py::{name}"
    for name in (
        "test_checker_accepts_every_proven_optimum",
        "test_checker_lets_vehicles_leave_late",
        "test_rejects_pickup_after_dropoff",
        "test_rejects_capacity_excess",
        "test_rejects_ride_time_excess",
        "test_rejects_broken_time_window",
        "test_rejects_route_duration_excess",
        "test_rejects_long_ride_that_waiting_cannot_fix",
        "test_rejects_assignment_errors",
        "test_empty_routes_are_not_vehicles_in_use",
    )
]
TESTS_BY_MODULE = {
    "masp/eval/stats.py": ["tests/test_stats_mutants.py"],
    # not the tests that save torch checkpoints through atomic_write: torch in a forked test process can hang
    "masp/core/outputs.py": [
        "tests/test_outputs.py",
        "tests/test_outputs_mutants.py",
        "-k",
        "not checkpoint_interrupted and not sb3_model_saves",
    ],
    "masp/algos/darp/check.py": ["tests/test_darp_inputs.py", *CHECKER_TESTS, "tests/test_darp_check_mutants.py"],
    "masp/core/checkpoints.py": ["tests/test_checkpoints_mutants.py"],
    "masp/envs/shuttle/dynamics.py": [*ENV_TESTS, "tests/test_dynamics_mutants.py"],
    "masp/envs/shuttle/reward.py": [*ENV_TESTS, "tests/test_reward_mutants.py"],
    "masp/envs/shuttle/observation.py": [*ENV_TESTS, "tests/test_observation_mutants.py"],
    "masp/algos/mappo/trainer.py": ["tests/test_ppo_loss.py", "tests/test_trainer_mutants.py"],
    # the planners' and the exact solver's own suites play whole episodes (a minute a mutant): these files
    # check the same rules on small hand-built states in seconds
    "masp/algos/darp/exact.py": ["tests/test_exact_mutants.py"],
    "masp/algos/planners/heuristics.py": ["tests/test_baselines_mutants.py"],
    # and the tests of the windows, the k-nearest candidates and the road networks the planners gained since
    "masp/algos/planners/insertion.py": [
        "tests/test_insertion_mutants.py",
        "tests/test_baselines_mutants.py",
        "tests/test_baselines.py",
        "tests/test_batch_assign.py",
        "tests/test_planners_on_networks.py",
    ],
    "masp/algos/planners/lookahead.py": ["tests/test_anticipation_mutants.py"],
    "masp/algos/cloning/recording.py": ["tests/test_demonstrations.py", "tests/test_fleet_learning.py"],
}
# functions left out of a module's score: drawing, whose mutants change only how a figure looks
NOT_SCORED = {"masp/core/outputs.py": ("_plot_curves", "_shade_phases")}
# modules scored on some functions only: the trainer on its losses and advantages (the rest is rollouts,
# checkpoints and logging)
SCORED_ONLY = {
    "masp/algos/mappo/trainer.py": (
        "compute_gae",
        "standardize_advantages",
        "clipped_policy_loss",
        "value_loss",
        "_error_loss",
    )
}
# modules whose tests use torch: torch's thread pools do not survive mutmut's fork of the test process, so these
# run with one thread (mutmut's "forkserver" isolation would be safe too, but ran far slower here)
TORCH = {"masp/core/checkpoints.py", "masp/algos/mappo/trainer.py", "masp/algos/cloning/recording.py"}
ONE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
# status names as mutmut's results give them -> the columns of the score table
COUNTED = ("killed", "survived", "timeout", "no tests", "suspicious", "segfault", "not checked")
CSV_FIELDS = (
    "module",
    "date",
    "commit",
    "total",
    "killed",
    "survived",
    "equivalent",
    "timeout",
    "no_tests",
    "other",
    "killed_pct",
    "non_equivalent_killed_pct",
)


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise ValueError(f"pyproject value must be a string, number, bool or list, got {value!r}")


def scratch_pyproject(module: str, tests: list[str]) -> str:
    """pyproject.toml of a module's scratch root: the repository's mutmut and pytest settings, the module
    as the one file to mutate, and its tests as the selection."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    mutmut = dict(project["tool"]["mutmut"])
    mutmut["only_mutate"] = [module]
    mutmut["pytest_add_cli_args_test_selection"] = tests
    lines = ["[tool.mutmut]"]
    lines += [f"{key} = {toml_value(value)}" for key, value in mutmut.items()]
    lines += ["", "[tool.pytest.ini_options]"]
    lines += [f"{key} = {toml_value(value)}" for key, value in project["tool"]["pytest"]["ini_options"].items()]
    return "\n".join(lines) + "\n"


def prepare_scratch(module: str) -> Path:
    """mutants/<module>/: links to the repository's folders and files mutmut copies, and the pyproject."""
    scratch = SCRATCH / slug(module)
    scratch.mkdir(parents=True, exist_ok=True)
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    linked = {"masp", "tests", *project["tool"]["mutmut"].get("also_copy", [])}
    for name in sorted(linked):
        link = scratch / name.rstrip("/")
        if not link.is_symlink() and (ROOT / name).exists():
            link.parent.mkdir(parents=True, exist_ok=True)
            link.symlink_to(ROOT / name.rstrip("/"))
    (scratch / "pyproject.toml").write_text(scratch_pyproject(module, TESTS_BY_MODULE[module]))
    return scratch


def mutmut(scratch: Path, *args: str, log: Path | None = None, env: dict | None = None) -> subprocess.CompletedProcess:
    """mutmut's command line in the scratch root; its progress (a spinner per mutant) goes to ``log``."""
    command = [str(Path(sys.executable).with_name("mutmut")), *args]
    env = {**os.environ, **(env or {})}
    if log is None:
        return subprocess.run(command, cwd=scratch, text=True, capture_output=True, env=env, check=False)
    with log.open("a") as out:
        return subprocess.run(
            command, cwd=scratch, text=True, stdout=out, stderr=subprocess.STDOUT, env=env, check=False
        )


def equivalents() -> dict:
    return json.loads(EQUIVALENT_FILE.read_text()) if EQUIVALENT_FILE.exists() else {}


def mutated_lines(diff: str) -> str:
    """The added lines of a mutant's diff, stripped: what an equivalence entry must match."""
    added = [line[1:].strip() for line in diff.splitlines() if line.startswith("+") and not line.startswith("+++")]
    return "\n".join(added)


def scored(module: str, mutant: str) -> bool:
    """Whether a mutant counts in its module's score (``NOT_SCORED``, ``SCORED_ONLY``)."""
    function = function_of(mutant)
    return function not in NOT_SCORED.get(module, ()) and function in SCORED_ONLY.get(module, (function,))


def function_of(mutant: str) -> str:
    """The function a mutant's name points to: ``masp.core.outputs.x__plot_curves__mutmut_3`` -> ``_plot_curves``
    (a method's name is ``xǁClassǁmethod__mutmut_N``)."""
    qualified = mutant.rsplit(".", 1)[-1].split("__mutmut_")[0]
    return qualified.split("ǁ")[-1] if "ǁ" in qualified else qualified.removeprefix("x_")


def measured_commit(module: str) -> str:
    """HEAD's short hash, with ``+changes`` when the module differs from it (the tree measured held edits)."""
    git = ["git", "-C", str(ROOT)]
    head = subprocess.run([*git, "rev-parse", "--short", "HEAD"], text=True, capture_output=True).stdout.strip()
    edited = subprocess.run([*git, "diff", "--quiet", "HEAD", "--", module]).returncode != 0
    return head + ("+changes" if edited else "")


def statuses(module: str, scratch: Path) -> dict[str, str]:
    """mutmut's verdict on each mutant of the module (killed, survived, timeout, no tests, ...)."""
    from mutmut.stats import status_by_exit_code

    meta = json.loads((scratch / "mutants" / (module + ".meta")).read_text())
    return {name: status_by_exit_code[code] for name, code in meta["exit_code_by_key"].items()}


def score(module: str, scratch: Path) -> dict:
    """Counts of the module's mutants by status and the survivors' diffs, from mutmut's meta file."""
    verdicts = statuses(module, scratch)
    unscored = [name for name in verdicts if not scored(module, name)]
    for name in unscored:
        del verdicts[name]
    argued = equivalents()
    survivors, equivalent = [], []
    for name in sorted(n for n, s in verdicts.items() if s == "survived"):
        diff = mutmut(scratch, "show", name).stdout
        entry = argued.get(name)
        if entry and entry["line"].strip() == mutated_lines(diff):
            equivalent.append({"mutant": name, "why": entry["why"], "diff": diff})
        else:
            survivors.append({"mutant": name, "diff": diff})
    counts = {status: sum(s == status for s in verdicts.values()) for status in COUNTED}
    total = len(verdicts)
    killed = counts["killed"] + counts["timeout"]  # a mutant that hangs the tests is caught
    non_equivalent = total - len(equivalent)
    return {
        "module": module,
        "date": datetime.date.today().isoformat(),
        "commit": measured_commit(module),
        "tests": TESTS_BY_MODULE[module],
        "not_scored": {"functions": list(NOT_SCORED.get(module, ())), "mutants": len(unscored)},
        "scored_only": list(SCORED_ONLY.get(module, ())),
        "total": total,
        "killed": counts["killed"],
        "survived": len(survivors),
        "equivalent": len(equivalent),
        "timeout": counts["timeout"],
        "no_tests": counts["no tests"],
        "other": total - killed - len(survivors) - len(equivalent) - counts["no tests"],
        "killed_pct": round(100 * killed / total, 1) if total else None,
        "non_equivalent_killed_pct": round(100 * killed / non_equivalent, 1) if non_equivalent else None,
        "survivors": survivors,
        "equivalent_survivors": equivalent,
    }


def slug(module: str) -> str:
    return module.replace("/", ".").removesuffix(".py")


def run_module(module: str, max_children: int) -> dict:
    scratch = prepare_scratch(module)
    RESULTS.mkdir(parents=True, exist_ok=True)
    log = RESULTS / (slug(module) + ".log")
    print(f"{module}: mutating against {' '.join(TESTS_BY_MODULE[module])} (progress in {log})", flush=True)
    dotted = module.removesuffix(".py").replace("/", ".")
    only = [f"{dotted}.x_{function}__mutmut_*" for function in SCORED_ONLY.get(module, ())]  # the rest is not run
    env = ONE_THREAD if module in TORCH else None
    log.write_text("")
    done = mutmut(scratch, "run", "--max-children", str(max_children), *only, log=log, env=env)
    # mutmut keeps a verdict until asked again: re-test the survivors, and the mutants no test reached,
    # against today's tests (those of functions left out of the score stay as they are)
    retest = [
        name
        for name, status in statuses(module, scratch).items()
        if status in ("survived", "no tests") and scored(module, name)
    ]
    if done.returncode == 0 and retest and not only:
        done = mutmut(scratch, "run", "--max-children", str(max_children), *retest, log=log, env=env)
    if done.returncode != 0:
        tail = log.read_text()[-3000:]
        raise SystemExit(f"{tail}\nmutmut run failed for {module} (exit {done.returncode}); the log is {log}")
    result = score(module, scratch)
    (RESULTS / (slug(module) + ".json")).write_text(json.dumps(result, indent=2))
    scores = RESULTS / "scores.csv"
    new_file = not scores.exists()
    with scores.open("a", newline="") as f:
        writer = csv.DictWriter(f, CSV_FIELDS, extrasaction="ignore")
        if new_file:
            writer.writeheader()
        writer.writerow(result)
    return result


def markdown_table() -> str:
    """The last score of each module measured, one row each, as docs/mutation.md shows them."""
    lines = [
        "| module | mutants | killed | survived | equivalent | killed % | non-equivalent killed % | commit |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for module in TESTS_BY_MODULE:
        path = RESULTS / (slug(module) + ".json")
        if not path.exists():
            lines.append(f"| `{module}` | not run | | | | | | |")
            continue
        r = json.loads(path.read_text())
        caught = r["killed"] + r["timeout"]
        lines.append(
            f"| `{module}` | {r['total']} | {caught} | {r['survived']} | {r['equivalent']} | {r['killed_pct']} "
            f"| {r['non_equivalent_killed_pct']} | {r['commit']} |"
        )
    return "\n".join(lines)


def survivors_markdown() -> str:
    """Per module measured: when and against which tests, then every survivor left, equivalent or not, with
    the line it writes (docs/mutation.md's "Survivors" sections)."""
    sections = []
    for module in TESTS_BY_MODULE:
        path = RESULTS / (slug(module) + ".json")
        if not path.exists():
            continue
        r = json.loads(path.read_text())
        lines = [f"### `{module}`", "", f"Measured at {r['commit']} on {r['date']}, against {tests_text(r['tests'])}."]
        if r["timeout"]:
            lines[-1] += f" {r['timeout']} mutant(s) made the tests run past mutmut's time limit: counted as caught."
        lines.append("")
        for entry in r["equivalent_survivors"]:
            lines.append(f"- Equivalent: `{mutated_lines(entry['diff'])}` ({short(entry['mutant'])}): {entry['why']}")
        for entry in r["survivors"]:
            lines.append(f"- Not killed: `{mutated_lines(entry['diff'])}` ({short(entry['mutant'])})")
        if not r["equivalent_survivors"] and not r["survivors"]:
            lines.append("- No survivors.")
        sections.append("\n".join(lines))
    return "\n\n".join(sections)


def tests_text(tests: list[str]) -> str:
    """``tests/a.py``, ``tests/b.py`` (3 tests): the test files of a selection, node ids counted per file."""
    files: dict[str, int] = {}
    for test in (t for t in tests if t.startswith("tests/")):
        name, _, node = test.partition("::")
        files[name] = files.get(name, 0) + bool(node)
    return ", ".join(f"`{name}`" + (f" ({count} tests)" if count else "") for name, count in files.items())


def short(mutant: str) -> str:
    return mutant.rsplit(".", 1)[-1]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("modules", nargs="*", help="source files, e.g. masp/eval/stats.py")
    parser.add_argument("--all", action="store_true", help="every module of TESTS_BY_MODULE")
    parser.add_argument("--list", action="store_true", help="print the modules and their tests")
    parser.add_argument("--table", action="store_true", help="print the last scores as a markdown table")
    parser.add_argument("--survivors", action="store_true", help="print each module's survivors as markdown")
    parser.add_argument("--max-children", type=int, default=1, help="mutmut's worker processes (default 1)")
    args = parser.parse_args(argv)
    if args.list:
        for module, tests in TESTS_BY_MODULE.items():
            print(f"{module}: {' '.join(tests)}")
        return
    if args.table:
        print(markdown_table())
        return
    if args.survivors:
        print(survivors_markdown())
        return
    modules = list(TESTS_BY_MODULE) if args.all else args.modules
    unknown = [m for m in modules if m not in TESTS_BY_MODULE]
    if unknown or not modules:
        parser.error(f"modules must be among {sorted(TESTS_BY_MODULE)}, got {unknown or modules!r}")
    if args.max_children < 1:
        parser.error(f"--max-children must be >= 1, got {args.max_children!r}")
    if not Path(sys.executable).with_name("mutmut").exists():
        parser.error("mutmut is not installed in this environment; pip install -e .[dev] (or mutmut>=3.8,<4)")
    os.environ.setdefault("MASP_HYPOTHESIS_PROFILE", "ci")
    for module in modules:
        result = run_module(module, args.max_children)
        print(",".join(str(result[field]) for field in CSV_FIELDS))
        for survivor in result["survivors"]:
            print(one_line(survivor))


def one_line(survivor: dict) -> str:
    """``function__mutmut_N: - old | + new``, the survivor's diff on one line."""
    changed = [
        line[0] + " " + line[1:].strip()
        for line in survivor["diff"].splitlines()
        if line[:1] in "+-" and not line.startswith(("+++", "---"))
    ]
    return short(survivor["mutant"]) + ": " + " | ".join(changed)


if __name__ == "__main__":
    main()
