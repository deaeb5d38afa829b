"""Bus load of the drive network: frames per second, bits per frame, utilization, safe rate.

Per control cycle each bus carries a SYNC and, per drive, one RPDO and one TPDO; every
drive also sends a heartbeat at its producer period. EMCY, NMT and SDO traffic is
event-driven and left out (it is what the margin below 100 % is for).

Frame length (CAN 2.0A data frame, 11-bit ID, n data bytes): 47 + 8n bits unstuffed
(SOF, ID, RTR, IDE, r0, DLC, CRC, delimiters, ACK, EOF and the 3-bit intermission), plus
stuff bits in the 34 + 8n bits from SOF to the CRC. Worst case: floor((34 + 8n - 1)/4).
Typical: the stuff bits of representative frames, counted by actually stuffing them.
"""
from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from cantools.database import can

from can_bus import dbc
from can_bus.cia402_words import STATUSWORD_NAMES
from can_bus.drives import DEFAULT_NODES, Drive, DriveKind, drives
from can_bus.protocol import HEARTBEAT_BASE, RPDO1_BASE, SYNC_ID, TPDO1_BASE, NMTState
from cosim.numbers import is_number, whole_in
from cosim.schema import Range, Spec, unknown_keys

WARN_LIMIT = 0.70   # above: warning (headroom for EMCY/SDO bursts and retransmissions)
ERROR_LIMIT = 1.00  # above: the configuration cannot run
CLASSIC_CAN_MAX_BITRATE = 1_000_000


class ConfigError(ValueError):
    """A bus configuration that cannot be used as given."""


class BusOverload(ValueError):
    """A configuration above 100 % on some bus; `suggested_rate` keeps every bus under 70 %."""

    def __init__(self, message: str, suggested_rate: int):
        super().__init__(message)
        self.suggested_rate = suggested_rate


# -- frame bits ------------------------------------------------------------------------
def worst_case_bits(n: int) -> int:
    """Bits of a CAN 2.0A data frame with n data bytes and worst-case stuffing."""
    if not 0 <= n <= 8:
        raise ValueError(f"classic CAN data length is 0..8 bytes, not {n}")
    return 47 + 8 * n + (34 + 8 * n - 1) // 4


def crc15(bits: Sequence[int]) -> int:
    """CAN CRC-15 (polynomial 0x4599) over SOF..data."""
    crc = 0
    for b in bits:
        nxt = b ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= 0x4599
    return crc


def _bits(value: int, width: int) -> list[int]:
    return [(value >> (width - 1 - k)) & 1 for k in range(width)]


def stuffable_bits(frame_id: int, data: bytes) -> list[int]:
    """SOF, 11-bit ID, RTR, IDE, r0, DLC, data, CRC: the bit-stuffed part of a data frame."""
    if not 0 <= frame_id <= 0x7FF:
        raise ValueError(f"11-bit identifier expected, got 0x{frame_id:X}")
    if len(data) > 8:
        raise ValueError(f"classic CAN data length is 0..8 bytes, not {len(data)}")
    head = [0] + _bits(frame_id, 11) + [0, 0, 0] + _bits(len(data), 4)
    for byte in data:
        head += _bits(byte, 8)
    return head + _bits(crc15(head), 15)


def stuff_count(bits: Sequence[int]) -> int:
    """Stuff bits a transmitter inserts: one after every 5 equal bits (stuff bits count in
    the following run)."""
    count, run, last = 0, 0, None
    for b in bits:
        if b == last:
            run += 1
        else:
            last, run = b, 1
        if run == 5:
            count += 1
            last, run = 1 - b, 1  # the inserted complement starts a new run
    return count


def frame_bits(frame_id: int, data: bytes) -> int:
    """Bits on the wire of this exact frame (including the 3-bit intermission)."""
    return 47 + 8 * len(data) + stuff_count(stuffable_bits(frame_id, data))


# -- configuration ---------------------------------------------------------------------
@dataclass(frozen=True)
class BusConfig:
    bitrate: int = 1_000_000
    buses: int = 1
    rates_hz: tuple[float, ...] = (100.0,)
    heartbeat_s: float = 0.1
    nodes: Mapping[str, int] = field(default_factory=lambda: dict(DEFAULT_NODES))
    bus_of: Mapping[str, int] | None = None  # drive -> bus 1|2; default alternates by node ID

    def __post_init__(self) -> None:
        if not whole_in(self.bitrate, 1, CLASSIC_CAN_MAX_BITRATE):
            raise ConfigError(f"bitrate must be an integer in 1..{CLASSIC_CAN_MAX_BITRATE} bit/s, got {self.bitrate!r}")
        if self.buses not in (1, 2) or isinstance(self.buses, bool):
            raise ConfigError(f"buses must be 1 or 2, got {self.buses!r}")
        if not self.rates_hz or any(not is_number(r) or not r > 0 or not math.isfinite(r) for r in self.rates_hz):
            raise ConfigError(f"control rates must be positive numbers in Hz, got {list(self.rates_hz)!r}")
        if not is_number(self.heartbeat_s) or self.heartbeat_s < 0:
            raise ConfigError(f"heartbeat period must be >= 0 s (0: no heartbeat), got {self.heartbeat_s!r}")
        try:
            ds = drives(self.nodes)
        except ValueError as exc:
            raise ConfigError(f"nodes: {exc}") from None
        if not ds:
            raise ConfigError("nodes: no drives configured")
        if self.bus_of is not None:
            for name, bus in self.bus_of.items():
                if name not in self.nodes:
                    raise ConfigError(f"bus_of: {name!r} is not a configured drive")
                if bus not in range(1, self.buses + 1) or isinstance(bus, bool):
                    raise ConfigError(f"bus_of: {name} on bus {bus!r}, but buses = {self.buses}")
            missing = [n for n in self.nodes if n not in self.bus_of]
            if missing:
                raise ConfigError(f"bus_of: no bus given for {', '.join(missing)}")

    def drives_per_bus(self) -> list[list[Drive]]:
        ds = drives(self.nodes)
        if self.bus_of is not None:
            return [[d for d in ds if self.bus_of[d.name] == b + 1] for b in range(self.buses)]
        # Alternating by node ID: left/right crawler drives and neighbouring hinges on
        # different buses, loads within one drive of each other.
        return [ds[b::self.buses] for b in range(self.buses)]

    def with_first(self, n: int) -> BusConfig:
        """The first n drives (node-ID order) of this configuration."""
        ds = drives(self.nodes)
        if not 1 <= n <= len(ds):
            raise ConfigError(f"--nodes must be 1..{len(ds)}, got {n}")
        keep = {d.name: d.node_id for d in ds[:n]}
        bus_of = None if self.bus_of is None else {k: v for k, v in self.bus_of.items() if k in keep}
        return BusConfig(self.bitrate, self.buses, self.rates_hz, self.heartbeat_s, keep, bus_of)


# The file's keys; rate_hz (a number or a list), [nodes] and [bus_of] (drive = integer
# tables) are no Spec kind and are read by load_config; BusConfig checks the rules across
# keys (drives, buses of bus_of).
FILE_KEYS: dict[str, Spec] = {
    "bitrate": Spec("whole", 1_000_000, Range(1, CLASSIC_CAN_MAX_BITRATE), unit="bit/s", help="bit rate of every bus"),
    "buses": Spec("whole", 1, Range(1, 2), help="number of buses"),
    "heartbeat_ms": Spec("number", 100.0, Range(0.0), unit="ms", help="heartbeat period of every drive; 0: none"),
}
_OTHER_KEYS = ("rate_hz", "nodes", "bus_of")


def load_config(path: Path | str) -> BusConfig:
    """A bus configuration from TOML: top-level keys or a [can] table of them.

    bitrate (bit/s), buses (1|2), rate_hz (number or list), heartbeat_ms, [nodes]
    (drive = node ID), [bus_of] (drive = 1|2)."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    table = doc.get("can", doc)
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: [can] must be a table")

    def where(key: str) -> str:
        return f"{path}: {key}"

    unknown_keys(table, (*FILE_KEYS, *_OTHER_KEYS), where, ConfigError)
    kw: dict = {k: FILE_KEYS[k].check(v, where(k), ConfigError) for k, v in table.items() if k in FILE_KEYS}
    if "heartbeat_ms" in kw:
        kw["heartbeat_s"] = kw.pop("heartbeat_ms") / 1000.0
    if "rate_hz" in table:
        r = table["rate_hz"]
        kw["rates_hz"] = tuple(r) if isinstance(r, list) else (r,)
    for key in ("nodes", "bus_of"):
        if key in table:
            if not isinstance(table[key], dict):
                raise ConfigError(f"{path}: {key} must be a table of drive = integer")
            kw[key] = dict(table[key])
    try:
        return BusConfig(**kw)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


# -- representative traffic ------------------------------------------------------------
def _operating_point(kind: DriveKind, rng: np.random.Generator) -> tuple[dict[str, float], dict[str, float]]:
    """RPDO1 and TPDO1 values of a drive climbing at 0.5 m/s (a little seeded jitter so the
    low bits are not all zero)."""
    j = lambda s: float(rng.normal(0.0, s))  # noqa: E731
    oe = next(v for v, n in STATUSWORD_NAMES.items() if n == "OperationEnabled_Following")
    if kind is DriveKind.CRAWLER:
        return ({"Controlword": 0x0F, "TargetVelocity": 20.0 + j(0.05)},
                {"Statusword": oe, "VelocityActual": 20.0 + j(0.05), "TorqueActual": 0.45 + j(0.02),
                 "CurrentActual": 1.3 + j(0.05)})
    if kind is DriveKind.SEA:
        return ({"Controlword": 0x0F, "TargetTorque": 0.3 + j(0.02)},
                {"Statusword": oe, "PositionActual": 0.05 + j(0.005), "TorqueActual": 0.3 + j(0.02),
                 "CurrentActual": 0.3 + j(0.02)})
    return ({"Controlword": 0x0F, "TargetVelocity": j(0.01)},
            {"Statusword": oe, "PositionActual": 0.8 + j(0.001), "TorqueActual": 0.1 + j(0.01),
             "CurrentActual": 0.1 + j(0.01)})


def representative_cycle(ds: Sequence[Drive], db: can.Database, seed: int = 0) -> list[tuple[int, bytes]]:
    """The frames of one control cycle on a bus (SYNC, then each drive's RPDO1 and TPDO1),
    encoded with the DBC at a climbing operating point."""
    rng = np.random.default_rng(seed)
    out: list[tuple[int, bytes]] = [(SYNC_ID, b"")]
    for d in ds:
        rx, tx = _operating_point(d.kind, rng)
        out.append((RPDO1_BASE + d.node_id, bytes(db.get_message_by_frame_id(RPDO1_BASE + d.node_id).encode(rx))))
        out.append((TPDO1_BASE + d.node_id, bytes(db.get_message_by_frame_id(TPDO1_BASE + d.node_id).encode(tx))))
    return out


# -- load ------------------------------------------------------------------------------
@dataclass(frozen=True)
class BusLoad:
    bus: int                       # 1-based
    drives: tuple[str, ...]
    rate_hz: float
    bitrate: int
    frames_per_cycle: int
    cycle_bits_worst: int          # bits of one cycle's frames, worst-case stuffing
    cycle_bits_typical: int        # the same, representative frames actually stuffed
    heartbeat_frames_per_s: float
    heartbeat_bits_per_s_worst: float
    heartbeat_bits_per_s_typical: float

    @property
    def frames_per_s(self) -> float:
        return self.frames_per_cycle * self.rate_hz + self.heartbeat_frames_per_s

    @property
    def bits_per_s_worst(self) -> float:
        return self.cycle_bits_worst * self.rate_hz + self.heartbeat_bits_per_s_worst

    @property
    def bits_per_s_typical(self) -> float:
        return self.cycle_bits_typical * self.rate_hz + self.heartbeat_bits_per_s_typical

    @property
    def bits_per_frame_worst(self) -> float:
        return self.bits_per_s_worst / self.frames_per_s

    @property
    def bits_per_frame_typical(self) -> float:
        return self.bits_per_s_typical / self.frames_per_s

    @property
    def utilization_worst(self) -> float:
        """Fraction of the bit time used, worst-case stuffing (what the limits apply to)."""
        return self.bits_per_s_worst / self.bitrate

    @property
    def utilization_typical(self) -> float:
        return self.bits_per_s_typical / self.bitrate

    def max_rate(self, limit: float) -> int:
        """Highest integer control rate (Hz) with worst-case utilization <= limit."""
        return max(int(math.floor((limit * self.bitrate - self.heartbeat_bits_per_s_worst) / self.cycle_bits_worst)), 0)


def bus_loads(config: BusConfig, db: can.Database | None = None) -> list[BusLoad]:
    """Load per bus and control rate (bus-major order)."""
    db = db if db is not None else dbc.build_database(config.nodes)
    out = []
    hb_worst = worst_case_bits(1)  # heartbeat: one byte, the NMT state
    for b, ds in enumerate(config.drives_per_bus()):
        frames = representative_cycle(ds, db, seed=b)
        worst = sum(worst_case_bits(len(data)) for _, data in frames)
        typical = sum(frame_bits(fid, data) for fid, data in frames)
        hb_rate = len(ds) / config.heartbeat_s if config.heartbeat_s > 0 else 0.0
        hb_typ = (sum(frame_bits(HEARTBEAT_BASE + d.node_id, bytes([NMTState.OPERATIONAL])) for d in ds) / len(ds)
                  if ds else 0.0)
        for rate in config.rates_hz:
            out.append(BusLoad(b + 1, tuple(d.name for d in ds), float(rate), config.bitrate, len(frames),
                               worst, typical, hb_rate, hb_rate * hb_worst, hb_rate * hb_typ))
    return out


def suggested_rate(loads: Sequence[BusLoad]) -> int:
    """Highest rate that keeps every bus at or under 70 % (worst-case stuffing)."""
    return min(ld.max_rate(WARN_LIMIT) for ld in loads)


def check(loads: Sequence[BusLoad]) -> list[str]:
    """Warnings for buses above 70 %; raises BusOverload if any is above 100 %."""
    over = [ld for ld in loads if ld.utilization_worst > ERROR_LIMIT]
    if over:
        rate = suggested_rate(loads)
        worst = max(over, key=lambda ld: ld.utilization_worst)
        raise BusOverload(
            f"bus {worst.bus} at {worst.rate_hz:g} Hz needs {100 * worst.utilization_worst:.1f} % of "
            f"{worst.bitrate / 1e6:g} Mbit/s (worst-case stuffing, {len(worst.drives)} drives): it cannot run; "
            f"highest rate under 70 % on every bus: {rate} Hz (under 100 %: "
            f"{min(ld.max_rate(ERROR_LIMIT) for ld in loads)} Hz)", rate)
    return [f"bus {ld.bus} at {ld.rate_hz:g} Hz is at {100 * ld.utilization_worst:.1f} % (> 70 %) of "
            f"{ld.bitrate / 1e6:g} Mbit/s; highest rate under 70 %: {ld.max_rate(WARN_LIMIT)} Hz"
            for ld in loads if ld.utilization_worst > WARN_LIMIT]


def format_report(loads: Sequence[BusLoad], config: BusConfig) -> str:
    lines = [f"CAN bus load: {len(drives(config.nodes))} drives on {config.buses} bus(es) at "
             f"{config.bitrate / 1e6:g} Mbit/s, heartbeat every {1e3 * config.heartbeat_s:g} ms; "
             f"per cycle SYNC + RPDO1 + TPDO1 per drive, 11-bit IDs",
             f"{'bus':>3} {'drives':>6} {'rate Hz':>8} {'frames/s':>9} {'bits/frame worst':>17} "
             f"{'typical':>8} {'load worst':>11} {'typical':>8} {'max Hz <70%':>12} {'<100%':>6}"]
    for ld in loads:
        lines.append(f"{ld.bus:>3} {len(ld.drives):>6} {ld.rate_hz:>8g} {ld.frames_per_s:>9.0f} "
                     f"{ld.bits_per_frame_worst:>17.1f} {ld.bits_per_frame_typical:>8.1f} "
                     f"{100 * ld.utilization_worst:>10.1f}% {100 * ld.utilization_typical:>7.1f}% "
                     f"{ld.max_rate(WARN_LIMIT):>12d} {ld.max_rate(ERROR_LIMIT):>6d}")
    return "\n".join(lines)
