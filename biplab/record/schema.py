"""The recorded data's contract: tables, columns, SQL and Arrow types, units, and the checks every batch passes.

This module is the one definition shared by the sinks (which write it) and analysis (which reads it). A change
to any table or column here is a change of ``SCHEMA_VERSION``; a database written under another version is refused
rather than silently mixed.

Conventions: angles in degrees, positions in metres (world frame, x forward, y left), times in seconds, rewards
dimensionless. ``stride`` is 1-based; ``step`` is the run's control tick (unique over the run, monotonic within a session; session
i counts from i x 10,000,000 so that sessions can run in parallel).
``n_strides`` is the stride count of the experiment setting a row belongs to (the paper learns and executes walks of
several lengths). Floating-point NaN is read as missing (NULL) on the way in.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

import pyarrow as pa
import pyarrow.compute as pc

# Bump on any change to TABLES (names, columns, types, nullability, allowed values, keys).
SCHEMA_VERSION = 5
# Older versions this biplab upgrades in place when it opens a file for writing (see DuckDBSink).
UPGRADABLE_FROM = (1, 2, 3, 4)

PHASES = ("learn", "execute")
LEGS = ("left", "right")
JOINTS = ("hip", "knee", "ankle")
EVENT_KINDS = ("weak_servo", "new_goals")  # the changes of the world (biplab.sim.world_change, but "none")
RUN_STATUSES = ("running", "complete", "interrupted", "failed")
# How an episode ended (episodes.end_reason); "window" only in rows written before version 4.
END_REASONS = ("goal", "stuck", "fall", "window")
FINAL_STATUSES = ("complete", "interrupted", "failed")

# DuckDB type -> Arrow type used for validated batches.
ARROW_TYPES: dict[str, pa.DataType] = {
    "VARCHAR": pa.string(),
    "JSON": pa.string(),
    "INTEGER": pa.int32(),
    "BIGINT": pa.int64(),
    "DOUBLE": pa.float64(),
    "BOOLEAN": pa.bool_(),
    "TIMESTAMPTZ": pa.timestamp("us", tz="UTC"),
    "BLOB": pa.binary(),
}


@dataclasses.dataclass(frozen=True)
class Column:
    """One column: name, DuckDB type, unit ('' when dimensionless or categorical), meaning, and value checks."""

    name: str
    sql_type: str
    unit: str
    doc: str
    nullable: bool = False
    # Allowed values of a categorical column (checked in Python and by a CHECK constraint).
    values: tuple[str, ...] | None = None
    # Smallest allowed value of a numeric column.
    minimum: int | None = None

    @property
    def arrow_type(self) -> pa.DataType:
        """The Arrow type a validated batch holds for this column."""
        return ARROW_TYPES[self.sql_type]

    def ddl(self) -> str:
        """The column's definition inside CREATE TABLE."""
        parts = [self.name, self.sql_type]
        if not self.nullable:
            parts.append("NOT NULL")
        if self.values is not None:
            allowed = ", ".join(f"'{v}'" for v in self.values)
            parts.append(f"CHECK ({self.name} IN ({allowed}))")
        if self.minimum is not None:
            parts.append(f"CHECK ({self.name} >= {self.minimum})")
        return " ".join(parts)


@dataclasses.dataclass(frozen=True)
class Table:
    """One table: its columns in order, its primary key (empty for high-volume tables) and its meaning."""

    name: str
    doc: str
    columns: tuple[Column, ...]
    primary_key: tuple[str, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        """Column names in table order."""
        return tuple(c.name for c in self.columns)

    @property
    def batch_columns(self) -> tuple[Column, ...]:
        """Columns a batch supplies: all but ``run_id``, which the sink fills from the batch's run."""
        return tuple(c for c in self.columns if c.name != "run_id")

    @property
    def arrow_schema(self) -> pa.Schema:
        """Arrow schema of the full table (run_id included)."""
        return pa.schema([pa.field(c.name, c.arrow_type, nullable=c.nullable) for c in self.columns])

    def ddl(self) -> str:
        """CREATE TABLE statement."""
        lines = [c.ddl() for c in self.columns]
        if self.primary_key:
            lines.append(f"PRIMARY KEY ({', '.join(self.primary_key)})")
        body = ",\n    ".join(lines)
        return f"CREATE TABLE {self.name} (\n    {body}\n)"


def _c(name, sql_type, unit, doc, **kw) -> Column:
    return Column(name, sql_type, unit, doc, **kw)


_RUN_ID = _c("run_id", "VARCHAR", "", "run identifier (runs.run_id)")
_PHASE = _c("phase", "VARCHAR", "", "learn: Q updated every tick; execute: actions read from the lookup table",
            values=PHASES)
_N_STRIDES = _c("n_strides", "INTEGER", "strides", "stride count of the experiment setting", minimum=1)
_STRIDE = _c("stride", "INTEGER", "", "stride within the setting, 1-based", minimum=1)
_LEG = _c("leg", "VARCHAR", "", "leg whose joint is learning", values=LEGS)
_JOINT = _c("joint", "VARCHAR", "", "joint of that leg", values=JOINTS)
_EPISODE_KEY = (_RUN_ID, _PHASE, _N_STRIDES, _STRIDE, _LEG, _JOINT)
_STEP = _c("step", "BIGINT", "ticks", "the run's control tick: session i (0-based, in the config's stride order) "
           "counts from i x 10,000,000; the same value is the Rerun recording's step timeline", minimum=0)

META = Table(
    "meta",
    "key/value facts about the file itself: schema_version, created_at (ISO 8601 UTC), biplab_version",
    (
        _c("key", "VARCHAR", "", "fact name"),
        _c("value", "VARCHAR", "", "fact value as text"),
    ),
    primary_key=("key",),
)

RUNS = Table(
    "runs",
    "one row per run: identity, seed, resolved config and lifecycle",
    (
        _RUN_ID,
        _c("status", "VARCHAR", "", "running until finished; then complete, interrupted or failed. A 'running' "
           "row whose heartbeat_at is old marks a crashed run", values=RUN_STATUSES),
        _c("seed", "BIGINT", "", "root seed all random streams are spawned from"),
        _c("algorithm", "VARCHAR", "", "learning rule name (biplab.rl ALGORITHMS key)"),
        _c("config", "JSON", "", "the resolved run configuration"),
        _c("started_at", "TIMESTAMPTZ", "UTC", "wall-clock start"),
        _c("finished_at", "TIMESTAMPTZ", "UTC", "wall-clock end; NULL while running or after a crash",
           nullable=True),
        _c("heartbeat_at", "TIMESTAMPTZ", "UTC", "wall-clock time of the last committed write of this run",
           nullable=True),
        _c("biplab_version", "VARCHAR", "", "biplab.__version__ that wrote the run"),
        _c("rrd_path", "VARCHAR", "", "the run's Rerun recording, relative to the database's directory; NULL "
           "when none was made", nullable=True),
    ),
    primary_key=("run_id",),
)

EPISODES = Table(
    "episodes",
    "one row per joint episode (one joint of one leg reaching for its goal in one stride); written last in its "
    "transaction, so its presence means the episode's steps and Q values are complete",
    _EPISODE_KEY
    + (
        _c("iterations", "INTEGER", "", "iterations the episode took (an action and the joint's move to its next "
           "stable state; before schema 4 one control tick each)", minimum=0),
        _c("total_reward", "DOUBLE", "", "sum of rewards over the episode"),
        _c("mean_random", "DOUBLE", "", "mean of the exploration random draws; NULL when none were drawn",
           nullable=True),
        _c("duration_s", "DOUBLE", "s", "wall-clock duration"),
        _c("sim_time_s", "DOUBLE", "s", "simulated time at the end of the episode"),
        _c("start_deg", "DOUBLE", "deg", "joint angle at the start"),
        _c("goal_deg", "DOUBLE", "deg", "goal joint angle"),
        _c("reached_goal", "BOOLEAN", "", "the joint reached its goal state"),
        _c("lookup_misses", "INTEGER", "", "execute-phase states missing from the lookup table (0 in learn)",
           minimum=0),
        _c("fell", "BOOLEAN", "", "the biped fell during the episode"),
        _c("end_reason", "VARCHAR", "", "how the episode ended: goal (reached), stuck (the stuck rule moved the joint "
           "on: past the stuck limit or, in execution, at a cycle in the lookup table), fall; rows upgraded from "
           "version 3 or older: window (their swing window closed first)", values=END_REASONS),
        _c("stuck_moves", "INTEGER", "", "ticks the stuck rule moved the joint on (past the limit: after the "
           "agent's iterations; a lookup-table cycle: among them); NULL in rows upgraded from version 3 or older",
           nullable=True, minimum=0),
        _c("sim_start_s", "DOUBLE", "s", "simulated time when the episode opened; NULL in rows upgraded from "
           "version 3 or older (their episodes took one tick an iteration)", nullable=True),
    ),
    primary_key=tuple(c.name for c in _EPISODE_KEY),
)

STEPS = Table(
    "steps",
    "one row per iteration of a joint episode (an action, then the joint's move to its next stable state; "
    "before schema 4 an iteration was one control tick)",
    _EPISODE_KEY
    + (
        _c("iteration", "INTEGER", "", "iteration within the episode, 0-based", minimum=0),
        _STEP,
        _c("sim_time_s", "DOUBLE", "s", "simulated time at the tick the iteration ended"),
        _c("state", "INTEGER", "", "discretised joint-angle state before the action", minimum=0),
        _c("action", "INTEGER", "", "action index (a step of the joint's target)", minimum=0),
        _c("next_state", "INTEGER", "", "state reached after the action", minimum=0),
        _c("angle_deg", "DOUBLE", "deg", "joint angle reached"),
        _c("goal_deg", "DOUBLE", "deg", "goal joint angle"),
        _c("reward", "DOUBLE", "", "reward of the reached angle"),
        _c("random_value", "DOUBLE", "", "the exploration random draw in [0, 1); NULL when none was drawn",
           nullable=True),
        _c("explored", "BOOLEAN", "", "the action was exploratory rather than greedy/lookup"),
        _c("q_value", "DOUBLE", "", "Q(state, action) after this iteration's update"),
        _c("zmp_x", "DOUBLE", "m", "zero-moment point x (world); NULL without foot contact", nullable=True),
        _c("zmp_y", "DOUBLE", "m", "zero-moment point y (world); NULL without foot contact", nullable=True),
        _c("zmp_inside", "BOOLEAN", "", "ZMP inside the support polygon; NULL without foot contact",
           nullable=True),
    ),
)

LOOKUP = Table(
    "lookup",
    "the lookup table learnt for each (setting, leg, joint): one row per visited state",
    (
        _RUN_ID, _N_STRIDES, _LEG, _JOINT,
        _c("state", "INTEGER", "", "visited state", minimum=0),
        _c("action", "INTEGER", "", "execution's action in the state: the best tried one by the lookup "
           "table's own backed-up values (config lookup_values 'backup', the default) or the Q table's greedy "
           "one when the state was last updated ('q')", minimum=0),
        _c("next_state", "INTEGER", "", "state last reached after that action; -1 if never taken there",
           minimum=-1),
        _c("q_value", "DOUBLE", "", "that action's value: its backed-up value ('backup') or Q(state, action) "
           "when the state was last updated ('q')"),
    ),
    primary_key=("run_id", "n_strides", "leg", "joint", "state"),
)

Q_VALUES = Table(
    "q_values",
    "the whole Q matrix of the episode's joint at the end of each episode",
    _EPISODE_KEY
    + (
        _c("state", "INTEGER", "", "state index", minimum=0),
        _c("action", "INTEGER", "", "action index", minimum=0),
        _c("q", "DOUBLE", "", "Q(state, action)"),
    ),
)

GAIT = Table(
    "gait",
    "one row per stride: where the body is and how the walk went",
    (
        _RUN_ID, _PHASE, _N_STRIDES, _STRIDE,
        _c("torso_x", "DOUBLE", "m", "torso x (world) at the end of the stride"),
        _c("torso_y", "DOUBLE", "m", "torso y (world) at the end of the stride"),
        _c("torso_yaw_deg", "DOUBLE", "deg", "torso heading, counter-clockwise from +x"),
        _c("distance_to_target", "DOUBLE", "m", "torso to target object, ground plane"),
        _c("objects_reached", "INTEGER", "", "objects reached so far in the run", minimum=0),
        _c("zmp_inside_ratio", "DOUBLE", "", "fraction of the stride's ticks with the ZMP inside the support "
           "polygon, 0..1"),
        _c("fell", "BOOLEAN", "", "the biped fell during the stride"),
        _c("contact", "VARCHAR", "", "the stride's first contact of the robot other than a foot on the floor, as "
           "'robot geom / other geom' (a foot or shank against an object, a shank against the other leg, "
           "'torso / floor' at a fall); NULL if there was none, and in rows recorded before schema version 5",
           nullable=True),
        _c("contact_s", "DOUBLE", "s", "simulated time of that contact (the session's clock, as "
           "episodes.sim_time_s; a fall's reset restarts it); NULL with contact", nullable=True),
        _c("lost", "BOOLEAN", "", "the lost rule put the robot back at the start during the stride (no step of the "
           "stride's own for lost_after_s); NULL in rows recorded before schema version 5", nullable=True),
    ),
    primary_key=("run_id", "phase", "n_strides", "stride"),
)

DETECTIONS = Table(
    "detections",
    "one row per object detected in a torso-camera frame",
    (
        _RUN_ID, _PHASE, _N_STRIDES, _STRIDE, _STEP,
        _c("label", "VARCHAR", "", "detected object class"),
        _c("x0", "DOUBLE", "px", "bounding box left"),
        _c("y0", "DOUBLE", "px", "bounding box top"),
        _c("x1", "DOUBLE", "px", "bounding box right"),
        _c("y1", "DOUBLE", "px", "bounding box bottom"),
        _c("range_m", "DOUBLE", "m", "estimated distance from the camera"),
        _c("bearing_deg", "DOUBLE", "deg", "estimated bearing, counter-clockwise from the camera axis"),
        _c("est_x", "DOUBLE", "m", "estimated object x (world)"),
        _c("est_y", "DOUBLE", "m", "estimated object y (world)"),
        _c("true_x", "DOUBLE", "m", "ground-truth x of the matched object; NULL if none matched", nullable=True),
        _c("true_y", "DOUBLE", "m", "ground-truth y of the matched object; NULL if none matched", nullable=True),
    ),
)

EVENTS = Table(
    "events",
    "one row per change of the world a session made (biplab.sim.world_change), committed with the stride it "
    "began: the change holds from that stride on, for the rest of the session",
    (
        _RUN_ID, _PHASE, _N_STRIDES,
        _c("stride", "INTEGER", "", "the stride at whose start the change was made, 1-based", minimum=1),
        _STEP,
        _c("sim_time_s", "DOUBLE", "s", "simulated time when the change was made"),
        _c("kind", "VARCHAR", "", "what changed", values=EVENT_KINDS),
        _c("detail", "JSON", "", "the change's parameters: weak_servo {leg, share, actuators}; new_goals "
           "{step_length_scale}"),
    ),
    primary_key=("run_id", "n_strides", "phase", "stride", "kind"),
)

CHECKPOINTS = Table(
    "checkpoints",
    "the state a session needs to go on after its last committed stride (random generators, Q and lookup tables, "
    "walker, vision memory, simulator state), for ``python -m biplab.record --resume``; one row per session, "
    "replaced in the same transaction as each stride's rows",
    (
        _RUN_ID, _N_STRIDES,
        _c("phase", "VARCHAR", "", "phase of the last committed stride", values=PHASES),
        _c("stride", "INTEGER", "", "the last committed stride of that phase", minimum=1),
        _c("next_step", "BIGINT", "ticks", "the session's next control tick (steps.step)", minimum=0),
        _c("state", "BLOB", "", "the session state, zlib-compressed: an .npz of numeric arrays and JSON "
           "(biplab.experiment.checkpoint; data only, version-bound)"),
    ),
    primary_key=("run_id", "n_strides"),
)

# Every table, in creation order.
TABLES: dict[str, Table] = {t.name: t for t in (META, RUNS, EPISODES, STEPS, LOOKUP, Q_VALUES, GAIT, DETECTIONS,
                                                EVENTS, CHECKPOINTS)}
# Tables an EpisodeBatch carries, in insert order (episodes last: its row marks the episode complete).
EPISODE_TABLES = ("steps", "q_values", "gait", "detections", "events", "lookup", "checkpoints", "episodes")
# Tables the analysis reads (the internal checkpoints table is not among them).
DATA_TABLES = ("runs", "episodes", "steps", "lookup", "q_values", "gait", "detections", "events")

# How a version-k file becomes version k + 1 (DuckDBSink runs them, from the file's version on, in one transaction).
# Version 3's episodes ended at their goal, at a fall or when their swing window closed: end_reason says which.
UPGRADES = {
    1: ["ALTER TABLE runs ADD COLUMN rrd_path VARCHAR", CHECKPOINTS.ddl()],
    2: [EVENTS.ddl()],  # the changes of the world
    3: ["ALTER TABLE episodes ADD COLUMN end_reason VARCHAR",
        "UPDATE episodes SET end_reason = CASE WHEN fell THEN 'fall' WHEN reached_goal THEN 'goal' ELSE 'window' END",
        "ALTER TABLE episodes ADD COLUMN stuck_moves INTEGER",
        "ALTER TABLE episodes ADD COLUMN sim_start_s DOUBLE"],
    4: ["ALTER TABLE gait ADD COLUMN contact VARCHAR", "ALTER TABLE gait ADD COLUMN contact_s DOUBLE",
        "ALTER TABLE gait ADD COLUMN lost BOOLEAN"],  # what touched, and the lost rule's resets
}


def sql_text(value: str) -> str:
    """``value`` as a SQL string literal."""
    return "'" + value.replace("'", "''") + "'"


def run_ids_in(run_ids) -> str:
    """The SQL condition ``run_id IN (...)`` over ``run_ids`` (no ids: a condition no row meets)."""
    return f"run_id IN ({', '.join(map(sql_text, run_ids))})"


def ddl_statements() -> list[str]:
    """CREATE TABLE statements for the whole schema, in dependency order."""
    return [t.ddl() for t in TABLES.values()]


def schema_markdown() -> str:
    """The schema as Markdown (one section per table: column, type, unit, meaning) for the README."""
    out = [f"Schema version {SCHEMA_VERSION}.", ""]
    for t in TABLES.values():
        out += [f"### `{t.name}`", "", t.doc + ".", ""]
        if t.primary_key:
            out += [f"Key: ({', '.join(t.primary_key)}).", ""]
        out += ["| column | type | unit | meaning |", "| --- | --- | --- | --- |"]
        for c in t.columns:
            kind = c.sql_type + ("" if c.nullable else " NOT NULL")
            meaning = c.doc + (f" ({', '.join(c.values)})" if c.values else "")
            out.append(f"| {c.name} | {kind} | {c.unit} | {meaning} |")
        out.append("")
    return "\n".join(out)


def _as_arrow(table: Table, data: Any) -> pa.Table:
    if isinstance(data, pa.Table):
        return data
    if isinstance(data, Mapping):
        lengths = {name: len(col) for name, col in data.items()}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"{table.name}: columns have different lengths: {lengths}")
        try:
            return pa.Table.from_pydict(dict(data))
        except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
            raise ValueError(f"{table.name}: cannot read the columns: {exc}") from exc
    try:
        import pandas as pd
    except ImportError:  # pragma: no cover - pandas is a dependency
        pd = None
    if pd is not None and isinstance(data, pd.DataFrame):
        return pa.Table.from_pandas(data, preserve_index=False)
    raise TypeError(f"{table.name}: rows must be a column dict, a pandas DataFrame or a pyarrow Table, "
                    f"not {type(data).__name__}")


def validate_rows(table_name: str, data: Any, run_id: str) -> pa.Table:
    """Rows of one table (column dict, DataFrame or Arrow table, without run_id) as an Arrow table of the exact
    table schema with run_id filled in; a missing, extra, mistyped, null or out-of-range column raises ValueError
    naming the table and the column."""
    table = TABLES[table_name]
    raw = _as_arrow(table, data)
    expected = [c.name for c in table.batch_columns]
    given = list(raw.column_names)
    if "run_id" in given:
        raise ValueError(f"{table.name}: extra column 'run_id' (the sink fills it from the batch's run_id)")
    extra = [n for n in given if n not in expected]
    missing = [n for n in expected if n not in given]
    if extra:
        raise ValueError(f"{table.name}: extra column(s) {extra}; expected {expected}")
    if missing:
        raise ValueError(f"{table.name}: missing column(s) {missing}")
    n = raw.num_rows
    arrays = [pa.array([run_id] * n, type=pa.string())]
    for col in table.batch_columns:
        arr = raw.column(col.name).combine_chunks() if n else pa.array([], type=col.arrow_type)
        try:
            arr = arr.cast(col.arrow_type, safe=True)
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError, pa.ArrowTypeError) as exc:
            raise ValueError(f"{table.name}.{col.name}: cannot be read as {col.sql_type} "
                             f"(got {raw.column(col.name).type}): {exc}") from exc
        if pa.types.is_floating(arr.type) and n:
            arr = pc.if_else(pc.is_nan(arr), pa.scalar(None, arr.type), arr)
        nulls = arr.null_count
        if nulls and not col.nullable:
            raise ValueError(f"{table.name}.{col.name}: {nulls} null/NaN value(s) in a NOT NULL column")
        if col.values is not None and n:
            bad = pc.unique(arr.filter(pc.invert(pc.is_in(arr, value_set=pa.array(col.values))))).to_pylist()
            bad = [v for v in bad if v is not None]
            if bad:
                raise ValueError(f"{table.name}.{col.name}: value(s) {bad} not in {list(col.values)}")
        if col.minimum is not None and n:
            low = pc.min(arr).as_py()
            if low is not None and low < col.minimum:
                raise ValueError(f"{table.name}.{col.name}: value {low} below the minimum {col.minimum}")
        arrays.append(arr)
    return pa.Table.from_arrays(arrays, schema=table.arrow_schema)
