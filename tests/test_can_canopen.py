"""Interoperability with the canopen library: its EDS reader knows every object the
emulated drives serve, its SDO client reads and writes them through our SDO server, and
its NMT master starts a drive and reads its heartbeat, over a python-can virtual bus
(real frames; a Notifier thread here, in a test only)."""
from __future__ import annotations

import itertools

import can
import canopen
import pytest
from canopen import objectdictionary as cod

from can_bus import eds, sdo
from can_bus.cia402 import DriveNode
from can_bus.dbc import build_database
from can_bus.drives import DriveKind, drives
from can_bus.od import ABORT_NO_OBJECT, ABORT_RANGE, ABORT_READ_ONLY

_channels = itertools.count()


def test_committed_eds_files_are_what_the_drives_serve() -> None:
    assert eds.eds_up_to_date(), "run python -m can_bus eds"


@pytest.mark.parametrize("kind", list(DriveKind))
def test_canopen_reads_every_object_of_the_eds(kind: DriveKind) -> None:
    od = cod.import_od(str(eds.EDS_DIR / f"{kind.value}.eds"))
    node = DriveNode(next(d for d in drives() if d.kind is kind), build_database())
    for e in node.od:
        v = od[e.index] if e.sub == 0 and isinstance(od[e.index], cod.ODVariable) else od[e.index][e.sub]
        assert v.data_type == (cod.INTEGER32 if e.integer else cod.REAL32), (hex(e.index), e.sub)
        assert v.access_type == e.access
        assert v.default == pytest.approx(e.value, rel=1e-6), (hex(e.index), e.sub)


class _Server(can.Listener):
    """One drive node on the bus: our SDO server (can_bus.sdo.serve) answers its SDO
    requests; NMT commands go to the node, which then sends its heartbeat."""

    def __init__(self, bus: can.BusABC, node: DriveNode):
        self.bus, self.node = bus, node

    def _send(self, fid: int, data: bytes) -> None:
        self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))

    def on_message_received(self, msg: can.Message) -> None:
        if msg.arbitration_id == sdo.SDO_RX_BASE + self.node.node_id:
            self._send(sdo.SDO_TX_BASE + self.node.node_id, sdo.serve(self.node.od, bytes(msg.data)))
        elif msg.arbitration_id == 0x000:
            self.node.receive(0x000, bytes(msg.data))
            self._send(0x700 + self.node.node_id, self.node.heartbeat())


@pytest.fixture()
def remote() -> tuple[canopen.RemoteNode, DriveNode]:
    drive = next(d for d in drives() if d.kind is DriveKind.CRAWLER)
    node = DriveNode(drive, build_database())
    node.boot()
    channel = f"canopen-test-{next(_channels)}"
    server_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    notifier = can.Notifier(server_bus, [_Server(server_bus, node)], timeout=0.01)
    network = canopen.Network()
    network.connect(interface="virtual", channel=channel, receive_own_messages=False)
    client = canopen.RemoteNode(drive.node_id, str(eds.EDS_DIR / "crawler.eds"))
    network.add_node(client)
    client.sdo.RESPONSE_TIMEOUT = 2.0
    try:
        yield client, node
    finally:
        network.disconnect()
        notifier.stop()
        server_bus.shutdown()


def test_canopen_sdo_client_reads_and_writes_through_our_server(remote) -> None:
    client, node = remote
    assert client.sdo[0x1000].raw == 0x00020192                       # device type, CiA 402 drive
    assert client.sdo[0x6072].raw == pytest.approx(node.od.read(0x6072))  # max torque, REAL32
    client.sdo[0x6072].raw = 0.5
    assert node.od.read(0x6072) == pytest.approx(0.5)
    client.sdo[0x1017].raw = 50                                        # heartbeat time, INTEGER32
    assert node.od.read(0x1017) == 50 and client.sdo[0x1017].raw == 50


def test_canopen_sdo_client_sees_our_aborts(remote) -> None:
    client, node = remote
    with pytest.raises(canopen.SdoAbortedError) as info:
        client.sdo[0x60F9][1].raw = 1.0                                # calculated gain: read-only
    assert info.value.code == ABORT_READ_ONLY
    with pytest.raises(canopen.SdoAbortedError) as info:
        client.sdo[0x6072].raw = -1.0                                  # a negative torque limit
    assert info.value.code == ABORT_RANGE and node.od.read(0x6072) == 1.0
    with pytest.raises(canopen.SdoAbortedError) as info:
        client.sdo.upload(0x2FFF, 0)                                   # no such object
    assert info.value.code == ABORT_NO_OBJECT


def test_canopen_nmt_master_starts_the_drive_and_reads_its_heartbeat(remote) -> None:
    client, node = remote
    client.nmt.state = "OPERATIONAL"          # canopen sends NMT start to the node
    assert client.nmt.wait_for_heartbeat(timeout=2.0) == "OPERATIONAL"
    assert node.nmt_state == 0x05             # the emulated drive is operational
    client.nmt.state = "PRE-OPERATIONAL"
    assert client.nmt.wait_for_heartbeat(timeout=2.0) == "PRE-OPERATIONAL"
