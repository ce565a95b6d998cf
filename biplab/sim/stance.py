"""What keeps the quasi-static step's body still on its feet: servo sag compensation and the stance ankle's balance.

Sag compensation (as ``gait_toeout.SagCompensation`` for the 10-DOF toe-out gait, here for any variant and from the
measured state): a position servo T = kp (u - q) holds a loaded joint only where it has sagged by T / kp, so each
joint's target gets the torque that holds the present pose against gravity on the loaded feet, divided by its
stiffness: u = q_ref + tau / kp. The torques are quasi-static: MuJoCo's bias force at rest (gravity) on the floating
base is met by the feet's wrenches at their sole sites, shared between the feet by their measured loads (a weighted
least-norm split), and each joint's torque is its bias force minus the feet's wrenches through its Jacobian column.
These are actuator targets, not joint positions.

Balance (``StanceBalance``): in single support the stance ankle's pitch and roll carry the CoM back over the point
the plan holds it at. With the sole planted, turning the ankle joint by d rotates the body above it about the joint
axis a (through its anchor p) by -d, moving the CoM c by -d a x (c - p); the two joints' columns of that map are
solved for the correction of the measured CoM error, integrated with time constant ``time_constant_s``.
"""

from __future__ import annotations

import dataclasses
import math
import weakref

import mujoco as mj
import numpy as np

from biplab.sim import body


class SagCompensation:
    """Servo-target offsets (deg, the variant's joint order) that hold the measured pose against gravity."""

    CHECKPOINT_SKIP = ("_model", "_data")  # the model and a scratch data copy: the fresh session's

    def __init__(self, model: mj.MjModel, variant: str) -> None:
        self._model = model
        names = body.joint_names(variant)
        self.kp = np.array([model.actuator_gainprm[model.actuator(n).id, 0] for n in names])
        self.dof = np.array([model.jnt_dofadr[model.joint(n).id] for n in names])
        self.sole = {leg: model.site(f"{leg}_sole").id for leg in body.LEGS}
        # A scratch data whose qvel stays zero (a fresh MjData's; nothing here writes it): the CoM velocities
        # mj_comVel would compute from it are the zeros it already holds, so mj_rne sees no velocity terms.
        self._data = mj.MjData(model)
        self._bias = np.empty(model.nv)
        self._jac = {n: np.empty((6 * n, model.nv)) for n in (1, 2)}  # each leg's translational then rotational rows
        self._w = np.empty(12)

    def torques(self, qpos: np.ndarray, share: dict) -> np.ndarray:
        """The joint torques (N m) that hold ``qpos`` at rest with the load split by ``share`` (leg -> weight;
        legs with 0 carry nothing)."""
        m, d = self._model, self._data
        d.qpos[:] = qpos
        # Only the stages the bias force and the sole Jacobians read (mj_forward's own calls, in its order):
        # positions, the CoM-frame inertias and dofs, then RNE without acceleration, which is how mj_forward fills
        # qfrc_bias. Velocities are zero (above); collisions, constraints and actuation are not needed here.
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        bias = self._bias
        mj.mj_rne(m, d, 0, bias)
        legs = [leg for leg in body.LEGS if share.get(leg, 0.0) > 1e-6]
        if not legs:
            return np.zeros(len(self.dof))
        J = self._jac[len(legs)]
        for i, leg in enumerate(legs):
            mj.mj_jacSite(m, d, J[6 * i:6 * i + 3], J[6 * i + 3:6 * i + 6], self.sole[leg])
        A = J[:, :6].T  # the floating base's rows: bias_base = A @ F
        w = self._w[:6 * len(legs)]  # weighted least norm: each leg's weight on its six rows
        for i, leg in enumerate(legs):
            w[6 * i:6 * i + 6] = max(share[leg], 1e-3)
        wa = w[:, None] * A.T
        F = wa @ np.linalg.solve(A @ wa, bias[:6])
        return bias[self.dof] - J[:, self.dof].T @ F

    def offsets_deg(self, physics, share: dict) -> np.ndarray:
        """The servo-target offsets (deg) that hold the measured pose of ``physics``."""
        return np.degrees(self.torques(physics.data.qpos, share) / self.kp)


@dataclasses.dataclass
class StanceBalance:
    """The stance ankle's pitch and roll correction (deg) that carries the CoM over the plan's resting point.

    With the sole planted, turning an ankle joint by d rotates the body above it about the joint axis a (through
    its anchor p) by -d, moving the CoM c by -d a x (c - p); the two joints' columns of that map are solved for the
    CoM's error (taken ``lead_s`` ahead along its velocity, which damps it), integrated with ``time_constant_s``
    (slow beside the loaded ankle servo's own swing, about 0.8 s)."""

    time_constant_s: float = 0.6
    lead_s: float = 0.3
    limit_deg: float = 8.0
    correction: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))  # pitch, roll (deg)

    def update(self, physics, leg: str, target_xy: np.ndarray, dt: float) -> np.ndarray:
        """Integrate this tick's correction from the measured CoM's error to ``target_xy``; return it (deg)."""
        data = physics.data.ptr
        ids = _ids(physics.model.ptr)
        com = physics.center_of_mass()
        err = np.asarray(target_xy, dtype=float) - com[:2] - self.lead_s * physics.center_of_mass_velocity()[:2]
        cols = [_neg_cross_xy(data.xaxis[jid], com - data.xanchor[jid])  # CoM motion per radian
                for jid in (ids[f"{leg}_ankle_pitch"], ids[f"{leg}_ankle_roll"])]
        (p0, p1), (r0, r1) = cols
        step = np.linalg.lstsq(np.array([[p0, r0], [p1, r1]]), err, rcond=None)[0]  # the columns side by side
        self.correction = np.clip(self.correction + np.degrees(step) * dt / self.time_constant_s,
                                  -self.limit_deg, self.limit_deg)
        return self.correction

    def fade(self, dt: float, time_constant_s: float = 0.2) -> np.ndarray:
        """Let the correction decay (after touch-down); below 0.01 deg it is zero."""
        self.correction = self.correction * np.exp(-dt / time_constant_s)
        self.correction[np.abs(self.correction) < 0.01] = 0.0
        return self.correction


_model_ids: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # model -> name -> id


def _ids(model: mj.MjModel) -> dict:
    """The ids of the ankle joints (``LEG_ankle_pitch``, ``LEG_ankle_roll``) and feet (``LEG_foot``) of ``model``,
    looked up once per model (the controllers ask every tick)."""
    ids = _model_ids.get(model)
    if ids is None:
        ids = {}
        for leg in body.LEGS:
            ids[f"{leg}_foot"] = model.body(f"{leg}_foot").id
            for dof in ("ankle_pitch", "ankle_roll"):
                if mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, f"{leg}_{dof}") >= 0:
                    ids[f"{leg}_{dof}"] = model.joint(f"{leg}_{dof}").id
        _model_ids[model] = ids
    return ids


def _neg_cross_xy(a: np.ndarray, r: np.ndarray) -> tuple[float, float]:
    """-(a x r)[:2] for 3-vectors, with np.cross's products and differences (the same doubles), on plain floats:
    numpy's per-call overhead dominates on arrays this small, and this runs every control tick."""
    (a0, a1, a2), (r0, r1, r2) = a.tolist(), r.tolist()
    return -(a1 * r2 - a2 * r1), -(a2 * r0 - a0 * r2)


@dataclasses.dataclass
class SoleLeveller:
    """The swing ankle roll's correction (deg) that keeps the lifted sole level across (so that it lands flat).

    The sole's lateral axis y has a vertical component sin(roll); turning the ankle roll joint (axis a) by d changes
    it by d (a x y)_z, which the integrator solves for, with time constant ``time_constant_s``."""

    time_constant_s: float = 0.1
    limit_deg: float = 10.0
    correction: float = 0.0

    def reset(self) -> None:
        """Start from no correction."""
        self.correction = 0.0

    def update(self, physics, leg: str, dt: float) -> float:
        """Integrate this tick's correction from the measured sole roll of ``leg``; return it (deg)."""
        data = physics.data.ptr
        ids = _ids(physics.model.ptr)
        y = data.xmat[ids[f"{leg}_foot"]].reshape(3, 3)[:, 1]
        a = data.xaxis[ids[f"{leg}_ankle_roll"]].tolist()
        rate = a[0] * float(y[1]) - a[1] * float(y[0])  # (a x y)_z, as np.cross computes it
        if abs(rate) < 0.2:
            return self.correction
        step = -math.degrees(math.asin(max(-1.0, min(1.0, y[2])))) / rate
        self.correction = max(-self.limit_deg, min(self.limit_deg, self.correction + step * dt / self.time_constant_s))
        return self.correction

    def fade(self, dt: float, time_constant_s: float = 0.2) -> float:
        """Let the correction decay (after touch-down); below 0.01 deg it is zero."""
        self.correction *= math.exp(-dt / time_constant_s)
        if abs(self.correction) < 0.01:
            self.correction = 0.0
        return self.correction


@dataclasses.dataclass
class FootForceControl:
    """Double support on position servos: each foot's height offset (m) that brings the measured difference of the
    feet's loads to the planned one (foot force difference control, as in Kajita et al.'s biped stabiliser).

    Two stiff legs on the floor form a closed chain, where a millimetre of error in leg length moves tens of
    newtons from one foot to the other: unchecked, the load jumps from foot to foot instead of following the CoM.
    The overloaded foot is raised and the other pressed down by half the offset each; the offset integrates the
    load error over the legs' vertical stiffness with time constant ``time_constant_s``."""

    time_constant_s: float = 0.1
    stiffness_n_per_m: float = 10000.0  # about a crouched leg's on these servos
    limit_m: float = 0.02
    dz: float = 0.0  # the left foot raised by dz / 2, the right lowered by dz / 2

    def update(self, loads: dict, planned_left: float, dt: float) -> float:
        """Integrate the offset from the loads (leg -> N) and the left foot's planned share; return it (m)."""
        total = loads["left"] + loads["right"]
        err = (loads["left"] - loads["right"]) - total * (2.0 * planned_left - 1.0)
        step = err / self.stiffness_n_per_m * dt / self.time_constant_s
        self.dz = max(-self.limit_m, min(self.limit_m, self.dz + step))
        return self.dz

    def fade(self, dt: float, time_constant_s: float = 0.2) -> float:
        """Let the offset decay (in single support); below 0.01 mm it is zero."""
        self.dz *= math.exp(-dt / time_constant_s)
        if abs(self.dz) < 1e-5:
            self.dz = 0.0
        return self.dz


def planned_share(com_xy: np.ndarray, sole_left: np.ndarray, sole_right: np.ndarray) -> float:
    """The left foot's share of the load with the CoM at ``com_xy``: where it lies from the right sole centre to the
    left one (0 to 1)."""
    d = np.asarray(sole_left) - np.asarray(sole_right)
    span = float(d @ d)
    if span < 1e-9:
        return 0.5
    return min(1.0, max(0.0, float((np.asarray(com_xy) - sole_right) @ d) / span))


def contact_loads(physics) -> dict:
    """Each foot's summed normal contact force with the floor (N), from the simulator's contacts."""
    return physics.foot_loads()


def load_share(loads: dict) -> dict:
    """Each foot's share of the measured vertical load (leg -> N): all on one foot when nothing is measured."""
    total = sum(max(v, 0.0) for v in loads.values())
    if total <= 1e-6:
        return {leg: 0.5 for leg in loads}
    return {leg: max(v, 0.0) / total for leg, v in loads.items()}
