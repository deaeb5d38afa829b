"""Frames encoded with the DBC cross a python-can virtual bus (no Notifier, polling only)."""
from __future__ import annotations

import can
import pytest

from can_bus import dbc
from can_bus.cia402 import DriveNode, State
from can_bus.drives import drives

DB = dbc.load_database()


def _poll(bus: can.BusABC, tries: int = 100) -> can.Message | None:
    for _ in range(tries):
        msg = bus.recv(timeout=0)
        if msg is not None:
            return msg
    return None


@pytest.fixture
def buses(request):
    channel = f"cocrip-{request.node.name}"  # one channel per test: no cross-talk
    host = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    drive = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    yield host, drive
    host.shutdown()
    drive.shutdown()


def test_frame_crosses_the_virtual_bus(buses):
    host, drive = buses
    data = DB.encode_message("RPDO1_M2L", {"Controlword": 0x0F, "TargetVelocity": -12.5})
    host.send(can.Message(arbitration_id=0x203, data=data, is_extended_id=False, timestamp=0.01))
    got = _poll(drive)
    assert got is not None and got.arbitration_id == 0x203 and not got.is_extended_id and got.dlc == 4
    assert DB.decode_message(got.arbitration_id, got.data) == {"Controlword": "EnableOperation",
                                                                "TargetVelocity": -12.5}
    assert _poll(host, tries=3) is None  # not echoed to the sender


def test_drive_node_over_the_bus(buses):
    host, bus = buses
    node = DriveNode(next(d for d in drives() if d.name == "M1"), DB)
    node.boot()

    def pump() -> None:
        while (msg := bus.recv(timeout=0)) is not None:
            node.receive(msg.arbitration_id, bytes(msg.data))
        for fid, data in node.outbox:
            bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
        node.outbox.clear()

    pump()
    assert DB.decode_message(*(lambda m: (m.arbitration_id, m.data))(_poll(host)))["State"] == "BootUp"
    host.send(can.Message(arbitration_id=0x000, data=DB.encode_message("NMT", {"Command": 1, "NodeId": 13}),
                          is_extended_id=False))
    for cw in (0x06, 0x07, 0x0F):
        host.send(can.Message(arbitration_id=0x20D, is_extended_id=False,
                              data=DB.encode_message("RPDO1_M1", {"Controlword": cw, "TargetVelocity": 3.0})))
        host.send(can.Message(arbitration_id=0x080, data=b"", is_extended_id=False))
        pump()
    assert node.state is State.OPERATION_ENABLED and node.command().setpoint == pytest.approx(3.0)
    tpdos = []
    while (m := host.recv(timeout=0)) is not None:
        tpdos.append(DB.decode_message(m.arbitration_id, m.data))
    assert len(tpdos) == 3 and tpdos[-1]["Statusword"] == "OperationEnabled_Following"
