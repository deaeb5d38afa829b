"""CiA 402 words: drive states, controlword commands, statusword bits, modes of operation.

Shared by the DBC generator (value names) and the drive state machine, so that the names a
log decodes to are the ones the emulated drive produces.
"""
from __future__ import annotations

import enum


class State(enum.Enum):
    NOT_READY_TO_SWITCH_ON = "Not ready to switch on"
    SWITCH_ON_DISABLED = "Switch on disabled"
    READY_TO_SWITCH_ON = "Ready to switch on"
    SWITCHED_ON = "Switched on"
    OPERATION_ENABLED = "Operation enabled"
    QUICK_STOP_ACTIVE = "Quick stop active"
    FAULT_REACTION_ACTIVE = "Fault reaction active"
    FAULT = "Fault"


class Mode(enum.IntEnum):
    """Object 0x6060 modes of operation used here (cyclic synchronous modes)."""
    CSP = 8   # cyclic synchronous position
    CSV = 9   # cyclic synchronous velocity
    CST = 10  # cyclic synchronous torque


# Controlword (0x6040) bits.
CW_SWITCH_ON = 1 << 0
CW_ENABLE_VOLTAGE = 1 << 1
CW_QUICK_STOP = 1 << 2       # active low: 0 requests a quick stop
CW_ENABLE_OPERATION = 1 << 3
CW_FAULT_RESET = 1 << 7      # acts on its rising edge
CW_HALT = 1 << 8


class Command(enum.Enum):
    SHUTDOWN = "Shutdown"
    SWITCH_ON = "Switch on"            # also "disable operation" from Operation enabled
    ENABLE_OPERATION = "Enable operation"
    DISABLE_VOLTAGE = "Disable voltage"
    QUICK_STOP = "Quick stop"


def decode_command(cw: int) -> Command | None:
    """The device-control command of a controlword (CiA 402 table, bits 7, 3, 2, 1, 0).

    With bit 7 (fault reset) set the word is no device-control command; the fault reset is
    its rising edge, handled by the state machine."""
    if cw & CW_FAULT_RESET:
        return None
    if cw & 0x02 == 0x00:                  # 0 x x 0 x
        return Command.DISABLE_VOLTAGE
    if cw & 0x06 == 0x02:                  # 0 x 0 1 x
        return Command.QUICK_STOP
    if cw & 0x07 == 0x06:                  # 0 x 1 1 0
        return Command.SHUTDOWN
    if cw & 0x0F == 0x07:                  # 0 0 1 1 1
        return Command.SWITCH_ON
    return Command.ENABLE_OPERATION        # 0 1 1 1 1


# The usual controlword values, named in the DBC.
CONTROLWORD_NAMES: dict[int, str] = {
    0x0000: "DisableVoltage",
    0x0002: "QuickStop",
    0x0006: "Shutdown",
    0x0007: "SwitchOn_DisableOperation",
    0x000F: "EnableOperation",
    0x010F: "EnableOperation_Halt",
    0x0080: "FaultReset",
}

# Statusword (0x6041) bits.
SW_READY_TO_SWITCH_ON = 1 << 0
SW_SWITCHED_ON = 1 << 1
SW_OPERATION_ENABLED = 1 << 2
SW_FAULT = 1 << 3
SW_VOLTAGE_ENABLED = 1 << 4
SW_QUICK_STOP = 1 << 5        # active low: 0 while a quick stop is active
SW_SWITCH_ON_DISABLED = 1 << 6
SW_WARNING = 1 << 7
SW_REMOTE = 1 << 9
SW_TARGET_REACHED = 1 << 10
SW_INTERNAL_LIMIT = 1 << 11
SW_FOLLOWS_COMMAND = 1 << 12  # cyclic synchronous modes: 0 = target value ignored

STATUSWORD_BITS: dict[int, str] = {
    0: "ready to switch on", 1: "switched on", 2: "operation enabled", 3: "fault",
    4: "voltage enabled", 5: "quick stop (0 = active)", 6: "switch on disabled", 7: "warning",
    9: "remote", 10: "target reached", 11: "internal limit active",
    12: "drive follows the command value (cyclic modes; 0 = target ignored)",
}

# (mask, value) of the state bits 0-3, 5, 6 (CiA 402 statusword table).
STATE_PATTERN: dict[State, tuple[int, int]] = {
    State.NOT_READY_TO_SWITCH_ON: (0x4F, 0x00),
    State.SWITCH_ON_DISABLED: (0x4F, 0x40),
    State.READY_TO_SWITCH_ON: (0x6F, 0x21),
    State.SWITCHED_ON: (0x6F, 0x23),
    State.OPERATION_ENABLED: (0x6F, 0x27),
    State.QUICK_STOP_ACTIVE: (0x6F, 0x07),
    State.FAULT_REACTION_ACTIVE: (0x4F, 0x0F),
    State.FAULT: (0x4F, 0x08),
}


def state_of_statusword(sw: int) -> State | None:
    """The drive state a statusword shows, or None for a pattern outside the table."""
    for state, (mask, value) in STATE_PATTERN.items():
        if sw & mask == value:
            return state
    return None


def state_bits(state: State) -> int:
    """The state bits the emulated drive sets (bit 5 clear where the table leaves it free)."""
    return STATE_PATTERN[state][1]


def _statusword_names() -> dict[int, str]:
    # The words the emulated drive sends with the supply on and remote set, and in
    # Operation enabled also with "follows command" and "target reached".
    base = SW_VOLTAGE_ENABLED | SW_REMOTE
    names: dict[int, str] = {}
    for state in State:
        tag = state.value.title().replace(" ", "")
        names[base | state_bits(state)] = tag
    oe = base | state_bits(State.OPERATION_ENABLED)
    names[oe | SW_FOLLOWS_COMMAND] = "OperationEnabled_Following"
    names[oe | SW_FOLLOWS_COMMAND | SW_TARGET_REACHED] = "OperationEnabled_Following_TargetReached"
    return dict(sorted(names.items()))


STATUSWORD_NAMES: dict[int, str] = _statusword_names()
