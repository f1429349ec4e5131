"""Writing results so that a folder is always one run's, never a mix of two, a file never half written,
and nothing masp did not write is ever replaced.

A command that writes a folder of results builds it beside the target under a temporary name and
moves it into place only when everything is written; a failure or a kill before then leaves the
previous results as they were. The temporary folder is made first, so an output that cannot be
written is reported before any long work starts. A single file is written the same way (``atomic_write``),
and training curves are one CSV and one PNG (``write_curves``).

Every folder masp writes carries a marker file (``MARKER``, a small JSON naming what wrote it). A folder is
replaced only when it is absent, empty or carries the marker; any other is refused unless ``force``
(``--force``). The temporary names hold the host and process that made them (``.NAME.HOST.PID.RANDOM.partial``
and ``.previous``), so the next run that writes the same output removes those a killed run left behind,
and never one still in use.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import shutil
import socket
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

MARKER = ".masp-output"
MARKER_FORMAT = "masp-output"


def check_output_folder(out: str | Path) -> Path:
    """``out`` as a Path, or a ValueError when it cannot become a folder masp writes into: it, or else its
    nearest existing parent, must be a folder this user can write."""
    out = Path(out)
    for folder in (out, *out.parents):
        if not folder.exists():
            continue
        if not folder.is_dir():
            raise ValueError(
                f"output folder {out} is a file" if folder == out else f"cannot create {out}: {folder} is a file"
            )
        if not os.access(folder, os.W_OK | os.X_OK):
            raise ValueError(
                f"output folder {out} is not writable"
                if folder == out
                else f"cannot create {out}: {folder} is not writable"
            )
        break
    return out


def check_output_file(out: str | Path, suffixes: Sequence[str], what: str = "file", flag: str = "--out") -> Path:
    """``out`` as a Path, or a ValueError when it cannot become the file it names: a folder, a suffix not in
    ``suffixes`` ("" for none), a parent that is a file or cannot be written."""
    out = Path(out)
    if out.is_dir():
        raise ValueError(f"{flag} {out} is a folder; name the {what} to write")
    if out.suffix not in suffixes:  # in these letters: a reader may add its own suffix to another spelling
        endings = " or ".join(repr(s) if s else "no suffix" for s in suffixes)
        raise ValueError(f"{flag} must be a {what} ending in {endings}, got {str(out)!r}")
    check_output_folder(out.parent)
    return out


def is_masp_output(folder: str | Path) -> bool:
    """Whether ``folder`` carries the marker of a folder masp wrote."""
    try:
        marker = json.loads((Path(folder) / MARKER).read_text())
    except (OSError, ValueError):
        return False
    return isinstance(marker, dict) and marker.get("format") == MARKER_FORMAT


def mark_output(folder: str | Path, written_by: str) -> None:
    """Put the marker into ``folder`` (made if missing): masp may replace it later."""
    from masp import __version__

    marker = {"format": MARKER_FORMAT, "written_by": written_by, "masp_version": __version__}
    atomic_write(Path(folder) / MARKER, lambda tmp: tmp.write_text(json.dumps(marker) + "\n"))


def check_masp_folder(out: str | Path, force: bool = False) -> Path:
    """``out`` as a Path, or a ValueError unless masp may write over what it holds: absent, empty, carrying
    the marker, or ``force``."""
    out = check_output_folder(out)
    if not force and out.is_dir() and not is_masp_output(out) and any(out.iterdir()):
        raise ValueError(f"{out} holds files masp did not write; pass --force to replace it")
    return out


def check_replaceable(out: str | Path, force: bool = False) -> Path:
    """``check_masp_folder``, and never a folder that holds the current one (it would move from under us)."""
    out = check_masp_folder(out, force)
    if out.is_dir() and Path.cwd().resolve().is_relative_to(out.resolve()):
        raise ValueError(f"{out} holds the current folder; masp will not replace it")
    return out


def empty_folder(out: str | Path, written_by: str, force: bool = False) -> Path:
    """Make ``out`` an empty marked folder (its contents removed), after ``check_replaceable``."""
    out = check_replaceable(out, force)
    if out.is_dir():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    mark_output(out, written_by)
    return out


@contextmanager
def replacing_folder(out: str | Path, force: bool = False, written_by: str = "masp") -> Iterator[Path]:
    """Yield an empty temporary folder that replaces ``out`` once the block ends without error; ``out`` must
    be replaceable (``check_replaceable``), which is checked before anything is written."""
    out = check_replaceable(out, force)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_staging(out)
        staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=_staging_prefix(out), suffix=".partial"))
        staging.chmod(0o777 & ~_umask())  # mkdtemp makes it private; the results folder is an ordinary one
    except OSError as exc:
        raise ValueError(f"cannot create output folder {out}: {exc.strerror}") from None
    try:
        mark_output(staging, written_by)
        yield staging
    except BaseException:  # a Ctrl-C too: the staged folder must not stay behind
        shutil.rmtree(staging, ignore_errors=True)
        raise
    previous = None
    if out.exists():
        previous = Path(tempfile.mkdtemp(dir=out.parent, prefix=_staging_prefix(out), suffix=".previous"))
        os.replace(out, previous / out.name)
    os.replace(staging, out)
    if previous is not None:
        shutil.rmtree(previous, ignore_errors=True)


def atomic_write(path: str | Path, write: Callable[[Path], None]) -> Path:
    """``write(tmp)`` into a temporary file beside ``path``, then move it into place: a failure or a kill
    never leaves a half-written ``path`` (the previous one stays as it was). The temporary name ends in
    ``path``'s suffix (SB3's ``save`` and matplotlib go by it); the file gets the ordinary mode."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_staging(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=_staging_prefix(path), suffix=f".partial{path.suffix}")
    os.close(fd)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private (0600); a written file is an ordinary one
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:40] or "host"


def _staging_prefix(out: Path) -> str:
    return f".{out.name}.{_host()}.{os.getpid()}."


def _staging_names(out: Path) -> re.Pattern:
    """The temporary names that ``replacing_folder`` and ``atomic_write`` make beside ``out``."""
    name, suffix = re.escape(out.name), re.escape(out.suffix)
    return re.compile(
        rf"\.{name}\.(?P<host>[A-Za-z0-9-]+)\.(?P<pid>\d+)\.[a-z0-9_]+\.(partial|previous|partial{suffix})"
    )


def _in_use(host: str, pid: int) -> bool:
    """Whether the process that made a temporary name may still be writing it (another host's: maybe)."""
    if host != _host() or os.name != "posix":  # no way to tell
        return True
    try:
        os.kill(pid, 0)  # signal 0: only asks whether the process exists
    except ProcessLookupError:
        return False
    except OSError:  # it exists, as another user's
        return True
    return True


def remove_stale_staging(out: str | Path) -> list[Path]:
    """Remove the temporary folders and files beside ``out`` that a killed masp left (their process is gone);
    a ``.previous`` folder whose ``out`` is missing (a kill between the two moves) is moved back first."""
    out = Path(out)
    pattern, removed = _staging_names(out), []
    try:
        entries = list(out.parent.iterdir())
    except OSError:
        return removed
    for entry in entries:
        match = pattern.fullmatch(entry.name)
        if match is None or _in_use(match["host"], int(match["pid"])):
            continue
        kept = entry / out.name
        if entry.name.endswith(".previous") and not out.exists() and kept.is_dir():
            os.replace(kept, out)  # the previous results, moved aside by a run killed before the new ones moved in
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
        removed.append(entry)
    return removed


def write_curves(
    rows: Sequence[dict],
    stem: str | Path,
    x: str,
    panels: Sequence[str],
    fields: Sequence[str] | None = None,
    phase: str | None = None,
) -> None:
    """Training records as ``stem.csv`` (columns ``fields``; by default every numeric key, sorted) and
    ``stem.png``: one panel per key of ``panels`` against ``x``, with a moving mean where the points are
    many, and the runs of equal ``phase`` values (e.g. a stage's algorithm) shaded and named."""
    if not rows:
        return
    stem = Path(stem)
    if fields is None:
        fields = sorted({k for row in rows for k, v in row.items() if isinstance(v, int | float)})

    def write_csv(tmp: Path) -> None:
        with open(tmp, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=fields, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(rows)

    atomic_write(stem.with_suffix(".csv"), write_csv)
    if panels:
        atomic_write(stem.with_suffix(".png"), lambda tmp: _plot_curves(rows, tmp, x, panels, phase))


def _number(value) -> float:
    """A record's value as a float (rows read back from a CSV hold strings; "" is a missing value)."""
    return math.nan if value is None or value == "" else float(value)


def _plot_curves(rows: Sequence[dict], png: Path, x: str, panels: Sequence[str], phase: str | None) -> None:
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = min(len(panels), 2)
    fig, axes = plt.subplots(
        math.ceil(len(panels) / columns),
        columns,
        figsize=(5.5 * columns, 3.6 * math.ceil(len(panels) / columns)),
        squeeze=False,
    )
    xs = np.array([_number(row.get(x)) for row in rows])
    for ax, key in zip(axes.flat, panels):
        ys = np.array([_number(row.get(key)) for row in rows])
        known = ~np.isnan(ys)  # records without episodes have no episode statistics
        ax.plot(xs[known], ys[known], lw=1, alpha=0.35)
        window = max(1, int(known.sum()) // 20)  # per-update means are noisy: show the trend too
        if window > 1:
            ax.plot(
                xs[known][window - 1 :],
                np.convolve(ys[known], np.ones(window) / window, mode="valid"),
                lw=2,
                label=f"mean of {window} records",
            )
            ax.legend(fontsize=8)
        if phase is not None:
            _shade_phases(ax, xs, [row[phase] for row in rows])
        ax.set_xlabel(x)
        ax.set_title(key, fontsize=10)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(panels) :]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(png, dpi=100, format="png")
    plt.close(fig)


def _shade_phases(ax, xs, phases: list) -> None:
    """Shade each run of records with the same phase, coloured and named by that phase."""
    names = list(dict.fromkeys(phases))
    start = 0
    for end in range(1, len(phases) + 1):
        if end == len(phases) or phases[end] != phases[start]:
            colour = f"C{1 + names.index(phases[start]) % 9}"
            ax.axvspan(xs[start], xs[end - 1], color=colour, alpha=0.1)
            ax.text(xs[start], 1, str(phases[start]), transform=ax.get_xaxis_transform(), fontsize=7, va="top")
            start = end
