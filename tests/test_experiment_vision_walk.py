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
    result = walk.run(9, seed=8, goal_fn=goal, variant="12dof")  # seed 8: the green cylinder 2.0 m away, 23 deg right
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
    assert result["variant"] == "10dof"  # the walk commands walk the paper's body by default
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


def test_a_box_touches_the_border_when_it_reaches_any_edge_of_the_image():
    from biplab.experiment.vision_goal import touches_border

    assert not touches_border((1, 1, 319, 239), 320, 240)  # one pixel in from every edge
    for box in ((0, 50, 40, 90), (50, 0, 90, 40), (280, 50, 320, 90), (50, 200, 90, 240)):
        assert touches_border(box, 320, 240)


class _Frame:
    """Stands in for ``locate``: returns the detections it is given, one list a call."""

    def __init__(self, *frames):
        self.frames = list(frames)

    def __call__(self, rgb, cam):
        return self.frames.pop(0)


def _detection(label, xy, bbox=(100, 100, 120, 120)):
    from biplab.vision.detect import Detection

    return Detection(label, bbox, 1.0, 2.0, 0.0, (float(xy[0]), float(xy[1]), 0.1))


def _goal_on(monkeypatch, frames, **kwargs):
    """A VisionGoal whose frames are ``frames`` (lists of detections), on a real environment (its target label)."""
    import biplab.sim as sim
    from biplab.experiment import vision_goal

    env = sim.load(seed=0)
    env.reset()
    monkeypatch.setattr(vision_goal, "locate", _Frame(*frames))
    return env.physics, VisionGoal(rate_hz=5.0, **kwargs)


class _Walking:
    standing, search = False, False


def test_with_the_edge_gate_a_cut_box_only_starts_the_estimate(monkeypatch):
    import biplab.sim as sim

    label = sim.load(seed=0).physics.target_label()
    cut = (100, 200, 140, 240)  # sunk out of the frame's bottom
    frames = [[_detection(label, (3.0, 0.0), cut)], [_detection(label, (2.0, 0.0))], [_detection(label, (2.9, 0.0),
                                                                                                   cut)],
              [_detection(label, (2.2, 0.0))]]
    p, goal = _goal_on(monkeypatch, frames, edge_gate=True)
    walker = _Walking()
    assert np.allclose(goal(p, walker), (3.0, 0.0))  # no estimate yet: a cut box starts one
    p.data.time = 0.2
    assert np.allclose(goal(p, walker), (2.0, 0.0))  # the first whole box replaces it (not the median 2.5)
    p.data.time = 0.4
    assert np.allclose(goal(p, walker), (2.0, 0.0))  # an estimate exists: the cut box is left out
    assert len(goal._recent) == 1
    p.data.time = 0.61  # (the next frame is due 0.2 s after the last)
    assert np.allclose(goal(p, walker), (2.1, 0.0))  # whole boxes add: the median of 2.0 and 2.2
    # Without the gate the same cut box would have counted.
    p, plain = _goal_on(monkeypatch, [[_detection(label, (3.0, 0.0))], [_detection(label, (2.9, 0.0), cut)]])
    plain(p, walker)
    p.data.time = 0.2
    assert len(plain(p, walker)) == 2 and len(plain._recent) == 2


def test_an_object_located_at_the_targets_estimate_is_the_target_under_another_label(monkeypatch):
    import biplab.sim as sim

    label = sim.load(seed=0).physics.target_label()
    other = next(name for name in ("red_cube", "red_ball", "blue_cube") if name != label)
    far = next(name for name in ("green_cylinder", "blue_cube") if name not in (label, other))
    frames = [[_detection(label, (3.0, 1.0)), _detection(other, (-2.0, 4.0))],  # the other object where it is
              [_detection(other, (3.1, 1.1)), _detection(far, (5.0, -1.0))]]  # the target taken for it, 0.14 m off
    p, goal = _goal_on(monkeypatch, frames)
    walker = _Walking()
    goal(p, walker)
    p.data.time = 0.2
    goal(p, walker)
    assert np.allclose(goal.seen[other], (-2.0, 4.0))  # its memory kept where it really was seen
    obstacles = goal.obstacles(p, walker)
    assert len(obstacles) == 2 and not any(np.hypot(*(xy - (3.0, 1.0))) < 0.4 for xy in obstacles)
    # Remembered before there was an estimate, such a position is still not steered around.
    goal.seen[other] = np.array([3.2, 0.9])
    assert not any(np.allclose(xy, (3.2, 0.9)) for xy in goal.obstacles(p, walker))


def _scored(label, xy, score, bbox=(100, 100, 120, 120)):
    from biplab.vision.detect import Detection

    return Detection(label, bbox, score, 2.0, 0.0, (float(xy[0]), float(xy[1]), 0.1))


def test_with_relabel_a_clearer_view_of_another_object_at_the_estimate_forgets_it(monkeypatch):
    import biplab.sim as sim

    label = sim.load(seed=0).physics.target_label()
    other = next(name for name in ("red_cube", "red_ball", "blue_cube") if name != label)
    cut = (100, 200, 140, 240)  # sunk out of the frame's bottom
    frames = [[_scored(label, (6.0, 1.0), 0.2)],  # far off: a small blob taken for the target
              [_scored(other, (6.1, 1.0), 0.15)],  # no clearer a view of it: still the target under that label
              [_scored(other, (6.05, 1.1), 0.9, cut)],  # clearer, but cut by the border: still the target
              [_scored(other, (6.0, 0.9), 0.6)]]  # whole and clearer: the estimate was that object
    p, goal = _goal_on(monkeypatch, frames, relabel=True)
    walker = _Walking()
    for k, expect in enumerate([(6.0, 1.0), (6.0, 1.0), (6.0, 1.0)]):
        p.data.time = 0.21 * k
        assert np.allclose(goal(p, walker), expect) and not walker.search
        assert other not in goal.seen  # not remembered as the other object, so not steered around
    p.data.time = 0.63
    assert goal(p, walker) is None and walker.search  # forgotten: the search starts again
    assert np.allclose(goal.seen[other], (6.0, 0.9))  # remembered as what it is, and steered around now
    assert [list(xy) for xy in goal.obstacles(p, walker)] == [[6.0, 0.9]]
    # Without relabel (the vision walk's) the same frames keep the estimate.
    p, plain = _goal_on(monkeypatch, [[_scored(label, (6.0, 1.0), 0.2)], [_scored(other, (6.0, 0.9), 0.6)]])
    plain(p, walker)
    p.data.time = 0.21
    assert np.allclose(plain(p, walker), (6.0, 1.0)) and plain.obstacles(p, walker) == []


def test_with_keep_clearer_fainter_target_views_elsewhere_leave_the_estimate(monkeypatch):
    import biplab.sim as sim

    label = sim.load(seed=0).physics.target_label()
    far = [[_scored(label, (20.0, 5.0), 0.1)], [_scored(label, (20.1, 5.0), 0.12)]]  # a far blob taken for it
    frames = [[_scored(label, (3.0, 1.0), 0.8)], *far,
              [_scored(label, (3.2, 1.0), 0.3)],  # fainter but at the estimate: it adds
              [_scored(label, (9.0, 2.0), 0.9)]]  # clearer, elsewhere: it adds
    p, goal = _goal_on(monkeypatch, frames, keep_clearer=True)
    walker = _Walking()
    # (3, 1); the two far frames leave it; the median of (3, 1) and (3.2, 1); of (3, 1), (3.2, 1) and (9, 2).
    for k, expect in enumerate([(3.0, 1.0), (3.0, 1.0), (3.0, 1.0), (3.1, 1.0), (3.2, 1.0)]):
        p.data.time = 0.21 * k
        assert np.allclose(goal(p, walker), expect)
    assert len(goal._recent) == 3
    # Without it (the vision walk's) the two far frames carry the median of three there.
    p, plain = _goal_on(monkeypatch, [frames[0], *far])
    for k, expect in enumerate([(3.0, 1.0), (11.5, 3.0), (20.0, 5.0)]):
        p.data.time = 0.21 * k
        assert np.allclose(plain(p, walker), expect)
    # An untrusted (cut) estimate is not held: the next detection, wherever it is, replaces or joins it.
    cut = (100, 200, 140, 240)
    p, gated = _goal_on(monkeypatch, [[_scored(label, (3.0, 1.0), 0.8, cut)], far[0]], keep_clearer=True,
                        edge_gate=True)
    gated(p, walker)
    p.data.time = 0.21
    assert np.allclose(gated(p, walker), (20.0, 5.0))


def test_a_vision_goal_restored_without_the_newer_attributes_runs_with_those_rules_off(monkeypatch):
    import biplab.sim as sim

    label = sim.load(seed=0).physics.target_label()
    frames = [[_scored(label, (3.0, 1.0), 0.8)], [_scored(label, (20.0, 5.0), 0.1)], [_scored(label, (20.1, 5.0), 0.12)]]
    p, goal = _goal_on(monkeypatch, frames, keep_clearer=True, relabel=True)
    for name in ("relabel", "keep_clearer", "_best_score", "_provisional", "_median"):
        del goal.__dict__[name]  # what a checkpoint written before them restores (its own attributes only)
    walker = _Walking()
    for k, expect in enumerate([(3.0, 1.0), (11.5, 3.0), (20.0, 5.0)]):  # every detection adds, as before the rule
        p.data.time = 0.21 * k
        assert np.allclose(goal(p, walker), expect)
