"""One emulated CiA 402 drive on a Linux SocketCAN vcan0 interface: a python-can Notifier
feeds the DriveNode every frame the host sends (NMT start, SYNC, RPDO1 with the enable
sequence and a velocity path); its TPDOs reach Operation enabled and echo the velocity.
Skipped where vcan0 cannot be used (no Linux, no vcan in the kernel, no permission to
create it); the same sequence also runs on python-can's virtual bus, so the code is
exercised everywhere.

Nothing depends on the machine's timing: the host sends a cycle's SYNC and RPDO1 and waits
for that SYNC's TPDO1 before the next cycle, and the drive's clock counts SYNCs (one
control period each), not the wall clock. Timeouts only stop a test whose drive never
answers."""
from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import can
import pytest

from can_bus import dbc, sdo, socketcan
from can_bus.cia402 import DriveNode
from can_bus.cia402_words import State, state_of_statusword
from can_bus.drives import Drive, DriveKind
from can_bus.protocol import NMT_ID, RPDO1_BASE, SYNC_ID, TPDO1_BASE, NMTCommand

VCAN = "vcan0"
NODE = 1
PERIOD_NS = 10_000_000        # the control period the drive's clock advances per SYNC
TIMEOUT_S = 5.0               # a drive that has not answered by then never will
ENABLE = (0x06, 0x07, 0x0F)  # Shutdown, Switch on, Enable operation (one per control cycle)
# rad/s per cycle: standstill during the enable sequence, then a ramp and a hold
PATH = [0.0] * len(ENABLE) + [0.5 * k for k in range(1, 9)] + [4.0] * 3
DB = dbc.load_database()
RPDO = DB.get_message_by_frame_id(RPDO1_BASE + NODE)
TPDO = DB.get_message_by_frame_id(TPDO1_BASE + NODE)
# on a shared interface each side takes only its own frames
HOST_FILTERS = [{"can_id": TPDO1_BASE + NODE, "can_mask": 0x7FF}, {"can_id": 0x700 + NODE, "can_mask": 0x7FF}]
DRIVE_FILTERS = [{"can_id": fid, "can_mask": 0x7FF} for fid in (NMT_ID, SYNC_ID, RPDO1_BASE + NODE,
                                                                 sdo.SDO_RX_BASE + NODE)]


class DriveOnBus(can.Listener):
    """A DriveNode behind a bus: the Notifier's thread hands it each frame, and whatever it
    answers goes back on the bus at once. The actuator is ideal: at each SYNC the actual
    velocity is the setpoint the drive follows."""

    def __init__(self, bus: can.BusABC, node: DriveNode):
        self.bus, self.node = bus, node
        self.lock = threading.Lock()
        self.errors: list[BaseException] = []
        self.t_ns = 0     # the drive's clock: control periods, counted at each SYNC

    def power_on(self) -> None:
        with self.lock:
            self.node.boot()  # the boot-up message
            self._flush()

    def on_message_received(self, msg: can.Message) -> None:
        if msg.is_error_frame or msg.is_remote_frame:
            return
        fid, data, node = msg.arbitration_id, bytes(msg.data), self.node
        with self.lock:
            if fid == sdo.SDO_RX_BASE + node.node_id:
                node.outbox.append((sdo.SDO_TX_BASE + node.node_id, sdo.serve(node.od, data)))
            else:
                if fid == SYNC_ID:
                    self.t_ns += PERIOD_NS
                    node.set_actuals(velocity=node.command().setpoint, position=0.0, torque=0.0, current=0.0)
                node.receive(fid, data, self.t_ns)
            self._flush()

    def _flush(self) -> None:
        for fid, data in self.node.outbox:
            self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
        self.node.outbox.clear()

    def on_error(self, exc: Exception) -> None:
        self.errors.append(exc)


def _recv(bus: can.BusABC, frame_id: int, timeout_s: float) -> can.Message | None:
    end = time.monotonic() + timeout_s
    while (left := end - time.monotonic()) > 0:
        m = bus.recv(timeout=left)
        if m is not None and m.arbitration_id == frame_id:
            return m
    return None


def run_host_sequence(host: can.BusABC, drive_bus: can.BusABC) -> list[dict[str, float]]:
    """The host's side, cycle by cycle; returns the drive's TPDO1 values, one per SYNC."""
    node = DriveNode(Drive("M1L", DriveKind.CRAWLER, NODE))
    drive = DriveOnBus(drive_bus, node)
    notifier = can.Notifier(drive_bus, [drive], timeout=0.05)
    try:
        drive.power_on()
        boot = _recv(host, 0x700 + NODE, TIMEOUT_S)
        assert boot is not None and bytes(boot.data) == b"\x00", "no boot-up message from the drive"
        host.send(can.Message(arbitration_id=NMT_ID, data=[NMTCommand.START, 0], is_extended_id=False))
        tpdos: list[dict[str, float]] = []
        for k, v in enumerate(PATH):
            host.send(can.Message(arbitration_id=SYNC_ID, data=b"", is_extended_id=False))
            cw = ENABLE[k] if k < len(ENABLE) else 0x0F
            host.send(can.Message(arbitration_id=RPDO.frame_id, is_extended_id=False,
                                  data=RPDO.encode({"Controlword": cw, "TargetVelocity": v})))
            m = _recv(host, TPDO.frame_id, TIMEOUT_S)   # this SYNC's TPDO: the frames keep their order
            if m is None:
                break
            tpdos.append(TPDO.decode(bytes(m.data), decode_choices=False))
    finally:
        notifier.stop()
    assert not drive.errors, drive.errors
    return tpdos


def check_drive_followed(tpdos: list[dict[str, float]]) -> None:
    assert len(tpdos) == len(PATH), f"{len(tpdos)} TPDOs for {len(PATH)} SYNCs"
    states = [state_of_statusword(int(t["Statusword"])) for t in tpdos]
    # each controlword takes effect at the next SYNC, whose TPDO reports the new state
    assert states[1:len(ENABLE) + 2] == [State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED,
                                         State.OPERATION_ENABLED], states
    assert all(s is State.OPERATION_ENABLED for s in states[len(ENABLE):]), states
    # the velocity path comes back two SYNCs later: RPDO k takes effect at SYNC k+1, and the
    # TPDO of SYNC k+2 samples the actual value the drive had up to then
    scale = TPDO.get_signal_by_name("VelocityActual").scale
    echoed = [round(t["VelocityActual"] / scale) for t in tpdos[2:]]
    assert echoed == [round(v / scale) for v in PATH[:-2]], (echoed, PATH)


@contextmanager
def _buses(**kw) -> Iterator[tuple[can.BusABC, can.BusABC]]:
    host = can.Bus(receive_own_messages=False, can_filters=HOST_FILTERS, **kw)
    try:
        drive = can.Bus(receive_own_messages=False, can_filters=DRIVE_FILTERS, **kw)
        try:
            yield host, drive
        finally:
            drive.shutdown()
    finally:
        host.shutdown()


def test_drive_on_vcan0() -> None:
    ok, why = socketcan.vcan_status(VCAN)
    if not ok:
        pytest.skip(f"SocketCAN {VCAN} cannot be used here: {why}")
    with _buses(interface="socketcan", channel=VCAN) as (host, drive):
        check_drive_followed(run_host_sequence(host, drive))


def test_same_sequence_on_the_python_can_virtual_bus() -> None:
    with _buses(interface="virtual", channel="cocrip-vcan-test") as (host, drive):
        check_drive_followed(run_host_sequence(host, drive))


def test_vcan_status_says_why_not() -> None:
    ok, why = socketcan.vcan_status("lo", create=False)  # loopback: there, and no CAN interface
    assert ok is False and why
    ok, why = socketcan.vcan_status("cocrip-none0", create=False)
    assert ok is False and "cocrip-none0" in why
