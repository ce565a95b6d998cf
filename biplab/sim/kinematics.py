"""Closed-form leg kinematics of the 5-DOF leg (hip yaw -> hip roll -> hip pitch -> knee -> ankle pitch).

Everything is vectorised over N poses so that a whole step of references is computed in one call. Angles are
radians in the *geometric* convention shared by both legs (pitch + tilts forward: hip flexion, knee flexion tilts the
shank back, ankle + lifts the toes; roll + about +x; yaw + about +z); ``to_paper`` turns them into the MJCF/paper
convention (right-leg pitch joints negated, see body.py).
"""

from __future__ import annotations

import numpy as np

from biplab.sim import body


def _rotations(angle: np.ndarray, axis: int) -> np.ndarray:
    """Return rotation matrices (N, 3, 3) by ``angle`` about coordinate axis ``axis`` (0 x, 1 y, 2 z), right-handed.

    Filled in place: these run on every step plan, where stacking N x 9 entries cost more than the arithmetic.
    """
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(np.shape(c) + (3, 3), dtype=np.result_type(c))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]  # the plane the rotation turns: i toward j
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    out[..., j, j] = c
    return out


def rot_z(yaw: np.ndarray) -> np.ndarray:
    """Return rotation matrices (N, 3, 3) about +z."""
    return _rotations(yaw, 2)


def rot_x(roll: np.ndarray) -> np.ndarray:
    """Return rotation matrices (N, 3, 3) about +x."""
    return _rotations(roll, 0)


def rot_y(pitch: np.ndarray) -> np.ndarray:
    """Return rotation matrices (N, 3, 3) about +y (MuJoCo's sense: +z turns toward +x)."""
    return _rotations(pitch, 1)


def pelvis_rotation(roll: np.ndarray, pitch_forward: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Return the pelvis orientation Rz(yaw) Rx(roll) Ry(-pitch_forward) as (N, 3, 3)."""
    return rot_z(yaw) @ rot_x(roll) @ rot_y(-pitch_forward)


def leg_ik(ankle_in_pelvis: np.ndarray, leg_yaw: np.ndarray, foot_pitch_in_pelvis: np.ndarray,
           thigh: float = body.THIGH_LENGTH, shank: float = body.SHANK_LENGTH) -> np.ndarray:
    """Return geometric joint angles (N, 5: yaw, roll, hip, knee, ankle) placing the ankle at the given point.

    ``ankle_in_pelvis`` (N, 3) is the ankle joint relative to the hip joint in the pelvis frame, ``leg_yaw`` the foot's
    yaw relative to the pelvis and ``foot_pitch_in_pelvis`` the wanted forward tilt of the sole in the pelvis frame
    (0 keeps it parallel to the pelvis). Out-of-reach points stretch the leg straight toward them.
    """
    p = np.einsum("nji,nj->ni", rot_z(leg_yaw), ankle_in_pelvis)  # into the yawed leg frame: Rz(-yaw) p
    roll = np.arctan2(p[:, 1], -p[:, 2])
    down = np.hypot(p[:, 1], p[:, 2])
    reach = np.hypot(p[:, 0], down)
    cos_knee = (reach**2 - thigh**2 - shank**2) / (2.0 * thigh * shank)
    knee = np.arccos(np.clip(cos_knee, -1.0, 1.0))
    hip = np.arctan2(p[:, 0], down) + np.arctan2(shank * np.sin(knee), thigh + shank * np.cos(knee))
    ankle = foot_pitch_in_pelvis - hip + knee - np.radians(body.FOOT_MOUNT_DEG)
    return np.stack([leg_yaw, roll, hip, knee, ankle], axis=-1)


def leg_fk(angles: np.ndarray, thigh: float = body.THIGH_LENGTH, shank: float = body.SHANK_LENGTH) -> np.ndarray:
    """Return the ankle position (N, 3) relative to the hip in the pelvis frame for geometric angles (N, 5)."""
    yaw, roll, hip, knee = angles[:, 0], angles[:, 1], angles[:, 2], angles[:, 3]
    x = thigh * np.sin(hip) + shank * np.sin(hip - knee)
    z = -(thigh * np.cos(hip) + shank * np.cos(hip - knee))
    in_leg = np.stack([x, np.zeros_like(x), z], axis=-1)
    return np.einsum("nij,nj->ni", rot_z(yaw) @ rot_x(roll), in_leg)


# Sign from geometric to paper/MJCF convention per DOF (yaw, roll, hip, knee, ankle) for each leg.
_PAPER_SIGN = {"left": np.array([1.0, 1.0, 1.0, 1.0, 1.0]), "right": np.array([1.0, 1.0, -1.0, -1.0, -1.0])}


def to_paper(leg: str, geometric: np.ndarray) -> np.ndarray:
    """Convert geometric angles (N, 5) in radians to paper-convention degrees for ``leg``."""
    return np.degrees(geometric) * _PAPER_SIGN[leg]


def leg_ik_level_sole(leg: str, ankle_in_pelvis: np.ndarray, leg_yaw: np.ndarray, pelvis_rot: np.ndarray,
                      foot_yaw_world: np.ndarray) -> np.ndarray:
    """Return paper-convention degrees (N, 6: yaw, roll, hip, knee, ankle pitch, ankle roll) with a level sole.

    Position comes from ``leg_ik``; then the ankle pitch and roll that make the sole level with world yaw
    ``foot_yaw_world`` solve R_leg^T Rz(foot yaw) = Ry(-pitch) Rx(roll). A 10-DOF leg drops the ankle roll column
    (its sole then tilts by whatever roll remains).
    """
    geo = leg_ik(ankle_in_pelvis, leg_yaw, np.zeros(len(ankle_in_pelvis)))
    yaw, roll, hip, knee = geo[:, 0], geo[:, 1], geo[:, 2], geo[:, 3]
    r_leg = pelvis_rot @ rot_z(yaw) @ rot_x(roll)
    m = np.einsum("nji,njk->nik", r_leg, rot_z(foot_yaw_world))
    ankle_roll = np.arctan2(-m[:, 1, 2], m[:, 1, 1])
    sole_pitch = np.arctan2(-m[:, 2, 0], m[:, 0, 0])
    ankle = -sole_pitch - hip + knee - np.radians(body.FOOT_MOUNT_DEG)
    paper = to_paper(leg, np.stack([yaw, roll, hip, knee, ankle], axis=-1))
    return np.column_stack([paper, np.degrees(ankle_roll)])
