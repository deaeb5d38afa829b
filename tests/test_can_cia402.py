"""The emulated CiA 402 drive: state machine against the CiA 402 tables, PDOs through the
DBC, modes, object dictionary, NMT, faults and bad frames."""
from __future__ import annotations

import numpy as np
import pytest

from can_bus import dbc
from can_bus.cia402 import Command, DriveNode, Mode, Rx, State, StateMachine, decode_command, drive_nodes
from can_bus.cia402_words import STATE_PATTERN, state_of_statusword
from can_bus.drives import DEFAULT_NODES, drives
from can_bus.od import ABORT_NO_OBJECT, ABORT_NO_SUBINDEX, ABORT_RANGE, ABORT_READ_ONLY, ABORT_TYPE, SDOAbort

DB = dbc.build_database()
DRIVES = {d.name: d for d in drives()}
S = State


def node(name: str = "M1L", start: bool = True) -> DriveNode:
    n = DriveNode(DRIVES[name], DB)
    n.boot()
    if start:
        n.receive(0x000, bytes([0x01, 0]))  # NMT start all
    n.outbox.clear()
    return n


def rpdo(n: DriveNode, cw: int, value: float = 0.0, position: bool = False) -> bytes:
    msg = n.rpdo2 if position else n.rpdo1
    sig = msg.signals[0].name if msg.signals[0].name != "Controlword" else msg.signals[1].name
    return bytes(msg.encode({"Controlword": cw, sig: value}))


def send(n: DriveNode, cw: int, value: float = 0.0, position: bool = False) -> Rx:
    """An RPDO followed by the SYNC that makes it take effect."""
    rx = n.receive((n.rpdo2 if position else n.rpdo1).frame_id, rpdo(n, cw, value, position))
    n.receive(0x080, b"")
    return rx


def enabled(name: str = "M1L", value: float = 0.0) -> DriveNode:
    n = node(name)
    for cw in (0x06, 0x07, 0x0F):
        send(n, cw, value)
    assert n.state is S.OPERATION_ENABLED
    return n


# -- controlword / statusword tables ---------------------------------------------------
@pytest.mark.parametrize("cw, cmd", [
    (0x0006, Command.SHUTDOWN), (0x000E, Command.SHUTDOWN), (0x0007, Command.SWITCH_ON),
    (0x000F, Command.ENABLE_OPERATION), (0x0000, Command.DISABLE_VOLTAGE), (0x0005, Command.DISABLE_VOLTAGE),
    (0x000D, Command.DISABLE_VOLTAGE), (0x0002, Command.QUICK_STOP), (0x000B, Command.QUICK_STOP),
    (0x0080, None), (0x008F, None), (0x010F, Command.ENABLE_OPERATION)])
def test_controlword_commands(cw, cmd):
    assert decode_command(cw) is cmd


def test_statusword_of_every_state_matches_the_table():
    seen = {}
    n = DriveNode(DRIVES["M1L"], DB)
    seen[n.state] = n.statusword()
    n.boot()
    n.nmt(0x01)
    seen[n.state] = n.statusword()
    for cw in (0x06, 0x07, 0x0F):
        send(n, cw)
        seen[n.state] = n.statusword()
    send(n, 0x02)
    seen[n.state] = n.statusword()
    n.raise_fault(0x2310)
    seen[n.state] = n.statusword()
    n.sync()
    n.sync()
    seen[n.state] = n.statusword()
    assert set(seen) == set(State)
    for state, sw in seen.items():
        mask, value = STATE_PATTERN[state]
        assert sw & mask == value and state_of_statusword(sw) is state, (state, hex(sw))
        assert sw & 0x0210 == 0x0210  # remote, voltage enabled (supply on)
    # The exact words (drive stopped: target of 0 rad/s reached in Operation enabled).
    assert {s: sw for s, sw in seen.items()} == {
        S.NOT_READY_TO_SWITCH_ON: 0x0210, S.SWITCH_ON_DISABLED: 0x0250, S.READY_TO_SWITCH_ON: 0x0231,
        S.SWITCHED_ON: 0x0233, S.OPERATION_ENABLED: 0x1637, S.QUICK_STOP_ACTIVE: 0x0217,
        S.FAULT_REACTION_ACTIVE: 0x021F, S.FAULT: 0x0218}


# -- transitions -----------------------------------------------------------------------
def test_enable_sequence_over_rpdos():
    n = node()
    assert n.state is S.SWITCH_ON_DISABLED and not n.command().energised
    steps = [(0x06, S.READY_TO_SWITCH_ON, "2"), (0x07, S.SWITCHED_ON, "3"), (0x0F, S.OPERATION_ENABLED, "4")]
    for cw, state, transition in steps:
        assert n.receive(0x201, rpdo(n, cw, 20.0)) is Rx.ACCEPTED
        before = n.state
        n.receive(0x080, b"")  # synchronous RPDO: effect at SYNC
        assert before is not state and n.state is state and n.sm.last_transition == transition
    cmd = n.command()
    assert cmd.energised and cmd.mode is Mode.CSV and cmd.setpoint == pytest.approx(20.0)
    # The TPDO sent on that SYNC shows the state.
    fid, data = n.outbox[-1]
    assert fid == 0x181 and DB.decode_message(fid, data)["Statusword"] == "OperationEnabled_Following"


def test_asynchronous_rpdo_applies_at_once():
    n = node()
    n.od.write(0x1400, 2, 255)
    n.receive(0x201, rpdo(n, 0x06))
    assert n.state is S.READY_TO_SWITCH_ON


def test_switch_on_and_enable_in_one_step_and_back_down():
    n = node()
    send(n, 0x06)
    send(n, 0x0F)  # transitions 3 + 4
    assert n.state is S.OPERATION_ENABLED
    send(n, 0x07)
    assert n.state is S.SWITCHED_ON and n.sm.last_transition == "5"
    send(n, 0x06)
    assert n.state is S.READY_TO_SWITCH_ON and n.sm.last_transition == "6"
    send(n, 0x00)
    assert n.state is S.SWITCH_ON_DISABLED and n.sm.last_transition == "7"


@pytest.mark.parametrize("path, cw, state, transition", [
    ((0x06,), 0x02, S.SWITCH_ON_DISABLED, "7"),
    ((0x06, 0x07), 0x00, S.SWITCH_ON_DISABLED, "10"),
    ((0x06, 0x07), 0x02, S.SWITCH_ON_DISABLED, "10"),
    ((0x06, 0x07, 0x0F), 0x06, S.READY_TO_SWITCH_ON, "8"),
    ((0x06, 0x07, 0x0F), 0x00, S.SWITCH_ON_DISABLED, "9"),
    ((0x06, 0x07, 0x0F), 0x02, S.QUICK_STOP_ACTIVE, "11"),
    ((0x06, 0x07, 0x0F, 0x02), 0x00, S.SWITCH_ON_DISABLED, "12"),
])
def test_transitions(path, cw, state, transition):
    sm = StateMachine()
    sm.initialised()
    for c in path:
        sm.controlword(c)
    assert sm.controlword(cw) == transition and sm.state is state


@pytest.mark.parametrize("path, cw", [
    ((), 0x07), ((), 0x0F), ((0x06,), 0x06), ((0x06, 0x07, 0x0F, 0x02), 0x06),
    ((0x06, 0x07, 0x0F, 0x02), 0x07), ((0x06, 0x07, 0x0F, 0x02), 0x0F), ((0x06, 0x07, 0x0F), 0x80)])
def test_invalid_commands_are_ignored(path, cw):
    sm = StateMachine()
    sm.initialised()
    for c in path:
        sm.controlword(c)
    before = sm.state
    assert sm.controlword(cw) is None and sm.state is before


def test_invalid_commands_are_counted_holding_ones_not():
    sm = StateMachine()
    sm.initialised()
    sm.controlword(0x0F)          # enable operation from Switch on disabled: invalid
    sm.controlword(0x00)          # disable voltage there: keeps the state
    assert sm.state is S.SWITCH_ON_DISABLED and sm.invalid_commands == 1


def test_quick_stop_ends_at_standstill_with_option_2():
    n = enabled(value=20.0)
    n.set_actuals(velocity=20.0, position=1.0)
    send(n, 0x02, 20.0)
    assert n.state is S.QUICK_STOP_ACTIVE
    sw = n.statusword()
    assert sw & 0x20 == 0 and sw & 0x6F == 0x07  # quick stop bit is active low
    cmd = n.command()
    assert cmd.energised and cmd.setpoint == 0.0  # decelerates to zero speed
    n.sync()
    assert n.state is S.QUICK_STOP_ACTIVE  # still moving
    n.set_actuals(velocity=0.001)
    n.sync()
    assert n.state is S.SWITCH_ON_DISABLED and n.sm.last_transition == "12"


def test_quick_stop_option_6_holds_and_reenables():
    n = enabled("M1")
    n.od.write(0x605A, 0, 6)
    n.set_actuals(velocity=0.0)
    send(n, 0x02)
    n.sync()
    assert n.state is S.QUICK_STOP_ACTIVE and n.command().energised
    send(n, 0x0F, 1.0)
    assert n.state is S.OPERATION_ENABLED and n.sm.last_transition == "16"
    assert n.command().setpoint == pytest.approx(1.0)


def test_fault_and_fault_reset():
    n = enabled(value=10.0)
    n.raise_fault(0x2310, manufacturer=0x42)
    assert n.state is S.FAULT_REACTION_ACTIVE and n.command().energised and n.command().setpoint == 0.0
    fid, data = n.outbox.pop()
    emcy = DB.decode_message(fid, data, decode_choices=False)
    assert fid == 0x081 and emcy == {"ErrorCode": 0x2310, "ErrorRegister": 0x03, "Manufacturer": 0x42}
    assert n.od.read(0x603F) == 0x2310 and n.od.read(0x1001) == 0x03
    tpdo = n.sync()  # the host sees the fault reaction for one cycle...
    assert state_of_statusword(int(n.decode_tpdo(tpdo)["Statusword"])) is S.FAULT_REACTION_ACTIVE
    n.sync()         # ...then the fault
    assert n.state is S.FAULT and not n.command().energised and n.sm.last_transition == "14"
    send(n, 0x0F)
    assert n.state is S.FAULT  # commands do not leave Fault
    send(n, 0x80)
    assert n.state is S.SWITCH_ON_DISABLED and n.sm.last_transition == "15"
    assert n.od.read(0x1001) == 0 and (0x081, bytes(8)) in n.outbox  # EMCY "error reset"


def test_fault_reset_acts_on_the_rising_edge_only():
    n = node()
    n.od.write(0x1400, 2, 255)
    n.controlword(0x80)  # bit 7 already high when the fault comes
    n.raise_fault(0x5000)
    n.sync()
    n.sync()
    n.receive(0x201, rpdo(n, 0x80))
    assert n.state is S.FAULT
    n.receive(0x201, rpdo(n, 0x00))
    n.receive(0x201, rpdo(n, 0x80))
    assert n.state is S.SWITCH_ON_DISABLED
    n.receive(0x201, rpdo(n, 0x86))  # bit 7 held: no command
    assert n.state is S.SWITCH_ON_DISABLED
    n.receive(0x201, rpdo(n, 0x06))
    assert n.state is S.READY_TO_SWITCH_ON


def test_halt_stops_and_reports_target_reached_at_standstill():
    n = enabled(value=15.0)
    n.set_actuals(velocity=15.0)
    send(n, 0x10F, 15.0)
    assert n.command().setpoint == 0.0 and not n.statusword() & 0x0400
    n.set_actuals(velocity=0.0)
    assert n.statusword() & 0x0400


# -- modes, setpoints, limits ----------------------------------------------------------
def test_setpoint_of_the_wrong_mode_is_ignored_and_flagged():
    n = enabled("M1H1")  # SEA: cyclic synchronous torque by default
    assert n.mode is Mode.CST
    send(n, 0x0F, 0.4)
    assert n.command().setpoint == pytest.approx(0.4) and n.statusword() & 0x1000
    assert send(n, 0x0F, 0.2, position=True) is Rx.ACCEPTED  # accepted on receipt...
    assert n.counters["wrong_mode"] == 1                        # ...flagged when applied
    sw = n.statusword()
    assert not sw & 0x1000 and sw & 0x0080  # target value ignored, warning
    assert n.command().setpoint == 0.0      # no setpoint of its own mode: zero torque
    n.od.write(0x6060, 0, int(Mode.CSP))
    assert n.od.read(0x6061) == 8
    send(n, 0x0F, 0.2, position=True)
    assert n.command() .setpoint == pytest.approx(0.2) and n.command().mode is Mode.CSP
    send(n, 0x0F, 0.4)
    assert n.counters["wrong_mode"] == 2 and n.statusword() & 0x0080


def test_unsupported_mode_is_refused():
    with pytest.raises(SDOAbort) as e:
        node("M1L").od.write(0x6060, 0, int(Mode.CST))
    assert e.value.code == ABORT_RANGE
    with pytest.raises(SDOAbort):
        node("M1H1").od.write(0x6060, 0, int(Mode.CSV))


def test_setpoint_beyond_the_drive_limit_is_clipped_with_internal_limit():
    n = enabled("M1H1")
    send(n, 0x0F, 1.4)  # in the DBC range, above 0x6072 max torque (1 N.m)
    assert n.command().setpoint == pytest.approx(1.0) and n.statusword() & 0x0800
    n.od.write(0x6072, 0, 1.5)
    send(n, 0x0F, 1.4)
    assert n.command().setpoint == pytest.approx(1.4) and not n.statusword() & 0x0800


def test_tpdo_carries_the_actual_values():
    for name, motion in (("M1L", "VelocityActual"), ("M1H1", "PositionActual"), ("M1", "PositionActual")):
        n = enabled(name)
        n.set_actuals(velocity=12.3456, position=0.4321, torque=-0.7777, current=2.5)
        values = n.decode_tpdo(n.sync())
        expect = 12.3456 if motion == "VelocityActual" else 0.4321
        sig = n.tpdo1.get_signal_by_name(motion)
        assert values[motion] == pytest.approx(expect, abs=sig.scale / 2)
        assert values["TorqueActual"] == pytest.approx(-0.7777, abs=5e-5)
        assert values["CurrentActual"] == pytest.approx(2.5, abs=5e-4)
        assert state_of_statusword(int(values["Statusword"])) is S.OPERATION_ENABLED


def test_feedback_beyond_the_dbc_range_is_saturated_and_warned():
    n = enabled()
    n.set_actuals(torque=2.0)
    assert n.decode_tpdo(n.sync())["TorqueActual"] == pytest.approx(1.5)
    assert n.counters["tpdo_saturated"] == 1 and n.statusword() & 0x0080


# -- object dictionary ------------------------------------------------------------------
def test_object_dictionary_sdo_access():
    n = enabled("M1H1", value=0.25)
    od = n.od
    assert od.read(0x6040) == 0x0F and od.read(0x6041) == n.statusword()
    assert od.read(0x6060) == 10 and od.read(0x6071) == pytest.approx(0.25)
    assert od.read(0x6072) == 1.0 and od.read(0x1000) == 0x00020192
    n.set_actuals(torque=0.5, velocity=0.1)
    assert od.read(0x6077) == 0.5 and od.read(0x606C) == 0.1
    for (idx, sub), code in (((0x6041, 0), ABORT_READ_ONLY), ((0x1234, 0), ABORT_NO_OBJECT),
                             ((0x6040, 5), ABORT_NO_SUBINDEX)):
        with pytest.raises(SDOAbort) as e:
            od.write(idx, sub, 0)
        assert e.value.code == code
    with pytest.raises(SDOAbort) as e:
        od.write(0x6040, 0, 1.5)
    assert e.value.code == ABORT_TYPE
    with pytest.raises(SDOAbort) as e:
        od.write(0x6072, 0, -1.0)
    assert e.value.code == ABORT_RANGE
    od.write(0x2001, 1, 9.5)  # torque-loop gain (manufacturer area)
    assert od.read(0x2001, 1) == 9.5
    od.write(0x6040, 0, 0x00)  # an SDO controlword write drives the state machine
    assert n.state is S.SWITCH_ON_DISABLED
    assert {(0x6040, 0), (0x6041, 0), (0x6060, 0), (0x6072, 0), (0x6077, 0)} <= set(od.as_dict())


# -- NMT, communication, bad frames ----------------------------------------------------
def test_nmt_and_heartbeat():
    n = DriveNode(DRIVES["M2R"], DB)
    assert n.heartbeat() is None
    n.boot()
    assert n.outbox == [(0x704, b"\x00")] and n.heartbeat() == b"\x7f"
    assert n.receive(0x204, rpdo(n, 0x06)) is Rx.NOT_OPERATIONAL and n.sync() is None
    n.receive(0x000, bytes([0x01, 5]))  # start node 5: not this one
    assert n.heartbeat() == b"\x7f"
    n.receive(0x000, bytes([0x01, 4]))
    assert n.heartbeat() == b"\x05" and DB.decode_message(0x704, n.heartbeat())["State"] == "Operational"
    n.nmt(0x81)  # reset node: back to boot-up, pre-operational, defaults
    assert n.heartbeat() == b"\x7f" and n.outbox[-1] == (0x704, b"\x00")


def test_leaving_operational_quick_stops_with_emcy():
    n = enabled()
    n.receive(0x000, bytes([0x80, 0]))  # enter pre-operational while enabled
    assert n.state is S.QUICK_STOP_ACTIVE
    fid, data = n.outbox[-1]
    assert fid == 0x081 and DB.decode_message(fid, data)["ErrorCode"] == "Communication"


def test_setpoint_watchdog_reaction():
    n = enabled()
    n.communication_lost()  # 0x6007 = 3: quick stop
    assert n.state is S.QUICK_STOP_ACTIVE
    assert DB.decode_message(*n.outbox[-1])["ErrorCode"] == "RPDOTimeout"
    m = enabled()
    m.od.write(0x6007, 0, 1)  # fault instead
    m.communication_lost()
    assert m.state is S.FAULT_REACTION_ACTIVE


def test_bad_frames_are_counted_not_raised():
    n = enabled(value=5.0)
    assert n.receive(0x201, b"\x0f\x00") is Rx.BAD_LENGTH
    assert n.receive(0x201, bytes(rpdo(n, 0x0F)) + b"\x00") is Rx.BAD_LENGTH
    assert n.receive(0x201, b"\x0f\x00\x21\x4e") is Rx.OUT_OF_RANGE  # raw 20001: 40.002 rad/s
    assert n.receive(0x202, rpdo(n, 0x00)) is Rx.NOT_FOR_NODE
    assert n.receive(0x000, b"\x01") is Rx.BAD_LENGTH
    assert n.receive(0x000, b"\x07\x00") is Rx.OUT_OF_RANGE
    n.sync()
    assert n.state is S.OPERATION_ENABLED and n.command().setpoint == pytest.approx(5.0)
    assert n.counters["bad_length"] == 3 and n.counters["out_of_range"] == 2


def test_random_frames_keep_the_drive_valid():
    rng = np.random.default_rng(1)
    nodes = drive_nodes(DB)
    for nd in nodes.values():
        nd.boot()
        nd.nmt(0x01)
    ids = [0x000, 0x080] + [b + i for b in (0x200, 0x300) for i in range(1, 16)] + [0x7FF, 0x181]
    for _ in range(3000):
        fid = int(rng.choice(ids))
        data = bytes(rng.integers(0, 256, int(rng.integers(0, 9)), dtype=np.uint8))
        for nd in nodes.values():
            nd.receive(fid, data)
            assert nd.state in State and state_of_statusword(nd.statusword()) is nd.state
            if nd.nmt_state is not None and int(nd.nmt_state) == 5:
                assert nd.sync() is not None


def test_deterministic():
    def run() -> list[bytes]:
        n = node("M2H2")
        out = []
        for k, cw in enumerate((0x06, 0x07, 0x0F, 0x0F, 0x02, 0x00)):
            n.receive(0x20A, rpdo(n, cw, 0.1 * k))
            n.set_actuals(position=0.01 * k, torque=0.1 * k, current=0.05 * k, velocity=0.0)
            out.append(n.sync())
        return out
    assert run() == run()


def test_default_node_set():
    nodes = drive_nodes()
    assert {n.drive.name: n.node_id for n in nodes.values()} == DEFAULT_NODES
    assert {n.mode for n in nodes.values()} == {Mode.CSV, Mode.CST}
