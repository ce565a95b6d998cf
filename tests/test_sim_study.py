"""The 10-DOF body study: its geometry check against the model and its command line's contract."""

import json
import subprocess
import sys

import pytest

from biplab.sim import body, study


@pytest.mark.parametrize("hip", [0.065, 0.05])
def test_flat_sole_margin_is_minus_the_hip_offset_less_half_the_sole(hip):
    # Start pose, both soles flat under the hips: the CoM sits on the mid-plane, the inner edge at hip - 0.045 m.
    margin = study.flat_sole_margin(body.Design(hip_offset_m=hip))
    assert margin == pytest.approx(-(hip - body.FOOT_WIDTH / 2), abs=1e-3)


def test_every_configuration_has_a_unique_name_and_a_valid_config():
    configs = study.configurations()
    assert len({c.name for c in configs}) == len(configs) > 100
    for c in configs:
        c.walker_config(), c.design()  # raise on a bad field


def test_study_cli_runs_one_configuration_and_rejects_bad_input():
    out = subprocess.run([sys.executable, "-m", "biplab.sim.study", "--only", "12dof_reference", "--strides", "1",
                          "--seeds", "3", "--json"], capture_output=True, text=True, check=True)
    result = json.loads(out.stdout)
    assert result["configurations"] == 1 and result["seeds"] == [3]
    (row,) = result["results"]
    assert row["name"] == "12dof_reference" and row["falls"] == [0] and len(row["zmp_inside_ratio"]) == 1
    for args in (["--only", "no-such-configuration"], ["--strides", "0"]):
        bad = subprocess.run([sys.executable, "-m", "biplab.sim.study", *args], capture_output=True, text=True)
        assert bad.returncode == 2, args
        assert len(bad.stderr.strip().splitlines()) == 1, bad.stderr


def test_toe_out_swing_travel_moves_the_swing_sole_two_step_lengths():
    # The gait's double support has the front foot step_m ahead; a straight step puts the rear foot step_m ahead of
    # the other, so its sole travels 2 * step_m from lift-off to the end of the swing (landings perturbed by 5 mm).
    travel = study.toe_out_swing_travel(step_lengths=(0.10,), steps=2)
    (row,) = travel.values()
    assert row["swing_sole_travel_m"] == pytest.approx(0.20, abs=0.012)
    for leg in ("swing_leg_deg", "stance_leg_deg"):
        assert set(row[leg]) == {"hip_yaw", "hip_roll", "hip_pitch", "knee_pitch", "ankle_pitch"}
    # What the README says of the gait's own step: the stance leg's hip pitch carries the swing, the swing leg's
    # hardly moves; and it lifts off with the CoM inside the stance sole.
    assert row["swing_leg_deg"]["hip_pitch"] < 5.0 < 15.0 < row["stance_leg_deg"]["hip_pitch"]
    assert row["margin_at_lift_mm"] > 0  # the gait's own step lifts off with the CoM inside the stance sole
