"""Every example in the docs runs: each ```python block of docs/*.md and the README is executed (a ```python
{.no-run} block, such as a long training run, is only compiled), each ```yaml block parses, and a shell block
shows only commands that a test or CI runs. CI builds the site (`mkdocs build --strict`) and checks that every
page renders as its markdown says (.ci/check_docs.py); the test of that check here needs the docs extra."""

import importlib.util
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from masp.core.yaml_config import parse_yaml

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```[ \t]*$", re.DOTALL | re.MULTILINE)
NO_RUN = "python {.no-run}"  # an attribute list, which the docs' superfences render (a bare "python no-run" not)
LANGUAGES = {"python", NO_RUN, "bash", "yaml", "text"}
MAX_NO_RUN = 3  # blocks that must not run stay few

# The shell commands the docs may show. The README's two commands: CI runs the second (.ci/run).
README_COMMANDS = [line for line in (ROOT / "README.md").read_text().splitlines() if line.startswith("python3.11 -m")]
# `masp evaluate` forms that tests/test_cli.py runs (run_evaluate; the failed-write test), with any --out folder.
EVALUATE_FORMS = {
    "masp evaluate --methods nearest,dispatch --episodes 3 --seed 7 --quiet --out",
    "masp evaluate --methods nearest --episodes 2 --quiet --out",
}
# The `masp sweep` form that tests/test_sweep.py runs (the smoke sweep), with any --out folder.
SWEEP_FORMS = {"masp sweep --config configs/sweep_smoke.yaml --out"}
# CI builds the site (.ci/run, with --site-dir).
OTHER_COMMANDS = {*README_COMMANDS, "mkdocs build --strict"}


def blocks() -> list[tuple[str, int, str, str]]:
    """(page, line, info string, code) of every fenced block in the docs and the README."""
    found = []
    for page in [*sorted(DOCS.glob("*.md")), ROOT / "README.md"]:
        text = page.read_text()
        for match in FENCE.finditer(text):
            line = text.count("\n", 0, match.start()) + 1
            found.append((page.relative_to(ROOT).as_posix(), line, match.group(1).strip(), match.group(2)))
    return found


BLOCKS = blocks()


def of_language(language: str) -> list:
    return [
        pytest.param(code, f"{page}:{line}", id=f"{page}:{line}")
        for page, line, info, code in BLOCKS
        if info == language
    ]


def shown_by_a_test_or_ci(command: str) -> bool:
    words = command.split()
    if words[:2] in (["masp", "evaluate"], ["masp", "sweep"]) and words[-2] == "--out":
        return " ".join(words[:-1]) in EVALUATE_FORMS | SWEEP_FORMS
    return command in OTHER_COMMANDS


def test_the_docs_have_examples_in_known_fences():
    assert len(README_COMMANDS) == 2
    assert sum(info == "python" for _, _, info, _ in BLOCKS) >= 10
    unknown = [f"{page}:{line} ```{info}" for page, line, info, _ in BLOCKS if info not in LANGUAGES]
    assert not unknown, f"fences this test does not know: {unknown}"
    assert sum(info == NO_RUN for _, _, info, _ in BLOCKS) <= MAX_NO_RUN


@pytest.mark.parametrize(("code", "where"), of_language("python"))
def test_python_example_runs(code, where, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # an example that writes files writes them here ...
    (tmp_path / "configs").symlink_to(ROOT / "configs")  # ... and reads the shipped configs
    exec(compile(code, where, "exec"), {"__name__": "__docs__"})


@pytest.mark.parametrize(("code", "where"), of_language(NO_RUN))
def test_python_no_run_example_compiles(code, where):
    compile(code, where, "exec")


@pytest.mark.parametrize(("code", "where"), of_language("yaml"))
def test_yaml_example_parses(code, where):
    assert isinstance(parse_yaml(code), dict), where


@pytest.mark.parametrize(("code", "where"), of_language("bash"))
def test_shell_examples_are_commands_that_a_test_or_ci_runs(code, where):
    lines = [line.strip() for line in code.splitlines()]
    for command in [line for line in lines if line and not line.startswith("#")]:
        assert shown_by_a_test_or_ci(command), f"{where}: {command!r} is run by no test and not by CI"


def test_a_command_no_test_runs_is_refused():
    assert not shown_by_a_test_or_ci("masp evaluate --episodes 1000 --out results/paper")
    assert not shown_by_a_test_or_ci("masp train --config configs/paper.yaml")
    assert shown_by_a_test_or_ci("masp evaluate --methods nearest --episodes 2 --quiet --out somewhere")
    assert shown_by_a_test_or_ci("masp sweep --config configs/sweep_smoke.yaml --out somewhere")
    assert not shown_by_a_test_or_ci("masp sweep --config configs/sweep_fleet_mappo.yaml --out somewhere")


# Commands the docs and the README mention in their prose (a training run, a 1000-episode evaluation) take
# too long to run in a test; each must still be one that works as written: it parses, its env, methods and
# config are valid, and a benchmark script exists and takes every flag given. Placeholders (X.yaml, PATH) and
# names of a command without its arguments ("masp train", an error message that starts with one) are not.
PROSE_COMMAND = re.compile(r"`((?:masp|python benchmarks/\S+\.py|python examples/\S+\.py)(?: [^`]*)?)`")
PLACEHOLDER = re.compile(r"[A-Z]{2,}|\bX\b|<|…|\.\.\.|\{|\*")


def prose_commands() -> list:
    found = {}
    for page in [*sorted(DOCS.glob("*.md")), ROOT / "README.md"]:
        for match in PROSE_COMMAND.finditer(page.read_text()):
            command = " ".join(match.group(1).split())
            words = command.split()
            named_only = not any(w.startswith("--") for w in words) or words[-1] in ("--config", "--policy")
            if not named_only and not PLACEHOLDER.search(command.replace("--", "")):
                found.setdefault(command, f"{page.relative_to(ROOT)}")
    return [pytest.param(command, where, id=command[:80]) for command, where in found.items()]


def check_masp_command(command: str) -> None:
    from masp.cli import _evaluation_plan, build_parser, env_kwargs_from_args
    from masp.core.extras import MissingExtraError
    from masp.envs import shuttle_v0
    from masp.envs.shuttle import build_config
    from masp.train import check_config

    try:
        args = build_parser().parse_args(shlex.split(command)[1:])
    except SystemExit as exc:
        if exc.code == 0:  # --version, --help
            return
        raise AssertionError(f"{command!r} does not parse") from None
    if hasattr(args, "env_config"):
        kwargs = env_kwargs_from_args(args)
        if shuttle_v0.drives_on_network(kwargs):  # only the array core reads a road-network env's options
            shuttle_v0.parallel_env(**kwargs)
        else:
            build_config(**kwargs)
    if args.command == "evaluate":
        _evaluation_plan(args)
    if args.command == "train":
        try:
            check_config(args.config)
        except MissingExtraError as exc:  # an extra the README's test install leaves out (CI tests it elsewhere)
            assert "rllib" in str(exc), exc


def script_source(script: Path) -> str:
    """A script's text and that of the scripts beside it that it imports from (``from task_tables import ...``):
    options several benchmarks share are defined once, in one of them."""
    text = script.read_text()
    siblings = (script.parent / f"{name}.py" for name in re.findall(r"^\s*from (\w+) import", text, re.MULTILINE))
    return text + "".join(sibling.read_text() for sibling in siblings if sibling.is_file())


@pytest.mark.parametrize(("command", "where"), prose_commands())
def test_a_command_the_docs_mention_works_as_written(command, where):
    words = shlex.split(command)
    if words[0] == "masp":
        check_masp_command(command)
        return
    script = ROOT / words[1]
    assert script.is_file(), f"{where}: {words[1]} does not exist"
    source = script_source(script)
    for flag in (word.split("=")[0] for word in words[2:] if word.startswith("--")):
        assert f'"{flag}"' in source, f"{where}: {words[1]} takes no {flag}"


def test_a_stale_command_is_caught():
    with pytest.raises((AssertionError, ValueError, FileNotFoundError)):
        check_masp_command("masp evaluate --env-config configs/env/fleet_n4.yaml --methods dispatch")
    with pytest.raises(AssertionError):
        check_masp_command("masp evaluate --task fleet_n5")


def docs_check():
    """.ci/check_docs.py as a module; it needs mkdocs' markdown library, which the docs extra installs."""
    pytest.importorskip(
        "mkdocs", reason="the docs extra is not installed (pip install -e '.[docs]'); CI runs the check"
    )
    spec = importlib.util.spec_from_file_location("check_docs", ROOT / ".ci" / "check_docs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_docs_check_catches_a_fence_that_does_not_render():
    check = docs_check()
    source = "# Page\n\n```python no-run\nx = 1\n```\n\n## Between `it`\n\n```python\ny = 2\n```\n"
    extensions = ["pymdownx.highlight", "pymdownx.superfences"]
    broken = check.markdown.markdown(source, extensions=extensions)
    problems = check.page_problems("page.md", source, broken)
    assert any("heading ## 'Between it'" in problem for problem in problems), problems
    assert any("2 fenced blocks, but the page shows 1" in problem for problem in problems), problems
    fixed = source.replace("python no-run", NO_RUN)
    assert check.page_problems("page.md", fixed, check.markdown.markdown(fixed, extensions=extensions)) == []


def test_every_page_of_the_built_site_renders_as_its_markdown_says(tmp_path):
    check = docs_check()
    built = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet", "--site-dir", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert built.returncode == 0, built.stderr[-3000:]
    assert check.site_problems(tmp_path) == []


def test_the_readmes_cordeau_figures_name_the_set_and_budget_of_the_baselines_table():
    baselines = (DOCS / "baselines.md").read_text()
    rows = re.findall(r"^\| '(\w+)', [^|]*, 100 steps \| ([\d.]+%) \| ([\d.]+%)", baselines, re.MULTILINE)
    assert {name for name, _, _ in rows} == {"a", "b"}, rows
    readme = " ".join((ROOT / "README.md").read_text().split())
    claim = readme[readme.index("Cordeau's") :][:300]
    assert "100 search steps" in claim
    for name, mean, worst in rows:  # each set's mean and worst gap, in that order, after the set's name
        assert re.search(rf"'{name}'[^%]*{re.escape(mean)}[^%]*{re.escape(worst)}", claim), (name, mean, worst)
