"""The joint agent's configuration: one frozen, validated dataclass (angles in degrees, times in seconds).

The paper (section 2.2) names epsilon, learning rate, epsilon decay and discount but gives no values; the
defaults below are the experiment's (``biplab.experiment.config.ExperimentConfig``, which a test keeps in step):
the forgetting rule ``paper_decay``, a 10 ms control tick, 2-degree bins and goal tolerance, steps of up to 6 degrees.
The paper writes "alpha" for both the reward's rate (eq. 5) and the learning rate (eq. 6), and both
"lambda" and "gamma" for the discount: here they are ``reward_alpha``, ``learning_rate`` and ``gamma``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

# Algorithm names; their behaviour is registered in biplab.rl.algorithms (kept in step by a test).
ALGORITHM_NAMES = ("paper_threshold", "paper_decay", "q_learning", "q_decay", "dyna_q_plus", "ruql",
                   "restart_oracle")
# "abs": exp(-reward_alpha * |goal - current|), at most 1; "signed": the literal eq. (5), > 1 past the goal.
REWARD_FORMS = ("abs", "signed")
# How the tie between equal greedy Q values is broken when selecting an action.
TIE_BREAKS = ("random", "lowest")
# What the update bootstraps from on the tick that reaches the goal (the episode ends there):
# "absorbing": the joint holds the goal, earning this tick's reward forever: target = r / (1 - gamma);
# "table": eq. (6) literally: target = r + gamma * max_a' Q(s_goal, a') (0 unless s_goal is visited elsewhere);
# "held": the joint is then held at the goal itself (the experiment's loop does so), earning the goal's reward
#   (1) every tick after this one: target = r + gamma / (1 - gamma). Under "absorbing" a landing 2 deg off the goal
#   is worth 0.82 of an exact one for ever, more than one iteration's discount (0.9), so the best policy takes an
#   extra iteration to land exactly; under "held" the fewest iterations are best.
GOAL_VALUES = ("absorbing", "table", "held")
# What the lookup table (execution's policy) keeps for each state the learning phase updated:
# "q": the Q table's greedy action after the update. Under forgetting (Q <- epsilon Q each episode) that is the
#   action tried most recently there more often than the best one: a fresh update outweighs an older, decayed one.
# "backup": the best action by the table's own values, never forgotten: every learning transition is backed up with
#   rate 1, L(s, a) = r + gamma * max over tried a' of L(s', a') (the absorbing target at the goal), so each tried
#   pair holds the discounted return of its latest transition and the row keeps the best tried action.
LOOKUP_VALUES = ("q", "backup")
# The Q table's entries before any update: "zero", or "optimistic", 1 / (1 - gamma), the most any pair can be worth
# when no reward exceeds 1 (so eq. 5's "abs" form and the "held" or "absorbing" goal values); every untried action
# then looks better than a tried one, so that the first episodes try each state's actions in turn (Sutton and
# Barto, section 2.6). Zero by default: the optimistic start, tried on the experiment, did not make its learning
# curve fall more reliably (README "Where the Q tables start").
Q_INITS = ("zero", "optimistic")


def _in_unit_interval(name: str, value: float) -> None:
    if not (0.0 <= value <= 1.0):
        raise ValueError(f"{name} must lie in [0, 1], got {value!r}")


def _positive(name: str, value: float) -> None:
    if not (value > 0.0 and math.isfinite(value)):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")


def _one_of(name: str, value: str, known: tuple[str, ...]) -> None:
    if value not in known:
        raise ValueError(f"unknown {name} {value!r}; known: {', '.join(known)}")


@dataclass(frozen=True)
class AgentConfig:
    """Configuration of one tabular joint agent (one per hip, knee and ankle of each leg)."""

    # Learning rule, one of ALGORITHM_NAMES (see biplab.rl.algorithms for what each does).
    algorithm: str = "paper_decay"
    # State space: the joint angle (deg) over [lo_deg, hi_deg], cut into bins of bin_width_deg.
    # The defaults are Table 2's hip pitch range; the loop passes each joint's own range.
    lo_deg: float = -15.0
    hi_deg: float = 100.0
    bin_width_deg: float = 2.0
    # Actions: angle increments (deg), increments_per_side evenly spaced magnitudes up to max_step_deg on
    # each side of 0. The experiment's agents step their joint's target by them (its action_deg: 2, 4 and 6 deg,
    # one, two and three 2-degree bins, each landing within the 2 deg goal tolerance from its own band of
    # distances); a servo then moves the joint there at its own rate (the experiment's max_step_deg a tick).
    max_step_deg: float = 6.0
    increments_per_side: int = 3
    # Whether "hold" (increment 0) is an action; off by default, since holding never nears the goal.
    include_zero_action: bool = False
    # Exploration parameter (and, for paper_decay, the per-episode retention factor of the Q table).
    epsilon: float = 0.9
    # Per-learning-episode decay of epsilon (paper_threshold multiplies it in once, as the paper writes).
    epsilon_decay: float = 0.93
    # Learning episodes explored at epsilon itself before the decay starts: episode k's epsilon is
    # epsilon * epsilon_decay ** max(0, k - epsilon_hold_episodes) (0: the decay starts at once; the experiment
    # holds three quarters of each session's learning, ExperimentConfig.epsilon_hold_share).
    epsilon_hold_episodes: int = 0
    # Step size of eq. (6).
    learning_rate: float = 0.5
    # Discount of eq. (6) (the paper's lambda).
    gamma: float = 0.9
    # Rate of eq. (5), per degree.
    reward_alpha: float = 0.1
    reward_form: str = "abs"
    # |goal - current| <= this (deg) counts as reached; None means half a bin.
    goal_tolerance_deg: float | None = 2.0
    goal_value: str = "held"
    tie_break: str = "random"
    # What execution's lookup table keeps (LOOKUP_VALUES).
    lookup_values: str = "backup"
    q_init: str = "zero"  # Q_INITS
    # Control tick (s) of the loop driving the agent, and the longest time (s) the joint may dwell in one state.
    dt_s: float = 0.01
    stuck_seconds: float = 10.0
    # Whether execution-phase ticks also update Q (and apply forgetting); off: execution only reads.
    execution_updates_q: bool = False
    # Execution: coming back to a state the episode has already left is a cycle of the lookup table (it can hold
    # one when learning stopped exploring early), and a decision that finds the joint where the last one did (a
    # self-loop) is one of length one; the joint is then moved on toward the goal, as the stuck rule does, and the
    # move is counted as a stuck move.
    break_cycles: bool = True
    # The baselines' defaults are the best of three values each on the tuning seeds (README "Baselines",
    # python -m biplab.study.tune).
    # q_decay: every learning tick, before the update, Q <- Q + q_decay_rate * (Q0 - Q) (Q0 the initial table).
    q_decay_rate: float = 0.001
    # dyna_q_plus: planning updates per learning tick, and the exploration bonus kappa * sqrt(tau) of the planning
    # reward (tau: learning ticks since the pair was last tried).
    planning_steps: int = 5
    kappa: float = 0.001

    def __post_init__(self) -> None:
        _one_of("algorithm", self.algorithm, ALGORITHM_NAMES)
        _one_of("reward_form", self.reward_form, REWARD_FORMS)
        _one_of("tie_break", self.tie_break, TIE_BREAKS)
        _one_of("goal_value", self.goal_value, GOAL_VALUES)
        _one_of("lookup_values", self.lookup_values, LOOKUP_VALUES)
        _one_of("q_init", self.q_init, Q_INITS)
        for name in ("epsilon", "epsilon_decay", "gamma", "q_decay_rate"):
            _in_unit_interval(name, getattr(self, name))
        if not (0.0 <= self.kappa < math.inf):
            raise ValueError(f"kappa must be >= 0 and finite, got {self.kappa!r}")
        if (isinstance(self.epsilon_hold_episodes, bool) or not isinstance(self.epsilon_hold_episodes, int)
                or self.epsilon_hold_episodes < 0):
            raise ValueError(f"epsilon_hold_episodes must be an int >= 0, got {self.epsilon_hold_episodes!r}")
        if isinstance(self.planning_steps, bool) or not isinstance(self.planning_steps, int) or self.planning_steps < 0:
            raise ValueError(f"planning_steps must be an int >= 0, got {self.planning_steps!r}")
        if self.algorithm == "ruql" and self.learning_rate > 1.0:
            raise ValueError(f"learning_rate must be at most 1 for ruql ((1 - lr) ** (1 / pi)), "
                             f"got {self.learning_rate!r}")
        for name in ("learning_rate", "reward_alpha", "bin_width_deg", "max_step_deg", "dt_s", "stuck_seconds"):
            _positive(name, getattr(self, name))
        if not (math.isfinite(self.lo_deg) and math.isfinite(self.hi_deg)) or self.lo_deg >= self.hi_deg:
            raise ValueError(f"lo_deg must be below hi_deg, got lo_deg={self.lo_deg!r}, hi_deg={self.hi_deg!r}")
        if isinstance(self.increments_per_side, bool) or not isinstance(self.increments_per_side, int):
            raise ValueError(f"increments_per_side must be an int, got {self.increments_per_side!r}")
        if self.increments_per_side < 1:
            raise ValueError(f"increments_per_side must be at least 1, got {self.increments_per_side!r}")
        if self.goal_tolerance_deg is not None and not (0.0 <= self.goal_tolerance_deg < math.inf):
            raise ValueError(f"goal_tolerance_deg must be None or >= 0, got {self.goal_tolerance_deg!r}")
        if self.goal_value != "table" and self.gamma >= 1.0:
            raise ValueError(f"gamma must be below 1 when goal_value is {self.goal_value!r} (the goal's value "
                             f"1 / (1 - gamma) is infinite)")
        if self.q_init == "optimistic" and self.gamma >= 1.0:
            raise ValueError("gamma must be below 1 when q_init is 'optimistic' (its value 1 / (1 - gamma) is "
                             "infinite)")

    @property
    def n_states(self) -> int:
        """Number of angle bins covering [lo_deg, hi_deg] (the last one may be narrower)."""
        return max(1, math.ceil((self.hi_deg - self.lo_deg) / self.bin_width_deg - 1e-9))

    @property
    def initial_q(self) -> float:
        """Every Q entry before any update (q_init): 0, or 1 / (1 - gamma)."""
        return 1.0 / (1.0 - self.gamma) if self.q_init == "optimistic" else 0.0

    @property
    def tolerance_deg(self) -> float:
        """Goal tolerance in degrees (half a bin unless set)."""
        return self.bin_width_deg / 2 if self.goal_tolerance_deg is None else self.goal_tolerance_deg

    @property
    def stuck_ticks(self) -> int:
        """Most consecutive control ticks the joint may start in one state (stuck_seconds / dt_s, at least 1)."""
        return ticks_in(self.stuck_seconds, self.dt_s)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of every field (for the run record and checkpoints)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> AgentConfig:
        """Build from a mapping; unknown keys raise ValueError naming them."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown AgentConfig keys: {', '.join(unknown)}")
        return cls(**dict(data))


def ticks_in(seconds: float, dt_s: float) -> int:
    """Whole control ticks of ``dt_s`` in ``seconds`` (at least 1; a float a hair under a whole number counts whole)."""
    return max(1, math.floor(seconds / dt_s + 1e-9))
