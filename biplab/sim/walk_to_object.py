"""The walk-to-object domain: the paper's biped, an arena of objects, and the task of walking to one of them.

Laid out like dm_control's suite domains: the MJCF beside the module, a ``Physics`` subclass of named accessors, a
``Task`` that is a function of physics only and takes all randomness through ``random``, and a tagged registry.
The action is the joint position references in degrees (paper convention, ``body.joint_names(variant)``) that the
compliant servos of eq. (1) track; walking controllers live outside the task (``biplab.sim.controllers``).
"""

from __future__ import annotations

import collections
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
CONTROL_TIMESTEP = 0.01  # s: 10 physics steps of 1 ms per control tick
DEFAULT_TIME_LIMIT = float("inf")  # the scripted walk and the experiment decide when to stop
FALL_HEIGHT = 0.55  # m: torso origin (hip line) below this counts as a fall; walking keeps it near 0.78 m
TARGET_REACHED_M = 0.5  # m: a stop this close to the target (torso floor projection to object centre) reaches it

OBJECT_LABELS = ("red_cube", "red_ball", "blue_cube", "green_cylinder")
FOOT_GEOMS = ("left_foot", "right_foot")

SUITE = containers.TaggedTasks()


def build_spec(variant: str = "10dof", design: body.Design | None = None) -> mj.MjSpec:
    """Return the model of a body variant as a ``mujoco.MjSpec`` (MuJoCo's model-editing API).

    ``biped.xml`` is the paper's 10-DOF body; ``design`` (default ``body.DESIGN``) sets the choices the paper leaves
    open (hip spacing, masses, link radii). The 12-DOF variant adds an ankle roll joint, servo and angle sensor per
    leg after ankle pitch; the roll axis is the sole's long axis (the foot is mounted 10 deg toes-up).
    """
    body.check_variant(variant)
    design = design or body.DESIGN
    spec = mj.MjSpec.from_file(_XML_PATH)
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


def make_physics(variant: str = "10dof", design: body.Design | None = None) -> "Physics":
    """Return the ``Physics`` of a body variant, compiled from its spec (no XML round trip)."""
    return Physics.from_model(wrapper.MjModel(build_spec(variant, design).compile()))


class Physics(mujoco.Physics):
    """Physics with named accessors for the biped, its feet and the arena objects."""

    def _reload_from_data(self, data) -> None:
        super()._reload_from_data(data)
        self._biplab_idx = None  # the model may have changed: rebuild the index cache on first use
        self._raw = data.ptr  # the raw mujoco.MjData: per-tick accessors skip dm_control's attribute wrappers
        self._forces_at = None  # the instant (time, qpos) the contact forces were last solved for
        self._scratch = None  # a data copy the contact forces are solved in

    # Cached index arrays (ints into raw data arrays) keep per-tick accessors cheap.
    def _indices(self):
        cache = self._biplab_idx
        if cache is None:
            m = self.model
            jid = [j for j in range(m.njnt) if m.jnt_type[j] == 3]  # the actuated hinges, MJCF order
            foot_body = [m.name2id(f"{leg}_foot", "body") for leg in body.LEGS]
            robot_geoms = {i for i in range(m.ngeom) if m.geom_bodyid[i] in self._robot_bodies()}
            cache = {
                "joint_names": tuple(m.id2name(j, "joint") for j in jid),
                "qpos": np.array([m.jnt_qposadr[j] for j in jid]),
                "qvel": np.array([m.jnt_dofadr[j] for j in jid]),
                "torso": m.name2id("torso", "body"),
                "floor": m.name2id("floor", "geom"),
                "feet": {m.name2id(name, "geom"): leg for name, leg in zip(FOOT_GEOMS, body.LEGS)},
                "foot_body": foot_body,
                "robot_geoms": robot_geoms,
                "objects": [m.name2id(label, "body") for label in OBJECT_LABELS],
                "object_geoms": {m.name2id(label, "geom"): label for label in OBJECT_LABELS},
                "mocap": [int(m.body_mocapid[m.name2id(label, "body")]) for label in OBJECT_LABELS],
                "robot_geom_mask": np.isin(np.arange(m.ngeom), sorted(robot_geoms)),
                "non_foot_mask": np.isin(np.arange(m.ngeom), sorted(robot_geoms))
                & ~np.isin(np.arange(m.ngeom), [m.name2id(n, "geom") for n in FOOT_GEOMS]),
                "gyro": _sensor_slice(m, "torso_gyro"),
                "accel": _sensor_slice(m, "torso_accel"),
                "touch": np.array([m.sensor_adr[m.name2id(f"{leg}_touch_{corner}", "sensor")]
                                   for leg in body.LEGS
                                   for corner in ("toe_out", "toe_in", "heel_out", "heel_in")]),
            }
            self._biplab_idx = cache
        return cache

    def _robot_bodies(self) -> set[int]:
        torso = self.model.name2id("torso", "body")
        return {i for i in range(self.model.nbody) if self.model.body_rootid[i] == torso}

    # --- joints ---------------------------------------------------------------------------------------------
    def joint_names(self) -> tuple[str, ...]:
        """Return the actuated joints in MJCF order (``body.joint_names(variant)``)."""
        return self._indices()["joint_names"]

    def joint_angle_array(self) -> np.ndarray:
        """Return the joint angles in degrees (paper convention, ``joint_names()`` order)."""
        return np.degrees(self._raw.qpos[self._indices()["qpos"]])

    def joint_angles(self) -> dict[str, float]:
        """Return the joint angles in degrees by joint name (paper convention)."""
        return dict(zip(self.joint_names(), self.joint_angle_array().tolist()))

    def joint_velocity_array(self) -> np.ndarray:
        """Return the joint velocities in deg/s."""
        return np.degrees(self._raw.qvel[self._indices()["qvel"]])

    def hip_offset(self) -> float:
        """Return the lateral distance of each hip joint from the torso's mid-plane (m), from the model."""
        return float(self.model.body_pos[self.model.name2id("left_thigh", "body"), 1])

    # --- torso ----------------------------------------------------------------------------------------------
    def torso_position(self) -> np.ndarray:
        """Return the torso frame origin (the hip line's midpoint) in world coordinates (m)."""
        return self._raw.xpos[self._indices()["torso"]].copy()

    def torso_quaternion(self) -> np.ndarray:
        """Return the torso orientation as a unit quaternion (w, x, y, z)."""
        return self._raw.xquat[self._indices()["torso"]].copy()

    def torso_rotation(self) -> np.ndarray:
        """Return the torso rotation matrix (3, 3), columns the torso axes in world coordinates."""
        return self._raw.xmat[self._indices()["torso"]].reshape(3, 3).copy()

    def torso_yaw(self) -> float:
        """Return the heading of the torso's x axis in the floor plane (rad)."""
        xm = self._raw.xmat[self._indices()["torso"]]
        return math.atan2(xm[3], xm[0])

    def torso_pitch_roll(self) -> tuple[float, float]:
        """Return the torso's forward pitch and its lateral tilt toward its left (rad), heading removed."""
        xm = self._raw.xmat[self._indices()["torso"]]
        yaw = math.atan2(xm[3], xm[0])
        c, s = math.cos(yaw), math.sin(yaw)
        up_fwd = xm[2] * c + xm[5] * s  # torso z axis along the heading
        up_left = -xm[2] * s + xm[5] * c
        return math.asin(max(-1.0, min(1.0, up_fwd))), math.asin(max(-1.0, min(1.0, up_left)))

    def torso_height(self) -> float:
        """Return the height of the torso origin (hip line) above the floor (m)."""
        return float(self._raw.xpos[self._indices()["torso"], 2])

    def gyro(self) -> np.ndarray:
        """Return the torso IMU's angular velocity in its own frame (rad/s)."""
        return self._raw.sensordata[self._indices()["gyro"]].copy()

    def accelerometer(self) -> np.ndarray:
        """Return the torso IMU's specific force in its own frame (m/s^2)."""
        return self._raw.sensordata[self._indices()["accel"]].copy()

    def foot_touch(self) -> np.ndarray:
        """Return the eight sole load-cell readings (N): left then right, toe_out, toe_in, heel_out, heel_in."""
        return self._raw.sensordata[self._indices()["touch"]].copy()

    # --- whole body -----------------------------------------------------------------------------------------
    def center_of_mass(self) -> np.ndarray:
        """Return the robot's centre of mass (m)."""
        return self._raw.subtree_com[self._indices()["torso"]].copy()

    def center_of_mass_velocity(self) -> np.ndarray:
        """Return the robot's centre-of-mass velocity (m/s), from the free joint's linear momentum."""
        idx = self._indices()["torso"]
        mj.mj_subtreeVel(self.model.ptr, self.data.ptr)  # fills subtree_linvel; cheap, and needs no sensor
        return self._raw.subtree_linvel[idx].copy()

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
                self._scratch = mj.MjData(self.model.ptr)
            mj.mj_copyData(self._scratch, self.model.ptr, data)
            mj.mj_forwardSkip(self.model.ptr, self._scratch, mj.mjtStage.mjSTAGE_VEL, 1)
            self._forces_at = instant
        return self._scratch

    def foot_contacts(self) -> list[tuple[str, np.ndarray, float]]:
        """Return (leg, world point, normal force N) for every foot-floor contact."""
        data = self._raw
        ncon = data.ncon
        if ncon == 0:
            return []
        forces = self._contact_data()
        idx = self._indices()
        floor, feet = idx["floor"], idx["feet"]
        geoms = data.contact.geom[:ncon].tolist()
        pos = data.contact.pos[:ncon]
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
            mj.mj_contactForce(self.model.ptr, forces, i, force)  # contact frame: force[0] is the normal force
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
        contacts = [p[:2] for _, p, f in self.foot_contacts() if f > 0.0]
        if not contacts:
            return np.zeros((0, 2))
        return zmp.convex_hull(np.array(contacts))

    def foot_poses(self) -> dict[str, tuple[np.ndarray, float]]:
        """Return each foot's ankle position (m) and yaw (rad)."""
        idx = self._indices()
        out = {}
        for leg, b in zip(body.LEGS, idx["foot_body"]):
            xm = self._raw.xmat[b]
            out[leg] = (self._raw.xpos[b].copy(), math.atan2(xm[3], xm[0]))
        return out

    def non_foot_floor_contact(self) -> bool:
        """Return True when any robot geom other than a foot touches the floor."""
        data = self.data.ptr
        if data.ncon == 0:
            return False
        idx = self._indices()
        floor, non_foot = idx["floor"], idx["non_foot_mask"]
        for a, b in data.contact.geom[:data.ncon].tolist():  # a handful of contacts: a plain loop is cheapest
            if (a == floor and non_foot[b]) or (b == floor and non_foot[a]):
                return True
        return False

    def touching(self, label: str) -> bool:
        """Return True when any robot geom touches the object ``label``."""
        data = self.data.ptr
        if data.ncon == 0:
            return False
        robot = self._indices()["robot_geom_mask"]
        gid = self.model.name2id(label, "geom")
        for a, b in data.contact.geom[:data.ncon].tolist():
            if (a == gid and robot[b]) or (b == gid and robot[a]):
                return True
        return False

    def fell(self) -> bool:
        """Return True on a fall: a non-foot geom on the floor, or the torso below ``FALL_HEIGHT``."""
        return self.torso_height() < FALL_HEIGHT or self.non_foot_floor_contact()

    # --- arena ----------------------------------------------------------------------------------------------
    def object_positions(self) -> dict[str, np.ndarray]:
        """Return each object's centre in world coordinates (m), by label."""
        idx = self._indices()
        return {label: self._raw.mocap_pos[mid].copy() for label, mid in zip(OBJECT_LABELS, idx["mocap"])}

    def set_object_position(self, label: str, xy: tuple[float, float]) -> None:
        """Move object ``label`` (a kinematic prop, not the robot) to floor position ``xy``."""
        idx = self._indices()
        mid = idx["mocap"][OBJECT_LABELS.index(label)]
        half_height = _object_half_height(self, label)
        self._raw.mocap_pos[mid] = (xy[0], xy[1], half_height)

    def target_label(self) -> str:
        """Return the label of the current target object."""
        return OBJECT_LABELS[int(self.data.userdata[0])]

    def set_target(self, label: str) -> None:
        """Make ``label`` the target object (stored in the simulation state)."""
        if label not in OBJECT_LABELS:
            raise ValueError(f"target must be one of {OBJECT_LABELS}, got {label!r}")
        self.data.userdata[0] = OBJECT_LABELS.index(label)

    def target_position(self) -> np.ndarray:
        """Return the target object's centre in world coordinates (m)."""
        return self._raw.mocap_pos[self._indices()["mocap"][int(self.data.userdata[0])]].copy()

    def distance_to_target(self) -> float:
        """Return the floor distance from the torso's projection to the target's centre (m)."""
        delta = self.target_position()[:2] - self._raw.xpos[self._indices()["torso"], :2]
        return math.hypot(delta[0], delta[1])


def _sensor_slice(model, name: str) -> slice:
    sid = model.name2id(name, "sensor")
    adr = int(model.sensor_adr[sid])
    return slice(adr, adr + int(model.sensor_dim[sid]))


def _object_half_height(physics: Physics, label: str) -> float:
    gid = physics.model.name2id(label, "geom")
    gtype = physics.model.geom_type[gid]
    size = physics.model.geom_size[gid]
    return float(size[1] if gtype == 5 else size[0] if gtype == 2 else size[2])  # cylinder, sphere, box


class WalkToObject(base.Task):
    """Stand in the paper's start pose in an arena of objects and walk to the target object."""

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
        """Move the target to a new random place ``target_distance_m`` away within the bearing of ``heading``."""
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
        """Return 1 within ``TARGET_REACHED_M`` of the target, decaying with distance, times an upright term."""
        # rewards.tolerance(d, bounds=(0, 0.5), margin=3, sigmoid="linear"), written out: it runs every tick.
        near = max(0.0, 1.0 - max(0.0, physics.distance_to_target() - TARGET_REACHED_M) / 3.0)
        upright = (1.0 + physics.data.xmat[physics._indices()["torso"], 8]) / 2.0  # torso z axis . world z
        return float(near * upright)

    def get_termination(self, physics: Physics):
        """End the episode with discount 0 on a fall."""
        return 0.0 if physics.fell() else None


def _lowest_point(physics: Physics, geom: str) -> float:
    """Return the lowest world z of a box geom."""
    gid = physics.model.name2id(geom, "geom")
    rot = physics.data.geom_xmat[gid].reshape(3, 3)
    return float(physics.data.geom_xpos[gid][2] - np.abs(rot[2]) @ physics.model.geom_size[gid])


@SUITE.add("biplab")
def walk_to_object(time_limit: float = DEFAULT_TIME_LIMIT, random=None, environment_kwargs=None,
                   variant: str = "10dof", design: body.Design | None = None, **task_kwargs):
    """Return the walk-to-object environment for a body variant ("10dof", the paper's, or "12dof")."""
    task = WalkToObject(random=random, variant=variant, **task_kwargs)  # validates before building physics
    physics = make_physics(variant, design)
    return control.Environment(physics, task, time_limit=time_limit, control_timestep=CONTROL_TIMESTEP,
                               **(environment_kwargs or {}))
