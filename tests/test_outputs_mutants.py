"""masp/core/outputs.py's details (docs/mutation.md): training curves' CSV columns and values exactly, the figure
only when panels are asked for; each refused output path's whole message; the marker's content; the temporary
names, and a live process's staging kept without signalling it. tests/test_outputs.py covers the folder moves."""

from __future__ import annotations

import json
import math
import os
import re
import socket
import subprocess
import sys
from pathlib import Path

import pytest

import masp
from masp.core import outputs
from masp.core.outputs import (
    MARKER,
    _number,
    atomic_write,
    check_masp_folder,
    check_output_file,
    check_output_folder,
    check_replaceable,
    empty_folder,
    is_masp_output,
    mark_output,
    remove_stale_staging,
    write_curves,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def exactly(message: str) -> str:
    return "^" + re.escape(message) + "$"


def test_curves_are_a_csv_of_every_numeric_key_and_a_figure(tmp_path):
    rows = [
        {"step": 1, "loss": 0.5, "phase": "bc", "note": "text"},
        {"step": 2, "loss": 0.25, "phase": "ppo", "extra": 3},
    ]
    write_curves(rows, tmp_path / "curves", x="step", panels=["loss"], phase="phase")
    assert (tmp_path / "curves.csv").read_text().splitlines() == ["extra,loss,step", ",0.5,1", "3,0.25,2"]
    assert (tmp_path / "curves.png").read_bytes().startswith(PNG_MAGIC)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["curves.csv", "curves.png"]


def test_the_figure_draws_the_panels_against_x_shaded_by_phase(tmp_path, monkeypatch):
    drawn = []
    monkeypatch.setattr(outputs, "_plot_curves", lambda *args: drawn.append(args) or args[1].write_bytes(b"png"))
    rows = [{"step": 1, "loss": 0.5, "stage": "bc"}]
    write_curves(rows, tmp_path / "curves", x="step", panels=["loss"], phase="stage")
    assert drawn == [(rows, drawn[0][1], "step", ["loss"], "stage")] and drawn[0][1].suffix == ".png"


def test_curves_keep_the_fields_named_and_draw_nothing_without_panels(tmp_path):
    rows = [{"step": 1, "loss": 0.5, "reward": 2.0}]
    write_curves(rows, tmp_path / "run" / "curves.csv", x="step", panels=[], fields=["step", "reward"])
    assert (tmp_path / "run" / "curves.csv").read_text().splitlines() == ["step,reward", "1,2.0"]
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["curves.csv"]


def test_no_records_write_nothing(tmp_path):
    write_curves([], tmp_path / "curves", x="step", panels=["loss"])
    assert list(tmp_path.iterdir()) == []


def test_a_records_value_reads_as_a_number_or_as_missing():
    assert _number("2.5") == 2.5 and _number(3) == 3.0 and _number(0) == 0.0
    assert math.isnan(_number(None)) and math.isnan(_number(""))


def test_many_records_are_drawn_with_their_moving_mean(tmp_path):
    rows = [{"step": k, "loss": 1.0 / (k + 1), "stage": "a" if k < 30 else "b"} for k in range(60)]
    rows[5]["loss"] = ""  # read back from a CSV: a missing value
    write_curves(rows, tmp_path / "curves", x="step", panels=["loss", "step", "loss"], phase="stage")
    assert (tmp_path / "curves.png").read_bytes().startswith(PNG_MAGIC)


# -- output paths checked before any work ------------------------------------------------------------


def test_a_file_where_the_folder_or_a_parent_should_be_is_named(tmp_path):
    (tmp_path / "taken").write_text("x")
    with pytest.raises(ValueError, match=exactly(f"output folder {tmp_path / 'taken'} is a file")):
        check_output_folder(tmp_path / "taken")
    with pytest.raises(
        ValueError, match=exactly(f"cannot create {tmp_path / 'taken' / 'out'}: {tmp_path / 'taken'} is a file")
    ):
        check_output_folder(tmp_path / "taken" / "out")


def test_a_folder_is_refused_when_it_cannot_be_written_into(tmp_path, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()
    real = os.access
    # as a read-only folder answers (root may write anywhere, so the answer is faked): W_OK is refused
    monkeypatch.setattr(
        os, "access", lambda path, mode: not (Path(path) == locked and mode & os.W_OK) and real(path, mode)
    )
    with pytest.raises(ValueError, match=exactly(f"output folder {locked} is not writable")):
        check_output_folder(locked)


def test_an_output_file_names_what_it_must_be_by_default(tmp_path):
    (tmp_path / "out.csv").mkdir()
    with pytest.raises(ValueError, match=exactly(f"--out {tmp_path / 'out.csv'} is a folder; name the file to write")):
        check_output_file(tmp_path / "out.csv", (".csv",))
    with pytest.raises(
        ValueError,
        match=exactly(f"--out must be a file ending in '.csv' or no suffix, got {str(tmp_path / 'x.txt')!r}"),
    ):
        check_output_file(tmp_path / "x.txt", (".csv", ""))
    assert check_output_file(tmp_path / "plain", (".csv", "")) == tmp_path / "plain"


def test_someone_elses_folder_is_refused_unless_forced(tmp_path):
    out = tmp_path / "results"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    for check in (check_masp_folder, check_replaceable):
        with pytest.raises(
            ValueError, match=exactly(f"{out} holds files masp did not write; pass --force to replace it")
        ):
            check(out)
        assert check(out, force=True) == out


def test_the_marker_names_what_wrote_the_folder_and_masps_version(tmp_path):
    mark_output(tmp_path / "out", "masp evaluate")
    assert json.loads((tmp_path / "out" / MARKER).read_text()) == {
        "format": "masp-output",
        "written_by": "masp evaluate",
        "masp_version": masp.__version__,
    }
    assert is_masp_output(tmp_path / "out")


def test_empty_folder_clears_a_folder_masp_wrote_and_refuses_anyone_elses(tmp_path):
    run = tmp_path / "runs" / "a" / "run"
    assert empty_folder(run, "masp train") == run  # made, parents too
    (run / "old.csv").write_text("old")
    empty_folder(run, "masp train")
    assert sorted(p.name for p in run.iterdir()) == [MARKER]
    assert json.loads((run / MARKER).read_text())["written_by"] == "masp train"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match=exactly(f"{mine} holds files masp did not write; pass --force to replace it")):
        empty_folder(mine, "masp train")
    assert (mine / "notes.txt").read_text() == "mine"
    empty_folder(mine, "masp train", force=True)
    assert sorted(p.name for p in mine.iterdir()) == [MARKER]


# -- temporary names and the processes that own them -------------------------------------------------


def test_temporary_names_hold_a_clean_host_name_and_the_process(monkeypatch):
    monkeypatch.setattr(socket, "gethostname", lambda: "node_7.cluster")
    assert outputs._host() == "node-7-cluster"
    assert outputs._staging_prefix(Path("/x/results")) == f".results.node-7-cluster.{os.getpid()}."
    monkeypatch.setattr(socket, "gethostname", lambda: "a" * 50)
    assert outputs._host() == "a" * 40
    monkeypatch.setattr(socket, "gethostname", lambda: "")
    assert outputs._host() == "host"


SLEEPER = """
import signal, time
for name in ("SIGHUP", "SIGINT", "SIGTERM", "SIGUSR1", "SIGUSR2"):
    signal.signal(getattr(signal, name), signal.SIG_DFL)
print("ready", flush=True)
time.sleep(60)
"""


def test_a_live_process_staging_is_kept_and_left_running(tmp_path):
    out = tmp_path / "results"
    # default dispositions: a signal sent would end it, even under nohup (which ignores SIGHUP)
    sleeper = subprocess.Popen([sys.executable, "-c", SLEEPER], stdout=subprocess.PIPE, text=True)
    try:
        assert sleeper.stdout.readline().strip() == "ready"
        staging = tmp_path / f".results.{outputs._host()}.{sleeper.pid}.abc123.partial"
        staging.mkdir()
        assert remove_stale_staging(out) == []
        assert staging.is_dir()
        with pytest.raises(subprocess.TimeoutExpired):  # asked whether it runs, never signalled: it runs on
            sleeper.wait(timeout=1)
    finally:
        sleeper.kill()
        sleeper.wait()


def test_a_staging_folder_of_another_users_process_is_kept(tmp_path, monkeypatch):
    staging = tmp_path / f".results.{outputs._host()}.{os.getpid() + 1}.abc123.partial"
    staging.mkdir()

    def not_permitted(pid, signal):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "kill", not_permitted)
    assert remove_stale_staging(tmp_path / "results") == [] and staging.is_dir()


def test_host_names_keep_their_letters_and_case(monkeypatch):
    monkeypatch.setattr(socket, "gethostname", lambda: "Node_7.Cluster")
    assert outputs._host() == "Node-7-Cluster"


def test_a_file_is_written_beside_its_target_under_a_staging_name_even_in_new_folders(tmp_path):
    seen = []
    path = tmp_path / "new" / "deeper" / "model.zip"
    atomic_write(path, lambda tmp: seen.append(tmp) or tmp.write_bytes(b"whole"))
    assert path.read_bytes() == b"whole"
    assert seen[0].parent == path.parent and seen[0].name.startswith(outputs._staging_prefix(path))
    assert seen[0].name.endswith(".partial.zip") and not seen[0].exists()


def test_a_failed_write_that_removed_its_temporary_file_keeps_its_own_error(tmp_path):
    def remove_then_fail(tmp: Path) -> None:
        tmp.unlink()
        raise ValueError("the writer's own error")

    with pytest.raises(ValueError, match=exactly("the writer's own error")):
        atomic_write(tmp_path / "model.zip", remove_then_fail)
    assert list(tmp_path.iterdir()) == []


def test_a_stale_previous_folder_beside_new_results_is_removed_not_moved_back(tmp_path):
    out = tmp_path / "results"
    out.mkdir()
    (out / "table.md").write_text("new")
    previous = tmp_path / f".results.{outputs._host()}.{dead_pid()}.k1l2.previous"
    (previous / "results").mkdir(parents=True)
    (previous / "results" / "table.md").write_text("old")
    assert remove_stale_staging(out) == [previous]  # killed after both moves, before removing the old results
    assert (out / "table.md").read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_cleaning_up_goes_on_when_another_process_cleans_too(tmp_path, monkeypatch):
    out = tmp_path / "last.pt"
    left = tmp_path / f".last.pt.{outputs._host()}.{dead_pid()}.a1b2.partial.pt"
    left.write_bytes(b"half")
    folder = tmp_path / f".last.pt.{outputs._host()}.{dead_pid()}.c3d4.partial"
    (folder / "sub").mkdir(parents=True)
    real_in_use, real_rmdir = outputs._in_use, os.rmdir

    def removed_meanwhile(host: str, pid: int) -> bool:
        left.unlink(missing_ok=True)  # another masp run removes the same leftover first
        return real_in_use(host, pid)

    def busy(path, *args, **kwargs):
        raise OSError(16, "Device or resource busy")

    monkeypatch.setattr(outputs, "_in_use", removed_meanwhile)
    monkeypatch.setattr(os, "rmdir", busy)  # a folder that cannot be removed is left, and the run goes on
    assert sorted(remove_stale_staging(out)) == sorted([left, folder])
    monkeypatch.setattr(os, "rmdir", real_rmdir)


def dead_pid() -> int:
    done = subprocess.Popen([sys.executable, "-c", "pass"])
    done.wait()
    return done.pid
