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
from can_bus.od import ABORT_NO_OBJECT, ABORT_RANGE, ABORT_READ_ONLY, ABORT_TYPE

_channels = itertools.count()


def test_committed_eds_files_are_what_the_drives_serve() -> None:
    assert eds.eds_up_to_date(), "run python -m can_bus eds"


@pytest.mark.parametrize("kind", list(DriveKind))
def test_canopen_reads_every_object_of_the_eds(kind: DriveKind) -> None:
    od = cod.import_od(str(eds.EDS_DIR / f"{kind.value}.eds"))
    node = DriveNode(next(d for d in drives() if d.kind is kind), build_database())
    for e in node.od:
        v = od[e.index] if e.sub == 0 and isinstance(od[e.index], cod.ODVariable) else od[e.index][e.sub]
        assert v.data_type == getattr(cod, e.data_type), (hex(e.index), e.sub)
        assert v.access_type == e.access
        assert v.default == pytest.approx(e.value, rel=1e-6), (hex(e.index), e.sub)


@pytest.mark.parametrize("kind", list(DriveKind))
def test_the_host_encodes_every_object_by_the_type_its_eds_declares(kind: DriveKind) -> None:
    # The host knows the drives only through their EDS files (canopen's reader), as a
    # CANopen master does; what it reads there is what each drive's SDO server expects.
    for d in (d for d in drives() if d.kind is kind):
        for e in DriveNode(d, build_database()).od:
            assert eds.eds_data_type(kind, e.index, e.sub) == e.data_type, (d.name, hex(e.index), e.sub)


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
    client.sdo[0x1017].raw = 50                                        # heartbeat time, UNSIGNED16
    assert node.od.read(0x1017) == 50 and client.sdo[0x1017].raw == 50


# CiA 301/402 types of objects a CANopen tool knows by number
CIA_TYPES = {(0x1000, 0): cod.UNSIGNED32, (0x1001, 0): cod.UNSIGNED8, (0x1017, 0): cod.UNSIGNED16,
             (0x1400, 0): cod.UNSIGNED8, (0x1400, 1): cod.UNSIGNED32, (0x1400, 2): cod.UNSIGNED8,
             (0x603F, 0): cod.UNSIGNED16, (0x6040, 0): cod.UNSIGNED16, (0x6041, 0): cod.UNSIGNED16,
             (0x605A, 0): cod.INTEGER16, (0x6060, 0): cod.INTEGER8, (0x6061, 0): cod.INTEGER8,
             (0x6502, 0): cod.UNSIGNED32}


def test_canopen_sdo_client_reads_every_entry_with_its_type(remote) -> None:
    """Every object of the drive through canopen's SDO client, decoded by the EDS's type:
    the drive's own value, and the response's size is the type's (canopen checks it);
    the objects CiA 301/402 types are typed so."""
    client, node = remote
    node.od.set(0x6041, 0, 0xF237)               # values that need the unsigned type to read right
    node.od.set(0x603F, 0, 0x8250)
    for e in node.od:
        var = client.sdo[e.index] if e.sub == 0 and not isinstance(client.object_dictionary[e.index], cod.ODRecord) \
            else client.sdo[e.index][e.sub]
        assert var.od.data_type == getattr(cod, e.data_type)
        got = var.raw
        assert type(got) is (int if e.integer else float), (hex(e.index), e.sub, got)
        assert got == (e.value if e.integer else pytest.approx(e.value, rel=1e-6)), (hex(e.index), e.sub)
    for (index, sub), t in CIA_TYPES.items():
        assert getattr(cod, node.od.entry(index, sub).data_type) == t, (hex(index), sub)
        obj = client.object_dictionary[index]
        od_var = obj if isinstance(obj, cod.ODVariable) else obj[sub]
        assert od_var.data_type == t, (hex(index), sub)


def test_a_download_of_the_wrong_size_is_refused(remote) -> None:
    client, node = remote
    with pytest.raises(canopen.SdoAbortedError) as info:
        client.sdo.download(0x6040, 0, (6).to_bytes(4, "little"))     # 4 bytes to an UNSIGNED16
    assert info.value.code == ABORT_TYPE and node.od.read(0x6040) == 0
    client.sdo.download(0x6040, 0, (6).to_bytes(2, "little"))
    assert node.od.read(0x6040) == 6
    with pytest.raises(canopen.SdoAbortedError) as info:
        client.sdo[0x6072].raw = float("nan")                         # not a number: refused
    assert info.value.code == ABORT_RANGE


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
