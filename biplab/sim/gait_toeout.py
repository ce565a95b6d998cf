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

import math

import mujoco as mj
import numpy as np

from biplab.sim import body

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
    quat_c, quat_t, err = np.zeros(4), np.zeros(4), np.zeros(3)
    mj.mju_mat2Quat(quat_c, current.ravel())
    mj.mju_mat2Quat(quat_t, target.ravel())
    mj.mju_subQuat(err, quat_t, quat_c)  # in the current frame
    return current @ err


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
              w_com: float = 20.0, w_height: float = 5.0, w_orient: float = 1.0,
              w_posture: float = 1e-3, damping: float = 1e-4) -> np.ndarray:
        """Return the qpos that best meets the tasks, starting from ``qpos``.

        ``feet``: leg -> (sole centre xyz, yaw) for every foot whose sole is placed (flat at that yaw).
        ``pelvis_pitch``: the torso's forward pitch (rad; negative leans it back).
        """
        q = np.array(qpos, dtype=float)
        m, d = self.m, self.d
        nv = self.nv
        target_rot = rot_z(pelvis_yaw) @ rot_y(pelvis_pitch)
        for _ in range(iterations):
            self.set(q)
            hard_rows, hard_res = [], []
            for leg, (pos, yaw) in feet.items():
                sid = self.sole[leg]
                mj.mj_jacSite(m, d, self._jp, self._jr, sid)
                hard_rows += [self._jp.copy(), self._jr.copy()]
                hard_res += [np.asarray(pos) - d.site_xpos[sid],
                             orientation_error(d.site_xmat[sid].reshape(3, 3), rot_z(yaw))]
            rows, res, wts = [], [], []
            if com_xy is not None:
                jc = np.zeros((3, nv))
                mj.mj_jacSubtreeCom(m, d, jc, self.torso)
                rows.append(jc[:2])
                res.append(np.asarray(com_xy) - d.subtree_com[self.torso, :2])
                wts.append(np.full(2, w_com))
            mj.mj_jacBody(m, d, self._jp, self._jr, self.torso)
            rows.append(self._jp[2:3].copy())
            res.append(np.array([pelvis_z - d.xpos[self.torso, 2]]))
            wts.append(np.array([w_height]))
            rot = d.xmat[self.torso].reshape(3, 3)
            err = orientation_error(rot, target_rot)
            lateral = rot[:, 1]  # pitch about the pelvis's lateral axis; yaw about world z; roll left free
            rows += [(np.array([0.0, 0.0, 1.0]) @ self._jr)[None], (lateral @ self._jr)[None]]
            res += [np.array([err[2]]), np.array([lateral @ err])]
            wts += [np.array([w_orient]), np.array([w_orient])]
            J = np.vstack(rows)
            r = np.concatenate(res)
            w = np.concatenate(wts)
            H = (J * w[:, None]).T @ J + damping * np.eye(nv)
            g = (J * w[:, None]).T @ r
            if nominal is not None:
                H[self.vadr, self.vadr] += w_posture
                g[self.vadr] += w_posture * (nominal - q[self.qadr])
            A = np.vstack(hard_rows) if hard_rows else np.zeros((0, nv))
            b = np.concatenate(hard_res) if hard_res else np.zeros(0)
            joints = q[self.qadr]
            free = np.ones(nv, bool)
            # The planted feet are equality constraints (KKT system); the rest is weighted least squares. Active
            # set: a joint at a bound whose step would push it further out is frozen and the step solved again.
            for _ in range(4):
                dq = np.zeros(nv)
                idx = np.flatnonzero(free)
                k = len(b)
                kkt = np.zeros((len(idx) + k, len(idx) + k))
                kkt[:len(idx), :len(idx)] = H[np.ix_(idx, idx)]
                kkt[:len(idx), len(idx):] = A[:, idx].T
                kkt[len(idx):, :len(idx)] = A[:, idx]
                kkt[len(idx):, len(idx):] = -1e-8 * np.eye(k)
                sol = np.linalg.solve(kkt, np.concatenate([g[idx], b]))
                dq[idx] = sol[:len(idx)]
                step = dq[self.vadr]
                out = ((joints <= self.lo + 1e-9) & (step < 0)) | ((joints >= self.hi - 1e-9) & (step > 0))
                if not np.any(out & free[self.vadr]):
                    break
                free[self.vadr[out]] = False
            step = dq[self.vadr]  # keep a step inside the ranges by scaling it (the base moves with it)
            room = np.where(step > 0, (self.hi - joints) / np.maximum(step, 1e-12),
                            np.where(step < 0, (self.lo - joints) / np.minimum(step, -1e-12), np.inf))
            dq *= min(1.0, max(0.0, float(np.min(room)))) if np.min(room) < 1.0 else 1.0
            mj.mj_integratePos(m, q, dq, 1.0)
            q[self.qadr] = np.clip(q[self.qadr], self.lo, self.hi)
        self.set(q)
        return q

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
        m, d = self.m, self._data
        d.qpos[:] = qpos
        d.qvel[:] = 0.0
        mj.mj_forward(m, d)
        bias = d.qfrc_bias.copy()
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
        return tau

    def offsets(self, qpos: np.ndarray, share: dict) -> np.ndarray:
        """Return the servo-target offsets (rad) that hold ``qpos``."""
        return self.torques(qpos, share) / self.kp


# --- a scripted trial on the raw model: double-support transfer onto the front sole, lift-off, single support ------

FALL_HEIGHT = 0.55  # m, as the task's


def stance_feet(psi_deg: float, step_m: float, width_m: float, front: str = "left") -> dict:
    """Return leg -> (sole centre xyz, yaw) of a walking stance: ``front`` ahead by ``step_m``, the sole centres
    ``width_m`` apart sideways, each foot toed out by ``psi_deg`` (heading +x, mid-point at the origin)."""
    psi = math.radians(psi_deg)
    out = {}
    for leg in body.LEGS:
        side = 1.0 if leg == "left" else -1.0
        ahead = 0.5 if leg == front else -0.5
        out[leg] = (np.array([ahead * step_m, side * width_m / 2, 0.0]), side * psi)
    return out


def initial_qpos(model: mj.MjModel, ik: WholeBodyIK, feet: dict, pitch_deg: float, height_m: float,
                 toe_out_deg: float) -> np.ndarray:
    """Return a double-support pose on ``feet`` (the start pose with hip yaws toed out, then solved by the IK)."""
    q = np.zeros(model.nq)
    q[3] = 1.0
    pose = body.start_pose("10dof")
    pose["left_hip_yaw"], pose["right_hip_yaw"] = toe_out_deg, -toe_out_deg
    q[ik.qadr] = np.radians([pose[name] for name in body.joint_names("10dof")])
    q[2] = 0.84
    nominal = q[ik.qadr].copy()
    mid = (feet["left"][0] + feet["right"][0]) / 2
    for _ in range(4):
        q = ik.solve(q, feet, mid[:2], height_m, 0.0, math.radians(pitch_deg), nominal=nominal, iterations=20)
    return q


def transfer_trial(psi_deg: float = 40.0, step_m: float = 0.10, width_m: float = 0.16, pitch_deg: float = -10.0,
                   height_m: float = 0.80, compensate: bool = True, gain_scale: float = 1.0, lift_m: float = 0.03,
                   shift_s: float = 2.0, hold_s: float = 2.0, design: body.Design | None = None,
                   unload_s: float = 0.5, lift_s: float = 1.0, trace: bool = False) -> dict:
    """Shift the CoM onto the front sole in double support, lift the rear foot and stand on one leg.

    Returns the planned and measured CoM margins over the front sole, whether it fell, the sole tilt, and the
    share of control ticks whose cart-table ZMP (eq. 3) lies inside the contact hull.
    """
    from biplab.sim import walk_to_object, zmp

    spec = walk_to_object.build_spec("10dof", design)
    model = spec.compile()
    model.actuator_gainprm[:, 0] *= gain_scale
    model.actuator_biasprm[:, 1:3] *= gain_scale
    model.actuator_forcerange[:] *= gain_scale
    ik = WholeBodyIK(model, margin_deg=0.0)
    sag = SagCompensation(model, ik)
    feet = stance_feet(psi_deg, step_m, width_m, "left")
    q = initial_qpos(model, ik, feet, pitch_deg, height_m, psi_deg)
    nominal = q[ik.qadr].copy()
    front, rear = feet["left"][0], feet["right"][0]
    # The plan: whole-body poses every 50 ms (the shift, the unloading, the lift, the hold), linearly interpolated.
    dt_key = 0.05
    keys, shares = [q.copy()], [{"left": 0.5, "right": 0.5}]
    n_shift = int(shift_s / dt_key)
    ik.set(q)
    c_start = ik.com()[:2].copy()
    for i in range(1, n_shift + 1):
        s = i / n_shift
        s = s * s * (3 - 2 * s)
        target = c_start + (front[:2] - c_start) * s
        q = ik.solve(q, feet, target, height_m, 0.0, math.radians(pitch_deg), nominal=nominal, iterations=8)
        along = (ik.com()[:2] - rear[:2]) @ (front[:2] - rear[:2]) / np.sum((front[:2] - rear[:2]) ** 2)
        keys.append(q.copy())
        shares.append({"left": float(np.clip(along, 0, 1)), "right": float(np.clip(1 - along, 0, 1))})
    planned_margin = ik.sole_margin("left")
    com_hold = ik.com()[:2].copy()
    last = shares[-1]["left"]
    n_unload = int(unload_s / dt_key)
    for i in range(1, n_unload + 1):  # unload the rear foot entirely before it lifts
        s = i / n_unload
        s = s * s * (3 - 2 * s)
        keys.append(q.copy())
        shares.append({"left": last + (1.0 - last) * s, "right": (1.0 - last) * (1 - s)})
    n_lift = int(lift_s / dt_key)
    for i in range(1, n_lift + 1):
        s = i / n_lift
        s = s * s * (3 - 2 * s)
        lifted = {"left": feet["left"], "right": (rear + np.array([0.0, 0.0, lift_m * s]), feet["right"][1])}
        q = ik.solve(q, lifted, com_hold, height_m, 0.0, math.radians(pitch_deg), nominal=nominal, iterations=8)
        keys.append(q.copy())
        shares.append({"left": 1.0, "right": 0.0})
    for i in range(int(hold_s / dt_key)):
        keys.append(q.copy())
        shares.append({"left": 1.0, "right": 0.0})
    keys = np.array(keys)
    offsets = np.array([sag.offsets(k, sh) if compensate else np.zeros(10) for k, sh in zip(keys, shares)])
    targets = keys[:, ik.qadr] + offsets
    lo, hi = model.jnt_range[ik.hinges, 0], model.jnt_range[ik.hinges, 1]

    data = mj.MjData(model)
    data.qpos[:] = keys[0]
    data.ctrl[:] = np.clip(targets[0], lo, hi)
    mj.mj_forward(model, data)
    torso = model.body("torso").id
    floor = model.geom("floor").id
    feet_geoms = {model.geom("left_foot").id, model.geom("right_foot").id}
    control_dt, sub = 0.01, 10
    n_ticks = int((len(keys) - 1) * dt_key / control_dt) + 50
    inside = ticks = 0
    fell = False
    prev_vel = None
    margins = []
    for k in range(n_ticks):
        t = k * control_dt
        s = min(t / dt_key, len(keys) - 1.0)
        j = min(int(s), len(keys) - 2)
        a = s - j
        data.ctrl[:] = np.clip((1 - a) * targets[j] + a * targets[j + 1], lo, hi)
        mj.mj_step(model, data, sub)
        mj.mj_subtreeVel(model, data)
        com = data.subtree_com[torso].copy()
        vel = data.subtree_linvel[torso].copy()
        if prev_vel is not None:
            p = zmp.cart_table_zmp(com, (vel - prev_vel) / control_dt)
            pts = []
            f6 = np.zeros(6)
            for i in range(data.ncon):
                c = data.contact[i]
                if {c.geom1, c.geom2} & {floor} and {c.geom1, c.geom2} & feet_geoms:
                    mj.mj_contactForce(model, data, i, f6)
                    if f6[0] > 0:
                        pts.append(c.pos[:2].copy())
            hull = zmp.convex_hull(np.array(pts)) if pts else np.zeros((0, 2))
            ok = len(hull) >= 3 and zmp.signed_margin(p, hull) >= 0.0
            inside += ok
            if trace and not ok:
                print(f"  out t={t:.2f} hull {len(hull)} margin "
                      f"{zmp.signed_margin(p, hull) * 1000 if len(hull) >= 3 else float('nan'):+.1f} mm "
                      f"acc {np.round((vel - prev_vel) / control_dt, 2)}")
            ticks += 1
        prev_vel = vel
        ik.d.qpos[:] = data.qpos
        mj.mj_kinematics(model, ik.d)
        mj.mj_comPos(model, ik.d)
        margins.append(ik.sole_margin("left"))
        if trace and k % 25 == 0:
            print(f"t={t:.2f} margin {margins[-1]*1000:+.1f} planned-key-margin "
                  f"{_key_margin(ik, keys[j]) * 1000:+.1f} z {data.xpos[torso, 2]:.3f} rear-foot "
                  f"{np.min(_box_corners_z(model, data, 'right_foot'))*1000:.0f} mm, err(deg) "
                  f"{np.round(np.degrees(data.qpos[ik.qadr] - keys[j][ik.qadr]), 1)}")
        if data.xpos[torso, 2] < FALL_HEIGHT:
            fell = True
            break
        for i in range(data.ncon):
            c = data.contact[i]
            if floor in (c.geom1, c.geom2) and not ({c.geom1, c.geom2} & feet_geoms):
                fell = True
        if fell:
            break
    rear_z = float(np.min(_box_corners_z(model, data, "right_foot")))
    tilt = math.degrees(math.acos(min(1.0, data.site_xmat[ik.sole["left"]][8])))
    return {"planned_margin_mm": planned_margin * 1000, "fell": fell, "t_end_s": k * control_dt,
            "final_margin_mm": margins[-1] * 1000, "min_margin_mm": min(margins) * 1000,
            "rear_foot_up_mm": rear_z * 1000, "front_sole_tilt_deg": tilt, "zmp_inside_ratio": inside / max(ticks, 1)}


def _key_margin(ik, qpos):
    saved = ik.d.qpos.copy()
    ik.set(qpos)
    out = ik.sole_margin("left")
    ik.set(saved)
    return out


def _box_corners_z(model, data, geom: str) -> np.ndarray:
    gid = model.geom(geom).id
    rot = data.geom_xmat[gid].reshape(3, 3)
    size = model.geom_size[gid]
    corners = np.array([[sx, sy, -1.0] for sx in (-1, 1) for sy in (-1, 1)]) * size
    return data.geom_xpos[gid][2] + corners @ rot[2]
