"""The forgetting study's analysis: from a study's database only, per algorithm and change of the world, how many
iterations the joints need after the change, how soon they are back to their level before it, how often the biped
fell, and how often the algorithm beats plain Q-learning; ``study.md``, its figures and the JSON cells.

Scores. A stride's score is the mean iterations of its six joint episodes (both legs' hip, knee
and ankle); strides in which the biped fell are left out (their episodes were cut short by the fall, which would
count as fast) and counted as falls instead. The change is at the stride the run's ``events`` row names (for
``none``, the stride the change would have been at: the config's ``change_stride``, 0 meaning the middle).

- ``iqm_iterations_after``: the interquartile mean over seeds and the strides from the change on, with its 95 %
  stratified bootstrap interval (tasks: the stride places; ``biplab.analysis.seeds``).
- ``recovery_episodes``: per seed, the level before the change is the mean score of the ``LEVEL_STRIDES`` strides
  before it; recovery is the number of strides from the change until the rolling mean of the last
  ``WINDOW_STRIDES`` scores (fewer at first) is back within 10 % of that level (at most 1.1 x it: lower is
  better), in episodes of a joint (two per stride,
  one per leg); a seed that never gets back counts as the run's whole rest (censored, ``not_recovered``). The IQM
  over seeds, with its 95 % bootstrap interval.
- ``probability_of_improvement_over_q_learning``: P(the algorithm needs fewer iterations after the change than
  q_learning) over the two algorithms' seeds, per joint (the tasks: a seed's mean iterations of that joint after
  the change), averaged over the joints (``biplab.study.stats``).
"""

from __future__ import annotations

import json
import math
import pathlib

import numpy as np
import pandas as pd

from biplab.analysis.seeds import interval, iqm
from biplab.record import connect_readonly
from biplab.study import stats

LEVEL_STRIDES = 10  # the level before the change: the mean of this many strides' scores before it
WINDOW_STRIDES = 5  # the rolling mean's window for recovery (ten episodes of each joint, as the report's figures)
BASELINE = "q_learning"
CHANGE_ORDER = ("none", "weak_servo", "new_goals")
JOINTS = ("hip", "knee", "ankle")


def _runs(con) -> pd.DataFrame:
    runs = con.execute("SELECT run_id, seed, algorithm, config FROM runs WHERE status = 'complete' "
                       "ORDER BY run_id").fetchdf()
    configs = [json.loads(c) for c in runs.pop("config")]
    runs["change"] = [c.get("change", "none") for c in configs]
    runs["n_strides"] = [c["strides"][0] for c in configs]
    runs["planned_at"] = [c.get("change_stride", 0) or c["strides"][0] // 2 + 1 for c in configs]
    events = con.execute("SELECT run_id, min(stride) AS at FROM events WHERE phase = 'learn' GROUP BY run_id"
                         ).fetchdf()
    runs = runs.merge(events, on="run_id", how="left")
    missing = runs[(runs["change"] != "none") & runs["at"].isna()]
    if len(missing):
        raise ValueError(f"run {missing['run_id'].iloc[0]} has a change but no events row")
    runs["at"] = runs["at"].fillna(runs["planned_at"]).astype(int)
    return runs


def _scores(con) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(per run and stride: score and fell; per run, stride and joint: mean iterations) of the learning strides."""
    strides = con.execute(
        "SELECT run_id, stride, avg(iterations) AS score, bool_or(fell) AS fell FROM episodes WHERE phase = 'learn' "
        "GROUP BY ALL ORDER BY ALL").fetchdf()
    joints = con.execute(
        "SELECT e.run_id, e.stride, e.joint, avg(e.iterations) AS score FROM episodes e WHERE e.phase = 'learn' "
        "AND NOT EXISTS (SELECT 1 FROM episodes f WHERE f.run_id = e.run_id AND f.phase = 'learn' "
        "AND f.stride = e.stride AND f.fell) GROUP BY ALL ORDER BY ALL").fetchdf()
    return strides, joints


def per_run(runs: pd.DataFrame, strides: pd.DataFrame) -> pd.DataFrame:
    """Per run: the scores by stride (NaN where it fell), the level before the change, the recovery in episodes
    (and whether it was reached), the falls before and after and the mean score after."""
    rows = []
    for run in runs.itertuples():
        d = strides[strides["run_id"] == run.run_id].set_index("stride")
        s = np.full(run.n_strides, np.nan)
        ok = d[~d["fell"].astype(bool)]
        s[ok.index.to_numpy() - 1] = ok["score"].to_numpy()
        before, after = s[max(0, run.at - 1 - LEVEL_STRIDES):run.at - 1], s[run.at - 1:]
        level = float(np.nanmean(before)) if np.isfinite(before).any() else math.nan
        k = stats.recovery(after, level, WINDOW_STRIDES) if math.isfinite(level) else None
        fell = d["fell"].astype(bool)
        rows.append(dict(run_id=run.run_id, algorithm=run.algorithm, change=run.change, seed=int(run.seed),
                         at=int(run.at), scores=s, level=level, recovered=k is not None,
                         recovery_episodes=2 * (k if k is not None else after.size),
                         falls_before=int(fell[fell.index < run.at].sum()),
                         falls_after=int(fell[fell.index >= run.at].sum())))
    return pd.DataFrame(rows)


def _joint_after(joints: pd.DataFrame, runs: pd.DataFrame) -> dict:
    """run_id -> joint -> mean iterations of the joint's episodes from the change on (strides without a fall)."""
    at = dict(zip(runs["run_id"], runs["at"]))
    j = joints[joints["stride"] >= joints["run_id"].map(at)]
    means = j.groupby(["run_id", "joint"])["score"].mean()
    return {run: {joint: float(means.get((run, joint), math.nan)) for joint in JOINTS} for run in runs["run_id"]}


def _pi(cell: pd.DataFrame, base: pd.DataFrame | None, joint_after: dict, reps: int) -> tuple:
    """(P(better than the baseline), its 95 % interval), (None, None) without the baseline."""
    if base is None or base.empty:
        return None, None
    tasks = [[[joint_after[r][j] for r in d["run_id"] if math.isfinite(joint_after[r][j])] for j in JOINTS]
             for d in (cell, base)]
    return (stats.average_probability_of_improvement(*tasks),
            list(stats.probability_of_improvement_interval(*tasks, reps=reps)))


def _cell(cell: pd.DataFrame, base: pd.DataFrame | None, joint_after: dict, reps: int) -> dict:
    after = np.array([r.scores[r.at - 1:] for r in cell.itertuples()])  # seeds x strides after (equal lengths)
    before = np.array([r.scores[max(0, r.at - 1 - LEVEL_STRIDES):r.at - 1] for r in cell.itertuples()])
    places = [col[np.isfinite(col)] for col in after.T]
    recovery = cell["recovery_episodes"].to_numpy(dtype=float)
    finite = after[np.isfinite(after)]
    pi, pi_ci = _pi(cell, base, joint_after, reps)
    return _finite(algorithm=cell["algorithm"].iloc[0], change=cell["change"].iloc[0], seeds=int(len(cell)),
                change_stride=int(cell["at"].iloc[0]), strides_after=int(after.shape[1]),
                iqm_iterations_after=float(iqm(finite)) if finite.size else None,
                ci95=list(interval(places, reps)) if finite.size else None,
                iqm_iterations_before=float(iqm(before[np.isfinite(before)])) if np.isfinite(before).any() else None,
                recovery_episodes=float(iqm(recovery)), recovery_episodes_ci95=list(interval([recovery], reps)),
                not_recovered=int((~cell["recovered"]).sum()), falls=int(cell["falls_after"].sum()),
                falls_before=int(cell["falls_before"].sum()),
                probability_of_improvement_over_q_learning=pi, probability_of_improvement_ci95=pi_ci,
                run_ids=list(cell["run_id"]))


def _finite(**cell) -> dict:
    """The cell with NaN as None (JSON has no NaN)."""
    fix = lambda v: None if isinstance(v, float) and math.isnan(v) else v  # noqa: E731
    return {k: [fix(x) for x in v] if isinstance(v, list) else fix(v) for k, v in cell.items()}


def ordered(values, order) -> list:
    """The distinct ``values``, those in ``order`` first in its order, then the rest alphabetically."""
    return sorted(set(values), key=lambda v: (order.index(v) if v in order else len(order), v))


def analyse(db_path, reps: int = 2000, run_ids=None) -> tuple[list[dict], pd.DataFrame]:
    """The study's cells (one dict per algorithm and change, see the module doc) and its per-run table, read from
    the database at ``db_path`` (complete runs only; of ``run_ids`` when given)."""
    con = connect_readonly(db_path)
    try:
        runs = _runs(con)
        strides, joints = _scores(con)
    finally:
        con.close()
    if run_ids is not None:
        runs = runs[runs["run_id"].isin(set(run_ids))].reset_index(drop=True)
    if runs.empty:
        raise ValueError(f"{db_path} holds no complete run")
    table = per_run(runs, strides)
    joint_after = _joint_after(joints, runs)
    cells = []
    for change in ordered(table["change"], CHANGE_ORDER):
        of_change = table[table["change"] == change]
        base = of_change[of_change["algorithm"] == BASELINE]
        for algorithm in ordered(of_change["algorithm"], ()):
            cell = of_change[of_change["algorithm"] == algorithm]
            cells.append(_cell(cell, base if len(base) else None, joint_after, reps))
    return cells, table


def fastest(cells: list[dict]) -> dict:
    """Per change: the cells with the fewest recovery episodes (IQM; all of them when tied)."""
    out = {}
    for change in ordered([c["change"] for c in cells], CHANGE_ORDER):
        of = [c for c in cells if c["change"] == change]
        best = min(c["recovery_episodes"] for c in of)
        out[change] = [c for c in of if c["recovery_episodes"] == best]
    return out
