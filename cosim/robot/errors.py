"""Exceptions of the robot model; every message names the violated condition."""
from __future__ import annotations


class RobotError(Exception):
    """Base class of the errors the robot model raises on purpose."""


class RobotParameterError(RobotError, ValueError):
    """A parameter is outside its physical range (negative stiffness, d >= D, ...)."""


class RobotInputError(RobotError, ValueError):
    """Inputs, walls or a state vector of the wrong shape or with non-finite values."""


class CompileError(RobotError, RuntimeError):
    """The generated C code could not be compiled or loaded."""
