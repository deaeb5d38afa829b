"""CANopen (CiA 301) framing constants: COB-ID bases, NMT, heartbeat and EMCY codes."""
from __future__ import annotations

import enum

# COB-ID = function code base + node ID (pre-defined connection set).
NMT_ID = 0x000
SYNC_ID = 0x080
EMCY_BASE = 0x080
TPDO1_BASE = 0x180
RPDO1_BASE = 0x200
RPDO2_BASE = 0x300
SDO_TX_BASE = 0x580  # SDO server -> client (drive -> host), object 0x1200:2
SDO_RX_BASE = 0x600  # SDO client -> server (host -> drive), object 0x1200:1
HEARTBEAT_BASE = 0x700


class NMTCommand(enum.IntEnum):
    START = 0x01
    STOP = 0x02
    ENTER_PRE_OPERATIONAL = 0x80
    RESET_NODE = 0x81
    RESET_COMMUNICATION = 0x82


class NMTState(enum.IntEnum):
    """States as the heartbeat byte carries them."""
    BOOT_UP = 0x00
    STOPPED = 0x04
    OPERATIONAL = 0x05
    PRE_OPERATIONAL = 0x7F


# EMCY error codes (CiA 301 / CiA 402) the drives use.
EMCY_CODES: dict[int, str] = {
    0x0000: "NoError",
    0x1000: "Generic",
    0x2310: "ContinuousOverCurrent",
    0x3210: "DCLinkOverVoltage",
    0x3220: "DCLinkUnderVoltage",
    0x4310: "DriveOverTemperature",
    0x5000: "DeviceHardware",
    0x6000: "DeviceSoftware",
    0x7121: "MotorBlocked",
    0x8100: "Communication",
    0x8110: "CANOverrun",
    0x8120: "CANErrorPassive",
    0x8130: "HeartbeatError",
    0x8140: "RecoveredFromBusOff",
    0x8250: "RPDOTimeout",
    0x8611: "FollowingError",
    0xFF00: "ManufacturerSpecific",
}


class ErrorRegister(enum.IntFlag):
    """Object 0x1001, also byte 2 of every EMCY frame."""
    GENERIC = 0x01
    CURRENT = 0x02
    VOLTAGE = 0x04
    TEMPERATURE = 0x08
    COMMUNICATION = 0x10
    DEVICE_PROFILE = 0x20
    MANUFACTURER = 0x80


def error_register_for(code: int) -> ErrorRegister:
    """The error-register bits an EMCY code sets (generic plus its class; none for 0)."""
    reg = ErrorRegister.GENERIC
    if code == 0:
        return ErrorRegister(0)
    hi = code >> 12
    if hi == 0x2:
        reg |= ErrorRegister.CURRENT
    elif hi == 0x3:
        reg |= ErrorRegister.VOLTAGE
    elif hi == 0x4:
        reg |= ErrorRegister.TEMPERATURE
    elif code & 0xFF00 in (0x8100, 0x8200):  # 0x81xx communication, 0x82xx protocol
        reg |= ErrorRegister.COMMUNICATION
    elif code & 0xFF00 in (0x7100, 0x8600):  # motor, control loop (CiA 402)
        reg |= ErrorRegister.DEVICE_PROFILE
    elif hi == 0xF:
        reg |= ErrorRegister.MANUFACTURER
    return reg
