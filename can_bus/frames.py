"""CAN frames as the network carries them: a python-can message with a fast copy, and the
CANopen function of an identifier (the pre-defined connection set)."""
from __future__ import annotations

from typing import Any

import can

from can_bus.protocol import NMT_ID, SYNC_ID


class Frame(can.Message):
    """A classic CAN data frame as python-can carries it, with a direct copy: the virtual
    bus deep-copies every frame it delivers, and the generic deepcopy machinery was a
    fifth of the network's time. Same fields, same values."""

    __slots__ = ()

    def __deepcopy__(self, memo: Any) -> Frame:
        return Frame(timestamp=self.timestamp, arbitration_id=self.arbitration_id, is_extended_id=self.is_extended_id,
                     is_remote_frame=self.is_remote_frame, is_error_frame=self.is_error_frame, channel=self.channel,
                     dlc=self.dlc, data=bytearray(self.data), is_fd=self.is_fd, is_rx=self.is_rx,
                     bitrate_switch=self.bitrate_switch, error_state_indicator=self.error_state_indicator)


def frame_kind(frame_id: int) -> str:
    """The CANopen function of an 11-bit identifier (pre-defined connection set)."""
    kind = _KINDS.get(frame_id)
    if kind is None:
        kind = _KINDS[frame_id] = _frame_kind(frame_id)
    return kind


_KINDS: dict[int, str] = {}   # frame_kind per identifier: asked twice for every frame


def _frame_kind(frame_id: int) -> str:
    if frame_id == NMT_ID:
        return "NMT"
    if frame_id == SYNC_ID:
        return "SYNC"
    base = frame_id & 0x780
    return {0x080: "EMCY", 0x180: "TPDO1", 0x200: "RPDO1", 0x300: "RPDO2", 0x580: "SDO_tx", 0x600: "SDO_rx",
            0x700: "HEARTBEAT"}.get(base, "other")
