"""Which optional extra each job needs, and a one-line error naming it when it is not installed.

``pip install masp`` is the environment alone; every other job is an extra (``pyproject.toml``). A
command checks its extra before any work, so a missing one reads ``masp evaluate needs the 'eval'
extra (pandas missing): pip install 'masp[eval]'`` instead of an ImportError from deep inside.
"""

from __future__ import annotations

import importlib.util

# extra -> the modules it brings that masp imports
EXTRAS = {
    "eval": ("pandas", "scipy", "matplotlib", "yaml", "rich", "tqdm"),
    "darp": ("ortools",),
    "learn": ("torch", "stable_baselines3", "supersuit", "yaml", "tqdm"),
    "gail": ("imitation", "torch", "stable_baselines3"),
    "render": ("PIL", "matplotlib", "yaml"),
    "ray": ("ray",),
    "city": ("pyrosm", "geopandas"),
    # ray[rllib]'s own extras (dm-tree, lz4, ormsgpack): RLlib imports them, plain ray does not
    "rllib": ("ray", "tree", "lz4", "ormsgpack", "torch", "yaml"),
}


class MissingExtraError(ImportError):
    """An optional extra a job needs is not installed."""


def require(extra: str, job: str) -> None:
    """Raise ``MissingExtraError`` naming ``job``, the extra and the install command unless it is installed."""
    missing = [module for module in EXTRAS[extra] if importlib.util.find_spec(module) is None]
    if missing:
        raise MissingExtraError(
            f"{job} needs the '{extra}' extra ({', '.join(missing)} missing): pip install 'masp[{extra}]'"
        )
