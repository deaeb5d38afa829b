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
from typing import Any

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
# How near an open end the stepping kernel's screen hands the check to Python: a rounding
# of the chain's length sums (1e-16 m) is far inside it, a millimetre far outside.
SCREEN_MARGIN_M = 1e-9


def normal_force_limit(dyn: DynamicsParams) -> float:
    """The contact law's normal force at MAX_PENETRATION_M, approaching at MAX_APPROACH_SPEED (N)."""
    return dyn.contact_stiffness * MAX_PENETRATION_M + dyn.contact_damping * MAX_APPROACH_SPEED


def _span(idx: list[int]) -> slice:
    """The evenly spaced indices (they are: one block per contact and wall) as a slice, so
    that y[slice] is a view that follows y, which the robot fills in place."""
    step = idx[1] - idx[0] if len(idx) > 1 else 1
    if len(idx) and step > 0 and idx == list(range(idx[0], idx[-1] + 1, step)):
        return slice(idx[0], idx[-1] + 1, step)
    raise ValueError("the robot's contact outputs are not evenly spaced")


class PipeInvariants:
    """Checks a RobotComponent against its pipe network after each step (`check`)."""

    def __init__(self, robot: RobotComponent, net: Network, component: str = "robot"):
        self.robot, self.component = robot, component
        self._names = names = robot.output_names
        y = robot.last_outputs
        self._clear_idx = [k for k, n in enumerate(names) if n.endswith(".clearance")]
        self._normal_idx = [k for k, n in enumerate(names) if n.endswith(".N")]
        self._clear, self._normal = y[_span(self._clear_idx)], y[_span(self._normal_idx)]
        self.force_limit = normal_force_limit(robot.dyn)
        # The open ends: a point, the outward axis direction and the radius of the opening.
        self._ends = []
        for which, p, direction, s, sign in (("start", net.start, net.direction, 0.0, -1.0),
                                             ("end", net.end, net.direction_end, net.total_length, 1.0)):
            out = (sign * math.cos(direction), sign * math.sin(direction))
            self._ends.append((which, p, out, float(net.diameter(s)) / 2))
        # No point of the chain is farther than its length from M1's leading end.
        self._reach = robot.robot.module_length * 3 + robot.robot.link_length * 2
        first, last = robot.layout.body_names[0], robot.layout.body_names[-1]
        self._chain = (f"{first.split('.')[0]} (leading end)", f"{last.split('.')[0]} (trailing end)")

    def check(self, t_ns: int) -> None:
        """Raise InvariantViolation if the robot's present state breaks an invariant."""
        # A NaN fails every comparison, so it fails these too.
        if not self._clear.min() >= -MAX_PENETRATION_M:
            k = self._clear_idx[int(np.argmin(self._clear))]
            self._raise("wall_penetration", self._contact(k), t_ns, -float(self.robot.last_outputs[k]),
                        MAX_PENETRATION_M, "m", "depth of a contact ball in the wall; beyond the limit the penalty "
                        "contact was overrun (cosim.invariants.MAX_PENETRATION_M)")
        if not self._normal.max() <= self.force_limit:
            k = self._normal_idx[int(np.argmax(self._normal))]
            self._raise("contact_force", self._contact(k), t_ns, float(self.robot.last_outputs[k]),
                        self.force_limit, "N", f"normal force; the limit is the contact law at "
                        f"{MAX_PENETRATION_M * 1e3:g} mm depth approaching at {MAX_APPROACH_SPEED:g} m/s")
        x0, y0 = self.robot.reference_xy()
        for which, (px, py), (ox, oy), radius in self._ends:
            if (x0 - px) * ox + (y0 - py) * oy > -self._reach:   # else no part of the robot can be past it
                self._past_end(t_ns, which, (px, py), (ox, oy), radius)

    def screen(self, ctx: Any) -> None:
        """These invariants' screen in a kernel's robot context (cosim.master.kernel):
        the kernel stops for `check` whenever it might fail. Its contact tests are
        check's own; the chain's ends count within SCREEN_MARGIN_M of an open end, because
        its sums of the chain may round differently from numpy's."""
        from cosim.master.kernel import Span

        for name, idx in (("clear", self._clear_idx), ("normal", self._normal_idx)):
            sl = _span(idx)
            setattr(ctx, name, Span(sl.start, sl.stop - 1, sl.step))
        ctx.min_clearance, ctx.force_limit = -MAX_PENETRATION_M, self.force_limit
        ctx.reach, ctx.margin, ctx.n_ends = self._reach, SCREEN_MARGIN_M, len(self._ends)
        for e, (_which, (px, py), (ox, oy), radius) in enumerate(self._ends):
            ctx.ends[e][:] = (px, py, ox, oy, radius)

    def _past_end(self, t_ns: int, which: str, p: tuple, out: tuple, radius: float) -> None:
        for body, (x, y) in zip(self._chain, self.robot.chain_ends()):
            rx, ry = x - p[0], y - p[1]
            past = rx * out[0] + ry * out[1]
            # Within the opening's radius of the axis: a point of another part of the
            # network is at least D/2 away (the network never runs into itself).
            if past > 0.0 and abs(rx * out[1] - ry * out[0]) < radius:
                self._raise("left_pipe", body, t_ns, past, 0.0, "m", f"distance past the open {which} of the pipe "
                            "network")

    def _contact(self, k: int) -> str:
        contact, wall = self._names[k].rsplit(".", 2)[:2]       # 'M2.c1', 'own'
        return f"{contact} ({'own' if wall == 'own' else 'opposite'} wall)"

    def _raise(self, invariant: str, body: str, t_ns: int, value: float, limit: float, unit: str,
               note: str) -> None:
        raise InvariantViolation(invariant, component=self.component, body=body, time_s=t_ns / 1e9,
                                 value=value, limit=limit, unit=unit, note=note)


def remedy(v: dict[str, Any], qs: dict[str, Any] | None) -> str:
    """What to change in a scenario whose run broke the invariant `v` (InvariantViolation.as_dict);
    qs: the quasi-static answer on its springs where it starts (cosim.run.quasi_static_slip)."""
    if v["invariant"] == "left_pipe":
        if "start" in v["note"]:
            if qs and qs.get("predicts_slip"):
                need = qs["mu_needed_equal_sharing"]
                held = "no mu holds them" if need is None else f"they need mu >= {need:.2f} with equal sharing"
                return (f"the robot slid out of the pipe's start: {held}, the wall has {qs['pipe_mu']:g}; stiffer "
                        "springs ([springs] design_mu at or below the wall's mu) or more friction")
            return ("the robot left the pipe's start: start it farther in ([robot] start_s), or give the pipe a "
                    "longer first segment")
        return ("the robot reached the pipe's open end: a longer last segment, or a shorter run ([gait] "
                "stop_after_m, [scenario] duration_s)")
    return ("a contact was overrun (the penalty contact's limit): a lower [gait] speed_m_s or a longer ramp_s, a "
            "smaller [scenario] step_ms, or a stiffer [robot] contact_stiffness")
