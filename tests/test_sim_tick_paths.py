"""The per-tick fast paths of the quasi-static hold give the very doubles of the computations they replace."""

import mujoco
import numpy as np

from biplab.sim import body, camera, load, stance, walk_to_object


def _walked(ticks=150):
    """A 12-DOF robot some way into settling on its loaded servos, with its pose disturbed (feet on the floor)."""
    env = load(seed=1, variant="12dof")
    env.reset()
    rng = np.random.default_rng(0)
    ref = env.physics.joint_angle_array()
    for _ in range(ticks):
        env.step(ref + rng.normal(0.0, 2.0, ref.shape))
    return env.physics


def _torques_by_mj_forward(model, qpos, share):
    """``SagCompensation.torques`` as first written: a whole mj_forward at rest, then the same least-norm split."""
    d = mujoco.MjData(model)
    d.qpos[:] = qpos
    mujoco.mj_forward(model, d)
    names = body.joint_names("12dof")
    dof = np.array([model.jnt_dofadr[model.joint(n).id] for n in names])
    legs = [leg for leg in body.LEGS if share.get(leg, 0.0) > 1e-6]
    jac = []
    for leg in legs:
        jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, d, jp, jr, model.site(f"{leg}_sole").id)
        jac.append(np.vstack([jp, jr]))
    J = np.vstack(jac)
    A = J[:, :6].T
    w = np.concatenate([np.full(6, max(share[leg], 1e-3)) for leg in legs])
    F = (w[:, None] * A.T) @ np.linalg.solve(A @ (w[:, None] * A.T), d.qfrc_bias[:6])
    return d.qfrc_bias[dof] - J[:, dof].T @ F


def test_sag_torques_from_the_stages_they_need_are_mj_forwards_to_the_bit():
    physics = _walked()
    model = physics.model.ptr
    sag = stance.SagCompensation(model, "12dof")
    for share in ({"left": 0.7, "right": 0.3}, {"left": 1.0, "right": 0.0}, {"left": 0.0, "right": 1.0}):
        assert np.array_equal(sag.torques(physics.data.qpos, share),
                              _torques_by_mj_forward(model, physics.data.qpos, share))


def test_the_hand_written_cross_product_is_numpys():
    rng = np.random.default_rng(1)
    for _ in range(200):
        a, r = rng.normal(size=3), rng.normal(size=3) * 10 ** rng.uniform(-3, 3)
        assert np.array_equal(np.array(stance._neg_cross_xy(a, r)), -np.cross(a, r)[:2])


def test_foot_contacts_read_once_an_instant_are_a_fresh_physics_reads():
    physics = _walked()
    first = physics.foot_contacts()
    assert {leg for leg, _, _ in first} == {"left", "right"}  # both soles down
    first[0][1][:] = 99.0  # what a caller does to its copy stays with it
    fresh = walk_to_object.Physics.from_model(physics.model)
    mujoco.mj_copyData(fresh.data.ptr, physics.model.ptr, physics.data.ptr)
    for ours, theirs in ((physics.foot_contacts(), fresh.foot_contacts()),):
        assert [(leg, f) for leg, _, f in ours] == [(leg, f) for leg, _, f in theirs]
        assert all(np.array_equal(p, q) for (_, p, _), (_, q, _) in zip(ours, theirs))
    before = physics.foot_contacts()
    physics.step(10)  # a new instant: read again
    after = physics.foot_contacts()
    assert [f for _, _, f in after] != [f for _, _, f in before]


def test_a_kept_camera_renders_physics_renders_pixels_and_follows_a_reloaded_model():
    env = load(seed=2, variant="12dof")
    env.reset()
    physics = env.physics
    assert physics.model.ptr is physics.model.ptr  # what the kept camera's identity check relies on
    frames = []
    for _ in range(3):
        env.step(physics.joint_angle_array() + 5.0)
        image, _ = camera.render(physics, 64, 48)
        fresh = physics.render(48, 64, camera_id=camera.CAMERA_NAME, render_flag_overrides=camera.FAST_FLAGS)
        assert np.array_equal(image, fresh)
        frames.append(image)
    assert not np.array_equal(frames[0], frames[-1])  # each frame its own array, the robot moved between them
    seg, _ = camera.render(physics, 64, 48, segmentation=True)
    assert np.array_equal(seg, physics.render(48, 64, camera_id=camera.CAMERA_NAME, segmentation=True))
    physics.reload_from_xml_string(walk_to_object.get_model_and_assets("10dof")[0])
    image, _ = camera.render(physics, 64, 48)
    assert np.array_equal(image, physics.render(48, 64, camera_id=camera.CAMERA_NAME,
                                                render_flag_overrides=camera.FAST_FLAGS))
