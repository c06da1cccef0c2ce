"""Checks that raise a ValueError naming the field, the value and the allowed range."""
import math
from typing import Any, Iterable, Sequence, Tuple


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


def check_time_windows(field: str, value: Any, max_count: int,
                       levels: Sequence[Tuple[str, float, float]] = ()) -> Tuple[Tuple[float, ...], ...]:
    """``value`` as a tuple of windows (t_on s, t_off s, then one number per ``levels`` entry
    (name, low, high)), at most ``max_count`` of them, 0 <= t_on < t_off <= 1e6 s; a ValueError
    names the window, the value and the allowed range otherwise (load windows, cutting windows)."""
    shape = ", ".join(("t_on s", "t_off s") + tuple(name for name, _, _ in levels))
    try:
        windows = tuple(value)
    except TypeError:
        raise ValueError(f"{field} = {value!r} must be a sequence of ({shape})") from None
    if len(windows) > max_count:
        raise ValueError(f"{field} holds {len(windows)} windows; the allowed number is 0 to {max_count}")
    out = []
    for i, w in enumerate(windows):
        try:
            items = tuple(w)
        except TypeError:
            raise ValueError(f"{field}[{i}] = {w!r} must be ({shape})") from None
        if len(items) != 2 + len(levels):
            raise ValueError(f"{field}[{i}] = {w!r} must have {2 + len(levels)} numbers ({shape})")
        t_on = check_range(f"{field}[{i}].t_on", items[0], 0.0, 1e6)
        t_off = check_range(f"{field}[{i}].t_off", items[1], t_on, 1e6, low_open=True)
        rest = [check_range(f"{field}[{i}].{name.split()[0]}", items[2 + j], lo, hi)
                for j, (name, lo, hi) in enumerate(levels)]
        out.append((t_on, t_off, *rest))
    return tuple(out)
