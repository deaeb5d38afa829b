"""The CAN network's configuration (CanConfig) and the warning of a bus above its design
load."""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from can_bus.busload import BusConfig, ConfigError
from can_bus.cia402 import Mode
from can_bus.drives import DEFAULT_NODES, DriveKind
from can_bus.faults import Fault
from can_bus.layout import DEFAULT_MODES
from can_bus.wire import Drop

TRANSPORTS = ("direct", "virtual")
ENGINES = ("compiled", "python")


class BusLoadWarning(UserWarning):
    """A bus above 70 % (worst-case stuffing): it runs, without the design's headroom."""


@dataclass(frozen=True)
class CanConfig:
    """The network's configuration.

    nodes: drive name -> node ID (can_bus.drives); bitrate in bit/s; rate_hz: control
    (SYNC) rate, 1e9/rate_hz an integer number of ns and a multiple of the master step;
    buses: 1 or 2 (drives split as can_bus.busload does, or by bus_of); heartbeat_s:
    producer heartbeat period (0: none); latency_s: fixed transport latency added to
    every frame's end of frame; stuffing: 'worst' (the bit length busload assumes) or
    'exact' (each frame's own stuff bits); modes: drive kind -> CiA 402 mode; drops and
    seed: frames lost on purpose (tests, fault studies); faults: injected faults
    (can_bus.faults: drop, delay, corrupt, silent node, bus-off); rpdo_timeout_s: the
    drives' RPDO watchdog (0x1400:5; None: 3 control periods, 0: off);
    heartbeat_consumer_s: the host's consumer heartbeat time (0x1016; None: 1.5 producer
    periods, 0: off); interpolate: the drives ramp linearly from the setpoint they run to
    a new one over one control period (CiA 402 interpolation time period 0x60C2) instead
    of stepping to it; transport: 'direct' or 'virtual' (a python-can virtual bus, see the
    module's docstring), the same frames either way; engine: 'compiled' (can_bus.compiled,
    where the configuration allows it) or 'python' (the reference nodes), the same frames
    either way."""

    nodes: Mapping[str, int] = field(default_factory=lambda: dict(DEFAULT_NODES))
    bitrate: int = 1_000_000
    rate_hz: float = 100.0
    buses: int = 1
    bus_of: Mapping[str, int] | None = None
    heartbeat_s: float = 0.1
    latency_s: float = 0.0
    stuffing: str = "worst"
    modes: Mapping[DriveKind, Mode] = field(default_factory=lambda: dict(DEFAULT_MODES))
    drops: tuple[Drop, ...] = ()
    seed: int = 0
    faults: tuple[Fault, ...] = ()
    rpdo_timeout_s: float | None = None
    heartbeat_consumer_s: float | None = None
    interpolate: bool = False
    transport: str = "direct"
    engine: str = "compiled"

    @property
    def rpdo_timeout_ns(self) -> int:
        if self.rpdo_timeout_s is None:
            return 3 * self.period_ns
        return int(round(self.rpdo_timeout_s * 1e9))

    @property
    def heartbeat_consumer_ns(self) -> int:
        if self.heartbeat_consumer_s is None:
            return int(round(1.5 * self.heartbeat_ns))
        return int(round(self.heartbeat_consumer_s * 1e9))

    @property
    def period_ns(self) -> int:
        p = 1e9 / self.rate_hz
        if not math.isfinite(p) or p <= 0 or p != round(p):
            raise ConfigError(f"control rate {self.rate_hz!r} Hz is not an integer number of ns per period")
        return int(round(p))

    @property
    def heartbeat_ns(self) -> int:
        return int(round(self.heartbeat_s * 1e9))

    @property
    def latency_ns(self) -> int:
        return int(round(self.latency_s * 1e9))

    def bus_config(self) -> BusConfig:
        return BusConfig(self.bitrate, self.buses, (float(self.rate_hz),), self.heartbeat_s, dict(self.nodes),
                         None if self.bus_of is None else dict(self.bus_of))

    @classmethod
    def for_fmus(cls, fmus: Sequence[str], **kw: Any) -> CanConfig:
        """The configuration of the drives behind these FMU names ('drive_M1L', 'sea_M1H1',
        'roll_M1', ...), with their default node IDs."""
        names = [f.split("_", 1)[1] if "_" in f else f for f in fmus]
        unknown = [f for f, n in zip(fmus, names) if n not in DEFAULT_NODES]
        if unknown:
            raise ConfigError(f"no drive for FMU(s) {unknown}")
        return cls(nodes={n: DEFAULT_NODES[n] for n in names}, **kw)
