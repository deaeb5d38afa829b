"""Physical invariants of the robot in its pipe, checked after every step of a run.

A run that breaks one of them is not a result about the robot: its contact model was
overrun or the robot left the pipe, and whatever its checks would say means nothing.
The run stops with cosim.master.InvariantViolation (status 'invalid'), naming the
invariant, the body and the time; the results up to then are kept.

    left_pipe         an end of the robot's chain (M1's leading end, M3's trailing end)
                      passed an open end of the pipe network
    wall_penetration  a contact ball sank into a wall deeper than MAX_PENETRATION_M
    contact_force     a normal force not finite or above the contact law's force at that
                      depth (normal_force_limit)

Cost: a few dozen flops per step on values the robot model has already computed.
"""
from __future__ import annotations

import math

import numpy as np

from cosim.master import InvariantViolation
from cosim.pipe import Network
from cosim.robot import DynamicsParams, RobotComponent

# 2 mm, 20x the depth the contact stiffness is set up for (DynamicsParams: 5 N of
# clamping, 0.1 mm): the penalty force there is 100 N at the default 5e4 N/m, 20x the
# robot's weight and more than its drives' traction limit (80 N per module). The shipped
# scenarios stay below 0.4 mm. Deeper, the penalty contact no longer stands for a track
# pressed on a wall: the run says nothing about the robot (a robot wedged into an elbow
# by saturated drives gets there, elbow90_h2v at mu 1.7).
MAX_PENETRATION_M = 2.0e-3
# The fastest approach of a ball to a wall the contact law is meant for: the gait's top
# speed (cosim.scenario: |speed_m_s| <= 1 m/s).
MAX_APPROACH_SPEED = 1.0


def normal_force_limit(dyn: DynamicsParams) -> float:
    """The contact law's normal force at MAX_PENETRATION_M, approaching at MAX_APPROACH_SPEED (N)."""
    return dyn.contact_stiffness * MAX_PENETRATION_M + dyn.contact_damping * MAX_APPROACH_SPEED


class PipeInvariants:
    """Checks a RobotComponent against its pipe network after each step (`check`)."""

    def __init__(self, robot: RobotComponent, net: Network, component: str = "robot"):
        self.robot, self.component = robot, component
        self._names = names = robot.output_names
        self._clear = np.array([k for k, n in enumerate(names) if n.endswith(".clearance")], dtype=np.intp)
        self._normal = np.array([k for k, n in enumerate(names) if n.endswith(".N")], dtype=np.intp)
        self.force_limit = normal_force_limit(robot.dyn)
        # The open ends: a point, the outward axis direction and the radius of the opening.
        self._ends = []
        for which, p, direction, s, sign in (("start", net.start, net.direction, 0.0, -1.0),
                                             ("end", net.end, net.direction_end, net.total_length, 1.0)):
            out = (sign * math.cos(direction), sign * math.sin(direction))
            self._ends.append((which, p, out, float(net.diameter(s)) / 2))
        first, last = robot.layout.body_names[0], robot.layout.body_names[-1]
        self._chain = (f"{first.split('.')[0]} (leading end)", f"{last.split('.')[0]} (trailing end)")

    def check(self, t_ns: int) -> None:
        """Raise InvariantViolation if the robot's present state breaks an invariant."""
        y = self.robot.last_outputs
        # argmin/argmax return the first NaN if there is one, and NaN fails every comparison.
        k = self._clear[int(np.argmin(y[self._clear]))]
        if not y[k] >= -MAX_PENETRATION_M:
            self._raise("wall_penetration", self._contact(k), t_ns, -float(y[k]), MAX_PENETRATION_M, "m",
                        "depth of a contact ball in the wall; beyond the limit the penalty contact "
                        "was overrun (cosim.invariants.MAX_PENETRATION_M)")
        k = self._normal[int(np.argmax(y[self._normal]))]
        if not y[k] <= self.force_limit:
            self._raise("contact_force", self._contact(k), t_ns, float(y[k]), self.force_limit, "N",
                        f"normal force; the limit is the contact law at {MAX_PENETRATION_M * 1e3:g} mm "
                        f"depth approaching at {MAX_APPROACH_SPEED:g} m/s")
        for body, (x, yy) in zip(self._chain, self.robot.chain_ends()):
            for which, (px, py), (ox, oy), radius in self._ends:
                rx, ry = x - px, yy - py
                past = rx * ox + ry * oy
                # Within the opening's radius of the axis: a point of another part of the
                # network is at least D/2 away (the network never runs into itself).
                if past > 0.0 and abs(rx * oy - ry * ox) < radius:
                    self._raise("left_pipe", body, t_ns, past, 0.0, "m",
                                f"distance past the open {which} of the pipe network")

    def _contact(self, k: int) -> str:
        contact, wall = self._names[k].rsplit(".", 2)[:2]       # 'M2.c1', 'own'
        return f"{contact} ({'own' if wall == 'own' else 'opposite'} wall)"

    def _raise(self, invariant: str, body: str, t_ns: int, value: float, limit: float, unit: str,
               note: str) -> None:
        raise InvariantViolation(invariant, component=self.component, body=body, time_s=t_ns / 1e9,
                                 value=value, limit=limit, unit=unit, note=note)
