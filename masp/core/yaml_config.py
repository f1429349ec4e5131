"""Reading YAML config files and command-line values, with errors that name the file and the problem.

Values are resolved by the YAML 1.2 core schema, not PyYAML's YAML 1.1 default, so what a user typed
is what runs: ``010`` is ten (not octal eight), ``yes``/``on`` stay strings, ``1:30`` is not ninety,
``1e9`` is a number. Integers may group digits with underscores (``300_000``), as Python's do.

A config may start from another: ``extends: other.yaml`` (a path relative to the file that names it)
reads that file first and lays this one over it, section by section: mappings merge key by key, any
other value (a list, a number) replaces the base's. A chain reads at most ``EXTENDS_DEPTH`` files.

A key written twice in one mapping is an error (PyYAML would keep the last one silently), and a
document may hold at most ``MAX_NODES`` values with every alias expanded, so that an alias bomb
("billion laughs") is refused before anything walks it.
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from masp.core import validation

MAX_NODES = 1_000_000  # values in one document, every alias expanded: far above any config (a scenario of
# 10,000 requests is about 110,000)
EXTENDS_DEPTH = validation.Limit(32, "files one extends: chain reads")


class RefusedYAMLError(yaml.YAMLError):
    """A document that parses but that masp refuses (a duplicate key, an alias bomb); the message says why."""


class CoreSchemaLoader(yaml.SafeLoader):
    """PyYAML's safe loader with the YAML 1.2 core schema's implicit types (bool, int, float, null),
    refusing duplicate keys and documents of more than ``MAX_NODES`` values once aliases are expanded."""

    def get_single_node(self):
        node = super().get_single_node()
        if node is not None:
            _expanded_size(node, {}, set())
        return node

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":  # `<<: *base` keys may be overridden: that is its use
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                repeated = key in seen
            except TypeError:  # an unhashable key: PyYAML's own error names it
                break
            if repeated:
                raise RefusedYAMLError(f"duplicate key {key!r} (line {key_node.start_mark.line + 1})")
            seen.add(key)
        return super().construct_mapping(node, deep)


def _expanded_size(node: yaml.Node, sizes: dict[int, int], open_nodes: set[int]) -> int:
    """How many values ``node`` holds with every alias expanded (``sizes``: the nodes already counted,
    which an alias shares), refused above ``MAX_NODES``; a collection that holds itself is refused too."""
    if id(node) in sizes:
        return sizes[id(node)]
    where = f"line {node.start_mark.line + 1}"
    if id(node) in open_nodes:
        raise RefusedYAMLError(f"a recursive alias ({where}): a collection that holds itself")
    open_nodes.add(id(node))
    if isinstance(node, yaml.MappingNode):
        children = [child for pair in node.value for child in pair]
    else:
        children = node.value if isinstance(node, yaml.SequenceNode) else []
    size = 1 + sum(_expanded_size(child, sizes, open_nodes) for child in children)
    open_nodes.discard(id(node))
    if size > MAX_NODES:
        raise RefusedYAMLError(
            f"more than {MAX_NODES} values with its aliases expanded ({where}; an alias bomb?), "
            "masp's limit on one document"
        )
    sizes[id(node)] = size
    return size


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
    """One YAML document under the core schema (``yaml.YAMLError`` when it is not valid YAML or refused)."""
    try:
        return yaml.load(text, Loader=CoreSchemaLoader)
    except RecursionError:
        raise RefusedYAMLError("nested deeper than the reader can follow") from None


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
        text = validation.read_text(path, "config file")
    except ValueError as exc:
        raise ValueError(f"{exc}{f' (extended by {chain[-1]})' if chain else ''}") from None
    try:
        return parse_yaml(text)
    except RefusedYAMLError as exc:
        raise ValueError(f"{path}: {exc}") from None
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
    if len(chain) >= EXTENDS_DEPTH.value:
        raise ValueError(
            f"{path}: extends {base} would read more than {EXTENDS_DEPTH.value} files "
            f"(masp's limit on {EXTENDS_DEPTH.counts})"
        )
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
