"""A drive's object dictionary: (index, subindex) -> value, read and written as an SDO would.

Values are SI (N.m, A, rad, rad/s, s) for the scaled quantities, integers for codes; the
PDOs carry them scaled as the DBC says. SDO errors are raised as SDOAbort with the CiA 301
abort code, so an SDO server can answer with it.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

# CiA 301 SDO abort codes used here.
ABORT_NO_OBJECT = 0x06020000
ABORT_NO_SUBINDEX = 0x06090011
ABORT_READ_ONLY = 0x06010002
ABORT_TYPE = 0x06070010
ABORT_RANGE = 0x06090030

Value = int | float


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
    integer: bool = False     # integer objects refuse non-integral values
    minimum: float | None = None
    maximum: float | None = None


class ObjectDictionary:
    """Entries plus write hooks (the drive reacts to e.g. a controlword or mode write)."""

    def __init__(self) -> None:
        self._entries: dict[tuple[int, int], Entry] = {}
        self._hooks: dict[tuple[int, int], Callable[[Value], None]] = {}
        self._check: dict[tuple[int, int], Callable[[Value], str | None]] = {}

    def add(self, index: int, sub: int, name: str, value: Value, access: str = "rw", unit: str = "",
            integer: bool | None = None, minimum: float | None = None, maximum: float | None = None) -> None:
        integer = isinstance(value, int) if integer is None else integer
        self._entries[(index, sub)] = Entry(index, sub, name, value, access, unit, integer, minimum, maximum)

    def on_write(self, index: int, sub: int, hook: Callable[[Value], None],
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
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (e.integer and value != int(value)):
            raise SDOAbort(ABORT_TYPE, index, sub, f"{e.name}: {value!r} is not {'an integer' if e.integer else 'a number'}")
        value = int(value) if e.integer else float(value)
        if (e.minimum is not None and value < e.minimum) or (e.maximum is not None and value > e.maximum):
            raise SDOAbort(ABORT_RANGE, index, sub, f"{e.name}: {value} outside [{e.minimum}, {e.maximum}]")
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
