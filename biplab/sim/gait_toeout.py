"""A quasi-static toe-out gait for the paper's 10-DOF body (no ankle roll), with model-based servo sag compensation.

Why toe-out (docs/notes/10dof-lateral-balance): a flat sole holds its leg's pitch axes horizontal, so with parallel
feet and Table 2's abduction-only hip rolls both flat soles force a level pelvis and the CoM cannot leave the
mid-plane. With the feet toed out (hip yaw) the two legs' pitch axes are no longer parallel, the pelvis may roll
when it leans back, and in double support the CoM can be carried over the front sole before the rear foot lifts.

The gait is planned as whole-body poses (``WholeBodyIK``: damped least squares on a kinematic copy of the model,
feet flat at their footholds, the CoM where the phase wants it, the pelvis leaned back) played through the servos.
Each pose's servo targets add the joint torque that holds it against gravity divided by the servo stiffness
(``SagCompensation``, from the model's bias forces and the feet's Jacobians): the servos are compliant (eq. 1), and
without this the stance leg sags by more than the CoM's margin when the load moves onto it. This writes actuator
targets only; nothing writes joint positions.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco as mj
import numpy as np

from biplab.sim import body, steering

SOLE_SITES = {leg: f"{leg}_sole" for leg in body.LEGS}


def rot_z(yaw: float) -> np.ndarray:
    """Return the rotation matrix about +z by ``yaw`` (rad)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(angle: float) -> np.ndarray:
    """Return the rotation matrix about +y by ``angle`` (rad; + turns +z toward +x)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def orientation_error(current: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Return the rotation vector (world frame, rad) that takes ``current`` to ``target`` (3x3 matrices)."""
    return _rotation_error(np.ascontiguousarray(current).ravel(), _quat(target))


def _quat(rot: np.ndarray) -> np.ndarray:
    """Return the unit quaternion of a rotation matrix."""
    quat = np.zeros(4)
    mj.mju_mat2Quat(quat, np.ascontiguousarray(rot).ravel())
    return quat


def _rotation_error(current: np.ndarray, target_quat: np.ndarray) -> np.ndarray:
    """``orientation_error`` with the target as a quaternion and ``current`` as MuJoCo's flat (9,) matrix."""
    quat_c, err = np.zeros(4), np.zeros(3)
    mj.mju_mat2Quat(quat_c, current)
    mj.mju_subQuat(err, target_quat, quat_c)  # in the current frame
    return current.reshape(3, 3) @ err


class WholeBodyIK:
    """Whole-body inverse kinematics on a kinematic copy of the model (its own ``MjData``; the physics is untouched).

    Tasks, by weight: each *planted* foot's sole site at its foothold, sole flat with the foothold's yaw; the swing
    foot's sole where planned; the CoM's floor projection; the pelvis height; the pelvis's yaw and forward pitch
    (its roll stays free: that is what carries the CoM sideways); a weak pull toward a nominal posture. Joint
    ranges are kept with a small margin by an active set (a joint at its bound is frozen for that iteration).
    """

    def __init__(self, model: mj.MjModel, margin_deg: float = 0.5) -> None:
        self.m = model
        self.d = mj.MjData(model)
        self.nv = model.nv
        self.hinges = [j for j in range(model.njnt) if model.jnt_type[j] == mj.mjtJoint.mjJNT_HINGE]
        self.qadr = np.array([model.jnt_qposadr[j] for j in self.hinges])
        self.vadr = np.array([model.jnt_dofadr[j] for j in self.hinges])
        margin = math.radians(margin_deg)
        self.lo = model.jnt_range[self.hinges, 0] + margin
        self.hi = model.jnt_range[self.hinges, 1] - margin
        self.sole = {leg: model.site(SOLE_SITES[leg]).id for leg in body.LEGS}
        self.torso = model.body("torso").id
        self._jp, self._jr = np.zeros((3, self.nv)), np.zeros((3, self.nv))
        self._reg = {}  # k -> the KKT system's constraint-block diagonal

    def set(self, qpos: np.ndarray) -> None:
        """Pose the kinematic copy."""
        self.d.qpos[:] = qpos
        mj.mj_kinematics(self.m, self.d)
        mj.mj_comPos(self.m, self.d)

    def com(self) -> np.ndarray:
        """Return the CoM of the posed copy."""
        return self.d.subtree_com[self.torso].copy()

    def sole_pose(self, leg: str) -> tuple[np.ndarray, np.ndarray]:
        """Return the sole centre (bottom face) and its rotation matrix in the posed copy."""
        sid = self.sole[leg]
        return self.d.site_xpos[sid].copy(), self.d.site_xmat[sid].reshape(3, 3).copy()

    def solve(self, qpos: np.ndarray, feet: dict, com_xy: np.ndarray | None, pelvis_z: float, pelvis_yaw: float,
              pelvis_pitch: float, nominal: np.ndarray | None = None, iterations: int = 30,
              swing: dict | None = None, w_swing: float = 50.0, w_swing_tilt: float = 0.3,
              com_hard: bool = False,
              w_com: float = 20.0, w_height: float = 5.0, w_orient: float = 1.0,
              w_posture: float = 1e-3, damping: float = 1e-4, tol: float = 0.0) -> np.ndarray:
        """Return the qpos that best meets the tasks, starting from ``qpos``.

        ``feet``: leg -> (sole centre xyz, yaw) for every foot whose sole is placed (flat at that yaw).
        ``pelvis_pitch``: the torso's forward pitch (rad; negative leans it back).

        Each iteration linearises the tasks at the current pose: the planted feet (and, with ``com_hard``, the CoM)
        are equality constraints, everything else a weighted least-squares cost; the step is solved under the
        joint ranges and integrated. At most ``iterations``; it stops early once a step moves no coordinate by more
        than ``tol`` (rad or m; 0: never), since a warm-started pose converges in a few.
        """
        m, d, nv = self.m, self.d, self.nv
        q = np.array(qpos, dtype=float)
        target_rot = rot_z(pelvis_yaw) @ rot_y(pelvis_pitch)
        hard = [(self.sole[leg], np.asarray(pos, float), _quat(rot_z(yaw))) for leg, (pos, yaw) in feet.items()]
        soft = [(self.sole[leg], np.asarray(pos, float), _quat(rot_z(yaw))) for leg, (pos, yaw) in (swing or {}).items()]
        com_rows = com_xy is not None
        n_hard = 6 * len(hard) + (2 if com_rows and com_hard else 0)
        n_soft = 6 * len(soft) + (2 if com_rows and not com_hard else 0) + 3
        A, b = np.zeros((n_hard, nv)), np.zeros(n_hard)
        J, r = np.zeros((n_soft, nv)), np.zeros(n_soft)
        w = np.array([w_swing] * 3 + [w_swing * w_swing_tilt] * 3) if soft else np.zeros(0)
        w = np.concatenate([w, [w_com] * (2 if com_rows and not com_hard else 0), [w_height, w_orient, w_orient]])
        jc = np.zeros((3, nv))
        regular = damping * np.eye(nv)  # the damping, and the weak pull toward the nominal joint angles
        if nominal is not None:
            regular[self.vadr, self.vadr] += w_posture
        target_quat = _quat(target_rot)
        for _ in range(iterations):
            self.set(q)
            for rows, res, tasks, at in ((A, b, hard, 0), (J, r, soft, 0)):
                for sid, pos, quat in tasks:
                    mj.mj_jacSite(m, d, self._jp, self._jr, sid)
                    rows[at:at + 3], rows[at + 3:at + 6] = self._jp, self._jr
                    res[at:at + 3] = pos - d.site_xpos[sid]
                    res[at + 3:at + 6] = _rotation_error(d.site_xmat[sid], quat)
                    at += 6
            if com_rows:
                mj.mj_jacSubtreeCom(m, d, jc, self.torso)
                rows, res, at = (A, b, 6 * len(hard)) if com_hard else (J, r, 6 * len(soft))
                rows[at:at + 2] = jc[:2]
                res[at:at + 2] = np.asarray(com_xy) - d.subtree_com[self.torso, :2]
            # The pelvis: its height, its yaw about world z and its pitch about its own lateral axis (its roll is left
            # free: that is what carries the CoM sideways).
            mj.mj_jacBody(m, d, self._jp, self._jr, self.torso)
            rot = d.xmat[self.torso]
            err = _rotation_error(rot, target_quat)
            lateral = rot.reshape(3, 3)[:, 1]
            J[-3], J[-2], J[-1] = self._jp[2], self._jr[2], lateral @ self._jr
            r[-3], r[-2], r[-1] = pelvis_z - d.xpos[self.torso, 2], err[2], lateral @ err
            Jw = J.T * w
            H = Jw @ J + regular
            g = Jw @ r
            if nominal is not None:
                g[self.vadr] += w_posture * (nominal - q[self.qadr])
            dq = self._constrained_step(q, H, g, A, b)
            mj.mj_integratePos(m, q, dq, 1.0)
            q[self.qadr] = np.clip(q[self.qadr], self.lo, self.hi)
            if abs(dq).max() <= tol:
                break
        self.set(q)
        return q

    def _constrained_step(self, q: np.ndarray, H: np.ndarray, g: np.ndarray, A: np.ndarray,
                          b: np.ndarray) -> np.ndarray:
        """Return the step dq that minimises the soft cost subject to A dq = b (a KKT system) and stays inside the
        joint ranges: an active set over the joints at a bound. It starts with all of them held (most stay there
        from one iteration to the next: the hip rolls at Table 2's 0), frees those the held solution would pull
        inward (their multiplier's sign), holds those the free solution would push out, and solves again until
        neither happens; what a joint not at a bound would overshoot is scaled back (the base moves with it)."""
        nv, k = self.nv, len(b)
        joints = q[self.qadr]
        at_lo, at_hi = joints <= self.lo + 1e-9, joints >= self.hi - 1e-9
        kkt = np.empty((nv + k, nv + k))
        kkt[:nv, :nv], kkt[:nv, nv:], kkt[nv:, :nv] = H, A.T, A
        kkt[nv:, nv:] = self._regulariser(k)
        rhs = np.concatenate([g, b])
        held = at_lo | at_hi
        for _ in range(2 * len(self.hinges) + 1):
            if held.any():  # held joints pinned at dq = 0: their rows and columns replaced by the identity's
                pinned, pinned_rhs = kkt.copy(), rhs.copy()
                idx = self.vadr[held]
                pinned[idx, :] = 0.0
                pinned[:, idx] = 0.0
                pinned[idx, idx] = 1.0
                pinned_rhs[idx] = 0.0
                sol = np.linalg.solve(pinned, pinned_rhs)
            else:
                sol = np.linalg.solve(kkt, rhs)
            step = sol[self.vadr]
            out = ~held & ((at_lo & (step < 0)) | (at_hi & (step > 0)))
            if out.any():
                held |= out
                continue
            pull = (rhs[:nv] - kkt[:nv] @ sol)[self.vadr]  # minus the cost's gradient on each held joint
            inward = held & ((at_lo & (pull > 1e-12)) | (at_hi & (pull < -1e-12)))
            if not inward.any():
                break
            held &= ~inward
        dq = sol[:nv]
        step = dq[self.vadr]
        after = joints + step
        if ((after > self.hi) | (after < self.lo)).any():  # scale back what still leaves the ranges
            room = np.where(step > 1e-12, (self.hi - joints) / np.maximum(step, 1e-12),
                            np.where(step < -1e-12, (self.lo - joints) / np.minimum(step, -1e-12), np.inf))
            scale = float(np.min(room))
            if scale < 1.0:
                dq *= max(scale, 0.0)
        return dq

    def _regulariser(self, k: int) -> np.ndarray:
        """The KKT system's small negative diagonal on the constraint block (k x k), cached by size."""
        if k not in self._reg:
            self._reg[k] = -1e-8 * np.eye(k)
        return self._reg[k]

    def sole_margin(self, leg: str, point: np.ndarray | None = None) -> float:
        """Return the signed distance (m) of ``point`` (default the CoM) inside the sole rectangle of ``leg``."""
        pos, rot = self.sole_pose(leg)
        p = self.com() if point is None else np.asarray(point)
        v = p[:2] - pos[:2]
        ex = rot[:2, 0] / np.linalg.norm(rot[:2, 0])
        ey = np.array([-ex[1], ex[0]])
        hx, hy = body.FOOT_LENGTH / 2, body.FOOT_WIDTH / 2
        a, b = v @ ex, v @ ey
        return float(min(hx - abs(a), hy - abs(b)))


class SagCompensation:
    """Joint torques that hold a pose against gravity on the planted feet, as servo-target offsets (rad).

    Quasi-static: the floating base's six equations of the bias force (gravity at rest) are met by the planted
    feet's wrenches (at the sole sites), shared between two feet in proportion to ``share`` (a weighted least-norm
    split); each joint's torque is its bias force minus the feet's wrenches through its Jacobian column. A position
    servo T = kp (u - q) holds the pose at u = q + T / kp.
    """

    def __init__(self, model: mj.MjModel, ik: WholeBodyIK) -> None:
        self.m, self.ik = model, ik
        self.kp = np.array([model.actuator_gainprm[model.actuator(f"{name}").id, 0]
                            for name in body.joint_names("10dof")])
        self._data = mj.MjData(model)

    def torques(self, qpos: np.ndarray, share: dict) -> np.ndarray:
        """Return the joint torques (N m, MJCF joint order) that hold ``qpos`` with the load split by ``share``
        (leg -> weight in [0, 1]; legs with 0 carry nothing)."""
        return self.wrenches(qpos, share)[0]

    def wrenches(self, qpos: np.ndarray, share: dict) -> tuple[np.ndarray, dict]:
        """Return the joint torques and each loaded foot's wrench (force, moment at its sole site; world frame)."""
        m, d = self.m, self._data
        d.qpos[:] = qpos
        d.qvel[:] = 0.0
        # At rest the bias force is gravity's (MuJoCo's recursive Newton-Euler without accelerations, as mj_forward
        # computes qfrc_bias), and the Jacobians need only the kinematics: no collisions or inertia needed.
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        mj.mj_comVel(m, d)
        bias = np.zeros(m.nv)
        mj.mj_rne(m, d, 0, bias)
        legs = [leg for leg in body.LEGS if share.get(leg, 0.0) > 1e-6]
        jac = []
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        for leg in legs:
            mj.mj_jacSite(m, d, jp, jr, self.ik.sole[leg])
            jac.append(np.vstack([jp, jr]))
        J = np.vstack(jac)  # (6k, nv)
        A = J[:, :6].T  # base rows: bias_base = A @ F
        wdiag = np.concatenate([np.full(6, 1.0 / max(share[leg], 1e-3)) for leg in legs])
        Winv = np.diag(1.0 / wdiag)
        F = Winv @ A.T @ np.linalg.solve(A @ Winv @ A.T, bias[:6])
        tau = bias[6:] - J[:, 6:].T @ F
        return tau, {leg: (F[6 * i:6 * i + 3], F[6 * i + 3:6 * i + 6]) for i, leg in enumerate(legs)}

    def offsets(self, qpos: np.ndarray, share: dict) -> np.ndarray:
        """Return the servo-target offsets (rad) that hold ``qpos``."""
        return self.torques(qpos, share) / self.kp


# --- the quasi-static toe-out step --------------------------------------------------------------------------------

FALL_HEIGHT = 0.55  # m, as the task's


@dataclasses.dataclass(frozen=True)
class ToeOutGait:
    """The quasi-static toe-out gait's parameters (metres, seconds, degrees)."""

    toe_out_deg: float = 40.0  # each planted foot's yaw away from the heading (hip yaw)
    step_m: float = 0.10  # the front foot's lead over the rear one in double support
    width_m: float = 0.16  # sole centres apart sideways in double support
    pitch_deg: float = -15.0  # the torso's forward pitch (negative: leaned back, which lets the pelvis roll)
    height_m: float = 0.745  # pelvis (torso origin) height
    lift_m: float = 0.04  # swing foot clearance
    pass_out_m: float = 0.08  # the swing foot's outward detour while it passes the stance foot's heel
    press_m: float = 0.001  # the landing foot is put this far into the (compliant) floor, so that it bears load
    plant_landing: bool = False  # the second half of the landing places the foot exactly (else softly)
    swing_tilt_weight: float = 0.3  # the swing sole's orientation weight relative to its position's
    centre_share: float = 0.0  # single support moves the CoM this share of the way to the stance sole's centre
    shift_s: float = 2.0  # double support: the CoM onto the stance sole
    unload_s: float = 1.0  # the load moved wholly onto the stance leg (the servo targets follow)
    lift_s: float = 1.0
    swing_s: float = 3.0
    land_s: float = 1.0
    key_dt: float = 0.05  # whole-body poses are solved this often and interpolated in between
    iterations: int = 8  # IK iterations per pose at most (warm-started from the one before) ...
    ik_tol: float = 1e-4  # ... stopping once a step moves no coordinate more than this (rad, m)
    lift_iterations: int = 40  # the shift's last pose (lifted from) is solved further, to this many at most
    compensate: bool = True  # sag compensation of the servo targets
    pivot_deg: float = 45.0  # from the start pose: both feet turned out this far, sliding, about points ...
    pivot_behind_m: float = 0.09  # ... this far behind their sole centres (the heels then clear each other)
    pivot_s: float = 3.0

    def keys(self, seconds: float) -> int:
        """Return how many key poses a phase of ``seconds`` takes (at least one)."""
        return max(1, int(round(seconds / self.key_dt)))

    @property
    def step_period_s(self) -> float:
        """One step's duration (s)."""
        return self.shift_s + self.unload_s + self.lift_s + self.swing_s + self.land_s


def pivoted(feet: dict, toe_out_deg: float, behind_m: float) -> dict:
    """Return ``feet`` (leg -> (sole centre, yaw)) each turned out by ``toe_out_deg`` about a point ``behind_m``
    behind its sole centre along its own axis."""
    out = {}
    for leg, (pos, yaw) in feet.items():
        side = 1.0 if leg == "left" else -1.0
        a = side * math.radians(toe_out_deg)
        axis = np.array([math.cos(yaw), math.sin(yaw)])
        pivot_xy = pos[:2] - behind_m * axis
        turned = np.array([math.cos(yaw + a), math.sin(yaw + a)])
        centre = pivot_xy + behind_m * turned
        out[leg] = (np.array([centre[0], centre[1], 0.0]), wrap(yaw + a))
    return out


def wrap(angle: float) -> float:
    """Return ``angle`` wrapped to (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def _smooth(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


class ToeOutPlanner:
    """Plans the toe-out gait as whole-body key poses with the load share of each foot."""

    def __init__(self, model: mj.MjModel, gait: ToeOutGait) -> None:
        self.m, self.gait = model, gait
        self.ik = WholeBodyIK(model, margin_deg=0.0)
        self.sag = SagCompensation(model, self.ik)
        self.yaw = 0.0  # the pelvis yaw the poses are solved for (the walking heading, rad)

    def stance(self, x: float, heading_y: float = 0.0, front: str = "left") -> dict:
        """Return the double-support footholds (leg -> (sole centre, yaw)) with ``front`` ahead, centred on x."""
        g = self.gait
        psi = math.radians(g.toe_out_deg)
        out = {}
        for leg in body.LEGS:
            side = 1.0 if leg == "left" else -1.0
            ahead = 0.5 if leg == front else -0.5
            out[leg] = (np.array([x + ahead * g.step_m, heading_y + side * g.width_m / 2, 0.0]), side * psi)
        return out

    def initial(self, feet: dict, hip_yaw_deg: tuple | None = None) -> np.ndarray:
        """Return a double-support pose on ``feet``: the start pose with the hip yaws at the feet's yaws (or at
        ``hip_yaw_deg``, left and right), solved by the IK."""
        ik = self.ik
        q = np.zeros(self.m.nq)
        q[3] = 1.0
        pose = body.start_pose("10dof")
        yaws = hip_yaw_deg or tuple(math.degrees(wrap(feet[leg][1] - self.yaw)) for leg in body.LEGS)
        pose["left_hip_yaw"], pose["right_hip_yaw"] = yaws
        q[3:7] = [math.cos(self.yaw / 2), 0.0, 0.0, math.sin(self.yaw / 2)]
        q[ik.qadr] = np.radians([pose[name] for name in body.joint_names("10dof")])
        q[2] = 0.84
        q[0:2] = 0.5 * (feet["left"][0][:2] + feet["right"][0][:2])
        self.nominal = q[ik.qadr].copy()
        mid = (feet["left"][0] + feet["right"][0]) / 2
        for _ in range(4):
            q = self._solve(q, feet, mid[:2], iterations=20)
        return q

    def best_margin(self, feet: dict, leg: str, hip_yaw_deg: tuple | None = None) -> float:
        """Return how far inside ``leg``'s sole (m; negative: outside) the CoM gets with both soles flat on ``feet``
        (the IK from the nominal stance, the CoM drawn to that sole's centre; a local optimum, so a lower bound)."""
        q = self._solve(self.initial(feet, hip_yaw_deg), feet, feet[leg][0][:2], iterations=60)
        self.ik.set(q)
        return self.ik.sole_margin(leg)

    def start_stance(self, toe_out_deg: float = 0.0, pivot_m: float = 0.0) -> dict:
        """Return the footholds of the paper's start pose (feet side by side under the hips), each foot then turned
        out by ``toe_out_deg`` about a point ``pivot_m`` behind its sole centre (0: the centre; 0.12: the heel)."""
        ik = self.ik
        saved = self.__dict__.get("nominal")
        ik.set(self.start_qpos())
        if saved is not None:
            self.nominal = saved
        feet = {}
        for leg in body.LEGS:
            pos, rot = ik.sole_pose(leg)
            feet[leg] = (np.array([pos[0], pos[1], 0.0]), math.atan2(rot[1, 0], rot[0, 0]))
        return pivoted(feet, toe_out_deg, pivot_m)

    def start_qpos(self) -> np.ndarray:
        """Return the task's start pose as a qpos: the paper's joint angles, torso upright, soles on the floor."""
        ik = self.ik
        q = np.zeros(self.m.nq)
        q[3] = 1.0
        pose = body.start_pose("10dof")
        q[ik.qadr] = np.radians([pose[name] for name in body.joint_names("10dof")])
        q[2] = 1.0
        ik.set(q)
        q[2] -= min(ik.sole_pose(leg)[0][2] for leg in body.LEGS)
        self.nominal = q[ik.qadr].copy()
        return q

    def pivot(self, q: np.ndarray, feet0: dict | None = None) -> tuple[list, dict]:
        """Return the key poses that turn both feet out from side by side (``feet0``, default the start pose's; both
        loaded, sliding on the floor about points behind their sole centres) while the torso leans back, and the
        footholds they end on."""
        g, ik = self.gait, self.ik
        feet0 = feet0 or self.start_stance()
        n = g.keys(g.pivot_s)
        keys = []
        ik.set(q)
        h0 = float(ik.d.xpos[ik.torso, 2])
        feet = {}
        for i in range(1, n + 1):
            b = _smooth(i / n)
            feet = pivoted(feet0, g.pivot_deg * b, g.pivot_behind_m)
            mid = 0.5 * (feet["left"][0][:2] + feet["right"][0][:2])
            q = self.ik.solve(q, feet, mid, h0 + (g.height_m - h0) * b, self.yaw, math.radians(g.pitch_deg) * b,
                              nominal=self.nominal, iterations=g.iterations, tol=g.ik_tol)
            keys.append((q.copy(), {"left": 0.5, "right": 0.5}))
        return keys, feet

    def _solve(self, q, feet, com_xy, iterations=None, height=None, swing=None, nominal=None, w_posture=1e-3):
        g = self.gait
        iterations = g.iterations if iterations is None else iterations
        return self.ik.solve(q, feet, com_xy, g.height_m if height is None else height, self.yaw,
                             math.radians(g.pitch_deg), nominal=self.nominal if nominal is None else nominal,
                             iterations=iterations, swing=swing, com_hard=swing is not None,
                             w_height=5.0 if swing is None else 100.0, w_posture=w_posture,
                             w_swing_tilt=g.swing_tilt_weight, tol=g.ik_tol)

    def step(self, q: np.ndarray, feet: dict, swing: str, landing: tuple) -> tuple[list, dict]:
        """Return the key poses [(qpos, share)] of one step and the footholds after it.

        Double support: the CoM toward the stance sole's centre (as far as the flat feet allow), then the load onto
        the stance leg; single support: the swing foot up, forward with an outward detour past the stance heel
        (keeping its toe-out) and put down at ``landing``, while the CoM, the posture and the pelvis yaw move to
        those of the pose the step ends in. Sets ``margin_at_lift`` and ``margin_at_land`` (the planned CoM margins
        inside the stance sole).
        """
        g = self.gait
        stance = "left" if swing == "right" else "right"
        n = g.keys
        keys, com_lift, height = self._shift(q, feet, stance, swing, n(g.shift_s))
        q = keys[-1][0]
        last = keys[-1][1][stance]
        for i in range(1, n(g.unload_s) + 1):  # the load onto the stance leg (the servo targets follow)
            a = last + (1.0 - last) * _smooth(i / n(g.unload_s))
            keys.append((q.copy(), {stance: a, swing: 1.0 - a}))
        start_pos, start_yaw = feet[swing]
        end_pos, end_yaw = landing
        heading = feet[stance][1] + wrap(end_yaw - feet[stance][1]) / 2  # both feet toed out as much about it
        yaw0 = self.yaw
        new_feet, land_ref, com_land = self._landing_pose(feet, stance, swing, landing, heading)
        land_joints = land_ref[self.ik.qadr].copy()
        planted = {stance: feet[stance]}
        for i in range(1, n(g.lift_s) + 1):
            up = (start_pos + np.array([0.0, 0.0, g.lift_m * _smooth(i / n(g.lift_s))]), start_yaw)
            q = self._solve(q, planted, com_lift, height=height, swing={swing: up})
            keys.append((q.copy(), {stance: 1.0}))
        for i in range(1, n(g.swing_s) + 1):
            s = i / n(g.swing_s)
            pos = self._swing_path(s, start_pos, end_pos, feet[stance][0], heading, swing)
            yaw = start_yaw + wrap(end_yaw - start_yaw) * _smooth(s)  # the short way round (at +-180 deg)
            b = _smooth(s)
            self.yaw = yaw0 + wrap(heading - yaw0) * b
            q = self._solve(q, planted, com_lift + (com_land - com_lift) * b,
                            height=height + (float(land_ref[2]) - height) * b, swing={swing: (pos, yaw)},
                            nominal=land_joints, w_posture=1e-3 + 0.02 * b)
            keys.append((q.copy(), {stance: 1.0}))
        for i in range(1, n(g.land_s) + 1):
            b = _smooth(i / n(g.land_s))
            z = g.lift_m * (1.0 - b) - g.press_m * b  # down, and pressed a little into the compliant floor
            down = (end_pos + np.array([0.0, 0.0, z]), end_yaw)
            q = self._solve(q, planted, com_land, height=float(land_ref[2]), swing={swing: down},
                            nominal=land_joints, w_posture=0.02)
            keys.append((q.copy(), {stance: 1.0}))
        return keys, new_feet

    def _shift(self, q: np.ndarray, feet: dict, stance: str, swing: str,
               n_keys: int) -> tuple[list, np.ndarray, float]:
        """Return the double-support shift's ``n_keys`` key poses (the CoM toward the stance sole's centre, the
        load shared by how far along the feet the CoM is), the CoM at lift-off and the pelvis height reached (which
        single support keeps). Sets ``margin_at_lift``."""
        g, ik = self.gait, self.ik
        s_pos, r_pos = feet[stance][0], feet[swing][0]
        # The posture the shift is drawn toward: solved afresh from the nominal stance for these feet with the CoM
        # over the stance sole (the pose a step ends in is another, poorer, local optimum of the same tasks).
        ref = self._solve(self.initial(feet), feet, s_pos[:2], iterations=40)[ik.qadr].copy()
        ik.set(q)
        c0 = ik.com()[:2].copy()
        span = s_pos[:2] - r_pos[:2]
        h0 = float(ik.d.xpos[ik.torso, 2])
        keys = []
        for i in range(1, n_keys + 1):
            b = _smooth(i / n_keys)
            q = self._solve(q, feet, c0 + (s_pos[:2] - c0) * b, nominal=ref, w_posture=0.02 * b,
                            height=h0 + (g.height_m - h0) * b)
            if i == n_keys:  # the pose lifted from: as far over the stance sole as the IK gets (it converges slowly)
                q = self._solve(q, feet, s_pos[:2], nominal=ref, w_posture=0.02, height=g.height_m,
                                iterations=g.lift_iterations)
            along = float(np.clip((ik.com()[:2] - r_pos[:2]) @ span / (span @ span), 0.0, 1.0))
            keys.append((q.copy(), {stance: along, swing: 1.0 - along}))
        self.margin_at_lift = ik.sole_margin(stance)
        return keys, ik.com()[:2].copy(), float(ik.d.xpos[ik.torso, 2])

    def _landing_pose(self, feet: dict, stance: str, swing: str, landing: tuple,
                      heading: float) -> tuple[dict, np.ndarray, np.ndarray]:
        """Return the footholds after the step, the pose the step ends in and its CoM (xy); sets ``margin_at_land``
        and the nominal posture (``initial``).

        That pose is double support on the new footholds, the pelvis at ``heading``, with the CoM still as far
        over the stance sole as flat feet allow: the landing foot must be reachable from single support, and the
        next shift starts from there; single support moves the CoM and the posture toward it.
        """
        ik = self.ik
        end_pos, end_yaw = landing
        new_feet = dict(feet)
        new_feet[swing] = (np.asarray(end_pos, float), end_yaw)
        yaw0 = self.yaw
        self.yaw = heading
        land_ref = self._solve(self.initial(new_feet), new_feet, feet[stance][0][:2], iterations=40)
        self.yaw = yaw0
        ik.set(land_ref)
        com_land = ik.com()[:2].copy()
        self.margin_at_land = ik.sole_margin(stance)
        return new_feet, land_ref, com_land

    def _swing_path(self, s: float, start_pos: np.ndarray, end_pos: np.ndarray, stance_pos: np.ndarray,
                    heading: float, swing: str) -> np.ndarray:
        """Return the swing sole's centre at swing progress ``s`` in (0, 1]: from ``start_pos`` to ``end_pos`` at the
        lift height, out over the first quarter to ``width_m + pass_out_m`` beside the stance sole (measured
        across ``heading``) while it passes the stance foot's heel, then back in. The swing leg keeps its toe-out:
        turned parallel to the heading it would need hip adduction under the rolled pelvis."""
        g = self.gait
        side = 1.0 if swing == "left" else -1.0
        out = _smooth(4 * s) if s < 0.5 else _smooth(4 * (1 - s))
        pos = start_pos + (end_pos - start_pos) * _smooth((s - 0.15) / 0.7)
        lateral = -(pos[0] - stance_pos[0]) * math.sin(heading) + (pos[1] - stance_pos[1]) * math.cos(heading)
        extra = max(0.0, g.width_m + g.pass_out_m - side * lateral) * out  # as far out as the detour wants
        return pos + np.array([-side * extra * math.sin(heading), side * extra * math.cos(heading), g.lift_m])

    def phase_of(self, key: int) -> str:
        """Return the phase name of a step's key index."""
        g = self.gait
        for name, seconds in (("shift", g.shift_s), ("unload", g.unload_s), ("lift", g.lift_s), ("swing", g.swing_s),
                              ("land", g.land_s)):
            key -= g.keys(seconds)
            if key < 0:
                return name
        return "land"

    def targets(self, keys: list) -> np.ndarray:
        """Return the servo targets (rad, joint order) of key poses: the pose plus the sag compensation."""
        qa = self.ik.qadr
        return np.array([k[qa] + (self.sag.offsets(k, share) if self.gait.compensate else 0.0) for k, share in keys])


def measured_feet(model: mj.MjModel, data: mj.MjData, ik: WholeBodyIK) -> dict:
    """Return leg -> (sole centre on the floor, yaw) of the feet as they are in ``data``."""
    out = {}
    for leg in body.LEGS:
        sid = ik.sole[leg]
        pos, rot = data.site_xpos[sid].copy(), data.site_xmat[sid].reshape(3, 3)
        pos[2] = 0.0
        out[leg] = (pos, math.atan2(rot[1, 0], rot[0, 0]))
    return out


def smooth_targets(keys: np.ndarray, per_key: int, window: int = 9) -> np.ndarray:
    """Return per-tick servo targets from key targets (K, J): linear in between, then a centred moving average of
    ``window`` ticks (the ends held), so that the references have no velocity jumps at the keys."""
    n = (len(keys) - 1) * per_key
    t = np.arange(1, n + 1) / per_key
    j = np.minimum(t.astype(int), len(keys) - 2)
    a = (t - j)[:, None]
    lin = (1 - a) * keys[j] + a * keys[j + 1]
    half = window // 2
    padded = np.vstack([np.repeat(keys[:1], half + 1, axis=0), lin, np.repeat(lin[-1:], half, axis=0)])
    csum = np.cumsum(padded, axis=0)
    out = (csum[window:] - csum[:-window]) / window
    return out[:n]


class _TrialPlayback:
    """Plays key poses through the servos of a raw model, tick by tick, watching for a fall and tallying the ticks
    whose cart-table ZMP (eq. 3) lies inside the hull of the feet's floor contacts (and the phases of those
    outside)."""

    CONTROL_DT = 0.01  # s, one servo-target tick
    SUBSTEPS = 10  # physics steps per tick

    def __init__(self, model: mj.MjModel, data: mj.MjData, planner: ToeOutPlanner, per_key: int) -> None:
        self.model, self.data, self.planner, self.per_key = model, data, planner, per_key
        self.lo, self.hi = model.jnt_range[planner.ik.hinges, 0], model.jnt_range[planner.ik.hinges, 1]
        self.torso, self.floor = model.body("torso").id, model.geom("floor").id
        self.feet_geoms = {model.geom("left_foot").id, model.geom("right_foot").id}
        self.inside, self.ticks, self.outside = 0, 0, {}
        self.prev_vel, self.prev_target = None, data.ctrl.copy()

    def play(self, keys: list, phase_of) -> int | None:
        """Play key poses [(qpos, share)], smoothed on from the last target; return the key index at a fall (the
        torso below ``FALL_HEIGHT`` or anything but a foot touching the floor), else None. ``phase_of`` names the
        phase of a key index."""
        model, data, torso = self.model, self.data, self.torso
        targets = np.vstack([self.prev_target, self.planner.targets(keys)])
        for k, ref in enumerate(smooth_targets(targets, self.per_key)):
            key = min(k // self.per_key, len(keys) - 1)
            data.ctrl[:] = np.clip(ref, self.lo, self.hi)
            mj.mj_step(model, data, self.SUBSTEPS)
            mj.mj_subtreeVel(model, data)
            vel = data.subtree_linvel[torso].copy()
            if self.prev_vel is not None:
                ok = self._zmp_inside((vel - self.prev_vel) / self.CONTROL_DT)
                self.inside += ok
                self.ticks += 1
                if not ok:
                    where = phase_of(key)
                    self.outside[where] = self.outside.get(where, 0) + 1
            self.prev_vel = vel
            if data.xpos[torso, 2] < FALL_HEIGHT or self._body_on_floor():
                return key
        self.prev_target = targets[-1]
        return None

    def _zmp_inside(self, com_acc: np.ndarray) -> bool:
        """Return whether the cart-table ZMP of the CoM's acceleration lies inside the hull of the feet's loaded
        floor contacts (False with fewer than three)."""
        from biplab.sim import zmp

        model, data, f6 = self.model, self.data, np.zeros(6)
        p = zmp.cart_table_zmp(data.subtree_com[self.torso], com_acc)
        pts = []
        for i in range(data.ncon):
            c = data.contact[i]
            if self.floor in (c.geom1, c.geom2) and {c.geom1, c.geom2} & self.feet_geoms:
                mj.mj_contactForce(model, data, i, f6)
                if f6[0] > 0:
                    pts.append(c.pos[:2].copy())
        hull = zmp.convex_hull(np.array(pts)) if pts else np.zeros((0, 2))
        return zmp.inside(p, hull)

    def _body_on_floor(self) -> bool:
        """Return whether anything but a foot touches the floor."""
        data = self.data
        return any(self.floor in (data.contact[i].geom1, data.contact[i].geom2)
                   and not ({data.contact[i].geom1, data.contact[i].geom2} & self.feet_geoms)
                   for i in range(data.ncon))


def _trial_start(model: mj.MjModel, planner: ToeOutPlanner, q: np.ndarray, rng: np.random.Generator) -> mj.MjData:
    """Return the trial's initial state: at rest in ``q`` with the joint angles perturbed (0.3 deg), just above the
    floor, the servos holding ``q`` (sag-compensated, both feet loaded)."""
    lo, hi = model.jnt_range[planner.ik.hinges, 0], model.jnt_range[planner.ik.hinges, 1]
    data = mj.MjData(model)
    data.qpos[:] = q
    data.qpos[planner.ik.qadr] += np.radians(rng.normal(0.0, 0.3, 10))
    data.qpos[2] += 0.001
    data.ctrl[:] = np.clip(planner.targets([(q, {"left": 0.5, "right": 0.5})])[0], lo, hi)
    mj.mj_forward(model, data)
    return data


def straight_landing(gait: ToeOutGait, feet: dict, swing: str, length: float, rng: np.random.Generator) -> tuple:
    """Return the swing foot's foothold for a straight step: ``length`` ahead of the stance sole, half the stance
    width to its own side of the mid-plane, toed out, perturbed by 5 mm."""
    stance = "left" if swing == "right" else "right"
    side = 1.0 if swing == "left" else -1.0
    end = np.array([feet[stance][0][0] + length, side * gait.width_m / 2, 0.0])
    end[:2] += rng.normal(0.0, 0.005, 2)
    return end, side * math.radians(gait.toe_out_deg)


def walk_trial(steps: int = 10, seed: int = 0, gait: ToeOutGait | None = None, gain_scale: float = 1.0,
               design: body.Design | None = None, from_start_pose: bool = False) -> dict:
    """Walk ``steps`` quasi-static toe-out steps straight ahead on the raw model and measure them.

    Starts at rest in the gait's double-support stance (left foot ahead) or, with ``from_start_pose``, in the
    paper's start pose, from which both feet first pivot out (sliding) and the first step leads with the right foot
    from side by side. The seed perturbs the initial joint angles (0.3 deg) and each landing (5 mm). Each step is
    planned on the feet as they stand. Returns falls (0 or 1: a fall ends the trial), the steps made, the share of
    10 ms ticks whose cart-table ZMP (eq. 3) lies inside the contact hull (and the phases of those outside), the
    planned CoM margins at lift-off and at landing, and where it fell.
    """
    from biplab.sim import walk_to_object

    gait = gait or ToeOutGait()
    rng = np.random.default_rng(seed)
    model = walk_to_object.build_spec("10dof", design).compile()
    model.actuator_gainprm[:, 0] *= gain_scale
    model.actuator_biasprm[:, 1:3] *= gain_scale
    model.actuator_forcerange[:] *= gain_scale
    planner = ToeOutPlanner(model, gait)
    if from_start_pose:
        q = planner.start_qpos()
    else:
        feet = planner.stance(0.0)
        q = planner.initial(feet)
    data = _trial_start(model, planner, q, rng)
    playback = _TrialPlayback(model, data, planner, int(round(gait.key_dt / _TrialPlayback.CONTROL_DT)))
    fall_at = None
    made = 0
    lift_margins, land_margins = [], []
    if from_start_pose:
        keys, _ = planner.pivot(q)
        if playback.play(keys, lambda k: "pivot") is not None:
            fall_at = "pivot"
        q = keys[-1][0]
        feet = measured_feet(model, data, planner.ik)
    swing = "right"
    for step in range(steps if fall_at is None else 0):
        # From side by side (after the pivots) the first step is a half step: a full one leaves too little of the new
        # front sole under the CoM beside the wide, pivoted rear foot (python -m biplab.sim.study's stance margins).
        length = gait.step_m / 2 if (from_start_pose and step == 0) else gait.step_m
        keys, _ = planner.step(q, feet, swing, straight_landing(gait, feet, swing, length, rng))
        at = playback.play(keys, planner.phase_of)
        if at is not None:
            fall_at = f"step {step} {planner.phase_of(at)}"
            break
        q = keys[-1][0]
        feet = measured_feet(model, data, planner.ik)
        lift_margins.append(planner.margin_at_lift)
        land_margins.append(planner.margin_at_land)
        swing = "left" if swing == "right" else "right"
        made += 1
    return {"steps": made, "falls": int(fall_at is not None), "fall": fall_at,
            "zmp_inside_ratio": playback.inside / max(playback.ticks, 1),
            "zmp_outside_ticks": dict(sorted(playback.outside.items())),
            "distance_m": float(data.xpos[playback.torso, 0]), "sim_s": float(data.time),
            "planned_margin_at_lift_mm": [round(m * 1000, 1) for m in lift_margins],
            "planned_margin_at_land_mm": [round(m * 1000, 1) for m in land_margins]}


# --- the walker: the toe-out gait steered toward a goal --------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ToeOutWalkerConfig:
    """The toe-out walker's gait and navigation rule (the 10-DOF body's walking default)."""

    # Poses every 0.1 s (at most 20 iterations each: the chain's moves are twice as large) cost half the gait's
    # 0.05 s grid; the start after a reset keeps the fine grid (``fine_start_steps``).
    gait: ToeOutGait = ToeOutGait(key_dt=0.1, iterations=20)
    stop_distance_m: float = 0.40  # aim to stop this far from the goal (the reach radius is 0.5 m)
    max_turn_deg: float = 10.0  # heading change per step (the stance hip yaw then stays inside Table 2's 45)
    deadband_deg: float = 5.0  # goals this close to the heading need no turn
    min_margin_m: float = 0.012  # a landing must leave the CoM this far inside the landed sole (double support)
    min_lift_margin_m: float = 0.012  # a lift-off planned with less steps with the other foot if that gives more
    stand_s: float = 1.0  # one standing plan
    # Other objects are kept this far (m) from the feet's path, centre to walking line: an object's half-diagonal
    # (0.14) plus the toed-out swing foot's reach past the path's centre line (0.24 to the sole centre, 0.10 more to
    # its toe) and a margin.
    clearance_m: float = 0.55
    fine_start_steps: int = 3  # after a reset, the pivots and this many steps are solved on a finer key grid ...
    fine_key_dt: float = 0.05  # ... of poses this often ...
    fine_iterations: int = 8  # ... with at most this many IK iterations each
    avoid_range_m: float = 2.0  # objects further than this from the feet are not steered around yet

    @property
    def controllers(self):
        """The paper's online controllers (Table 3) act on the pattern generator's plans: none here."""
        from biplab.sim import controllers

        return controllers.ControllerConfig.only()


class ToeOutWalker:
    """Walks the quasi-static toe-out gait toward ``walker.goal``: the same interface as ``walker.Walker``.

    After a reset (the start pose) both feet pivot out and the first step is a straight half step; every later
    step turns the heading toward the goal by at most ``max_turn_deg`` and is ``step_m`` long (half that while
    turning by more than 30 deg or when the goal is near); within ``stop_distance_m`` it stands in double support.
    The direction walked is the one nearest the goal's that passes every object in ``obstacles`` (xy, set like
    ``goal``) nearer than the goal at least ``clearance_m`` away. With no goal and ``search`` set it walks a tight
    circle to the left (half steps, the largest turn), looking for one; with no goal otherwise it stands. A step
    whose planned lift-off leaves less than ``min_lift_margin_m`` is taken with the other foot if that lifts off
    with more. The pivots and the first ``fine_start_steps`` steps after a reset are planned on a finer key grid.
    """

    def __init__(self, config: ToeOutWalkerConfig, control_dt: float, variant: str = "10dof") -> None:
        if variant != "10dof":
            raise ValueError(f"the toe-out walker is for the 10-DOF body, got variant {variant!r}")
        self.config, self.dt, self.variant = config, control_dt, variant
        self.goal = None
        self.search = False
        self.obstacles: list = []  # floor positions (xy, m) of the objects that are not the goal
        self.replaced = 0  # steps taken with the other foot, for a lift-off with too little margin
        self.steps_taken = 0
        self._planner = None
        self._standing = False

    @property
    def standing(self) -> bool:
        """True while the robot stands in double support with nothing planned."""
        return self._standing

    @property
    def step_length(self) -> float:
        """Forward length of the step being walked (m); 0 while standing."""
        return 0.0 if self._standing else self._length

    def reset(self, physics) -> None:
        """Start from the robot's current pose (the start pose): both feet pivot out."""
        model = physics.model.ptr
        if self._planner is None or self._planner.m is not model:
            self._planner = ToeOutPlanner(model, self.config.gait)
        planner = self._planner
        self._since_reset = 0
        planner.gait = self._gait_for(0)
        planner.yaw = physics.torso_yaw()
        q = physics.data.qpos.copy()
        planner.ik.set(q)
        planner.nominal = q[planner.ik.qadr].copy()
        feet0 = measured_feet(model, physics.data.ptr, planner.ik)
        keys, _ = planner.pivot(q, feet0)
        self._q = keys[-1][0]
        self._swing, self._first, self._length = "right", True, 0.0
        self._heading = planner.yaw
        self._share = {"left": 0.5, "right": 0.5}
        self._start(keys, np.radians(physics.joint_angle_array()), standing=False)

    def _gait_for(self, steps_since_reset: int) -> ToeOutGait:
        """The gait a plan is solved with: the pivots and the first ``fine_start_steps`` steps after a reset on the
        fine key grid (``fine_key_dt``, at most ``fine_iterations`` each: from the pivoted, side-by-side feet the
        coarse chain leans the torso back and lands short), the rest on the gait's own."""
        cfg = self.config
        if steps_since_reset < cfg.fine_start_steps:
            return dataclasses.replace(cfg.gait, key_dt=cfg.fine_key_dt, iterations=cfg.fine_iterations)
        return cfg.gait

    def _start(self, keys: list, previous: np.ndarray, standing: bool) -> None:
        per_key = max(1, int(round(self._planner.gait.key_dt / self.dt)))
        targets = np.vstack([previous, self._planner.targets(keys)])
        self._ticks = smooth_targets(targets, per_key)
        self._k = 0
        self._standing = standing

    def __call__(self, physics) -> np.ndarray:
        """Return the joint references (deg) for the next control tick."""
        if self._planner is None:
            raise RuntimeError("ToeOutWalker.reset(physics) must be called before the first tick")
        if self._k >= len(self._ticks):
            self._next(physics)
        ref = self._ticks[self._k]
        self._k += 1
        return np.degrees(ref)

    def _plan(self, feet: dict, swing: str, turn: float, length: float) -> tuple[list, str, float, float]:
        """Plan a step of ``swing`` turning the heading by ``turn`` and ``length`` long: the first of (that turn and
        length, half the turn, straight, straight and half as long) after which the CoM can stand over the landed
        sole with both feet flat (checked on the model; the landing decides the next step's lift-off), else the
        last. Return its key poses, the swing leg, the heading and the length."""
        cfg, planner = self.config, self._planner
        stance = "left" if swing == "right" else "right"
        side = 1.0 if swing == "left" else -1.0
        for turn_i, length_i in ((turn, length), (turn / 2, length), (0.0, length), (0.0, cfg.gait.step_m / 2)):
            heading = self._heading + turn_i
            landing = self._landing(feet[stance][0], heading, length_i, side)
            trial = dict(feet)
            trial[swing] = landing
            if planner.best_margin(trial, swing) >= cfg.min_margin_m:
                break
        keys, _ = planner.step(self._q, feet, swing, landing)
        return keys, swing, heading, length_i

    def clear_direction(self, origin: np.ndarray, to_goal: float, distance: float) -> float:
        """``steering.clear_direction`` with this walker's obstacles, heading, clearance and range."""
        cfg = self.config
        return steering.clear_direction(origin, to_goal, distance, self.obstacles, self._heading, cfg.clearance_m,
                                        cfg.avoid_range_m)

    def _landing(self, stance_pos: np.ndarray, heading: float, length: float, side: float) -> tuple:
        """Return the swing foot's foothold: ``length`` ahead of the stance sole along ``heading``, the stance width
        to its side, toed out."""
        g = self.config.gait
        c, s = math.cos(heading), math.sin(heading)
        lateral = side * g.width_m
        end = np.array([stance_pos[0] + c * length - s * lateral, stance_pos[1] + s * length + c * lateral, 0.0])
        return end, wrap(heading + side * math.radians(g.toe_out_deg))

    def _next(self, physics) -> None:
        cfg, g, planner = self.config, self.config.gait, self._planner
        last = self._ticks[-1]
        feet = measured_feet(planner.m, physics.data.ptr, planner.ik)
        mid = 0.5 * (feet["left"][0][:2] + feet["right"][0][:2])  # the torso sways over each stance foot, the feet do not
        searching = self.goal is None and self.search
        if searching:  # a tight circle to the left: the largest turn, half steps
            remaining, bearing = g.step_m / 2, math.radians(cfg.max_turn_deg)
        elif self.goal is None:
            remaining, bearing = 0.0, 0.0
        else:
            delta = np.asarray(self.goal[:2]) - mid
            distance = float(np.hypot(*delta))
            bearing = wrap(self.clear_direction(mid, math.atan2(delta[1], delta[0]), distance) - self._heading)
            remaining = distance - cfg.stop_distance_m
        if (self.goal is None and not searching) or remaining <= 0.03:
            n = planner.gait.keys(cfg.stand_s)
            self._length = 0.0
            self._start([(self._q.copy(), self._share)] * n, last, standing=True)
            return
        planner.gait = self._gait_for(self._since_reset)
        self._since_reset += 1
        turn = max(-math.radians(cfg.max_turn_deg), min(math.radians(cfg.max_turn_deg), bearing))
        if abs(bearing) < math.radians(cfg.deadband_deg) or self._first:
            # the half step from the pivoted feet goes straight: turned right, its landing left the next lift-off
            # under 12 mm of margin on some machines' floating point (the BLAS kernels round the IK's solves
            # differently), and the body fell in that step (tests/test_sim_gait_toeout.py)
            turn = 0.0
        short = self._first or abs(bearing) > math.radians(30.0) or remaining < g.step_m
        before = planner.yaw, planner.nominal
        keys, swing, heading, length = self._plan(feet, self._swing, turn, g.step_m / 2 if short else g.step_m)
        if planner.margin_at_lift < cfg.min_lift_margin_m:
            # The feet as they landed leave too little of the stance sole under the CoM to lift the rear foot: step
            # with the other one instead (the foot that landed last is put down again, half a step ahead of the
            # other), if that lifts off with more.
            margin, after = planner.margin_at_lift, (planner.yaw, planner.nominal)
            planner.yaw, planner.nominal = before
            other = self._plan(feet, "left" if self._swing == "right" else "right", turn, g.step_m / 2)
            if planner.margin_at_lift > margin:
                keys, swing, heading, length = other
                self.replaced += 1
            else:
                planner.yaw, planner.nominal = after
        stance = "left" if swing == "right" else "right"
        self._q = keys[-1][0]
        self._share = keys[-1][1]
        self._heading = heading
        self._swing, self._first, self._length = stance, False, length
        self.steps_taken += 1
        self._start(keys, last, standing=False)
