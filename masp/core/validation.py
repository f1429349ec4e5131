"""Field checks shared by every config, so that every config error has one shape.

A bad value raises ``ValueError("<where> must be <what>, got <value!r>")`` on one line, where
``<where>`` is the option's dotted path in its config, named by the caller: ``mappo.actor_lr``,
``pretrain.noise``, ``env.capacity``, ``stages.0.timesteps``, ``policy.net_arch`` (a GAIL config's
top-level options are named alone: ``n_envs``). An unknown key is ``unknown <section> option(s): a, b``.

Standard library only: the env package (which may import only numpy, gymnasium and pettingzoo)
checks its options with these too. Integers are Python or numpy ints, never bools; numbers are finite
reals (numpy's included), never bools or strings. ``plain`` turns numpy scalars into Python ones, so that
a config that took ``np.int64(8)`` holds ``8`` (and writes it as JSON).

Every size a user or a file can set has an upper bound here (a ``Limit``) or a memory estimate checked
against ``MAX_BYTES`` (``within_memory``), far above any real run, so that a slip (an extra zero, ``1e9``)
is refused in one line naming the field and its limit before any work, instead of exhausting memory.
"""

from __future__ import annotations

import itertools
import json
import math
import numbers
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, NoReturn


@dataclass(frozen=True)
class Limit:
    """The largest value a size may take, and what it counts (said in the error)."""

    value: int
    counts: str


MAX_BYTES = 2 * 1024**3  # one estimated allocation: an env step's arrays, a rollout buffer, a network
EPISODES = Limit(1_000_000, "episodes one evaluation or recording plays")
WORKERS = Limit(1024, "processes or Ray actors one command starts")
ENV_COPIES = Limit(1024, "env copies one trainer steps side by side")
TIMESTEPS = Limit(10**11, "env steps of one training run")
ROLLOUT_STEPS = Limit(1_000_000, "steps each env copy plays between two updates")
EPOCHS = Limit(10_000, "passes over one update's data")
BATCH = Limit(10_000_000, "samples in one minibatch")
LAYER_WIDTH = Limit(16_384, "units in one hidden layer")
LAYERS = Limit(64, "hidden layers of one network")
UPDATES = Limit(10**9, "updates of one training run")
ROUNDS = Limit(10_000, "DAgger rounds of one run")
TRIALS = Limit(10_000, "trials of one sweep, and of configs checked before it starts")
THREADS = Limit(1024, "torch threads of one process")
CPUS = Limit(4096, "CPU cores one run asks for")
SEED = Limit(2**32 - 1, "seeds: 32 bits, as numpy's legacy seeding that SB3 calls takes")
FILE_BYTES = Limit(64 * 1024**2, "bytes of a file read whole: a config, a scenario, a DARP instance")


def fail(where: str, what: str, value: Any) -> NoReturn:
    """Raise the one error shape: ``<where> must be <what>, got <value!r>``."""
    raise ValueError(f"{where} must be {what}, got {value!r}")


def is_int(value: Any) -> bool:
    """A Python or numpy integer, not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def is_number(value: Any) -> bool:
    """A finite int or float (numpy floats included), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _bounds(low: float | None, high: float | None, open_low: bool, open_high: bool) -> str:
    low, high = _shown(low), _shown(high)
    if low is not None and high is not None:
        return f" in {'(' if open_low else '['}{low}, {high}{')' if open_high else ']'}"
    if low is not None:
        return f" {'>' if open_low else '>='} {low}"
    if high is not None:
        return f" {'<' if open_high else '<='} {high}"
    return ""


def _shown(bound: float | None) -> str | None:
    """A bound as the error shows it: an integer whole (1000000, not 1e+06), a float short (0.5)."""
    return None if bound is None else str(bound) if isinstance(bound, int) else f"{bound:g}"


def _within(value: float, low: float | None, high: float | None, open_low: bool, open_high: bool) -> bool:
    above = low is None or (value > low if open_low else value >= low)
    below = high is None or (value < high if open_high else value <= high)
    return above and below


def plain(value: Any) -> Any:
    """``value`` with every numpy integer and float (inside lists, tuples and dicts too) made a Python one."""
    if value is None or type(value) in (bool, int, float, str):  # np.float64 is a float: made one below
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    if isinstance(value, list | tuple):
        return type(value)(plain(item) for item in value)
    if isinstance(value, dict):
        return {plain(key): plain(item) for key, item in value.items()}
    return value


def plain_fields(config: Any) -> None:
    """Every field of the dataclass instance ``config`` made ``plain`` (numpy scalars to Python ones)."""
    for f in fields(config):
        object.__setattr__(config, f.name, plain(getattr(config, f.name)))  # frozen dataclasses too


def integer(
    where: str,
    value: Any,
    minimum: int | None = None,
    maximum: int | Limit | None = None,
    *,
    optional: bool = False,
) -> None:
    """An integer in ``[minimum, maximum]`` (either bound may be None); ``optional``: None too. Above a
    ``Limit`` the error says what it counts: ``... in [1, 1024] (masp's limit on env copies ...), got 5000``;
    below the minimum it reads as if there were no limit (``an integer >= 1, got 0``)."""
    if optional and value is None:
        return
    limit = maximum if isinstance(maximum, Limit) else None
    if limit is not None:
        maximum = limit.value
    if is_int(value) and _within(value, minimum, maximum, False, False):
        return
    above = limit is not None and is_int(value) and value > limit.value
    shown = maximum if limit is None or above else None
    why = f" (masp's limit on {limit.counts})" if above else ""
    fail(where, f"{'None or ' if optional else ''}an integer{_bounds(minimum, shown, False, False)}{why}", value)


def seed(where: str, value: Any, *, optional: bool = False) -> None:
    """A seed: an integer in ``[0, SEED]`` (numpy's and SB3's seeding refuse the others)."""
    integer(where, value, 0, SEED, optional=optional)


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
    """A list (or tuple) of integers >= 1, non-empty unless ``empty_ok``: the layer widths of a network,
    at most ``LAYERS`` layers of at most ``LAYER_WIDTH`` units whose weights between them (trained with
    Adam) fit in ``MAX_BYTES``."""
    if not (isinstance(value, list | tuple) and (value or empty_ok) and all(is_int(w) and w >= 1 for w in value)):
        fail(where, f"a {'' if empty_ok else 'non-empty '}list of integers >= 1", value)
    if len(value) > LAYERS.value or max(value, default=1) > LAYER_WIDTH.value:
        fail(
            where,
            f"at most {LAYERS.value} layers of at most {LAYER_WIDTH.value} units (masp's limit on a network's size)",
            value,
        )
    between_layers = sum(a * b + b for a, b in itertools.pairwise(value))
    within_memory(
        "the network's weights, gradients and Adam's two moments (float32)", 16 * between_layers, {where: value}
    )


def _size(nbytes: float) -> str:
    return f"{nbytes / 1024**3:.3g} GiB" if nbytes >= 1024**3 else f"{nbytes / 1024**2:.3g} MiB"


def within_memory(what: str, nbytes: float, causes: Mapping[str, Any]) -> None:
    """``what`` (an allocation masp is about to make) must fit in ``MAX_BYTES``; the error names the
    fields in ``causes`` (``{"mappo.n_envs": 1000, ...}``) that set its size, to lower one of them."""
    if nbytes > MAX_BYTES:
        named = ", ".join(f"{name}={value!r}" for name, value in causes.items())
        raise ValueError(
            f"{named}: {what} would take about {_size(nbytes)}, more than masp's limit of {_size(MAX_BYTES)} "
            f"(lower {'it' if len(causes) == 1 else 'one of them'})"
        )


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


def read_text(path: str | Path, what: str) -> str:
    """The text of a file a user named, read whole once its size is known to be within ``FILE_BYTES``;
    a ValueError naming it (``what``: ``scenario file``) when it is missing, a folder, too big or not text."""
    path = Path(path)
    try:
        if path.exists() and not (path.is_file() or path.is_dir()):  # a pipe or a device may never end
            raise ValueError(f"{what} {path} is not a regular file")
        size = path.stat().st_size
        if size > FILE_BYTES.value and path.is_file():
            raise ValueError(
                f"{what} {path} holds {size} bytes, more than masp's limit of {FILE_BYTES.value} on a file read whole"
            )
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValueError(f"{what} {path} does not exist") from None
    except IsADirectoryError:
        raise ValueError(f"{what} {path} is a folder, not a file") from None
    except PermissionError:
        raise ValueError(f"{what} {path} cannot be read (permission denied)") from None
    except UnicodeDecodeError:
        raise ValueError(f"{what} {path} is not a text file (cannot decode it as UTF-8)") from None


def read_json(path: str | Path, what: str) -> Any:
    """The content of a JSON file a user named; a ValueError naming it (``what``: ``scenario file``)
    when it is missing, too big or not JSON."""
    text = read_text(path, what)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{what} {path} is not valid JSON: {exc}") from None
