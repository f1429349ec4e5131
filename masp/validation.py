"""Field checks shared by every config, so that every config error has one shape.

A bad value raises ``ValueError("<where> must be <what>, got <value!r>")`` on one line, where
``<where>`` is the option's dotted path in its config, named by the caller: ``mappo.actor_lr``,
``pretrain.noise``, ``env.capacity``, ``stages.0.timesteps``, ``policy.net_arch`` (a GAIL config's
top-level options are named alone: ``n_envs``). An unknown key is ``unknown <section> option(s): a, b``.

Standard library only: the env package (which may import only numpy, gymnasium and pettingzoo)
checks its options with these too. Integers are Python ints, never bools (``numpy=True`` also takes
numpy integers); numbers are finite reals (numpy's included), never bools or strings.
"""

from __future__ import annotations

import json
import math
import numbers
from collections.abc import Iterable, Mapping
from dataclasses import fields
from pathlib import Path
from typing import Any, NoReturn


def fail(where: str, what: str, value: Any) -> NoReturn:
    """Raise the one error shape: ``<where> must be <what>, got <value!r>``."""
    raise ValueError(f"{where} must be {what}, got {value!r}")


def is_int(value: Any, numpy: bool = False) -> bool:
    kinds = numbers.Integral if numpy else int
    return isinstance(value, kinds) and not isinstance(value, bool)


def is_number(value: Any) -> bool:
    """A finite int or float (numpy floats included), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _bounds(low: float | None, high: float | None, open_low: bool, open_high: bool) -> str:
    if low is not None and high is not None:
        return f" in {'(' if open_low else '['}{low:g}, {high:g}{')' if open_high else ']'}"
    if low is not None:
        return f" {'>' if open_low else '>='} {low:g}"
    if high is not None:
        return f" {'<' if open_high else '<='} {high:g}"
    return ""


def _within(value: float, low: float | None, high: float | None, open_low: bool, open_high: bool) -> bool:
    above = low is None or (value > low if open_low else value >= low)
    below = high is None or (value < high if open_high else value <= high)
    return above and below


def integer(
    where: str,
    value: Any,
    minimum: int | None = None,
    maximum: int | None = None,
    *,
    optional: bool = False,
    numpy: bool = False,
) -> None:
    """An integer in ``[minimum, maximum]`` (either bound may be None); ``optional``: None too."""
    if optional and value is None:
        return
    if not (is_int(value, numpy) and _within(value, minimum, maximum, False, False)):
        fail(where, f"{'None or ' if optional else ''}an integer{_bounds(minimum, maximum, False, False)}", value)


def number(
    where: str,
    value: Any,
    low: float | None = None,
    high: float | None = None,
    *,
    open_low: bool = False,
    open_high: bool = False,
    optional: bool = False,
) -> None:
    """A finite number between ``low`` and ``high`` (closed bounds unless ``open_low``/``open_high``)."""
    if optional and value is None:
        return
    if not (is_number(value) and _within(value, low, high, open_low, open_high)):
        fail(where, f"{'None or ' if optional else ''}a finite number{_bounds(low, high, open_low, open_high)}", value)


def choice(where: str, value: Any, choices: Iterable[Any]) -> None:
    choices = tuple(choices)
    if value not in choices:
        fail(where, f"one of {', '.join(map(repr, choices))}", value)


def flag(where: str, value: Any) -> None:
    if not isinstance(value, bool):
        fail(where, "True or False", value)


def widths(where: str, value: Any, empty_ok: bool = False) -> None:
    """A list (or tuple) of integers >= 1, non-empty unless ``empty_ok``: the layer widths of a network."""
    if not (isinstance(value, list | tuple) and (value or empty_ok) and all(is_int(w) and w >= 1 for w in value)):
        fail(where, f"a {'' if empty_ok else 'non-empty '}list of integers >= 1", value)


def mapping(where: str, value: Any) -> None:
    if not isinstance(value, Mapping):
        fail(where, "a mapping of options", value)


def reject_unknown(section: str, values: Mapping, known: Iterable[str]) -> None:
    """``unknown <section> option(s): a, b`` when ``values`` has keys outside ``known``."""
    unknown = sorted(map(str, set(values) - set(known)))
    if unknown:
        raise ValueError(f"unknown {section} option(s): {', '.join(unknown)}")


def build_section(cls, values: Any, section: str, /, **extra: Any):
    """The dataclass ``cls`` from a config section's ``values`` (a mapping); an unknown key is a
    ValueError naming it. ``extra`` keyword arguments go to ``cls`` as well."""
    mapping(section, values)
    reject_unknown(section, values, (f.name for f in fields(cls)))
    return cls(**values, **extra)


def read_json(path: str | Path, what: str) -> Any:
    """The content of a JSON file a user named; a ValueError naming it (``what``: ``scenario file``)
    when it is missing or not JSON."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{what} {path} does not exist") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{what} {path} is not valid JSON: {exc}") from None
