"""Simulation time as integer nanoseconds, and its conversions.

The master never accumulates floats: t = t0 + k*h in integers, and an FMU is given
t_ns / 1e9 (one correctly rounded division), so the same step sequence always hands the
FMU the same doubles.
"""
from __future__ import annotations

from decimal import Decimal

NS_PER_S = 1_000_000_000


def seconds_to_ns(seconds: float | int | str | Decimal) -> int:
    """Seconds to the nearest integer nanosecond (0.1 -> 100_000_000, not 99_999_999).

    Goes through the shortest decimal repr of a float, so values typed in a scenario
    file convert exactly."""
    if isinstance(seconds, bool):
        raise TypeError("time must be a number of seconds, not a bool")
    d = Decimal(repr(seconds)) if isinstance(seconds, float) else Decimal(seconds)
    if not d.is_finite():
        raise ValueError(f"time must be finite, got {seconds!r}")
    return int((d * NS_PER_S).to_integral_value())


def ns_to_s(t_ns: int) -> float:
    """The double an FMU receives for t_ns."""
    return t_ns / 1e9


def format_ns(t_ns: int) -> str:
    """Exact decimal seconds for files: 1_500_000 -> '0.001500000'."""
    sign = "-" if t_ns < 0 else ""
    s, ns = divmod(abs(int(t_ns)), NS_PER_S)
    return f"{sign}{s}.{ns:09d}"


def parse_seconds_ns(text: str) -> int:
    """Inverse of format_ns (also accepts any decimal seconds string)."""
    return int((Decimal(text.strip()) * NS_PER_S).to_integral_value())
