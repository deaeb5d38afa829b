"""A CAN log read for replay (can_bus.replay): its data frames with their timestamps as
recorded, each checked against the DBC and the robot's network (11-bit identifiers,
classical CAN, finite timestamps in time order); error and remote frames carry no data
for the drives and are counted, not replayed. The formats: can_bus.replay's doc.
"""
from __future__ import annotations

import math
import string
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can

from can_bus import dbc

__all__ = ["LOG_FORMATS", "ReplayError", "Stamped", "Log", "read_frames"]

# extension -> (what it is, python-can's reader)
LOG_FORMATS: dict[str, tuple[str, type]] = {
    ".log": ("candump -l", can.CanutilsLogReader),
    ".asc": ("Vector ASCII", can.ASCReader),
    ".blf": ("Vector binary logging file", can.BLFReader),
}


class ReplayError(ValueError):
    """A log or scenario that cannot be replayed; the message says which and why."""


@dataclass(frozen=True)
class Stamped:
    """A frame with its timestamp as python-can's reader returns it (s, the log's own time)."""

    timestamp: float
    bus: int
    frame_id: int
    data: bytes
    line: int

    @property
    def kind(self) -> str:
        from can_bus.network import frame_kind
        return frame_kind(self.frame_id)


class Log(list):
    """The data frames of a log (Stamped), and how many error and remote frames it had
    (skipped: no data for the drives; the report counts them)."""

    def __init__(self, frames: list[Stamped], skipped: dict[str, int]):
        super().__init__(frames)
        self.skipped = skipped


# The error-frame flag of a SocketCAN identifier (linux/can.h CAN_ERR_FLAG), as candump logs it.
CAN_ERR_FLAG = 0x20000000
# The largest timestamp taken (s): UNIX time in 2096, whose nanoseconds still fit 64 bits.
MAX_TIMESTAMP_S = 4e9


def _candump_error_frames(path: Path) -> set[int]:
    """The positions (1-based, as the reader counts frames) of a candump log's error frames.
    python-can's reader keeps only bus errors as error frames and turns the others into
    29-bit data frames with the flag masked off, so they are found in the text."""
    out, k = set(), 0
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            fields = line.split()
            if not fields:
                continue
            k += 1
            can_id = fields[2].split("#", 1)[0] if len(fields) > 2 else ""
            hex_id = len(can_id) == 8 and all(c in string.hexdigits for c in can_id)
            if hex_id and int(can_id, 16) & CAN_ERR_FLAG:
                out.add(k)
    return out


def _check_frame(path: Path, k: int, m: Any, previous: Stamped | None) -> None:
    """Refuse a data frame the robot's network cannot have carried, or one out of time order."""
    if not math.isfinite(m.timestamp) or abs(m.timestamp) > MAX_TIMESTAMP_S:
        raise ReplayError(f"{path}: frame {k}: timestamp {m.timestamp!r} s (a log's timestamps are finite "
                          f"seconds, at most {MAX_TIMESTAMP_S:g} in magnitude)")
    if previous is not None and m.timestamp < previous.timestamp - 1e-9:
        raise ReplayError(f"{path}: frame {k} (t = {m.timestamp:.6f} s) comes before frame {previous.line} "
                          f"(t = {previous.timestamp:.6f} s): a log is replayed in time order; sort it by timestamp")
    if m.is_extended_id or m.arbitration_id > 0x7FF:
        raise ReplayError(f"{path}: frame {k}: extended identifier 0x{m.arbitration_id:X} "
                          f"(the robot's network uses 11-bit identifiers)")
    if m.is_fd or len(m.data) > 8:
        raise ReplayError(f"{path}: frame {k}: a CAN FD frame or {len(m.data)} data bytes "
                          "(the robot's network is classical CAN: at most 8 data bytes)")


def read_frames(path: str | Path, db: Any) -> Log:
    """The data frames of a log with their timestamps as recorded, each checked against the
    DBC, in time order (error and remote frames are skipped and counted)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in LOG_FORMATS:
        formats = ", ".join(f"{ext} ({what})" for ext, (what, _r) in LOG_FORMATS.items())
        raise ReplayError(f"{path}: unsupported log file extension {path.suffix or '(none)'!r} (the extension "
                          f"says the format); supported: {formats}")
    if not path.is_file():
        raise ReplayError(f"{path}: no such log file")
    what, reader_class = LOG_FORMATS[suffix]
    out: list[Stamped] = []
    skipped = {"error": 0, "remote": 0}
    try:
        error_frames = _candump_error_frames(path) if suffix == ".log" else set()
        reader = reader_class(str(path))
        try:
            for k, m in enumerate(reader, 1):
                if m.is_error_frame or k in error_frames:
                    skipped["error"] += 1
                    continue
                if m.is_remote_frame:
                    skipped["remote"] += 1
                    continue
                _check_frame(path, k, m, out[-1] if out else None)
                ch = can.util.channel2int(m.channel) if m.channel is not None else 0
                data = bytes(m.data)
                _check_decodes(db, path, k, m.timestamp, m.arbitration_id, data)
                out.append(Stamped(float(m.timestamp), ch or 0, m.arbitration_id, data, k))
        finally:
            reader.stop()
    except ReplayError:
        raise
    except Exception as exc:  # a reader's own parse error: say which file
        raise ReplayError(f"{path}: not a readable {suffix} ({what}) CAN log "
                          f"({type(exc).__name__}: {exc})") from None
    if not out:
        raise ReplayError(f"{path}: no CAN data frames in it (is it a {what} log?)")
    return Log(out, skipped)


def _check_decodes(db: Any, path: Path, k: int, ts: float, fid: int, data: bytes) -> None:
    where = f"{path}: frame {k} (t = {ts:.6f} s, 0x{fid:03X}#{data.hex().upper()})"
    try:
        msg = db.get_message_by_frame_id(fid)
    except KeyError:
        raise ReplayError(f"{where}: identifier not in the DBC ({dbc.DBC_PATH.name})") from None
    try:
        msg.decode(data, decode_choices=False)
    except Exception as exc:
        raise ReplayError(f"{where}: the DBC cannot decode it as {msg.name} ({exc})") from None
