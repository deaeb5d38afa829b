"""Exceptions of the design tool.

Every error names the violated condition and, where there is one, the fix, so that the
CLI can print the message as it is (exit code 2) instead of a traceback.
"""
from __future__ import annotations


class DesignError(Exception):
    """Base class of every error the design tool raises on purpose."""


class ParameterError(DesignError, ValueError):
    """A parameter is outside its physical range (negative mass, mu <= 0, ...)."""


class PostureError(DesignError, ValueError):
    """The robot cannot take the requested posture in the pipe (D <= d, L < D - d, ...)."""


class InfeasibleError(DesignError):
    """No quasi-static equilibrium satisfies the constraints (friction cone, motor limit)."""


class ConfigError(DesignError):
    """A configuration file is unreadable, malformed or has an unknown key."""
