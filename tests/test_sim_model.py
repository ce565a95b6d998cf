"""The biped model and task: structure, conformance to dm_env, determinism, accessors."""

import math

import numpy as np
import pytest
from absl.testing import absltest  # noqa: F401  (dm_env's mixin is unittest-based)
from dm_env import test_utils

import biplab.sim as sim
from biplab.sim import body, camera, walk_to_object


@pytest.fixture(scope="module")
def env():
    return sim.load(seed=7)


def test_ten_hinges_free_root_and_table2_ranges(env):
    m = env.physics.model
    names = [m.id2name(i, "joint") for i in range(m.njnt)]
    assert names[0] == "root" and m.jnt_type[0] == 0  # mjJNT_FREE
    assert tuple(names[1:]) == body.JOINTS and len(body.JOINTS) == 10
    assert all(m.jnt_type[i] == 3 for i in range(1, m.njnt))  # mjJNT_HINGE
    ranges = body.joint_ranges()
    for i, name in enumerate(body.JOINTS, start=1):
        np.testing.assert_allclose(np.degrees(m.jnt_range[i]), ranges[name], atol=1e-9)
    assert ranges["left_hip_pitch"] == (-15.0, 100.0) and ranges["right_hip_pitch"] == (-100.0, 15.0)
    assert ranges["left_knee_pitch"] == (0.0, 100.0)
    assert body.joint_ranges("text")["left_knee_pitch"] == (-45.0, 45.0)
    assert m.neq == 0 and m.nu == 10  # no welds or equality constraints; one servo per hinge


def test_table1_sizes_in_the_model(env):
    m = env.physics.model
    foot = m.geom_size[m.name2id("left_foot", "geom")] * 2
    np.testing.assert_allclose(foot, [0.240, 0.090, 0.100])
    torso = m.geom_size[m.name2id("torso", "geom")] * 2
    assert torso[1] == pytest.approx(0.150) and torso[2] == pytest.approx(0.330)
    knee = m.body_pos[m.name2id("left_shank", "body")]
    ankle = m.body_pos[m.name2id("left_foot", "body")]
    assert -knee[2] == pytest.approx(0.380) and -ankle[2] == pytest.approx(0.380)
    assert m.opt.gravity[2] == pytest.approx(-9.81)


def test_camera_is_fixed_in_the_torso(env):
    m = env.physics.model
    cam = m.name2id("torso_camera", "camera")
    assert m.cam_bodyid[cam] == m.name2id("torso", "body")


def test_start_pose_and_goals_are_inside_the_ranges():
    ranges = body.joint_ranges()
    pose = body.start_pose()
    assert pose["right_ankle_pitch"] == 0 and pose["right_knee_pitch"] == -25 and pose["right_hip_pitch"] == -15
    assert pose["left_knee_pitch"] == 25 and pose["left_hip_pitch"] == 15
    for name, value in pose.items():
        lo, hi = ranges[name]
        assert lo <= value <= hi, name
    for (leg, joint), value in body.goals().items():
        lo, hi = ranges[f"{leg}_{body.RL_DOF[joint]}"]
        assert lo <= value <= hi, (leg, joint)


def test_reset_puts_the_start_pose_with_flat_feet_on_the_floor(env):
    env.reset()
    p = env.physics
    angles = p.joint_angles()
    for name, value in body.start_pose().items():
        assert angles[name] == pytest.approx(value, abs=1e-9)
    for geom in walk_to_object.FOOT_GEOMS:
        assert walk_to_object._lowest_point(p, geom) == pytest.approx(1e-4, abs=1e-6)
        rot = p.data.geom_xmat[p.model.name2id(geom, "geom")].reshape(3, 3)
        assert rot[2, 2] == pytest.approx(1.0, abs=1e-9)  # sole level


def test_objects_placed_by_seed_and_target_in_front():
    a, b, c = (sim.load(seed=s) for s in (11, 11, 12))
    for e in (a, b, c):
        e.reset()
    pa, pb, pc = (e.physics.object_positions() for e in (a, b, c))
    assert all(np.array_equal(pa[k], pb[k]) for k in pa)
    assert any(not np.array_equal(pa[k], pc[k]) for k in pa)
    phys = a.physics
    target = phys.object_positions()[phys.target_label()]
    assert 2.0 <= math.hypot(*target[:2]) <= 4.0
    assert abs(math.degrees(math.atan2(target[1], target[0]))) <= 45.0
    assert phys.target_label() in walk_to_object.OBJECT_LABELS


def test_unknown_task_and_option_names():
    with pytest.raises(ValueError, match="walk_to_object"):
        sim.load("run_away")
    with pytest.raises(ValueError, match="knee_rang"):
        sim.load(knee_rang="text")
    with pytest.raises(ValueError, match="knee_range"):
        sim.load(knee_range="sideways")


def test_same_seed_same_trajectory():
    def rollout(seed):
        e = sim.load(seed=seed)
        e.reset()
        rng = np.random.default_rng(0)
        spec = e.action_spec()
        out = []
        for _ in range(30):
            a = np.array([body.start_pose()[n] for n in body.JOINTS]) + rng.normal(0, 2, spec.shape)
            ts = e.step(np.clip(a, spec.minimum, spec.maximum))
            out.append(ts.observation["joint_angles_deg"].copy())
        return np.array(out), e.physics.data.qpos.copy()

    (a, qa), (b, qb) = rollout(5), rollout(5)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(qa, qb)


def test_camera_render_and_model(env):
    env.reset()
    img, cam = camera.render(env.physics, width=64, height=48)
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8
    assert (cam.width, cam.height) == (64, 48)
    # The camera sits in the torso, looking forward: a point 3 m ahead at camera height projects near centre.
    ahead = cam.position + cam.rotation @ np.array([0.0, 0.0, -3.0])
    u, v, depth = cam.project(ahead)[0]
    assert (u, v, depth) == pytest.approx((cam.cx, cam.cy, 3.0), abs=1e-6)
    with pytest.raises(ValueError, match="width"):
        camera.render(env.physics, width=8, height=48)


class WalkToObjectConformance(test_utils.EnvironmentTestMixin, absltest.TestCase):
    """dm_env's own conformance test."""

    def make_object_under_test(self):
        return sim.load(seed=0)


def test_twelve_dof_variant_adds_only_ankle_rolls():
    env = sim.load(seed=0, variant="12dof")
    env.reset()
    names = env.physics.joint_names()
    assert names == body.joint_names("12dof") and len(names) == 12
    assert set(names) - set(body.JOINTS) == {"left_ankle_roll", "right_ankle_roll"}
    assert env.action_spec().shape == (12,)
    with pytest.raises(ValueError, match="variant"):
        sim.load(variant="8dof")


class WalkToObject12Conformance(test_utils.EnvironmentTestMixin, absltest.TestCase):
    """dm_env's own conformance test on the 12-DOF variant."""

    def make_object_under_test(self):
        return sim.load(seed=0, variant="12dof")


def test_start_pose_option_is_checked_against_the_ranges():
    env = sim.load(seed=0, start_pose={"left_knee_pitch": 30.0, "right_knee_pitch": -30.0})
    env.reset()
    assert env.physics.joint_angles()["left_knee_pitch"] == pytest.approx(30.0)
    with pytest.raises(ValueError, match="start_pose: left_knee_pitch = -25"):
        sim.load(start_pose={"left_knee_pitch": -25.0})  # Table 2 knee is 0..100 on the left leg
    with pytest.raises(ValueError, match="start_pose: unknown joint 'left_elbow'"):
        sim.load(start_pose={"left_elbow": 3.0})
    sim.load(start_pose={"left_knee_pitch": -25.0}, knee_range="text")  # the text's -45..45 admits it


@pytest.mark.parametrize("variant", body.VARIANTS)
def test_joint_angle_sensors_read_the_joint_angles(variant):
    env = sim.load(seed=1, variant=variant)
    env.reset()
    p = env.physics
    sensed = np.degrees([p.named.data.sensordata[f"{name}_angle"][0] for name in p.joint_names()])
    np.testing.assert_allclose(sensed, p.joint_angle_array(), atol=1e-9)
    assert p.gyro().shape == (3,) and p.accelerometer().shape == (3,) and p.foot_touch().shape == (8,)


@pytest.mark.parametrize("variant", body.VARIANTS)
def test_variant_joints_servos_and_sensors_come_from_the_model_in_joint_order(variant):
    m = walk_to_object.build_spec(variant).compile()  # MuJoCo's model-editing API builds each variant
    hinges = [m.joint(i).name for i in range(m.njnt) if m.jnt_type[i] == 3]
    assert tuple(hinges) == body.joint_names(variant)
    servos = [m.actuator(i).name for i in range(m.nu)]
    assert tuple(servos) == body.joint_names(variant)  # the action is laid out by joint
    assert [m.joint(int(m.actuator_trnid[i, 0])).name for i in range(m.nu)] == servos
    for leg in body.LEGS:
        pitch, roll = m.actuator(f"{leg}_ankle_pitch").id, f"{leg}_ankle_roll"
        if variant == "12dof":  # the ankle roll servo copies its pitch twin: kp 800, kv 16, +-100 N m
            r = m.actuator(roll).id
            assert m.actuator_gainprm[r, 0] == m.actuator_gainprm[pitch, 0] == 800.0
            assert m.actuator_biasprm[r, 2] == -16.0 and tuple(m.actuator_forcerange[r]) == (-100.0, 100.0)
            np.testing.assert_allclose(np.degrees(m.jnt_range[m.joint(roll).id]), body.ANKLE_ROLL_RANGE)
            assert m.sensor(f"{roll}_angle").id >= 0
        else:
            assert roll not in hinges


def test_body_design_sets_hip_spacing_masses_and_soles_in_the_model():
    design = body.Design(hip_offset_m=0.05, torso_kg=18.0, thigh_kg=1.6, shank_kg=1.2, foot_kg=0.7,
                         thigh_radius_m=0.04, shank_radius_m=0.035, sole_timeconst_s=0.02)
    env = sim.load(seed=0, design=design)
    env.reset()
    p = env.physics
    m = p.model
    assert p.hip_offset() == pytest.approx(0.05)
    assert m.body_pos[m.name2id("right_thigh", "body"), 1] == pytest.approx(-0.05)
    robot = [i for i in range(m.nbody) if m.body_rootid[i] == m.name2id("torso", "body")]
    # torso box 18 + pelvis plate 0.01 + two legs of 1.6 + 1.2 + 0.7
    assert sum(m.body_mass[i] for i in robot) == pytest.approx(18.01 + 2 * 3.5)
    assert m.geom_size[m.name2id("left_thigh", "geom"), 0] == pytest.approx(0.04)
    assert m.geom_solref[m.name2id("left_foot", "geom"), 0] == pytest.approx(0.02)
    # The default design is the body the 12-DOF walker is tuned on.
    assert sim.load(seed=0).physics.hip_offset() == pytest.approx(body.HIP_OFFSET_Y)


def test_the_physics_timestep_option_sets_the_model_step_and_refuses_a_bad_one():
    env = sim.load(seed=0, timestep_s=0.002)
    assert env.physics.model.opt.timestep == 0.002 and sim.load(seed=0).physics.model.opt.timestep == 0.001
    assert env.control_timestep() == pytest.approx(walk_to_object.CONTROL_TIMESTEP)
    with pytest.raises(ValueError, match="divide the 10 ms control tick"):
        sim.load(seed=0, timestep_s=0.0015)
    with pytest.raises(ValueError, match="half the soles' contact time constant"):
        sim.load(seed=0, timestep_s=0.005)
    # a softer sole (time constant 20 ms) takes a 5 ms step
    assert sim.load(seed=0, timestep_s=0.005, design=body.Design(sole_timeconst_s=0.02)).physics.timestep() == 0.005


def test_body_design_rejects_bad_choices_naming_the_field():
    with pytest.raises(ValueError, match="hip_offset_m"):
        body.Design(hip_offset_m=0.08)  # outside the 150 mm torso
    with pytest.raises(ValueError, match="torso_kg"):
        body.Design(torso_kg=0.0)
    with pytest.raises(ValueError, match="unknown option"):
        sim.load(seed=0, designs=body.Design())
