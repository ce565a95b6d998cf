"""The walk's fast paths agree with the slow ones they replace: cached indices, the inline step, lean plans."""

import math
import pickle

import mujoco
import numpy as np
import pytest
from dm_control.mujoco import engine
from dm_control.rl import control

import biplab.sim as sim
from biplab.sim import body, controllers, gait, kinematics, walk_to_object, walker as walker_mod, zmp


def _walking(variant, ticks=60, seed=3):
    """An environment a few steps into a walk (feet in contact, servos loaded)."""
    env = sim.load(seed=seed, variant=variant)
    env.reset()
    w = walker_mod.Walker(walker_mod.WalkerConfig(), env.control_timestep(), variant)
    w.reset(env.physics)
    w.goal = env.physics.target_position()[:2]
    for _ in range(ticks):
        env.step(w(env.physics))
    return env


def _check_indices(physics, variant):
    """Every cached index against MuJoCo's own name lookup and dm_control's named views, on a scrambled state."""
    m, idx = physics.model.ptr, physics.indices
    name2id = lambda kind, name: mujoco.mj_name2id(m, kind, name)  # noqa: E731
    assert idx.joint_names == body.joint_names(variant)
    assert idx.torso == name2id(mujoco.mjtObj.mjOBJ_BODY, "torso")
    assert idx.floor == name2id(mujoco.mjtObj.mjOBJ_GEOM, "floor")
    assert idx.foot_body == tuple(name2id(mujoco.mjtObj.mjOBJ_BODY, f"{leg}_foot") for leg in body.LEGS)
    assert idx.object_geom == {label: name2id(mujoco.mjtObj.mjOBJ_GEOM, label)
                               for label in walk_to_object.OBJECT_LABELS}
    feet = {name2id(mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot") for leg in body.LEGS}
    robot = {g for g in range(m.ngeom) if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) not in
             ("floor", *walk_to_object.OBJECT_LABELS)}
    assert idx.robot_geoms == robot and idx.non_foot_geoms == robot - feet
    rng = np.random.default_rng(0)
    data, named = physics.data, physics.named.data
    data.qpos[:] = rng.normal(size=m.nq)
    data.qvel[:] = rng.normal(size=m.nv)
    data.sensordata[:] = rng.normal(size=m.nsensordata)
    data.mocap_pos[:] = rng.normal(size=data.mocap_pos.shape)
    mujoco.mj_kinematics(m, data.ptr)
    mujoco.mj_comPos(m, data.ptr)
    names = list(body.joint_names(variant))
    np.testing.assert_array_equal(physics.joint_angle_array(), np.degrees(named.qpos[names]))
    np.testing.assert_array_equal(physics.joint_velocity_array(), np.degrees(named.qvel[names]))
    np.testing.assert_array_equal(physics.gyro(), named.sensordata["torso_gyro"])
    np.testing.assert_array_equal(physics.accelerometer(), named.sensordata["torso_accel"])
    np.testing.assert_array_equal(physics.foot_touch(), named.sensordata[[
        f"{leg}_touch_{c}" for leg in body.LEGS for c in ("toe_out", "toe_in", "heel_out", "heel_in")]])
    np.testing.assert_array_equal(physics.torso_position(), named.xpos["torso"])
    np.testing.assert_array_equal(physics.center_of_mass(), named.subtree_com["torso"])
    assert physics.torso_upright() == named.xmat["torso", "zz"]
    for label, pos in physics.object_positions().items():
        np.testing.assert_array_equal(pos, named.mocap_pos[label])
    for leg, (pos, yaw) in physics.foot_poses().items():
        np.testing.assert_array_equal(pos, named.xpos[f"{leg}_foot"])
        assert yaw == math.atan2(named.xmat[f"{leg}_foot", "yx"], named.xmat[f"{leg}_foot", "xx"])


@pytest.mark.parametrize("variant", body.VARIANTS)
def test_cached_indices_read_what_mujocos_names_read(variant):
    _check_indices(sim.load(seed=0, variant=variant).physics, variant)


def test_indices_follow_a_reloaded_model():
    physics = sim.load(seed=0, variant="12dof").physics
    physics.reload_from_xml_string(walk_to_object.get_model_and_assets("10dof")[0])  # a cache kept would be stale
    assert len(physics.joint_angle_array()) == 10
    _check_indices(physics, "10dof")
    _check_indices(pickle.loads(pickle.dumps(physics)), "10dof")  # unpickling reloads too


def test_step_is_dm_controls_step():
    env = _walking("12dof")
    p = env.physics
    m, d = p.model.ptr, p.data.ptr
    start, ours, theirs = (mujoco.MjData(m) for _ in range(3))
    mujoco.mj_copyData(start, m, d)
    for out, step in ((ours, p.step), (theirs, lambda n: engine.Physics.step(p, n))):
        mujoco.mj_copyData(d, m, start)
        step(10)
        mujoco.mj_copyData(out, m, d)
    for field in ("qpos", "qvel", "act", "sensordata", "actuator_force", "qacc_warmstart", "xpos", "time"):
        assert np.array_equal(getattr(ours, field), getattr(theirs, field)), field
    messages = []
    for step in (p.step, lambda n: engine.Physics.step(p, n)):
        mujoco.mj_copyData(d, m, start)
        d.qvel[0] = np.nan
        with pytest.raises(control.PhysicsError) as err:
            step(2)
        messages.append(str(err.value))
    assert messages[0] == messages[1] and "mjWARN_BAD" in messages[0]
    mujoco.mj_copyData(d, m, start)
    d.qvel[0] = np.nan
    with p.suppress_physics_errors():
        p.step(2)  # logged, not raised, as with dm_control's step
    mujoco.mj_copyData(d, m, start)
    scratch = p._contact_data()  # the contact forces are solved in one scratch copy, kept across steps
    p.step(10)
    assert p._contact_data() is scratch


def test_a_plan_without_jacobians_is_the_same_plan():
    pg = gait.PatternGenerator(gait.GaitConfig(), 0.01, "12dof")
    feet = gait.home_feet(hip_offset_m=pg.config.foot_half_width_m)
    steps = [("right", pg.foothold(feet["left"], "right", 0.1, 0.15))]
    full = pg.plan(feet, steps, np.array([0.03, 0.0]))
    lean = pg.plan(feet, steps, np.array([0.03, 0.0]), jacobians=False)
    assert lean.jac_forward is None and lean.jac_lateral is None and full.jac_forward.shape == full.joints_deg.shape
    for field in ("joints_deg", "stage", "zmp_ref", "com", "dcm", "pelvis", "tilt_rate", "midline"):
        assert np.array_equal(getattr(full, field), getattr(lean, field)), field
    physics = sim.load(seed=0, variant="12dof").physics
    for name in ("zmp_compensator", "pelvis_swing"):  # the laws that read the Jacobians refuse a plan without
        ctl = controllers.OnlineControllers(controllers.ControllerConfig.only(name), physics, 3.7, 0.01)
        with pytest.raises(ValueError, match="jacobians=True"):
            ctl.start(lean)
        ctl.start(full)
    w = walker_mod.Walker(walker_mod.WalkerConfig(), 0.01, "12dof")  # the default controllers read none
    w.reset(physics)
    assert w.plan.jac_forward is None


def test_rotations_are_the_right_handed_axis_rotations():
    a = np.array([0.0, math.pi / 2, -0.3])
    c, s = np.cos(a[2]), np.sin(a[2])
    np.testing.assert_allclose(kinematics.rot_z(a)[1] @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)  # x -> y
    np.testing.assert_allclose(kinematics.rot_x(a)[1] @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], atol=1e-15)  # y -> z
    np.testing.assert_allclose(kinematics.rot_y(a)[1] @ [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], atol=1e-15)  # z -> x
    np.testing.assert_array_equal(kinematics.rot_x(a)[2], [[1, 0, 0], [0, c, -s], [0, s, c]])
    assert kinematics.rot_z(a).shape == (3, 3, 3) and kinematics.rot_z(np.float64(0.2)).shape == (3, 3)
    np.testing.assert_array_equal(kinematics.rot_y(a)[0], np.eye(3))


def test_signed_margin_on_floats_is_the_array_computation():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert zmp.signed_margin([0.5, 0.25], square) == 0.25  # nearest edge y = 0
    assert zmp.signed_margin([2.0, 0.5], square) == -1.0
    assert zmp.signed_margin([0.5, 0.5], square[:2]) == -0.5  # a segment has no inside
    rng = np.random.default_rng(5)
    for _ in range(2000):
        hull = zmp.convex_hull(rng.normal(scale=0.1, size=(rng.integers(2, 9), 2)))
        if len(hull) < 2:
            continue
        p = rng.normal(scale=0.1, size=2)
        assert zmp.signed_margin(p, hull) == zmp._signed_margin_arrays(p, hull)
    with np.errstate(invalid="ignore"):
        assert math.isnan(zmp.signed_margin([math.nan, 0.0], square))  # NaN in, NaN out, as on arrays
