"""Typed tables of the project's TOML inputs: every key declared once, with its type, unit,
range, default and what it is. The loaders validate against these declarations, their
error messages are made here, and the docs' key tables (docs/scenarios.md, docs/tuning.md)
are generated from them.

A table is a frozen (keyword-only) dataclass whose fields come from number(), whole(),
flag(), text(), choice(), numbers(), names(), strings() and entries(); parse() turns a
TOML table into one. Tables whose keys depend on another key (a pipe segment's on its
type) use the Spec mappings directly: unknown_keys() and Spec.check(). Every message names the place (`where(key)`, the
caller's: file, table and key), the value and what is allowed, with a did-you-mean for a
misspelt key.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, NoReturn

from cosim.numbers import is_finite, is_whole
from cosim.suggest import did_you_mean

Where = Callable[[str], str]       # key -> 'file: [table] key', the place a message names
REQUIRED: Any = dataclasses.MISSING


class SpecError(ValueError):
    """A value its declaration does not allow (loaders raise their own subclass)."""


def _g(x: float) -> str:
    if isinstance(x, int):
        return str(x)
    return "inf" if x == math.inf else "-inf" if x == -math.inf else f"{x:g}"


@dataclass(frozen=True)
class Range:
    """An interval of allowed numbers; open at an infinite end, and where lo_open/hi_open say."""

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False

    def __contains__(self, v: float) -> bool:
        above = v > self.lo if self.lo_open else v >= self.lo
        below = v < self.hi if self.hi_open else v <= self.hi
        return above and below

    @property
    def bounded(self) -> bool:
        return self.lo > -math.inf or self.hi < math.inf

    def __str__(self) -> str:
        left = "(" if self.lo_open or self.lo == -math.inf else "["
        right = ")" if self.hi_open or self.hi == math.inf else "]"
        return f"{left}{_g(self.lo)}, {_g(self.hi)}{right}"


ANY = Range()
KINDS = ("number", "whole", "flag", "text", "choice", "numbers", "names", "strings", "entries")
POSITIVE = Range(0.0, math.inf, lo_open=True)     # > 0


@dataclass(frozen=True)
class Spec:
    """One key: its kind, default (REQUIRED: none, the key must be given; None: absent
    means 'not set', which the help says the meaning of), unit, range and help."""

    kind: str                       # one of KINDS
    default: Any = REQUIRED
    range: Range = ANY
    choices: tuple[str, ...] = ()   # choice, names
    size: int = 0                   # numbers: how many (0: any)
    items: str = ""                 # numbers: what the entries are, e.g. "J1..J4"
    unit: str = ""                  # "" for a pure number
    help: str = ""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"Spec kind {self.kind!r}: one of {', '.join(KINDS)}")

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    # -- what it allows, in words (messages and docs) --------------------------------
    def type_name(self) -> str:
        if self.kind == "numbers":
            count = f"{self.size} " if self.size else ""
            return f"list of {count}numbers" + (f" ({self.items})" if self.items else "")
        return {"number": "number", "whole": "integer", "flag": "true / false", "text": "string", "choice": "string",
                "names": "list of names", "strings": "non-empty list of strings",
                "entries": "non-empty list"}[self.kind]

    def allowed(self) -> str:
        """The allowed values, for the docs' table."""
        if self.kind == "flag":
            return "-"
        if self.choices:
            return ", ".join(f"`{c}`" for c in self.choices)
        if self.kind in ("number", "whole", "numbers"):
            if not self.range.bounded:
                return "any finite"
            return ("each in " if self.kind == "numbers" else "") + str(self.range)
        return "any"

    def expected(self) -> str:
        """What a value must be, for the messages: 'a number in [0, 1] m', 'true or false'."""
        if self.kind in ("number", "whole"):
            what = "a whole number" if self.kind == "whole" else "a number"
            return what + (f" in {self.range}{self._unit()}" if self.range.bounded else "")
        if self.kind in ("choice", "names"):
            return ("one of " if self.kind == "choice" else "a list of names from ") + ", ".join(self.choices)
        if self.kind in ("flag", "text"):
            return "true or false" if self.kind == "flag" else "a string"
        return f"a {self.type_name()}"      # the lists

    def _unit(self) -> str:
        return f" {self.unit}" if self.unit else ""

    def _why(self) -> str:
        return f" ({self.help})" if self.help else ""

    # -- validation ------------------------------------------------------------------
    def check(self, value: Any, where: str, error: type[Exception] = SpecError) -> Any:
        """The value as its kind (floats for numbers), or `error` naming `where`."""
        def fail(msg: str) -> NoReturn:
            raise error(f"{where}{msg}")

        if self.kind in ("flag", "text"):
            if not isinstance(value, bool if self.kind == "flag" else str):
                fail(f" must be {self.expected()}, got {value!r}{self._why()}")
            return value
        if self.kind == "choice":
            if value not in self.choices:
                hint = did_you_mean(str(value), self.choices, n=1, list_when_none=False) if isinstance(value, str) \
                    else ""
                fail(f" = {value!r} is not one of {', '.join(self.choices)}{hint}")
            return value
        if self.kind == "names":
            bad = [v for v in value if v not in self.choices] if isinstance(value, list) else [value]
            if bad:
                fail(f": {bad[0]!r} is not one of {', '.join(self.choices)} (a list, e.g. [\"{self.choices[0]}\"])")
            return list(value)
        if self.kind == "numbers":
            return self._numbers(value, fail)
        if self.kind in ("strings", "entries"):
            strings = self.kind == "strings"
            if not (isinstance(value, list) and value and (not strings or all(isinstance(v, str) for v in value))):
                fail(f" must be {self.expected()}, got {value!r}{self._why()}")
            return list(value)
        return self._number(value, fail)

    def _number(self, value: Any, fail: Callable[[str], NoReturn]) -> float | int:
        whole = self.kind == "whole"
        if not (is_whole(value) if whole else is_finite(value)):
            fail(f" must be {self.expected()}, got {value!r}{self._why()}")
        if value not in self.range:
            fail(f" = {value!r} is outside the allowed range {self.range}{self._unit()}{self._why()}")
        return int(value) if whole else float(value)

    def _numbers(self, value: Any, fail: Callable[[str], NoReturn]) -> list[float]:
        if not (isinstance(value, list) and (not self.size or len(value) == self.size)
                and all(is_finite(v) for v in value)):
            fail(f" must be {self.expected()}, got {value!r}{self._why()}")
        bad = [v for v in value if v not in self.range]
        if bad:
            fail(f": {bad[0]!r} is outside the allowed range {self.range}{self._unit()}{self._why()}")
        return [float(v) for v in value]


# -- declaring a table's keys (as dataclass fields) -------------------------------------

SPEC = "spec"


def _field(spec: Spec) -> Any:
    if spec.required:
        return dataclasses.field(metadata={SPEC: spec})
    if isinstance(spec.default, list):
        return dataclasses.field(default_factory=lambda: list(spec.default), metadata={SPEC: spec})
    return dataclasses.field(default=spec.default, metadata={SPEC: spec})


def _range(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> Range:
    return Range(-math.inf if lo is None else lo, math.inf if hi is None else hi, lo_open, hi_open)


def number(default: Any = REQUIRED, lo: float | None = None, hi: float | None = None, *, unit: str = "",
           help: str = "", lo_open: bool = False, hi_open: bool = False) -> Any:
    """A finite number (stored as float) in [lo, hi] (open where lo_open/hi_open)."""
    return _field(Spec("number", default, _range(lo, hi, lo_open, hi_open), unit=unit, help=help))


def whole(default: Any = REQUIRED, lo: float | None = None, hi: float | None = None, *, unit: str = "",
          help: str = "") -> Any:
    """A whole number (not a bool, not 3.0) in [lo, hi]."""
    return _field(Spec("whole", default, _range(lo, hi, False, False), unit=unit, help=help))


def flag(default: Any = REQUIRED, *, help: str = "") -> Any:
    return _field(Spec("flag", default, help=help))


def text(default: Any = REQUIRED, *, help: str = "") -> Any:
    return _field(Spec("text", default, help=help))


def choice(default: Any, choices: tuple[str, ...], *, help: str = "") -> Any:
    return _field(Spec("choice", default, choices=choices, help=help))


def numbers(default: Any = REQUIRED, lo: float | None = None, hi: float | None = None, *, size: int = 0,
            items: str = "", unit: str = "", help: str = "") -> Any:
    """A list of finite numbers (floats), each in [lo, hi]; `size` of them unless 0."""
    return _field(Spec("numbers", default, _range(lo, hi, False, False), size=size, items=items, unit=unit,
                       help=help))


def names(default: Any, choices: tuple[str, ...], *, help: str = "") -> Any:
    """A list of names, each one of `choices`."""
    return _field(Spec("names", default, choices=choices, help=help))


def strings(default: Any = REQUIRED, *, help: str = "") -> Any:
    """A non-empty list of strings (names or paths of no fixed set)."""
    return _field(Spec("strings", default, help=help))


def entries(default: Any = REQUIRED, *, help: str = "") -> Any:
    """A non-empty list of values of any kind (checked by what they are for)."""
    return _field(Spec("entries", default, help=help))


def specs(table: type) -> dict[str, Spec]:
    """The declared keys of a table class, in their order."""
    return {f.name: f.metadata[SPEC] for f in dataclasses.fields(table) if SPEC in f.metadata}


# -- reading a table ---------------------------------------------------------------------

def unknown_keys(table: Mapping[str, Any], known: Mapping[str, Any] | tuple[str, ...], where: Where,
                 error: type[Exception] = SpecError, what: str = "key") -> None:
    """Refuse the first key of `table` that is not `known`, with a did-you-mean (or the
    known keys when none is close)."""
    for key in table:
        if key not in known:
            raise error(f"{where(key)}: unknown {what}{did_you_mean(str(key), known, what, n=1)}")


def values(table: Mapping[str, Any], declared: Mapping[str, Spec], where: Where,
           error: type[Exception] = SpecError) -> dict[str, Any]:
    """Every declared key's value: the table's, checked, else the default; a required
    key left out is refused."""
    out = {}
    for key, spec in declared.items():
        if key in table:
            out[key] = spec.check(table[key], where(key), error)
        elif spec.required:
            raise error(f"{where(key)} is required: {spec.expected()}{spec._why()}")
        else:
            out[key] = list(spec.default) if isinstance(spec.default, list) else spec.default
    return out


def parse(cls: type, table: Any, where: Where, error: type[Exception] = SpecError, **extra: Any) -> Any:
    """An instance of the table class `cls` from a TOML table: unknown keys, kinds,
    ranges and required keys checked; `extra` sets the fields that are not keys."""
    if not isinstance(table, Mapping):
        raise error(f"{where('').rstrip()} must be a table, got {table!r}")
    declared = specs(cls)
    unknown_keys(table, declared, where, error)
    return cls(**values(table, declared, where, error), **extra)


def as_dict(obj: Any) -> dict[str, Any]:
    """A table instance as the dict of its fields (lists copied)."""
    return dataclasses.asdict(obj)
