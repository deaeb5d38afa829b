"""Fault injection on the emulated CAN network: frames dropped, delayed or corrupted over a
time window, a node that goes silent, a bus-off period.

A fault spec is a table (a scenario's `[[can.fault]]`, or a dict in code) with the fields
of Fault below, each declared once as a cosim.schema Spec (FAULT_SPECS; docs/scenarios.md
is generated from them) but `ids`; _ALLOWED says which fields each kind reads.

Windows are half-open, [start_s, stop_s). Silent and bus-off act when a frame is queued,
corruption too (the wire carries the corrupted frame for its real length), drops and
delays when the frame leaves the wire. Everything random comes from the network's seed.
"""
from __future__ import annotations

import dataclasses
import fnmatch
import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.schema import REQUIRED, Spec, choice, number, specs, text, unknown_keys, values, whole
from cosim.suggest import did_you_mean

FAULT_KINDS = ("drop", "delay", "corrupt", "silent", "bus_off")
CORRUPT_MODES = ("bits", "dlc")
# `ids` takes integers and names, one or a list: no Spec kind fits, so parse_fault and
# check() validate it by hand.
IDS_HELP = ("frames it applies to (drop, delay, corrupt; required there): COB-IDs (0x201 or 513) or DBC message "
            "names (\"RPDO1_M1L\", \"SYNC\", \"NMT\"; shell patterns such as \"RPDO1_M?L\"), one or a list")
_NEEDS_IDS = ("drop", "delay", "corrupt")
# Which fields each kind reads (others are refused, so a misplaced one is not silently ignored).
_ALLOWED: dict[str, frozenset[str]] = {
    "drop": frozenset({"kind", "ids", "start_s", "stop_s", "every", "bus"}),
    "delay": frozenset({"kind", "ids", "start_s", "stop_s", "every", "bus", "delay_us"}),
    "corrupt": frozenset({"kind", "ids", "start_s", "stop_s", "every", "bus", "corrupt", "bits"}),
    "silent": frozenset({"kind", "node", "start_s", "stop_s"}),
    "bus_off": frozenset({"kind", "start_s", "stop_s", "bus"}),
}


class FaultSpecError(ValueError):
    """A fault spec that cannot be used; the message names the field and the fix."""


@dataclass(frozen=True)
class Fault:
    """One injected fault (see the module docstring); ids are names or COB-IDs as given."""

    kind: str = choice(REQUIRED, FAULT_KINDS, help="what happens: frames dropped, delayed or corrupted, a drive "
                                                   "that goes silent, a bus that carries nothing")
    ids: tuple[int | str, ...] = ()
    node: str | None = text(None, help="silent: the drive that goes silent, e.g. \"M2L\"; required there")
    start_s: float = number(0.0, 0.0, unit="s", help="window start")
    stop_s: float = number(math.inf, 0.0, unit="s", lo_open=True, help="window end; inf is the end of the run")
    every: int = whole(1, 1, help="the every-th matching frame in the window; 1: all")
    delay_us: float = number(0.0, 0.0, unit="us", help="delay: extra delivery delay, > 0; required there")
    bus: int | None = whole(None, 1, help="1-based bus it applies to, by default every bus; bus_off: the bus "
                                          "that carries nothing, by default 1")
    corrupt: str = choice("bits", CORRUPT_MODES, help="corrupt: bits flips payload bits, dlc sends a wrong length")
    bits: int = whole(1, 1, 64, help="corrupt: number of flipped bits")

    def __post_init__(self) -> None:
        check(self)

    def active(self, t_ns: int) -> bool:
        t = t_ns / 1e9
        return self.start_s <= t < self.stop_s

    def as_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": self.kind, "start_s": self.start_s,
                             "stop_s": None if math.isinf(self.stop_s) else self.stop_s}
        if self.kind in _NEEDS_IDS:
            d.update(ids=list(self.ids), every=self.every)
        if self.kind == "delay":
            d["delay_us"] = self.delay_us
        if self.kind == "corrupt":
            d.update(corrupt=self.corrupt, bits=self.bits)
        if self.kind == "silent":
            d["node"] = self.node
        if self.kind != "silent" and self.bus is not None:
            d["bus"] = self.bus
        return d


FAULT_SPECS: dict[str, Spec] = specs(Fault)
FIELDS = tuple(f.name for f in dataclasses.fields(Fault))


def _key(key: str) -> str:
    return key   # the place a message names: the field (parse_faults adds which fault)


def _declared(kind: str) -> dict[str, Spec]:
    """The Specs of the fields a kind reads, in their order."""
    return {k: s for k, s in FAULT_SPECS.items() if k in _ALLOWED[kind]}


def _at_default(value: Any, spec: Spec) -> bool:
    """A field left at its default (same value and type; None and stop_s's inf mean 'not
    set'), which is valid by declaration."""
    return type(value) is type(spec.default) and value == spec.default


def check(f: Fault) -> None:
    """The fields its kind reads against their Specs, then the rules across fields that
    no Spec states (names are resolved against a database by resolve_ids)."""
    FAULT_SPECS["kind"].check(f.kind, "kind", FaultSpecError)
    for name, spec in _declared(f.kind).items():
        if not _at_default(getattr(f, name), spec):
            spec.check(getattr(f, name), name, FaultSpecError)
    _check_across(f)


def _check_across(f: Fault) -> None:
    """What no Spec can say: the window's order, ids (numbers or names), and the fields
    a kind needs although each has a default."""
    if f.stop_s <= f.start_s:
        raise FaultSpecError(f"stop_s = {f.stop_s:g} is not after start_s = {f.start_s:g} "
                             "(the window is [start_s, stop_s))")
    if f.kind in _NEEDS_IDS:
        if not f.ids:
            raise FaultSpecError(f"a {f.kind} fault needs ids (COB-IDs or DBC message names such as 'RPDO1_M1L')")
        for i in f.ids:
            if isinstance(i, bool) or not isinstance(i, (int, str)) or (isinstance(i, int) and not 0 <= i <= 0x7FF):
                raise FaultSpecError(f"ids: {i!r} is neither an 11-bit COB-ID (0..0x7FF) nor a message name")
    if f.kind == "delay" and not f.delay_us > 0:
        raise FaultSpecError(f"a delay fault needs delay_us > 0 (extra delivery delay in us), got {f.delay_us!r}")
    if f.kind == "silent" and not f.node:
        raise FaultSpecError("a silent fault needs node (the drive that stops sending, e.g. 'M2L')")


def _ids(ids: Any) -> tuple[int | str, ...]:
    """The ids as a tuple (a single name or COB-ID counts as a list of one)."""
    if isinstance(ids, (str, int)) and not isinstance(ids, bool):
        ids = [ids]
    if not isinstance(ids, (list, tuple)):
        raise FaultSpecError(f"ids must be a list of COB-IDs or message names, got {ids!r}")
    return tuple(ids)


def parse_fault(table: Mapping[str, Any]) -> Fault:
    """A Fault from a spec table; FaultSpecError names what is wrong."""
    if not isinstance(table, Mapping):
        raise FaultSpecError(f"a fault must be a table, got {table!r}")
    kind = values(table, {"kind": FAULT_SPECS["kind"]}, _key, FaultSpecError)["kind"]
    unknown_keys(table, FIELDS, _key, FaultSpecError, what="field")
    for key in table:
        if key not in _ALLOWED[kind]:
            raise FaultSpecError(f"{key}: not a field of a {kind} fault "
                                 f"(its fields: {', '.join(sorted(_ALLOWED[kind]))})")
    # as_dict writes an open window as stop_s = None
    given = {k: v for k, v in table.items() if not (k == "stop_s" and v is None)}
    kw = values(given, _declared(kind), _key, FaultSpecError)
    if "ids" in table:
        kw["ids"] = _ids(table["ids"])
    if kind == "bus_off" and kw["bus"] is None:
        kw["bus"] = 1
    return Fault(**kw)


def parse_faults(tables: Sequence[Mapping[str, Any]]) -> tuple[Fault, ...]:
    """Every spec of a list; the error says which one (1-based) is wrong."""
    if not isinstance(tables, (list, tuple)):
        raise FaultSpecError(f"faults must be a list of tables ([[can.fault]]), got {tables!r}")
    out = []
    for k, t in enumerate(tables, 1):
        try:
            out.append(parse_fault(t))
        except FaultSpecError as exc:
            raise FaultSpecError(f"fault #{k}: {exc}") from None
    return tuple(out)


def resolve_ids(ids: Sequence[int | str], db: Any) -> tuple[int, ...]:
    """COB-IDs of names (DBC message names, patterns allowed) and numbers."""
    names = {m.name: m.frame_id for m in db.messages}
    out: list[int] = []
    for i in ids:
        if isinstance(i, int):
            out.append(i)
            continue
        hits = [fid for n, fid in names.items() if fnmatch.fnmatchcase(n, i)]
        if not hits:
            raise FaultSpecError(f"ids: no message {i!r} on this network{did_you_mean(i, names, 'message name', n=2)}")
        out += hits
    return tuple(sorted(set(out)))


class FaultPolicy:
    """Applies a network's faults frame by frame; counts what each did.

    drive_index: drive name -> the network's source index of that drive; buses: number
    of buses; db: the network's DBC database (names, and the expected DLC per ID)."""

    def __init__(self, faults: Sequence[Fault], db: Any, drive_index: Mapping[str, int], buses: int, seed: int):
        self.faults = tuple(faults)
        self.ids: list[frozenset[int]] = []
        self.source: list[int | None] = []
        for f in self.faults:
            self.ids.append(frozenset(resolve_ids(f.ids, db)) if f.kind in _NEEDS_IDS else frozenset())
            if f.bus is not None and f.bus > buses:
                raise FaultSpecError(f"{f.kind} fault: bus {f.bus}, but the network has {buses} bus(es)")
            if f.kind == "silent":
                if f.node is None or f.node not in drive_index:
                    raise FaultSpecError(f"silent fault: no drive {f.node!r} on this network"
                                         f"{did_you_mean(str(f.node), drive_index, 'drive', n=2)}")
                self.source.append(drive_index[f.node])
            else:
                self.source.append(None)
        self._length = {m.frame_id: m.length for m in db.messages}
        self._db = db
        self.seed = seed
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed + 0x5EED)
        self.seen: Counter[tuple[int, int]] = Counter()  # (fault, id) -> matching frames in the window
        self.hits: Counter[int] = Counter()               # fault -> frames it acted on
        self.corrupted: list[dict[str, Any]] = []         # what each corruption made of a frame

    def _match(self, k: int, bus: int, fid: int, t_ns: int) -> bool:
        f = self.faults[k]
        if fid not in self.ids[k] or (f.bus is not None and f.bus != bus + 1) or not f.active(t_ns):
            return False
        self.seen[(k, fid)] += 1
        return self.seen[(k, fid)] % f.every == 0

    def suppressed(self, bus: int, source: int, t_ns: int) -> bool:
        """A frame queued at t_ns that never reaches the wire: its sender is silent, or its
        bus is off."""
        out = False
        for k, f in enumerate(self.faults):
            if ((f.kind == "silent" and self.source[k] == source) or (f.kind == "bus_off" and f.bus == bus + 1)) \
                    and f.active(t_ns):
                self.hits[k] += 1
                out = True
        return out

    def corrupt(self, bus: int, fid: int, data: bytes, t_ns: int) -> bytes | None:
        """The corrupted payload of a frame queued at t_ns, or None (left alone)."""
        out = None
        for k, f in enumerate(self.faults):
            if f.kind != "corrupt" or not self._match(k, bus, fid, t_ns):
                continue
            d = bytearray(data if out is None else out)
            if f.corrupt == "dlc" or not d:  # nothing to flip in an empty frame: wrong DLC then
                n = len(d)
                new = int(self.rng.choice([m for m in range(9) if m != n]))
                d = d[:new] if new < n else d + bytes(self.rng.integers(0, 256, new - n, dtype=np.uint8).tolist())
            else:
                nbits = 8 * len(d)
                for b in self.rng.choice(nbits, size=min(f.bits, nbits), replace=False).tolist():
                    d[b // 8] ^= 1 << (b % 8)
            out = bytes(d)
            self.hits[k] += 1
        if out is not None:
            self.corrupted.append({"t_ns": t_ns, "id": fid, "sent": data.hex(), "corrupted": out.hex(),
                                   "detectable": self.detectable(fid, out)})
        return out

    def detectable(self, fid: int, data: bytes) -> bool:
        """Whether a receiver can tell the frame is bad from the DBC alone: wrong DLC, not
        decodable, or a value outside its range. A flipped bit that leaves every signal in
        range is a valid frame to any receiver (the layout has no checksum)."""
        from can_bus.dbc import out_of_range

        n = self._length.get(fid)
        if n is None:
            return True  # no such message on this network: every receiver ignores it
        if len(data) != n:
            return True
        try:
            msg = self._db.get_message_by_frame_id(fid)
            return bool(out_of_range(msg, msg.decode(bytes(data), decode_choices=False)))
        except Exception:
            return True

    def lost(self, bus: int, fid: int, t_ns: int) -> bool:
        """A frame ending at t_ns that reaches no receiver."""
        out = False
        for k, f in enumerate(self.faults):
            if f.kind == "drop" and self._match(k, bus, fid, t_ns):
                self.hits[k] += 1
                out = True
        return out

    def delay_ns(self, bus: int, fid: int, t_ns: int) -> int:
        """Extra delivery delay of a frame ending at t_ns."""
        extra = 0
        for k, f in enumerate(self.faults):
            if f.kind == "delay" and self._match(k, bus, fid, t_ns):
                self.hits[k] += 1
                extra += int(round(f.delay_us * 1e3))
        return extra

    def report(self) -> list[dict[str, Any]]:
        return [{**f.as_dict(), "frames_affected": self.hits[k]} for k, f in enumerate(self.faults)]

    def snapshot(self) -> tuple:
        return Counter(self.seen), Counter(self.hits), list(self.corrupted), self.rng.bit_generator.state

    def restore(self, snap: tuple) -> None:
        seen, hits, corrupted, rng = snap
        self.seen, self.hits, self.corrupted = Counter(seen), Counter(hits), list(corrupted)
        self.rng.bit_generator.state = rng
