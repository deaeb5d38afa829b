"""The robot-in-pipe model and the gait of a scenario as discrete-time FMU models.

robot_model(asm): the robot's compiled block (cosim/robot/dynamics.py) as the map of a
    Co-Simulation FMU, with the scenario's start posture and the pipe's walls as its
    constants and the four springs (stiffness, relaxed angle) as its parameters. The walls
    are constants only in a uniform straight pipe; a pipe with elbows or a reducer is
    refused (its walls follow the contacts, a query of the pipe network in Python).
gait_model(asm): the host's gait (assembly.Gait) for a straight pipe, sampled at the
    host's period: the drives' speed ramp and stop, the roll alignment, zero folds.

Port names are the robot component's own (M1.left.v_track, ref.s, ...).
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from cosim.assembly import HOST_PERIOD_NS, Assembly
from cosim.pipe import Straight
from cosim.robot.bodies import param_layout
from cosim.robot.dynamics import block_function
from cosim.scenario import ScenarioError
from fmus.discrete import DiscreteModel, Signal

# Robot outputs averaged over the blocks of a step (RobotComponent._merge_outputs).
_MEAN_SUFFIXES = (".tau_load", ".N", ".F", ".slide", ".v_slip")


def check_straight(asm: Assembly) -> None:
    """Refuse a pipe whose walls are not the same everywhere."""
    net = asm.net
    if len(net) != 1 or not isinstance(net.placed[0].segment, Straight):
        kinds = ", ".join(type(p.segment).__name__ for p in net.placed)
        raise ScenarioError(f"{asm.scenario.path or 'scenario'}: [pipe]: the robot FMU needs a uniform straight pipe "
                            f"(its walls are constants of the FMU), this one has {len(net)} segments ({kinds}); "
                            "elbows need the wall queries in C")


def robot_model(asm: Assembly) -> DiscreteModel:
    check_straight(asm)
    rc = asm.robot.robot
    lay = rc.layout
    block = block_function(lay, "robot_block")
    p_full = np.array(rc._blk.p, dtype=float)
    walls = ca.DM(np.array(rc._blk.walls, dtype=float))
    sl = param_layout(lay).slices
    k_sl, q_sl = sl["k_spring"], sl["q0"]
    assert k_sl.stop == q_sl.start  # the springs' 8 values are one block of p
    t, h = ca.MX.sym("t"), ca.MX.sym("h")
    x, u, springs = ca.MX.sym("x", lay.nx), ca.MX.sym("u", lay.nu), ca.MX.sym("springs", 8)
    p = ca.vertcat(ca.DM(p_full[:k_sl.start]), springs, ca.DM(p_full[q_sl.stop:]))
    x_next, y, _ = block(x, u, walls, p, h)
    _, y0, _ = block(x, u, walls, p, 0.0)
    step = ca.Function("robot_step", [t, x, u, springs, h], [x_next, y])
    output = ca.Function("robot_output", [t, x, u, springs], [y0])
    k, q0 = asm.springs.stiffness, asm.springs.preload
    params = [Signal(f"J{j + 1}.k", "N.m/rad", k[j], f"stiffness of the passive spring J{j + 1}", min=0.0)
              for j in range(4)]
    params += [Signal(f"J{j + 1}.q0", "rad", q0[j], f"relaxed angle of the spring J{j + 1}", min=-math.pi, max=math.pi)
               for j in range(4)]
    return DiscreteModel(
        "RobotInPipe", f"planar robot-in-pipe model of scenario {asm.scenario.name}: "
        f"{asm.params.pipe_diameter * 1e3:g} mm straight pipe at {asm.scenario.pipe.get('direction_deg', 90.0):g} deg",
        np.array(rc._blk.state, dtype=float), [Signal(n, unit) for n, unit in rc.inputs],
        [Signal(n, unit, mean=n.endswith(_MEAN_SUFFIXES)) for n, unit in rc.outputs], params, step, output,
        rc.dyn.substeps * rc.dyn.substep, "longest block of the robot model (substeps x substep)")


def gait_model(asm: Assembly) -> DiscreteModel:
    """Outputs w_ref (every drive), phi_ref (every roll motor), q_ref (every hinge SEA)
    from the robot's travel s; updated every host period, held in between."""
    check_straight(asm)
    g = asm.gait
    assert g is not None   # build() gives every assembly its gait
    period = HOST_PERIOD_NS * 1e-9
    names = ("speed", "ramp", "t_start", "stops", "stop_after", "s0", "roll_align", "roll_at", "roll_start",
             "r", "period")
    asm.robot.setup(0)   # the outputs of the start state (ref.s in the pipe's frame)
    values = (g.speed, g.ramp, g.t_start, float(g.stop_after is not None), g.stop_after or 0.0,
              asm.robot.robot.output("ref.s"), g.roll, g.roll_at, g.roll_start, g.r, period)
    units = ("m/s", "s", "s", "1", "m", "m", "rad", "s", "rad", "m", "s")
    help_ = ("crawl speed", "speed ramp time", "start of the crawl", "1: stop after stop_after, 0: never",
             "travel after which the gait stops", "the robot's ref.s at the start", "roll alignment angle",
             "time of the roll alignment", "roll angle before it", "sprocket radius", "sampling period")
    t, h = ca.MX.sym("t"), ca.MX.sym("h")
    x, u, p = ca.MX.sym("x", 5), ca.MX.sym("u", 1), ca.MX.sym("p", len(names))
    P = dict(zip(names, ca.vertsplit(p)))
    stopped_at, v_stop, k = x[0], x[1], x[2]
    ts = k * P["period"]   # the sample this step reaches (a product, not a sum: no drift)

    def ramped(time):
        up = ca.if_else(P["ramp"] <= 0, P["speed"], P["speed"] * ca.fmin(1.0, (time - P["t_start"]) / P["ramp"]))
        return ca.if_else(time < P["t_start"], 0.0, up)

    trigger = ca.logic_and(ca.logic_and(P["stops"] > 0.5, stopped_at < 0),
                           ca.fabs(u[0] - P["s0"]) >= P["stop_after"])
    stopped_new = ca.if_else(trigger, ts, stopped_at)
    v_stop_new = ca.if_else(trigger, ramped(ts), v_stop)
    frac = ca.if_else(P["ramp"] <= 0, 0.0, ca.fmax(0.0, 1.0 - (ts - stopped_new) / P["ramp"]))
    v = ca.if_else(stopped_new >= 0, v_stop_new * frac, ramped(ts))
    phi = ca.if_else(ts >= P["roll_at"], P["roll_align"], P["roll_start"])
    sampled = ca.vertcat(stopped_new, v_stop_new, k + 1, v / P["r"], phi)
    x_next = ca.if_else(t + h >= ts - 1e-9, sampled, x)
    z = ca.vertcat(x[3], x[4], 0.0)
    z_next = ca.vertcat(x_next[3], x_next[4], 0.0)
    t0 = 0.0   # runs start at t = 0; the state is (stopped at, speed then, next sample's number, w, phi)
    w0 = g._ramped(t0) / g.r
    phi0 = g.roll if t0 >= g.roll_at else g.roll_start
    return DiscreteModel(
        "Gait", f"the host's gait of scenario {asm.scenario.name} (straight pipe), sampled every {period:g} s",
        np.array([-1.0, 0.0, 1.0, w0, phi0]), [Signal("s", "m", 0.0, "the robot's travel (robot.ref.s)")],
        [Signal("w_ref", "rad/s", description="speed setpoint of every crawler drive"),
         Signal("phi_ref", "rad", description="angle setpoint of every roll motor"),
         Signal("q_ref", "rad", description="fold setpoint of every hinge SEA (0: straight pipe)")],
        [Signal(n, un, val, d) for n, un, val, d in zip(names, units, values, help_)],
        ca.Function("gait_step", [t, x, u, p, h], [x_next, z_next]), ca.Function("gait_output", [t, x, u, p], [z]),
        period, "longest block of the gait (its sampling period)")
