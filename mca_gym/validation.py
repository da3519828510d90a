"""The one validation layer: every public boundary checks its input here, before any state changes.

Each check raises ``ValueError`` naming the field, the value and the valid range; the caller
changes nothing until all its checks have passed. Used by the config dataclasses (complete at
``gym.make``), :class:`mca_gym.Scenario`, the actions and reset options of the single and the
vector env, the scenario files and the model loader, and the command lines.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

MAX_COORDINATE = 1e6
"""Largest magnitude of a scenario coordinate or radius [m]: squares of distances stay far from overflow."""


@dataclass(frozen=True)
class Interval:
    """A range of valid numbers; ``open`` ends exclude their bound."""

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False

    def __contains__(self, x: float) -> bool:
        above = x > self.low if self.low_open else x >= self.low
        below = x < self.high if self.high_open else x <= self.high
        return above and below

    def __str__(self) -> str:
        left = "(" if self.low_open or self.low == -math.inf else "["
        right = ")" if self.high_open or self.high == math.inf else "]"
        return f"{left}{number_text(self.low)}, {number_text(self.high)}{right}"


POSITIVE = Interval(0.0, low_open=True)
SCALE = Interval(1e-6, 1e6)
"""A speed, rate, range, step or scale that the env divides by or normalises with: kept far from 0 and overflow."""
NON_NEGATIVE = Interval(0.0)
PROBABILITY = Interval(0.0, 1.0)
COORDINATE = Interval(-MAX_COORDINATE, MAX_COORDINATE)


def show(value: Any, limit: int = 80) -> str:
    """``repr(value)``, cut to ``limit`` characters (a huge integer or list stays readable)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 5] + " ...)"


def number_text(x: float) -> str:
    """``x`` short (``:g``) where that is exact, else in full, so a bound and a refused value never print alike."""
    if isinstance(x, int):
        return str(x)
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    short = f"{x:g}"
    if float(short) == x:
        return short
    return str(int(x)) if x.is_integer() else repr(float(x))


def real(value: Any, name: str, valid: Interval | None = None) -> float:
    """``value`` as a finite float in ``valid``; bools, strings, complex numbers and overflow are refused."""
    if type(value) is float:  # the common case, checked first (scenarios are validated at every reset)
        if math.isfinite(value) and (valid is None or value in valid):
            return value
    elif isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a real number, got {show(value)} ({type(value).__name__})")
    try:
        x = float(value)
    except OverflowError:
        raise ValueError(f"{name} = {show(value)} is too large for a float") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be a finite number, got {x}")
    if valid is not None and x not in valid:
        raise ValueError(f"{name} must lie in {valid}, got {number_text(x)}")
    return x


def integer(value: Any, name: str, valid: Interval | None = None) -> int:
    """``value`` as an int in ``valid``; floats (even whole ones) and bools are refused."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer, got {show(value)} ({type(value).__name__})")
    x = int(value)
    if valid is not None and x not in valid:
        raise ValueError(f"{name} must be an integer in {valid}, got {x}")
    return x


def reals(value: Any, n: int, name: str, valid: Interval | None = None) -> tuple[float, ...]:
    """A sequence of exactly ``n`` finite numbers (a list, tuple or 1-d array), each in ``valid``."""
    if type(value) is tuple and len(value) == n:  # the common case (a scenario's fields, at every reset)
        if all(type(v) is float and math.isfinite(v) and (valid is None or v in valid) for v in value):
            return value
    value = _sequence(value, n, name)
    return tuple(real(v, f"{name}[{i}]", valid) for i, v in enumerate(value))


def keys(value: Any, name: str, valid: Iterable[str]) -> dict[str, Any]:
    """A mapping whose keys are all strings among ``valid``, as a plain dict (None reads as empty)."""
    valid = list(valid)
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"{name} must be a dict with keys among {valid}, got {type(value).__name__}: {show(value)}")
    bad = [k for k in value if not isinstance(k, str)]
    if bad:
        raise ValueError(f"{name} keys must be strings among {valid}, got {bad!r}")
    unknown = sorted(set(value) - set(valid))
    if unknown:
        raise ValueError(f"unknown {name} key(s) {unknown}; valid keys: {valid}")
    return dict(value)


def action_array(value: Any, shape: tuple[int, ...], meaning: str) -> np.ndarray:
    """Finite float64 actions of ``shape``; wrong shapes, non-numbers, complex values and overflow are refused.

    ``meaning`` names the layout in the message, e.g. ``"(v, w)"``. For a batch (N, 2), the rows
    holding NaN or inf are named.
    """
    name = "action" if len(shape) == 1 else "actions"
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(
            f"{name} must be an array of shape {shape} = {meaning} of numbers, got {show(value)}"
        ) from None
    if raw.dtype.kind not in "iuf":
        raise ValueError(f"{name} must hold real numbers {meaning}, got dtype {raw.dtype}: {show(value)}")
    if raw.shape != shape:
        raise ValueError(f"{name} must have shape {shape} = {meaning}, got shape {raw.shape}: {show(value)}")
    arr = raw.astype(np.float64)
    if len(shape) == 1:  # one action: Python's test of a few floats costs less than numpy's call
        if not all(map(math.isfinite, arr.tolist())):
            raise ValueError(f"action must be finite, got {show(value)} (NaN or inf from the policy?)")
        return arr
    finite = np.isfinite(arr)
    if not finite.all():
        rows = np.flatnonzero(~finite.all(axis=1))
        raise ValueError(f"actions must be finite; row(s) {rows.tolist()} hold NaN or inf: {arr[rows].tolist()}")
    return arr


def seed(value: Any, name: str = "seed") -> int | None:
    """A reset seed: None or an integer >= 0 (numpy integers included), as a Python int."""
    return None if value is None else integer(value, name, NON_NEGATIVE)


def seeds(value: Any, n: int) -> list[int | None]:
    """Reset seeds of n sub-envs: None; an int s >= 0 (then s, s + 1, ..., s + n - 1); or n values of :func:`seed`."""
    if isinstance(value, Sequence) and not isinstance(value, str | bytes):
        try:
            if len(value) == n:
                return [seed(s, f"seed[{i}]") for i, s in enumerate(value)]
        except ValueError as err:
            raise ValueError(f"{err}; seed must be None, an int >= 0 or a list of {n} of them (or None)") from None
        raise ValueError(f"seed must be None, an int >= 0 or a list of {n} ints >= 0 (or None), got {show(value)}")
    start = seed(value)
    return [None] * n if start is None else [start + i for i in range(n)]


def mask(value: Any, n: int, name: str) -> np.ndarray:
    """A bool array of shape (n,) (a copy); None means all True."""
    if value is None:
        return np.ones(n, dtype=bool)
    arr = np.asarray(value)
    if arr.shape != (n,) or arr.dtype != bool:
        raise ValueError(f"{name} must be a bool array of shape ({n},), got {show(value)}")
    return arr.copy()


def representable(scenario: Any, radius_scale: float) -> Any:
    """``scenario`` if the observation can represent its robot and obstacle radii (at most ``radius_scale`` [m])."""
    largest = max([scenario.robot_radius, *(r for _, _, r in scenario.obstacles)])
    if largest > radius_scale:
        raise ValueError(
            f"a radius of {largest} m exceeds sensor.radius_scale = {radius_scale} m, so the observation "
            "could not represent it; raise sensor.radius_scale or shrink the scenario"
        )
    return scenario


def fields(obj: Any, ranges: Mapping[str, Interval] | None = None) -> None:
    """Check every field of a frozen dataclass against its type hint, and the named ones against a range.

    ``float`` fields take any finite real number (stored as float), ``float | None`` fields that or
    None, ``int`` fields integers only,
    ``tuple[float, ...]`` and ``tuple[int, ...]`` sequences of that length, nested dataclasses
    their own type. A range applies to each element of a tuple field.
    """
    ranges = ranges or {}
    cls = type(obj)
    for f, hint in _hints(cls):
        name = f"{cls.__name__}.{f}"
        value, valid = getattr(obj, f), ranges.get(f)
        if hint is float or (hint == float | None and value is not None):
            value = real(value, name, valid)
        elif hint == float | None:
            pass
        elif hint is int:
            value = integer(value, name, valid)
        elif hint is bool or hint is str:
            if not isinstance(value, hint):
                raise ValueError(f"{name} must be a {hint.__name__}, got {show(value)} ({type(value).__name__})")
        elif typing.get_origin(hint) is tuple:
            args = typing.get_args(hint)
            items = _sequence(value, len(args), name)
            value = tuple(
                (integer if a is int else real)(v, f"{name}[{i}]", valid)
                for i, (a, v) in enumerate(zip(args, items, strict=True))
            )
        elif dataclasses.is_dataclass(hint) and not isinstance(value, hint):
            raise ValueError(f"{name} must be a {hint.__name__} (or a dict of its fields), got {type(value).__name__}")
        object.__setattr__(obj, f, value)


def _sequence(value: Any, n: int, name: str) -> Sequence[Any]:
    if isinstance(value, str | bytes | Mapping) or not isinstance(value, Sequence | np.ndarray):
        raise ValueError(f"{name} must be a list of {n} numbers, got {show(value)} ({type(value).__name__})")
    if len(value) != n:
        raise ValueError(f"{name} must have {n} numbers, got {show(value)}")
    return value


@functools.cache
def _hints(cls: type) -> tuple[tuple[str, Any], ...]:
    hints = typing.get_type_hints(cls)
    return tuple((f.name, hints[f.name]) for f in dataclasses.fields(cls))
