"""Reading YAML config files and command-line values, with errors that name the file and the problem.

Values are resolved by the YAML 1.2 core schema, not PyYAML's YAML 1.1 default, so what a user typed
is what runs: ``010`` is ten (not octal eight), ``yes``/``on`` stay strings, ``1:30`` is not ninety,
``1e9`` is a number. Integers may group digits with underscores (``300_000``), as Python's do.

A config may start from another: ``extends: other.yaml`` (a path relative to the file that names it)
reads that file first and lays this one over it, section by section: mappings merge key by key, any
other value (a list, a number) replaces the base's.
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml


class CoreSchemaLoader(yaml.SafeLoader):
    """PyYAML's safe loader with the YAML 1.2 core schema's implicit types (bool, int, float, null)."""


CoreSchemaLoader.yaml_implicit_resolvers = {
    first: [
        (tag, regexp)
        for tag, regexp in resolvers
        if tag not in ("tag:yaml.org,2002:bool", "tag:yaml.org,2002:int", "tag:yaml.org,2002:float")
    ]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
for _tag, _pattern, _first in (
    ("tag:yaml.org,2002:bool", r"^(?:true|True|TRUE|false|False|FALSE)$", "tTfF"),
    ("tag:yaml.org,2002:int", r"^(?:[-+]?[0-9]+(?:_[0-9]+)*|0o[0-7]+|0x[0-9a-fA-F]+)$", "-+0123456789"),
    (
        "tag:yaml.org,2002:float",
        r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$",
        "-+.0123456789",
    ),
):
    CoreSchemaLoader.add_implicit_resolver(_tag, re.compile(_pattern), list(_first))


def _construct_core_int(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> int:
    text = loader.construct_scalar(node)
    if text.startswith("0o"):
        return int(text[2:], 8)
    if text.startswith("0x"):
        return int(text[2:], 16)
    return int(text, 10)  # a leading zero is decimal in YAML 1.2; int() also reads 300_000


CoreSchemaLoader.add_constructor("tag:yaml.org,2002:int", _construct_core_int)


def parse_yaml(text: str):
    """One YAML document under the core schema (``yaml.YAMLError`` when it is not valid YAML)."""
    return yaml.load(text, Loader=CoreSchemaLoader)


def load_yaml(path: str | Path) -> dict:
    """A config file, or a shipped config by name (``paper_quick``, ``mappo_n4``: see ``config_path``)."""
    return _load(config_path(path), ())


def config_path(path: str | Path) -> Path:
    """``path`` if it names a file; else the config of that name that ships with masp (the repository's
    ``configs/`` folder, installed as ``masp.configs``), so that ``--config paper_quick`` works from any folder."""
    path = Path(path)
    if path.exists() or path.is_absolute():
        return path
    from importlib.resources import files

    name = path.relative_to("configs") if path.parts[:1] == ("configs",) else path  # configs/x.yaml names x too
    shipped = Path(str(files("masp.configs"))) / name.with_suffix(".yaml")
    return shipped if shipped.is_file() else path


def _read(path: Path, chain: tuple[Path, ...]):
    try:
        return parse_yaml(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        where = f" (extended by {chain[-1]})" if chain else ""
        raise ValueError(f"config file {path} does not exist{where}") from None
    except IsADirectoryError:
        raise ValueError(f"config file {path} is a folder, not a YAML file") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text file (cannot decode it as UTF-8)") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML ({' '.join(str(exc).split())})") from None


def _load(path: Path, chain: tuple[Path, ...]) -> dict:
    """``chain``: the resolved files that extend this one, outermost first."""
    data = _read(path, chain)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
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
