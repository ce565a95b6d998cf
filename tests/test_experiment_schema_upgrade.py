"""A version-3 database (episodes without end_reason, stuck_moves and sim_start_s) is upgraded in place, rows kept."""

import duckdb
import pytest
from _schema_versions import downgrade

from biplab.record import DuckDBSink
from biplab.record.duckdb_sink import SchemaVersionError, connect_readonly
from biplab.experiment import loop
from biplab.experiment.config import ExperimentConfig


def test_a_version_3_file_gets_end_reasons_from_its_rows(tmp_path):
    path = tmp_path / "v3.duckdb"
    with DuckDBSink(path) as db:
        loop.run(ExperimentConfig(strides=(1,), vision=False, seed=2), db, "old")
    con = duckdb.connect(str(path))
    before = con.execute("SELECT count(*), count(*) FILTER (WHERE fell), count(*) FILTER (WHERE reached_goal AND NOT fell)"
                         " FROM episodes").fetchone()
    downgrade(con, 3)
    con.execute("UPDATE episodes SET reached_goal = false WHERE joint = 'ankle' AND NOT fell")  # a closed window
    con.close()
    with pytest.raises(SchemaVersionError, match="schema version 3; .*upgrades it"):
        connect_readonly(path)
    with DuckDBSink(path) as db:
        assert db.upgraded_from == 3
    con = connect_readonly(path)
    try:
        reasons = dict(con.execute("SELECT end_reason, count(*) FROM episodes GROUP BY ALL").fetchall())
        windows = con.execute("SELECT count(*) FROM episodes WHERE joint = 'ankle' AND NOT fell").fetchone()[0]
        assert sum(reasons.values()) == before[0] and reasons.get("fall", 0) == before[1]
        assert reasons.get("window", 0) == windows
        assert con.execute("SELECT count(*) FROM episodes WHERE stuck_moves IS NOT NULL OR sim_start_s IS NOT NULL"
                           ).fetchone()[0] == 0
    finally:
        con.close()


def test_a_version_4_file_keeps_its_strides_with_what_they_did_not_record_null(tmp_path):
    path = tmp_path / "v4.duckdb"
    with DuckDBSink(path) as db:
        loop.run(ExperimentConfig(strides=(1,), vision=False, seed=2), db, "old")
    con = duckdb.connect(str(path))
    before = con.execute("SELECT count(*), count(*) FILTER (WHERE fell) FROM gait").fetchone()
    downgrade(con, 4)
    con.close()
    with DuckDBSink(path) as db:
        assert db.upgraded_from == 4
    con = connect_readonly(path)
    try:
        assert con.execute("SELECT count(*), count(*) FILTER (WHERE fell) FROM gait").fetchone() == before
        assert con.execute("SELECT count(contact), count(contact_s), count(lost) FROM gait").fetchone() == (0, 0, 0)
    finally:
        con.close()
