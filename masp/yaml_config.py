"""Reading YAML config files with errors that name the file and the problem.

A config may start from another: ``extends: other.yaml`` (a path relative to the file that names it)
reads that file first and lays this one over it, section by section: mappings merge key by key, any
other value (a list, a number) replaces the base's.
"""

from __future__ import annotations

from pathlib import Path

import yaml


def load_yaml(path: str | Path) -> dict:
    return _load(Path(path), ())


def _load(path: Path, chain: tuple[Path, ...]) -> dict:
    """``chain``: the resolved files that extend this one, outermost first."""
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        where = f" (extended by {chain[-1]})" if chain else ""
        raise ValueError(f"config file {path} does not exist{where}") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping at the top level")
    if "extends" not in data:
        return data
    base = data.pop("extends")
    if not isinstance(base, str):
        raise ValueError(f"{path}: extends must name one YAML file, got {base!r}")
    chain = (*chain, path.resolve())
    base_path = (path.parent / base).resolve()
    if base_path in chain:
        raise ValueError(f"{path}: extends {base} makes a cycle ({' -> '.join(str(p) for p in (*chain, base_path))})")
    return _merge(_load(base_path, chain), data)


def _merge(base: dict, override: dict) -> dict:
    merged = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            value = _merge(merged[key], value)
        merged[key] = value
    return merged
