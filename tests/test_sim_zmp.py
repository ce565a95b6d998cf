"""ZMP, centre of pressure and support polygon: hand-computed numbers and the simulator's static stance."""

import numpy as np
import pytest

import biplab.sim as sim
from biplab.sim import zmp


def test_centre_of_pressure_weights_points_by_force():
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    # forces 1, 1, 2 -> x = (0 + 1 + 0) / 4 = 0.25, y = (0 + 0 + 4) / 4 = 1.0
    assert zmp.centre_of_pressure(pts, [1.0, 1.0, 2.0]) == pytest.approx([0.25, 1.0])
    assert zmp.centre_of_pressure(pts, [0.0, 0.0, 0.0]) is None


def test_cart_table_zmp_eq3():
    # y_zmp = y - z/g * y'' : 0.05 - 0.8 / 9.81 * 0.5 = 0.05 - 0.0407747 = 0.0092253
    p = zmp.cart_table_zmp(np.array([0.1, 0.05, 0.8]), np.array([0.0, 0.5, 0.0]))
    assert p == pytest.approx([0.1, 0.05 - 0.8 / 9.81 * 0.5])


def test_hull_and_signed_margin():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.2, 0.9]])
    hull = zmp.convex_hull(square)
    assert len(hull) == 4
    area = 0.5 * abs(np.dot(hull[:, 0], np.roll(hull[:, 1], 1)) - np.dot(hull[:, 1], np.roll(hull[:, 0], 1)))
    assert area == pytest.approx(1.0)
    assert zmp.signed_margin([0.5, 0.5], hull) == pytest.approx(0.5)
    assert zmp.signed_margin([0.9, 0.5], hull) == pytest.approx(0.1)
    assert zmp.signed_margin([1.5, 0.5], hull) == pytest.approx(-0.5)
    assert zmp.signed_margin([2.0, 2.0], hull) == pytest.approx(-np.sqrt(2.0))
    assert zmp.signed_margin([0, 0], np.zeros((0, 2))) == float("-inf")


def test_inside_agrees_with_the_signed_margin():
    hull = zmp.convex_hull(np.array([[0, 0], [1, 0], [1, 1], [0, 1]]))
    assert zmp.inside([0.5, 0.5], hull) and zmp.inside([1.0, 0.5], hull)  # within, and on an edge (margin 0)
    assert zmp.inside([0.0, 0.0], hull)  # a vertex
    assert not zmp.inside([1.5, 0.5], hull) and not zmp.inside([0.5, -1e-9], hull)
    assert not zmp.inside([0.5, 0.5], hull[:2]) and not zmp.inside([0.5, 0.5], np.zeros((0, 2)))  # no area
    assert not zmp.inside([np.nan, 0.5], hull)
    rng = np.random.default_rng(0)
    for _ in range(2000):
        hull = zmp.convex_hull(rng.normal(0, 0.1, size=(rng.integers(1, 9), 2)))
        p = rng.normal(0, 0.1, size=2)
        assert zmp.inside(p, hull) == (len(hull) >= 3 and zmp.signed_margin(p, hull) >= 0)


def test_static_double_stance_zmp_at_the_polygon_centre():
    """Standing still with level feet: the CoP lies under the CoM, near the middle of the feet.

    Tolerance: 2 cm. The CoP equals the CoM's floor projection up to the residual sway of the compliant servos.
    """
    env = sim.load(seed=0)
    env.reset()
    p = env.physics
    # A symmetric crouch with level soles: hip 20, knee 40, ankle 10 (sole tilt = hip - knee + ankle + 10 = 0).
    left = {"hip_pitch": 20.0, "knee_pitch": 40.0, "ankle_pitch": 10.0}
    pose = np.zeros(10)
    for i, name in enumerate(sim.body.JOINTS):
        leg, dof = name.split("_", 1)
        pose[i] = sim.body.leg_sign(leg) * left.get(dof, 0.0)
    start = np.array([sim.body.start_pose()[n] for n in sim.body.JOINTS])
    for i in range(300):
        ts = env.step(start + (pose - start) * min(1.0, i / 100))
        assert not ts.last()
    cop = p.zmp()
    hull = p.support_polygon()
    centre = hull.mean(axis=0)
    com = p.center_of_mass()
    assert np.linalg.norm(cop - com[:2]) < 0.02
    assert abs(cop[1] - centre[1]) < 0.02
    assert zmp.signed_margin(cop, hull) > 0.03
