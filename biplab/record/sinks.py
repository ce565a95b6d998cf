"""The Sink protocol the experiment loop writes through, the run bookkeeping sinks share, MemorySink and FanOutSink.

A sink receives plain rows (see ``biplab.record.batch``); it never sees the simulator or the agents. Lifecycle:
``start_run`` once per run id, any number of ``write_episode``/``write_lookup``, then ``finish_run`` with
complete, interrupted or failed; ``close`` at the end. Used as a context manager, a sink finishes the runs still
open on exit (failed on an exception, interrupted on KeyboardInterrupt or a plain exit without finish_run).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import pyarrow as pa

from biplab.record.batch import Checkpoint, EpisodeBatch, Rows, RunInfo, check_final_status, lookup_table, utc_now
from biplab.record.schema import TABLES


class RecordError(RuntimeError):
    """A recording problem that is not a bad row: the file, its lock or its schema."""


class RunExistsError(ValueError):
    """A run id that the sink already holds."""


class RunStateError(ValueError):
    """A write to a run this sink did not start, or one already finished; a resume of a complete run."""


class UnknownRunError(ValueError):
    """A run id the database does not hold."""


class DuplicateRowsError(ValueError):
    """Rows whose key (e.g. an episode) is already recorded."""


@runtime_checkable
class Sink(Protocol):
    """Where the experiment loop sends its records."""

    def start_run(self, run: RunInfo) -> None:
        """Record a new run as running; a run id already present raises RunExistsError."""

    def write_scene(self, run_id: str, scene) -> None:
        """Record the static scene (bodies and geoms) of a running run; sinks without a 3D view ignore it."""

    def write_episode(self, batch: EpisodeBatch) -> None:
        """Record one stride's rows atomically: all of them or none."""

    def resume_run(self, run: RunInfo, committed) -> None:
        """Continue an unfinished run; ``committed``: the inclusive step ranges whose strides are recorded."""

    def write_lookup(self, run_id: str, rows: Rows) -> None:
        """Record lookup-table rows of a running run atomically."""

    def finish_run(self, run_id: str, status: str) -> None:
        """Mark a running run complete, interrupted or failed."""

    def close(self) -> None:
        """Release the sink's resources; idempotent."""


class BaseSink:
    """Run bookkeeping shared by the concrete sinks: which runs this sink started and which are still running."""

    # Whether the sink shows per-tick traces (batch.trace); the loop builds them only for such sinks.
    wants_trace = False
    # Whether the sink keeps the sessions' checkpoints (batch.checkpoint, for resume); the loop skips them otherwise.
    wants_checkpoints = True

    def __init__(self):
        self._status: dict[str, str] = {}

    def write_scene(self, run_id: str, scene) -> None:
        """Tables hold no geometry: nothing to record."""
        self._require_running(run_id)

    def _require_running(self, run_id: str) -> None:
        status = self._status.get(run_id)
        if status is None:
            raise RunStateError(f"run {run_id!r} was not started on this sink")
        if status != "running":
            raise RunStateError(f"run {run_id!r} is already {status}")

    def open_runs(self) -> list[str]:
        """Run ids started here and not yet finished."""
        return [r for r, s in self._status.items() if s == "running"]

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        status = "failed" if exc_type is not None and not issubclass(exc_type, KeyboardInterrupt) else "interrupted"
        try:
            for run_id in self.open_runs():
                self.finish_run(run_id, status)
        finally:
            self.close()
        return False


class MemorySink(BaseSink):
    """Keeps every validated row in memory (Arrow tables per table); for tests and for inspecting a short run."""

    def __init__(self, keep_traces: bool = False):
        super().__init__()
        self._chunks: dict[str, list[pa.Table]] = {name: [] for name in TABLES if name not in ("meta", "checkpoints")}
        self._runs: dict[str, dict] = {}
        self._episode_keys: set[tuple] = set()
        self._checkpoints: dict[tuple[str, int], pa.Table] = {}
        self.wants_trace = keep_traces
        self.traces: list = []  # batch.trace of every batch, when keep_traces
        self.scenes: dict[str, object] = {}
        self.closed = False

    def start_run(self, run: RunInfo) -> None:
        """Record a new run as running; a run id already present raises RunExistsError."""
        if run.run_id in self._runs:
            raise RunExistsError(f"run {run.run_id!r} already exists")
        self._runs[run.run_id] = {
            "run_id": run.run_id, "status": "running", "seed": run.seed, "algorithm": run.algorithm,
            "config": run.config_json(), "started_at": run.started_at, "finished_at": None,
            "heartbeat_at": run.started_at, "biplab_version": run.biplab_version, "rrd_path": run.rrd_path,
        }
        self._status[run.run_id] = "running"

    def resume_run(self, run: RunInfo, committed=None) -> None:
        """Mark an unfinished run running again; a complete or unknown one raises."""
        row = self._runs.get(run.run_id)
        if row is None:
            raise UnknownRunError(f"no run {run.run_id!r} in this sink")
        if row["status"] == "complete":
            raise RunStateError(f"run {run.run_id!r} is complete; there is nothing to resume")
        row.update(status="running", finished_at=None)
        self._status[run.run_id] = "running"

    def checkpoints(self, run_id: str) -> dict:
        """The latest checkpoint of each session of ``run_id``, by stride count."""
        rows = [t.to_pylist()[0] for (r, _), t in self._checkpoints.items() if r == run_id]
        return {row["n_strides"]: Checkpoint.from_row(row["n_strides"], row["phase"], row["stride"],
                                                      row["next_step"], row["state"]) for row in rows}

    def write_scene(self, run_id: str, scene) -> None:
        """Keep the scene (for tests)."""
        self._require_running(run_id)
        self.scenes[run_id] = scene

    def write_episode(self, batch: EpisodeBatch) -> None:
        """Validate and keep one episode's rows; nothing is kept when any part is refused."""
        self._require_running(batch.run_id)
        tables = batch.tables()
        keys = {(batch.run_id, *k) for k in _episode_keys(tables["episodes"])}
        dup = keys & self._episode_keys
        if dup:
            raise DuplicateRowsError(f"episodes: already recorded: {sorted(dup)}")
        for name, table in tables.items():
            if name == "checkpoints":
                self._checkpoints[(batch.run_id, batch.checkpoint.n_strides)] = table
            else:
                self._chunks[name].append(table)
        if self.wants_trace:
            self.traces.append(batch.trace)
        self._episode_keys |= keys
        self._runs[batch.run_id]["heartbeat_at"] = utc_now()

    def write_lookup(self, run_id: str, rows: Rows) -> None:
        """Validate and keep lookup rows."""
        self._require_running(run_id)
        self._chunks["lookup"].append(lookup_table(run_id, rows))

    def finish_run(self, run_id: str, status: str) -> None:
        """Mark a running run complete, interrupted or failed."""
        check_final_status(status)
        self._require_running(run_id)
        now = utc_now()
        self._runs[run_id].update(status=status, finished_at=now, heartbeat_at=now)
        self._status[run_id] = status

    def close(self) -> None:
        """Nothing to release; the rows stay readable."""
        self.closed = True

    def arrow(self, name: str) -> pa.Table:
        """Everything kept for one table, as one Arrow table of the schema."""
        if name == "runs":
            return pa.Table.from_pylist(list(self._runs.values()), schema=TABLES["runs"].arrow_schema)
        chunks = list(self._checkpoints.values()) if name == "checkpoints" else self._chunks[name]
        if not chunks:
            return TABLES[name].arrow_schema.empty_table()
        return pa.concat_tables(chunks)

    def frame(self, name: str):
        """Everything kept for one table, as a pandas DataFrame (nullable integer/boolean columns use pandas'
        nullable dtypes, with NA for missing, as DuckDB's ``.df()`` does)."""
        df = self.arrow(name).to_pandas()
        nullable = {"BOOLEAN": "boolean", "INTEGER": "Int32", "BIGINT": "Int64"}
        for col in TABLES[name].columns:
            if col.nullable and col.sql_type in nullable:
                df[col.name] = df[col.name].astype(nullable[col.sql_type])
        return df


def _episode_keys(episodes: pa.Table) -> list[tuple]:
    cols = [episodes.column(n).to_pylist() for n in ("phase", "n_strides", "stride", "leg", "joint")]
    return list(zip(*cols))


class FanOutSink(BaseSink):
    """Sends every call to each of several sinks in order; a batch is validated once before any sink sees it."""

    def __init__(self, *sinks: Sink):
        super().__init__()
        if not sinks:
            raise ValueError("FanOutSink needs at least one sink")
        self.sinks = sinks
        self.wants_trace = any(getattr(s, "wants_trace", False) for s in sinks)
        self.wants_checkpoints = any(getattr(s, "wants_checkpoints", True) for s in sinks)

    def resume_run(self, run: RunInfo, committed) -> None:
        """Resume the run on every sink."""
        for sink in self.sinks:
            sink.resume_run(run, committed)
        self._status[run.run_id] = "running"

    def write_scene(self, run_id: str, scene) -> None:
        """Send the scene to every sink."""
        self._require_running(run_id)
        for sink in self.sinks:
            sink.write_scene(run_id, scene)

    def start_run(self, run: RunInfo) -> None:
        """Start the run on every sink."""
        for sink in self.sinks:
            sink.start_run(run)
        self._status[run.run_id] = "running"

    def write_episode(self, batch: EpisodeBatch) -> None:
        """Validate once, then write to every sink."""
        self._require_running(batch.run_id)
        batch.tables()
        for sink in self.sinks:
            sink.write_episode(batch)

    def write_lookup(self, run_id: str, rows: Rows) -> None:
        """Validate once, then write to every sink."""
        self._require_running(run_id)
        lookup_table(run_id, rows)
        for sink in self.sinks:
            sink.write_lookup(run_id, rows)

    def finish_run(self, run_id: str, status: str) -> None:
        """Finish the run on every sink (each one is tried even when an earlier one fails)."""
        check_final_status(status)
        self._require_running(run_id)
        self._status[run_id] = status
        _each(self.sinks, lambda s: s.finish_run(run_id, status))

    def close(self) -> None:
        """Close every sink (each one is tried even when an earlier one fails)."""
        _each(self.sinks, lambda s: s.close())


def _each(sinks, call) -> None:
    errors = []
    for sink in sinks:
        try:
            call(sink)
        except Exception as exc:  # keep going so every sink gets the call; re-raise the first
            errors.append(exc)
    if errors:
        raise errors[0]
