"""Modelica unit strings: parse, derive (unit of a time derivative), SI base exponents.

FMI 2.0 UnitDefinitions carry the SI base-unit exponents of each unit so that a master
can check connections; this module computes them from Modelica unit strings such as
"N.m/A", "kg.m2", "rad/s2" (Modelica Language Spec. 3.5, section 19.1).
"""
from __future__ import annotations

import re
from collections import OrderedDict

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

# Derived units as base exponents (and scale factor for prefixed ones).
_DERIVED: dict[str, tuple[float, dict[str, int]]] = {
    "kg": (1.0, {"kg": 1}), "g": (1e-3, {"kg": 1}), "m": (1.0, {"m": 1}), "mm": (1e-3, {"m": 1}),
    "s": (1.0, {"s": 1}), "ms": (1e-3, {"s": 1}), "A": (1.0, {"A": 1}), "mA": (1e-3, {"A": 1}),
    "K": (1.0, {"K": 1}), "mol": (1.0, {"mol": 1}), "cd": (1.0, {"cd": 1}), "rad": (1.0, {"rad": 1}),
    "deg": (3.141592653589793 / 180.0, {"rad": 1}),
    "N": (1.0, {"kg": 1, "m": 1, "s": -2}), "J": (1.0, {"kg": 1, "m": 2, "s": -2}),
    "W": (1.0, {"kg": 1, "m": 2, "s": -3}), "V": (1.0, {"kg": 1, "m": 2, "s": -3, "A": -1}),
    "Ohm": (1.0, {"kg": 1, "m": 2, "s": -3, "A": -2}), "H": (1.0, {"kg": 1, "m": 2, "s": -2, "A": -2}),
    "Hz": (1.0, {"s": -1}), "Pa": (1.0, {"kg": 1, "m": -1, "s": -2}), "C": (1.0, {"s": 1, "A": 1}),
    "1": (1.0, {}),
}

_FACTOR = re.compile(r"^([A-Za-z]+|1)(-?\d+)?$")


class UnitError(ValueError):
    pass


def parse(unit: str) -> list[tuple[str, int]]:
    """'N.m/A' -> [('N',1),('m',1),('A',-1)]; keeps the written symbols."""
    unit = unit.strip()
    if not unit:
        raise UnitError("empty unit string")
    num, _, den = unit.partition("/")
    out: list[tuple[str, int]] = []
    for part, sign in ((num, 1), (den, -1)):
        if not part:
            continue
        for f in part.split("."):
            m = _FACTOR.match(f)
            if not m:
                raise UnitError(f"cannot parse unit factor '{f}' in '{unit}'")
            sym, exp = m.group(1), int(m.group(2) or 1)
            if sym == "1":
                continue
            out.append((sym, sign * exp))
    return out


def format_unit(factors: list[tuple[str, int]]) -> str:
    acc: OrderedDict[str, int] = OrderedDict()
    for s, e in factors:
        acc[s] = acc.get(s, 0) + e
    num = [s + (str(e) if e != 1 else "") for s, e in acc.items() if e > 0]
    den = [s + (str(-e) if e != -1 else "") for s, e in acc.items() if e < 0]
    text = ".".join(num) if num else "1"
    return f"{text}/{'.'.join(den)}" if den else text


def per_second(unit: str | None) -> str | None:
    """Unit of the time derivative of a quantity with `unit`."""
    if unit is None:
        return None
    return format_unit(parse(unit) + [("s", -1)])


def base_exponents(unit: str) -> tuple[float, dict[str, int]] | None:
    """(factor, {base: exponent}) or None when a symbol is not known."""
    factor, exps = 1.0, {b: 0 for b in BASE}
    for sym, e in parse(unit):
        if sym not in _DERIVED:
            return None
        f, base = _DERIVED[sym]
        factor *= f ** e
        for b, k in base.items():
            exps[b] += k * e
    return factor, {b: k for b, k in exps.items() if k}
