"""Drive parameters over SDO: the object-dictionary entries that are the actuator FMUs'
gains and limits, and the bridge that makes an SDO write reach the FMU.

A drive's gains and limits live in its FMU (modelica/COCrIP/Actuators); the drive node's
object dictionary shows them. At the start of a run the bridge copies the FMU's values
into the dictionary (scenario overrides included), and when the host writes one of the
writable entries by SDO, the bridge sets the FMU's tunable parameter at that instant
(fmi2SetReal in step mode) and reads back the calculated parameters that depend on it
(e.g. the velocity-loop gains from the crossover frequency, the current limit from the
torque limit), so that the next SDO upload shows what the loop now runs with.

Entries marked read-only are calculated by the model or are hardware (the series spring):
a write gets the CiA 301 abort 0x06010002.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import cast

from can_bus.drives import DriveKind
from cosim.schema import REQUIRED, Range, Spec, Where, unknown_keys, values


@dataclass(frozen=True)
class Parameter:
    index: int
    sub: int
    name: str
    default: float     # the actuator model's default (modelica/COCrIP/Actuators)
    unit: str
    fmu_var: str | None  # the FMU variable the entry shows (None: the drive's own limit)
    writable: bool = True  # False: calculated by the model, or hardware


# The DriveMotor, HingeSEA and RollMotor defaults; the network replaces them with the
# FMU's values (scenario overrides included) before the run.
PARAMETERS: dict[DriveKind, tuple[Parameter, ...]] = {
    DriveKind.CRAWLER: (
        Parameter(0x6072, 0, "Max torque", 1.0, "N.m", "tau_max"),
        Parameter(0x6073, 0, "Max current", 2.857, "A", "i_max", False),
        Parameter(0x607F, 0, "Max profile velocity", 34.0, "rad/s", None),
        Parameter(0x60F9, 1, "Velocity control Kp", 0.343, "A.s/rad", "K_p_vel", False),
        Parameter(0x60F9, 2, "Velocity control Ki", 16.2, "A/rad", "K_i_vel", False),
        Parameter(0x2003, 1, "Velocity loop crossover", 188.496, "rad/s", "w_vel"),
    ),
    DriveKind.SEA: (
        Parameter(0x6072, 0, "Max torque", 1.0, "N.m", "tau_max"),
        Parameter(0x6073, 0, "Max current", 1.0, "A", "i_max", False),
        Parameter(0x607D, 1, "Min position limit", -0.6109, "rad", None),
        Parameter(0x607D, 2, "Max position limit", 0.6109, "rad", "q_max"),
        Parameter(0x60FB, 1, "Position control Kp", 1.0, "N.m/rad", "K_p_pos"),
        Parameter(0x60FB, 2, "Position control Ki", 0.0, "N.m/(rad.s)", "K_i_pos"),
        Parameter(0x60FB, 3, "Position control Kd", 0.05, "N.m.s/rad", "K_d_pos"),
        Parameter(0x2001, 1, "Torque control Kp", 8.0, "1", "K_p_tau"),
        Parameter(0x2001, 2, "Torque control Ki", 150.0, "1/s", "K_i_tau"),
        Parameter(0x2001, 3, "Torque control deflection damping", 0.5, "N.m.s/rad", "B_tau"),
        Parameter(0x2002, 1, "Series spring stiffness", 6.0, "N.m/rad", "c_spring", False),
        Parameter(0x2002, 2, "Series spring damping", 0.02, "N.m.s/rad", "d_spring", False),
    ),
    DriveKind.ROLL: (
        Parameter(0x6072, 0, "Max torque", 1.0, "N.m", "tau_max"),
        Parameter(0x6073, 0, "Max current", 1.0, "A", "i_max", False),
        Parameter(0x607F, 0, "Max profile velocity", 5.0, "rad/s", "w_max"),
        Parameter(0x60F9, 1, "Velocity control Kp", 0.631, "A.s/rad", "K_p_vel", False),
        Parameter(0x60F9, 2, "Velocity control Ki", 19.8, "A/rad", "K_i_vel", False),
        Parameter(0x2003, 1, "Velocity loop crossover", 125.664, "rad/s", "w_vel"),
        Parameter(0x60FB, 1, "Position control Kp", 12.566, "1/s", "K_p_pos"),
    ),
}

# Magnitudes that must stay > 0 (a zero limit or crossover disables the loop); the other
# writable entries must be >= 0 (a negative gain flips the loop's sign).
_STRICTLY_POSITIVE = frozenset({"tau_max", "q_max", "w_max", "w_vel"})


def add_entries(od, kind: DriveKind) -> None:
    """The parameter entries of a drive of this kind, with the models' defaults."""
    for p in PARAMETERS[kind]:
        minimum = None if p.index == 0x607D else 0.0  # the position limits are signed
        od.add(p.index, p.sub, p.name, float(p.default), "rw" if p.writable else "ro", p.unit,
               data_type="REAL32", minimum=minimum)
        if p.writable and p.fmu_var is not None:
            od.on_write(p.index, p.sub, _keep, check=_check(p))


def _keep(_value: float) -> None:
    """No FMU behind the drive (see ParameterBridge): the dictionary keeps the value."""


class ParameterAccess:
    """What the bridge needs of the FMUs: read and write Real variables by name.

    get(fmu, names) -> values; set(fmu, {name: value}) in step mode. The assembly gives
    one backed by the master's FMU components."""

    def __init__(self, get: Callable[[str, Sequence[str]], Sequence[float]],
                 set_: Callable[[str, Mapping[str, float]], None]):
        self.get, self.set = get, set_


@dataclass
class ParameterWrite:
    t_ns: int
    fmu: str
    index: int
    sub: int
    fmu_var: str
    value: float


class ParameterBridge:
    """Binds the parameter entries of every drive node to its FMU (see the module text).

    links: the network's DriveLinks (node, fmu name, kind); access: ParameterAccess or
    None (then the entries keep the models' defaults and a write stays in the drive's
    dictionary: a network without FMUs, as in the unit tests of the bus). Every write
    is recorded in `writes`."""

    def __init__(self, links: Sequence, access: ParameterAccess | None):
        self.links = list(links)
        self.access = access
        self.writes: list[ParameterWrite] = []
        self._now_ns = 0
        for lk in self.links:
            for p in PARAMETERS[lk.drive.kind]:
                if p.writable and p.fmu_var is not None:
                    lk.node.od.on_write(p.index, p.sub, self._hook(lk, p), check=_check(p))

    def _hook(self, lk, p: Parameter) -> Callable[[float], None]:
        fmu_var = cast(str, p.fmu_var)  # hooked only for entries with an FMU variable

        def write(value: float) -> None:
            self.writes.append(ParameterWrite(self._now_ns, lk.fmu, p.index, p.sub, fmu_var, float(value)))
            if self.access is not None:
                self.access.set(lk.fmu, {fmu_var: float(value)})
                self.refresh(lk)
        return write

    def at(self, t_ns: int) -> None:
        """The time stamp of writes that follow (the network's present event)."""
        self._now_ns = t_ns

    def refresh(self, lk=None) -> None:
        """Copy the FMU's present values into the dictionary (all drives, or one)."""
        if self.access is None:
            return
        for link in ([lk] if lk is not None else self.links):
            params = [p for p in PARAMETERS[link.drive.kind] if p.fmu_var is not None]
            values = self.access.get(link.fmu, cast("list[str]", [p.fmu_var for p in params]))
            od = link.node.od
            for p, v in zip(params, values):
                od.set(p.index, p.sub, float(v))
                if p.fmu_var == "q_max":  # the SEA's hinge limit is symmetric
                    od.set(0x607D, 1, -float(v))


def _check(p: Parameter) -> Callable[[float], str | None]:
    def check(value: float) -> str | None:
        if not math.isfinite(value):
            return "must be finite"
        if p.fmu_var in _STRICTLY_POSITIVE and value <= 0:
            return f"must be > 0 (the FMU's {p.fmu_var})"
        if value < 0:
            return f"must be >= 0 (the FMU's {p.fmu_var})"
        return None
    return check


# -- parameter writes the host makes during a run ([[can.sdo]] in a scenario) -----------

class SdoSpecError(ValueError):
    """A [[can.sdo]] table that cannot be carried out; the message says which and why."""


@dataclass(frozen=True)
class SdoWrite:
    """At t_ns the host writes `value` (SI) to object index:sub of the drives `drive`
    names (a drive name such as 'M1L', or a shell pattern: 'M?L', '*')."""

    t_ns: int
    drive: str
    index: int
    sub: int
    value: float


# The [[can.sdo]] keys, each declared once (docs/scenarios.md is generated from these).
SDO_SPECS: dict[str, Spec] = {
    "at_s": Spec("number", REQUIRED, Range(0.0), unit="s", help="time of the write, before the end of the run"),
    "drive": Spec("text", REQUIRED, help="drive name such as \"M1L\", or a shell pattern: \"M?L\", \"*\""),
    "index": Spec("whole", REQUIRED, Range(0, 0xFFFF), help="object index, e.g. 0x6072, the max torque"),
    "sub": Spec("whole", 0, Range(0, 0xFF), help="sub-index"),
    "value": Spec("number", REQUIRED, help="value in SI units, within the object's range"),
}


def _at(place: str) -> Where:
    return lambda key: f"{place}: {key}"


def parse_sdo_writes(tables: Sequence[Mapping]) -> tuple[SdoWrite, ...]:
    """[[can.sdo]] tables -> SdoWrite, each checked for its fields (1-based in errors)."""
    out = []
    for k, t in enumerate(tables, 1):
        place = f"sdo write #{k}"
        if not isinstance(t, Mapping):
            raise SdoSpecError(f"{place}: must be a table with {', '.join(SDO_SPECS)}")
        where = _at(place)
        unknown_keys(t, SDO_SPECS, where, SdoSpecError)
        v = values(t, SDO_SPECS, where, SdoSpecError)
        if not v["drive"]:
            # a text Spec allows "", which names no drive
            raise SdoSpecError(f"{where('drive')} must be a drive name or pattern such as \"M1L\" or \"M?L\"")
        out.append(SdoWrite(int(round(v["at_s"] * 1e9)), v["drive"], v["index"], v["sub"], v["value"]))
    return tuple(out)


def resolve_sdo_writes(writes: Sequence[SdoWrite], links: Sequence) -> list[tuple[int, int, int, int, float]]:
    """(t_ns, link index, index, sub, value) per drive a write names, in time order.

    Each named drive must exist and have the object among its parameters (read-only
    ones included: writing them is allowed and gets the drive's abort)."""
    import fnmatch

    from cosim.suggest import did_you_mean

    names = [lk.drive.name for lk in links]
    out = []
    for k, w in enumerate(writes, 1):
        hit = [i for i, n in enumerate(names) if fnmatch.fnmatchcase(n, w.drive)]
        if not hit:
            raise SdoSpecError(f"sdo write #{k}: no drive {w.drive!r} on this network"
                               f"{did_you_mean(w.drive, names, 'drive', n=2)}")
        for i in hit:
            kind = links[i].drive.kind
            known = {(p.index, p.sub): p.name for p in PARAMETERS[kind]}
            if (w.index, w.sub) not in known:
                listing = ", ".join(f"0x{a:04X}:{b} {n}" for (a, b), n in known.items())
                raise SdoSpecError(f"sdo write #{k}: drive {names[i]} ({kind.value}) has no parameter "
                                   f"0x{w.index:04X}:{w.sub}; its parameters: {listing}")
            out.append((w.t_ns, i, w.index, w.sub, w.value))
    return sorted(out, key=lambda x: (x[0], x[1]))
