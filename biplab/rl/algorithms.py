"""The learning rules, each under its own name, and the one action-selection step they share.

The paper (section 2.2) is read two ways, and each reading is an algorithm here, beside the textbook baseline:

- ``paper_threshold``: draw u ~ U(0, 1); exploit (greedy) when u < epsilon * epsilon_decay, explore otherwise,
  as the paper writes it (the reverse of textbook epsilon-greedy). The threshold is the constant product
  epsilon * epsilon_decay, the same in every episode. No Q forgetting.
- ``paper_decay``: "almost all rewards are forgotten between episodes" read literally: at every episode end
  Q <- epsilon * Q. Within an episode, textbook epsilon-greedy with the same schedule as ``q_learning``.
- ``q_learning``: textbook epsilon-greedy: explore when u < epsilon_k = epsilon * epsilon_decay ** k, with k the
  number of completed learning episodes past the first ``epsilon_hold_episodes`` (0 by default). No forgetting.

The baselines (textbook epsilon-greedy with the ``q_learning`` schedule, no forgetting between episodes; what they
add is per learning tick):

- ``q_decay``: before the update, every entry decays toward the initial table, Q <- Q + q_decay_rate * (Q0 - Q).
- ``dyna_q_plus``: Sutton and Barto's Dyna-Q+ (RL book, 2nd ed., section 8.3): a deterministic model keeps the last
  (r, s') seen after each tried (s, a); after the real update, planning_steps updates of tried pairs (a tried
  state drawn uniformly, then one of its tried actions) with the reward r + kappa * sqrt(tau), tau the learning
  ticks since the pair was last tried for real.
- ``ruql``: repeated-update Q-learning (Abdallah and Kaisers, JMLR 2016): the taken action's update repeated
  1 / pi(s, a) times, in closed form, pi the probability the epsilon-greedy policy gave the action.
- ``restart_oracle``: ``q_learning`` that, told the world changed (``JointAgent.world_changed``), starts again
  from the initial tables and the first episode's epsilon: a bound, not a method.

Exploring picks an action uniformly at random (it may coincide with the greedy one).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from biplab.rl.config import ALGORITHM_NAMES, AgentConfig
from biplab.rl.core import decayed_epsilon, greedy_action


def _paper_threshold(config: AgentConfig, episode: int) -> float:
    return config.epsilon * config.epsilon_decay


def _textbook_epsilon(config: AgentConfig, episode: int) -> float:
    return decayed_epsilon(config.epsilon, config.epsilon_decay, max(0, episode - config.epsilon_hold_episodes))


@dataclass(frozen=True)
class Algorithm:
    """A named learning rule: how u decides explore/exploit, and whether Q decays between episodes."""

    name: str
    # The threshold compared with u in an episode (episode = completed learning episodes so far).
    threshold: Callable[[AgentConfig, int], float]
    # True: exploit when u < threshold (the paper); False: explore when u < threshold (textbook).
    exploit_below: bool
    # True: Q <- epsilon * Q at every (learning) episode end.
    forgets: bool
    # True: Q <- Q + q_decay_rate * (Q0 - Q) on every learning tick, before the update (q_decay).
    decays_per_tick: bool = False
    # True: Dyna-Q+ planning updates after every learning tick's update.
    plans: bool = False
    # True: the taken action's update is repeated 1 / pi(s, a) times (RUQL's closed form).
    repeats_update: bool = False
    # True: world_changed() resets the tables and the exploration schedule (restart_oracle).
    restarts: bool = False
    # True: the threshold decays with every learning episode (epsilon * epsilon_decay ** k), so a longer learning
    # phase may take a slower decay (the experiment's epsilon_decay_strides); False: one constant threshold.
    anneals: bool = True

    def explores(self, u: float, threshold: float) -> bool:
        """Whether the draw u means exploring under this rule's threshold."""
        below = u < threshold
        return not below if self.exploit_below else below

    def explore_probability(self, threshold: float) -> float:
        """P(explore) for u ~ U(0, 1): the threshold (textbook) or 1 - threshold (the paper), within [0, 1]."""
        p = min(max(threshold, 0.0), 1.0)
        return 1.0 - p if self.exploit_below else p


ALGORITHMS: dict[str, Algorithm] = {
    "paper_threshold": Algorithm("paper_threshold", _paper_threshold, exploit_below=True, forgets=False,
                                 anneals=False),
    "paper_decay": Algorithm("paper_decay", _textbook_epsilon, exploit_below=False, forgets=True),
    "q_learning": Algorithm("q_learning", _textbook_epsilon, exploit_below=False, forgets=False),
    "q_decay": Algorithm("q_decay", _textbook_epsilon, exploit_below=False, forgets=False, decays_per_tick=True),
    "dyna_q_plus": Algorithm("dyna_q_plus", _textbook_epsilon, exploit_below=False, forgets=False, plans=True),
    "ruql": Algorithm("ruql", _textbook_epsilon, exploit_below=False, forgets=False, repeats_update=True),
    "restart_oracle": Algorithm("restart_oracle", _textbook_epsilon, exploit_below=False, forgets=False,
                                restarts=True),
}
assert tuple(ALGORITHMS) == ALGORITHM_NAMES, "config.ALGORITHM_NAMES must list the registry"


def get_algorithm(name: str) -> Algorithm:
    """The registered algorithm of a name; an unknown name raises ValueError listing the known ones."""
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise ValueError(f"unknown algorithm {name!r}; known: {', '.join(ALGORITHMS)}") from None


@dataclass(frozen=True)
class Selection:
    """Outcome of one action selection: the action index, the draw u in [0, 1) and whether it explored."""

    action: int
    random_value: float
    explored: bool


def select_action(
    q_row: np.ndarray, algorithm: Algorithm, threshold: float, tie_break: str, rng: np.random.Generator
) -> Selection:
    """Draw u = rng.random(); explore -> rng.integers(n_actions), else the greedy action (ties per tie_break)."""
    u = float(rng.random())
    if algorithm.explores(u, threshold):
        return Selection(int(rng.integers(len(q_row))), u, True)
    return Selection(greedy_action(q_row, tie_break, rng), u, False)
