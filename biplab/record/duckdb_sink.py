"""DuckDBSink: the experiment's records in one DuckDB file, one transaction per episode; and a read-only opener.

The file is written with storage compatibility v1.5.0 so that the PyPI ``duckdb-cli`` 1.5.x can open it. While a
DuckDBSink is open it holds DuckDB's exclusive file lock: no other process, not even a read-only one, can open the
file until ``close``. A crash (even SIGKILL) leaves every committed episode and nothing of the one in flight.
"""

from __future__ import annotations

import os
import pathlib
import tempfile

import duckdb
import pyarrow as pa

import biplab
from biplab.record.batch import Checkpoint, EpisodeBatch, Rows, RunInfo, check_final_status, lookup_table, utc_now
from biplab.record.schema import EPISODE_TABLES, SCHEMA_VERSION, TABLES, UPGRADES, UPGRADABLE_FROM, ddl_statements
from biplab.record.sinks import BaseSink, DuplicateRowsError, RecordError, RunExistsError, RunStateError, UnknownRunError

STORAGE_CONFIG = {"storage_compatibility_version": "v1.5.0"}
# The writer streams: DuckDB keeps uncheckpointed rows and cached blocks in memory, which with its defaults (a 16 MB
# WAL before each checkpoint, 80 % of RAM for the buffer pool) grows the writer by about 0.3 MB a stride. A small
# WAL and buffer pool keep the peak flat over a run's length (python -m biplab.bench, peak_rss_100_over_25). The
# pool must still hold what a checkpoint of the checkpoints table pins: with the quasi-static gait's 180-260 KB
# session checkpoints, a default run's writer needs about 64 MB (measured flat at 60-64 MB over 200 replacements on
# a finished run's file), and at a 64 MB limit the 433rd stride's commit failed with DuckDB's "failed to pin block".
WRITER_SETTINGS = ("SET checkpoint_threshold = '4MB'", "SET memory_limit = '256MB'")
# Bytes 8..12 of every DuckDB database file.
_MAGIC = b"DUCK"


class NotADatabaseError(RecordError):
    """The path holds a file that is not a DuckDB database."""


class DatabaseLockedError(RecordError):
    """Another process holds the database's lock."""


class SchemaVersionError(RecordError):
    """The database was written under another schema version, or is not a biplab database."""


class UnwritablePathError(RecordError):
    """The database cannot be created or written at that path."""


def _check_file(path: pathlib.Path) -> None:
    if path.is_dir():
        raise NotADatabaseError(f"{path} is a directory, not a DuckDB database file")
    if path.exists():
        with open(path, "rb") as fh:
            head = fh.read(12)
        if head[8:12] != _MAGIC:
            raise NotADatabaseError(f"{path} exists but is not a DuckDB database file; it was left unchanged")


def _check_writable(path: pathlib.Path) -> None:
    parent = path.parent
    if not parent.exists():
        raise UnwritablePathError(f"cannot create {path}: directory {parent} does not exist")
    if not parent.is_dir():
        raise UnwritablePathError(f"cannot create {path}: {parent} is not a directory")
    try:  # a real probe: permissions, read-only mounts and full disks all show up here
        with tempfile.NamedTemporaryFile(dir=parent, prefix=".biplab-probe-"):
            pass
    except OSError as exc:
        raise UnwritablePathError(f"cannot write in directory {parent} (for {path}): {exc.strerror}") from exc
    if path.exists() and not os.access(path, os.W_OK):
        raise UnwritablePathError(f"cannot write {path}: the file is read-only")


def _connect(path: pathlib.Path, read_only: bool) -> duckdb.DuckDBPyConnection:
    try:
        if read_only:
            con = duckdb.connect(str(path), read_only=True)
        else:
            con = duckdb.connect(str(path), config=dict(STORAGE_CONFIG))
            for stmt in WRITER_SETTINGS:
                con.execute(stmt)
    except duckdb.IOException as exc:
        text = str(exc)
        if "lock" in text.lower():
            raise DatabaseLockedError(f"{path} is locked by another process (close it first): {text}") from exc
        if "not a valid DuckDB database" in text:
            raise NotADatabaseError(f"{path} exists but is not a DuckDB database file: {text}") from exc
        raise RecordError(f"cannot open {path}: {text}") from exc
    con.execute("SET TimeZone = 'UTC'")
    return con


def _file_version(con: duckdb.DuckDBPyConnection, path: pathlib.Path) -> str:
    tables = {r[0] for r in con.execute("SELECT table_name FROM duckdb_tables() WHERE schema_name = 'main'").fetchall()}
    if "meta" not in tables:
        raise SchemaVersionError(f"{path} is a DuckDB database but not a biplab one (no meta table; "
                                 f"tables: {sorted(tables)})")
    rows = con.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchall()
    if not rows:
        raise SchemaVersionError(f"{path}: meta has no schema_version")
    return rows[0][0]


def _check_schema(con: duckdb.DuckDBPyConnection, path: pathlib.Path) -> None:
    version = _file_version(con, path)
    if version != str(SCHEMA_VERSION):
        hint = (" (python -m biplab.record upgrades it when it next records into the file)"
                if version in {str(v) for v in UPGRADABLE_FROM} else "")
        raise SchemaVersionError(f"{path} has schema version {version}; this biplab reads and writes version "
                                 f"{SCHEMA_VERSION}{hint}")
    cols = con.execute(
        "SELECT table_name, list(column_name ORDER BY column_index) FROM duckdb_columns() "
        "WHERE schema_name = 'main' GROUP BY table_name").fetchall()
    found = {t: tuple(c) for t, c in cols}
    for name, table in TABLES.items():
        if found.get(name) != table.names:
            raise SchemaVersionError(f"{path}: table {name} has columns {found.get(name)}, expected {table.names} "
                                     f"for schema version {SCHEMA_VERSION}")


def connect_readonly(path: str | os.PathLike) -> duckdb.DuckDBPyConnection:
    """A read-only connection to a biplab database after checking its schema version (for analysis)."""
    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no database at {path}")
    _check_file(path)
    con = _connect(path, read_only=True)
    try:
        _check_schema(con, path)
    except BaseException:
        con.close()
        raise
    return con


class DuckDBSink(BaseSink):
    """Writes runs to a DuckDB file, creating the schema when the file is new or empty.

    ``group`` strides commit together, in one transaction (default 1: each stride its own). A transaction costs
    some milliseconds of CPU whatever it holds (a statement per table, the heartbeat, the commit), so a run that
    shares the cores with others commits a few strides at a time: a crash then loses the strides not yet committed,
    which ``--resume`` redoes. The strides still waiting are committed before any other write, by ``finish_run``
    and by ``close``."""

    def __init__(self, path: str | os.PathLike, group: int = 1):
        super().__init__()
        if group < 1:
            raise ValueError(f"group must be at least 1, got {group!r}")
        self.group = group
        self._pending: list[EpisodeBatch] = []  # validated strides not yet committed
        self.path = pathlib.Path(path)
        self.upgraded_from: int | None = None  # the schema version the file had, when this sink upgraded it
        _check_file(self.path)
        _check_writable(self.path)
        self._con = _connect(self.path, read_only=False)
        try:
            self._ensure_schema()
            self.orphans = self._mark_orphans()
        except BaseException:
            self._con.close()
            raise

    def _mark_orphans(self) -> list[str]:
        """Mark runs still 'running' as 'interrupted' and return their ids.

        This sink holds DuckDB's exclusive file lock, so no other process can be writing: a run left 'running' belongs
        to a process that died (SIGKILL, power loss) before it could finish the run. Its rows are every batch it
        committed; its heartbeat_at says when the last one landed.
        """
        con = self._con
        ids = [r[0] for r in con.execute("SELECT run_id FROM runs WHERE status = 'running'").fetchall()]
        if ids:
            con.execute("UPDATE runs SET status = 'interrupted' WHERE status = 'running'")
        return ids

    def _ensure_schema(self) -> None:
        con = self._con
        n = con.execute("SELECT count(*) FROM duckdb_tables() WHERE schema_name = 'main'").fetchall()[0][0]
        if n == 0:
            con.begin()
            for stmt in ddl_statements():
                con.execute(stmt)
            meta = [("schema_version", str(SCHEMA_VERSION)), ("created_at", utc_now().isoformat()),
                    ("biplab_version", biplab.__version__)]
            con.executemany("INSERT INTO meta VALUES (?, ?)", meta)
            con.commit()
        version = _file_version(con, self.path)
        if version in {str(v) for v in UPGRADABLE_FROM}:
            con.begin()
            for old in range(int(version), SCHEMA_VERSION):
                for stmt in UPGRADES[old]:
                    con.execute(stmt)
            con.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", [str(SCHEMA_VERSION)])
            con.commit()
            self.upgraded_from = int(version)
        _check_schema(con, self.path)

    @property
    def connection(self) -> duckdb.DuckDBPyConnection:
        """The open read-write connection (for queries in the writing process)."""
        if self._con is None:
            raise RecordError(f"{self.path}: the sink is closed")
        return self._con

    def start_run(self, run: RunInfo) -> None:
        """Insert the run as running; a run id already in the file raises RunExistsError."""
        con = self.connection
        if con.execute("SELECT 1 FROM runs WHERE run_id = ?", [run.run_id]).fetchall():
            raise RunExistsError(f"run {run.run_id!r} already exists in {self.path}")
        con.execute(
            "INSERT INTO runs VALUES (?, 'running', ?, ?, ?, ?, NULL, ?, ?, ?)",
            [run.run_id, run.seed, run.algorithm, run.config_json(), run.started_at, run.started_at,
             run.biplab_version, run.rrd_path])
        self._status[run.run_id] = "running"

    def run_row(self, run_id: str) -> dict | None:
        """The runs row of ``run_id`` as a dict, or None when the file has no such run."""
        cur = self.connection.cursor()
        try:
            rows = cur.execute("SELECT * FROM runs WHERE run_id = ?", [run_id]).fetchall()
            names = [d[0] for d in cur.description]
        finally:
            cur.close()
        return dict(zip(names, rows[0])) if rows else None

    def checkpoints(self, run_id: str) -> dict[int, Checkpoint]:
        """The latest checkpoint of each session of ``run_id``, by stride count."""
        rows = self.connection.execute(
            "SELECT n_strides, phase, stride, next_step, state FROM checkpoints WHERE run_id = ?", [run_id]).fetchall()
        return {int(row[0]): Checkpoint.from_row(*row) for row in rows}

    def resume_run(self, run: RunInfo, committed=None) -> None:
        """Mark an interrupted or failed run running again (its rows stay); a complete one raises RunStateError."""
        row = self.run_row(run.run_id)
        if row is None:
            raise UnknownRunError(f"no run {run.run_id!r} in {self.path}")
        if row["status"] == "complete":
            raise RunStateError(f"run {run.run_id!r} in {self.path} is complete; there is nothing to resume")
        self.connection.execute("UPDATE runs SET status = 'running', finished_at = NULL, heartbeat_at = ? "
                                "WHERE run_id = ?", [utc_now(), run.run_id])
        self._status[run.run_id] = "running"

    def _insert(self, tables: list[tuple[str, pa.Table]], run_id: str) -> None:
        con = self.connection
        views = [(f"_biplab_{name}", name, t) for name, t in tables if t.num_rows]
        for view, _, table in views:
            con.register(view, table)
        name = "runs"
        try:
            con.begin()
            try:
                for view, name, _ in views:
                    cols = ", ".join(TABLES[name].names)
                    if name == "checkpoints":  # one row per session: the newest replaces the older
                        con.execute(f"DELETE FROM checkpoints WHERE (run_id, n_strides) IN "
                                    f"(SELECT run_id, n_strides FROM {view})")
                    con.execute(f"INSERT INTO {name} ({cols}) SELECT {cols} FROM {view}")
                con.execute("UPDATE runs SET heartbeat_at = ? WHERE run_id = ?", [utc_now(), run_id])
                con.commit()
            except BaseException as exc:
                con.rollback()
                if isinstance(exc, duckdb.ConstraintException):
                    raise DuplicateRowsError(f"{name}: refused by {self.path} (nothing of this batch was "
                                             f"written): {exc}") from exc
                raise
        finally:
            for view, _, _ in views:
                con.unregister(view)

    def write_episode(self, batch: EpisodeBatch) -> None:
        """Validate, then insert the stride's tables in one transaction (episodes row last), together with the
        strides before it that wait for their group (see the class doc)."""
        self._require_running(batch.run_id)
        batch.tables()
        if self._pending and self._pending[0].run_id != batch.run_id:
            self.commit_pending()
        self._pending.append(batch)
        if len(self._pending) >= self.group:
            self.commit_pending()

    def commit_pending(self) -> None:
        """Commit the strides waiting for their group, in one transaction: every table's rows of them all, and of
        each session's checkpoints the newest."""
        if not self._pending:
            return
        batches, run_id = self._pending, self._pending[0].run_id
        tables = []
        for name in EPISODE_TABLES:
            parts = [b.tables()[name] for b in batches if name in b.tables()]
            if name == "checkpoints":
                parts = list({t.column("n_strides")[0].as_py(): t for t in parts}.values())
            if parts:
                tables.append((name, parts[0] if len(parts) == 1 else pa.concat_tables(parts)))
        self._pending = []  # a refused group is not tried again: the error names it, and resume redoes it
        self._insert(tables, run_id)

    def write_lookup(self, run_id: str, rows: Rows) -> None:
        """Validate, then insert lookup rows in one transaction."""
        self._require_running(run_id)
        self.commit_pending()
        self._insert([("lookup", lookup_table(run_id, rows))], run_id)

    def finish_run(self, run_id: str, status: str) -> None:
        """Mark a running run complete, interrupted or failed, with its finish time (the strides waiting for their
        group committed first)."""
        check_final_status(status)
        self._require_running(run_id)
        self.commit_pending()
        now = utc_now()
        self.connection.execute(
            "UPDATE runs SET status = ?, finished_at = ?, heartbeat_at = ? WHERE run_id = ? AND status = 'running'",
            [status, now, now, run_id])
        self._status[run_id] = status

    def close(self) -> None:
        """Commit the strides waiting for their group, checkpoint and release the file (and its lock); idempotent."""
        if self._con is not None:
            try:
                self.commit_pending()
                self._con.execute("CHECKPOINT")
            finally:
                self._con.close()
                self._con = None
