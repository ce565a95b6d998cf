"""The experiment loop: the one place where the simulator, vision and the joint agents meet.

For each stride count (25, 50, 75, 100 by default) a session starts from fresh Q tables, *learns* for that many
strides and then *executes* as many with the learnt lookup tables, while the biped walks toward the object that
vision locates; when it has stopped in front of it, the object moves and the walk goes on. Everything the loop
produces goes through a ``biplab.record.Sink``.

How learning meets walking. A stride is two walking swing steps, one per leg (turning in place, the closing step
and standing stay with the pattern generator). The walker plans elastic, quasi-static steps (``walker_config``:
``gait.PatternGenerator.plan_static``): a weight shift in double support brings the CoM to rest over the stance
sole, the pattern lifts the swing foot, and the schedule holds there (``plan.hold``) for as long as the swing leg's
agents take, the body still on one foot (sag compensation, the stance ankle's balance, ``biplab.sim.stance``). The
hip, knee and ankle pitch agents then run one episode each, one after the other (``joint_order``, the paper's
hierarchy): the hip swings the lifted leg forward, the knee extends it, the ankle sets the sole (until its turn the
ankle keeps the sole's swing tilt, ``gait.PatternGenerator.swing_ankle``). An episode starts from the measured
angle; its goal is the joint's angle in ``plan.swing_goal``, the pose from which the pattern lowers the foot onto
its foothold. The agent sees the measured angle minus the goal in bins (its lookup table holds one policy for every
stride); each control tick (10 ms) its increment (at most ``max_step_deg``) is how far the joint's servo command
leads its measured angle (plus the servo's sag under the leg's own weight, ``walker.sag_deg``), and nothing else
moves the joint meanwhile; a joint that has reached its goal holds it. When the ankle is done the
walker's ``landing_wait`` hook lets the schedule go on: the pattern lowers the foot and touch-down follows, so a
stride's simulated time depends on the policy. An episode ends at its goal (``end_reason`` goal), by the stuck rule
(the paper's: a joint that has not reached its goal within ``stuck_seconds``, 10 s, is moved on to it at the
largest increment, each such tick counted in ``stuck_moves``; end_reason stuck), or at a fall (the step's episodes
end, fell = true, the robot is reset and the session continues). The stance leg, hip yaw and roll, the ankle rolls
and the balance controllers stay with the walker. ``policies.use`` replaces the agents by a baseline for
``biplab.experiment.ablation``.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from biplab.experiment import checkpoint as session_state
from biplab.experiment.config import ExperimentConfig
from biplab.experiment.trace import StrideRecorder, scene_of
from biplab.experiment.vision_goal import VisionGoal
from biplab.experiment.world import WorldSchedule
from biplab.record import Checkpoint, EpisodeBatch, RunInfo
from biplab.rl import JointAgent
from biplab.rl.config import ticks_in
from biplab.sim import body, gait, load, steering, walker as walker_mod, zmp

PHASES = ("learn", "execute")
# Session i (0-based, in config.strides order) numbers its control ticks from i * STEP_BLOCK, so that every
# session's steps are known without running the ones before it (sessions may run in parallel processes).
STEP_BLOCK = 10_000_000
# A stride reset this many times (falls and the lost rule together) without both legs swinging is stalled: the walker
# cannot walk this body and config, and the run stops with StrideStalled rather than walking on for ever.
MAX_RESETS_PER_STRIDE = 20


class StrideStalled(RuntimeError):
    """A stride that keeps falling or getting lost without both legs swinging (``MAX_RESETS_PER_STRIDE``)."""


@dataclasses.dataclass
class _Episode:
    """One open joint episode inside a swing step."""

    leg: str
    joint: str
    index: int  # the joint's column in the action vector
    goal: float
    start: float
    wall0: float
    steps: list = dataclasses.field(default_factory=list)
    q_rows: list = dataclasses.field(default_factory=list)  # Q(state, .) before each step's update (when traced)
    held: float | None = None  # the goal, held once reached
    command: float | None = None  # the joint's servo command (deg): the measured angle plus its lead and sag
    target: float | None = None  # where the iteration under way moves the joint (deg): its base plus the action
    decision: object = None  # the agent's decision of the iteration under way (None: between iterations)
    iteration_ticks: int = 0  # ticks into the iteration under way
    ticks: int = 0  # ticks since the episode opened (the stuck rule's clock)
    envelope: tuple = (-math.inf, math.inf)  # the targets an action may set (deg): around start and goal
    sim0: float = math.nan  # simulated time when the episode opened
    stuck_moves: int = 0  # ticks the stuck rule moved the joint on after the limit (the agent's episode over)
    closed: bool = False  # its row has been written (a reached episode stays open, held, until the step ends)


@dataclasses.dataclass
class _Stride:
    """What one stride accumulates while it runs: its step's plan and episodes, and the rows it will write."""

    phase: str
    stride: int
    rec: StrideRecorder | None  # the Rerun trace of the stride (None: not traced)
    done_legs: set = dataclasses.field(default_factory=set)  # legs that have swung with their agents
    episodes_rows: list = dataclasses.field(default_factory=list)
    q_rows: list = dataclasses.field(default_factory=list)
    det_rows: list = dataclasses.field(default_factory=list)
    fell: bool = False
    inside: int = 0  # ticks with the ZMP inside the support polygon
    ticks: int = 0
    own_tick: int = 0  # the last tick of one of the stride's own steps (or of a reset): the lost rule's clock
    plan: object = None  # the walker's current step plan
    plan_tick: int = 0  # ticks into it
    open_eps: dict = dataclasses.field(default_factory=dict)  # joint -> _Episode
    schedule: dict = dataclasses.field(default_factory=dict)  # the step's episodes (empty: not a stride's)
    contact: str | None = None  # the stride's first contact other than a foot on the floor ("geom / geom")
    contact_s: float | None = None  # and its simulated time
    lost: bool = False  # the lost rule reset the walk during the stride
    resets: int = 0  # falls and lost-rule resets during the stride


class Session:
    """One stride-count setting: an environment, a walker and six fresh agents."""

    def __init__(self, config: ExperimentConfig, index: int, seed_seq: np.random.SeedSequence, run_id: str,
                 sink) -> None:
        """Build session ``index`` of ``config`` (its environment, walker and agents) from its own seed sequence."""
        n_strides = config.strides[index]
        self.config, self.n_strides, self.run_id, self.sink = config, n_strides, run_id, sink
        env_seed, *agent_seeds = seed_seq.spawn(1 + 2 * len(body.RL_JOINTS))
        self.env = load(seed=int(env_seed.generate_state(1)[0]), variant=config.variant,
                        timestep_s=config.physics_timestep_s)
        self.env.reset()
        self.physics = self.env.physics
        self.dt = self.env.control_timestep()
        self.joints = self.physics.joint_names()
        self.walker = walker_mod.Walker(walker_config(config.obstacle_clearance_m, config.target_clearance_m,
                                                      config.stop_from_feet),
                                         self.dt, config.variant)
        self.walker.reset(self.physics)
        self.walker.landing_wait = self._swing_owner  # a stride's step holds for its swing leg's agents
        self.agents = {}
        for (leg, joint), ss in zip(((leg, joint) for leg in body.LEGS for joint in body.RL_JOINTS), agent_seeds):
            self.agents[(leg, joint)] = JointAgent(config.agent_config(leg, joint, self.dt, n_strides),
                                                   np.random.default_rng(ss), name=f"{leg}_{joint}")
        self.goal_fn = VisionGoal(rate_hz=config.vision_rate_hz, on_plan=config.vision_frames == "step",
                                  relabel=config.vision_relabel, keep_clearer=config.vision_keep_clearer
                                  ) if config.vision else None
        self.task = self.env.task  # it judges the stops in front of the target and moves it on
        self.step = index * STEP_BLOCK  # the next control tick's number (steps.step)
        self.stride_base = 2 * sum(config.strides[:index])  # strides of the sessions before, for the stride timeline
        self.tracing = bool(getattr(sink, "wants_trace", False))
        self.checkpointing = bool(getattr(sink, "wants_checkpoints", True))
        self.falls = 0
        self.lost = 0  # resets by the lost rule (``lost_after_s``; not in the checkpoint: a resumed session counts
        # from 0)
        self.done: tuple[str, int] | None = None  # (phase, stride) of the last stride written
        self.iterations = {phase: {} for phase in PHASES}  # phase -> joint -> iterations per episode
        self.wall = {phase: 0.0 for phase in PHASES}  # wall-clock seconds spent in each phase's strides
        self._carried = None  # joint references of a tick computed at the end of the previous stride
        self._prev_vel = self.physics.center_of_mass_velocity()
        self._frames_seen = 0
        self.world = WorldSchedule(self)  # the config's change of the world, made at its stride
        self._current: _Stride | None = None  # the stride being walked (the walker's landing_wait reads it)
        self.policy = "agent"  # or a baseline of biplab.experiment.policies (the ablation's)
        ranges = body.joint_ranges(variant=config.variant)
        self._range = [ranges[name] for name in self.joints]
        self.stuck_ticks = ticks_in(config.stuck_seconds, self.dt)  # the stuck rule's limit
        self.iteration_ticks = ticks_in(config.iteration_max_s, self.dt)  # an iteration's longest
        self.last_stride_sim_s = 0.0
        self._last_zmp = (0.0, 0.0, False)  # the last tick's cart-table ZMP x, y and whether it was inside

    # --- the walk ---------------------------------------------------------------------------------------------
    def _goal(self):
        if self.goal_fn is None:
            return self.physics.target_position()[:2]
        return self.goal_fn(self.physics, self.walker)

    def _obstacles(self) -> list:
        """What the walker steers around: the other objects where vision last saw them, or where they are."""
        if self.goal_fn is None:
            return steering.true_obstacles(self.physics)
        return self.goal_fn.obstacles(self.physics, self.walker)

    def _zmp(self) -> tuple[float, float, bool | None, np.ndarray, np.ndarray]:
        """The cart-table ZMP (x, y), whether it is inside the support polygon, the CoM and the polygon."""
        vel = self.physics.center_of_mass_velocity()
        com = self.physics.center_of_mass()
        p = zmp.cart_table_zmp(com, (vel - self._prev_vel) / self.dt)
        self._prev_vel = vel
        hull = self.physics.support_polygon()
        if len(hull) == 0:
            return math.nan, math.nan, None, com, hull
        return float(p[0]), float(p[1]), zmp.inside(p, hull), com, hull

    def run_stride(self, phase: str, stride: int) -> dict:
        """Walk until each leg has swung once with its agents in charge; write the stride; return its gait row.

        Each control tick: the walker's reference (``_reference``), a new step's episode schedule (``_new_step``),
        the episode windows opening and closing (``_windows``), the agents' increments (``_act``), the physics step
        and the agents' observations (``_step``), then a fall or a moved target.
        """
        wall0 = time.perf_counter()
        st = self._begin_stride(phase, stride)
        carried, self._carried = self._carried, None
        while len(st.done_legs) < 2:
            if carried is not None:  # the first tick of a step that began as the last stride ended
                ref, carried = carried, None
            else:
                ref = self._reference()
            if self.walker.plan is not st.plan and self._new_step(st, ref):
                break  # both legs have swung: this tick belongs to the next stride
            self._windows(st)
            goals, decisions = self._act(st, ref)
            moves = len(self.task.stop_distances)
            ts, step_no = self._step(st, ref, goals, decisions)
            if ts.last():
                self._fell(st, step_no)
            elif len(self.task.stop_distances) > moves:
                self._target_moved(st, step_no)
            elif st.schedule:
                st.own_tick = st.ticks
            elif (st.ticks - st.own_tick) * self.dt > self.config.lost_after_s:
                self._lost(st, step_no)
        return self._end_stride(st, wall0)

    def _begin_stride(self, phase: str, stride: int) -> "_Stride":
        rec = StrideRecorder(self.stride_base + (self.n_strides if phase == "execute" else 0) + stride) \
            if self.tracing else None
        if rec is not None:
            if stride == 1:
                rec.event(self.step, self.physics.data.time, f"session {self.n_strides}: {phase} phase begins")
            rec.event(self.step, self.physics.data.time, f"session {self.n_strides}: {phase} stride {stride}")
        self.world.begin_stride(self, phase, stride, rec)
        self._current = _Stride(phase, stride, rec)
        return self._current

    def _reference(self) -> np.ndarray:
        """The walker's joint references for this tick, toward the current goal."""
        self.walker.goal = self._goal()
        # The walker reads its obstacles only when it plans a step (clearance_m None: it walks straight).
        if self.walker.plans_next and self.walker.config.clearance_m is not None:
            self.walker.obstacles = self._obstacles()
        return self.walker(self.physics)

    def _new_step(self, st: "_Stride", ref: np.ndarray) -> bool:
        """A new step (or stand) began: close the last step's episodes and schedule the swing leg's; True when
        both legs have now swung (``ref`` is then carried into the next stride, not stepped twice)."""
        self._close(st.open_eps, st.phase, st.stride, st.episodes_rows, st.q_rows, fell=False)
        if st.plan is not None and st.plan.swing_leg in st.schedule.get("legs", ()):
            st.done_legs.add(st.plan.swing_leg)
        st.plan, st.plan_tick, st.open_eps = self.walker.plan, 0, {}
        st.schedule = self._schedule(st.plan, st.done_legs, self.walker.step_length)
        if len(st.done_legs) == 2:
            self._carried = ref
            return True
        return False

    def _windows(self, st: "_Stride") -> None:
        """At the step's hold, open the next joint's episode once the one before it has ended (hip, knee, ankle)."""
        sch = st.schedule
        if (not sch or sch["next"] >= len(sch["order"]) or self.walker.schedule_tick != sch["hold"]
                or not all(ep.closed for ep in st.open_eps.values())):
            return
        joint = sch["order"][sch["next"]]
        sch["next"] += 1
        leg, idx = sch["leg"], sch["index"][joint]
        goal = float(st.plan.swing_goal[idx])
        start = float(self.physics.joint_angle_array()[idx])
        self.agents[(leg, joint)].begin_episode(start - goal, 0.0, st.phase)  # the goal-relative angle
        lo, hi = self._range[idx]
        back, past = self.config.explore_margin_deg, self.config.overshoot_margin_deg  # beyond start, beyond goal
        low, high = (start - back, goal + past) if start <= goal else (goal - past, start + back)
        st.open_eps[joint] = _Episode(leg, joint, idx, goal, start, time.perf_counter(), command=start,
                                      envelope=(max(lo, low), min(hi, high)), sim0=float(self.physics.data.time))

    def _act(self, st: "_Stride", ref: np.ndarray) -> tuple[np.ndarray | None, dict]:
        """Each open episode's joint moves toward its iteration's target: between iterations its agent chooses
        the next action (a step of the target, ``action_deg`` at most); every tick the servo command leads the
        measured angle toward the target by at most ``max_step_deg`` (past the stuck limit the stuck rule moves
        it to the goal instead). A reached joint holds its goal, and until its turn the ankle keeps the sole's
        swing tilt. Returns the goals (traced runs) and this tick's new decisions."""
        goals = np.array(ref, dtype=float) if st.rec is not None else None  # the pattern's reference
        sch = st.schedule
        if not sch or not sch["order"] or self.walker.schedule_tick != sch["hold"]:
            return goals, {}
        angles = self.physics.joint_angle_array()
        decisions = {}
        rate = self.config.max_step_deg
        for joint, ep in st.open_eps.items():
            if goals is not None:
                goals[ep.index] = ep.goal
            if ep.held is not None:
                ref[ep.index] = ep.held
                continue
            angle = float(angles[ep.index])
            if ep.ticks >= self.stuck_ticks and ep.decision is None:  # the stuck rule: straight to the goal
                ep.target = ep.goal
                ep.stuck_moves += 1
            elif ep.decision is None:  # a new iteration
                d = self.agents[(ep.leg, joint)].act(angle - ep.goal)
                decisions[joint] = ep.decision = d
                ep.target = float(np.clip(self._action_base(ep, angle) + d.increment_deg, *ep.envelope))
                ep.iteration_ticks = 0
            lead = min(rate, max(-rate, ep.target - angle))
            ep.command = angle + lead + float(self.walker.sag_deg[ep.index])  # the servo's sag under the leg
            ref[ep.index] = ep.command
        if "ankle" not in st.open_eps:
            idx = sch["index"]
            ref[idx["ankle"]] = self.walker.pg.swing_ankle(sch["leg"], st.plan.swing_goal, angles[idx["hip"]],
                                                           angles[idx["knee"]])
        return goals, decisions

    def _action_base(self, ep: _Episode, angle: float) -> float:
        """Where the next action steps from: the target the last iteration settled at (``step_from_setpoint``),
        else the measured angle (the episode's first iteration, or one that ended unsettled)."""
        if not self.config.step_from_setpoint or ep.target is None:
            return angle
        return ep.target if abs(ep.target - angle) <= self.config.settle_deg else angle

    def _step(self, st: "_Stride", ref: np.ndarray, goals, decisions: dict):
        """Step the physics with ``ref``; an iteration whose joint has settled at its target (or run out of time,
        or met the stuck limit) ends: its agent observes where the joint went; record the tick. Returns the time
        step and the tick's number."""
        physics, rec = self.physics, st.rec
        self.task.report_standing(self.walker.standing)
        ts = self.env.step(ref)
        step_no = self.step
        self.step += 1
        st.plan_tick += 1
        st.ticks += 1
        zx, zy, zin, com, hull = self._zmp()
        self._last_zmp = (zx, zy, zin)
        st.inside += bool(zin)
        angles = physics.joint_angle_array()
        if rec is not None:
            for joint, d in decisions.items():
                st.open_eps[joint].q_rows.append(d.q_values)
        for joint, ep in st.open_eps.items():
            if ep.closed or ep.held is not None:
                continue
            ep.ticks += 1
            d = ep.decision
            if d is None:
                continue
            ep.iteration_ticks += 1
            angle = float(angles[ep.index])
            if not (abs(ep.target - angle) <= self.config.settle_deg or ep.iteration_ticks >= self.iteration_ticks
                    or ep.ticks >= self.stuck_ticks):
                continue
            tr = self._observe(ep, angle, step_no, (zx, zy, zin))
            if rec is not None and d.forced:  # the agent's own rule: in execution a cycle of its lookup table (a
                # state it had left, or one its action did not move it out of), else its dwell limit
                # (the joint first: the viewer's narrow log column shows a line's first 30-odd characters)
                text, level = ((f"{ep.leg} {joint}: lookup cycle broken, moved toward its goal", "INFO")
                               if st.phase == "execute" else (f"stuck rule moved {ep.leg} {joint} on", "WARN"))
                rec.event(step_no, physics.data.time, text, level)
            if tr.reached_goal:
                ep.held = ep.goal
                self._close({joint: ep}, st.phase, st.stride, st.episodes_rows, st.q_rows, fell=False)
        self._stuck(st, angles, step_no)
        if st.contact is None:
            self._contact(st, step_no)
        if rec is not None:
            rec.tick(step_no, physics, angles, ref, goals, com, (zx, zy), hull)
        self._detections(st.phase, st.stride, step_no, st.det_rows, rec)
        return ts, step_no

    def _contact(self, st: "_Stride", step_no: int) -> None:
        """Note the stride's first contact of the robot other than a foot on the floor (``gait.contact``): what a
        fall's cause is found from, often seconds before it (a foot kicking an object, the legs touching)."""
        pair = self.physics.stray_contact()
        if pair is not None:
            st.contact, st.contact_s = " / ".join(pair), float(self.physics.data.time)
            if st.rec is not None:
                st.rec.event(step_no, st.contact_s, f"contact: {st.contact} (the stride's first other than a foot on "
                             f"the floor)", "WARN")

    def _observe(self, ep: _Episode, angle: float, step_no: int, zmp_tick: tuple):
        """End the iteration under way: its agent observes the joint at ``angle``; its row joins the episode's."""
        d, ep.decision = ep.decision, None
        tr = self.agents[(ep.leg, ep.joint)].observe(angle - ep.goal)
        ep.steps.append((len(ep.steps), step_no, self.physics.data.time, d.state, d.action, tr.next_state, angle,
                         ep.goal, tr.reward, d.random_value, d.explored, tr.q_value, *zmp_tick))
        self._last_zmp = zmp_tick
        return tr

    def _stuck(self, st: "_Stride", angles: np.ndarray, step_no: int) -> None:
        """Episodes past the stuck limit: an event when the stuck rule takes over, the end when the joint is there."""
        for joint, ep in st.open_eps.items():
            if ep.closed or ep.held is not None or ep.ticks < self.stuck_ticks or ep.decision is not None:
                continue
            if ep.stuck_moves == 1 and st.rec is not None:
                st.rec.event(step_no, self.physics.data.time, f"stuck rule moved {ep.leg} {joint} on (its goal not "
                             f"reached in {self.config.stuck_seconds:g} s)", "WARN")
            if abs(float(angles[ep.index]) - ep.goal) <= self.config.goal_tolerance_deg:
                ep.held = ep.goal
                self._close({joint: ep}, st.phase, st.stride, st.episodes_rows, st.q_rows, fell=False)

    def _fell(self, st: "_Stride", step_no: int) -> None:
        """A fall: end the step's episodes, count it, start again from the start pose."""
        self.falls += 1
        st.fell = True
        if st.rec is not None:
            touched = f"; the stride's first contact: {st.contact} at {st.contact_s:.2f} s" if st.contact else ""
            st.rec.event(step_no, self.physics.data.time, f"fell (fall {self.falls} of this session{touched}); reset",
                         "WARN")
        self._close(st.open_eps, st.phase, st.stride, st.episodes_rows, st.q_rows, fell=True)
        if st.schedule:  # a stride's step: its joints' episodes end here, opened or not
            for joint in st.schedule["order"][st.schedule["next"]:]:
                self._empty_episode(st.plan.swing_leg, joint, st.phase, st.stride, st.episodes_rows, st.q_rows)
            st.done_legs.add(st.plan.swing_leg)
        self._reset(st)

    def _lost(self, st: "_Stride", step_no: int) -> None:
        """No step of the stride's own for ``lost_after_s``: put the robot back at the start in an arena laid anew
        (the stride goes on; its episodes so far stand), as after a fall but not counted as one."""
        self.lost += 1
        st.lost = True
        if st.rec is not None:
            st.rec.event(step_no, self.physics.data.time, f"lost: no step of the stride's own in "
                         f"{self.config.lost_after_s:g} s (searching: {self.walker.search}); reset", "WARN")
        self._reset(st)

    def _reset(self, st: "_Stride") -> None:
        """Back to the start pose in an arena laid anew (the environment's reset): the walk starts again. A stride
        reset more than ``MAX_RESETS_PER_STRIDE`` times raises ``StrideStalled`` (its strides before stay written)."""
        st.resets += 1
        if st.resets > MAX_RESETS_PER_STRIDE:
            raise StrideStalled(f"session {self.n_strides}: {st.phase} stride {st.stride} was reset {st.resets} "
                                f"times (falls and the lost rule) without both legs swinging; the walker cannot walk "
                                f"this body and config (variant {self.config.variant}, change {self.config.change})")
        self.env.reset()
        self.walker.reset(self.physics)
        if self.goal_fn is not None:
            self.goal_fn.reset()
        self._prev_vel = self.physics.center_of_mass_velocity()
        st.plan, st.open_eps, st.schedule, st.own_tick = self.walker.plan, {}, {}, st.ticks

    def _target_moved(self, st: "_Stride", step_no: int) -> None:
        """The task moved the target on: vision forgets the old one; the event log says how the stop went."""
        if self.goal_fn is not None:
            self.goal_fn.reset()
        if st.rec is not None:
            dist = self.task.stop_distances[-1]
            st.rec.event(step_no, self.physics.data.time, f"stopped {dist:.2f} m from the target "
                         f"({'reached' if dist <= self.task.REACH_M else 'not reached'}); the target moved")

    def _end_stride(self, st: "_Stride", wall0: float) -> dict:
        self.last_stride_sim_s = st.ticks * self.dt
        gait = self._gait_row(st.phase, st.stride, st.inside / max(st.ticks, 1), st.fell)
        gait.update(contact=st.contact, contact_s=st.contact_s, lost=st.lost)
        for row in st.episodes_rows:
            self.iterations[st.phase].setdefault(row["joint"], []).append(row["iterations"])
        self.wall[st.phase] += time.perf_counter() - wall0
        self.done = (st.phase, st.stride)
        self._write(st.phase, st.stride, st.episodes_rows, st.q_rows, st.det_rows, gait, st.rec)
        return gait

    def _schedule(self, plan, done_legs: set, step_length: float) -> dict:
        """The swing leg's episodes of a walking step whose leg has not yet swung in this stride ({} otherwise).

        Only quasi-static steps that walk forward (at least ``MIN_STEP_M``) are strides' steps: turning in place,
        the closing step and standing stay with the pattern generator. The episodes run while the step holds
        (``plan.hold``), one joint after the other in ``joint_order``; with the ``pattern`` policy there are none
        (the pattern swings the leg, on its own schedule).
        """
        if (plan.swing_leg is None or plan.swing_leg in done_legs or step_length < MIN_STEP_M
                or plan.hold is None):
            return {}
        leg = plan.swing_leg
        index = {j: self.joints.index(f"{leg}_{body.RL_DOF[j]}") for j in body.RL_JOINTS}
        order = () if self.policy == "pattern" else tuple(self.config.joint_order)
        return {"legs": (leg,), "leg": leg, "hold": plan.hold, "index": index, "next": 0, "order": order}

    def _swing_owner(self) -> bool | None:
        """Asked by the walker at a step's hold: True while the swing leg's agents still move their joints (the
        body holds still), False once they are done (the pattern lowers the foot), None when the pattern swings."""
        st = self._current
        sch = st.schedule if st is not None else {}
        if not sch or not sch["order"]:
            return None
        return sch["next"] < len(sch["order"]) or any(not ep.closed for ep in st.open_eps.values())

    def _close(self, open_eps: dict, phase: str, stride: int, episodes_rows: list, q_rows: list, fell: bool) -> None:
        """End the given open episodes and turn them into rows (they stay where they are, held, till the step ends);
        ``end_reason``: fall, stuck (the stuck rule moved the joint on: the limit or, in execution, a cycle in the
        lookup table) or goal."""
        for joint, ep in list(open_eps.items()):
            if ep.closed:
                continue
            if ep.decision is not None:  # a fall cut the iteration short: the agent sees where the joint went
                self._observe(ep, float(self.physics.joint_angle_array()[ep.index]), self.step - 1, self._last_zmp)
            agent = self.agents[(ep.leg, joint)]
            summary = agent.end_episode()
            ep.closed = True
            key = dict(phase=phase, n_strides=self.n_strides, stride=stride, leg=ep.leg, joint=joint)
            episodes_rows.append(dict(key, iterations=summary.iterations, total_reward=summary.total_reward,
                                      mean_random=summary.mean_random, duration_s=time.perf_counter() - ep.wall0,
                                      sim_time_s=float(self.physics.data.time), sim_start_s=ep.sim0,
                                      start_deg=ep.start,
                                      goal_deg=ep.goal, reached_goal=summary.reached_goal or ep.held is not None,
                                      lookup_misses=summary.lookup_misses, fell=fell,
                                      end_reason="fall" if fell else "stuck" if summary.stuck_moves + ep.stuck_moves
                                      else "goal", stuck_moves=summary.stuck_moves + ep.stuck_moves,
                                      _steps=[dict(key, **dict(zip(_STEP_FIELDS, row))) for row in ep.steps],
                                      _q=ep.q_rows))
            q = agent.q_table
            states, actions = np.meshgrid(np.arange(q.shape[0]), np.arange(q.shape[1]), indexing="ij")
            q_rows.append(dict(phase=[phase] * q.size, n_strides=np.full(q.size, self.n_strides),
                               stride=np.full(q.size, stride), leg=[ep.leg] * q.size, joint=[joint] * q.size,
                               state=states.ravel(), action=actions.ravel(), q=q.ravel().copy()))

    def _empty_episode(self, leg, joint, phase, stride, episodes_rows, q_rows) -> None:
        """Record a joint whose episode never opened because the robot fell first (0 iterations)."""
        agent = self.agents[(leg, joint)]
        angle = float(self.physics.joint_angle_array()[self.joints.index(f"{leg}_{body.RL_DOF[joint]}")])
        agent.begin_episode(0.0, 0.0, phase)
        ep = _Episode(leg, joint, 0, angle, angle, time.perf_counter(), sim0=float(self.physics.data.time))
        self._close({joint: ep}, phase, stride, episodes_rows, q_rows, fell=True)
        episodes_rows[-1]["reached_goal"] = False  # the episode never opened

    def _detections(self, phase, stride, step_no, det_rows, rec) -> None:
        g = self.goal_fn
        if g is None or g.frames == self._frames_seen:
            return
        self._frames_seen = g.frames
        truth = self.physics.object_positions()
        for d in g.last_frame:
            t = truth[d.label]
            det_rows.append(dict(phase=phase, n_strides=self.n_strides, stride=stride, step=step_no, label=d.label,
                                 x0=float(d.bbox[0]), y0=float(d.bbox[1]), x1=float(d.bbox[2]), y1=float(d.bbox[3]),
                                 range_m=d.range_m, bearing_deg=d.bearing_deg, est_x=d.position_world[0],
                                 est_y=d.position_world[1], true_x=float(t[0]), true_y=float(t[1])))
        if rec is not None and g.last_image is not None:
            rec.frame(step_no, float(self.physics.data.time), g.last_image, g.last_camera, g.last_frame)

    def _gait_row(self, phase, stride, zmp_ratio, fell) -> dict:
        p = self.physics
        pos = p.torso_position()
        return dict(phase=phase, n_strides=self.n_strides, stride=stride, torso_x=float(pos[0]),
                    torso_y=float(pos[1]), torso_yaw_deg=math.degrees(p.torso_yaw()),
                    distance_to_target=p.distance_to_target(), objects_reached=self.task.reached,
                    zmp_inside_ratio=zmp_ratio, fell=fell)

    def _write(self, phase, stride, episodes_rows, q_rows, det_rows, gait, rec) -> None:
        """Send the stride to the sink as one batch, with the lookup tables after the last learning stride and
        the session's checkpoint (so the rows and the state to go on from them commit together)."""
        self.last_episodes = episodes_rows
        if not episodes_rows:  # the pattern baseline has no episodes: nothing for the tables (the ablation reads
            return             # its gait rows from run_stride)
        steps = [s for e in episodes_rows for s in e.pop("_steps")]
        step_q = [q for e in episodes_rows for q in e.pop("_q")]
        q_values = {k: _concat([part[k] for part in q_rows]) for k in q_rows[0]} if q_rows else None
        lookup = self.lookup_rows() if phase == "learn" and stride == self.n_strides else None
        n_actions = next(iter(self.agents.values())).q_table.shape[1]
        if rec is not None:
            rec.step_q = step_q
        self.sink.write_episode(EpisodeBatch(
            self.run_id, episodes=_columns(episodes_rows), steps=_columns(steps, _STEP_COLUMNS),
            q_values=q_values, gait=_columns([gait]), detections=_columns(det_rows, _DET_COLUMNS), lookup=lookup,
            events=self.world.take_events(),
            checkpoint=Checkpoint(self.n_strides, phase, stride, self.step, self.checkpoint())
            if self.checkpointing else None,
            trace=rec.finish(n_actions) if rec is not None else None))
        self.last_episodes = episodes_rows

    def lookup_rows(self) -> dict:
        """Return the learnt lookup tables of the six agents as columns."""
        rows = []
        for (leg, joint), agent in self.agents.items():
            for state, entry in sorted(agent.lookup_table().items()):
                rows.append(dict(n_strides=self.n_strides, leg=leg, joint=joint, state=int(state),
                                 action=int(entry.action), next_state=int(entry.next_state),
                                 q_value=float(entry.q_value)))
        return _columns(rows, ("n_strides", "leg", "joint", "state", "action", "next_state", "q_value"))

    def checkpoint(self) -> bytes:
        """The session's state after its last stride, as bytes (``biplab.experiment.checkpoint``)."""
        return session_state.save(self)

    def restore(self, state: bytes) -> None:
        """Continue from ``checkpoint()`` bytes of a session built from the same config, index and seed."""
        session_state.restore(self, state)

    def strides_left(self):
        """The (phase, stride) pairs still to walk, in order."""
        todo = [(phase, k) for phase in self.config.phases for k in range(1, self.n_strides + 1)]
        return todo if self.done is None else todo[todo.index(self.done) + 1:]

    def summary(self) -> list[dict]:
        """The session's summary rows, one per joint."""
        it, n = self.iterations, self.n_strides
        rows = []
        for joint in self.config.joint_order:
            learn, execute = it["learn"].get(joint, []), it["execute"].get(joint, [])
            rows.append(dict(n_strides=n, joint=joint, learn_first=float(np.mean(learn[:10])) if learn else math.nan,
                             learn_last=float(np.mean(learn[-10:])) if learn else math.nan,
                             execute_median=float(np.median(execute)) if execute else math.nan,
                             falls=self.falls, lost=self.lost, objects_reached=self.task.reached,
                             learn_wall_per_stride_s=self.wall["learn"] / n,
                             execute_wall_per_stride_s=self.wall["execute"] / n))
        return rows


MIN_STEP_M = 0.05  # a step shorter than this (turning in place, closing the feet) is not a stride's step
_KEY = ("phase", "n_strides", "stride", "leg", "joint")
_STEP_FIELDS = ("iteration", "step", "sim_time_s", "state", "action", "next_state", "angle_deg", "goal_deg",
                "reward", "random_value", "explored", "q_value", "zmp_x", "zmp_y", "zmp_inside")
_STEP_COLUMNS = _KEY + _STEP_FIELDS
_DET_COLUMNS = ("phase", "n_strides", "stride", "step", "label", "x0", "y0", "x1", "y1", "range_m", "bearing_deg",
                "est_x", "est_y", "true_x", "true_y")


def walker_config(clearance_m: float = 0.0, goal_clearance_m: float = 0.0,
                  stop_from_feet: bool = False) -> walker_mod.WalkerConfig:
    """The experiment's walker: elastic, quasi-static steps, so that a swing may last as long as its agents take,
    steering ``clearance_m`` around the other objects (0: straight at the goal), at the goal closing its feet
    rather than landing a turning step within ``goal_clearance_m`` of it (0: always turning to face it), and
    measuring its stop distance from the stance foot when ``stop_from_feet`` (else from the torso)."""
    return walker_mod.WalkerConfig(gait=gait.GaitConfig(support="static"), stance_balance=False,
                                   clearance_m=clearance_m or None, goal_clearance_m=goal_clearance_m or None,
                                   stop_from_feet=stop_from_feet)


def _columns(rows: list[dict], names: tuple[str, ...] | None = None) -> dict:
    """Turn row dicts into a column dict (the sinks' bulk form); empty rows keep the named columns."""
    names = names or (tuple(rows[0]) if rows else ())
    return {n: [r[n] for r in rows] for n in names}


def _concat(parts: list):
    if isinstance(parts[0], np.ndarray):
        return np.concatenate(parts)
    return [v for part in parts for v in part]


def run_session(config: ExperimentConfig, index: int, sink, run_id: str, progress=None,
                checkpoint: Checkpoint | None = None) -> list[dict]:
    """Run (or, from ``checkpoint``, continue) session ``index`` of ``config`` into ``sink``; return its summary."""
    seq = np.random.SeedSequence(config.seed).spawn(len(config.strides))[index]
    session = Session(config, index, seq, run_id, sink)
    if checkpoint is not None:
        session.restore(checkpoint.state)
    for phase, stride in session.strides_left():
        session.run_stride(phase, stride)
        if progress is not None:
            progress(session.n_strides, phase, stride)
    return session.summary()


def committed_steps(config: ExperimentConfig, checkpoints: dict) -> list[tuple[int, int]]:
    """The inclusive step ranges of the strides recorded up to each session's checkpoint."""
    return [(i * STEP_BLOCK, checkpoints[n].next_step - 1 if n in checkpoints else i * STEP_BLOCK - 1)
            for i, n in enumerate(config.strides)]


def run(config: ExperimentConfig, sink, run_id: str, progress=None, *, jobs: int = 0,
        resume: dict | None = None, rrd_path: str | None = None) -> list[dict]:
    """Run every session of ``config`` into ``sink`` as run ``run_id``; return the summary rows.

    ``jobs`` = 0 runs the sessions here, one after the other; ``jobs`` = N >= 1 runs them in N worker processes
    while this one writes everything they produce to ``sink`` (the recording then never competes with the
    simulation for Python's interpreter lock). ``resume`` (stride count -> Checkpoint, as read from the database)
    continues an interrupted run instead of starting one.
    """
    info = RunInfo(run_id, config.seed, config.algorithm, config.to_dict(), rrd_path=rrd_path)
    if resume is None:
        sink.start_run(info)
    else:
        sink.resume_run(info, committed_steps(config, resume))
    resume = resume or {}
    sink.write_scene(run_id, scene_of(load(variant=config.variant).physics))
    indices = range(len(config.strides))
    if jobs >= 1:
        from biplab.experiment.parallel import run_sessions

        rows = run_sessions(config, sink, run_id, progress, jobs, resume, run_session)
    else:
        rows = [run_session(config, i, sink, run_id, progress, resume.get(config.strides[i])) for i in indices]
    sink.finish_run(run_id, "complete")
    return [r for session_rows in rows for r in session_rows]
