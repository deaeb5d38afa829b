"""Planar multibody model of the COCrIP robot in a pipe, as a co-simulation component.

    RobotComponent(springs, robot=RobotParams(), dynamics=DynamicsParams(), kinds=...)
    Springs(stiffness, preload)      J1..J4, tau = k (q0 - q) (cosim.design convention)
    DynamicsParams                   contact, friction, damping, roll, integrator
    StraightPipe, WallPrimitive      local walls; WallProvider is the pipe interface

Model and integrator: dynamics.py; wall geometry: contact.py; compiled fast path:
compiled.py.
"""
from .bodies import Layout
from .component import RobotComponent
from .contact import StraightPipe, WallPrimitive, WallProvider
from .errors import CompileError, RobotError, RobotInputError, RobotParameterError
from .params import DynamicsParams, Springs

__all__ = ["CompileError", "DynamicsParams", "Layout", "RobotComponent", "RobotError",
           "RobotInputError", "RobotParameterError", "Springs", "StraightPipe",
           "WallPrimitive", "WallProvider"]
