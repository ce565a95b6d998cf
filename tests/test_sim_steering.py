"""The experiment's 12-DOF walker steers around an object on its way as the toe-out walker does
(``steering.clear_direction``; its own numbers: tests/test_sim_gait_toeout.py)."""

import dataclasses
import math

import numpy as np
import pytest

import biplab.sim as sim
from biplab.sim import gait, walker as walker_mod


def _walker(**config):
    """The experiment's kind of walker (quasi-static steps) on the 12-DOF body at its start pose, with ``config``."""
    env = sim.load(seed=0, variant="12dof")
    env.reset()
    config = walker_mod.WalkerConfig(gait=gait.GaitConfig(support="static"), stance_balance=False, **config)
    walker = walker_mod.Walker(config, env.control_timestep(), "12dof")
    walker.reset(env.physics)
    return env.physics, walker


def _first_turn_deg(clearance_m):
    """The heading change (deg) of the first step the walker plans toward a goal 3 m straight ahead, with an object
    1.5 m ahead and 0.1 m to its left."""
    physics, walker = _walker(clearance_m=clearance_m)
    config = walker.config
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


def _turn_at_goal(goal_clearance_m, closed=False):
    """The walker's plan with its torso 0.42 m from the goal (its stop distance 0.40 reached within 0.03) and the
    goal 60 deg off its heading on the next swing leg's side: a turn in place toward it; ``closed``: its feet
    already brought side by side by a closing step (as after a reset). Returns the plan, the feet, the goal, the
    swing leg and the heading."""
    physics, walker = _walker(goal_clearance_m=goal_clearance_m)
    walker._closed = closed  # mid-walk: the last step was not a closing one
    feet = walker._feet(physics)
    heading, leg = gait.mean_yaw(feet), walker._swing
    bearing = math.radians(-60.0 if leg == "right" else 60.0)
    pos = physics.torso_position()[:2]
    walker.goal = pos + 0.42 * np.array([math.cos(heading + bearing), math.sin(heading + bearing)])
    return walker._horizon(feet, physics), feet, walker.goal, leg, heading


def test_at_the_goal_a_turn_that_would_land_a_foot_near_it_closes_the_feet_instead():
    (steps, closing), feet, goal, leg, heading = _turn_at_goal(None)
    assert steps and not closing  # no clearance: it turns in place to face the goal
    landing = steps[0][1]
    # a turn in place: the swing foot lands beside the stance foot (two half-widths to its side), the heading
    # turned by the most a step may turn (15 deg) toward the goal
    stance = feet[gait.other_leg(leg)]
    turned = heading + math.radians(-15.0 if leg == "right" else 15.0)
    side = -1.0 if leg == "right" else 1.0
    width = 2.0 * 0.085  # the feet's centre lines, each 85 mm from the walking line (the shift gait's)
    expect = (stance.x - side * width * math.sin(turned), stance.y + side * width * math.cos(turned))
    assert (steps[0][0], landing.x, landing.y) == (leg, pytest.approx(expect[0], abs=1e-9),
                                                   pytest.approx(expect[1], abs=1e-9))
    near = math.hypot(expect[0] - goal[0], expect[1] - goal[1])
    assert near < 0.42  # the swing foot lands on the goal's side, nearer it than the torso is
    (steps, closing), *_ = _turn_at_goal(near - 0.01)  # the landing keeps the clearance: still the turn
    assert not closing and steps[0][1].yaw == pytest.approx(turned, abs=1e-9)
    (steps, closing), *_ = _turn_at_goal(near + 0.01)  # it would not: the feet close where they are, unturned
    assert closing and len(steps) == 1 and steps[0][0] == leg
    assert steps[0][1].yaw == pytest.approx(stance.yaw, abs=1e-12)
    (steps, closing), *_ = _turn_at_goal(near + 0.01, closed=True)  # feet already closed: it stands
    assert closing and steps == []
    (steps, closing), *_ = _turn_at_goal(None, closed=True)  # without the rule it turns from there too
    assert not closing and steps[0][1].yaw == pytest.approx(turned, abs=1e-9)


def test_a_goal_clearance_must_be_positive():
    with pytest.raises(ValueError, match="walker.goal_clearance_m must be None or positive, got -0.3"):
        walker_mod.WalkerConfig(goal_clearance_m=-0.3)


def test_a_walker_config_restored_without_the_clearances_reads_them_off():
    from biplab.sim.walker import WalkerConfig

    restored = object.__new__(WalkerConfig)  # a checkpoint restores a dataclass's own fields only, none here
    assert restored.clearance_m is None and restored.goal_clearance_m is None  # the fields' defaults: off


def _first_step_length(stop_from_feet: bool, lead_m: float = 0.10, goal_m: float = 0.55) -> float:
    """The length (ankle to ankle along the heading) of the first step the walker plans toward a goal ``goal_m``
    straight ahead of its torso, its stance foot moved ``lead_m`` ahead of the torso (as mid-walk: the torso stands
    between the feet) and its last step long enough not to cap this one."""
    physics, walker = _walker(stop_from_feet=stop_from_feet)
    feet = walker._feet(physics)
    heading, leg = gait.mean_yaw(feet), walker._swing
    ahead = np.array([math.cos(heading), math.sin(heading)])
    stance = gait.other_leg(leg)
    pos = physics.torso_position()[:2]
    # the stance ankle lead_m ahead of the torso along the heading, on its own side line
    side = np.array([feet[stance].x, feet[stance].y]) - pos
    side -= (side @ ahead) * ahead
    moved = pos + side + lead_m * ahead
    feet[stance] = gait.Foot(float(moved[0]), float(moved[1]), heading)
    feet[leg] = gait.Foot(feet[leg].x, feet[leg].y, heading)
    walker._length = 1.0
    walker.goal = pos + goal_m * ahead
    steps, closing = walker._horizon(feet, physics)
    assert steps and not closing and steps[0][0] == leg
    return walker_mod._step_length(feet, steps[0])


def test_measured_from_the_feet_the_last_step_lands_level_with_the_stop_distance():
    # the goal 0.55 m from the torso, the stop distance 0.40: from the torso 0.15 m remain, and the step lands
    # 0.15 ahead of the stance foot, which is 0.10 ahead of the torso: the closed feet (and the torso over them)
    # end 0.55 - 0.25 = 0.30 from the goal; from the feet 0.05 remain, and they end at 0.40
    assert gait.GaitConfig(support="static").step_length_m == 0.15  # neither step is capped by the step length
    assert _first_step_length(False) == pytest.approx(0.15, abs=1e-9)
    assert _first_step_length(True) == pytest.approx(0.05, abs=1e-9)
    assert _first_step_length(True, lead_m=0.0) == pytest.approx(0.15, abs=1e-9)  # feet level with the torso


def test_a_walker_config_restored_without_stop_from_feet_measures_from_the_torso():
    restored = object.__new__(walker_mod.WalkerConfig)
    assert restored.stop_from_feet is False
