"""CiA 402 device control: the drive's state machine (transitions 0..16) and the states in
which its power stage is on."""
from __future__ import annotations

from can_bus.cia402_words import CW_FAULT_RESET, Command, State, decode_command

S = State

# Device-control transitions: (state, command) -> (new state, CiA 402 transition number).
_TRANSITIONS: dict[tuple[State, Command], tuple[State, str]] = {
    (S.SWITCH_ON_DISABLED, Command.SHUTDOWN): (S.READY_TO_SWITCH_ON, "2"),
    (S.READY_TO_SWITCH_ON, Command.SWITCH_ON): (S.SWITCHED_ON, "3"),
    (S.READY_TO_SWITCH_ON, Command.ENABLE_OPERATION): (S.OPERATION_ENABLED, "3+4"),
    (S.SWITCHED_ON, Command.ENABLE_OPERATION): (S.OPERATION_ENABLED, "4"),
    (S.OPERATION_ENABLED, Command.SWITCH_ON): (S.SWITCHED_ON, "5"),
    (S.SWITCHED_ON, Command.SHUTDOWN): (S.READY_TO_SWITCH_ON, "6"),
    (S.READY_TO_SWITCH_ON, Command.DISABLE_VOLTAGE): (S.SWITCH_ON_DISABLED, "7"),
    (S.READY_TO_SWITCH_ON, Command.QUICK_STOP): (S.SWITCH_ON_DISABLED, "7"),
    (S.OPERATION_ENABLED, Command.SHUTDOWN): (S.READY_TO_SWITCH_ON, "8"),
    (S.OPERATION_ENABLED, Command.DISABLE_VOLTAGE): (S.SWITCH_ON_DISABLED, "9"),
    (S.SWITCHED_ON, Command.DISABLE_VOLTAGE): (S.SWITCH_ON_DISABLED, "10"),
    (S.SWITCHED_ON, Command.QUICK_STOP): (S.SWITCH_ON_DISABLED, "10"),
    (S.OPERATION_ENABLED, Command.QUICK_STOP): (S.QUICK_STOP_ACTIVE, "11"),
    (S.QUICK_STOP_ACTIVE, Command.DISABLE_VOLTAGE): (S.SWITCH_ON_DISABLED, "12"),
}
# Commands that keep a state (not counted as invalid).
_HOLDS: dict[State, set[Command]] = {
    S.SWITCH_ON_DISABLED: {Command.DISABLE_VOLTAGE, Command.QUICK_STOP},
    S.READY_TO_SWITCH_ON: {Command.SHUTDOWN},
    S.SWITCHED_ON: {Command.SWITCH_ON},
    S.OPERATION_ENABLED: {Command.ENABLE_OPERATION},
    S.QUICK_STOP_ACTIVE: {Command.QUICK_STOP},
}
# States with the power stage on (the control loop runs).
ENERGISED = {S.OPERATION_ENABLED, S.QUICK_STOP_ACTIVE, S.FAULT_REACTION_ACTIVE}


class StateMachine:
    """CiA 402 device control (figure "state machine", transitions 0..16).

    `quick_stop_option` is object 0x605A: 1..3 end a quick stop in Switch on disabled once
    the drive stands still (2 is the CiA 402 default), 5..7 stay in Quick stop active (the
    host may re-enable with transition 16), 0 disables at once."""

    def __init__(self, quick_stop_option: int = 2):
        self.state = S.NOT_READY_TO_SWITCH_ON   # transition 0 (power on)
        self.quick_stop_option = quick_stop_option
        self.invalid_commands = 0
        self.last_transition: str | None = "0"
        self._cw = 0

    def _go(self, state: State, transition: str) -> None:
        self.state, self.last_transition = state, transition

    def initialised(self) -> None:
        """Transition 1: self-initialisation done."""
        if self.state is S.NOT_READY_TO_SWITCH_ON:
            self._go(S.SWITCH_ON_DISABLED, "1")

    def controlword(self, cw: int) -> str | None:
        """Apply a controlword; returns the transition taken (None: none)."""
        edge = bool(cw & CW_FAULT_RESET) and not self._cw & CW_FAULT_RESET
        self._cw = cw
        if edge:
            if self.state is S.FAULT:
                self._go(S.SWITCH_ON_DISABLED, "15")
                return "15"
            return None  # a fault reset outside Fault does nothing
        cmd = decode_command(cw)
        if cmd is None or self.state in (S.NOT_READY_TO_SWITCH_ON, S.FAULT_REACTION_ACTIVE, S.FAULT):
            return None  # bit 7 held, or a state that device-control commands do not leave
        if self.state is S.QUICK_STOP_ACTIVE and cmd is Command.ENABLE_OPERATION and 5 <= self.quick_stop_option <= 8:
            self._go(S.OPERATION_ENABLED, "16")
            return "16"
        nxt = _TRANSITIONS.get((self.state, cmd))
        if nxt is None:
            if cmd not in _HOLDS.get(self.state, set()):
                self.invalid_commands += 1
            return None
        self._go(*nxt)
        if nxt[0] is S.QUICK_STOP_ACTIVE and self.quick_stop_option == 0:
            self._go(S.SWITCH_ON_DISABLED, "12")
        return self.last_transition

    def fault(self) -> bool:
        """Transition 13 (a fault in any state); False if already faulted."""
        if self.state in (S.FAULT_REACTION_ACTIVE, S.FAULT):
            return False
        self._go(S.FAULT_REACTION_ACTIVE, "13")
        return True

    def step(self, standstill: bool) -> str | None:
        """The automatic transitions of one drive cycle: 14 (fault reaction completes within
        a cycle) and 12 (quick stop ended at standstill for options 1..3)."""
        if self.state is S.FAULT_REACTION_ACTIVE:
            self._go(S.FAULT, "14")
            return "14"
        if self.state is S.QUICK_STOP_ACTIVE and 1 <= self.quick_stop_option <= 3 and standstill:
            self._go(S.SWITCH_ON_DISABLED, "12")
            return "12"
        return None
