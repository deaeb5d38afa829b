"""The checks of a run: what a designer asks of the springs, motors and gains.

Each check returns {passed, value, unit, limit, limit_source, note, ...} from the
recorded time series: `value` is the measured quantity the verdict compares with
`limit`, and `limit_source` says where the limit comes from (the actuators' ratings,
the paper, the quasi-static design, the scenario's tolerances).

The checks read a run in blocks of rows (cosim.master.iter_results), so their memory
does not grow with the length of the run: each is a class with `columns` (what it
reads), `update(block)` and `result()`. The functions of the same names run one on
whole arrays.
"""
from .blocks import NOT_APPLICABLE, Block, SteadyWindow, steady_window, straight_window
from .bus import BUS_LOAD_LIMIT, FaultChecks, bad_frames_rejected, can_bus, missing_heartbeat, watchdog_stopped
from .forces import ContactForces, contact_forces
from .motion import (
                     DriveTorque,
                     HingeLimits,
                     NoSlip,
                     VelocityTracking,
                     climbs,
                     drive_torque,
                     hinge_limits,
                     no_slip,
                     velocity_tracking,
)

# Checks of the model, not of the design: whether the dynamics agree with the quasi-static
# model of the same posture. They are reported beside the design checks and do not decide
# whether a design holds.
MODEL_CHECKS = frozenset({"contact_forces_match_design"})

__all__ = ["BUS_LOAD_LIMIT", "MODEL_CHECKS", "NOT_APPLICABLE", "Block", "ContactForces", "DriveTorque",
           "FaultChecks", "HingeLimits", "NoSlip", "SteadyWindow", "VelocityTracking", "bad_frames_rejected",
           "can_bus", "climbs", "contact_forces", "drive_torque", "hinge_limits", "missing_heartbeat", "no_slip",
           "steady_window", "straight_window", "velocity_tracking", "watchdog_stopped"]
