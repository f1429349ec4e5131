"""masp.core.outputs: a results folder is replaced only when masp wrote it, whole or not at all; a file is never half
written; what a killed run left beside an output is cleaned by the next run, and never what a live one uses."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from masp.core import outputs
from masp.core.outputs import (
    MARKER,
    atomic_write,
    check_output_file,
    check_output_folder,
    is_masp_output,
    remove_stale_staging,
    replacing_folder,
)


def write_results(out: Path, text: str, **kwargs) -> None:
    with replacing_folder(out, **kwargs) as staging:
        (staging / "table.md").write_text(text)


def contents(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def dead_pid() -> int:
    """The id of a process that has ended (its own name is what a killed run's temporary names hold)."""
    done = subprocess.Popen([sys.executable, "-c", "pass"])
    done.wait()
    return done.pid


def staging_name(out: Path, pid: int, kind: str) -> Path:
    return out.parent / f".{out.name}.{outputs._host()}.{pid}.k1l2d3x4.{kind}"


# -- what masp may replace --------------------------------------------------------------------------


def test_a_folder_of_someone_elses_files_is_refused_untouched_unless_forced(tmp_path):
    out = tmp_path / "results"
    out.mkdir()
    (out / "thesis.tex").write_text("my own work")
    with pytest.raises(ValueError, match=rf"^{out} holds files masp did not write; pass --force to replace it$"):
        write_results(out, "new")
    assert contents(out) == {"thesis.tex": b"my own work"}
    assert [p.name for p in tmp_path.iterdir()] == ["results"]  # refused before anything was staged
    write_results(out, "new", force=True)
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "table.md"]


def test_an_empty_folder_or_one_masp_wrote_is_replaced_and_carries_the_marker(tmp_path):
    out = tmp_path / "results"
    out.mkdir()
    write_results(out, "first", written_by="masp evaluate")
    assert is_masp_output(out)
    assert json.loads((out / MARKER).read_text())["written_by"] == "masp evaluate"
    (out / "stale.md").write_text("from the first run")
    write_results(out, "second")
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "table.md"]
    assert (out / "table.md").read_text() == "second"


def test_a_marker_that_is_not_masps_does_not_count(tmp_path):
    out = tmp_path / "results"
    out.mkdir()
    (out / MARKER).write_text('{"format": "something else"}')
    (out / "data.csv").write_text("1,2")
    with pytest.raises(ValueError, match="masp did not write"):
        write_results(out, "new")
    assert (out / "data.csv").read_text() == "1,2"


def test_the_folder_holding_the_current_one_is_never_replaced(tmp_path, monkeypatch):
    out = tmp_path / "results"
    write_results(out, "first")
    (out / "inside").mkdir()
    monkeypatch.chdir(out / "inside")
    for force in (False, True):
        with pytest.raises(ValueError, match="holds the current folder"):
            write_results(out, "second", force=force)
    assert (out / "table.md").read_text() == "first"


# -- a failure or an interrupt keeps the previous results, and leaves nothing behind ---------------


@pytest.mark.parametrize("error", [KeyboardInterrupt, SystemExit, ValueError])
def test_an_interrupted_or_failed_run_leaves_the_previous_results_and_no_staging(tmp_path, error):
    out = tmp_path / "results"
    write_results(out, "first")
    before = contents(out)
    with pytest.raises(error):
        with replacing_folder(out) as staging:
            (staging / "table.md").write_text("half of the second")
            raise error()
    assert contents(out) == before
    assert [p.name for p in tmp_path.iterdir()] == ["results"]


@pytest.mark.parametrize("error", [KeyboardInterrupt, ValueError])
def test_an_interrupted_atomic_write_keeps_the_previous_file_and_no_temporary(tmp_path, error):
    path = tmp_path / "model.zip"
    path.write_bytes(b"previous")

    def half_then_interrupted(tmp: Path) -> None:
        tmp.write_bytes(b"half")
        raise error()

    with pytest.raises(error):
        atomic_write(path, half_then_interrupted)
    assert path.read_bytes() == b"previous"
    assert [p.name for p in tmp_path.iterdir()] == ["model.zip"]


def test_atomic_write_gives_files_the_ordinary_mode_and_the_target_suffix(tmp_path):
    old = os.umask(0o022)
    try:
        seen = []
        path = atomic_write(tmp_path / "curves.csv", lambda tmp: seen.append(tmp.name) or tmp.write_text("a,b\n"))
        plain = tmp_path / "plain.csv"
        plain.write_text("a,b\n")
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == plain.stat().st_mode & 0o777 == 0o644
    assert seen[0].endswith(".csv")  # SB3, matplotlib and PIL choose the format by the name's suffix


# -- what a killed run left is cleaned by the next, never what a live one uses ----------------------

HOLD = """
import sys, time
from masp.core.outputs import replacing_folder
with replacing_folder(sys.argv[1]) as staging:
    (staging / "half.md").write_text("half")
    print("ready", flush=True)
    time.sleep(60)
"""


def start_holding(out: Path) -> subprocess.Popen:
    """A masp process half way through writing ``out`` (its staging folder is in use)."""
    process = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(HOLD), str(out)], stdout=subprocess.PIPE, text=True, cwd=Path.cwd()
    )
    assert process.stdout.readline().strip() == "ready"
    return process


def staged(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith((".partial", ".previous")))


def test_a_killed_runs_staging_is_removed_by_the_next_run_and_a_live_ones_is_kept(tmp_path):
    out = tmp_path / "results"
    write_results(out, "first")
    live = start_holding(out)
    try:
        live_staging = staged(tmp_path)
        killed = start_holding(out)
        killed.kill()
        killed.wait()
        assert len(staged(tmp_path)) == 2
        assert (out / "table.md").read_text() == "first"  # the kill left the previous results whole
        (tmp_path / ".results.mine.partial").mkdir()  # not a name masp makes: never touched
        write_results(out, "second")
        assert staged(tmp_path) == sorted([".results.mine.partial", *live_staging])
        assert (out / "table.md").read_text() == "second"
    finally:
        live.kill()
        live.wait()


def test_a_kill_between_the_two_moves_gets_the_previous_results_back(tmp_path):
    out = tmp_path / "results"
    write_results(out, "first")
    previous = staging_name(out, dead_pid(), "previous")
    previous.mkdir()
    out.rename(previous / out.name)  # killed after moving the old folder aside, before moving the new one in
    with pytest.raises(KeyboardInterrupt):
        with replacing_folder(out):
            raise KeyboardInterrupt
    assert (out / "table.md").read_text() == "first"
    assert [p.name for p in tmp_path.iterdir()] == ["results"]


def test_a_killed_atomic_writes_temporary_file_is_removed_by_the_next_write(tmp_path):
    path = tmp_path / "last.pt"
    left = tmp_path / f".last.pt.{outputs._host()}.{dead_pid()}.a1b2c3d4.partial.pt"
    left.write_bytes(b"half a checkpoint")
    alive = tmp_path / f".last.pt.{outputs._host()}.{os.getpid()}.a1b2c3d4.partial.pt"
    alive.write_bytes(b"being written")
    elsewhere = tmp_path / f".last.pt.another-host.{dead_pid()}.a1b2c3d4.partial.pt"  # a shared disk's other host
    elsewhere.write_bytes(b"perhaps being written")
    other = tmp_path / ".last.pt.notes"
    other.write_text("someone's")
    atomic_write(path, lambda tmp: tmp.write_bytes(b"whole"))
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([path.name, alive.name, elsewhere.name, other.name])
    assert remove_stale_staging(path) == []


# -- paths checked before any work -------------------------------------------------------------------


def test_output_files_are_checked_for_what_they_name(tmp_path):
    (tmp_path / "folder.gif").mkdir()
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(ValueError, match=r"^--out \S+folder.gif is a folder; name the GIF file to write$"):
        check_output_file(tmp_path / "folder.gif", (".gif",), what="GIF file")
    with pytest.raises(ValueError, match=r"^--out must be a GIF file ending in '.gif', got '\S+episode.png'$"):
        check_output_file(tmp_path / "episode.png", (".gif",), what="GIF file")
    with pytest.raises(ValueError, match=r"a_file is a file$"):
        check_output_file(tmp_path / "a_file" / "episode.gif", (".gif",), what="GIF file")
    assert check_output_file(tmp_path / "new" / "episode.gif", (".gif",)) == tmp_path / "new" / "episode.gif"


def test_a_folder_that_cannot_be_written_is_refused(tmp_path, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda path, mode: Path(path) != locked and real(path, mode))  # as if read-only
    with pytest.raises(ValueError, match=rf"^output folder {locked} is not writable$"):
        check_output_folder(locked)
    with pytest.raises(ValueError, match=rf"^cannot create {locked}/sub/out: {locked} is not writable$"):
        check_output_folder(locked / "sub" / "out")
    with pytest.raises(ValueError, match="is not writable"):
        check_output_file(locked / "episode.gif", (".gif",))


# -- checkpoints are written atomically ----------------------------------------------------------------


def half_a_save_then_killed(obj, file) -> None:
    with open(file, "wb") as handle:
        handle.write(b"half a checkpoint")
    raise KeyboardInterrupt


@pytest.mark.parametrize("which", ["mappo", "rllib"])
def test_a_checkpoint_interrupted_while_saved_leaves_the_previous_one_whole(tmp_path, monkeypatch, which):
    torch = pytest.importorskip("torch")
    from masp.algos.mappo.checkpoint import write_checkpoint
    from masp.algos.rllib.policy import POLICY_FILE, write_policy

    def save():
        if which == "mappo":
            write_checkpoint(tmp_path / "last.pt", {"config": {}, "history": []})
        else:
            write_policy(tmp_path, {"0.weight": torch.zeros(1)}, {"obs_dim": 1})

    save()
    path = tmp_path / ("last.pt" if which == "mappo" else POLICY_FILE)
    before = path.read_bytes()
    monkeypatch.setattr(torch, "save", half_a_save_then_killed)
    with pytest.raises(KeyboardInterrupt):
        save()
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


def test_an_sb3_model_saves_through_atomic_write_to_exactly_the_named_file(tmp_path):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from masp.core.checkpoints import load_ppo
    from masp.envs.gym import ShuttleGymEnv

    model = PPO("MlpPolicy", ShuttleGymEnv(), n_steps=64, batch_size=64, device="cpu")
    path = atomic_write(tmp_path / "stage_0_ppo.zip", model.save)
    assert [p.name for p in tmp_path.iterdir()] == ["stage_0_ppo.zip"]  # SB3 added no second .zip
    loaded = load_ppo(path).policy.state_dict()
    assert all((loaded[name] == weights).all() for name, weights in model.policy.state_dict().items())
