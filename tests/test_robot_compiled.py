"""The compiled C block equals the casadi Function evaluation; caching; bad parameters."""
from __future__ import annotations

import math
import re
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from cosim.design import RobotParams, vertical_design
from cosim.design.errors import PostureError
from cosim.robot import DynamicsParams, RobotComponent, RobotInputError, RobotParameterError, Springs
from cosim.robot.compiled import library_path
from cosim.robot.contact import StraightPipe
from cosim.robot.params import check_geometry
from cosim.robot.run import inputs_vector

PARAMS = RobotParams()
DESIGN = vertical_design(PARAMS, mu=0.5)


def _drive(comp: RobotComponent, n: int) -> np.ndarray:
    """n steps with every kind of input active: drives, hinge torques, roll."""
    comp.setup(0)
    rows = []
    for k in range(n):
        u = inputs_vector(comp, {
            "M1.H1.tau_hinge": 0.05 * math.sin(40 * k * 1e-3), "M2.H2.tau_hinge": -0.03,
            "M3.H1.tau_hinge": 0.02, "M1.roll.phi": 0.3, "M1.roll.w": 0.5 + 0.01 * k,
            "M2.roll.phi": math.pi, "M3.roll.w": -0.2, "M2.left.v_track": 0.2,
            "M2.right.v_track": 0.4}, v_track=0.3)
        comp.set_inputs(u)
        comp.step(k * 1_000_000, 1_000_000)
        rows.append(np.r_[comp.get_outputs(), comp.state])
    return np.array(rows)


def test_compiled_equals_casadi_evaluation():
    dyn = DynamicsParams(hinge_coupling_stiffness=6.0, hinge_coupling_damping=0.02)
    walls = StraightPipe(PARAMS.pipe_diameter, 0.6)
    c = _drive(RobotComponent(DESIGN, PARAMS, dyn, walls=walls, backend="c"), 40)
    ref = _drive(RobotComponent(DESIGN, PARAMS, dyn, walls=walls, backend="casadi"), 40)
    assert np.all(np.isfinite(c))
    scale = np.maximum(1.0, np.abs(ref).max(axis=0))
    assert np.max(np.abs(c - ref) / scale) < 1e-11
    assert np.abs(c[-1] - c[0]).max() > 1e-3                   # it did move


def test_numeric_parameters_do_not_recompile():
    comp = RobotComponent(DESIGN, PARAMS, kinds="rigid")
    lib = comp._blk.path
    stiff = DynamicsParams(contact_stiffness=1e5, joint_damping=0.01)
    assert library_path(comp.layout) == lib
    other = RobotComponent(DESIGN, replace(PARAMS, module_mass=0.2), stiff, kinds="rigid")
    assert other._blk.path == lib
    comp.set_parameters(dynamics=stiff)
    comp.setup(0)
    comp.step(0, 1_000_000)
    assert np.all(np.isfinite(comp.get_outputs()))


def test_state_rollback_reproduces_the_same_bits():
    comp = RobotComponent(DESIGN, PARAMS, kinds="foldable")
    comp.setup(0)
    comp.set_inputs(inputs_vector(comp, v_track=0.5))
    for k in range(20):
        comp.step(k * 1_000_000, 1_000_000)
    saved = comp.get_state()
    first = []
    for k in range(20, 40):
        comp.step(k * 1_000_000, 1_000_000)
        first.append(comp.get_outputs())
    comp.set_state(saved)
    again = []
    for k in range(20, 40):
        comp.step(k * 1_000_000, 1_000_000)
        again.append(comp.get_outputs())
    assert np.array_equal(np.array(first), np.array(again))
    # a long step is split into blocks of `substeps` substeps of at most `substep`
    comp.set_state(saved)
    comp.step(20 * 1_000_000, 5_000_000)
    assert comp.time_ns == 25 * 1_000_000
    assert comp.output("ref.y") == pytest.approx(again[4][comp.output_index("ref.y")],
                                                 abs=1e-5)


def test_bad_parameters_are_rejected_with_clear_messages():
    for kw, needle in (({"contact_stiffness": True}, "contact_stiffness must be a finite number > 0, got True"),
                       ({"joint_damping": False}, "joint_damping must be a finite number >= 0, got False"),
                       ({"rigid_contacts": True}, "rigid_contacts must be an integer >= 1, got True"),
                       ({"roll_inertia": math.inf}, "roll_inertia must be > 0")):
        with pytest.raises(RobotParameterError, match=re.escape(needle)):
            DynamicsParams(**kw)   # a bool is not a number (True would read as 1)
    with pytest.raises(RobotParameterError, match="J2 is negative"):
        Springs((0.3, -0.2, 0.2, 0.2), (0.0, -1.5, -1.5, 0.0))
    with pytest.raises(RobotParameterError, match="4 finite values"):
        Springs((0.3, 0.2, 0.2), (0.0, -1.5, -1.5, 0.0))
    with pytest.raises(RobotParameterError, match="within"):
        Springs((0.3, 0.2, 0.2, 0.2), (0.0, -4.0, -1.5, 0.0))
    # d >= D: RobotParams refuses it already; the robot model checks it on its own too
    with pytest.raises(PostureError, match="must exceed the module diameter"):
        RobotParams(module_diameter=0.08)
    bad = SimpleNamespace(module_diameter=0.08, pipe_diameter=0.075, link_length=0.06)
    with pytest.raises(RobotParameterError, match=r"d >= D"):
        check_geometry(bad)
    with pytest.raises(RobotParameterError, match="contact_stiffness must be"):
        DynamicsParams(contact_stiffness=-1.0)
    with pytest.raises(RobotParameterError, match="joint_damping must be"):
        DynamicsParams(joint_damping=-0.1)
    with pytest.raises(RobotParameterError, match="gravity_direction"):
        DynamicsParams(gravity_direction=(0.0, -2.0))
    with pytest.raises(RobotParameterError, match="module kinds"):
        RobotComponent(DESIGN, PARAMS, kinds="bendy")
    comp = RobotComponent(DESIGN, PARAMS, kinds="rigid")
    with pytest.raises(RobotInputError, match="expected 12 inputs"):
        comp.set_inputs(np.zeros(3))
    with pytest.raises(RobotInputError, match="walls must have shape"):
        comp.set_walls(np.zeros((2, 2, 8)))
    with pytest.raises(RobotInputError, match="orthogonal unit"):
        comp.set_walls(np.zeros((comp.layout.nc, 2, 8)))
    with pytest.raises(RobotInputError, match="step size"):
        comp.step(0, 0)
