"""The frames a CAN network carried: kept in memory, or streamed to log files as they cross
the bus (python-can's writers, picked by the file's extension), with a count per frame kind."""
from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import can

from can_bus.frames import frame_kind

LOG_FORMATS = (".log", ".asc", ".blf")
LOG_FLUSH_S = 1.0   # a streamed log reaches the disk within this wall time


class TrafficLog:
    """The frames in memory (`frames`, all of them unless streamed) and the count per kind."""

    def __init__(self) -> None:
        self.frames: list[can.Message] = []
        self.kinds: Counter[str] = Counter()
        self._sinks: list[Any] = []       # stream's writers
        self._pinned = False              # a state was taken: frames stay in memory for a rollback
        self._sink_flush = 0.0

    def clear(self) -> None:
        self.frames.clear()
        self.kinds.clear()

    def record(self, msg: can.Message) -> None:
        self.kinds[frame_kind(msg.arbitration_id)] += 1
        if not self._sinks or self._pinned:
            self.frames.append(msg)
            return
        for sink in self._sinks:
            sink.on_message_received(msg)
        self._flush_sinks()

    def record_lines(self, lines: str, messages: Callable[[], list[can.Message]]) -> None:
        """Frames as their candump -l lines (the compiled bus formats them as python-can's
        writer does): written as they are to .log files; any other log, and the frames
        kept in memory, get the messages. The kinds are counted by the caller."""
        if not self._sinks or self._pinned:
            self.frames.extend(messages())
            return
        msgs = None
        for sink in self._sinks:
            if isinstance(sink, can.CanutilsLogWriter):
                sink.file.write(lines)
            else:
                msgs = messages() if msgs is None else msgs
                for msg in msgs:
                    sink.on_message_received(msg)
        self._flush_sinks()

    def _flush_sinks(self) -> None:
        now = time.monotonic()
        if now >= self._sink_flush:        # on disk within a second, as the results
            self._sink_flush = now + LOG_FLUSH_S
            for sink in self._sinks:
                if getattr(sink, "file", None) is not None:
                    sink.file.flush()

    def pin(self) -> int:
        """A state is taken: from now on the frames stay in memory (a rollback may drop
        them) until close writes them; the number of frames kept so far."""
        self._pinned = True
        return len(self.frames)

    def restore(self, kept: int, kinds: Mapping[str, int]) -> None:
        """Back to a pinned state: its first `kept` frames and its counts."""
        del self.frames[kept:]
        self.kinds = Counter(kinds)

    def stream(self, *paths: str | Path) -> list[Path]:
        """Write every frame from now on to each path (by python-can's writer for the
        extension, see write) as it crosses the bus instead of keeping it: memory stays
        flat however long the run. close ends the files."""
        out = [_log_path(p) for p in paths]
        self._sinks = [can.Logger(str(p)) for p in out]
        return out

    def close(self) -> None:
        """End the streamed logs (the frames kept for a rollback go in first)."""
        sinks, self._sinks = self._sinks, []
        try:
            for sink in sinks:
                for msg in self.frames:
                    sink.on_message_received(msg)
            if sinks:
                self.frames.clear()
        finally:
            for sink in sinks:
                sink.stop()

    def write(self, path: str | Path) -> Path:
        """Every frame kept, by python-can's writer for the extension: .log (candump -l,
        what `cantools decode` reads; bus 1 is can0), .asc, .blf."""
        path = _log_path(path)
        writer = can.Logger(str(path))
        try:
            for msg in self.frames:
                writer.on_message_received(msg)
        finally:
            writer.stop()
        return path


def _log_path(path: str | Path) -> Path:
    path = Path(path)
    if path.suffix.lower() not in LOG_FORMATS:
        raise ValueError(f"{path}: log format by extension, one of {', '.join(LOG_FORMATS)}")
    path.parent.mkdir(parents=True, exist_ok=True)
    return path
