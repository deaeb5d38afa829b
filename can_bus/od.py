"""A drive's object dictionary: (index, subindex) -> value, read and written as an SDO would.

Values are SI (N.m, A, rad, rad/s, s) for the scaled quantities, REAL32 on the bus;
codes, words and counts are integers of the data type CiA 301/402 gives their object
(0x6040 Controlword UNSIGNED16, 0x6060 Modes of operation INTEGER8, ...), which bounds
them and sizes their SDO transfer. The PDOs carry values scaled as the DBC says. SDO
errors are raised as SDOAbort with the CiA 301 abort code, so an SDO server can answer
with it.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from cosim.numbers import is_number

# CiA 301 SDO abort codes used here.
ABORT_NO_OBJECT = 0x06020000
ABORT_NO_SUBINDEX = 0x06090011
ABORT_READ_ONLY = 0x06010002
ABORT_TYPE = 0x06070010
ABORT_RANGE = 0x06090030

Value = int | float

# CiA 301 basic data types of the entries: name -> (struct code, bytes). SI quantities
# are REAL32; codes, words and counts the integer type CiA 301/402 gives their object.
DATA_TYPES: dict[str, tuple[str, int]] = {
    "UNSIGNED8": ("B", 1), "UNSIGNED16": ("H", 2), "UNSIGNED32": ("I", 4),
    "INTEGER8": ("b", 1), "INTEGER16": ("h", 2), "INTEGER32": ("i", 4), "REAL32": ("f", 4),
}


def type_range(data_type: str) -> tuple[int, int] | None:
    """The integer range of a data type (None for REAL32)."""
    code, size = DATA_TYPES[data_type]
    if code == "f":
        return None
    bits = 8 * size
    return (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if code.islower() else (0, (1 << bits) - 1)


class SDOAbort(Exception):
    def __init__(self, code: int, index: int, sub: int, text: str):
        super().__init__(f"SDO abort 0x{code:08X} at 0x{index:04X}:{sub}: {text}")
        self.code, self.index, self.sub = code, index, sub


@dataclass
class Entry:
    index: int
    sub: int
    name: str
    value: Value
    access: str = "rw"        # "ro" or "rw"
    unit: str = ""
    data_type: str = "REAL32"  # DATA_TYPES; an integer type refuses non-integral values and its range
    minimum: float | None = None
    maximum: float | None = None

    @property
    def integer(self) -> bool:
        return self.data_type != "REAL32"


class ObjectDictionary:
    """Entries plus write hooks (the drive reacts to e.g. a controlword or mode write)."""

    def __init__(self) -> None:
        self._entries: dict[tuple[int, int], Entry] = {}
        self._hooks: dict[tuple[int, int], Callable[[Value], object]] = {}  # return value unused
        self._check: dict[tuple[int, int], Callable[[Value], str | None]] = {}

    def add(self, index: int, sub: int, name: str, value: Value, access: str = "rw", unit: str = "",
            data_type: str | None = None, minimum: float | None = None, maximum: float | None = None) -> None:
        """An entry; data_type defaults to REAL32 for a float value, and must be given for
        an integer one (its CiA 301/402 type decides its size on the bus)."""
        if data_type is None:
            if isinstance(value, int):
                raise ValueError(f"0x{index:04X}:{sub} {name}: give the data type of an integer object")
            data_type = "REAL32"
        if data_type not in DATA_TYPES:
            raise ValueError(f"0x{index:04X}:{sub} {name}: data type {data_type!r}, one of {', '.join(DATA_TYPES)}")
        self._entries[(index, sub)] = Entry(index, sub, name, value, access, unit, data_type, minimum, maximum)

    def on_write(self, index: int, sub: int, hook: Callable[[Value], object],
                 check: Callable[[Value], str | None] | None = None) -> None:
        """`check(value)` returns a reason to refuse the write (abort: value range)."""
        self._hooks[(index, sub)] = hook
        if check is not None:
            self._check[(index, sub)] = check

    def _entry(self, index: int, sub: int) -> Entry:
        e = self._entries.get((index, sub))
        if e is None:
            if any(i == index for i, _ in self._entries):
                raise SDOAbort(ABORT_NO_SUBINDEX, index, sub, "subindex does not exist")
            raise SDOAbort(ABORT_NO_OBJECT, index, sub, "object does not exist")
        return e

    def read(self, index: int, sub: int = 0) -> Value:
        """SDO upload."""
        try:
            return self._entries[(index, sub)].value   # the hot path: drives read every cycle
        except KeyError:
            return self._entry(index, sub).value       # raises the abort

    def write(self, index: int, sub: int, value: Value) -> None:
        """SDO download: access, type and range are checked, then the drive's hook runs."""
        e = self._entry(index, sub)
        if e.access == "ro":
            raise SDOAbort(ABORT_READ_ONLY, index, sub, f"{e.name} is read-only")
        if not is_number(value) or (e.integer and value != int(value)):
            raise SDOAbort(ABORT_TYPE, index, sub,
                           f"{e.name}: {value!r} is not {'an integer' if e.integer else 'a number'}")
        value = int(value) if e.integer else float(value)
        if not math.isfinite(value):
            raise SDOAbort(ABORT_RANGE, index, sub, f"{e.name}: {value} is not a finite number")
        lo: float | None
        hi: float | None
        lo, hi = type_range(e.data_type) or (None, None)
        lo = e.minimum if e.minimum is not None else lo
        hi = e.maximum if e.maximum is not None else hi
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise SDOAbort(ABORT_RANGE, index, sub, f"{e.name}: {value} outside [{lo}, {hi}]")
        check = self._check.get((index, sub))
        reason = check(value) if check else None
        if reason:
            raise SDOAbort(ABORT_RANGE, index, sub, f"{e.name}: {reason}")
        e.value = value
        hook = self._hooks.get((index, sub))
        if hook:
            hook(value)

    def set(self, index: int, sub: int, value: Value) -> None:
        """The drive's own update (no access check, no hook): actual values, statusword."""
        self._entry(index, sub).value = value

    def entry(self, index: int, sub: int = 0) -> Entry:
        return self._entry(index, sub)

    def __contains__(self, key: tuple[int, int]) -> bool:
        return key in self._entries

    def __iter__(self) -> Iterator[Entry]:
        return iter(sorted(self._entries.values(), key=lambda e: (e.index, e.sub)))

    def as_dict(self) -> dict[tuple[int, int], Value]:
        return {(e.index, e.sub): e.value for e in self}
