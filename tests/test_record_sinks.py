"""Sinks: round trips through MemorySink and DuckDBSink, the file's contract, refusals and atomic episodes."""

import subprocess
import sys
import textwrap

import duckdb
import pandas as pd
import pytest
from _schema_versions import downgrade

from biplab.record import (
    SCHEMA_VERSION,
    Checkpoint,
    TABLES,
    DatabaseLockedError,
    DuckDBSink,
    DuplicateRowsError,
    FanOutSink,
    MemorySink,
    NotADatabaseError,
    RunExistsError,
    RunStateError,
    SchemaVersionError,
    Sink,
    UnwritablePathError,
    connect_readonly,
)
from biplab.record.synthetic import synthetic_episode, synthetic_lookup, synthetic_run

ORDER = {
    "runs": ["run_id"],
    "episodes": ["phase", "n_strides", "stride", "leg", "joint"],
    "steps": ["step"],
    "q_values": ["joint", "state", "action"],
    "lookup": ["joint", "state"],
    "gait": ["stride"],
    "detections": ["step"],
}


def _record(sink, run_id="run-0", joints=("hip", "knee", "ankle")):
    sink.start_run(synthetic_run(run_id))
    for i, joint in enumerate(joints):
        sink.write_episode(synthetic_episode(run_id, joint=joint, step0=20 * i, seed=i,
                                             with_stride_rows=joint == joints[-1]))
    for joint in joints:
        sink.write_lookup(run_id, synthetic_lookup(joint=joint))
    sink.finish_run(run_id, "complete")


def _sorted(df, name):
    return df.sort_values(ORDER[name]).reset_index(drop=True)


def _read(path, name):
    con = connect_readonly(path)
    try:
        return con.sql(f"SELECT * FROM {name}").df()
    finally:
        con.close()


def test_sinks_satisfy_the_protocol(tmp_path):
    with DuckDBSink(tmp_path / "a.duckdb") as db:
        for sink in (MemorySink(), db, FanOutSink(MemorySink())):
            assert isinstance(sink, Sink)


def test_round_trip_memory_and_duckdb_agree(tmp_path):
    path = tmp_path / "runs.duckdb"
    mem = MemorySink()
    _record(mem)
    with DuckDBSink(path) as db:
        _record(db)
    for name in ORDER:
        got, want = _sorted(_read(path, name), name), _sorted(mem.frame(name), name)
        if name == "runs":  # wall-clock times differ between the two recordings
            want = want.drop(columns=["started_at", "finished_at", "heartbeat_at"])
            got = got.drop(columns=["started_at", "finished_at", "heartbeat_at"])
        assert len(got) > 0, name
        pd.testing.assert_frame_equal(got, want, check_dtype=False)
    runs = _read(path, "runs")
    assert runs.loc[0, "status"] == "complete" and runs.loc[0, "finished_at"] >= runs.loc[0, "started_at"]
    assert _read(path, "steps")["zmp_x"].isna().sum() == 3 * 3  # NaN recorded as NULL
    assert len(_read(path, "q_values")) == 3 * 6 * 3


def test_file_has_schema_version_and_opens_read_only(tmp_path):
    path = tmp_path / "runs.duckdb"
    with DuckDBSink(path) as db:
        _record(db)
    con = duckdb.connect(str(path), read_only=True)
    assert con.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchall() == [(str(SCHEMA_VERSION),)]
    tables = {r[0] for r in con.execute("SELECT table_name FROM duckdb_tables()").fetchall()}
    assert tables == set(TABLES)
    con.close()
    # Reopening for writing keeps the data and refuses the same run id.
    with DuckDBSink(path) as db:
        with pytest.raises(RunExistsError, match="run 'run-0' already exists"):
            db.start_run(synthetic_run("run-0"))
        _record(db, "run-1", joints=("hip",))
    assert sorted(_read(path, "runs")["run_id"]) == ["run-0", "run-1"]


def test_duplicate_run_id_refused_in_memory():
    mem = MemorySink()
    mem.start_run(synthetic_run("x"))
    with pytest.raises(RunExistsError):
        mem.start_run(synthetic_run("x"))


def test_not_a_database_refused_and_left_unchanged(tmp_path):
    path = tmp_path / "notes.duckdb"
    content = b"these are my notes, not a database\n" * 50
    path.write_bytes(content)
    for opener in (DuckDBSink, connect_readonly):
        with pytest.raises(NotADatabaseError, match=r"notes\.duckdb exists but is not a DuckDB database"):
            opener(path)
    assert path.read_bytes() == content
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.duckdb"]


def test_unwritable_directory_named(tmp_path):
    with pytest.raises(UnwritablePathError, match="directory .*missing does not exist"):
        DuckDBSink(tmp_path / "missing" / "runs.duckdb")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(UnwritablePathError, match="afile is not a directory"):
        DuckDBSink(tmp_path / "afile" / "runs.duckdb")


@pytest.mark.skipif(not hasattr(__import__("os"), "geteuid") or __import__("os").geteuid() == 0,
                    reason="root writes through directory permissions")
def test_read_only_directory_named(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(UnwritablePathError, match="cannot write in directory"):
            DuckDBSink(ro / "runs.duckdb")
    finally:
        ro.chmod(0o755)


def test_wrong_schema_version_and_foreign_database_refused(tmp_path):
    path = tmp_path / "old.duckdb"
    DuckDBSink(path).close()
    con = duckdb.connect(str(path))
    con.execute("UPDATE meta SET value = '999' WHERE key = 'schema_version'")
    con.close()
    for opener in (DuckDBSink, connect_readonly):
        with pytest.raises(SchemaVersionError, match=f"schema version 999; .*version {SCHEMA_VERSION}"):
            opener(path)
    other = tmp_path / "other.duckdb"
    con = duckdb.connect(str(other))
    con.execute("CREATE TABLE t (x INTEGER)")
    con.close()
    with pytest.raises(SchemaVersionError, match="not a biplab one"):
        DuckDBSink(other)


def test_locked_database_named(tmp_path):
    path = tmp_path / "busy.duckdb"
    holder = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(f"""
            import sys, time
            from biplab.record import DuckDBSink
            sink = DuckDBSink({str(path)!r})
            print("ready", flush=True)
            sys.stdin.read()
            sink.close()
        """)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "ready"
        for opener in (DuckDBSink, connect_readonly):
            with pytest.raises(DatabaseLockedError, match="busy.duckdb is locked by another process"):
                opener(path)
    finally:
        holder.stdin.close()
        holder.wait(timeout=20)
    DuckDBSink(path).close()  # free again once the holder has gone


def _counts(con):
    return {name: con.execute(f"SELECT count(*) FROM {name}").fetchall()[0][0] for name in ORDER}


def test_one_transaction_per_episode(tmp_path):
    with DuckDBSink(tmp_path / "tx.duckdb") as db:
        db.start_run(synthetic_run("r"))
        db.write_episode(synthetic_episode("r", joint="hip", with_stride_rows=True))
        before = _counts(db.connection)
        # Invalid detections (the last table validated): nothing of the batch is written.
        bad = synthetic_episode("r", joint="knee", with_stride_rows=True)
        bad = type(bad)(**{**bad.__dict__, "detections": bad.detections | {"label": [None, "x"]}})
        with pytest.raises(ValueError, match="detections.label"):
            db.write_episode(bad)
        assert _counts(db.connection) == before
        # The database refuses the episodes row, inserted after its steps: the steps are rolled back too.
        again = synthetic_episode("r", joint="hip", seed=5, step0=100)
        with pytest.raises(DuplicateRowsError, match="nothing of this batch was written"):
            db.write_episode(again)
        assert _counts(db.connection) == before
        db.write_episode(synthetic_episode("r", joint="knee"))
        assert _counts(db.connection)["episodes"] == before["episodes"] + 1


def test_memory_sink_refuses_duplicate_episode():
    mem = MemorySink()
    mem.start_run(synthetic_run("r"))
    mem.write_episode(synthetic_episode("r"))
    with pytest.raises(DuplicateRowsError):
        mem.write_episode(synthetic_episode("r", seed=3))
    assert len(mem.frame("steps")) == 20


def test_run_lifecycle_enforced():
    mem = MemorySink()
    with pytest.raises(RunStateError, match="not started"):
        mem.write_episode(synthetic_episode("nope"))
    mem.start_run(synthetic_run("r"))
    with pytest.raises(ValueError, match="does not finish a run"):
        mem.finish_run("r", "running")
    mem.finish_run("r", "interrupted")
    with pytest.raises(RunStateError, match="already interrupted"):
        mem.write_lookup("r", synthetic_lookup())


def test_context_manager_marks_open_run_failed(tmp_path):
    path = tmp_path / "crash.duckdb"
    with pytest.raises(ZeroDivisionError):
        with DuckDBSink(path) as db:
            db.start_run(synthetic_run("r"))
            db.write_episode(synthetic_episode("r"))
            1 / 0
    runs = _read(path, "runs")
    assert runs.loc[0, "status"] == "failed" and len(_read(path, "episodes")) == 1


def test_fan_out_writes_to_all(tmp_path):
    path = tmp_path / "fan.duckdb"
    mem = MemorySink()
    with FanOutSink(mem, DuckDBSink(path)) as fan:
        _record(fan)
        fan.start_run(synthetic_run("run-1"))
        with pytest.raises(ValueError, match="steps: missing column"):
            b = synthetic_episode("run-1")
            fan.write_episode(type(b)(**{**b.__dict__, "steps": {k: v for k, v in b.steps.items() if k != "step"}}))
        fan.finish_run("run-1", "failed")
    assert mem.closed
    for name in ORDER:
        assert len(_read(path, name)) == len(mem.frame(name)) > 0, name
    runs = _sorted(_read(path, "runs"), "runs")
    assert list(runs["status"]) == list(_sorted(mem.frame("runs"), "runs")["status"]) == ["complete", "failed"]


def test_a_version_1_file_is_upgraded_in_place_and_keeps_its_rows(tmp_path):
    path = tmp_path / "v1.duckdb"
    with DuckDBSink(path) as db:
        _record(db)
    con = duckdb.connect(str(path))  # make it the version-1 layout: no rrd_path, no checkpoints or events table
    downgrade(con, 1)
    con.close()
    with pytest.raises(SchemaVersionError, match="schema version 1; .*upgrades it"):
        connect_readonly(path)
    with DuckDBSink(path) as db:
        assert db.upgraded_from == 1
    con = connect_readonly(path)
    try:
        assert con.execute("SELECT run_id, rrd_path FROM runs").fetchall() == [("run-0", None)]
        assert con.execute("SELECT count(*) FROM steps").fetchall()[0][0] == 3 * 20
    finally:
        con.close()


def _strides_with_checkpoints(run_id):
    """Four strides of two sessions (stride counts 1 and 2), each with its session's checkpoint after it."""
    out = []
    for k, (n, stride) in enumerate([(1, 1), (1, 2), (2, 1), (2, 2)]):
        b = synthetic_episode(run_id, n_strides=n, stride=stride, step0=100 * k, seed=k, with_stride_rows=True)
        ckpt = Checkpoint(n, "learn", stride, 100 * k + 20, f"state {n}/{stride}".encode())
        out.append(type(b)(**{**b.__dict__, "checkpoint": ckpt}))
    return out


def test_a_group_of_strides_commits_together_and_equals_one_at_a_time(tmp_path):
    with DuckDBSink(tmp_path / "one.duckdb") as one:
        one.start_run(synthetic_run("r"))
        for b in _strides_with_checkpoints("r"):
            one.write_episode(b)
        one.finish_run("r", "complete")
    episodes_seen = []
    with DuckDBSink(tmp_path / "group.duckdb", group=3) as db:
        db.start_run(synthetic_run("r"))
        for b in _strides_with_checkpoints("r"):
            db.write_episode(b)
            episodes_seen.append(_counts(db.connection)["episodes"])
        assert db.checkpoints("r")[1].stride == 2 and db.checkpoints("r")[2].stride == 1  # the group's newest
        db.finish_run("r", "complete")  # the fourth stride, alone, before the run's end
        assert db.checkpoints("r")[2].state == b"state 2/2"
    assert episodes_seen == [0, 0, 3, 3]
    con = duckdb.connect()
    con.execute(f"ATTACH '{tmp_path / 'one.duckdb'}' AS a (READ_ONLY)")
    con.execute(f"ATTACH '{tmp_path / 'group.duckdb'}' AS b (READ_ONLY)")
    for name in ("episodes", "steps", "q_values", "gait", "detections", "checkpoints"):
        cols = ", ".join(c for c in TABLES[name].names if c != "duration_s")
        for x, y in (("a", "b"), ("b", "a")):
            q = f"SELECT count(*) FROM (SELECT {cols} FROM {x}.{name} EXCEPT ALL SELECT {cols} FROM {y}.{name})"
            assert con.execute(q).fetchall()[0][0] == 0, name
    assert con.execute("SELECT count(*) FROM b.checkpoints").fetchall()[0][0] == 2


def test_a_grouped_sink_closed_mid_group_keeps_the_waiting_strides(tmp_path):
    path = tmp_path / "g.duckdb"
    db = DuckDBSink(path, group=5)
    db.start_run(synthetic_run("r"))
    for b in _strides_with_checkpoints("r")[:2]:
        db.write_episode(b)
    db.close()  # as a run that stops without finishing: the strides it handed over are whole and kept
    assert len(_read(path, "episodes")) == 2 and _read(path, "runs").loc[0, "status"] == "running"
    with pytest.raises(ValueError, match="group must be at least 1"):
        DuckDBSink(tmp_path / "bad.duckdb", group=0)
