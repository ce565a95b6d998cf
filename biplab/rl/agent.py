"""One tabular agent per joint, driven by the experiment loop one control tick at a time.

Per tick the loop calls ``act(current_deg)`` (a Decision: which increment to command) and, after the plant has
moved, ``observe(next_deg)`` (a Transition: reward, next state, Q after the update). Episodes are bracketed by
``begin_episode(start_deg, goal_deg, phase)`` and ``end_episode()`` (an EpisodeSummary). The loop turns the
increment into a commanded angle; the agent never sees physics, so it runs as well against ``biplab.rl.toy``.
When the experiment changes the world it calls ``world_changed()`` on every agent (only ``restart_oracle`` acts on
it).

Phases:
- "learn": action by the configured algorithm; Q is updated by eq. (6) on every tick (or the algorithm's variant
  of it: per-tick decay, planning, repeated update; see ``biplab.rl.algorithms``); for each updated state
  the lookup table stores its best action (lowest index among ties), the next state last observed after that
  action (-1 if that action was never taken there) and its value: with ``lookup_values="backup"`` (the default)
  by the lookup table's own values, which forgetting leaves alone (every learning transition backed up with rate
  1 and the same discount and targets as the Q table; the best of the actions tried in the state), with "q" by
  the Q table after the update.
- "execute": the action is read from the lookup table; a state missing from it falls back to the greedy action
  of the Q table (ties per ``tie_break``) and the miss is counted. Rewards are still computed; Q, the lookup
  table and forgetting are left alone unless ``execution_updates_q`` is set. No exploration draw is made, so
  ``random_value`` is NaN and the episode's ``mean_random`` is NaN (a fallback tie with ``tie_break="random"``
  still draws its pick from the generator).

Stuck rule (section 2.3: no joint stays at one position for more than 10 s): the agent counts consecutive
ticks that start in the same state; on the ``stuck_ticks``-th (= stuck_seconds / dt_s) and every further one it
overrides its choice with the largest increment toward the goal and counts a stuck move. In execution, coming
back to a state the episode has already left (a cycle in the lookup table), or deciding again in the state of the
last decision with the joint moved by less than a quarter of the smallest increment (a self-loop: the action did
not move the joint, e.g. a target clipped where the joint already is), is treated the same way
(``break_cycles``). Forced ticks make no exploration draw. Transitions of forced ticks update Q like any other.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from biplab.rl.algorithms import get_algorithm, select_action
from biplab.rl.config import AgentConfig
from biplab.rl.core import (
    absorbing_target,
    decay_toward,
    forget,
    greedy_action,
    held_target,
    increments_of,
    policy_probability,
    q_update,
    repeated_update,
    reward,
    state_of,
    td_target,
    toward_goal_action,
)

PHASES = ("learn", "execute")
# Where a decision's action came from.
SOURCES = ("greedy", "explore", "lookup", "fallback", "forced")
STATE_DICT_FORMAT = 1


@dataclass(frozen=True)
class Decision:
    """What the agent commands this tick (the increment is in degrees, relative to the current angle)."""

    state: int
    action: int
    increment_deg: float
    # The u ~ U(0, 1) drawn for explore/exploit; NaN when no draw was made (execution, forced moves).
    random_value: float
    explored: bool
    source: str
    # Q(state, .) before this tick's update.
    q_values: tuple[float, ...]

    @property
    def forced(self) -> bool:
        """Whether the stuck rule overrode the choice."""
        return self.source == "forced"


@dataclass(frozen=True)
class Transition:
    """What followed a decision: reward of the reached angle, the next state and Q(s, a) after the update."""

    state: int
    action: int
    reward: float
    next_state: int
    q_value: float
    reached_goal: bool
    # |goal - next angle| in degrees.
    distance_deg: float
    updated: bool


@dataclass(frozen=True)
class EpisodeSummary:
    """Per-episode record: iterations, total reward, mean random value, counters and whether the goal was reached."""

    phase: str
    iterations: int
    total_reward: float
    # Mean of the exploration draws; NaN when the episode drew none.
    mean_random: float
    explorations: int
    lookup_misses: int
    stuck_moves: int
    reached_goal: bool
    # The threshold u was compared with (NaN in execution, which draws nothing).
    threshold: float


@dataclass(frozen=True)
class LookupEntry:
    """One row of the lookup table: the greedy action of a visited state, the next state it led to, its Q."""

    action: int
    next_state: int
    q_value: float


@dataclass
class _Episode:
    """Mutable bookkeeping of the open episode (plain fields, so a checkpoint is dataclasses.asdict)."""

    phase: str
    start_deg: float
    goal_deg: float
    threshold: float
    reached_goal: bool
    iterations: int = 0
    total_reward: float = 0.0
    random_sum: float = 0.0
    random_count: int = 0
    explorations: int = 0
    lookup_misses: int = 0
    stuck_moves: int = 0
    dwell_state: int = -1
    dwell_ticks: int = 0
    last_deg: float = math.nan  # the angle of the last decision (a stall: the next one finds the joint there)
    left_states: list = dataclasses.field(default_factory=list)  # states the episode has moved out of
    # The decision awaiting observe(); -1 when none.
    pending_state: int = -1
    pending_action: int = -1
    # The probability the policy gave the pending action (ruql's pi; 1 where no policy chose it).
    pending_probability: float = 1.0


class JointAgent:
    """Tabular Q agent of one joint: Q table, lookup table, episode counters and its own random generator."""

    def __init__(self, config: AgentConfig, rng: np.random.Generator, name: str = "") -> None:
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self.config = config
        self.name = name
        self.algorithm = get_algorithm(config.algorithm)
        self.increments = increments_of(config)
        self._stall_deg = float(np.min(np.abs(self.increments[self.increments != 0]))) / 4
        self._rng = rng
        shape = (config.n_states, len(self.increments))
        # The initial table (q_decay decays toward it, restart_oracle restarts from it).
        self._q0 = np.full(shape, config.initial_q)
        self._q = self._q0.copy()
        # Next state last observed after (s, a); -1 = never taken (Dyna-Q+'s model of s').
        self._next_seen = np.full(shape, -1, dtype=np.int64)
        # Dyna-Q+'s model besides s': the last reward seen after (s, a), whether that tick reached the goal (its
        # target was the absorbing one), and the learning tick it was last tried at (-1 = never).
        self._model_reward = np.zeros(shape)
        self._model_terminal = np.zeros(shape, dtype=bool)
        self._last_tried = np.full(shape, -1, dtype=np.int64)
        # Learning ticks (ticks that updated Q) so far: the clock of tau.
        self._ticks = 0
        # Lookup table, one row per state; action -1 = state not in the table.
        self._lookup_action = np.full(config.n_states, -1, dtype=np.int64)
        self._lookup_next = np.full(config.n_states, -1, dtype=np.int64)
        self._lookup_q = np.full(config.n_states, np.nan)
        # The lookup table's own values (lookup_values "backup"): NaN = never tried.
        self._lookup_values = np.full(shape, np.nan)
        self._learning_episodes = 0
        self._episode: _Episode | None = None

    # ----- read-only views -------------------------------------------------------------------------------
    @property
    def q_table(self) -> np.ndarray:
        """A copy of the Q table, shape (n_states, n_actions)."""
        return self._q.copy()

    @property
    def learning_episodes(self) -> int:
        """Number of completed learning episodes (the k of the epsilon schedule)."""
        return self._learning_episodes

    @property
    def in_episode(self) -> bool:
        """Whether an episode is open."""
        return self._episode is not None

    def is_goal(self, angle_deg: float) -> bool:
        """Whether an angle is within the tolerance of the open episode's goal."""
        return abs(self._require_episode().goal_deg - angle_deg) <= self.config.tolerance_deg

    def lookup(self, state: int) -> LookupEntry | None:
        """The lookup-table row of a state, or None when learning never updated it."""
        action = int(self._lookup_action[state])
        if action < 0:
            return None
        return LookupEntry(action, int(self._lookup_next[state]), float(self._lookup_q[state]))

    def lookup_table(self) -> dict[int, LookupEntry]:
        """Every stored lookup row, keyed by state (ascending)."""
        return {int(s): self.lookup(int(s)) for s in np.flatnonzero(self._lookup_action >= 0)}

    # ----- the episode API -------------------------------------------------------------------------------
    def begin_episode(self, start_deg: float, goal_deg: float, phase: str = "learn") -> None:
        """Open an episode from start_deg toward goal_deg (deg) in phase "learn" or "execute"."""
        if self._episode is not None:
            raise RuntimeError("begin_episode called while an episode is open; call end_episode first")
        if phase not in PHASES:
            raise ValueError(f"unknown phase {phase!r}; known: {', '.join(PHASES)}")
        cfg = self.config
        if not (cfg.lo_deg <= goal_deg <= cfg.hi_deg):
            raise ValueError(f"goal_deg {goal_deg!r} outside [lo_deg, hi_deg] = [{cfg.lo_deg}, {cfg.hi_deg}]")
        threshold = self.algorithm.threshold(cfg, self._learning_episodes) if phase == "learn" else math.nan
        reached = abs(goal_deg - start_deg) <= cfg.tolerance_deg
        self._episode = _Episode(phase, float(start_deg), float(goal_deg), float(threshold), reached)

    def act(self, current_deg: float) -> Decision:
        """Choose this tick's increment from the current angle (deg)."""
        ep = self._require_episode()
        if ep.pending_state >= 0:
            raise RuntimeError("act called twice without observe")
        state = state_of(self.config, current_deg)
        if state != ep.dwell_state and ep.dwell_state >= 0:
            ep.left_states.append(ep.dwell_state)
        # execution's lookup table is deterministic: a state it has left, or a decision that did not move the
        # joint out of its state or by a quarter of the smallest increment (a self-loop), would repeat for ever
        cycle = (ep.phase == "execute" and self.config.break_cycles
                 and (state in ep.left_states if state != ep.dwell_state
                      else abs(current_deg - ep.last_deg) < self._stall_deg))
        ep.last_deg = float(current_deg)
        ep.dwell_ticks = ep.dwell_ticks + 1 if state == ep.dwell_state else 1
        ep.dwell_state = state
        q_row = self._q[state]
        u, explored = math.nan, False
        if ep.dwell_ticks >= self.config.stuck_ticks or cycle:
            action, source = toward_goal_action(self.increments, ep.goal_deg, current_deg), "forced"
            ep.stuck_moves += 1
        elif ep.phase == "learn":
            sel = select_action(q_row, self.algorithm, ep.threshold, self.config.tie_break, self._rng)
            action, u, explored = sel.action, sel.random_value, sel.explored
            if self.algorithm.repeats_update:
                ep.pending_probability = policy_probability(
                    q_row, action, self.algorithm.explore_probability(ep.threshold), self.config.tie_break)
            source = "explore" if explored else "greedy"
            ep.random_sum += u
            ep.random_count += 1
            ep.explorations += int(explored)
        elif self._lookup_action[state] >= 0:
            action, source = int(self._lookup_action[state]), "lookup"
        else:
            action, source = greedy_action(q_row, self.config.tie_break, self._rng), "fallback"
            ep.lookup_misses += 1
        ep.iterations += 1
        ep.pending_state, ep.pending_action = state, action
        values = tuple(float(v) for v in q_row)
        return Decision(state, action, float(self.increments[action]), u, explored, source, values)

    def observe(self, next_deg: float) -> Transition:
        """Take in the angle (deg) reached after the last decision: reward, update, lookup record."""
        ep = self._require_episode()
        if ep.pending_state < 0:
            raise RuntimeError("observe called without a preceding act")
        cfg = self.config
        state, action = ep.pending_state, ep.pending_action
        next_state = state_of(cfg, next_deg)
        r = reward(ep.goal_deg, next_deg, cfg.reward_alpha, cfg.reward_form)
        distance = abs(ep.goal_deg - next_deg)
        reached = distance <= cfg.tolerance_deg
        update = ep.phase == "learn" or cfg.execution_updates_q
        if update:
            self._learn(state, action, r, next_state, reached, ep.pending_probability)
        ep.total_reward += r
        ep.reached_goal = reached
        ep.pending_state = ep.pending_action = -1
        ep.pending_probability = 1.0
        q_value = float(self._q[state, action])
        return Transition(state, action, r, next_state, q_value, reached, distance, update)

    def end_episode(self) -> EpisodeSummary:
        """Close the episode: count it, apply forgetting where the algorithm has it, and summarise."""
        ep = self._require_episode()
        if ep.pending_state >= 0:
            raise RuntimeError("end_episode called between act and observe")
        learning = ep.phase == "learn"
        if learning:
            self._learning_episodes += 1
        if self.algorithm.forgets and (learning or self.config.execution_updates_q):
            self._q = forget(self._q, self.config.epsilon)
        mean_random = ep.random_sum / ep.random_count if ep.random_count else math.nan
        self._episode = None
        return EpisodeSummary(
            ep.phase, ep.iterations, ep.total_reward, mean_random, ep.explorations,
            ep.lookup_misses, ep.stuck_moves, ep.reached_goal, ep.threshold,
        )  # fmt: skip

    def world_changed(self) -> None:
        """The world the agent acts in has changed (the experiment says so when it applies a change).

        Only ``restart_oracle`` acts on it: its Q table returns to the initial one, its lookup table, model and
        observed next states are cleared and its exploration schedule starts again at the first episode (an open
        learning episode takes the first episode's threshold). Every other algorithm ignores it.
        """
        if not self.algorithm.restarts:
            return
        self._q = self._q0.copy()
        self._next_seen[:] = -1
        self._model_reward[:] = 0.0
        self._model_terminal[:] = False
        self._last_tried[:] = -1
        self._lookup_action[:] = -1
        self._lookup_next[:] = -1
        self._lookup_q[:] = np.nan
        self._lookup_values[:] = np.nan
        self._learning_episodes = 0
        if self._episode is not None and self._episode.phase == "learn":
            self._episode.threshold = float(self.algorithm.threshold(self.config, 0))

    # ----- checkpoints -----------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume: config, tables, counters, the open episode and the generator state."""
        return {
            "format": STATE_DICT_FORMAT,
            "name": self.name,
            "config": self.config.to_dict(),
            "q": self._q.copy(),
            "next_seen": self._next_seen.copy(),
            "lookup_action": self._lookup_action.copy(),
            "lookup_next": self._lookup_next.copy(),
            "lookup_q": self._lookup_q.copy(),
            "lookup_values": self._lookup_values.copy(),
            "q0": self._q0.copy(),
            "model_reward": self._model_reward.copy(),
            "model_terminal": self._model_terminal.copy(),
            "last_tried": self._last_tried.copy(),
            "ticks": self._ticks,
            "learning_episodes": self._learning_episodes,
            "episode": None if self._episode is None else dataclasses.asdict(self._episode),
            "rng": copy.deepcopy(self._rng.bit_generator.state),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore from state_dict(); a different config or table shape raises ValueError."""
        if state.get("format") != STATE_DICT_FORMAT:
            raise ValueError(f"unsupported agent state format {state.get('format')!r}")
        # a field the checkpoint predates takes its default (the agent it saved had no other)
        mine, theirs = self.config.to_dict(), AgentConfig.from_dict(state["config"]).to_dict()
        differing = sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k))
        if differing:
            raise ValueError(f"checkpoint config differs in: {', '.join(differing)}")
        if np.shape(state["q"]) != self._q.shape:
            raise ValueError(f"checkpoint Q shape {np.shape(state['q'])} != {self._q.shape}")
        self._rng.bit_generator.state = copy.deepcopy(state["rng"])
        self.name = state["name"]
        self._q = np.array(state["q"], dtype=float)
        self._next_seen = np.array(state["next_seen"], dtype=np.int64)
        self._lookup_action = np.array(state["lookup_action"], dtype=np.int64)
        self._lookup_next = np.array(state["lookup_next"], dtype=np.int64)
        self._lookup_q = np.array(state["lookup_q"], dtype=float)
        self._load_model(state)
        self._learning_episodes = int(state["learning_episodes"])
        self._episode = None if state["episode"] is None else _Episode(**state["episode"])

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> JointAgent:
        """A new agent (with a generator of the checkpoint's bit generator type) restored from state_dict()."""
        bit_generator = getattr(np.random, state["rng"]["bit_generator"])()
        agent = cls(AgentConfig.from_dict(state["config"]), np.random.Generator(bit_generator), state["name"])
        agent.load_state_dict(state)
        return agent

    # ----- internals -------------------------------------------------------------------------------------
    def _load_model(self, state: dict[str, Any]) -> None:
        """The initial table, Dyna-Q+'s model, the tick clock and the lookup table's values; a checkpoint written
        before they existed gives the fresh agent's (its algorithm never used them)."""
        shape = self._q.shape
        self._q0 = np.array(state.get("q0", np.zeros(shape)), dtype=float)
        self._model_reward = np.array(state.get("model_reward", np.zeros(shape)), dtype=float)
        self._model_terminal = np.array(state.get("model_terminal", np.zeros(shape, dtype=bool)), dtype=bool)
        self._last_tried = np.array(state.get("last_tried", np.full(shape, -1)), dtype=np.int64)
        self._ticks = int(state.get("ticks", 0))
        self._lookup_values = np.array(state.get("lookup_values", np.full(shape, np.nan)), dtype=float)
        for name in ("_q0", "_model_reward", "_model_terminal", "_last_tried", "_lookup_values"):
            if getattr(self, name).shape != shape:
                raise ValueError(f"checkpoint {name[1:]} shape {getattr(self, name).shape} != {shape}")

    def _target(self, r: float, next_state: int, terminal: bool) -> float:
        """The update's target: on a tick that reached the goal (goal_value "absorbing" or "held") that value's,
        else eq. (6)'s."""
        if terminal:
            return self._terminal_target(r)
        return td_target(r, float(self._q[next_state].max()), self.config.gamma)

    def _learn(self, state: int, action: int, r: float, next_state: int, reached: bool, probability: float) -> None:
        """One learning tick: q_decay's decay, the update (RUQL's repeated one), the model, Dyna-Q+'s planning."""
        cfg, algorithm = self.config, self.algorithm
        self._ticks += 1
        if algorithm.decays_per_tick:
            self._q = decay_toward(self._q, self._q0, cfg.q_decay_rate)
        terminal = reached and cfg.goal_value != "table"
        target = self._target(r, next_state, terminal)
        if algorithm.repeats_update:
            self._q = repeated_update(self._q, state, action, target, cfg.learning_rate, probability)
        else:
            self._q = q_update(self._q, state, action, target, cfg.learning_rate)
        self._next_seen[state, action] = next_state
        if cfg.lookup_values == "backup":
            self._lookup_values[state, action] = self._lookup_target(r, next_state, terminal)
        self._record_lookup(state)
        if algorithm.plans:
            self._model_reward[state, action] = r
            self._model_terminal[state, action] = terminal
            self._last_tried[state, action] = self._ticks
            self._plan()

    def _plan(self) -> None:
        """Dyna-Q+'s planning: planning_steps updates of tried pairs, each drawn as a tried state uniformly, then
        one of its tried actions uniformly (one (n, 2) block of uniforms from the agent's generator), with the
        model's reward plus kappa * sqrt(tau)."""
        cfg = self.config
        if cfg.planning_steps == 0:
            return
        tried = self._last_tried >= 0
        states = np.flatnonzero(tried.any(axis=1))
        for u_state, u_action in self._rng.random((cfg.planning_steps, 2)):
            s = int(states[int(u_state * len(states))])
            actions = np.flatnonzero(tried[s])
            a = int(actions[int(u_action * len(actions))])
            bonus = cfg.kappa * math.sqrt(self._ticks - int(self._last_tried[s, a]))
            target = self._target(float(self._model_reward[s, a]), int(self._next_seen[s, a]),
                                  bool(self._model_terminal[s, a])) + bonus
            self._q = q_update(self._q, s, a, target, cfg.learning_rate)
            self._record_lookup(s)

    def _require_episode(self) -> _Episode:
        if self._episode is None:
            raise RuntimeError("no open episode; call begin_episode first")
        return self._episode

    def _terminal_target(self, r: float) -> float:
        """The target of a tick that reached the goal: "absorbing" r / (1 - gamma), "held" r + gamma / (1 - gamma)."""
        gamma = self.config.gamma
        return held_target(r, gamma) if self.config.goal_value == "held" else absorbing_target(r, gamma)

    def _lookup_target(self, r: float, next_state: int, terminal: bool) -> float:
        """The lookup table's backup of a transition: ``_target``'s, bootstrapped from its own best tried value of
        the next state (0 where none was tried)."""
        if terminal:
            return self._terminal_target(r)
        row = self._lookup_values[next_state]
        tried = row[~np.isnan(row)]
        return td_target(r, float(tried.max()) if tried.size else 0.0, self.config.gamma)

    def _record_lookup(self, state: int) -> None:
        values = self._q[state] if self.config.lookup_values == "q" else self._lookup_values[state]
        if np.isnan(values).all():  # "backup": planning touched a state no real transition has (never the case)
            return
        best = int(np.nanargmax(values))
        self._lookup_action[state] = best
        self._lookup_next[state] = self._next_seen[state, best]
        self._lookup_q[state] = values[best]
