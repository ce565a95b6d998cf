"""A short scripted walk on real physics: it must not fall, must move toward the target, and the CLI's contract."""

import json
import subprocess
import sys

import numpy as np
import pytest

import biplab.sim as sim
from biplab.sim import walk, walker


def test_short_walk_toward_the_target_does_not_fall():
    result = walk.run(3, seed=4, variant="12dof")
    assert result["variant"] == "12dof" and result["falls"] == 0 and result["strides"] == 3
    assert result["distance_walked_m"] > 0.4  # 6 steps of up to 0.15 m after a ramp
    assert result["target_touches"] == 0
    assert result["zmp_inside_ratio"] > 0.9


def test_walker_closes_in_on_a_goal_and_stands():
    env = sim.load(seed=0, variant="12dof")
    env.reset()
    p = env.physics
    for label in p.object_positions():
        p.set_object_position(label, (40.0, 40.0))  # props out of the way: this checks the gait alone
    w = walker.Walker(walker.WalkerConfig(), env.control_timestep(), "12dof")
    w.reset(p)
    goal = np.array([1.2, 0.3])
    start = np.hypot(*(goal - p.torso_position()[:2]))
    for _ in range(2000):
        w.goal = goal
        ts = env.step(w(p))
        assert not ts.last(), "fell"
        if w.standing and w.steps_taken > 0:
            break
    dist = np.hypot(*(goal - p.torso_position()[:2]))
    assert w.standing and start > 1.2 and abs(dist - walker.STOP_DISTANCE_M) < 0.1


def test_walk_cli_json_keys_and_bad_input():
    out = subprocess.run([sys.executable, "-m", "biplab.sim.walk", "--strides", "1", "--seed", "2", "--json"],
                         capture_output=True, text=True, check=True)
    result = json.loads(out.stdout)
    assert result["variant"] == "10dof" and result["controllers"] == []  # the paper's body, on the toe-out gait
    for key in ("strides", "falls", "targets_reached", "stop_distance_max_m", "target_touches", "distance_walked_m",
                "zmp_inside_ratio", "mean_abs_pitch_deg", "mean_abs_roll_deg", "wall_s", "physics_steps_per_s",
                "raw_mj_steps_per_s"):
        assert key in result
    for args in (["--strides", "0"], ["--strides", "-3"], ["--variant", "12dof", "--controllers", "sideways"],
                 ["--variant", "8dof"], ["--controllers", "damping"]):  # the toe-out gait has no controllers
        bad = subprocess.run([sys.executable, "-m", "biplab.sim.walk", *args], capture_output=True, text=True)
        assert bad.returncode == 2, args
        assert len(bad.stderr.strip().splitlines()) == 1, bad.stderr


def test_controllers_are_chosen_for_the_12dof_walker_and_refused_for_the_10dof_one():
    config = walk.walker_config("damping,landing_timing", "12dof")
    assert set(config.controllers.enabled()) == {"damping", "landing_timing"}
    assert walk.walker_config(None, "10dof") is None  # the variant's default gait
    with pytest.raises(ValueError, match="^--controllers: the 10-DOF body's toe-out gait has no online controllers"):
        walk.walker_config("damping", "10dof")


def test_run_rejects_non_positive_strides():
    with pytest.raises(ValueError, match="strides"):
        walk.run(0, seed=0)


def test_searching_turns_in_place_through_a_full_circle_without_falling():
    """With no goal and ``search`` set, the walker turns in place; its preview must keep turning (a one-step preview
    plans a stop after every step, and the lateral rocking then diverged within five steps)."""
    env = sim.load(seed=0, variant="12dof")
    env.reset()
    p = env.physics
    for label in p.object_positions():
        p.set_object_position(label, (40.0, 40.0))
    w = walker.Walker(walker.WalkerConfig(), env.control_timestep(), "12dof")
    w.reset(p)
    w.search = True
    turned, last_yaw = 0.0, p.torso_yaw()
    while w.steps_taken < 36:
        ts = env.step(w(p))
        assert not ts.last(), f"fell after {w.steps_taken} steps"
        yaw = p.torso_yaw()
        turned += np.arctan2(np.sin(yaw - last_yaw), np.cos(yaw - last_yaw))
        last_yaw = yaw
    assert np.degrees(turned) > 300  # 36 steps of up to 15 deg of foot yaw (about 9 deg of torso yaw each)
    assert np.hypot(*p.torso_position()[:2]) < 0.3  # in place
