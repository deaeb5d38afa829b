"""PDO payloads packed by `struct` instead of cantools' bit-level codec: the frame path
encodes and decodes 30 PDOs per control period, and cantools' generic codec was a sixth
of the network's time.

A `Codec` is built from the cantools message and uses cantools' own scaling
(`conversion.numeric_scaled_to_raw`, `raw_to_scaled`), so its bytes and values are
cantools' (tests/test_can_pdo_codec.py compares them over every raw value). It applies
to messages whose signals are little-endian integers of 8, 16 or 32 bits on byte
boundaries (every PDO of cocrip.dbc); any other message, and any value struct cannot
pack, goes through cantools itself. The codec also holds the range check of a received
frame (cantools checks ranges only when encoding).
"""
from __future__ import annotations

import math
import struct
import weakref
from collections.abc import Mapping
from typing import Any

_INT = {(8, False): "B", (8, True): "b", (16, False): "H", (16, True): "h", (32, False): "I", (32, True): "i"}


class Codec:
    """encode(values) -> bytes and decode(data) -> {name: value}, as
    `message.encode(values, strict=False)` and `message.decode(data, decode_choices=False)`
    for a payload of the message's length."""

    def __init__(self, message: Any):
        self.message = message
        self.frame_id, self.length, self.name = message.frame_id, message.length, message.name
        self._struct = _layout(message)
        sigs = sorted(message.signals, key=lambda s: s.start)
        self._names = tuple(s.name for s in sigs)
        self._conv = tuple(s.conversion for s in sigs)
        # per signal: name, the range widened by half a bit (the ends themselves decode
        # with rounding error), the range
        self._bounds = tuple((sig.name,
                              -math.inf if sig.minimum is None else sig.minimum - abs(sig.scale) / 2,
                              math.inf if sig.maximum is None else sig.maximum + abs(sig.scale) / 2,
                              sig.minimum, sig.maximum) for sig in message.signals)

    @property
    def fast(self) -> bool:
        return self._struct is not None

    def encode(self, values: Mapping[str, Any]) -> bytes:
        st = self._struct
        if st is not None:
            try:
                raws = []
                for name, conv in zip(self._names, self._conv):
                    v = values[name]
                    if type(v) is not float and type(v) is not int:   # cantools' own type rules
                        raise TypeError
                    raws.append(conv.numeric_scaled_to_raw(v))
                return st.pack(*raws)
            except (KeyError, TypeError, struct.error):
                pass  # cantools says what it makes of such a value
        return bytes(self.message.encode(values, strict=False))

    def decode(self, data: bytes) -> dict[str, Any]:
        st = self._struct
        if st is None or len(data) != self.length:
            return self.message.decode(bytes(data), decode_choices=False)
        return {name: conv.raw_to_scaled(raw, False)
                for name, conv, raw in zip(self._names, self._conv, st.unpack(data))}

    def out_of_range(self, decoded: Mapping[str, Any]) -> list[str]:
        """Signals of a decoded frame (scaled, choices not decoded) outside their DBC range."""
        bad = []
        for name, lo, hi, mn, mx in self._bounds:
            v = decoded.get(name)
            if v is None or isinstance(v, str):
                continue
            if not lo <= v <= hi:
                bad.append(f"{name} = {float(v):g} outside [{mn:g}, {mx:g}]")
        return bad


_CODECS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def codec(message: Any) -> Codec:
    """The codec of a cantools message (one per message object, shared by every node)."""
    c = _CODECS.get(message)
    if c is None:
        c = _CODECS[message] = Codec(message)
    return c


def _layout(message: Any) -> struct.Struct | None:
    """The struct of the message's payload, or None if its signals do not fit one."""
    fmt, bit = "<", 0
    for s in sorted(message.signals, key=lambda s: s.start):
        code = _INT.get((s.length, bool(s.is_signed)))
        if (code is None or s.byte_order != "little_endian" or s.is_float or s.start % 8 or s.start < bit
                or s.is_multiplexer or s.multiplexer_ids):
            return None
        fmt += "x" * ((s.start - bit) // 8) + code
        bit = s.start + s.length
    if bit > 8 * message.length or message.is_container:
        return None
    return struct.Struct(fmt + "x" * ((8 * message.length - bit) // 8))
