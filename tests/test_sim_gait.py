"""Leg kinematics against MuJoCo's own forward kinematics, and the pattern generator's plan."""

import math

import mujoco
import numpy as np
import pytest

import biplab.sim as sim
from biplab.sim import body, gait, kinematics


def _mujoco_ankle_rel_hip(leg, paper_deg):
    env = sim.load(seed=0)
    m, d = env.physics.model.ptr, env.physics.data.ptr
    d.qpos[:] = 0
    d.qpos[3] = 1.0
    for dof, value in zip(body.DOFS, paper_deg):
        d.qpos[m.joint(f"{leg}_{dof}").qposadr[0]] = math.radians(value)
    mujoco.mj_kinematics(m, d)
    hip = d.xanchor[m.joint(f"{leg}_hip_pitch").id]
    ankle = d.xanchor[m.joint(f"{leg}_ankle_pitch").id]
    sole = d.geom_xmat[m.geom(f"{leg}_foot").id].reshape(3, 3)
    return ankle - hip, sole


@pytest.mark.parametrize("leg", body.LEGS)
def test_ik_matches_mujoco_forward_kinematics(leg):
    rng = np.random.default_rng(3)
    for _ in range(5):
        target = np.array([[rng.uniform(-0.2, 0.2), rng.uniform(-0.05, 0.05) + (0.0 if leg == "left" else 0.0),
                            -rng.uniform(0.55, 0.72)]])
        yaw = np.array([rng.uniform(-0.3, 0.3)])
        geo = kinematics.leg_ik(target, yaw, np.zeros(1))
        paper = kinematics.to_paper(leg, geo)[0]
        rel, _ = _mujoco_ankle_rel_hip(leg, paper)
        np.testing.assert_allclose(rel, target[0], atol=1e-9)
        np.testing.assert_allclose(kinematics.leg_fk(geo)[0], target[0], atol=1e-12)


@pytest.mark.parametrize("leg", body.LEGS)
def test_ik_keeps_the_sole_parallel_to_the_pelvis(leg):
    target = np.array([[0.05, 0.0, -0.66]])
    paper = kinematics.to_paper(leg, kinematics.leg_ik(target, np.zeros(1), np.zeros(1)))[0]
    _, sole = _mujoco_ankle_rel_hip(leg, paper)
    assert sole[2, 2] == pytest.approx(1.0, abs=1e-9)  # the foot's z axis stays vertical


def test_landing_foothold_geometry():
    left, right = gait.home_feet()
    pg = gait.PatternGenerator(gait.GaitConfig(), 0.01, left, right)
    # Right foot steps 0.15 m along heading 0 from the left stance foot: x = 0.15, y = 0.065 - 0.13 = -0.065.
    land = pg.landing_for("right", 0.15, 0.0)
    assert (land.x, land.y, land.yaw) == pytest.approx((0.15, -0.065, 0.0))
    # Heading 90 deg: forward is +y, the right side is +x.
    land = pg.landing_for("right", 0.15, math.pi / 2)
    assert (land.x, land.y) == pytest.approx((0.13, 0.065 + 0.15))


def test_step_plan_runs_the_five_stages_in_order_within_the_ranges():
    left, right = gait.home_feet()
    cfg = gait.GaitConfig()
    pg = gait.PatternGenerator(cfg, 0.01, left, right)
    plan = pg.plan_step("right", pg.landing_for("right", cfg.step_length_m, 0.0))
    assert len(plan.stage) == round(cfg.step_period_s / 0.01)
    changes = plan.stage[np.r_[True, np.diff(plan.stage) != 0]]
    assert changes.tolist() == [1, 2, 3, 4, 5]
    ranges = body.joint_ranges()
    lo = np.array([ranges[n][0] for n in body.JOINTS])
    hi = np.array([ranges[n][1] for n in body.JOINTS])
    assert np.all(plan.joints_deg >= lo - 1e-6) and np.all(plan.joints_deg <= hi + 1e-6)
    # The planned ZMP sits on the stance (left) foot during single support.
    ss = plan.stage == 3
    np.testing.assert_allclose(plan.zmp_ref[ss], np.tile([left.x, left.y], (ss.sum(), 1)))


def test_gait_config_validation_names_the_field():
    with pytest.raises(ValueError, match="stride_length_m"):
        gait.GaitConfig(stride_length_m=0.0)
    with pytest.raises(ValueError, match="hip_height_m"):
        gait.GaitConfig(hip_height_m=0.9)
