"""The quasi-static hold's pieces against the simulator's ground truth."""

import json

import numpy as np
import pytest

from biplab.sim import body, hold_trial, load, stance


def _standing_still(seconds: float = 1.5):
    env = load(seed=0, variant="12dof")
    env.reset()
    physics = env.physics
    ref = physics.joint_angle_array()
    for _ in range(int(seconds / env.control_timestep())):
        env.step(ref)
    return physics, ref


def test_sag_torques_are_what_the_servos_of_a_robot_standing_still_exert():
    physics, ref = _standing_still()
    sag = stance.SagCompensation(physics.model.ptr, "12dof")
    share = stance.load_share(stance.contact_loads(physics))
    assert share["left"] == pytest.approx(0.5, abs=0.02)  # the start pose is symmetric
    names = body.joint_names("12dof")
    exerted = np.array([physics.data.actuator_force[physics.model.ptr.actuator(n).id] for n in names])
    predicted = sag.torques(physics.data.qpos, share)
    assert np.abs(exerted).max() > 5.0  # the knees carry the body
    np.testing.assert_allclose(predicted, exerted, atol=0.3)
    # and the offsets are the sag the servos show: reference minus measured angle
    np.testing.assert_allclose(sag.offsets_deg(physics, share), ref - physics.joint_angle_array(), atol=0.02)


def test_load_share_splits_the_measured_load_and_halves_nothing():
    assert stance.load_share({"left": 30.0, "right": 10.0}) == {"left": 0.75, "right": 0.25}
    assert stance.load_share({"left": 0.0, "right": 0.0}) == {"left": 0.5, "right": 0.5}


def test_hold_trial_prints_its_measures_and_refuses_a_bad_phase(capsys):
    assert hold_trial.main(["--steps", "1", "--seed", "100", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"steps", "seed", "falls", "zmp_inside_ratio", "sim_s", "wall_s"}
    assert out["steps"] == 1 and out["sim_s"] > 1.0
    with pytest.raises(SystemExit) as exc:
        hold_trial.main(["--phase-s", "-1"])
    assert exc.value.code == 2
