"""Range checks of settings and params, with one message: "NAME must be RANGE, got VALUE"."""
from __future__ import annotations

from typing import NamedTuple

import jax
import numpy as np


class Range(NamedTuple):
    """Finite numbers (ints where `integer`) from `low` to `high` (None: no bound), an end
    excluded where it is open."""

    low: float | None = None
    high: float | None = None
    integer: bool = False
    open_low: bool = False
    open_high: bool = False

    def __str__(self) -> str:
        kind = "an int" if self.integer else "a finite number"
        if self.low is not None and self.high is not None:
            left, right = "(" if self.open_low else "[", ")" if self.open_high else "]"
            return f"{kind} in {left}{self.low:g}, {self.high:g}{right}"
        if self.low is not None:
            return f"{kind} {'>' if self.open_low else '>='} {self.low:g}"
        if self.high is not None:
            return f"{kind} {'<' if self.open_high else '<='} {self.high:g}"
        return kind

    def holds(self, value) -> bool:
        """Whether `value` (a number or an array of them, every element) is in the range."""
        if isinstance(value, (bool, np.bool_, str, bytes)) or value is None:
            return False
        try:
            arr = np.asarray(value)
        except Exception:
            return False
        kinds = "iu" if self.integer else "iuf"
        if arr.dtype.kind not in kinds or arr.size == 0 or not np.all(np.isfinite(arr)):
            return False
        if self.low is not None and not np.all(arr > self.low if self.open_low else arr >= self.low):
            return False
        return self.high is None or bool(np.all(arr < self.high if self.open_high else arr <= self.high))


POSITIVE = Range(0.0, open_low=True)
NON_NEGATIVE = Range(0.0)
FINITE = Range()
PROBABILITY = Range(0.0, 1.0)
POSITIVE_INT = Range(1, integer=True)
NON_NEGATIVE_INT = Range(0, integer=True)


def traced(value) -> bool:
    """Whether `value` (or a leaf of it) is traced: only concrete values are checked."""
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(value))


def check(name: str, value, allowed: Range):
    """`value`, or ValueError "NAME must be RANGE, got VALUE" where it is concrete and out of range."""
    if not traced(value) and not allowed.holds(value):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return value


def check_interval(name: str, value, allowed: Range = FINITE):
    """`value`, a pair (low, high) of numbers in `allowed` with low <= high; ValueError otherwise."""
    if traced(value):
        return value
    if not (isinstance(value, (tuple, list)) and len(value) == 2 and all(allowed.holds(v) for v in value)
            and np.all(np.asarray(value[0]) <= np.asarray(value[1]))):
        raise ValueError(f"{name} must be a pair (low, high) with low <= high, each {allowed}, got {value!r}")
    return value


class Pair(NamedTuple):
    """A pair (low, high), low <= high, of numbers in `each` (`check_interval`)."""

    each: Range = FINITE


def check_fields(obj, ranges: dict, prefix: str = ""):
    """`obj`, each of its fields named in `ranges` checked against its Range or Pair (ValueError
    naming PREFIX + FIELD); a tuple field with a Range is checked entry by entry."""
    for name, allowed in ranges.items():
        value, label = getattr(obj, name), prefix + name
        if isinstance(allowed, Pair):
            check_interval(label, value, allowed.each)
        elif isinstance(value, tuple):
            for i, v in enumerate(value):
                check(f"{label}[{i}]", v, allowed)
        else:
            check(label, value, allowed)
    return obj
