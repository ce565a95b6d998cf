"""Statistics of the forgetting study beyond ``biplab.analysis.seeds`` (the IQM and its stratified bootstrap):
the probability of improvement and the recovery after a change, in a few lines each (numpy only).

Probability of improvement (Agarwal et al., NeurIPS 2021, "Deep RL at the edge of the statistical precipice"):
P(X > Y), the probability that a run of algorithm X does better than a run of algorithm Y on a task, estimated over
their seeds by the Mann-Whitney U statistic, U / (n m) with U = sum over all pairs of S(x_i, y_j), S = 1 when x_i is
better, 1/2 when tied, 0 when worse; over several tasks, the mean of the tasks' probabilities. Here *better is
fewer iterations* (a joint that reaches its goal in fewer iterations), so S(x, y) = 1 when x < y: 0.5 is no
difference, above 0.5 X needs fewer iterations than Y more often than not.
"""

from __future__ import annotations

import numpy as np

RECOVERY_TOLERANCE = 0.10  # back "within 10 %" of the level before the change: at most 10 % above it


def probability_of_improvement(x, y) -> float:
    """P(X better than Y) over the pairs of one task's scores, lower scores better: (#{x_i < y_j} + #{x_i = y_j} / 2)
    / (n m). NaN when either side has no score."""
    x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    if x.size == 0 or y.size == 0:
        return float("nan")
    less = (x[:, None] < y[None, :]).sum()
    ties = (x[:, None] == y[None, :]).sum()
    return float((less + 0.5 * ties) / (x.size * y.size))


def average_probability_of_improvement(x_tasks, y_tasks) -> float:
    """The mean over tasks of ``probability_of_improvement`` (``x_tasks[k]`` and ``y_tasks[k]``: the two
    algorithms' scores on task k, one per seed), as Agarwal et al. aggregate it."""
    if len(x_tasks) != len(y_tasks) or not len(x_tasks):
        raise ValueError("both algorithms need scores on the same, non-empty list of tasks")
    return float(np.mean([probability_of_improvement(x, y) for x, y in zip(x_tasks, y_tasks)]))


def recovery(after, level: float, window: int, tolerance: float = RECOVERY_TOLERANCE) -> int | None:
    """How many values of ``after`` (a run's scores from the change on, in order; NaN: none at that place) pass until
    their rolling mean (the last ``window`` places, fewer at the start, NaN left out) is back within ``tolerance``
    of ``level``: scores are iterations, lower is better, so back means at most (1 + tolerance) x level (below the
    level is better than back: a session still learning keeps going down). None when it never is."""
    after = np.asarray(after, dtype=float)
    for k in range(1, after.size + 1):
        recent = after[max(0, k - window):k]
        recent = recent[~np.isnan(recent)]
        if recent.size and recent.mean() <= (1.0 + tolerance) * level:
            return k
    return None


def probability_of_improvement_interval(x_tasks, y_tasks, reps: int = 2000, level: float = 0.95,
                                        seed: int = 0) -> tuple[float, float]:
    """The percentile interval of ``average_probability_of_improvement`` over bootstrap resamples that draw each
    algorithm's seeds with replacement within each task (stratified, as Agarwal et al.'s intervals)."""
    rng = np.random.default_rng(seed)
    per_task = []
    for x, y in zip(x_tasks, y_tasks):
        x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
        if x.size == 0 or y.size == 0:
            per_task.append(np.full(reps, np.nan))
            continue
        xs = x[rng.integers(0, x.size, size=(reps, x.size))][:, :, None]
        ys = y[rng.integers(0, y.size, size=(reps, y.size))][:, None, :]
        per_task.append(((xs < ys) + 0.5 * (xs == ys)).mean(axis=(1, 2)))
    dist = np.mean(per_task, axis=0)
    tail = 100 * (1 - level) / 2
    lo, hi = np.percentile(dist, [tail, 100 - tail])
    return float(lo), float(hi)
