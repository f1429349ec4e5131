"""Files shipped with masp: reference traces, the paper's logged episodes, DARP benchmark instances."""

from importlib.resources import files
from pathlib import Path

DATA_DIR = Path(str(files(__name__)))
REFERENCE_TRACES = DATA_DIR / "spec" / "reference_traces.json"
PAPER_EPISODES = DATA_DIR / "spec" / "paper_episodes.json"
DARP_DIR = DATA_DIR / "darp"


def data_path(relative: str) -> Path:
    """A shipped file or folder, e.g. ``data_path("darp/bks.csv")``; FileNotFoundError if it is missing.

    Raising (rather than returning a path that does not exist) makes a broken install fail loudly
    instead of letting tests or benchmarks that need the data skip or read nothing.
    """
    path = DATA_DIR / relative
    if not path.exists():
        raise FileNotFoundError(f"masp data {relative!r} is missing: expected it at {path} (shipped in masp/data)")
    return path
