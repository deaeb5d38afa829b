"""Quasi-static spring design and friction limit of the COCrIP robot (paper Sec. IV-V).

Python API (SI units, radians; degrees only in *_deg fields of to_dict()):

    RobotParams                      Table I parameters (frozen dataclass)
    vertical_design(params, mu)      -> VerticalDesign: springs for a straight pipe
    check_springs(params, mu, k)     -> SpringCheck: do given springs hold?
    module_forces(params, k, q0)     -> ModuleForces: per-module N and F they make
    bend_sweep(params, mu, Rc)       -> BendSweep: springs along the circular pipe
    friction_limit(params, mu)       -> FrictionLimit: the paper's mu_lim (one contact per module)
                                        and with the submodules' contacts
    PAPER_PRELOAD                    relaxed spring angles implied by the paper

Spring law: tau_j = k_j (q0_j - q_j), see springs.py; the derivation of the
equilibrium is in docs/quasistatic.md.
"""
from .errors import ConfigError, DesignError, InfeasibleError, ParameterError, PostureError
from .friction import FrictionLimit, friction_limit, paper_springs_limit
from .geometry import Posture, bend_posture, straight_link_angles, straight_posture
from .params import RobotParams
from .springs import PAPER_PRELOAD, stiffness_from_torque, torque_from_stiffness
from .sweep import BendSweep, bend_sweep
from .vertical import ModuleForces, SpringCheck, VerticalDesign, check_springs, module_forces, vertical_design

__all__ = [
    "BendSweep", "ConfigError", "DesignError", "FrictionLimit", "InfeasibleError", "ModuleForces",
    "PAPER_PRELOAD", "ParameterError", "Posture", "PostureError", "RobotParams",
    "SpringCheck", "VerticalDesign", "bend_posture", "bend_sweep", "check_springs",
    "friction_limit", "module_forces", "paper_springs_limit", "stiffness_from_torque", "straight_link_angles",
    "straight_posture", "torque_from_stiffness", "vertical_design",
]
