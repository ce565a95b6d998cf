"""The sweep's database: opening ``DIR/biplab.duckdb`` for one sweep, and merging finished shards into it.

A merge copies every data table of ``biplab.record.schema`` (``DATA_TABLES``) by its column names (so it follows any
schema change without a column list of its own), for one run id, in one transaction: the run's rows already in the
database are replaced, so merging a shard twice adds nothing and a crash mid-merge leaves the run absent, never
half there. The database's ``meta`` holds the sweep's identity (``sweep_config``, its base config as JSON): a
database of another sweep, or of plain ``python -m biplab.record`` runs, is refused rather than mixed.
"""

from __future__ import annotations

import json
import pathlib
import shutil
import time

import duckdb

from biplab import cli
from biplab.record import DuckDBSink, RecordError
from biplab.record.schema import DATA_TABLES, SCHEMA_VERSION, TABLES, sql_text
from biplab.sweep import plan as plan_mod, task as task_mod

META_KEY = "sweep_config"
DB_NAME = "biplab.duckdb"
# A merge copies DATA_TABLES (runs first). A shard's checkpoints (the sessions' states, for --resume: about
# 60 MB of a default run's 90 MB) stay behind: the merged runs are complete, there is nothing to resume.
# The merge copies a run's million Q rows at once: more memory than the streaming writer's 64 MB (duckdb_sink).
MERGE_SETTINGS = ("SET memory_limit = '1GB'", "SET checkpoint_threshold = '64MB'")


class SweepMismatchError(ValueError):
    """The output directory's database belongs to another sweep (or to no sweep)."""


class SweepDB:
    """``DIR/biplab.duckdb`` held open (and locked) for one sweep."""

    def __init__(self, out: pathlib.Path, sweep_key: str):
        self.out = pathlib.Path(out)
        self.path = self.out / DB_NAME
        self.sink = DuckDBSink(self.path)  # creates or upgrades the schema; RecordError/ValueError on a bad file
        try:
            for stmt in MERGE_SETTINGS:
                self.con.execute(stmt)
            self._claim(sweep_key)
        except BaseException:
            self.sink.close()
            raise
        self.merge_s = 0.0

    @property
    def con(self) -> duckdb.DuckDBPyConnection:
        return self.sink.connection

    def _claim(self, sweep_key: str) -> None:
        rows = self.con.execute("SELECT value FROM meta WHERE key = ?", [META_KEY]).fetchall()
        if rows:
            if not plan_mod.same_sweep(rows[0][0], sweep_key):
                mine, theirs = json.loads(sweep_key), json.loads(rows[0][0])
                diff = sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k))
                raise SweepMismatchError(
                    f"{self.path} holds another sweep (its config differs in {', '.join(diff)}: "
                    + ", ".join(f"{k} {theirs.get(k)!r} there, {mine.get(k)!r} here" for k in diff[:3])
                    + "); give another --out")
            return
        n = self.con.execute("SELECT count(*) FROM runs").fetchall()[0][0]
        if n:
            raise SweepMismatchError(f"{self.path} holds {n} run(s) not made by a sweep; give another --out")
        self.con.execute("INSERT INTO meta VALUES (?, ?)", [META_KEY, sweep_key])

    def status(self, run_id: str) -> str | None:
        rows = self.con.execute("SELECT status FROM runs WHERE run_id = ?", [run_id]).fetchall()
        return rows[0][0] if rows else None

    def merge(self, run_id: str) -> bool:
        """Merge run ``run_id`` from its complete shard (one transaction), then delete the shard; returns whether
        rows were copied (False: the database had the run complete already)."""
        t0 = time.perf_counter()
        shard = task_mod.shard_dir(self.out, run_id)
        path = shard / task_mod.SHARD_DB
        try:
            if self.status(run_id) == "complete":
                return False
            con = self.con
            con.execute(f"ATTACH {sql_text(str(path))} AS shard (READ_ONLY)")
            try:
                version = con.execute("SELECT value FROM shard.meta WHERE key = 'schema_version'").fetchall()
                if version != [(str(SCHEMA_VERSION),)]:  # a shard of an older version: upgraded first
                    con.execute("DETACH shard")
                    DuckDBSink(path).close()
                    con.execute(f"ATTACH {sql_text(str(path))} AS shard (READ_ONLY)")
                rows = con.execute("SELECT status FROM shard.runs WHERE run_id = ?", [run_id]).fetchall()
                if rows != [("complete",)]:
                    raise RecordError(f"shard {path} does not hold run {run_id!r} complete")
                con.begin()
                try:
                    for name in DATA_TABLES:
                        con.execute(f"DELETE FROM main.{name} WHERE run_id = ?", [run_id])
                        cols = ", ".join(TABLES[name].names)
                        con.execute(f"INSERT INTO main.{name} ({cols}) SELECT {cols} FROM shard.{name} "
                                    f"WHERE run_id = ?", [run_id])
                    con.commit()
                except BaseException:
                    con.rollback()
                    raise
            finally:
                con.execute("DETACH shard")
            return True
        except duckdb.Error as exc:  # a shard that cannot be read, a full disk: the run stays out, whole
            first = cli.first_line(exc)
            raise RecordError(f"merging {run_id} from {path}: {first}") from exc
        finally:
            self.merge_s += time.perf_counter() - t0

    def drop_shard(self, run_id: str) -> None:
        """Delete the shard of a run the database holds complete (its recording stays under DIR/runs)."""
        if self.status(run_id) == "complete":
            shutil.rmtree(task_mod.shard_dir(self.out, run_id), ignore_errors=True)

    def complete_runs(self) -> list[str]:
        return [r for (r,) in self.con.execute("SELECT run_id FROM runs WHERE status = 'complete' "
                                               "ORDER BY run_id").fetchall()]

    def close(self) -> None:
        self.sink.close()
