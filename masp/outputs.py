"""Writing result folders so that a folder is always one run's, never a mix of two.

A command that writes a folder of results builds it beside the target under a temporary name and
moves it into place only when everything is written; a failure or a kill before then leaves the
previous results as they were. The temporary folder is made first, so an output that cannot be
written is reported before any long work starts.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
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
