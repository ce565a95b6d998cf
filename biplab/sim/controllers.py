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
import math

import numpy as np

GRAVITY = 9.81  # m/s^2

CONTROLLER_NAMES = ("damping", "zmp_compensator", "pelvis_swing", "landing_orientation", "landing_timing",
                    "lateral_dcm", "foot_placement")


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
    decay = math.exp(-k_l * dt / c_l)
    steady = torque / k_l
    return steady + (state - steady) * decay


def lateral_dcm_error(com: tuple[float, float], velocity: tuple[float, float], dcm_ref: tuple[float, float],
                      yaw: float, omega: float) -> float:
    """Return the measured DCM (com + velocity / omega) minus its reference, along the heading's left (m)."""
    ex = com[0] + velocity[0] / omega - dcm_ref[0]
    ey = com[1] + velocity[1] / omega - dcm_ref[1]
    return -ex * math.sin(yaw) + ey * math.cos(yaw)


def landing_timing_hold(planned_landed: bool, foot_in_contact: bool, held_s: float, max_hold_s: float) -> bool:
    """Return True while the schedule should wait: landing time reached, no contact yet, hold budget left."""
    return planned_landed and not foot_in_contact and held_s < max_hold_s


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    """Switches and gains of the online controllers (units in the comments; signs checked in simulation)."""

    damping: bool = True
    zmp_compensator: bool = False
    pelvis_swing: bool = False
    landing_orientation: bool = True
    landing_timing: bool = True
    lateral_dcm: bool = False
    foot_placement: bool = False
    damping_roll_s: float = -0.05  # k_d of eq. (2): lateral ankle (10-DOF: stance hip) roll per tilt-rate error, s
    damping_pitch_s: float = 0.0  # k_d of eq. (2): stance ankle pitch per forward pitch rate, s
    zmp_gain: float = 1.0  # pelvis shift rate per metre of DCM error (eq. 3's ZMP through xi = c + c'/omega), 1/s
    zmp_leak_per_s: float = 2.0  # decay of the accumulated pelvis shift, 1/s
    zmp_limit_m: float = 0.03  # largest pelvis shift, m
    swing_gain: float = 0.3  # exponent of the per-step amplitude correction
    swing_limits: tuple[float, float] = (0.7, 1.3)  # bounds of the lateral amplitude scale
    landing_damping_nms: float = 10.0  # C_L of eq. (4), N m s/rad
    landing_stiffness_nm: float = 300.0  # K_L of eq. (4), N m/rad
    landing_window_s: float = 0.2  # eq. (4) acts this long after touch-down, s
    landing_max_hold_s: float = 0.1  # longest pause waiting for touch-down, s
    touch_threshold_n: float = 15.0  # sole load that counts as contact, N
    lateral_dcm_deg_per_m: float = -200.0  # stance roll (10-DOF: hip roll) per metre of lateral DCM error, deg/m
    foot_placement_deg_per_m: float = 100.0  # swing hip roll per metre of lateral DCM error, deg/m

    def __post_init__(self) -> None:
        for name in ("zmp_gain", "zmp_leak_per_s", "zmp_limit_m", "swing_gain", "landing_damping_nms",
                     "landing_window_s", "landing_max_hold_s", "touch_threshold_n"):
            if getattr(self, name) < 0:
                raise ValueError(f"controllers.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.landing_stiffness_nm <= 0:
            raise ValueError(f"controllers.landing_stiffness_nm must be positive, got {self.landing_stiffness_nm!r}")
        lo, hi = self.swing_limits
        if not 0 < lo <= 1 <= hi:
            raise ValueError(f"controllers.swing_limits must satisfy 0 < low <= 1 <= high, got {self.swing_limits!r}")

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

    @property
    def needs_jacobians(self) -> bool:
        """True when a law on reads the plan's pelvis-shift Jacobians (``gait.PatternGenerator.plan(jacobians=)``)."""
        return self.zmp_compensator or self.pelvis_swing


class OnlineControllers:
    """Applies the enabled laws to a step plan, tick by tick, from the robot's sensors.

    Reads raw MuJoCo arrays through precomputed indices (torso orientation, gyro, sole load cells, CoM, actuator
    torques) so that a tick costs a few tens of microseconds.
    """

    def __init__(self, config: ControllerConfig, physics, omega: float, control_dt: float) -> None:
        self.config = config
        self.omega = omega
        self.dt = control_dt
        m = physics.model
        names = physics.joint_names()
        index = {name: i for i, name in enumerate(names)}
        has_roll = "left_ankle_roll" in index
        self._pitch = {leg: index[f"{leg}_ankle_pitch"] for leg in ("left", "right")}
        self._roll = {leg: index[f"{leg}_ankle_roll" if has_roll else f"{leg}_hip_roll"] for leg in ("left", "right")}
        self._hip_roll = {leg: index[f"{leg}_hip_roll"] for leg in ("left", "right")}
        self._sign = {"left": 1.0, "right": -1.0}  # paper sign of pitch joints
        self._torso = m.name2id("torso", "body")
        self._gyro = int(m.sensor_adr[m.name2id("torso_gyro", "sensor")])
        self._touch = {leg: [int(m.sensor_adr[m.name2id(f"{leg}_touch_{c}", "sensor")])
                             for c in ("toe_out", "toe_in", "heel_out", "heel_in")] for leg in ("left", "right")}
        self._actuator = [m.name2id(name, "actuator") for name in names]  # by joint column
        self.swing_scale = 1.0
        self._shift = [0.0, 0.0]
        self._prev_com = None
        self.plan = None
        self.holds = 0  # ticks the landing timing controller paused the schedule
        self.waits = 0  # ticks the schedule waited at touch-down for ``step(wait=...)``

    def sole_load(self, data, leg: str) -> float:
        """Return the summed load-cell force under one foot (N)."""
        sd, adr = data.sensordata, self._touch[leg]
        return sd[adr[0]] + sd[adr[1]] + sd[adr[2]] + sd[adr[3]]

    def start(self, plan) -> None:
        """Begin a new step plan."""
        if self.config.needs_jacobians and plan.jac_forward is None:
            raise ValueError("the ZMP compensator and the pelvis swing controller need a plan with jacobians=True")
        self.plan = plan
        self.tick_index = 0
        self.played = -1  # the plan tick the last step() returned
        self._held = 0
        self._touched = plan.swing_leg is None
        self._since_touch = -1
        self._landing = [0.0, 0.0]
        self._lateral_peak = 0.0

    @property
    def touched(self) -> bool:
        """Whether this step's swing foot has touched down (always, for a stand)."""
        return self._touched

    @property
    def done(self) -> bool:
        """True when the plan has been played to its end."""
        return self.tick_index >= self.plan.n

    def _damp(self, ref: np.ndarray, data, stance: str | None, planned_tilt_rate: float) -> None:
        """Eq. (2) on the supporting ankles, u_c = u - k_d * rate, from the torso gyro (into ``ref``)."""
        cfg, gyro = self.config, data.sensordata
        tilt_rate_error = -gyro[self._gyro] - planned_tilt_rate
        pitch_rate = gyro[self._gyro + 1]
        for leg in (("left", "right") if stance is None else (stance,)):
            ref[self._roll[leg]] = damping_law(ref[self._roll[leg]], -math.degrees(cfg.damping_roll_s),
                                               tilt_rate_error)
            ref[self._pitch[leg]] = damping_law(ref[self._pitch[leg]],
                                                self._sign[leg] * math.degrees(cfg.damping_pitch_s), pitch_rate)

    def _comply(self, ref: np.ndarray, data, swing: str) -> None:
        """The landing-orientation controller after touch-down: the swing ankle yields to its measured torques
        (into ``ref``)."""
        cfg, torque = self.config, data.actuator_force
        for i, joint in enumerate((self._pitch[swing], self._roll[swing])):
            tau = -torque[self._actuator[joint]]
            self._landing[i] = landing_orientation_step(self._landing[i], tau, cfg.landing_damping_nms,
                                                        cfg.landing_stiffness_nm, self.dt)
            ref[joint] += math.degrees(self._landing[i])
        self._since_touch += 1

    def _wait(self, plan, k: int, wait) -> bool | None:
        """Ask ``wait`` at the plan's hold tick: True holds the schedule there (counted in ``waits``); False at a
        quasi-static step's ``plan.hold`` skips to ``plan.resume``; None (not asked, or nothing to do) goes on."""
        hold = plan.land if plan.hold is None else plan.hold
        owner = wait() if k == hold and wait is not None else None
        if owner:  # the schedule waits for the swing leg's movers (at touch-down, or a quasi-static hold)
            self.waits += 1
            return True
        if owner is False and plan.resume is not None:  # they moved it: on to the lowering
            self.tick_index = plan.resume
            return False
        return None

    def step(self, physics, wait=None) -> np.ndarray:
        """Return the joint references (deg) for this tick and advance the schedule.

        ``wait`` (optional, no arguments): while it returns True at the plan's hold tick (its planned touch-down, or
        ``plan.hold`` of a quasi-static step) the schedule holds there (the landing timing controller waiting for
        whoever moves the swing leg, e.g. the joint agents); False at ``plan.hold`` skips to ``plan.resume``.
        """
        cfg, plan, data = self.config, self.plan, physics.data
        k = self.played = self.tick_index
        swing, stance = plan.swing_leg, plan.stance_leg
        com = data.subtree_com[self._torso]
        if self._prev_com is None:
            self._prev_com = (com[0], com[1])
        vx, vy = (com[0] - self._prev_com[0]) / self.dt, (com[1] - self._prev_com[1]) / self.dt
        self._prev_com = (com[0], com[1])
        yaw = plan.pelvis[k, 2]
        c, s = math.cos(yaw), math.sin(yaw)

        ref = plan.joints_deg[k].copy()
        if cfg.pelvis_swing and swing is not None:  # scale this step's lateral swing; measure the CoM's
            ref += plan.jac_lateral[k] * (self.swing_scale - 1.0) * plan.pelvis_lateral[k]
            measured = -(com[0] - plan.midline[k, 0]) * s + (com[1] - plan.midline[k, 1]) * c
            self._lateral_peak = max(self._lateral_peak, abs(measured))
        if cfg.zmp_compensator:  # eq. (3) through the DCM xi = c + c'/omega: shift the pelvis against its error
            ex = com[0] + vx / self.omega - plan.dcm[k, 0]
            ey = com[1] + vy / self.omega - plan.dcm[k, 1]
            keep = 1.0 - cfg.zmp_leak_per_s * self.dt
            fwd, lat = ex * c + ey * s, -ex * s + ey * c
            lim = cfg.zmp_limit_m
            # A DCM ahead of its reference needs the ZMP further ahead: pull the pelvis back (and vice versa).
            self._shift[0] = max(-lim, min(lim, keep * self._shift[0] - cfg.zmp_gain * fwd * self.dt))
            self._shift[1] = max(-lim, min(lim, keep * self._shift[1] - cfg.zmp_gain * lat * self.dt))
            ref += plan.jac_forward[k] * self._shift[0] + plan.jac_lateral[k] * self._shift[1]
        if (cfg.lateral_dcm or cfg.foot_placement) and swing is not None and plan.stage[k] >= 3:
            # Lateral DCM error (measured minus planned, toward the heading's left): the stance roll moves the
            # centre of pressure across the sole (hip strategy), the swing hip roll moves the foothold (capture point)
            lat = lateral_dcm_error((com[0], com[1]), (vx, vy), (plan.dcm[k, 0], plan.dcm[k, 1]), yaw, self.omega)
            if cfg.lateral_dcm:
                ref[self._roll[stance]] += cfg.lateral_dcm_deg_per_m * lat
            if cfg.foot_placement and k < plan.land:
                ref[self._hip_roll[swing]] += cfg.foot_placement_deg_per_m * lat
        if cfg.damping:
            self._damp(ref, data, stance, plan.tilt_rate[k])
        if swing is not None:
            load = self.sole_load(data, swing)
            if not self._touched and k > (plan.lift + plan.land) // 2 and load > cfg.touch_threshold_n:
                self._touched, self._since_touch = True, 0
            if cfg.landing_orientation and 0 <= self._since_touch < cfg.landing_window_s / self.dt:
                self._comply(ref, data, swing)
            waiting = self._wait(plan, k, wait)
            if waiting is not None:
                return ref
            if (cfg.landing_timing and k == plan.land and
                    landing_timing_hold(True, self._touched, self._held * self.dt, cfg.landing_max_hold_s)):
                self._held += 1
                self.holds += 1
                return ref  # the schedule waits for touch-down
            if k == plan.n - 1 and cfg.pelvis_swing:
                planned = float(np.max(np.abs(plan.com_lateral)))
                self.swing_scale = swing_amplitude_update(self.swing_scale, self._lateral_peak, planned,
                                                          cfg.swing_gain, *cfg.swing_limits)
        self.tick_index = k + 1
        return ref

