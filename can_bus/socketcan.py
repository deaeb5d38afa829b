"""Linux SocketCAN: a virtual CAN interface (vcan) for running the emulated drives on the
kernel's CAN stack, `can.Bus(interface="socketcan", channel="vcan0")`.

`vcan_status` says whether the interface can be used, and creates it or brings it up when
it is missing or down and the process is allowed to (root or CAP_NET_ADMIN, iproute2's
`ip`, a kernel with vcan support). It never raises and never asks for a password (no
sudo): without the permission it only reports what to run.
"""
from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

__all__ = ["vcan_status", "ensure_vcan"]

_CAP_NET_ADMIN = 12   # bit of the capability sets in /proc/self/status
_ARPHRD_CAN = 280     # /sys/class/net/<dev>/type of a CAN interface
_IFF_UP = 0x1


def _setup_hint(channel: str) -> str:
    return f"sudo ip link add dev {channel} type vcan && sudo ip link set up {channel}"


def _may_administer_network() -> bool:
    """Whether this process holds CAP_NET_ADMIN in its effective set (root usually does)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("CapEff:"):
                return bool((int(line.split()[1], 16) >> _CAP_NET_ADMIN) & 1)
    except (OSError, ValueError, IndexError):
        pass
    return os.geteuid() == 0


def _ip(*args: str) -> tuple[bool, str]:
    try:
        proc = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError) as exc:
        return False, str(exc)
    return proc.returncode == 0, (proc.stderr or proc.stdout).strip()


def _is_up(dev: Path) -> bool:
    try:
        return bool(int((dev / "flags").read_text().strip(), 16) & _IFF_UP)
    except (OSError, ValueError):
        return False


def _status(channel: str, create: bool) -> tuple[bool, str]:
    if not sys.platform.startswith("linux"):
        return False, f"SocketCAN needs Linux (this is {sys.platform})"
    if not hasattr(socket, "AF_CAN"):
        return False, "this Python has no socket.AF_CAN (SocketCAN support)"
    dev = Path("/sys/class/net") / channel
    allowed = _may_administer_network()
    if not dev.exists():
        if not create:
            return False, f"{channel} does not exist (create it: {_setup_hint(channel)})"
        if not allowed:
            return False, f"{channel} does not exist and this process may not create it (no CAP_NET_ADMIN); " \
                          f"run: {_setup_hint(channel)}"
        if shutil.which("ip") is None:
            return False, f"{channel} does not exist and iproute2's `ip` is not installed to create it"
        ok, msg = _ip("link", "add", "dev", channel, "type", "vcan")
        if not ok:
            return False, f"`ip link add dev {channel} type vcan` failed: {msg or 'no message'} " \
                          f"(the kernel needs the vcan module: modprobe vcan)"
    else:
        try:
            kind = int((dev / "type").read_text().strip())
        except (OSError, ValueError):
            kind = -1
        if kind != _ARPHRD_CAN:
            return False, f"{channel} exists but is not a CAN interface (link type {kind})"
    if not _is_up(dev):
        if not (create and allowed):
            return False, f"{channel} is down (bring it up: sudo ip link set up {channel})"
        ok, msg = _ip("link", "set", "up", channel)
        if not ok:
            return False, f"`ip link set up {channel}` failed: {msg or 'no message'}"
    # the test that counts: a raw CAN socket binds to it
    try:
        with socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as s:
            s.bind((channel,))
    except OSError as exc:
        return False, f"a CAN_RAW socket cannot bind to {channel}: {exc}"
    return True, f"{channel} is up"


def vcan_status(channel: str = "vcan0", create: bool = True) -> tuple[bool, str]:
    """(usable, why): whether SocketCAN interface `channel` can be opened now. With create,
    a missing vcan interface is added and a down one brought up, if this process may
    (CAP_NET_ADMIN); otherwise the reason says the commands to run. Never raises."""
    try:
        return _status(channel, create)
    except Exception as exc:  # a probe must not fail its caller: say what went wrong instead
        return False, f"checking {channel} failed: {type(exc).__name__}: {exc}"


def ensure_vcan(channel: str = "vcan0") -> bool:
    """Whether `channel` is usable, creating and bringing it up where permitted (see
    vcan_status); False, never an exception, where it cannot be."""
    return vcan_status(channel)[0]
