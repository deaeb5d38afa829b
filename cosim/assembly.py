"""A scenario turned into components and connections: 6 crawler drives, 6 hinge SEAs
(foldable modules), 3 roll motors (all FMUs), the planar robot-in-pipe model, and the
in-process host controller (the gait) that the CAN network will later replace.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim.design import RobotParams, VerticalDesign, straight_posture, vertical_design
from cosim.design.cache import disk_cached
from cosim.design.chain import CONTACT_STIFFNESS, HingeLoop
from cosim.design.folds import straight_length
from cosim.gait import Gait
from cosim.master import Component, FMUComponent, HostController, Port
from cosim.pipe import Network, Straight, network_from_dict
from cosim.robot import DynamicsParams, RobotComponent
from cosim.robot.errors import RobotParameterError
from cosim.robot.params import Springs
from cosim.robot.pipe_walls import NetworkWalls, place_posture
from cosim.robot_in_pipe import RobotInPipe
from cosim.scenario import Scenario, ScenarioError
from fmus import BUILD_DIR

if TYPE_CHECKING:
    from can_bus.network import CanNetwork

FMU_DIR = BUILD_DIR
MODULES = ("M1", "M2", "M3")
SIDES = ("left", "right")
# The SEA settings of the co-simulation (see build): the chassis carries the end stop, so
# the SEA's own is off; everything else is the Modelica default. cosim.tuning analyses the
# loops with the same values.
HINGE_SEA_COSIM = {"c_stop": 0.0, "lambda_stop": 0.0}
# Local walls are exact per segment; a stale one only matters for a contact crossing onto
# the next segment: in 5 ms at 0.5 m/s a straight wall kept instead of a 60 mm elbow wall
# is off by (2.5 mm)^2 / (2 * 60 mm) = 0.05 mm, half the contacts' static penetration.
WALL_REFRESH_STEPS = 5
# The host (gait) runs at the drives' cyclic rate, 100 Hz (CiA 402 cyclic synchronous
# modes; the CAN network will carry it at this rate).
HOST_PERIOD_NS = 10_000_000
# RK4 substep inside the actuator FMUs: 4 per 1 ms step. Their fastest mode (the current
# loop, -6.2e3 1/s) is stable up to 4.5e-4 s (modelica/README.md); against 1e-4 s the
# drive torques and currents differ by about 0.1 % of their range
# (tests/test_scenarios.py), for 1.4x the speed of the whole co-simulation.
FMU_SUBSTEP_S = 2.5e-4
# An FMU's solver steps per co-simulation step at most: a smaller solver_max_step keeps the
# run inside one C call for ever (a signal waits for it).
MAX_SUBSTEPS = 1e5
# The scenario's spring design, the same on every run of it: kept on disk (one LP less
# and no scipy import at start-up).
_vertical_design = disk_cached(vertical_design)


@dataclass
class Assembly:
    scenario: Scenario
    net: Network
    params: RobotParams
    design: VerticalDesign
    springs: Springs
    robot: RobotInPipe
    fmus: list[FMUComponent]
    connections: list[tuple[str, str]]
    fixed_inputs: dict[str, float]
    host: HostController | None
    s_start: float
    drive_names: list[str] = field(default_factory=list)
    sea_names: list[str] = field(default_factory=list)
    roll_names: list[str] = field(default_factory=list)
    mirrored: bool = False  # the pipe is simulated mirrored (x -> -x): M1/M3 on its right wall
    can: CanNetwork | None = None  # the CAN network, which then carries the host's setpoints
    gait: Gait | None = None    # the host's gait (behind the bus or the in-process host)

    @property
    def components(self) -> list[Component]:
        return ([self.can] if self.can is not None else []) + [self.robot, *self.fmus]

    @property
    def order(self) -> list[str]:
        """Gauss-Seidel order: the bus samples the FMU outputs, then the robot, then the FMUs."""
        return [c.name for c in self.components]


def _fmu(kind: str) -> Path:
    p = FMU_DIR / f"{kind}.fmu"
    if not p.exists():
        raise ScenarioError(f"{p} is missing: build the actuator FMUs first (make fmus)")
    return p


def fmu_default(kind: str, name: str) -> float:
    """A parameter's default in an actuator FMU (its Modelica default)."""
    path = _fmu(kind)
    return _fmu_defaults(str(path), path.stat().st_mtime_ns, kind)[name]


@functools.lru_cache(maxsize=16)
def _fmu_defaults(path: str, _mtime_ns: int, kind: str) -> dict[str, float]:
    """Every Real start value of an FMU, read once per build of the file (its mtime)."""
    from cosim.master.fmu_file import load_model_description

    md = load_model_description(Path(path), kind)
    return {v.name: float(v.start) for v in md.modelVariables if v.type == "Real" and v.start is not None}


def contact_stiffness(scn: Scenario) -> float:
    """The wall contacts' stiffness the scenario's robot has, N/m."""
    return CONTACT_STIFFNESS if scn.robot.contact_stiffness is None else float(scn.robot.contact_stiffness)


def hinge_loop(scn: Scenario) -> HingeLoop:
    """The fold hinges' position loops the scenario's SEAs run, for the quasi-static model."""
    sea = scn.actuators.get("HingeSEA", {})
    return HingeLoop(stiffness=float(sea.get("K_p_pos", fmu_default("HingeSEA", "K_p_pos"))),
                     torque_limit=float(sea.get("tau_max", fmu_default("HingeSEA", "tau_max"))))


def mirrored_pipe(pipe: dict) -> dict:
    """The pipe spec mirrored about the vertical through its start (x -> -x).

    The planar robot keeps M1 and M3 on its left wall; putting them on the right wall (the
    robot rolled 180 deg about the pipe axis) is the same as mirroring the pipe, and gravity
    (along -y) is unchanged by the mirror."""
    out = dict(pipe)
    out["direction_deg"] = 180.0 - float(pipe.get("direction_deg", 90.0))
    if "start" in pipe:
        out["start"] = [-float(pipe["start"][0]), float(pipe["start"][1])]
    out["segment"] = [dict(seg, angle_deg=-float(seg["angle_deg"])) if "angle_deg" in seg else dict(seg)
                      for seg in pipe.get("segment", [])]
    return out


def wall_side(scn: Scenario) -> str:
    """M1/M3's wall seen in the travel direction, left or right, of the scenario's
    zigzag_side: upper/lower by the start direction (the wall to the left of travel is
    the upper one when the pipe starts rightward or vertical), inner by the first elbow."""
    side = scn.robot.zigzag_side
    if side == "inner":
        turns = [float(seg["angle_deg"]) for seg in scn.pipe.get("segment", []) if "angle_deg" in seg]
        return "right" if turns and turns[0] < 0 else "left"
    if side in ("upper", "lower"):
        left_is_upper = math.cos(math.radians(float(scn.pipe.get("direction_deg", 90.0)))) > -1e-9
        return "left" if (side == "upper") == left_is_upper else "right"
    return side


def wants_mirror(scn: Scenario) -> bool:
    return wall_side(scn) == "right"


def check_travel(scn: Scenario, net: Network, params: RobotParams) -> None:
    """Refuse a stop_after_m that would carry the robot past an end of the pipe: M1's
    leading end beyond the far end, or (descending) M3's trailing end before the start."""
    g, s0 = scn.gait, scn.robot.start_s
    if g.stop_after_m is None:
        return
    ramp = abs(g.speed_m_s) * g.ramp_s / 2            # covered while the speed ramps down
    room = s0 - straight_length(params) if g.descend else net.total_length - s0
    if g.stop_after_m + ramp > room:
        end = "start (s = 0)" if g.descend else f"end (s = {net.total_length:g} m)"
        allowed = f"stop_after_m <= {room - ramp:.4g} m" if room > ramp else "no travel fits"
        raise ScenarioError(f"{scn.where('gait', 'stop_after_m')} = {g.stop_after_m:g} m carries the robot past "
                            f"the pipe's {end}: from [robot] start_s = {s0:g} m there are {room:.4g} m, and the stop "
                            f"ramp adds {ramp:.4g} m; allowed: {allowed}")


def check_actuator_parameters(scn: Scenario) -> None:
    """Every [actuators.<type>] value names a parameter of that FMU and lies within the
    min/max its modelDescription declares (from the Modelica parameter's bounds)."""
    from cosim.master.fmu_file import load_model_description, out_of_range
    from cosim.suggest import did_you_mean

    for typ, params in scn.actuators.items():
        md = load_model_description(_fmu(typ), typ)
        settable = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
        for key, value in params.items():
            where = scn.where(f"actuators.{typ}", key)
            v = settable.get(key)
            if v is None:
                raise ScenarioError(f"{where}: {typ} has no such parameter" + did_you_mean(key, settable, "parameter"))
            why = out_of_range(v, value) if v.type == "Real" else None
            if why is not None:
                raise ScenarioError(f"{where} = {why}" + (f" ({v.description})" if v.description else ""))
            floor = scn.step_ns * 1e-9 / MAX_SUBSTEPS
            if key == "solver_max_step" and value < floor:
                raise ScenarioError(f"{where} = {value:g} s would take over {MAX_SUBSTEPS:g} solver steps per "
                                    f"{scn.step_ns * 1e-6:g} ms co-simulation step; allowed: >= {floor:g} s")


def build(scn: Scenario) -> Assembly:
    """Components, connections and the gait for one scenario."""
    mirror = wants_mirror(scn)
    net = network_from_dict(mirrored_pipe(scn.pipe) if mirror else scn.pipe, source=scn.pipe_source)
    s0 = scn.robot.start_s
    if s0 > net.total_length:
        raise ScenarioError(f"{scn.where('robot', 'start_s')} = {s0:g} m is beyond the pipe's end: allowed "
                            f"[0, {net.total_length:g}] m")
    params = dataclasses.replace(scn.robot_params, pipe_diameter=float(net.diameter(s0)))
    check_travel(scn, net, params)
    check_actuator_parameters(scn)
    design, springs = _springs(scn, params)
    sea = _sea_parameters(scn)
    rip = _robot_in_pipe(scn, net, params, springs, sea)
    act = _Actuators(scn, sea)
    gait = Gait(scn, params, net, act.drives, act.seas, act.rolls)
    host = HostController(gait, [f"{d}.w_ref" for d in act.drives] + [f"{r}.phi_ref" for r in act.rolls]
                          + [f"{h}.q_ref" for h in act.seas],
                          period_ns=max(HOST_PERIOD_NS // scn.step_ns, 1) * scn.step_ns)
    asm = Assembly(scn, net, params, design, springs, rip, act.fmus, act.conns, act.fixed, host, s0, act.drives,
                   act.seas, act.rolls, mirrored=mirror, gait=gait)
    if scn.can.enabled:
        _add_can(asm)
    if scn.connections:
        _declared_connections(asm)
    return asm


def _springs(scn: Scenario, params: RobotParams) -> tuple[VerticalDesign, Springs]:
    """The quasi-static design the scenario's springs come from, and the springs: the
    design's, or [springs] stiffness and preload, scaled by its moment ratio."""
    sp = scn.springs
    design_params = dataclasses.replace(params, pipe_diameter=sp.design_diameter or params.pipe_diameter)
    design = _vertical_design(design_params, mu=sp.design_mu, sharing=sp.sharing)
    if sp.stiffness_Nm_per_deg is not None:
        k = tuple(float(v) * 180.0 / math.pi for v in sp.stiffness_Nm_per_deg)
        q0 = tuple(math.radians(v) for v in sp.preload_deg) if sp.preload_deg else design.preload
        springs = Springs(k, q0)
    else:
        springs = Springs.from_design(design)
    if sp.moment_ratio != 1.0:
        r = sp.moment_ratio
        k1, k2, k3, k4 = springs.stiffness
        springs = Springs((k1, k2 * r, k3 * r, k4), springs.preload)
    return design, springs


def _sea_parameters(scn: Scenario) -> dict[str, float]:
    # The hinge end stop is the chassis' stopper: the robot model carries it (inside its
    # substeps), so the SEA FMU's own end stop is switched off here. Position mode holds
    # each hinge at the gait's target with the SEA's own position gains.
    return {**HINGE_SEA_COSIM, "solver_max_step": FMU_SUBSTEP_S, **scn.actuators.get("HingeSEA", {})}


def _robot_in_pipe(scn: Scenario, net: Network, params: RobotParams, springs: Springs,
                   sea: dict[str, float]) -> RobotInPipe:
    """The robot model in its straight start posture at [robot] start_s, against the walls."""
    rob, s0 = scn.robot, scn.robot.start_s
    foldable = rob.modules == "foldable"
    dyn_kw: dict[str, Any] = {"rigid_contacts": rob.rigid_contacts, "submodule_contacts": rob.submodule_contacts}
    if rob.joint_damping is not None:
        dyn_kw["joint_damping"] = rob.joint_damping
    dyn_kw["contact_stiffness"] = contact_stiffness(scn)
    # The SEA's spring torque depends on the hinge angle directly; the robot holds it with
    # the SEA's slope inside the step (interface Jacobian), else the explicit 1 ms coupling
    # of a stiff spring to a light hinge is unstable.
    spring = {k: sea.get(k, fmu_default("HingeSEA", k)) for k in ("c_spring", "d_spring")}
    dyn = DynamicsParams(hinge_coupling_stiffness=spring["c_spring"], hinge_coupling_damping=spring["d_spring"],
                         **dyn_kw)
    walls = NetworkWalls(net)
    try:
        posture = place_posture(straight_posture(params, params.submodules if foldable else 1), net, s0)
    except RobotParameterError as exc:
        raise ScenarioError(f"{scn.where('robot', 'start_s')} = {s0:g} m: the robot does not fit there: "
                            f"{exc}") from None
    robot = RobotComponent(springs, params, dyn, kinds="foldable" if foldable else "rigid",
                           posture=posture, walls=walls)
    uniform = len(net) == 1 and isinstance(net.placed[0].segment, Straight)
    return RobotInPipe(robot, walls, refresh_every=0 if uniform else WALL_REFRESH_STEPS)


class _Actuators:
    """Every module's actuator FMUs (two drives, two SEAs when foldable, the roll motor)
    and their connections to the robot; the inputs the host does not drive, fixed."""

    def __init__(self, scn: Scenario, sea: dict[str, float]):
        self.fmus: list[FMUComponent] = []
        self.conns: list[tuple[str, str]] = []
        self.fixed: dict[str, float] = {}
        self.drives: list[str] = []
        self.seas: list[str] = []
        self.rolls: list[str] = []
        drive = {"solver_max_step": FMU_SUBSTEP_S, **scn.actuators.get("DriveMotor", {})}
        roll = {"phi_start": math.radians(scn.robot.roll_start_deg), "solver_max_step": FMU_SUBSTEP_S,
                **scn.actuators.get("RollMotor", {})}
        for m in MODULES:
            for side in SIDES:
                self._drive(m, side, drive)
            if scn.robot.modules == "foldable":
                for h in ("H1", "H2"):
                    self._sea(m, h, {**sea, "positionControl": True})
            self._roll(m, roll)

    def _drive(self, m: str, side: str, parameters: dict[str, Any]) -> None:
        n = self._add(f"drive_{m}{side[0].upper()}", "DriveMotor", parameters)
        self.conns += [(f"{n}.v_track", f"robot.{m}.{side}.v_track"), (f"robot.{m}.{side}.tau_load", f"{n}.tau_load")]
        self.drives.append(n)

    def _sea(self, m: str, h: str, parameters: dict[str, Any]) -> None:
        n = self._add(f"sea_{m}{h}", "HingeSEA", parameters, held_input="tau_ref")
        self.conns += [(f"robot.{m}.{h}.q", f"{n}.q"), (f"robot.{m}.{h}.dq", f"{n}.dq"),
                       (f"{n}.tau_hinge", f"robot.{m}.{h}.tau_hinge")]
        self.seas.append(n)

    def _roll(self, m: str, parameters: dict[str, Any]) -> None:
        n = self._add(f"roll_{m}", "RollMotor", parameters, held_input="w_ref")
        self.conns += [(f"{n}.phi", f"robot.{m}.roll.phi"), (f"{n}.w", f"robot.{m}.roll.w"),
                       (f"robot.{m}.roll.tau_load", f"{n}.tau_load")]
        self.rolls.append(n)

    def _add(self, name: str, kind: str, parameters: dict[str, Any], held_input: str | None = None) -> str:
        """The FMU; an input the gait does not drive held at 0 (the SEA's torque setpoint,
        unread in position mode; the roll's speed feedforward)."""
        self.fmus.append(FMUComponent(name, _fmu(kind), parameters))
        if held_input is not None:
            self.fixed[f"{name}.{held_input}"] = 0.0
        return name


def _declared_connections(asm: Assembly) -> None:
    """The scenario's own connections: each replaces whatever fed its input; the whole
    wiring is then checked (names with a did-you-mean, units) before anything runs."""
    from cosim.master import ConfigurationError, Wiring, parse_connection

    declared = [parse_connection(c) for c in asm.scenario.connections]
    targets = {c.target for c in declared}
    kept = [c for c in asm.connections if parse_connection(c).target not in targets]
    asm.connections = kept + [(c.source, c.target) for c in declared]
    host_inputs = list(asm.host.inputs) if asm.host is not None else None
    try:
        Wiring(asm.components, asm.connections, asm.fixed_inputs, host_inputs)
    except ConfigurationError as exc:
        where = f"{asm.scenario.path}: " if asm.scenario.path else ""
        raise ScenarioError(f"{where}connections: {exc}") from None


def _add_can(asm: Assembly) -> None:
    """Put the host on the CAN bus: the network's decoded setpoints drive the FMU inputs,
    the FMUs' actual values (and the robot's hinge angles, which the SEAs measure) go
    back through TPDOs, and the host sees only what crossed the bus (plus its own
    odometry, robot.ref.s)."""
    from can_bus.faults import FaultSpecError, parse_faults
    from can_bus.network import CanConfig, CanNetwork
    from can_bus.parameters import ParameterAccess, SdoSpecError, parse_sdo_writes

    c = asm.scenario.can
    ms = lambda v: None if v is None else v * 1e-3  # noqa: E731
    cfg = CanConfig.for_fmus([f.name for f in asm.fmus], bitrate=c.bitrate, rate_hz=c.rate_hz,
                             buses=c.buses, latency_s=c.latency_us * 1e-6,
                             faults=parse_faults(c.fault), seed=c.seed,
                             rpdo_timeout_s=ms(c.rpdo_timeout_ms),
                             heartbeat_consumer_s=ms(c.heartbeat_consumer_ms),
                             interpolate=c.interpolate, transport=c.transport, engine=c.engine)
    roll0 = math.radians(asm.scenario.robot.roll_start_deg)
    fmus = {f.name: f for f in asm.fmus}
    access = ParameterAccess(lambda fmu, names: fmus[fmu].get_reals(names),
                             lambda fmu, values: fmus[fmu].set_tunable(values))
    where = f"{asm.scenario.path}: " if asm.scenario.path else ""
    try:
        net = CanNetwork(cfg, asm.host, sensors=[Port("robot.ref.s", "m")],
                         input_start={f"{r}.phi": roll0 for r in asm.roll_names}, step_ns=asm.scenario.step_ns,
                         parameter_access=access, sdo_writes=parse_sdo_writes(c.sdo))
    except FaultSpecError as exc:  # a frame or drive this build does not have (e.g. hinges of rigid modules)
        raise ScenarioError(f"{where}[[can.fault]]: {exc}") from None
    except SdoSpecError as exc:
        raise ScenarioError(f"{where}[[can.sdo]]: {exc}") from None
    outputs = {f.name: {p.name for p in f.outputs} for f in asm.fmus}
    conns = [(f"can.{lk.setpoint_port}", lk.setpoint_port) for lk in net.links]
    for p in net.inputs:
        if p.name == "robot.ref.s":
            conns.append(("robot.ref.s", "can.robot.ref.s"))
            continue
        fmu, port = p.name.split(".", 1)
        if port in outputs.get(fmu, ()):
            conns.append((p.name, f"can.{p.name}"))
        elif fmu.startswith("sea_") and port in ("q", "dq"):  # the SEA's encoder reads the hinge
            conns.append((f"robot.{fmu[4:6]}.{fmu[6:]}.{port}", f"can.{p.name}"))
        else:
            raise ScenarioError(f"CAN network input '{p.name}' has no source in the assembly")
    asm.connections += conns
    asm.can = net
    asm.host = None
