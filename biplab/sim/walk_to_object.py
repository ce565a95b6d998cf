"""The walk-to-object domain: the paper's biped, an arena of objects, and the task of walking to one of them.

Laid out like dm_control's suite domains: the MJCF beside the module, a ``Physics`` subclass of named accessors, a
``Task`` that is a function of physics only and takes all randomness through ``random``, and a tagged registry.
The action is the joint position references in degrees (paper convention, ``body.joint_names(variant)``) that the
compliant servos of eq. (1) track; walking controllers live outside the task (``biplab.sim.controllers``).
"""

from __future__ import annotations

import collections
import dataclasses
import math
import os

import mujoco as mj
import numpy as np
from dm_control import mujoco
from dm_control.mujoco import wrapper
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
from dm_env import specs

from biplab.sim import body, zmp

_XML_PATH = os.path.join(os.path.dirname(__file__), "biped.xml")
CONTROL_TIMESTEP = 0.01  # s: the control tick; biped.xml's physics step is 1 ms (10 a tick); ``timestep_s`` sets
# another (``check_timestep``)
DEFAULT_TIME_LIMIT = float("inf")  # the scripted walk and the experiment decide when to stop
FALL_HEIGHT = 0.55  # m: torso origin (hip line) below this counts as a fall; walking keeps it near 0.78 m
TARGET_REACHED_M = 0.5  # m: a stop this close to the target (torso floor projection to object centre) reaches it

OBJECT_LABELS = ("red_cube", "red_ball", "blue_cube", "green_cylinder")
FOOT_GEOMS = ("left_foot", "right_foot")

SUITE = containers.TaggedTasks()
_RK4 = int(mj.mjtIntegrator.mjINT_RK4)  # as an int: comparing with the enum costs a microsecond a step


def build_spec(variant: str = "10dof", design: body.Design | None = None,
               timestep_s: float | None = None) -> mj.MjSpec:
    """Return the model of a body variant as a ``mujoco.MjSpec`` (MuJoCo's model-editing API).

    ``biped.xml`` is the paper's 10-DOF body; ``design`` (default ``body.DESIGN``) sets the choices the paper leaves
    open (hip spacing, masses, link radii). The 12-DOF variant adds an ankle roll joint, servo and angle sensor per
    leg after ankle pitch; the roll axis is the sole's long axis (the foot is mounted 10 deg toes-up).
    ``timestep_s`` replaces ``biped.xml``'s 1 ms physics step (``check_timestep``: a whole number of steps a control
    tick).
    """
    body.check_variant(variant)
    design = design or body.DESIGN
    spec = mj.MjSpec.from_file(_XML_PATH)
    if timestep_s is not None:
        spec.option.timestep = check_timestep(timestep_s, design.sole_timeconst_s)
    for leg in body.LEGS:
        side = 1.0 if leg == "left" else -1.0
        spec.body(f"{leg}_thigh").pos = [0.0, side * design.hip_offset_m, 0.0]
        for part, mass, radius in (("thigh", design.thigh_kg, design.thigh_radius_m),
                                   ("shank", design.shank_kg, design.shank_radius_m),
                                   ("foot", design.foot_kg, None)):
            geom = spec.geom(f"{leg}_{part}")
            geom.mass = mass
            if part == "foot":
                geom.solref = [design.sole_timeconst_s, 1.0]
            if radius is not None:
                geom.size[0] = radius
        if design.foot_mount_yaw_deg:  # the sole frame: the 10-deg toes-up mount, then the sole turned out
            frame = spec.frame(f"{leg}_sole_frame")
            mount, turn, quat = np.zeros(4), np.zeros(4), np.zeros(4)
            mj.mju_axisAngle2Quat(mount, np.array([0.0, -1.0, 0.0]), math.radians(body.FOOT_MOUNT_DEG))
            mj.mju_axisAngle2Quat(turn, np.array([0.0, 0.0, 1.0]), math.radians(side * design.foot_mount_yaw_deg))
            mj.mju_mulQuat(quat, mount, turn)
            frame.alt.type = mj.mjtOrientation.mjORIENTATION_QUAT
            frame.quat = quat
    spec.geom("torso").mass = design.torso_kg
    if variant == "12dof":
        lo, hi = body.ANKLE_ROLL_RANGE
        for leg in body.LEGS:
            spec.body(f"{leg}_foot").add_joint(name=f"{leg}_ankle_roll", type=mj.mjtJoint.mjJNT_HINGE,
                                               axis=[0.9848, 0.0, 0.1736], range=[lo, hi])
            spec.add_sensor(name=f"{leg}_ankle_roll_angle", type=mj.mjtSensor.mjSENS_JOINTPOS,
                            objtype=mj.mjtObj.mjOBJ_JOINT, objname=f"{leg}_ankle_roll")
        # Servos in joint order (the action is laid out by joint): re-add them with the ankle rolls in place.
        servos = {a.name: (a.gainprm[0], -a.biasprm[2], list(a.forcerange)) for a in spec.actuators}
        for a in list(spec.actuators):
            spec.delete(a)
        for name in body.joint_names(variant):
            kp, kv, force = servos.get(name, servos[name.replace("roll", "pitch")])
            act = spec.add_actuator(name=name, target=name, trntype=mj.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=kp, kv=kv)
            act.forcerange = force
            act.forcelimited = mj.mjtLimited.mjLIMITED_TRUE
        spec.modelname = "biplab_biped12"
    return spec


def get_model_and_assets(variant: str = "10dof", design: body.Design | None = None) -> tuple[str, dict]:
    """Return the MJCF string of a body variant (``build_spec``) and its (empty) asset dict."""
    return build_spec(variant, design).to_xml(), {}


def check_timestep(timestep_s: float, sole_timeconst_s: float = body.DESIGN.sole_timeconst_s) -> float:
    """Return ``timestep_s`` (s) if it is a physics step the control tick holds a whole number of times and at most
    half the soles' contact time constant (below that MuJoCo silently stiffens the contact); else raise
    ValueError."""
    n = CONTROL_TIMESTEP / timestep_s if isinstance(timestep_s, (int, float)) and timestep_s > 0 else math.nan
    if not (math.isfinite(n) and abs(n - round(n)) < 1e-9 and round(n) >= 1):
        raise ValueError(f"physics timestep must divide the {CONTROL_TIMESTEP * 1000:g} ms control tick into whole "
                         f"steps, got {timestep_s!r} s")
    if timestep_s > sole_timeconst_s / 2 + 1e-12:
        raise ValueError(f"physics timestep must be at most half the soles' contact time constant "
                         f"({sole_timeconst_s / 2 * 1000:g} ms), got {timestep_s!r} s")
    return float(timestep_s)


def make_physics(variant: str = "10dof", design: body.Design | None = None,
                 timestep_s: float | None = None) -> "Physics":
    """Return the ``Physics`` of a body variant, compiled from its spec (no XML round trip)."""
    return Physics.from_model(wrapper.MjModel(build_spec(variant, design, timestep_s).compile()))


@dataclasses.dataclass(frozen=True)
class ModelIndices:
    """Every name -> index lookup the accessors need, resolved once per compiled model (``Physics.indices``).

    Addresses that are consecutive are slices (numpy views, no gather); ``of`` builds them with
    ``mujoco.mj_name2id`` on the model, so they hold for that model only: ``Physics`` rebuilds them whenever
    dm_control (re)loads a model.
    """

    joint_names: tuple[str, ...]  # the actuated hinges, MJCF order
    qpos: slice | np.ndarray  # their qpos addresses
    qvel: slice | np.ndarray  # their dof addresses
    torso: int  # body id of the torso (the robot's root)
    floor: int  # geom id
    feet: dict[int, str]  # foot geom id -> leg
    foot_body: tuple[int, ...]  # body ids of the feet, ``body.LEGS`` order
    robot_geoms: frozenset[int]  # geoms of the robot's bodies
    non_foot_geoms: frozenset[int]  # robot geoms other than the soles
    object_geom: dict[str, int]  # object label -> its geom id
    mocap: tuple[int, ...]  # mocap ids of the objects, ``OBJECT_LABELS`` order
    gyro: slice  # sensordata of the torso IMU's gyro
    accel: slice  # ... and accelerometer
    touch: slice | np.ndarray  # the eight sole load cells: left then right, toe_out, toe_in, heel_out, heel_in

    @classmethod
    def of(cls, model: mj.MjModel) -> "ModelIndices":
        """Resolve the indices on a compiled ``mujoco.MjModel``; KeyError names a missing element."""
        def ident(kind: mj.mjtObj, name: str) -> int:
            i = mj.mj_name2id(model, kind, name)
            if i < 0:
                raise KeyError(f"the model has no {kind.name[6:].lower()} named {name!r}")
            return i

        body_id = lambda name: ident(mj.mjtObj.mjOBJ_BODY, name)  # noqa: E731
        geom_id = lambda name: ident(mj.mjtObj.mjOBJ_GEOM, name)  # noqa: E731
        hinges = [j for j in range(model.njnt) if model.jnt_type[j] == int(mj.mjtJoint.mjJNT_HINGE)]
        torso = body_id("torso")
        robot = frozenset(g for g in range(model.ngeom) if model.body_rootid[model.geom_bodyid[g]] == torso)
        feet = {geom_id(name): leg for name, leg in zip(FOOT_GEOMS, body.LEGS)}

        def sensor(name: str) -> slice:
            sid = ident(mj.mjtObj.mjOBJ_SENSOR, name)
            adr = int(model.sensor_adr[sid])
            return slice(adr, adr + int(model.sensor_dim[sid]))

        touch = [sensor(f"{leg}_touch_{corner}").start for leg in body.LEGS
                 for corner in ("toe_out", "toe_in", "heel_out", "heel_in")]
        return cls(
            joint_names=tuple(mj.mj_id2name(model, mj.mjtObj.mjOBJ_JOINT, j) for j in hinges),
            qpos=_as_slice([int(model.jnt_qposadr[j]) for j in hinges]),
            qvel=_as_slice([int(model.jnt_dofadr[j]) for j in hinges]),
            torso=torso,
            floor=geom_id("floor"),
            feet=feet,
            foot_body=tuple(body_id(f"{leg}_foot") for leg in body.LEGS),
            robot_geoms=robot,
            non_foot_geoms=robot - set(feet),
            object_geom={label: geom_id(label) for label in OBJECT_LABELS},
            mocap=tuple(int(model.body_mocapid[body_id(label)]) for label in OBJECT_LABELS),
            gyro=sensor("torso_gyro"),
            accel=sensor("torso_accel"),
            touch=_as_slice(touch),
        )


def _as_slice(addresses: list[int]) -> slice | np.ndarray:
    """Return consecutive addresses as a slice, others as an index array (both select the same elements)."""
    if addresses and addresses == list(range(addresses[0], addresses[0] + len(addresses))):
        return slice(addresses[0], addresses[0] + len(addresses))
    return np.array(addresses, dtype=int)


class Physics(mujoco.Physics):
    """Physics with named accessors for the biped, its feet and the arena objects."""

    def _reload_from_data(self, data) -> None:
        # dm_control's hook for a (re)loaded model (its suite's quadruped.Physics caches there too): every
        # name -> index lookup is resolved here, once per model, so the per-tick accessors only index arrays.
        super()._reload_from_data(data)
        self._raw = data.ptr  # the raw mujoco.MjData: per-tick accessors skip dm_control's attribute wrappers
        self._raw_model = data.model.ptr
        self._idx = ModelIndices.of(self._raw_model)
        # Views of the fixed-size arrays the accessors read (the data's buffer never moves; the contact arrays,
        # which live in its arena and change length, are read afresh each time).
        raw = self._raw
        self._qpos, self._qvel, self._sensordata, self._userdata = raw.qpos, raw.qvel, raw.sensordata, raw.userdata
        self._xpos, self._xquat, self._xmat, self._mocap_pos = raw.xpos, raw.xquat, raw.xmat, raw.mocap_pos
        self._subtree_com, self._subtree_linvel = raw.subtree_com, raw.subtree_linvel
        self._warning_counts = raw.warning.number  # a view: MuJoCo counts each warning here
        self._options = self._raw_model.opt  # a view of the model's options (read live: they may be changed)
        self._forces_at = None  # the instant (time, qpos) the contact forces were last solved for
        self._scratch = None  # a data copy the contact forces are solved in
        self._contacts_at = None  # the instant foot_contacts was last read at, and what it read
        self._contacts: list = []

    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` physics steps with the MuJoCo calls of dm_control's ``Physics.step``.

        With ``legacy_step`` (dm_control's default) and a non-RK4 integrator that is mj_step2, mj_step(nstep - 1),
        mj_step1, which keeps the position and velocity stages of the new state up to date. Its check for new MuJoCo
        warnings runs inline instead of through a context manager on every step; a new warning is handed to
        dm_control's own ``check_invalid_state``, so it raises ``PhysicsError`` (or logs inside
        ``suppress_physics_errors``) with dm_control's message. Any other setting is left to dm_control.
        """
        if not self.legacy_step or self._options.integrator == _RK4:
            super().step(nstep)
            return
        model, data, counts = self._raw_model, self._raw, self._warning_counts
        before = counts.tolist()
        mj.mj_step2(model, data)
        if nstep > 1:
            mj.mj_step(model, data, nstep - 1)
        mj.mj_step1(model, data)
        if counts.tolist() != before:  # counts only grow within a step
            after = counts.copy()
            counts[:] = before
            with self.check_invalid_state():  # sees the same new warnings and reports them as dm_control does
                counts[:] = after

    @property
    def indices(self) -> ModelIndices:
        """The model's name -> index lookups (ids and addresses into the raw ``mujoco`` arrays)."""
        return self._idx

    # --- joints ---------------------------------------------------------------------------------------------
    def joint_names(self) -> tuple[str, ...]:
        """Return the actuated joints in MJCF order (``body.joint_names(variant)``)."""
        return self._idx.joint_names

    def joint_angle_array(self) -> np.ndarray:
        """Return the joint angles in degrees (paper convention, ``joint_names()`` order)."""
        return np.degrees(self._qpos[self._idx.qpos])

    def joint_angles(self) -> dict[str, float]:
        """Return the joint angles in degrees by joint name (paper convention)."""
        return dict(zip(self.joint_names(), self.joint_angle_array().tolist()))

    def joint_velocity_array(self) -> np.ndarray:
        """Return the joint velocities in deg/s."""
        return np.degrees(self._qvel[self._idx.qvel])

    def hip_offset(self) -> float:
        """Return the lateral distance of each hip joint from the torso's mid-plane (m), from the model."""
        return float(self.model.body_pos[self.model.name2id("left_thigh", "body"), 1])

    # --- torso ----------------------------------------------------------------------------------------------
    def torso_position(self) -> np.ndarray:
        """Return the torso frame origin (the hip line's midpoint) in world coordinates (m)."""
        return self._xpos[self._idx.torso].copy()

    def torso_quaternion(self) -> np.ndarray:
        """Return the torso orientation as a unit quaternion (w, x, y, z)."""
        return self._xquat[self._idx.torso].copy()

    def torso_rotation(self) -> np.ndarray:
        """Return the torso rotation matrix (3, 3), columns the torso axes in world coordinates."""
        return self._xmat[self._idx.torso].reshape(3, 3).copy()

    def torso_upright(self) -> float:
        """Return the world z component of the torso's z axis: 1 upright, 0 lying."""
        return float(self._xmat[self._idx.torso, 8])

    def torso_yaw(self) -> float:
        """Return the heading of the torso's x axis in the floor plane (rad)."""
        xm = self._xmat[self._idx.torso]
        return math.atan2(xm[3], xm[0])

    def torso_pitch_roll(self) -> tuple[float, float]:
        """Return the torso's forward pitch and its lateral tilt toward its left (rad), heading removed."""
        xm = self._xmat[self._idx.torso]
        yaw = math.atan2(xm[3], xm[0])
        c, s = math.cos(yaw), math.sin(yaw)
        up_fwd = xm[2] * c + xm[5] * s  # torso z axis along the heading
        up_left = -xm[2] * s + xm[5] * c
        return math.asin(max(-1.0, min(1.0, up_fwd))), math.asin(max(-1.0, min(1.0, up_left)))

    def torso_height(self) -> float:
        """Return the height of the torso origin (hip line) above the floor (m)."""
        return float(self._xpos[self._idx.torso, 2])

    def gyro(self) -> np.ndarray:
        """Return the torso IMU's angular velocity in its own frame (rad/s)."""
        return self._sensordata[self._idx.gyro].copy()

    def accelerometer(self) -> np.ndarray:
        """Return the torso IMU's specific force in its own frame (m/s^2)."""
        return self._sensordata[self._idx.accel].copy()

    def foot_touch(self) -> np.ndarray:
        """Return the eight sole load-cell readings (N): left then right, toe_out, toe_in, heel_out, heel_in."""
        return self._sensordata[self._idx.touch].copy()

    # --- whole body -----------------------------------------------------------------------------------------
    def center_of_mass(self) -> np.ndarray:
        """Return the robot's centre of mass (m)."""
        return self._subtree_com[self._idx.torso].copy()

    def center_of_mass_velocity(self) -> np.ndarray:
        """Return the robot's centre-of-mass velocity (m/s), from the free joint's linear momentum."""
        mj.mj_subtreeVel(self._raw_model, self._raw)  # fills subtree_linvel; cheap, and needs no sensor
        return self._subtree_linvel[self._idx.torso].copy()

    # --- contacts -------------------------------------------------------------------------------------------
    def _contact_data(self):
        """The data to read contact forces from: a scratch copy with the forces of the current contacts.

        dm_control's step ends with ``mj_step1``: the contacts are those of the new state, but ``efc_force`` is
        still the previous solve's, laid out for the previous contacts, so where the contact set changed it is
        stale or uninitialised memory. The skipped forward stages (actuation, acceleration, constraint) run on a
        copy, once per simulated instant, so that nothing the controllers read changes.
        """
        data = self._raw
        instant = (data.time, data.qpos.tobytes())  # time alone repeats after a reset
        if self._forces_at != instant:
            if self._scratch is None:
                self._scratch = mj.MjData(self._raw_model)
            mj.mj_copyData(self._scratch, self._raw_model, data)
            mj.mj_forwardSkip(self._raw_model, self._scratch, mj.mjtStage.mjSTAGE_VEL, 1)
            self._forces_at = instant
        return self._scratch

    def foot_contacts(self) -> list[tuple[str, np.ndarray, float]]:
        """Return (leg, world point, normal force N) for every foot-floor contact.

        Read once per simulated instant (the key of ``_contact_data``): the walker and the experiment loop ask
        several times a tick, and nothing they read changes within the instant."""
        return [(leg, pos.copy(), force) for leg, pos, force in self._foot_contacts_now()]

    def _foot_contacts_now(self) -> list[tuple[str, np.ndarray, float]]:
        """``foot_contacts`` of this instant, read at most once (its arrays are the cache's: not for callers)."""
        data = self._raw
        instant = (data.time, data.qpos.tobytes())
        if self._contacts_at != instant:
            self._contacts = self._read_foot_contacts()
            self._contacts_at = instant
        return self._contacts

    def foot_loads(self) -> dict[str, float]:
        """Return each foot's summed normal contact force with the floor (N), in ``body.LEGS`` order."""
        loads = {leg: 0.0 for leg in body.LEGS}
        for leg, _, force in self._foot_contacts_now():
            loads[leg] += force
        return loads

    def _read_foot_contacts(self) -> list[tuple[str, np.ndarray, float]]:
        data = self._raw
        ncon = data.ncon
        if ncon == 0:
            return []
        forces = self._contact_data()
        floor, feet, model = self._idx.floor, self._idx.feet, self._raw_model
        contact = data.contact
        geoms = contact.geom[:ncon].tolist()
        pos = contact.pos[:ncon]
        out = []
        force = np.zeros(6)
        for i, (a, b) in enumerate(geoms):  # a handful of contacts: a plain loop over raw arrays
            if a == floor:
                leg = feet.get(b)
            elif b == floor:
                leg = feet.get(a)
            else:
                continue
            if leg is None:
                continue
            mj.mj_contactForce(model, forces, i, force)  # contact frame: force[0] is the normal force
            out.append((leg, pos[i].copy(), float(force[0])))
        return out

    def feet_in_contact(self) -> dict[str, bool]:
        """Return whether each foot touches the floor."""
        legs = {leg for leg, _, f in self.foot_contacts() if f > 0.0}
        return {leg: leg in legs for leg in body.LEGS}

    def zmp(self) -> np.ndarray | None:
        """Return the ZMP measured as the centre of pressure of the foot contact forces (x, y), or None."""
        contacts = self.foot_contacts()
        if not contacts:
            return None
        return zmp.centre_of_pressure(np.array([p for _, p, _ in contacts]), np.array([f for _, _, f in contacts]))

    def support_polygon(self) -> np.ndarray:
        """Return the convex hull (K, 2) of the foot-floor contact points, counter-clockwise."""
        contacts = [(float(p[0]), float(p[1])) for _, p, f in self._foot_contacts_now() if f > 0.0]
        if not contacts:
            return np.zeros((0, 2))
        return zmp.convex_hull_xy(contacts)

    def foot_poses(self) -> dict[str, tuple[np.ndarray, float]]:
        """Return each foot's ankle position (m) and yaw (rad)."""
        out = {}
        for leg, b in zip(body.LEGS, self._idx.foot_body):
            xm = self._xmat[b]
            out[leg] = (self._xpos[b].copy(), math.atan2(xm[3], xm[0]))
        return out

    def stray_contact(self) -> tuple[str, str] | None:
        """Return the first contact of the robot other than a foot on the floor, as (robot geom, other geom)
        names: a foot or shank against an object, one leg against the other, anything but a foot on the floor;
        None if there is none."""
        data = self._raw
        ncon = data.ncon
        if ncon == 0:
            return None
        floor, robot, non_foot = self._idx.floor, self._idx.robot_geoms, self._idx.non_foot_geoms
        for a, b in data.contact.geom[:ncon].tolist():  # a handful of contacts: a plain loop is cheapest
            if a not in robot:
                a, b = b, a
            if a in robot and (b != floor or a in non_foot):
                return self.model.id2name(a, "geom"), self.model.id2name(b, "geom")
        return None

    def non_foot_floor_contact(self) -> bool:
        """Return True when any robot geom other than a foot touches the floor."""
        data = self._raw
        ncon = data.ncon
        if ncon == 0:
            return False
        floor, non_foot = self._idx.floor, self._idx.non_foot_geoms
        for a, b in data.contact.geom[:ncon].tolist():  # a handful of contacts: a plain loop is cheapest
            if (a == floor and b in non_foot) or (b == floor and a in non_foot):
                return True
        return False

    def touching(self, label: str) -> bool:
        """Return True when any robot geom touches the object ``label``."""
        gid = self._idx.object_geom.get(label)
        if gid is None:
            raise ValueError(f"label must be one of {OBJECT_LABELS}, got {label!r}")
        data = self._raw
        ncon = data.ncon
        if ncon == 0:
            return False
        robot = self._idx.robot_geoms
        for a, b in data.contact.geom[:ncon].tolist():
            if (a == gid and b in robot) or (b == gid and a in robot):
                return True
        return False

    def fell(self) -> bool:
        """Return True on a fall: a non-foot geom on the floor, or the torso below ``FALL_HEIGHT``."""
        return self.torso_height() < FALL_HEIGHT or self.non_foot_floor_contact()

    # --- arena ----------------------------------------------------------------------------------------------
    def object_positions(self) -> dict[str, np.ndarray]:
        """Return each object's centre in world coordinates (m), by label."""
        return {label: self._mocap_pos[mid].copy() for label, mid in zip(OBJECT_LABELS, self._idx.mocap)}

    def set_object_position(self, label: str, xy: tuple[float, float]) -> None:
        """Move object ``label`` (a kinematic prop, not the robot) to floor position ``xy``."""
        mid = self._idx.mocap[OBJECT_LABELS.index(label)]
        half_height = _object_half_height(self, label)
        self._mocap_pos[mid] = (xy[0], xy[1], half_height)

    def target_label(self) -> str:
        """Return the label of the current target object."""
        return OBJECT_LABELS[int(self._userdata[0])]

    def set_target(self, label: str) -> None:
        """Make ``label`` the target object (stored in the simulation state)."""
        if label not in OBJECT_LABELS:
            raise ValueError(f"target must be one of {OBJECT_LABELS}, got {label!r}")
        self._userdata[0] = OBJECT_LABELS.index(label)

    def target_position(self) -> np.ndarray:
        """Return the target object's centre in world coordinates (m)."""
        return self._mocap_pos[self._idx.mocap[int(self._userdata[0])]].copy()

    def distance_to_target(self) -> float:
        """Return the floor distance from the torso's projection to the target's centre (m)."""
        target = self._mocap_pos[self._idx.mocap[int(self._userdata[0])]]
        torso = self._xpos[self._idx.torso]
        return math.hypot(target[0] - torso[0], target[1] - torso[1])


def _object_half_height(physics: Physics, label: str) -> float:
    gid = physics.model.name2id(label, "geom")
    gtype = physics.model.geom_type[gid]
    size = physics.model.geom_size[gid]
    return float(size[1] if gtype == 5 else size[0] if gtype == 2 else size[2])  # cylinder, sphere, box


class WalkToObject(base.Task):
    """Stand in the paper's start pose in an arena of objects and walk to the target object.

    The task owns the rules of the approach (dm_control style, in ``after_step``): whoever drives the robot says
    each tick, before ``env.step``, whether it is standing still (``report_standing``; the scripted walker's
    ``standing``). Standing for ``STOP_SETTLE_S`` within ``REACH_M + STOP_MARGIN_M`` of the target is a stop in
    front of it: the stop's distance is appended to ``stop_distances``, it counts in ``reached`` when within
    ``REACH_M``, and the target moves to a new random place ``target_distance_m`` away within
    ``target_bearing_deg`` of the robot's heading (the paper's dynamic environment). A fall tick never counts.
    Nobody reporting standing means the target stays where it is.

    The reward is the progress toward the target: the metres the torso came closer to it during the tick (negative
    when it went away; measured before a move), plus 1 on the tick of a stop that reaches it.
    """

    REACH_M = TARGET_REACHED_M  # a stop this close (torso floor projection to the object's centre) reaches it
    STOP_MARGIN_M = 0.3  # a stop up to this much further counts as a stop in front of the target (not reached)
    STOP_SETTLE_S = 0.5  # standing this long is a stop
    REACH_BONUS = 1.0  # reward on the tick of a stop that reaches the target

    def __init__(self, random=None, variant: str = "10dof", knee_range: str = "table2", target: str | None = None,
                 target_distance_m: tuple[float, float] = (2.0, 4.0), target_bearing_deg: float = 45.0,
                 randomize_lighting: bool = False, start_pose: dict[str, float] | None = None) -> None:
        """Configure the task; ``random`` is a seed or ``numpy.random.RandomState`` (dm_control's convention)."""
        self._ranges = body.joint_ranges(knee_range, variant)  # validates knee_range and variant
        self.variant = variant
        self._joints = body.joint_names(variant)
        # The paper's start pose by default; a caller may override joints (deg), each checked against Table 2.
        self._start = dict(body.start_pose(variant), **body.check_angles(start_pose or {}, "start_pose", knee_range,
                                                                         variant))
        if target is not None and target not in OBJECT_LABELS:
            raise ValueError(f"target must be one of {OBJECT_LABELS} or None, got {target!r}")
        lo, hi = target_distance_m
        if not 0 < lo <= hi:
            raise ValueError(f"target_distance_m must be 0 < low <= high, got {target_distance_m!r}")
        if not 0 <= target_bearing_deg <= 180:
            raise ValueError(f"target_bearing_deg must be in [0, 180], got {target_bearing_deg!r}")
        self.knee_range = knee_range
        self._target = target
        self._distance = (float(lo), float(hi))
        self._bearing = math.radians(target_bearing_deg)
        self._randomize_lighting = bool(randomize_lighting)
        lo_hi = np.array([self._ranges[name] for name in self._joints])
        self._lower, self._upper = lo_hi[:, 0], lo_hi[:, 1]
        self.stop_distances: list[float] = []  # every stop in front of the target, over all episodes (m)
        self.reached = 0  # stops within REACH_M
        self._standing = False  # as last reported
        self._standing_ticks = 0  # control ticks stood in a row (a fall's reset does not restart the count)
        self._last_distance: float | None = None  # distance to the target before this tick (for the reward)
        self._tick = {"progress_m": 0.0, "reached": False}  # what after_step found this tick
        super().__init__(random=random)

    # --- episode --------------------------------------------------------------------------------------------
    def initialize_episode(self, physics: Physics) -> None:
        """Put the robot in the paper's start pose, feet flat on the floor, and scatter the objects."""
        if physics.joint_names() != self._joints:
            raise ValueError(f"the physics has joints {physics.joint_names()}, the task expects variant "
                             f"{self.variant!r}")
        start = self._start
        for name, deg in start.items():
            physics.named.data.qpos[name] = math.radians(deg)
        physics.data.qvel[:] = 0.0
        # Sole tilt = hip - knee + ankle + foot mount (left leg); the paper's start pose makes it 0, so the torso
        # stands upright; another start pose leans the free torso so that the left sole lies flat.
        lean = math.radians(start["left_hip_pitch"] - start["left_knee_pitch"] + start["left_ankle_pitch"]
                            + body.FOOT_MOUNT_DEG)
        physics.named.data.qpos["root"][3:7] = [math.cos(lean / 2), 0.0, math.sin(lean / 2), 0.0]
        physics.named.data.qpos["root"][:3] = [0.0, 0.0, 1.0]
        physics.forward()
        sole = min(_lowest_point(physics, g) for g in FOOT_GEOMS)
        physics.named.data.qpos["root"][2] -= sole - 1e-4
        physics.data.ctrl[:] = np.radians(np.array([start[name] for name in self._joints]))
        self.place_objects(physics, heading=0.0, origin=(0.0, 0.0))
        self._last_distance = None  # set by base.Task.initialize_episode's call of after_step
        if self._randomize_lighting:
            self._randomise_light(physics)
        super().initialize_episode(physics)

    def place_objects(self, physics: Physics, heading: float, origin: tuple[float, float],
                      target: str | None = None) -> None:
        """Pick a target and place every object at a random floor position (the paper's dynamic environment).

        The target goes ``target_distance_m`` away within ``target_bearing_deg`` of ``heading``; the others go
        1.5-6 m away within 70 deg, at least 0.8 m from each other and from the target.
        """
        rnd = self.random
        label = target or self._target or OBJECT_LABELS[rnd.randint(len(OBJECT_LABELS))]
        physics.set_target(label)
        placed = []

        def put(name, dist_range, bearing):
            for _ in range(200):
                r = rnd.uniform(*dist_range)
                a = heading + rnd.uniform(-bearing, bearing)
                xy = (origin[0] + r * math.cos(a), origin[1] + r * math.sin(a))
                if all(math.dist(xy, q) >= 0.8 for q in placed):
                    break
            placed.append(xy)
            physics.set_object_position(name, xy)

        put(label, self._distance, self._bearing)
        for other in OBJECT_LABELS:
            if other != label:
                put(other, (1.5, 6.0), math.radians(70.0))

    def move_target(self, physics: Physics, heading: float, origin: tuple[float, float]) -> None:
        """Move the target to a new random place ``target_distance_m`` away within the bearing of ``heading``
        (``after_step`` does it after a stop in front of the target)."""
        rnd = self.random
        label = physics.target_label()
        others = [p[:2] for name, p in physics.object_positions().items() if name != label]
        for _ in range(200):
            r = rnd.uniform(*self._distance)
            a = heading + rnd.uniform(-self._bearing, self._bearing)
            xy = (origin[0] + r * math.cos(a), origin[1] + r * math.sin(a))
            if all(math.dist(xy, q) >= 0.8 for q in others):
                break
        physics.set_object_position(label, xy)

    def _randomise_light(self, physics: Physics) -> None:
        rnd = self.random
        light = physics.model.name2id("sun", "light")
        direction = np.array([rnd.uniform(-0.6, 0.6), rnd.uniform(-0.6, 0.6), -1.0])
        physics.model.light_dir[light] = direction / np.linalg.norm(direction)
        physics.model.light_diffuse[light] = rnd.uniform(0.35, 0.95) * np.ones(3)

    # --- step -----------------------------------------------------------------------------------------------
    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        """Return the spec of the joint references in degrees (paper convention, Table 2 ranges)."""
        return specs.BoundedArray((len(self._joints),), np.float64, self._lower, self._upper, name="joint_refs_deg")

    def before_step(self, action, physics: Physics) -> None:
        """Send the joint references (deg) to the position servos, clipped to the joint ranges."""
        ref = np.clip(np.asarray(action, dtype=np.float64), self._lower, self._upper)
        physics.data.ctrl[:] = np.radians(ref)

    def report_standing(self, standing: bool) -> None:
        """Say, before ``env.step``, whether the robot stands still this tick (the walker's ``standing``)."""
        self._standing = bool(standing)

    def after_step(self, physics: Physics) -> None:
        """Judge the tick: progress toward the target, and a stop in front of it (which moves the target on)."""
        dist = physics.distance_to_target()
        if self._last_distance is None:  # base.Task.initialize_episode calls it at the reset: no tick yet
            self._last_distance = dist
            return
        self._tick = {"progress_m": self._last_distance - dist, "reached": False}
        if not physics.fell():
            self._standing_ticks = self._standing_ticks + 1 if self._standing else 0
            dt = physics.timestep() * round(CONTROL_TIMESTEP / physics.timestep())
            if self._standing_ticks * dt >= self.STOP_SETTLE_S and dist <= self.REACH_M + self.STOP_MARGIN_M:
                self.stop_distances.append(dist)
                self.reached += dist <= self.REACH_M
                self._tick["reached"] = dist <= self.REACH_M
                self.move_target(physics, physics.torso_yaw(), tuple(physics.torso_position()[:2]))
                self._standing_ticks = 0
                dist = physics.distance_to_target()
        self._last_distance = dist

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        """Return proprioception, IMU, sole load cells and the target's position relative to the torso."""
        obs = collections.OrderedDict()
        obs["joint_angles_deg"] = physics.joint_angle_array()
        obs["joint_velocities_deg_s"] = physics.joint_velocity_array()
        obs["torso_height"] = np.array([physics.torso_height()])
        obs["torso_quaternion"] = physics.torso_quaternion()
        obs["gyro"] = physics.gyro()
        obs["accelerometer"] = physics.accelerometer()
        obs["foot_touch"] = physics.foot_touch()
        target = physics.target_position() - physics.torso_position()
        yaw = physics.torso_yaw()
        c, s = math.cos(yaw), math.sin(yaw)
        obs["target_egocentric"] = np.array([c * target[0] + s * target[1], -s * target[0] + c * target[1]])
        return obs

    def get_reward(self, physics: Physics) -> float:
        """Return the metres come closer to the target this tick, plus ``REACH_BONUS`` on a stop that reaches it."""
        return float(self._tick["progress_m"] + (self.REACH_BONUS if self._tick["reached"] else 0.0))

    def get_termination(self, physics: Physics):
        """End the episode with discount 0 on a fall."""
        return 0.0 if physics.fell() else None

    # --- checkpoints ----------------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The task's state as data: its random state and the approach's counters."""
        return {"random": self.random.get_state(legacy=False), "stop_distances": list(self.stop_distances),
                "reached": self.reached, "standing": self._standing, "standing_ticks": self._standing_ticks,
                "last_distance": self._last_distance, "tick": dict(self._tick)}

    def load_state_dict(self, state: dict) -> None:
        """Restore ``state_dict()``; a missing key raises ValueError."""
        try:
            self.random.set_state(state["random"])
            self.stop_distances = [float(d) for d in state["stop_distances"]]
            self.reached, self._standing = int(state["reached"]), bool(state["standing"])
            self._standing_ticks, self._last_distance = int(state["standing_ticks"]), state["last_distance"]
            self._tick = {k: state["tick"][k] for k in ("progress_m", "reached")}
        except (KeyError, TypeError) as exc:
            raise ValueError(f"task state: {type(exc).__name__}: {exc}") from None

def _lowest_point(physics: Physics, geom: str) -> float:
    """Return the lowest world z of a box geom."""
    gid = physics.model.name2id(geom, "geom")
    rot = physics.data.geom_xmat[gid].reshape(3, 3)
    return float(physics.data.geom_xpos[gid][2] - np.abs(rot[2]) @ physics.model.geom_size[gid])


@SUITE.add("biplab")
def walk_to_object(time_limit: float = DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None,
                   variant: str = "10dof", design: body.Design | None = None, timestep_s: float | None = None,
                   **task_kwargs):
    """Return the walk-to-object environment for a body variant ("10dof", the paper's, or "12dof"); ``timestep_s``
    replaces the 1 ms physics step."""
    task = WalkToObject(random=random, variant=variant, **task_kwargs)  # validates before building physics
    physics = make_physics(variant, design, timestep_s)
    return control.Environment(physics, task, time_limit=time_limit, control_timestep=CONTROL_TIMESTEP,
                               **(environment_kwargs or {}))
