"""The gait's geometry (cosim.design.folds): the bend commands are continuous in the
robot's position, with the analytic values where a hinge or a module lies wholly in a
straight pipe or an arc."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.design import RobotParams
from cosim.design.folds import hinge_places, mean_curvature, track_scales, wall_fold, wall_following_folds
from cosim.design.path import PipePath
from cosim.pipe import Elbow, Network, Straight

P = RobotParams()
RC = 0.09                                   # inner-wall radius, m
PATH = PipePath.elbow(P.pipe_diameter, 0.7, RC + P.pipe_diameter / 2, math.pi / 2)
KAPPA = 1 / (RC + P.pipe_diameter / 2)
L_SUB = P.module_length / P.submodules


def test_mean_curvature_is_the_turn_over_the_length():
    a = np.array([0.0, 0.7 - L_SUB / 2, 0.75, 0.7 - 0.01])
    b = a + np.array([0.5, L_SUB, L_SUB, 0.04])
    # straight, half in the arc, wholly in it, a quarter in it
    np.testing.assert_allclose(mean_curvature(PATH.heading, a, b), [0, KAPPA / 2, KAPPA, 0.75 * KAPPA], atol=1e-12)
    assert mean_curvature(PATH.heading, np.array([0.8]), np.array([0.8]))[0] == 0.0   # an empty span


def test_the_folds_follow_the_arc_without_a_step():
    offsets, sides = hinge_places(P)
    s = np.arange(0.6, 1.4, 1e-4)
    folds = np.array([wall_following_folds(PATH.heading, x, offsets, sides, P, PATH.total_length) for x in s])
    # wholly in the arc: the wall circle's fold; in the straight legs: none
    inside = 0.7 + L_SUB / 2 + offsets[0] + 0.01
    i = np.searchsorted(s, inside)
    assert folds[i, 0] == pytest.approx(wall_fold(np.array([KAPPA]), sides[:1], P)[0], rel=1e-12)
    assert np.all(folds[s < 0.7 - L_SUB / 2 + offsets[0] - 1e-9, 0] == 0.0)
    # the mean curvature ramps at most kappa / L_SUB per metre, so 0.1 mm further along
    # turns a fold by at most that times wall_fold's steepest slope (point samples of the
    # curvature jumped by half the wall circle's fold)
    c = np.linspace(0.0, KAPPA, 2001)
    slope = max(np.abs(np.diff(wall_fold(c, np.full(c.shape, side), P)) / np.diff(c)).max() for side in (1.0, -1.0))
    assert np.abs(np.diff(folds, axis=0)).max() <= 1.001 * slope * KAPPA / L_SUB * 1e-4


def test_the_track_speeds_follow_the_arc_without_a_step():
    D = P.pipe_diameter
    net = Network([Straight(0.7, D, 0.7), Elbow(math.pi / 2, RC + D / 2, D, 0.7), Straight(1.0, D, 0.7)])
    diameter = net.diameter
    s = np.arange(0.6, 1.4, 1e-4)
    scales = np.array([track_scales(net.direction_at, diameter, x, P, net.total_length) for x in s])
    assert np.abs(np.diff(scales, axis=0)).max() <= 1.05 * KAPPA * P.pipe_diameter / 2 * 1e-4 / P.module_length
    # M1 wholly in the arc: inner wall, (1 - kappa D/2)
    centre = 0.7 + (math.pi / 2) / KAPPA / 2 + P.module_length / 2
    assert scales[np.searchsorted(s, centre), 0] == pytest.approx(1 - KAPPA * P.pipe_diameter / 2, rel=1e-9)
