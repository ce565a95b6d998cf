"""The experiment loop: the one place where the simulator, vision and the joint agents meet.

For each stride count (25, 50, 75, 100 by default) a session starts from zero Q tables, *learns* for that many
strides and then *executes* as many with the learnt lookup tables, while the biped walks toward the object that
vision locates; when it has stopped in front of it, the object moves and the walk goes on. Everything the loop
produces goes through a ``biplab.record.Sink``.

How learning meets walking. A stride is two walking swing steps, one per leg (turning in place, the closing step
and standing stay with the pattern generator). While a leg swings, its hip, knee and ankle
agents each run one episode inside a window of the swing (``SWING_WINDOWS``): the goal is the pattern generator's
reference for that joint at the end of its window, the start is the joint's measured angle when the window opens.
The goal changes from step to step (walking, turning, stopping), so the agent sees the joint angle measured from
the goal (angle - goal, discretised into bins): its lookup table then holds one policy for every stride. Every
control tick (10 ms) the agent picks an angle increment (at most ``max_step_deg``) that is sent to the joint's servo
instead of the pattern generator's reference; iterations are the ticks it used. The hierarchy is the order of the
windows: the first joint of ``joint_order`` (the hip) works in the first half of the swing, the second (the knee)
from mid-swing and the third (the ankle) from five eighths, both until touch-down; a joint outside its window
follows the pattern generator, and one that has reached its goal holds it until its window closes. An episode ends
when the goal is reached (the iterations stop counting) or when its window closes. The stance leg and the ankle
rolls stay with the pattern generator and the balance controllers. A fall is counted, ends the step's episodes
(fell = true), and the robot is reset; the session continues.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from biplab.experiment.config import ExperimentConfig
from biplab.experiment.vision_goal import VisionGoal
from biplab.record import EpisodeBatch, RunInfo
from biplab.rl import JointAgent
from biplab.sim import body, load, walker as walker_mod, zmp
from biplab.sim.walk import TargetWatcher

PHASES = ("learn", "execute")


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
    held: float | None = None  # the goal, held once reached
    closed: bool = False  # its row has been written (a reached episode stays open, held, until its window ends)


class Session:
    """One stride-count setting: an environment, a walker and six fresh agents."""

    def __init__(self, config: ExperimentConfig, n_strides: int, seed_seq: np.random.SeedSequence,
                 run_id: str, sink, counters: dict) -> None:
        """Build the session's environment, walker and agents from its own seed sequence."""
        self.config, self.n_strides, self.run_id, self.sink = config, n_strides, run_id, sink
        env_seed, *agent_seeds = seed_seq.spawn(1 + 2 * len(body.RL_JOINTS))
        self.env = load(seed=int(env_seed.generate_state(1)[0]), variant=config.variant)
        self.env.reset()
        self.physics = self.env.physics
        self.dt = self.env.control_timestep()
        self.joints = self.physics.joint_names()
        self.walker = walker_mod.Walker(walker_mod.WalkerConfig(), self.dt, config.variant)
        self.walker.reset(self.physics)
        self.agents = {}
        for (leg, joint), ss in zip(((leg, joint) for leg in body.LEGS for joint in body.RL_JOINTS), agent_seeds):
            self.agents[(leg, joint)] = JointAgent(config.agent_config(leg, joint, self.dt),
                                                   np.random.default_rng(ss), name=f"{leg}_{joint}")
        self.goal_fn = VisionGoal(rate_hz=config.vision_rate_hz) if config.vision else None
        self.watcher = TargetWatcher(self.env, on_move=getattr(self.goal_fn, "reset", None))
        self.counters = counters  # run-wide: the global control tick
        self.falls = 0
        self._carried = None  # joint references of a tick computed at the end of the previous stride
        self._prev_vel = self.physics.center_of_mass_velocity()

    # --- the walk ---------------------------------------------------------------------------------------------
    def _goal(self):
        if self.goal_fn is None:
            return self.physics.target_position()[:2]
        return self.goal_fn(self.physics, self.walker)

    def _zmp(self) -> tuple[float, float, bool | None]:
        vel = self.physics.center_of_mass_velocity()
        p = zmp.cart_table_zmp(self.physics.center_of_mass(), (vel - self._prev_vel) / self.dt)
        self._prev_vel = vel
        hull = self.physics.support_polygon()
        if len(hull) == 0:
            return math.nan, math.nan, None
        return float(p[0]), float(p[1]), bool(len(hull) >= 3 and zmp.signed_margin(p, hull) >= 0)

    def run_stride(self, phase: str, stride: int) -> dict:
        """Walk until each leg has swung once with its agents in charge; write the stride; return its gait row."""
        physics, walker = self.physics, self.walker
        done_legs: set[str] = set()
        episodes_rows, q_rows, det_rows = [], [], []
        fell_in_stride = False
        inside = ticks = 0
        plan, plan_tick, open_eps, schedule = None, 0, {}, {}
        carried, self._carried = self._carried, None
        while len(done_legs) < 2:
            if carried is not None:  # the first tick of a step that began as the last stride ended
                ref, carried = carried, None
            else:
                walker.goal = self._goal()
                ref = walker(physics)
            if walker.plan is not plan:  # a new step (or stand) began: schedule the swing leg's episodes
                self._close(open_eps, phase, stride, episodes_rows, q_rows, fell=False)
                if plan is not None and plan.swing_leg in schedule.get("legs", ()):
                    done_legs.add(plan.swing_leg)
                plan, plan_tick, open_eps = walker.plan, 0, {}
                schedule = self._schedule(plan, done_legs, walker.step_length)
                if len(done_legs) == 2:
                    self._carried = ref  # this tick belongs to the next stride: it is not stepped twice
                    break
            for joint, (start_tick, end_tick) in schedule.get("windows", {}).items():
                if plan_tick == end_tick and joint in open_eps:  # the window is over: back to the pattern
                    self._close({joint: open_eps[joint]}, phase, stride, episodes_rows, q_rows, fell=False)
                    del open_eps[joint]
                if plan_tick == start_tick:
                    leg = plan.swing_leg
                    idx = self.joints.index(f"{leg}_{body.RL_DOF[joint]}")
                    goal = float(plan.joints_deg[end_tick - 1, idx])
                    start = float(physics.joint_angle_array()[idx])
                    self.agents[(leg, joint)].begin_episode(start - goal, 0.0, phase)  # goal-relative angle
                    open_eps[joint] = _Episode(leg, joint, idx, goal, start, time.perf_counter())
            angles = physics.joint_angle_array()
            decisions = {}
            for joint, ep in open_eps.items():
                if ep.held is not None:
                    ref[ep.index] = ep.held
                    continue
                d = self.agents[(ep.leg, joint)].act(float(angles[ep.index]) - ep.goal)
                decisions[joint] = d
                ref[ep.index] = angles[ep.index] + d.increment_deg
            ts = self.env.step(ref)
            step_no = self.counters["step"]
            self.counters["step"] += 1
            plan_tick += 1
            ticks += 1
            zx, zy, zin = self._zmp()
            inside += bool(zin)
            angles = physics.joint_angle_array()
            for joint, d in decisions.items():
                ep = open_eps[joint]
                tr = self.agents[(ep.leg, joint)].observe(float(angles[ep.index]) - ep.goal)
                ep.steps.append((len(ep.steps), step_no, physics.data.time, d.state, d.action, tr.next_state,
                                 float(angles[ep.index]), ep.goal, tr.reward, d.random_value, d.explored,
                                 tr.q_value, zx, zy, zin))
                if tr.reached_goal:
                    ep.held = ep.goal
                    self._close({joint: ep}, phase, stride, episodes_rows, q_rows, fell=False, keep=open_eps)
            self._detections(phase, stride, step_no, det_rows)
            if ts.last():  # a fall: end the step's episodes, count it, start again from the start pose
                self.falls += 1
                fell_in_stride = True
                self._close(open_eps, phase, stride, episodes_rows, q_rows, fell=True)
                if schedule:  # a stride's step: its joints' episodes end here, opened or not
                    for joint in schedule["windows"]:
                        if not any(r["joint"] == joint and r["leg"] == plan.swing_leg for r in episodes_rows):
                            self._empty_episode(plan.swing_leg, joint, phase, stride, episodes_rows, q_rows)
                    done_legs.add(plan.swing_leg)
                self.env.reset()
                walker.reset(physics)
                if self.goal_fn is not None:
                    self.goal_fn.reset()
                self._prev_vel = physics.center_of_mass_velocity()
                plan, open_eps, schedule = walker.plan, {}, {}
                continue
            self.watcher.update(walker)
        gait = self._gait_row(phase, stride, inside / max(ticks, 1), fell_in_stride)
        self._write(phase, stride, episodes_rows, q_rows, det_rows, gait)
        return gait

    def _schedule(self, plan, done_legs: set, step_length: float) -> dict:
        """Return the episode windows of a walking step whose leg has not yet swung in this stride.

        Only steps that walk forward (at least ``MIN_STEP_M``) are strides' steps: turning in place, the closing
        step and standing stay with the pattern generator (they are the walker's most fragile moments).
        """
        if plan.swing_leg is None or plan.swing_leg in done_legs or step_length < MIN_STEP_M:
            return {}
        swing = plan.land - plan.lift
        windows = {joint: (plan.lift + int(round(a * swing)), plan.lift + int(round(b * swing)))
                   for joint, (a, b) in zip(self.config.joint_order, SWING_WINDOWS)}
        return {"windows": windows, "legs": (plan.swing_leg,)}

    def _close(self, open_eps: dict, phase: str, stride: int, episodes_rows: list, q_rows: list, fell: bool,
               keep: dict | None = None) -> None:
        """End the given open episodes and turn them into rows (``keep``: the dict they stay in, held)."""
        for joint, ep in list(open_eps.items()):
            if ep.closed:
                continue
            agent = self.agents[(ep.leg, joint)]
            summary = agent.end_episode()
            ep.closed = True
            key = dict(phase=phase, n_strides=self.n_strides, stride=stride, leg=ep.leg, joint=joint)
            episodes_rows.append(dict(key, iterations=summary.iterations, total_reward=summary.total_reward,
                                      mean_random=summary.mean_random, duration_s=time.perf_counter() - ep.wall0,
                                      sim_time_s=float(self.physics.data.time), start_deg=ep.start,
                                      goal_deg=ep.goal, reached_goal=summary.reached_goal,
                                      lookup_misses=summary.lookup_misses, fell=fell,
                                      _steps=[dict(key, **dict(zip(_STEP_FIELDS, row))) for row in ep.steps]))
            q = agent.q_table
            states, actions = np.meshgrid(np.arange(q.shape[0]), np.arange(q.shape[1]), indexing="ij")
            q_rows.append(dict(phase=[phase] * q.size, n_strides=[self.n_strides] * q.size, stride=[stride] * q.size,
                               leg=[ep.leg] * q.size, joint=[joint] * q.size, state=states.ravel().tolist(),
                               action=actions.ravel().tolist(), q=q.ravel().tolist()))

    def _empty_episode(self, leg, joint, phase, stride, episodes_rows, q_rows) -> None:
        """Record a joint whose episode never opened because the robot fell first (0 iterations)."""
        agent = self.agents[(leg, joint)]
        angle = float(self.physics.joint_angle_array()[self.joints.index(f"{leg}_{body.RL_DOF[joint]}")])
        agent.begin_episode(0.0, 0.0, phase)
        ep = _Episode(leg, joint, 0, angle, angle, time.perf_counter())
        self._close({joint: ep}, phase, stride, episodes_rows, q_rows, fell=True)
        episodes_rows[-1]["reached_goal"] = False  # the episode never opened

    def _detections(self, phase, stride, step_no, det_rows) -> None:
        g = self.goal_fn
        if g is None or g.frames == getattr(self, "_frames_seen", 0):
            return
        self._frames_seen = g.frames
        truth = self.physics.object_positions()
        for d in g.last_frame:
            t = truth[d.label]
            det_rows.append(dict(phase=phase, n_strides=self.n_strides, stride=stride, step=step_no, label=d.label,
                                 x0=float(d.bbox[0]), y0=float(d.bbox[1]), x1=float(d.bbox[2]), y1=float(d.bbox[3]),
                                 range_m=d.range_m, bearing_deg=d.bearing_deg, est_x=d.position_world[0],
                                 est_y=d.position_world[1], true_x=float(t[0]), true_y=float(t[1])))

    def _gait_row(self, phase, stride, zmp_ratio, fell) -> dict:
        p = self.physics
        pos = p.torso_position()
        return dict(phase=phase, n_strides=self.n_strides, stride=stride, torso_x=float(pos[0]),
                    torso_y=float(pos[1]), torso_yaw_deg=math.degrees(p.torso_yaw()),
                    distance_to_target=p.distance_to_target(), objects_reached=self.watcher.reached,
                    zmp_inside_ratio=zmp_ratio, fell=fell)

    def _write(self, phase, stride, episodes_rows, q_rows, det_rows, gait) -> None:
        steps = [s for e in episodes_rows for s in e.pop("_steps")]
        q_values = {k: [v for part in q_rows for v in part[k]] for k in q_rows[0]} if q_rows else None
        self.sink.write_episode(EpisodeBatch(
            self.run_id, episodes=_columns(episodes_rows), steps=_columns(steps, _STEP_COLUMNS),
            q_values=q_values, gait=_columns([gait]), detections=_columns(det_rows, _DET_COLUMNS)))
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


# Each joint's episode window within the swing (fractions from lift-off to touch-down), by its place in
# joint_order: the first (the hip) swings the leg forward in the first half; the second (the knee) extends it for
# touch-down in the second half, and the third (the ankle) starts an eighth later and levels the sole by touch-down.
# The goal of an episode is the pattern generator's reference at the end of its window.
SWING_WINDOWS = ((0.0, 0.5), (0.5, 1.0), (0.625, 1.0))
MIN_STEP_M = 0.05  # a step shorter than this (turning in place, closing the feet) is not a stride's step
_KEY = ("phase", "n_strides", "stride", "leg", "joint")
_STEP_FIELDS = ("iteration", "step", "sim_time_s", "state", "action", "next_state", "angle_deg", "goal_deg",
                "reward", "random_value", "explored", "q_value", "zmp_x", "zmp_y", "zmp_inside")
_STEP_COLUMNS = _KEY + _STEP_FIELDS
_DET_COLUMNS = ("phase", "n_strides", "stride", "step", "label", "x0", "y0", "x1", "y1", "range_m", "bearing_deg",
                "est_x", "est_y", "true_x", "true_y")


def _columns(rows: list[dict], names: tuple[str, ...] | None = None) -> dict:
    """Turn row dicts into a column dict (the sinks' bulk form); empty rows keep the named columns."""
    names = names or (tuple(rows[0]) if rows else ())
    return {n: [r[n] for r in rows] for n in names}


def run(config: ExperimentConfig, sink, run_id: str, progress=None) -> list[dict]:
    """Run every session of ``config`` into ``sink`` as run ``run_id``; return the summary rows."""
    sink.start_run(RunInfo(run_id, config.seed, config.algorithm, config.to_dict()))
    root = np.random.SeedSequence(config.seed)
    counters = {"step": 0}
    summary = []
    for n, seq in zip(config.strides, root.spawn(len(config.strides))):
        session = Session(config, n, seq, run_id, sink, counters)
        iterations = {phase: {} for phase in PHASES}
        wall = {}
        for phase in PHASES:
            t0 = time.perf_counter()
            for stride in range(1, n + 1):
                session.run_stride(phase, stride)
                for row in session.last_episodes:
                    iterations[phase].setdefault(row["joint"], []).append(row["iterations"])
                if progress is not None:
                    progress(n, phase, stride)
            wall[phase] = (time.perf_counter() - t0) / n
            if phase == "learn":
                sink.write_lookup(run_id, session.lookup_rows())
        for joint in config.joint_order:
            learn, execute = iterations["learn"].get(joint, []), iterations["execute"].get(joint, [])
            summary.append(dict(n_strides=n, joint=joint, learn_first=float(np.mean(learn[:10])),
                                learn_last=float(np.mean(learn[-10:])), execute_median=float(np.median(execute)),
                                falls=session.falls, objects_reached=session.watcher.reached,
                                learn_wall_per_stride_s=wall["learn"], execute_wall_per_stride_s=wall["execute"]))
    sink.finish_run(run_id, "complete")
    return summary
