"""The experiment's configuration: one frozen, validated dataclass, loadable from TOML.

Defaults reproduce the paper's protocol: sessions of 25, 50, 75 and 100 strides, each learning from a fresh
(zero) Q table and then executing as many strides with the learnt lookup table, hip before knee before ankle.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from typing import Any, Mapping

from biplab.rl import AgentConfig, validate_joint_order
from biplab.rl.algorithms import get_algorithm
from biplab.rl.config import ALGORITHM_NAMES, REWARD_FORMS
from biplab.sim import body
from biplab.sim.walk_to_object import check_timestep
from biplab.sim.world_change import CHANGES, WorldChange  # noqa: F401  (CHANGES: read here by the study)

PAPER_STRIDES = (25, 50, 75, 100)
LEGACY_TIMESTEP_S = 0.001  # the physics step of runs recorded before ``physics_timestep_s`` (biped.xml's)
# The value each field added since the first recorded runs had before it existed (``from_recorded``).
LEGACY = {"physics_timestep_s": LEGACY_TIMESTEP_S, "lookup_values": "q", "goal_value": "absorbing",
          "obstacle_clearance_m": 0.0, "target_clearance_m": 0.0,
          "vision_relabel": False, "vision_keep_clearer": False, "stop_from_feet": False,
          "epsilon_decay_strides": 0, "epsilon_hold_share": 0.0}
VISION_FRAMES = ("step", "rate")


class FrozenTable(dict):
    """A table field of the frozen config (``joint_action_deg``): read as a dict, refuses to be changed in place
    (``dataclasses.replace`` makes a new config), pickles and copies as itself."""

    def _refuse(self, *args, **kwargs):
        raise TypeError("the config is frozen: make a new one with dataclasses.replace")

    __setitem__ = __delitem__ = __ior__ = clear = pop = popitem = setdefault = update = _refuse

    def __reduce__(self):
        return (FrozenTable, (dict(self),))


MAX_STRIDES = 10_000  # per session: 2 x 10,000 strides of ~300 ticks fit the session's block of 10^7 tick numbers


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """What one run of ``python -m biplab.record`` does (angles in degrees, times in seconds)."""

    strides: tuple[int, ...] = PAPER_STRIDES  # one session per stride count
    seed: int = 0  # root seed: every random stream is spawned from it
    # biplab.rl algorithm name. paper_decay is the paper's forgetting mechanism read literally (Q <- epsilon * Q
    # between episodes, epsilon-greedy within); paper_threshold (exploit when u < epsilon * decay) commits to its
    # first tried actions from zero Q tables and rarely reaches the hip's goal (see README).
    algorithm: str = "paper_decay"
    joint_order: tuple[str, ...] = ("hip", "knee", "ankle")  # the paper's hierarchy: who starts first in a swing
    epsilon: float = 0.9
    epsilon_decay: float = 0.93  # per learning episode of an epsilon_decay_strides session with no hold (below)
    # The exploration schedule spans each session's learning phase, as cleanrl's spans a whole run: a session of n
    # strides explores at epsilon for its first floor(epsilon_hold_share * n) learning episodes, then decays it by
    # epsilon_decay ** (epsilon_decay_strides / (n - hold)) an episode, so that every session's learning ends at
    # the epsilon a 25-stride one decaying epsilon_decay an episode ends at (0.9 * 0.93 ** 25 = 0.147), whatever
    # its length: the four sessions learn on one schedule stretched to their length. Held for three quarters of the
    # session, the learning median stays that of exploring (twice execution's or more in 477 of the 480 cells of
    # seeds 0-19) while the last strides, nearly greedy, show what was learnt: item 5's learning-falls check, the
    # first five strides against the last five, missed 24 of the 160 ankle cells of seeds 0-19 when the decay ran
    # over the whole session to 0.70, and misses 1 of 480 cells with the hold (README "The exploration schedule").
    # Decayed by 0.99 per episode whatever the length, the 100-stride session ended at 0.33 and its learning median
    # came within 2x of execution's.
    # 0: epsilon_decay per episode whatever the session's length (runs recorded before this field).
    epsilon_decay_strides: int = 25
    # 0: the decay starts at once, as in runs recorded before this field (their epsilon_decay 0.99 ended at 0.70).
    epsilon_hold_share: float = 0.75
    gamma: float = 0.9  # the paper's lambda/gamma
    learning_rate: float = 0.5  # alpha of eq. (6)
    reward_alpha: float = 0.1  # alpha of eq. (5), per degree
    reward_form: str = "abs"  # "abs" (default) or "signed" (the literal eq. 5)
    bin_width_deg: float = 2.0  # state discretisation of a joint angle
    # What execution's lookup table keeps (biplab.rl.config.LOOKUP_VALUES): "backup", the best tried action by its
    # own never-forgotten values, or "q", the forgetting Q table's greedy action when the state was last updated.
    lookup_values: str = "backup"
    # The target of an update that reaches the goal (biplab.rl.config.GOAL_VALUES): "held", the goal's reward from
    # then on (the loop holds a joint that has reached its goal at the goal), or "absorbing", the landing's.
    goal_value: str = "held"
    # The agents' Q entries before any update (biplab.rl.config.Q_INITS): "zero", or "optimistic", 1 / (1 - gamma)
    # = 10, the most a pair can be worth, so that the first episodes try each state's actions in turn (tried: README
    # "Where the Q tables start").
    q_init: str = "zero"
    # An agent's iteration (the paper's: an action, then the joint moves to its next stable state): the action
    # steps the joint's target by up to action_deg (increments_per_side evenly spaced magnitudes a side); each 10 ms
    # tick the servo command leads the measured angle toward it by at most max_step_deg (200 deg/s); the iteration
    # ends when the joint is within settle_deg of the target, or after iteration_max_s. The actions (2, 4 and 6 deg
    # a side) are whole 2-degree bins: where the servo lands on its target, an action from a bin always lands the
    # same number of bins on, where 3 and 9 deg (1.5 and 4.5 bins, the actions before) land in one of two bins by
    # where in its bin the joint started (README "How learning meets walking").
    max_step_deg: float = 2.0
    action_deg: float = 6.0
    increments_per_side: int = 3
    # A joint's largest action where it is not action_deg (a table, e.g. {ankle = 4.0}), its increments spaced as
    # action_deg's (2 deg: whole bins), so 4 deg is 2 and 4 a side. Empty by default: 4-degree ankle actions, tried
    # against the ankle's learning median coming within 2x of its execution's, made its learning fall less often
    # (README "How learning meets walking").
    joint_action_deg: Mapping[str, float] = dataclasses.field(default_factory=dict)
    settle_deg: float = 0.5
    iteration_max_s: float = 0.5
    # Where an action steps from: false, the measured angle, which lies up to settle_deg short of the target the
    # last iteration settled at, so that three 6-degree actions move the joint about 16.7 degrees, not 18; true,
    # that target (a servo's setpoint, stepped as a position-controlled servo's is; an iteration that ended
    # unsettled steps from the angle). False by default: stepping the setpoint made the oracle's ankle reach in 3
    # where the learnt policy, which sees 2-degree bins, took 4 (README "How learning meets walking").
    step_from_setpoint: bool = False
    # No action sets a target further than this outside the span from the episode's start to its goal (the joint's
    # range bounds it too): exploration stays within the swing, where the stance foot can hold the body.
    explore_margin_deg: float = 10.0
    overshoot_margin_deg: float = 3.0  # past the goal: the swing goal's foot is 4.5 cm above the floor
    goal_tolerance_deg: float = 2.0  # |goal - angle| at or below this reaches the goal
    stuck_seconds: float = 10.0  # the stuck rule's limit (section 2.3): a joint is then moved on to its goal
    # A stride that walks no step of its own for this long (simulated s) is lost: vision searching for a target out
    # of its sight turns in place for ever. The robot is then put back at the start, in an arena laid anew, as after
    # a fall (not counted as one). A search's whole turn takes about 140 s (36 steps of 10 deg, 3.9 s each).
    lost_after_s: float = 180.0
    # The walker steers around the other objects (where vision last saw them; on ground truth where they are),
    # keeping each this far (m) from its walking line: an object's half-diagonal (0.14) plus a foot's centre line
    # (0.085) and half its width (0.05) from the walking line, and 0.17 for the path's turns. 0: straight at the
    # goal, as before (every fall of the default runs of seeds 0-5 at 3d7d826 was a foot or shank against an object).
    obstacle_clearance_m: float = 0.45
    # At the target, a turn in place to face it that would land an ankle nearer its centre than this (m) closes the
    # feet instead and stops there (``walker.WalkerConfig.goal_clearance_m``): the swing after such a landing swept
    # the other shank into the target (seed 2's execution fall at 41a3655, the landing 0.27 m from the cylinder's
    # centre, the torso 0.41). 0: always face it, as before.
    target_clearance_m: float = 0.30
    # The walker's stop distance (0.40 m) is measured from the point level with its stance foot, where the torso
    # stands once the feet are closed (``walker.WalkerConfig.stop_from_feet``), not from the torso: measured from the
    # torso, the body stopped 0.27-0.28 m from the target's centre and a foot touched it on 41 % of the strides that
    # reached one (seeds 0-9 at a038e61). False: from the torso, as before.
    stop_from_feet: bool = True
    # The baselines' own hyper-parameters (biplab.rl.AgentConfig; each algorithm reads only its own).
    q_decay_rate: float = 0.001  # q_decay: per learning tick, Q <- Q + rate * (Q0 - Q)
    planning_steps: int = 5  # dyna_q_plus: planning updates per learning tick
    kappa: float = 0.001  # dyna_q_plus: the planning reward's bonus kappa * sqrt(ticks since the pair was tried)
    vision: bool = True  # walk toward the object located by the torso camera (else ground truth)
    # When the torso camera renders: "step", once for each step the walker plans (it reads its goal only then;
    # biplab.experiment.vision_goal), or "rate", vision_rate_hz frames per simulated second.
    vision_frames: str = "step"
    vision_rate_hz: float = 2.0
    # An object seen whole at the target's estimate, under another label and more clearly than the target was, means
    # the estimate was that object (``VisionGoal(relabel=True)``): forgotten, the search starts again. False: such
    # an object is the target under another label, as before.
    vision_relabel: bool = True
    # A target detection farther than 0.4 m from the estimate and no clearer (by score) than those behind it leaves
    # the estimate as it is (``VisionGoal(keep_clearer=True)``): two frames of a far object taken for the target moved
    # the median-of-three estimate off the real one beside the robot (seed 4's execution fall at 0500041). False:
    # every target detection adds, as before.
    vision_keep_clearer: bool = True
    variant: str = "12dof"  # the walking body: only 12dof (README "Two bodies": the 10-DOF body walks only a gait whose
    # swing the stance leg makes, python -m biplab.sim.walk's default)
    # The physics step (s): 2 ms, five a 10 ms control tick (biped.xml's own step, which python -m biplab.sim.walk
    # keeps, is 1 ms). Side by side on the same seed the experiment falls and holds its ZMP as at 1 ms, for 17 %
    # less CPU (README "How learning meets walking"). A run recorded before this field existed ran at 1 ms.
    physics_timestep_s: float = 0.002
    execute: bool = True  # each session executes after learning (false: learning strides only, as the study runs)
    # A change of the world in each session (biplab.sim.world_change): "none" (the paper's world), "weak_servo" (one
    # leg's hip and knee pitch servos lose weak_servo_share of their gain and torque) or "new_goals" (the pattern
    # generator's steps scaled by new_goals_scale). It applies at the start of learning stride change_stride
    # (1-based; 0: each session's middle, n_strides // 2 + 1) and stays for the rest of the session.
    change: str = "none"
    change_stride: int = 0
    weak_servo_share: float = 0.4
    weak_servo_leg: str = "left"
    new_goals_scale: float = 1.3

    def __post_init__(self) -> None:
        strides = tuple(self.strides)
        if not strides:
            raise ValueError("strides: at least one stride count is needed")
        for n in strides:
            if isinstance(n, bool) or not isinstance(n, int) or n <= 0:
                raise ValueError(f"strides: every stride count must be a positive integer, got {n!r}")
            if n > MAX_STRIDES:
                raise ValueError(f"strides: at most {MAX_STRIDES} strides per session (each session numbers its "
                                 f"ticks in a block of its own), got {n}")
        if len(set(strides)) != len(strides):
            raise ValueError(f"strides: stride counts must be distinct, got {strides!r}")
        object.__setattr__(self, "strides", strides)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        if self.algorithm not in ALGORITHM_NAMES:
            raise ValueError(f"algorithm: unknown {self.algorithm!r}; known: {', '.join(ALGORITHM_NAMES)}")
        if self.reward_form not in REWARD_FORMS:
            raise ValueError(f"reward_form: unknown {self.reward_form!r}; known: {', '.join(REWARD_FORMS)}")
        object.__setattr__(self, "joint_order", validate_joint_order(self.joint_order))
        k = self.epsilon_decay_strides
        if isinstance(k, bool) or not isinstance(k, int) or k < 0:
            raise ValueError(f"epsilon_decay_strides must be a non-negative integer (0: epsilon_decay per episode "
                             f"whatever the session's length), got {k!r}")
        for name in ("epsilon", "epsilon_decay", "gamma"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {value!r}")
        share = self.epsilon_hold_share
        if isinstance(share, bool) or not isinstance(share, (int, float)) or not 0.0 <= share < 1.0:
            raise ValueError(f"epsilon_hold_share must lie in [0, 1) (a share of each session's learning episodes), "
                             f"got {share!r}")
        for name in ("learning_rate", "reward_alpha", "bin_width_deg", "max_step_deg", "vision_rate_hz",
                     "goal_tolerance_deg", "stuck_seconds", "lost_after_s", "action_deg", "settle_deg",
                     "iteration_max_s",
                     "explore_margin_deg", "overshoot_margin_deg"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be positive, got {value!r}")
        for name in ("obstacle_clearance_m", "target_clearance_m"):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be 0 (off) or positive, got {value!r}")
        self._check_joint_actions()
        if self.vision_frames not in VISION_FRAMES:
            raise ValueError(f"vision_frames: unknown {self.vision_frames!r}; known: {', '.join(VISION_FRAMES)}")
        body.check_variant(self.variant)
        if self.variant == "10dof":
            raise ValueError("variant: the experiment's agents own the swing of the ZMP pattern generator's steps, "
                             "which the 10-DOF body cannot walk (it walks only the toe-out gait of python -m "
                             "biplab.sim.walk, where the swing leg's joints barely move: README \"Two bodies\"); use "
                             "12dof")
        try:
            check_timestep(self.physics_timestep_s)
        except ValueError as exc:
            raise ValueError(f"physics_timestep_s: {exc}") from None
        self.agent_config("left", "hip", control_dt=0.01)  # the agents' own checks (e.g. gamma < 1)
        self._check_change()

    def _check_joint_actions(self) -> None:
        if not isinstance(self.joint_action_deg, Mapping):
            raise ValueError(f"joint_action_deg must be a table of joint -> degrees, got {self.joint_action_deg!r}")
        actions = dict(self.joint_action_deg)
        unknown = sorted(set(actions) - set(body.RL_JOINTS))
        if unknown:
            raise ValueError(f"joint_action_deg: unknown joint(s) {', '.join(unknown)}; known: "
                             f"{', '.join(body.RL_JOINTS)}")
        per_side = self.increments_per_side
        # a bad increments_per_side is left to the agents' own check, which names it (agent_config)
        spacing = self.action_deg / per_side if isinstance(per_side, int) and per_side >= 1 else None
        for joint, value in actions.items():
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not (number and value > 0 and math.isfinite(value)):
                raise ValueError(f"joint_action_deg.{joint} must be positive, got {value!r}")
            if spacing is not None and abs(value / spacing - round(value / spacing)) > 1e-9:
                raise ValueError(f"joint_action_deg.{joint} must be a whole number of action_deg / "
                                 f"increments_per_side ({spacing:g} deg), got {value!r}")
        object.__setattr__(self, "joint_action_deg", FrozenTable({j: float(v) for j, v in actions.items()}))

    def __hash__(self) -> int:
        # Frozen, so hashable as before joint_action_deg: its table counts by its items.
        return hash(tuple(tuple(sorted(v.items())) if isinstance(v, Mapping) else v
                          for v in (getattr(self, f.name) for f in dataclasses.fields(self))))

    def action_deg_for(self, joint: str) -> float:
        """The largest action of ``joint`` (deg): ``joint_action_deg``'s where it names the joint, else action_deg."""
        return self.joint_action_deg.get(joint, self.action_deg)

    def _check_change(self) -> None:
        for name in ("execute", "vision_relabel", "vision_keep_clearer", "stop_from_feet", "step_from_setpoint"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        self.world_change()  # its own checks (a known change, its share, leg and scale)
        k = self.change_stride
        if isinstance(k, bool) or not isinstance(k, int) or k < 0:
            raise ValueError(f"change_stride must be a non-negative integer (0: each session's middle), got {k!r}")
        if self.change != "none" and k > min(self.strides):
            raise ValueError(f"change_stride {k} is past the end of the {min(self.strides)}-stride session's "
                             f"learning")

    def world_change(self) -> WorldChange:
        """The change of the world each session makes (``biplab.sim.world_change``)."""
        return WorldChange(self.change, self.weak_servo_share, self.weak_servo_leg, self.new_goals_scale)

    def change_at(self, n_strides: int) -> int | None:
        """The learning stride of an ``n_strides`` session at whose start the change applies (None: no change)."""
        if self.change == "none":
            return None
        return self.change_stride or n_strides // 2 + 1

    @property
    def phases(self) -> tuple[str, ...]:
        """The phases each session walks: learning, then execution unless ``execute`` is false."""
        return ("learn", "execute") if self.execute else ("learn",)

    def epsilon_hold_for(self, n_strides: int | None) -> int:
        """The learning episodes a session of ``n_strides`` explores at epsilon before its decay starts (0 with no
        session length, or for an algorithm whose threshold does not decay)."""
        if n_strides is None or not get_algorithm(self.algorithm).anneals:
            return 0
        return math.floor(self.epsilon_hold_share * n_strides)

    def epsilon_decay_for(self, n_strides: int | None) -> float:
        """The per-learning-episode decay of epsilon in a session of ``n_strides`` (None: ``epsilon_decay``; so
        too for an algorithm whose threshold does not decay, ``paper_threshold``'s constant epsilon * decay).
        Stretched over the session's episodes past its hold (``epsilon_hold_for``)."""
        if not self.epsilon_decay_strides or n_strides is None or not get_algorithm(self.algorithm).anneals:
            return self.epsilon_decay
        return self.epsilon_decay ** (self.epsilon_decay_strides / (n_strides - self.epsilon_hold_for(n_strides)))

    def agent_config(self, leg: str, joint: str, control_dt: float, n_strides: int | None = None) -> AgentConfig:
        """Return the agent config of one joint (in a session of ``n_strides``, which sets its epsilon decay).

        The agent's angle is measured from the episode's goal (see ``biplab.experiment.loop``), so its state space
        spans minus to plus the width of the joint's Table 2 range, and its goal is 0.
        """
        lo, hi = body.joint_ranges(variant=self.variant)[f"{leg}_{body.RL_DOF[joint]}"]
        span = hi - lo
        action = self.action_deg_for(joint)
        per_side = round(action * self.increments_per_side / self.action_deg)  # action_deg's spacing
        return AgentConfig(algorithm=self.algorithm, lo_deg=-span, hi_deg=span, bin_width_deg=self.bin_width_deg,
                           max_step_deg=action, increments_per_side=per_side,
                           epsilon=self.epsilon, epsilon_decay=self.epsilon_decay_for(n_strides),
                           epsilon_hold_episodes=self.epsilon_hold_for(n_strides),
                           learning_rate=self.learning_rate, gamma=self.gamma, reward_alpha=self.reward_alpha,
                           reward_form=self.reward_form, goal_tolerance_deg=self.goal_tolerance_deg,
                           lookup_values=self.lookup_values, goal_value=self.goal_value, q_init=self.q_init,
                           q_decay_rate=self.q_decay_rate, planning_steps=self.planning_steps, kappa=self.kappa,
                           stuck_seconds=self.stuck_seconds, dt_s=control_dt)

    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-ready dict of every field."""
        out = dataclasses.asdict(self)
        out["strides"], out["joint_order"] = list(self.strides), list(self.joint_order)
        return out

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], **overrides) -> "ExperimentConfig":
        """Build from a mapping (e.g. a TOML table) plus overrides; unknown keys raise ValueError naming them."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"config: unknown key(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        merged = {**dict(data), **{k: v for k, v in overrides.items() if v is not None}}
        for key in ("strides", "joint_order"):
            if key in merged and isinstance(merged[key], list):
                merged[key] = tuple(merged[key])
        return cls(**merged)

    @classmethod
    def from_recorded(cls, data: Mapping[str, Any]) -> "ExperimentConfig":
        """The config of a recorded run (``runs.config``); a field added since takes the value that run had
        (``LEGACY``), so that ``--resume`` goes on as it began."""
        return cls.from_mapping({**LEGACY, **dict(data)})

    @classmethod
    def from_toml(cls, path, **overrides) -> "ExperimentConfig":
        """Load a TOML file (top-level keys are the fields); unreadable or invalid files raise ValueError."""
        try:
            with open(path, "rb") as f:
                data = tomllib.load(f)
        except OSError as exc:
            raise ValueError(f"config file {str(path)!r} cannot be read: {exc.strerror or exc}") from None
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"config file {str(path)!r} is not valid TOML: {exc}") from None
        return cls.from_mapping(data, **overrides)
