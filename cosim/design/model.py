"""A posture together with its equilibrium equations and contact limits."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .geometry import Posture, bend_posture, straight_posture
from .lp import Contacts
from .params import RobotParams
from .statics import Equilibrium, assemble


@dataclass(frozen=True, eq=False)
class Model:
    params: RobotParams
    posture: Posture
    eq: Equilibrium
    contacts: Contacts

    @classmethod
    def of(cls, params: RobotParams, posture: Posture) -> Model:
        return cls(params, posture, assemble(posture),
                   Contacts(posture.contact_module, 3, params.traction_max))

    @classmethod
    def straight(cls, params: RobotParams, submodules: int = 1) -> Model:
        return cls.of(params, straight_posture(params, submodules))

    @classmethod
    def bend(cls, params: RobotParams, bend_radius: float) -> Model:
        return cls.of(params, bend_posture(params, bend_radius))

    def module_sums(self, values: np.ndarray) -> np.ndarray:
        """Sum per-contact values (..., nc) over each module -> (..., 3)."""
        S = np.zeros((3, len(self.posture.contact_module)))
        S[self.posture.contact_module, np.arange(S.shape[1])] = 1.0
        return np.asarray(values) @ S.T


def straight_gravity(g: float, inclination: float) -> np.ndarray:
    """Gravity in the straight-pipe frame for a pipe inclined by `inclination` (rad).

    inclination = 90 deg: vertical climb (M1 on top); 0: horizontal with M1/M3 on the
    lower wall; 180 deg: horizontal with M2 on the lower wall; -90 deg: descent.
    """
    return g * np.array([-math.cos(inclination), -math.sin(inclination)])


def bend_gravity(g: float, phi: np.ndarray) -> np.ndarray:
    """Gravity in the bend-posture frame for robot positions phi (rad) -> (n, 2).

    The posture at phi is the phi = 0 posture rotated by phi about the bend centre, with
    gravity (0, -g); in the posture's own frame gravity is rotated by -phi instead.
    """
    phi = np.asarray(phi, dtype=float)
    return g * np.stack([-np.sin(phi), -np.cos(phi)], axis=-1)
