"""The vision-guided walk: the goal comes from the torso camera at a fixed rate, and the robot reaches it."""

import numpy as np
import pytest

from biplab.experiment.vision_goal import VisionGoal
from biplab.sim import walk


class CheckedVisionGoal(VisionGoal):
    """Records, beside each goal estimate, where the simulator really has the target (for the test only)."""

    def __init__(self):
        super().__init__(rate_hz=5.0)
        self.pairs = []

    def __call__(self, physics, walker):
        goal = super().__call__(physics, walker)
        if goal is not None:
            self.pairs.append((goal, physics.target_position()[:2]))
        return goal


def test_short_vision_guided_walk_reaches_the_target_without_falling_or_touching():
    goal = CheckedVisionGoal()
    result = walk.run(9, seed=8, goal_fn=goal)  # seed 8: the green cylinder 2.0 m away, 23 deg right
    assert result["falls"] == 0 and result["target_touches"] == 0
    assert result["targets_reached"] >= 1 and result["stop_distance_max_m"] <= 0.5
    # Rendered at 5 Hz of simulated time, not every physics step (18 steps of 0.8 s plus standing and settling).
    sim_s = goal.frames / 5.0
    assert 14.0 <= sim_s <= 25.0
    # Every goal the walker followed lay within 10 cm of the true target (the target only moves while the robot
    # stands, and the estimate is forgotten then).
    errors = [np.hypot(*(g - t)) for g, t in goal.pairs]
    assert errors and max(errors) < 0.1


def test_a_wrong_goal_estimate_is_given_up_after_standing_in_front_of_it():
    """A reached target moves on within a second; standing 3 s at a remembered goal means the estimate was wrong."""
    import biplab.sim as sim

    env = sim.load(seed=0)
    env.reset()
    p = env.physics
    for i, label in enumerate(p.object_positions()):
        p.set_object_position(label, (-6.0, 2.0 * i))  # behind the robot: no detections
    p.forward()

    class Standing:
        standing, search = True, False

    walker = Standing()
    goal = VisionGoal(rate_hz=5.0)
    goal._recent.append(np.array([2.0, 0.5]))  # an estimate of something that is not the target
    seen = []
    for t in np.arange(0.0, 4.0, 0.1):
        p.data.time = t  # the clock only: nothing moves
        seen.append(goal(p, walker))
    assert all(g is not None for g in seen[:30])  # remembered while standing up to 3 s ...
    assert seen[-1] is None and walker.search  # ... then forgotten: search again


def test_the_vision_walk_command_and_the_moved_flag():
    import json
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "biplab.experiment.vision_walk", "--strides", "1", "--seed", "2",
                          "--json"], capture_output=True, text=True, check=True)
    result = json.loads(out.stdout)
    assert result["vision_frames"] > 0 and result["strides"] == 1 and "targets_reached" in result
    moved = subprocess.run([sys.executable, "-m", "biplab.sim.walk", "--vision"], capture_output=True, text=True)
    assert moved.returncode == 2 and len(moved.stderr.strip().splitlines()) == 1
    assert "python -m biplab.experiment.vision_walk" in moved.stderr


def test_camera_roll_is_the_tilt_of_the_image_x_axis_out_of_the_floor_plane():
    import math

    from biplab.experiment.vision_goal import camera_roll_deg

    class Camera:
        rotation = None

    cam = Camera()
    # Looking along +x (camera -z), image right along -y, image up +z: upright. Rolled by r about the view axis, the
    # image's x axis gains a z component sin(r).
    for roll in (0.0, 10.0, -25.0):
        r = math.radians(roll)
        x_axis = np.array([0.0, -math.cos(r), math.sin(r)])
        back = np.array([-1.0, 0.0, 0.0])
        cam.rotation = np.column_stack([x_axis, np.cross(back, x_axis), back])
        assert camera_roll_deg(cam) == pytest.approx(abs(roll), abs=1e-9)


def test_a_rolled_frame_only_starts_the_estimate_with_a_roll_gate():
    import biplab.sim as sim

    env = sim.load(seed=100, variant="10dof")
    env.reset()
    p = env.physics

    class Walking:
        standing, search = False, False

    goal = VisionGoal(rate_hz=5.0, max_roll_deg=-1.0)  # every frame counts as rolled
    first = goal(p, Walking())
    assert first is not None and len(goal._recent) == 1  # nothing remembered: the rolled frame starts it
    p.data.time = 0.2
    goal(p, Walking())
    assert len(goal._recent) == 1  # an estimate exists: rolled frames no longer add to it
    assert set(goal.seen) >= {p.target_label()}  # the other objects' memory takes every frame


def test_on_plan_the_camera_renders_only_when_the_walker_plans_a_step():
    import biplab.sim as sim

    env = sim.load(seed=0)
    env.reset()
    p = env.physics

    class Walker:
        standing, search, plans_next = False, False, False

    walker, goal = Walker(), VisionGoal(rate_hz=5.0, on_plan=True)
    for k, plans in enumerate([True, False, False, False, True, False, True]):  # 0.1 s apart: 5 Hz would be 4
        walker.plans_next = plans
        p.data.time = 0.1 * k
        goal(p, walker)
    assert goal.frames == 3
    p.data.time = 0.05  # time went back (a reset): the next plan renders again
    walker.plans_next = True
    goal(p, walker)
    assert goal.frames == 4
