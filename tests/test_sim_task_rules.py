"""The task owns the approach's rules: a stop held STOP_SETTLE_S within reach moves the target on, counted as reached
within REACH_M; the reward is the progress toward the target plus the reach bonus. Numbers from the geometry: the
robot stands still at the origin, facing +x, and the test puts the target where it wants it."""

import math

import numpy as np
import pytest

import biplab.sim as sim
from biplab.sim.walk_to_object import WalkToObject


def _standing_env(target_x: float):
    env = sim.load(seed=4, variant="12dof")
    ts = env.reset()
    physics = env.physics
    physics.set_object_position(physics.target_label(), (target_x, 0.0))
    return env, ts.observation["joint_angles_deg"].copy()  # holding the start pose: it stands still


def _ticks_until_move(env, hold, report=True, limit=80):
    task, physics = env.task, env.physics
    before = physics.target_position().copy()
    for tick in range(1, limit + 1):
        task.report_standing(report)
        ts = env.step(hold)
        if not np.allclose(physics.target_position(), before):
            return tick, ts
    return None, ts


def test_a_stop_within_reach_moves_the_target_after_the_settle_time_and_counts():
    env, hold = _standing_env(0.40)
    tick, ts = _ticks_until_move(env, hold)
    task, physics = env.task, env.physics
    assert tick == round(WalkToObject.STOP_SETTLE_S / env.control_timestep()) == 50
    assert task.reached == 1 and len(task.stop_distances) == 1
    assert task.stop_distances[0] == pytest.approx(0.40, abs=0.02)  # the torso barely moves while standing
    # moved 2-4 m from the torso, within 45 deg of its heading (the robot faces +x)
    delta = physics.target_position()[:2] - physics.torso_position()[:2]
    assert 2.0 - 0.02 <= math.hypot(*delta) <= 4.0 + 0.02
    assert abs(math.degrees(math.atan2(delta[1], delta[0]) - physics.torso_yaw())) <= 45.0 + 0.5
    # the reward of that tick: about zero progress (measured before the move) plus the bonus
    assert ts.reward == pytest.approx(WalkToObject.REACH_BONUS, abs=0.005)


def test_a_stop_in_front_but_beyond_reach_moves_the_target_without_counting():
    env, hold = _standing_env(0.70)  # within REACH_M + STOP_MARGIN_M = 0.8, beyond REACH_M = 0.5
    tick, ts = _ticks_until_move(env, hold)
    assert tick == 50 and env.task.reached == 0
    assert env.task.stop_distances == [pytest.approx(0.70, abs=0.02)]
    assert ts.reward == pytest.approx(0.0, abs=0.005)


@pytest.mark.parametrize("target_x,report", [(0.90, True), (0.40, False)])
def test_too_far_or_not_standing_is_no_stop(target_x, report):
    env, hold = _standing_env(target_x)
    tick, _ = _ticks_until_move(env, hold, report=report)
    assert tick is None and env.task.stop_distances == [] and env.task.reached == 0


def test_the_reward_is_the_progress_toward_the_target():
    env, hold = _standing_env(3.0)
    physics = env.physics
    env.task.report_standing(False)
    env.step(hold)  # measured from the distance at the reset: the test moved the target 3 m away since
    assert env.step(hold).reward == pytest.approx(0.0, abs=0.005)  # standing: no progress
    physics.set_object_position(physics.target_label(), (2.5, 0.0))  # 0.5 m closer before the next tick
    assert env.step(hold).reward == pytest.approx(0.5, abs=0.005)
    physics.set_object_position(physics.target_label(), (3.25, 0.0))  # 0.75 m further
    assert env.step(hold).reward == pytest.approx(-0.75, abs=0.005)


def test_the_task_state_round_trips_as_data():
    env, hold = _standing_env(0.40)
    for _ in range(30):
        env.task.report_standing(True)
        env.step(hold)
    state = env.task.state_dict()
    other = sim.load(seed=99, variant="12dof")
    other.reset()
    other.task.load_state_dict(state)
    assert other.task.state_dict()["standing_ticks"] == 30
    assert other.task.random.randint(1 << 30) == env.task.random.randint(1 << 30)
    with pytest.raises(ValueError, match="task state"):
        other.task.load_state_dict({"random": state["random"]})


def _ball_against_left_shank(physics, gap_m: float) -> None:
    """Put the red ball (radius 0.1 m) beside the left shank's capsule (radius 0.04 m), ``gap_m`` off its surface
    (negative: into it), outward along +y at the capsule's centre: it can reach nothing else of the robot."""
    shank = physics.model.name2id("left_shank", "geom")
    centre = physics.data.geom_xpos[shank].copy()
    centre[1] += 0.04 + 0.1 + gap_m
    mid = physics.model.body_mocapid[physics.model.name2id("red_ball", "body")]
    physics.data.mocap_pos[mid] = centre
    physics.forward()


def test_a_contact_other_than_a_foot_on_the_floor_is_named_robot_geom_first():
    env = sim.load(seed=0)
    env.reset()
    p = env.physics
    assert p.stray_contact() is None  # standing: the soles on the floor, the objects resting on it
    _ball_against_left_shank(p, 0.002)  # 2 mm clear of it: no contact
    assert p.stray_contact() is None
    _ball_against_left_shank(p, -0.005)  # 5 mm into it
    assert p.stray_contact() == ("left_shank", "red_ball")
    env.reset()
    p.data.qpos[2] = 0.06  # the free torso 0.78 m lower: thighs, shanks and soles in the floor
    p.forward()
    stray = p.stray_contact()
    assert stray is not None and stray[1] == "floor" and stray[0] not in ("left_foot", "right_foot")
