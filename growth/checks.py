"""Validation of growth parameters: one message format for every key."""

import math


def check(key: str, value, ok: bool, allowed: str) -> None:
    """Raise ValueError naming the key, its value and the allowed range."""
    if not ok:
        raise ValueError(f"{key} = {value!r} is out of range: allowed {allowed}")


def check_positive(key: str, value) -> None:
    finite = isinstance(value, (int, float)) and math.isfinite(value)
    check(key, value, finite and value > 0, "finite and > 0")


def check_choice(key: str, value, choices) -> None:
    check(key, value, value in choices, " or ".join(repr(c) for c in choices))
