"""Read-only access to a biplab database: opening it, the views for common questions, and query -> DataFrame.

Every function here reads; nothing writes the database. The views are TEMP views of the connection, so they exist
only for the session and never touch the file.
"""

from __future__ import annotations

import json
import os

import duckdb

from biplab.record import RecordError, connect_readonly
from biplab.record.schema import run_ids_in

JOINT_ORDER = ("hip", "knee", "ankle")  # the paper trains hip, then knee, then ankle
PHASE_ORDER = ("learn", "execute")

_JOINT_POS = "list_position(['hip', 'knee', 'ankle'], joint)"
_PHASE_POS = "list_position(['learn', 'execute'], phase)"
_RUN_POS = "(SELECT r.started_at FROM runs r WHERE r.run_id = v.run_id), run_id"

# name -> (meaning, SQL). Created as TEMP views on every analysis connection (see README "Analysis"), in this order
# (a view may use the ones before it). Every view has an ORDER BY: runs in start order, stride counts ascending,
# learning before execution, hip, knee, ankle (the paper's order).
VIEWS: dict[str, tuple[str, str]] = {
    "run_tick": (
        "per run, the typical iteration in seconds, read off the steps' simulated times (the median step from one "
        "iteration of an episode to its next, rounded to the microsecond; before schema 4 one control tick)",
        """SELECT run_id, round(median(d), 6) AS tick_s FROM (
               SELECT run_id, sim_time_s - lag(sim_time_s) OVER (
                   PARTITION BY run_id, phase, n_strides, stride, leg, joint ORDER BY iteration) AS d FROM steps)
           WHERE d > 0 GROUP BY run_id ORDER BY run_id"""),
    "episode_index": (
        "episodes with `episode`, the joint's 1-based episode number in its session and phase in time order (by "
        "the episode's first tick, `start_step`; an episode of 0 ticks, cut by a fall before its window opened, "
        "after the others of its stride), and `sim_duration_s`, its simulated time (from its opening to its end; "
        "to the microsecond; rows recorded before schema 4, one tick an iteration: iterations x the run's tick)",
        f"""SELECT v.*, row_number() OVER (PARTITION BY run_id, phase, n_strides, joint
                                           ORDER BY stride, start_step NULLS LAST, leg) AS episode
           FROM (SELECT e.*, s.start_step,
                        coalesce(round(e.sim_time_s - e.sim_start_s, 6), e.iterations * t.tick_s) AS sim_duration_s
                 FROM episodes e
                 LEFT JOIN (SELECT run_id, phase, n_strides, stride, leg, joint, min(step) AS start_step
                            FROM steps GROUP BY ALL) s USING (run_id, phase, n_strides, stride, leg, joint)
                 LEFT JOIN run_tick t USING (run_id)) v
           ORDER BY {_RUN_POS}, n_strides, {_PHASE_POS}, {_JOINT_POS}, episode"""),
    "episode_summary": (
        "per run, stride count, joint and phase: episodes, iterations (mean, median, min, max), goal rate, wall "
        "and simulated time, total reward, mean random value and falls",
        f"""SELECT * FROM (
               SELECT run_id, n_strides, joint, phase, count(*) AS episodes,
                      avg(iterations) AS mean_iterations, median(iterations) AS median_iterations,
                      min(iterations) AS min_iterations, max(iterations) AS max_iterations,
                      avg(reached_goal::INT) AS reached_rate, sum(duration_s) AS wall_s,
                      sum(sim_duration_s) AS sim_s, sum(total_reward) AS total_reward,
                      avg(mean_random) AS mean_random, sum(fell::INT) AS falls
               FROM episode_index GROUP BY ALL) v
           ORDER BY {_RUN_POS}, n_strides, {_JOINT_POS}, {_PHASE_POS}"""),
    "phase_comparison": (
        "learning beside execution per run, stride count and joint (the paper's Figures 9-11 in numbers)",
        f"""SELECT * FROM (
               SELECT run_id, n_strides, joint,
                  max(mean_iterations) FILTER (WHERE phase = 'learn') AS learn_mean_iterations,
                  max(mean_iterations) FILTER (WHERE phase = 'execute') AS execute_mean_iterations,
                  max(max_iterations) FILTER (WHERE phase = 'learn') AS learn_max_iterations,
                  max(min_iterations) FILTER (WHERE phase = 'learn') AS learn_min_iterations,
                  max(max_iterations) FILTER (WHERE phase = 'execute') AS execute_max_iterations,
                  max(min_iterations) FILTER (WHERE phase = 'execute') AS execute_min_iterations,
                  max(sim_s) FILTER (WHERE phase = 'learn') AS learn_sim_s,
                  max(sim_s) FILTER (WHERE phase = 'execute') AS execute_sim_s,
                  max(wall_s) FILTER (WHERE phase = 'learn') AS learn_wall_s,
                  max(wall_s) FILTER (WHERE phase = 'execute') AS execute_wall_s
               FROM episode_summary GROUP BY ALL) v
           ORDER BY {_RUN_POS}, n_strides, {_JOINT_POS}"""),
    "falls": (
        "per run, each stride that fell or that the lost rule reset, with the stride's first contact other than a "
        "foot on the floor (`contact`, what touched: often seconds before the fall) and its simulated time "
        "(NULL in files recorded before schema 5)",
        f"""SELECT * FROM (
               SELECT run_id, n_strides, phase, stride, fell, lost, contact, contact_s, distance_to_target,
                      objects_reached FROM gait WHERE fell OR lost) v
           ORDER BY {_RUN_POS}, n_strides, {_PHASE_POS}, stride"""),
    "run_summary": (
        "per run: status, algorithm, seed, episodes and steps recorded",
        """SELECT r.run_id, r.status, r.algorithm, r.seed, r.started_at,
                  (SELECT count(*) FROM episodes e WHERE e.run_id = r.run_id) AS episodes,
                  (SELECT count(*) FROM steps s WHERE s.run_id = r.run_id) AS steps
           FROM runs r ORDER BY r.started_at, r.run_id"""),
    "optimal_strategy": (
        "per episode and state, the final Q matrix's greedy action (ties: lowest action) and its Q value",
        f"""SELECT * FROM (
               SELECT run_id, phase, n_strides, stride, leg, joint, state,
                      arg_max(action, q) AS action, max(q) AS q
               FROM (SELECT * FROM q_values ORDER BY action)
               GROUP BY ALL) v
           ORDER BY {_RUN_POS}, n_strides, {_PHASE_POS}, stride, leg, {_JOINT_POS}, state"""),
}


class AnalysisError(Exception):
    """Bad input for analysis (missing or foreign file, no runs, unknown run, failing or writing query)."""


def open_db(path: str | os.PathLike) -> duckdb.DuckDBPyConnection:
    """A read-only connection with the analysis views; any problem with the file raises AnalysisError."""
    try:
        con = connect_readonly(path)
    except FileNotFoundError as exc:
        raise AnalysisError(str(exc)) from None
    except (RecordError, duckdb.Error, OSError) as exc:
        raise AnalysisError(str(exc).splitlines()[0]) from None
    for name, (_, sql) in VIEWS.items():
        con.execute(f"CREATE TEMP VIEW {name} AS {sql}")
    return con


def runs_frame(con: duckdb.DuckDBPyConnection, run_ids=None):
    """The selected runs (all when run_ids is empty) with `label` (r1, r2, ... by start time) and `group` (runs
    that differ only by seed share a group; its name is the algorithm, suffixed when two configs share one)."""
    df = con.sql("SELECT run_id, status, algorithm, seed, config, started_at FROM runs "
                 "ORDER BY started_at, run_id").fetchdf()
    if df.empty:
        raise AnalysisError("the database holds no runs")
    df["label"] = [f"r{i}" for i in range(1, len(df) + 1)]
    if run_ids:
        unknown = [r for r in run_ids if r not in set(df["run_id"])]
        if unknown:
            raise AnalysisError(f"unknown run id(s): {', '.join(unknown)} (known: {', '.join(df['run_id'])})")
        df = df[df["run_id"].isin(list(run_ids))].reset_index(drop=True)
    keys = []
    for text in df["config"]:
        cfg = json.loads(text) if text else {}
        cfg.pop("seed", None)
        keys.append(json.dumps(cfg, sort_keys=True))
    df["config_key"] = keys
    names: dict[str, str] = {}
    for algorithm, key in zip(df["algorithm"], df["config_key"]):
        if key not in names:
            same = sum(1 for k in names if names[k].split(" #")[0] == algorithm)
            names[key] = algorithm if same == 0 else f"{algorithm} #{same + 1}"
    df["group"] = [names[k] for k in df["config_key"]]
    return df.drop(columns=["config"])


def in_runs(runs) -> str:
    """The SQL condition selecting the runs of ``runs`` (a runs_frame)."""
    return run_ids_in(runs["run_id"])


def steps_query(runs) -> str:
    """SQL for the selected runs' steps, workbook 1's columns, in session, phase and tick order."""
    return ("SELECT run_id, n_strides, phase, stride, leg, joint, iteration, step, state, action, next_state, "
            "sim_time_s, reward, random_value, explored, q_value "
            f"FROM steps WHERE {in_runs(runs)} ORDER BY run_id, n_strides, phase DESC, step, joint")


EPISODE_ORDER = f"{_RUN_POS}, n_strides, {_PHASE_POS}, {_JOINT_POS}, episode"  # over a relation aliased v


def episodes_frame(con: duckdb.DuckDBPyConnection, runs):
    """The selected runs' episodes (view episode_index) in run, session, phase, joint and episode order."""
    return con.sql(f"SELECT * FROM episode_index v WHERE {in_runs(runs)} ORDER BY {EPISODE_ORDER}").fetchdf()


def q_values_arrays(con: duckdb.DuckDBPyConnection, runs) -> dict:
    """The selected runs' final Q matrices as numpy columns ``ek``, ``state``, ``action``, ``q`` sorted by ek,
    state and action, where ``ek`` is the episode's row in :func:`episodes_frame` (0-based). An integer key
    instead of the six key columns: fetching those as Python strings cost more than the query itself."""
    return con.execute(
        "SELECT e.ek, q.state, q.action, q.q FROM q_values q JOIN "
        "(SELECT run_id, phase, n_strides, stride, leg, joint, "
        f"row_number() OVER (ORDER BY {EPISODE_ORDER}) - 1 AS ek FROM episode_index v WHERE {in_runs(runs)}) e "
        "USING (run_id, phase, n_strides, stride, leg, joint) ORDER BY e.ek, q.state, q.action"
    ).fetchnumpy()
