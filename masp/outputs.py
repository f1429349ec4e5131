"""Writing results so that a folder is always one run's, never a mix of two, and a file never half written.

A command that writes a folder of results builds it beside the target under a temporary name and
moves it into place only when everything is written; a failure or a kill before then leaves the
previous results as they were. The temporary folder is made first, so an output that cannot be
written is reported before any long work starts. A single file is written the same way (``atomic_write``),
and training curves are one CSV and one PNG (``write_curves``).
"""

from __future__ import annotations

import csv
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path


def check_output_folder(out: str | Path) -> Path:
    """``out`` as a Path, or a ValueError when it cannot become a results folder."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"output folder {out} is a file")
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ValueError(f"cannot create output folder {out}: {parent} is a file")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise ValueError(f"cannot create output folder {out}: {parent} is not writable")
            break
    return out


@contextmanager
def replacing_folder(out: str | Path) -> Iterator[Path]:
    """Yield an empty temporary folder that replaces ``out`` once the block ends without error."""
    out = check_output_folder(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".partial"))
        umask = os.umask(0)
        os.umask(umask)
        staging.chmod(0o777 & ~umask)  # mkdtemp makes it private; the results folder is an ordinary one
    except OSError as exc:
        raise ValueError(f"cannot create output folder {out}: {exc.strerror}") from None
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    previous = None
    if out.exists():
        previous = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".previous"))
        os.replace(out, previous / out.name)
    os.replace(staging, out)
    if previous is not None:
        shutil.rmtree(previous, ignore_errors=True)


def atomic_write(path: str | Path, write: Callable[[Path], None]) -> Path:
    """``write(tmp)`` into a temporary file beside ``path``, then move it into place: a failure or a kill
    never leaves a half-written ``path`` (the previous one stays as it was)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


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
