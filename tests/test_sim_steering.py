"""The experiment's 12-DOF walker steers around an object on its way as the toe-out walker does
(``steering.clear_direction``; its own numbers: tests/test_sim_gait_toeout.py)."""

import dataclasses
import math

import numpy as np
import pytest

import biplab.sim as sim
from biplab.sim import gait, walker as walker_mod


def _first_turn_deg(clearance_m):
    """The heading change (deg) of the first step the walker plans toward a goal 3 m straight ahead, with an object
    1.5 m ahead and 0.1 m to its left."""
    env = sim.load(seed=0, variant="12dof")
    env.reset()
    physics = env.physics
    config = walker_mod.WalkerConfig(gait=gait.GaitConfig(support="static"), stance_balance=False,
                                     clearance_m=clearance_m)
    walker = walker_mod.Walker(config, env.control_timestep(), "12dof")
    walker.reset(physics)
    feet = walker._feet(physics)
    heading = gait.mean_yaw(feet)
    ahead, left = np.array([math.cos(heading), math.sin(heading)]), np.array([-math.sin(heading), math.cos(heading)])
    pos = physics.torso_position()[:2]
    walker.goal = pos + 3.0 * ahead
    walker.obstacles = [pos + 1.5 * ahead + 0.1 * left]
    steps, closing = walker._horizon(feet, physics)
    assert steps and not closing
    _, landing = steps[0]
    return math.degrees(gait.wrap_angle(landing.yaw - heading)), config


def test_the_walker_turns_away_from_an_object_on_its_line_only_with_a_clearance():
    straight, _ = _first_turn_deg(None)
    assert straight == pytest.approx(0.0, abs=0.5)  # the goal is straight ahead: no turn
    turned, config = _first_turn_deg(0.45)
    # the object blocks the directions within asin(0.45 / 1.5033) = 17.42 deg of its own (3.81 deg left): the free
    # edge nearer the goal is 3.81 - 17.42 = -13.60 deg (right), and a step turns by at most max_turn_per_step_deg
    edge = -13.60
    assert turned == pytest.approx(max(edge, -config.gait.max_turn_per_step_deg), abs=0.05)
    assert turned < -5.0


def test_a_clearance_must_be_positive():
    with pytest.raises(ValueError, match="walker.clearance_m must be None or positive, got 0.0"):
        dataclasses.replace(walker_mod.WalkerConfig(), clearance_m=0.0)
