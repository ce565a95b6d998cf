"""The paper's online walking controllers (Table 3), each a small law that can be switched off.

Laws (SI units, angles in radians inside this module):
- damping controller, eq. (2): u_c = u - k_d * theta_dot_hat, with theta_dot_hat the torso's measured angular rate;
- ZMP compensator, eq. (3): y_zmp = y_pelvis - (l / g) * y_pelvis''; the pelvis reference is shifted by a gain
  times the error between the planned and the measured (cart-table) ZMP;
- pelvis swing amplitude controller: the lateral sway amplitude of the next step is scaled so that the measured
  lateral ZMP swing approaches its target;
- landing orientation controller, eq. (4): u_c = u + T(s) / (C_L s + K_L), a first-order compliance of the ankle
  reference to the measured ankle torque T, integrated with the control period;
- landing timing controller: the schedule holds while the swing foot has not landed at the planned time.
"""

from __future__ import annotations

import dataclasses

GRAVITY = 9.81  # m/s^2

CONTROLLER_NAMES = ("damping", "zmp_compensator", "pelvis_swing", "landing_orientation", "landing_timing")


def damping_law(u: float, k_d: float, rate: float) -> float:
    """Eq. (2): return u - k_d * rate (rad, with k_d in s and rate in rad/s)."""
    return u - k_d * rate


def cart_table_zmp_1d(pelvis: float, pelvis_acc: float, height: float) -> float:
    """Eq. (3) on one axis: return pelvis - (height / g) * pelvis_acc (m)."""
    return pelvis - (height / GRAVITY) * pelvis_acc


def zmp_compensation(zmp_ref: float, zmp_measured: float, gain: float, limit: float) -> float:
    """Return the pelvis shift (m) that moves the ZMP toward its reference: gain * (ref - measured), clipped."""
    shift = gain * (zmp_ref - zmp_measured)
    return max(-limit, min(limit, shift))


def swing_amplitude_update(amplitude: float, measured_peak: float, target_peak: float, gain: float,
                           lo: float, hi: float) -> float:
    """Return the next step's sway amplitude: scaled by (target / measured) ** gain, kept in [lo, hi]."""
    if measured_peak <= 1e-6:
        return max(lo, min(hi, amplitude))
    new = amplitude * (target_peak / measured_peak) ** gain
    return max(lo, min(hi, new))


def landing_orientation_step(state: float, torque: float, c_l: float, k_l: float, dt: float) -> float:
    """Advance eq. (4)'s filter x = T / (C_L s + K_L) by one period: C_L x' = T - K_L x (exact for constant T).

    Returns the new compensation x (rad) for an ankle torque T (N m), damping C_L (N m s/rad) and stiffness
    K_L (N m/rad).
    """
    if c_l <= 0:
        return torque / k_l
    import math

    decay = math.exp(-k_l * dt / c_l)
    steady = torque / k_l
    return steady + (state - steady) * decay


def landing_timing_hold(planned_landed: bool, foot_in_contact: bool, held_s: float, max_hold_s: float) -> bool:
    """Return True while the schedule should wait: landing time reached, no contact yet, hold budget left."""
    return planned_landed and not foot_in_contact and held_s < max_hold_s


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    """Switches and gains of the online controllers (units in the field comments)."""

    damping: bool = True
    zmp_compensator: bool = True
    pelvis_swing: bool = True
    landing_orientation: bool = True
    landing_timing: bool = True
    damping_gain_pitch_s: float = 0.04  # k_d of eq. (2) on the stance ankle, s
    damping_gain_roll_s: float = 0.03  # k_d of eq. (2) on the stance hip roll, s
    zmp_gain: float = 0.3  # pelvis shift per metre of ZMP error
    zmp_limit_m: float = 0.02  # largest pelvis shift, m
    swing_gain: float = 0.3  # exponent of the amplitude correction per step
    landing_damping_nms: float = 30.0  # C_L, N m s/rad
    landing_stiffness_nm: float = 600.0  # K_L, N m/rad
    landing_max_hold_s: float = 0.15  # longest pause waiting for touchdown, s

    def __post_init__(self) -> None:
        for name in ("damping_gain_pitch_s", "damping_gain_roll_s", "zmp_gain", "zmp_limit_m", "swing_gain",
                     "landing_damping_nms", "landing_max_hold_s"):
            if getattr(self, name) < 0:
                raise ValueError(f"controllers.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.landing_stiffness_nm <= 0:
            raise ValueError(f"controllers.landing_stiffness_nm must be positive, got {self.landing_stiffness_nm!r}")

    @classmethod
    def only(cls, *enabled: str, **gains) -> "ControllerConfig":
        """Return a config with just the named controllers on (unknown names raise ValueError)."""
        unknown = sorted(set(enabled) - set(CONTROLLER_NAMES))
        if unknown:
            raise ValueError(f"unknown controller(s) {unknown}; known: {', '.join(CONTROLLER_NAMES)}")
        return cls(**{name: name in enabled for name in CONTROLLER_NAMES}, **gains)

    def enabled(self) -> tuple[str, ...]:
        """Return the names of the controllers that are on."""
        return tuple(name for name in CONTROLLER_NAMES if getattr(self, name))
