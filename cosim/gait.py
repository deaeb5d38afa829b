"""The host's gait: what the host commands from the robot's place in the pipe and the
time (track speeds, roll alignment, the folds that follow the wall circles), in Python and,
for the stepping kernel, in C (c/gait.c, the same bits)."""
from __future__ import annotations

import ctypes
import math
from collections.abc import Mapping
from ctypes import c_double, c_int, c_int64, c_void_p
from pathlib import Path
from typing import Any

import numpy as np

from cosim.design import RobotParams
from cosim.design.folds import MODULE_SIDES, hinge_places, module_places, track_scales, wall_following_folds
from cosim.master.helper_so import loaded
from cosim.pipe import Network
from cosim.scenario import Scenario

SOURCE = Path(__file__).resolve().parent / "c" / "gait.c"
FLAGS = ("-O2", "-ffp-contract=off")   # the Python gait's roundings


class Gait:
    """The host's gait.

    Drives: ramp to the crawl speed, stop after a distance. Roll: every module to the
    alignment angle at a given time. Hinges (foldable modules): each SEA holds the fold
    that puts its two submodules on the pipe's wall circle at the hinge's place (paper:
    submodule centres on R_cin / R_cout), zero in straight pipe, projected on the hinge
    plane the module's roll selects.
    """

    def __init__(self, scn: Scenario, params: RobotParams, net: Network, drives: list[str],
                 seas: list[str], rolls: list[str]):
        g = scn.gait
        self.speed, self.ramp, self.t_start = g.speed_m_s, g.ramp_s, g.start_s
        self.stop_after = g.stop_after_m
        self.roll = math.radians(g.roll_align_deg)
        self.roll_at = g.roll_at_s if g.roll_at_s is not None else 0.0
        self.roll_start = math.radians(scn.robot.roll_start_deg)
        self.r = params.sprocket_radius
        self.n_drives, self.n_rolls = len(drives), len(rolls)
        self.net = net
        self.s0: float | None = None
        self.stopped_at: float | None = None
        self.v_at_stop = 0.0
        self.params = params
        # Arc length of every hinge behind M1's leading end in the straight zig-zag, and its
        # module's wall side (+1 left: M1, M3; -1 right: M2), for the SEAs the run has.
        offsets, sides = hinge_places(params)
        self._modules = [int(h[5]) - 1 for h in seas]     # names sea_M<i>H<k>
        chosen = [m * (params.submodules - 1) + int(h[7]) - 1 for m, h in zip(self._modules, seas)]
        self._offsets, self._sides = offsets[chosen], sides[chosen]
        self.drive_module = [int(d[7]) - 1 for d in drives]   # names drive_M<i><L/R>

    def command(self, t: float, s: float) -> float:
        """Track speed command at time t with the robot at arc length s."""
        if self.s0 is None:
            self.s0 = s
        if self.stop_after is not None and self.stopped_at is None and abs(s - self.s0) >= self.stop_after:
            self.stopped_at, self.v_at_stop = t, self._ramped(t)
        if self.stopped_at is not None:   # without a ramp it stops at once
            frac = 0.0 if self.ramp <= 0 else max(0.0, 1.0 - (t - self.stopped_at) / self.ramp)
            return self.v_at_stop * frac
        return self._ramped(t)

    def _ramped(self, t: float) -> float:
        if t < self.t_start:
            return 0.0
        if self.ramp <= 0:
            return self.speed
        return self.speed * min(1.0, (t - self.t_start) / self.ramp)

    def folds(self, s_lead: float) -> np.ndarray:
        """In-plane hinge angles that follow the wall circles at the hinges (0 when straight)."""
        return wall_following_folds(self.net.direction_at, s_lead, self._offsets, self._sides, self.params,
                                    self.net.total_length)

    def track_scale(self, s_lead: float) -> np.ndarray:
        """Track speed of each module over the crawl speed of the pipe's centre line
        (cosim.design.folds.track_scales)."""
        return track_scales(self.net.direction_at, self.net.diameter, s_lead, self.params, self.net.total_length)

    def __call__(self, t_ns: int, outputs) -> list[float]:
        t = t_ns * 1e-9
        s = outputs["robot.ref.s"]
        v = self.command(t, s)
        roll = self.roll if t >= self.roll_at else self.roll_start
        q = self.folds(s) * np.array([math.cos(outputs[f"roll_M{i + 1}.phi"]) for i in self._modules])
        w = v / self.r * self.track_scale(s)
        return [float(w[m]) for m in self.drive_module] + [roll] * self.n_rolls + list(q)

    # -- in the stepping kernel: gait.c, called by the kernel at every control cycle -------
    def kernel_host(self, slots: Mapping[str, int], n_results: int) -> tuple[int, GaitContext] | None:
        """gait_run's address and its context reading the host's values at `slots` (name:
        index) and writing n_results setpoints; None without a C compiler or where the host
        does not give what the gait reads or take what it writes."""
        lib = library()
        n = self.n_drives + self.n_rolls + len(self._modules)
        if lib is None or "robot.ref.s" not in slots or n != n_results:
            return None
        g, p, net = GaitContext(), self.params, self.net
        g.speed, g.ramp, g.t_start, g.r = self.speed, self.ramp, self.t_start, self.r
        g.has_stop, g.stop_after = int(self.stop_after is not None), self.stop_after or 0.0
        g.roll, g.roll_at, g.roll_start = self.roll, self.roll_at, self.roll_start
        g.n_drives, g.n_rolls, g.n_seas = self.n_drives, self.n_rolls, len(self._modules)
        g.l_sub, g.half_gap = p.module_length / p.submodules, (p.pipe_diameter - p.module_diameter) / 2
        g.half_module, g.total = p.module_length / 2, net.total_length
        g.slot_s = slots["robot.ref.s"]
        self._kernel_arrays = arrays = {
            "drive_module": np.array(self.drive_module, dtype=np.int64), "sea_module": np.array(self._modules,
                                                                                                dtype=np.int64),
            "offsets": self._offsets, "sides": self._sides, "module_places": module_places(p),
            "module_sides": MODULE_SIDES, **net.centre_line_tables(),
            "slot_phi": np.array([slots.get(f"roll_M{i + 1}.phi", -1) for i in range(3)], dtype=np.int64)}
        for name, a in arrays.items():
            arrays[name] = a = np.ascontiguousarray(a, dtype=np.int64 if a.dtype.kind == "i" else np.float64)
            setattr(g, name, a.ctypes.data)
        g.m = len(arrays["s0"])
        if self._modules and min(arrays["slot_phi"][self._modules]) < 0:
            return None
        self.kernel_push(g)
        return ctypes.cast(lib.gait_run, ctypes.c_void_p).value or 0, g

    def kernel_push(self, g: GaitContext) -> None:
        g.has_s0, g.s_first = int(self.s0 is not None), self.s0 or 0.0
        g.stopped, g.stopped_at, g.v_at_stop = int(self.stopped_at is not None), self.stopped_at or 0.0, self.v_at_stop

    def kernel_pull(self, g: GaitContext) -> None:
        self.s0 = g.s_first if g.has_s0 else None
        self.stopped_at, self.v_at_stop = (g.stopped_at if g.stopped else None), g.v_at_stop


class GaitContext(ctypes.Structure):
    """c/gait.c's gait_t."""
    _fields_ = [("speed", c_double), ("ramp", c_double), ("t_start", c_double), ("stop_after", c_double),
                ("r", c_double), ("has_stop", c_int), ("roll", c_double), ("roll_at", c_double),
                ("roll_start", c_double), ("n_drives", c_int64), ("n_rolls", c_int64), ("n_seas", c_int64),
                ("drive_module", c_void_p), ("sea_module", c_void_p), ("offsets", c_void_p), ("sides", c_void_p),
                ("l_sub", c_double), ("half_gap", c_double), ("module_places", c_void_p),
                ("module_sides", c_void_p), ("half_module", c_double), ("m", c_int64), ("bounds", c_void_p),
                ("s0", c_void_p), ("th0", c_void_p), ("kap", c_void_p), ("d0", c_void_p), ("dsl", c_void_p),
                ("total", c_double), ("slot_s", c_int64), ("slot_phi", c_void_p), ("has_s0", c_int),
                ("stopped", c_int), ("s_first", c_double), ("stopped_at", c_double), ("v_at_stop", c_double)]


_LIB: Any = None


def library() -> Any:
    """c/gait.c compiled, or None without a C compiler."""
    global _LIB
    if _LIB is None:
        lib = loaded(SOURCE, FLAGS, {"gait_size": GaitContext})
        if lib is not None:
            lib.gait_run.restype = None
            lib.gait_run.argtypes = [ctypes.POINTER(GaitContext), ctypes.c_int64, c_void_p, c_void_p]
        _LIB = lib or False
    return _LIB or None
