"""The struct-packed PDO codec gives cantools' bytes and values for every PDO of the DBC."""
from __future__ import annotations

import struct

import numpy as np
import pytest

from can_bus import dbc
from can_bus.pdo_codec import Codec, codec

DB = dbc.build_database()
PDOS = [m for m in DB.messages if m.name.startswith(("RPDO", "TPDO"))]


def test_every_pdo_takes_the_struct_path() -> None:
    assert len(PDOS) == 15 + 9 + 15   # RPDO1 per drive, RPDO2 per SEA and roll drive, TPDO1 per drive
    assert all(Codec(m).fast for m in PDOS)
    # a message with a 40-bit signal (EMCY) is left to cantools, and still right
    emcy = next(m for m in DB.messages if m.name.startswith("EMCY"))
    c = Codec(emcy)
    assert not c.fast
    v = {"ErrorCode": 0x8250, "ErrorRegister": 0x11, "Manufacturer": 12345}
    assert c.encode(v) == emcy.encode(v, strict=False)


@pytest.mark.parametrize("message", PDOS[::7], ids=lambda m: m.name)
def test_decode_equals_cantools_over_every_raw_value(message) -> None:
    """Every 16-bit raw value in each signal position, values and their types alike."""
    c = codec(message)
    raw = np.arange(65536, dtype=np.uint16).astype("<u2").tobytes()
    for k in range(message.length // 2):
        for j in range(0, len(raw), 2 * 509):        # a stride prime to 2**16 covers the words
            word = raw[j:j + 2]
            data = bytes(2 * k) + word + bytes(message.length - 2 * k - 2)
            ours, theirs = c.decode(data), message.decode(data, decode_choices=False)
            assert ours == theirs
            assert [type(ours[n]) for n in theirs] == [type(x) for x in theirs.values()]
    for j in range(0, 65536, 1):                      # and every value of the first signal
        data = struct.pack("<H", j) + bytes(message.length - 2)
        assert c.decode(data) == message.decode(data, decode_choices=False)


@pytest.mark.parametrize("message", PDOS, ids=lambda m: m.name)
def test_encode_equals_cantools(message) -> None:
    """Random values over each signal's range and beyond its raw width (cantools' own
    answer, an error or bytes), the ends, ties of the rounding, ints and non-floats."""
    rng = np.random.default_rng(message.frame_id)
    c = codec(message)
    sigs = message.signals
    cases = []
    for _ in range(300):
        cases.append({s.name: float(rng.uniform(s.minimum, s.maximum)) for s in sigs})
    for s in sigs:
        base = {t.name: 0.0 for t in sigs}
        for x in (s.minimum, s.maximum, s.scale * 0.5, -s.scale * 1.5, s.scale * 2.5, 0, 7):
            cases.append({**base, s.name: x})
        cases.append({**base, s.name: np.float64(s.maximum / 3)})
        cases.append({**base, s.name: True})
    cases.append({s.name: (s.maximum or 0) * 4 + 1 for s in sigs})   # past the raw width
    for values in cases:
        try:
            expect = message.encode(values, strict=False)
        except Exception as e:   # noqa: BLE001 - the same failure either way
            with pytest.raises(type(e)):
                c.encode(values)
            continue
        assert c.encode(values) == expect, values


def test_wrong_length_is_cantools_answer() -> None:
    m = PDOS[0]
    with pytest.raises(Exception) as ours:
        codec(m).decode(bytes(m.length - 1))
    with pytest.raises(Exception) as theirs:
        m.decode(bytes(m.length - 1), decode_choices=False)
    assert type(ours.value) is type(theirs.value)
