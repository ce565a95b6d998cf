"""The paper's body in one place: joint names, link sizes, ranges, sign convention, start pose and goals.

Angles here are degrees in the *paper convention* ("mirrored servos"): every left-leg joint is anatomical (hip pitch
+ = flexion, hip roll + = abduction, hip yaw + = toes to the left, knee + = flexion, ankle + = dorsiflexion) and
every right-leg joint reads the mirror-image motion with the opposite sign. So the paper's right-leg start (ankle 0,
knee -25, hip -15) and its "opposite values for the left leg" (0, +25, +15) are one symmetric crouch, and the MJCF
joint axes (``biped.xml``) make MuJoCo's joint angle equal to this convention, with no offsets.

Knee range: Table 2 gives 0..100 deg (used by default, ``knee_range="table2"``: no hyperextension); the text gives
-45..45 (``knee_range="text"``). The goals (ankle 20, knee 20, hip 15) are the left leg's; the right leg's are the
mirrored (-20, -20, -15). Both the start pose and the goals lie inside either knee range.
"""

from __future__ import annotations

import dataclasses
from types import MappingProxyType

LEGS = ("left", "right")
DOFS = ("hip_yaw", "hip_roll", "hip_pitch", "knee_pitch", "ankle_pitch")  # order along each leg, torso to foot
JOINTS = tuple(f"{leg}_{dof}" for leg in LEGS for dof in DOFS)  # the paper's 10 actuated hinges, MJCF order

# Body variants. "10dof" is the paper's body and the default. "12dof" adds an ankle roll per leg (about the sole's
# long axis): without it, on flat soles, single support starts with the ZMP off the stance sole (README, "Two bodies").
VARIANTS = ("10dof", "12dof")
ANKLE_ROLL_RANGE = (-30.0, 30.0)  # deg, our choice for the 12-DOF variant (Table 2 has no ankle roll)


def dofs(variant: str = "10dof") -> tuple[str, ...]:
    """Return one leg's DOF names, torso to foot, for a body variant."""
    check_variant(variant)
    return DOFS + (("ankle_roll",) if variant == "12dof" else ())


def joint_names(variant: str = "10dof") -> tuple[str, ...]:
    """Return the actuated joints of a body variant in MJCF order (left leg, then right)."""
    return tuple(f"{leg}_{dof}" for leg in LEGS for dof in dofs(variant))


def check_variant(variant: str) -> None:
    """Raise ValueError naming ``variant`` when it is not a known body variant."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
RL_JOINTS = ("hip", "knee", "ankle")  # the paper's learning joints, one agent per leg each
RL_DOF = MappingProxyType({"hip": "hip_pitch", "knee": "knee_pitch", "ankle": "ankle_pitch"})

# Table 1 (metres). Link widths are our choice: Table 1's "diameter" rows (370/480 mm) cannot be leg diameters.
FOOT_LENGTH, FOOT_WIDTH, FOOT_HEIGHT = 0.240, 0.090, 0.100
SHANK_LENGTH = THIGH_LENGTH = 0.380
TORSO_LENGTH, TORSO_WIDTH = 0.330, 0.150  # height (z) and width (y); depth 0.120 is our choice
HIP_OFFSET_Y = 0.065  # lateral distance of each hip joint from the torso's mid-plane
ANKLE_TO_HEEL, ANKLE_TO_TOE = 0.100, 0.140  # where the ankle sits along the foot
# Ankle zero calibration: the foot is mounted 10 deg toes-up from the shank's normal, so that the sole's forward
# tilt is hip - knee + ankle + FOOT_MOUNT_DEG (left leg, degrees) and the paper's start pose has level soles.
FOOT_MOUNT_DEG = 10.0



@dataclasses.dataclass(frozen=True)
class Design:
    """The body's choices the paper leaves open (metres, kilograms); Table 1's lengths and Table 2's ranges stay."""

    hip_offset_m: float = HIP_OFFSET_Y  # each hip joint from the mid-plane (inside Table 1's 150 mm torso width)
    torso_kg: float = 12.0  # electronics, batteries, camera
    thigh_kg: float = 2.5
    shank_kg: float = 2.0
    foot_kg: float = 1.2
    thigh_radius_m: float = 0.045
    shank_radius_m: float = 0.04
    sole_timeconst_s: float = 0.005  # the soles' contact stiffness (MuJoCo solref time constant): a rubber pad
    # The feet's mounting: each sole turned away from the mid-plane (toes out; negative: in) by this much about the
    # ankle's vertical axis, relative to the ankle pitch axis (degrees). 0 puts the sole's long axis square to the
    # ankle pitch axis, as the 12-DOF walker is tuned on; see gait_toeout for the 10-DOF body's use of it.
    foot_mount_yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        if not -45.0 <= self.foot_mount_yaw_deg <= 45.0:
            raise ValueError(f"body.foot_mount_yaw_deg must lie in [-45, 45], got {self.foot_mount_yaw_deg!r}")
        for field in dataclasses.fields(self):
            if field.name != "foot_mount_yaw_deg" and not getattr(self, field.name) > 0:
                raise ValueError(f"body.{field.name} must be positive, got {getattr(self, field.name)!r}")
        if not self.thigh_radius_m < self.hip_offset_m < TORSO_WIDTH / 2:
            raise ValueError(f"body.hip_offset_m must lie between the thigh radius and half the torso width "
                             f"({TORSO_WIDTH / 2:g} m), got {self.hip_offset_m!r}")


DESIGN = Design()

# Table 2, proposed robot, left leg (degrees). The table labels the hip rows "Torso".
_LEFT_RANGES = {
    "hip_pitch": (-15.0, 100.0),
    "hip_yaw": (-45.0, 45.0),
    "hip_roll": (0.0, 40.0),
    "ankle_pitch": (-20.0, 30.0),
}
KNEE_RANGES = MappingProxyType({"table2": (0.0, 100.0), "text": (-45.0, 45.0)})
# Joints whose right-leg reading is the negated left-leg reading of the mirror pose (all of them, by convention).


def joint_ranges(knee_range: str = "table2", variant: str = "10dof") -> dict[str, tuple[float, float]]:
    """Return the range (deg, paper convention) of every joint, mirrored for the right leg."""
    if knee_range not in KNEE_RANGES:
        raise ValueError(f"knee_range must be one of {sorted(KNEE_RANGES)}, got {knee_range!r}")
    left = dict(_LEFT_RANGES, knee_pitch=KNEE_RANGES[knee_range], ankle_roll=ANKLE_ROLL_RANGE)
    ranges = {}
    for dof, (lo, hi) in left.items():
        ranges[f"left_{dof}"] = (lo, hi)
        ranges[f"right_{dof}"] = (-hi, -lo)
    return {name: ranges[name] for name in joint_names(variant)}


def check_angles(angles: dict[str, float], what: str, knee_range: str = "table2",
                 variant: str = "10dof") -> dict[str, float]:
    """Return ``angles`` (deg by joint name) after checking each is a known joint inside its Table 2 range.

    Raises ValueError naming ``what`` and the offending joint.
    """
    ranges = joint_ranges(knee_range, variant)
    for name, value in angles.items():
        if name not in ranges:
            raise ValueError(f"{what}: unknown joint {name!r}; known: {', '.join(ranges)}")
        lo, hi = ranges[name]
        if not lo <= float(value) <= hi:
            raise ValueError(f"{what}: {name} = {value} deg is outside its range [{lo:g}, {hi:g}]")
    return {name: float(value) for name, value in angles.items()}


def mirror(left_values: dict[str, float]) -> dict[str, float]:
    """Return the right-leg reading of the mirror image of a left-leg pose given by DOF name."""
    return {dof: -value for dof, value in left_values.items()}


# The paper's start pose (right leg: ankle 0, knee -25, hip -15; left leg the opposite values) and goals.
START_POSE_LEFT = MappingProxyType({"hip_yaw": 0.0, "hip_roll": 0.0, "hip_pitch": 15.0, "knee_pitch": 25.0,
                                    "ankle_pitch": 0.0})
GOALS_LEFT = MappingProxyType({"hip": 15.0, "knee": 20.0, "ankle": 20.0})


def start_pose(variant: str = "10dof") -> dict[str, float]:
    """Return the paper's start pose for every joint of a variant (deg, paper convention; ankle roll 0)."""
    left = dict(START_POSE_LEFT, ankle_roll=0.0)
    pose = {f"left_{dof}": v for dof, v in left.items()}
    pose.update({f"right_{dof}": v for dof, v in mirror(left).items()})
    return {name: pose[name] for name in joint_names(variant)}


def goals() -> dict[tuple[str, str], float]:
    """Return the paper's goal angle per (leg, rl joint) in degrees (right leg mirrored)."""
    out = {}
    for joint, value in GOALS_LEFT.items():
        out[("left", joint)] = value
        out[("right", joint)] = -value
    return out


def leg_sign(leg: str) -> float:
    """Return +1 for the left leg and -1 for the right: the factor from anatomical to paper convention."""
    if leg not in LEGS:
        raise ValueError(f"leg must be one of {LEGS}, got {leg!r}")
    return 1.0 if leg == "left" else -1.0
