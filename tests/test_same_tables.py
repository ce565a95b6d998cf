"""tests/same_tables.py, the before/after check of a change: it finds a changed value, an extra row and a lost row,
and ignores the wall-clock columns."""

import duckdb

from biplab.record import DuckDBSink
from biplab.record.synthetic import synthetic_episode, synthetic_lookup, synthetic_run
from same_tables import differences


def _db(path, edit=None):
    sink = DuckDBSink(path)
    sink.start_run(synthetic_run("r", seed=3))
    for stride in (1, 2):
        sink.write_episode(synthetic_episode("r", stride=stride, with_stride_rows=True))
    sink.write_lookup("r", synthetic_lookup())
    sink.close()
    if edit:
        con = duckdb.connect(str(path))
        con.execute(edit)
        con.close()
    return str(path)


def test_same_runs_compare_equal_whatever_their_wall_clock(tmp_path):
    a = _db(tmp_path / "a.duckdb")
    b = _db(tmp_path / "b.duckdb", "UPDATE episodes SET duration_s = duration_s + 1")
    diff = differences(a, b)
    assert all(only_a == only_b == 0 for _, only_a, only_b in diff.values())
    assert diff["episodes"][0] > 0 and diff["steps"][0] > 0


def test_a_changed_value_an_extra_and_a_lost_row_are_found(tmp_path):
    a = _db(tmp_path / "a.duckdb")
    b = _db(tmp_path / "b.duckdb", "UPDATE steps SET reward = reward + 1e-12 WHERE iteration = 0 AND stride = 1")
    assert differences(a, b)["steps"][1:] == (1, 1)
    c = _db(tmp_path / "c.duckdb", "DELETE FROM lookup WHERE state < 2")
    assert differences(a, c)["lookup"] == (6, 2, 0)  # synthetic_lookup has six states
    assert differences(c, a)["lookup"] == (4, 0, 2)
