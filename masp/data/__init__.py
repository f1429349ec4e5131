"""Files shipped with masp: reference traces, the paper's logged episodes, DARP benchmark instances."""

import json
from importlib.resources import files
from pathlib import Path

DATA_DIR = Path(str(files(__name__)))
REFERENCE_TRACES = DATA_DIR / "spec" / "reference_traces.json"
PAPER_EPISODES = DATA_DIR / "spec" / "paper_episodes.json"
DARP_DIR = DATA_DIR / "darp"
PRETRAINED_MODELS = DATA_DIR / "pretrained" / "models.json"


def data_path(relative: str) -> Path:
    """A shipped file or folder, e.g. ``data_path("darp/bks.csv")``; FileNotFoundError if it is missing.

    Raising (rather than returning a path that does not exist) makes a broken install fail loudly
    instead of letting tests or benchmarks that need the data skip or read nothing.
    """
    path = DATA_DIR / relative
    if not path.exists():
        raise FileNotFoundError(f"masp data {relative!r} is missing: expected it at {path} (shipped in masp/data)")
    return path


def _pretrained_entry(name: str, method: str) -> dict:
    """The entry of ``models.json`` keyed ``name``, or whose ``name`` is ``name`` (the models of two methods for
    one task share a name, ``mappo:pretrained:fleet_n4`` and ``adp:pretrained:fleet_n4``, under two keys), for
    ``method``."""
    models = json.loads(PRETRAINED_MODELS.read_text())
    for key, model in models.items():
        if name in (key, model.get("name")) and model["method"] == method:
            return model
    known = ", ".join(f"{model['method']}:pretrained:{shipped}" for shipped, model in models.items())
    raise ValueError(f"no pretrained {method} model {name!r}; shipped: {known}")


def pretrained_model(name: str, method: str) -> Path:
    """The shipped model ``name`` (``pretrained:NAME`` on the command line) for ``method``; ValueError naming
    the ones there are when it is not shipped or is a model of another method."""
    return data_path(f"pretrained/{_pretrained_entry(name, method)['file']}")


def pretrained_env(name: str, method: str) -> dict:
    """The env options the shipped model ``name`` acts in over its task's (its action interface), if any."""
    return dict(_pretrained_entry(name, method).get("env", {}))
