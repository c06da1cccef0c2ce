"""Checks that raise a ValueError naming the field, the value and the allowed range."""
import math
from typing import Any, Iterable, Tuple


def check_finite(field: str, value: Any) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{field} = {value!r} is not a number") from None
    if not math.isfinite(x):
        raise ValueError(f"{field} = {value!r} must be a finite number")
    return x


def check_range(
    field: str,
    value: Any,
    low: float = -math.inf,
    high: float = math.inf,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Return float(value) if it is finite and inside the interval, else raise ValueError."""
    x = check_finite(field, value)
    too_low = x <= low if low_open else x < low
    too_high = x >= high if high_open else x > high
    if too_low or too_high:
        left = "(" if low_open else "["
        right = ")" if high_open else "]"
        raise ValueError(f"{field} = {value!r} is outside the allowed range {left}{low:g}, {high:g}{right}")
    return x


def check_int(field: str, value: Any, low: int, high: int) -> int:
    x = check_finite(field, value)
    if x != int(x) or not low <= x <= high:
        raise ValueError(f"{field} = {value!r} must be an integer in [{low}, {high}]")
    return int(x)


def check_choice(field: str, value: Any, choices: Iterable[str]) -> str:
    choices = tuple(choices)
    if value not in choices:
        raise ValueError(f"{field} = {value!r} is not one of {', '.join(repr(c) for c in choices)}")
    return value


def check_pair(field: str, value: Any, low: float = -math.inf, high: float = math.inf,
               low_open: bool = False) -> Tuple[float, float]:
    """A per-axis pair: a scalar is used for both axes. Returns a tuple of two floats."""
    if isinstance(value, (int, float)):
        value = (value, value)
    try:
        items = tuple(value)
    except TypeError:
        raise ValueError(f"{field} = {value!r} must be a number or a pair of numbers") from None
    if len(items) != 2:
        raise ValueError(f"{field} = {value!r} must have one value per axis (2)")
    return tuple(check_range(f"{field}[{i}]", v, low, high, low_open=low_open) for i, v in enumerate(items))
