"""Time on the wire of one CAN bus: arbitration, frame length, delivery, lost frames.

Deterministic and in simulation time (integer ns). Whenever the bus is idle, the pending
frame with the lowest identifier wins arbitration (ties: the one queued first) and
occupies the bus for its bit length over the bitrate; it reaches its receivers at its end
of frame plus an optional fixed transport latency. The bit length includes the 3-bit
intermission, so frames can follow each other back to back.
"""
from __future__ import annotations

import heapq
import math
from collections import Counter, deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np

from can_bus.busload import frame_bits, worst_case_bits

STUFFING = ("worst", "exact")

# A queued frame: (identifier, sequence number, data, source, queued at ns); source -1 is
# the host, otherwise the index of the drive that sends it. Tuples: cheap to copy.
Frame = tuple[int, int, bytes, int, int]


@dataclass(frozen=True)
class Drop:
    """Frames of one identifier that are lost: they occupy the wire but reach no receiver.

    every: the every-th, 2*every-th, ... frame of this ID (0: none); at: these occurrences
    (1 = the first frame of this ID); probability: each frame at random, from the
    network's seeded generator. Only frames ending within [start_s, stop_s) count as lost."""

    frame_id: int
    every: int = 0
    at: tuple[int, ...] = ()
    probability: float = 0.0
    start_s: float = 0.0
    stop_s: float = math.inf

    def __post_init__(self) -> None:
        if not 0 <= self.frame_id <= 0x7FF:
            raise ValueError(f"Drop: 11-bit identifier expected, got {self.frame_id!r}")
        if self.every < 0 or not 0.0 <= self.probability <= 1.0:
            raise ValueError(f"Drop 0x{self.frame_id:03X}: every >= 0 and 0 <= probability <= 1")


class DropPolicy:
    """Decides, per transmitted frame, whether it is lost (occurrences counted per ID)."""

    def __init__(self, drops: Sequence[Drop], seed: int):
        self.rules: dict[int, list[Drop]] = {}
        for d in drops:
            self.rules.setdefault(d.frame_id, []).append(d)
        self.seed = seed
        self.reset()

    def reset(self) -> None:
        self.count: Counter[int] = Counter()
        self.rng = np.random.default_rng(self.seed)

    def lost(self, frame_id: int, t_ns: int) -> bool:
        rules = self.rules.get(frame_id)
        if not rules:
            return False
        self.count[frame_id] += 1
        k = self.count[frame_id]
        t = t_ns / 1e9
        out = False
        for r in rules:
            # the generator is drawn for every frame a random rule covers, in or out of its
            # window, so the pattern does not depend on the windows
            hit = r.probability > 0.0 and bool(self.rng.random() < r.probability)
            if r.start_s <= t < r.stop_s and (hit or (r.every and k % r.every == 0) or k in r.at):
                out = True
        return out

    def snapshot(self) -> tuple:
        return dict(self.count), self.rng.bit_generator.state

    def restore(self, snap: tuple) -> None:
        self.count = Counter(snap[0])
        self.rng.bit_generator.state = snap[1]


class Wire:
    """One bus: the frames waiting for it, the one on it, those on their way to receivers."""

    def __init__(self, index: int, bitrate: int, latency_ns: int = 0, stuffing: str = "worst"):
        if stuffing not in STUFFING:
            raise ValueError(f"stuffing must be one of {STUFFING}, got {stuffing!r}")
        self.index, self.bitrate, self.latency_ns = index, bitrate, latency_ns
        self.exact = stuffing == "exact"
        self._bits_dlc = [worst_case_bits(n) for n in range(9)]
        self.reset()

    def reset(self) -> None:
        self.pending: list[tuple[int, int, Frame]] = []   # heap on (identifier, sequence)
        self.current: tuple[Frame, int, int] | None = None  # frame, start ns, bits
        self.end_ns: int | None = None                     # end of the current frame
        self.inflight: deque = deque()                     # (deliver ns, message, source, queued ns)
        self.frames = 0        # transmitted (lost ones included)
        self.bits = 0
        self.lost = 0

    def bits_of(self, frame_id: int, data: bytes) -> int:
        return frame_bits(frame_id, data) if self.exact else self._bits_dlc[len(data)]

    def queue(self, frame: Frame) -> None:
        heapq.heappush(self.pending, (frame[0], frame[1], frame))

    def start(self, now_ns: int) -> None:
        """Arbitration at now_ns (the bus is idle): the lowest pending identifier goes."""
        frame = heapq.heappop(self.pending)[2]
        bits = self.bits_of(frame[0], frame[2])
        self.current = (frame, now_ns, bits)
        self.end_ns = now_ns + (bits * 1_000_000_000 + self.bitrate // 2) // self.bitrate

    def finish(self) -> tuple[Frame, int, int]:
        """The current frame leaves the wire: (frame, start ns, bits)."""
        cur = cast("tuple[Frame, int, int]", self.current)  # set by start()
        self.current = self.end_ns = None
        self.frames += 1
        self.bits += cur[2]
        return cur

    def snapshot(self) -> tuple:
        return (list(self.pending), self.current, self.end_ns, deque(self.inflight), self.frames, self.bits,
                self.lost)

    def restore(self, snap: tuple) -> None:
        pending, self.current, self.end_ns, inflight, self.frames, self.bits, self.lost = snap
        self.pending = list(pending)
        self.inflight = deque(inflight)
