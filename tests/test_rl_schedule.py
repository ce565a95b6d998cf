"""Hierarchical joint order and the (leg, joint) schedule of one stride."""

import pytest

from biplab.rl.schedule import agent_key, stride_schedule, validate_joint_order, validate_leg_order


def test_default_schedule_is_hip_knee_ankle_right_leg_first():
    assert stride_schedule() == (
        ("right", "hip"), ("right", "knee"), ("right", "ankle"),
        ("left", "hip"), ("left", "knee"), ("left", "ankle"),
    )  # fmt: skip


def test_custom_orders():
    assert stride_schedule(["ankle", "hip"], ["left"]) == (("left", "ankle"), ("left", "hip"))
    assert validate_joint_order(["knee", "ankle", "hip"]) == ("knee", "ankle", "hip")
    assert validate_leg_order(("left", "right")) == ("left", "right")


def test_unknown_joint_is_named():
    with pytest.raises(ValueError, match="^unknown joint 'elbow' in joint_order; known: hip, knee, ankle$"):
        stride_schedule(["hip", "elbow"])


def test_repeated_joint_is_named():
    with pytest.raises(ValueError, match="^joint 'hip' repeated in joint_order"):
        validate_joint_order(["hip", "knee", "hip"])


def test_bad_legs_and_empty_orders():
    with pytest.raises(ValueError, match="^unknown leg 'middle' in leg_order; known: left, right$"):
        stride_schedule(leg_order=["middle"])
    with pytest.raises(ValueError, match="^leg 'left' repeated in leg_order"):
        validate_leg_order(["left", "left"])
    with pytest.raises(ValueError, match="^joint_order must name at least one joint$"):
        validate_joint_order([])


def test_agent_key():
    assert agent_key("right", "hip") == "right_hip"
    with pytest.raises(ValueError, match="unknown joint 'toe'"):
        agent_key("left", "toe")
