"""JSON that every strict parser reads: a number that is not finite is written as ``null``.

``json.dumps`` writes NaN and infinities as ``NaN`` and ``Infinity``, which are not JSON (RFC 8259): a
summary whose episodes had no requests would not load in a browser, ``jq`` or most other languages. Every
JSON file masp writes goes through :func:`dumps`. Stdlib only, so any part of masp may use it.
"""

from __future__ import annotations

import json
import math
from typing import Any


def finite_or_none(value: Any) -> Any:
    """``value`` with every NaN or infinite float replaced by None, through dicts, lists and tuples; numpy
    scalars and arrays become Python numbers and lists first (duck-typed: this module does not import numpy)."""
    if hasattr(value, "ndim") and hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, dict):
        return {key: finite_or_none(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(value: Any, **kwargs: Any) -> str:
    """``json.dumps`` of ``value`` with non-finite numbers as ``null``; raises rather than write ``NaN``."""
    return json.dumps(finite_or_none(value), allow_nan=False, **kwargs)
