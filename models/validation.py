"""Validation of parameters: one error type and one message format for every key.

Every dataclass of parameters checks itself on construction with these
functions, so a bad value is reported before any mesh is built, as

    key = value is out of range: allowed ...

Types are checked strictly: a bool is not a number (TOML's `true` would
otherwise pass as 1), and a float is not a whole number (a `dim = 2.0` would
pass a range check and break far from it).
"""

from __future__ import annotations

import math
import numbers
from typing import Any, NoReturn


class ParameterError(ValueError):
    """A parameter outside its allowed range; the message names the key, the value and the range."""


def fail(
    key: str, value: Any, allowed: str, error: type[ParameterError] = ParameterError
) -> NoReturn:
    """Raise `error` (a ParameterError) in the one message format.

    Args:
        key: the parameter's name, as the user wrote it (say, "mesh.size_mm").
        value: the value given.
        allowed: what would have been accepted.
        error: the ParameterError subclass to raise.
    """
    raise error(f"{key} = {value!r} is out of range: allowed {allowed}")


def check(key: str, value: Any, ok: bool, allowed: str) -> None:
    """Raise ParameterError unless `ok`.

    Args:
        key, value, allowed: as for fail.
        ok: whether the value is acceptable.
    """
    if not ok:
        fail(key, value, allowed)


def is_number(value: Any) -> bool:
    """Whether `value` is a finite real number; a bool is not one."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def is_whole(value: Any) -> bool:
    """Whether `value` is an integer; neither a bool nor a float is one."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def interval(low: float, high: float, low_open: bool = False, high_open: bool = False) -> str:
    """The range [low, high] as text: "> 0", ">= 1", "(0, 1]", "a finite number"."""
    if math.isinf(low) and math.isinf(high):
        return "a finite number"
    if math.isinf(high):
        return f"{'>' if low_open else '>='} {low}"
    if math.isinf(low):
        return f"{'<' if high_open else '<='} {high}"
    return f"{'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"


def number(
    key: str,
    value: Any,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
    high_open: bool = False,
    allowed: str | None = None,
) -> Any:
    """Check that `value` is a finite real number within [low, high].

    Args:
        key, value: as for fail.
        low, high: the bounds (infinite: none).
        low_open, high_open: whether the bound itself is excluded.
        allowed: the range as the message should give it (default: from the bounds).

    Returns:
        The value, unchanged.
    """
    text = allowed or interval(low, high, low_open, high_open)
    if not is_number(value):
        fail(key, value, text if text.startswith("a ") else f"a number {text}")
    inside = (value > low if low_open else value >= low) and (
        value < high if high_open else value <= high
    )
    check(key, value, inside, text)
    return value


def positive(key: str, value: Any) -> Any:
    """Check that `value` is a finite number > 0; returns it."""
    return number(key, value, 0.0, low_open=True, allowed="> 0")


def whole(
    key: str,
    value: Any,
    low: int | None = None,
    high: int | None = None,
    allowed: str | None = None,
) -> int:
    """Check that `value` is an integer (not a bool, not a float) within [low, high].

    Returns:
        The value, unchanged.
    """
    if allowed is None:
        if high is None:
            allowed = "a whole number" + ("" if low is None else f" >= {low}")
        else:
            allowed = f"a whole number in [{low}, {high}]"
    ok = is_whole(value) and (low is None or value >= low) and (high is None or value <= high)
    check(key, value, ok, allowed)
    return value


def choice(key: str, value: Any, choices) -> Any:
    """Check that `value` is one of `choices` (compared by type too: 2.0 is not 2).

    Returns:
        The value, unchanged.
    """
    choices = tuple(choices)
    names = [repr(c) for c in choices]
    allowed = names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"
    check(key, value, any(type(value) is type(c) and value == c for c in choices), allowed)
    return value


def flag(key: str, value: Any) -> bool:
    """Check that `value` is a bool; returns it."""
    check(key, value, isinstance(value, bool), "true or false")
    return value


def known_keys(key: str, table: Any, allowed, error: type[ParameterError] = ParameterError) -> dict:
    """Check that `table` is a dict whose keys are all in `allowed`, naming the first unknown one.

    Args:
        key: the table's name ("" for the top level).
        table: the value given.
        allowed: the known keys.
        error: the ParameterError subclass to raise.

    Returns:
        The table, unchanged.
    """
    if not isinstance(table, dict):
        fail(key, table, "a table", error)
    for k in table:
        if k not in allowed:
            fail(
                f"{key}.{k}" if key else str(k),
                table[k],
                f"a known key: one of {sorted(allowed)}",
                error,
            )
    return table
