"""Pure pieces of the tabular learner: discretisation, action set, reward (5), update (6) and forgetting.

Every function takes arrays or numbers and returns new ones (nothing is mutated), so each can be checked
against numbers worked by hand. Angles are in degrees; a Q table has shape (n_states, n_actions).
"""

from __future__ import annotations

import math

import numpy as np

from biplab.rl.config import AgentConfig


def discretise(angle_deg: float, lo_deg: float, bin_width_deg: float, n_states: int) -> int:
    """State index of an angle: floor((angle - lo) / width), clipped to [0, n_states - 1].

    An angle within 1e-9 of a bin of an upper bin edge counts as the next bin, so that 0.3 deg with 0.1-deg bins
    is bin 3 despite (0.3 / 0.1) = 2.9999999999999996 in floating point.
    """
    index = math.floor((angle_deg - lo_deg) / bin_width_deg + 1e-9)
    return min(max(index, 0), n_states - 1)


def state_of(config: AgentConfig, angle_deg: float) -> int:
    """State index of an angle under a config (angles outside [lo, hi] land in the edge bins)."""
    return discretise(angle_deg, config.lo_deg, config.bin_width_deg, config.n_states)


def bin_centre(config: AgentConfig, state: int) -> float:
    """Centre angle (deg) of a state's bin (the last bin is clipped at hi_deg)."""
    lo = config.lo_deg + state * config.bin_width_deg
    return (lo + min(lo + config.bin_width_deg, config.hi_deg)) / 2


def action_increments(max_step_deg: float, per_side: int, include_zero: bool) -> np.ndarray:
    """Angle increments (deg), ascending: -max_step .. -max_step/per_side, [0,] +max_step/per_side .. +max_step."""
    magnitudes = max_step_deg * np.arange(1, per_side + 1) / per_side
    middle = [0.0] if include_zero else []
    return np.concatenate([-magnitudes[::-1], middle, magnitudes]).astype(float)


def increments_of(config: AgentConfig) -> np.ndarray:
    """The action set of a config (index = action)."""
    return action_increments(config.max_step_deg, config.increments_per_side, config.include_zero_action)


def reward(goal_deg: float, current_deg: float, alpha_per_deg: float, form: str = "abs") -> float:
    """Eq. (5): exp(-alpha * |goal - current|) ("abs", in (0, 1]) or exp(-alpha * (goal - current)) ("signed")."""
    if form == "abs":
        return math.exp(-alpha_per_deg * abs(goal_deg - current_deg))
    if form == "signed":
        return math.exp(-alpha_per_deg * (goal_deg - current_deg))
    raise ValueError(f"unknown reward form {form!r}; known: abs, signed")


def td_target(reward_value: float, next_max_q: float, gamma: float) -> float:
    """Bootstrapped target of eq. (6): r + gamma * max_a' Q(s', a')."""
    return reward_value + gamma * next_max_q


def absorbing_target(reward_value: float, gamma: float) -> float:
    """Target when the goal holds forever at this reward: r + gamma r + gamma^2 r + ... = r / (1 - gamma)."""
    return reward_value / (1.0 - gamma)


def held_target(reward_value: float, gamma: float) -> float:
    """Target when the joint is then held at the goal itself: this tick's reward, then the goal's (1) every tick
    after it: r + gamma + gamma^2 + ... = r + gamma / (1 - gamma)."""
    return reward_value + gamma / (1.0 - gamma)


def q_update(q: np.ndarray, state: int, action: int, target: float, learning_rate: float) -> np.ndarray:
    """Eq. (6) as a new table: Q(s,a) + lr * (target - Q(s,a)) at (state, action), the rest unchanged."""
    out = q.copy()
    out[state, action] += learning_rate * (target - q[state, action])
    return out


def forget(q: np.ndarray, retention: float) -> np.ndarray:
    """Between-episode forgetting: Q <- retention * Q (1 keeps everything, 0 forgets everything)."""
    return retention * q


def decay_toward(q: np.ndarray, q0: np.ndarray, rate: float) -> np.ndarray:
    """Per-tick decay of every entry toward the initial table: Q + rate * (Q0 - Q) (0 keeps Q, 1 gives Q0)."""
    return q + rate * (q0 - q)


def repeated_update(q: np.ndarray, state: int, action: int, target: float, learning_rate: float,
                    probability: float) -> np.ndarray:
    """Repeated-update Q-learning (Abdallah and Kaisers): eq. (6) repeated 1 / pi times with the target held, in
    closed form: x = (1 - lr) ** (1 / pi); Q(s,a) <- x Q(s,a) + (1 - x) target. pi = 1 is eq. (6)."""
    if not (0.0 < probability <= 1.0):
        raise ValueError(f"the action's probability must lie in (0, 1], got {probability!r}")
    x = (1.0 - learning_rate) ** (1.0 / probability)
    out = q.copy()
    out[state, action] = x * q[state, action] + (1.0 - x) * target
    return out


def policy_probability(q_row: np.ndarray, action: int, explore_probability: float, tie_break: str) -> float:
    """Probability that epsilon-greedy picks ``action``: explore_probability / n (exploring draws uniformly among
    all n actions) plus (1 - explore_probability) times the action's share of the greedy pick (1 / ties with
    "random", 1 for the lowest tied index with "lowest", 0 for a non-greedy action)."""
    best = greedy_actions(q_row)
    if tie_break == "lowest":
        share = 1.0 if action == best[0] else 0.0
    else:
        share = 1.0 / len(best) if action in best else 0.0
    return explore_probability / len(q_row) + (1.0 - explore_probability) * share


def decayed_epsilon(epsilon: float, epsilon_decay: float, episode: int) -> float:
    """Textbook schedule: epsilon * epsilon_decay ** episode (episode counts completed learning episodes)."""
    return epsilon * epsilon_decay**episode


def greedy_actions(q_row: np.ndarray) -> np.ndarray:
    """Indices of the actions tied at the row's maximum, ascending."""
    return np.flatnonzero(q_row == q_row.max())


def greedy_action(q_row: np.ndarray, tie_break: str, rng: np.random.Generator) -> int:
    """Greedy action; ties go to the lowest index ("lowest") or a uniform pick drawn from rng ("random").

    "random" draws from rng only when two or more actions tie, so a decided row costs no draw.
    """
    best = greedy_actions(q_row)
    if len(best) == 1 or tie_break == "lowest":
        return int(best[0])
    if tie_break == "random":
        return int(best[rng.integers(len(best))])
    raise ValueError(f"unknown tie_break {tie_break!r}; known: random, lowest")


def toward_goal_action(increments: np.ndarray, goal_deg: float, current_deg: float) -> int:
    """Index of the increment that lands ``current_deg`` nearest ``goal_deg``: the largest toward the goal when it
    is further than every increment, never one that overshoots by more than it would fall short (the larger step
    on a tie; upward when already at the goal)."""
    if goal_deg == current_deg:
        return int(np.argmax(increments))
    miss = np.abs(current_deg + increments - goal_deg)
    best = np.flatnonzero(miss <= miss.min() + 1e-9)
    return int(best[np.argmax(np.abs(increments[best]))])


def minimum_iterations(start_deg: float, goal_deg: float, max_step_deg: float, tolerance_deg: float = 0.0) -> int:
    """Fewest ticks the rate limit allows to bring |goal - angle| within tolerance: ceil((dist - tol) / step)."""
    return max(0, math.ceil((abs(goal_deg - start_deg) - tolerance_deg) / max_step_deg - 1e-9))
