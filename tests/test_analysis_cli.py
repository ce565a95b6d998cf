"""biplab.analysis's command line: figures and workbooks written, read-only SQL, the report, the bench, bad input."""

import hashlib
import subprocess
import sys

import pytest

from biplab.analysis import cli, figures
from biplab.analysis.queries import open_db, runs_frame
from biplab.analysis.sql import run_query
from biplab.record import DuckDBSink
from _analysis_db import HIP_CAP, make_db


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    return make_db(tmp_path_factory.mktemp("an") / "a.duckdb")


def _md5(p):
    return hashlib.md5(p.read_bytes()).hexdigest()


def test_figures_command_writes_every_number_as_png_and_svg(db, tmp_path):
    before = _md5(db)
    assert cli.main(["figures", "--db", str(db), "--out", str(tmp_path)]) == 0
    names = {p.name for p in tmp_path.iterdir()}
    for num in range(9, 20):
        assert any(n.startswith(f"fig{num:02d}_") and n.endswith(".png") for n in names), num
        assert any(n.startswith(f"fig{num:02d}_") and n.endswith(".svg") for n in names), num
    assert "step5_total_reward_per_episode.png" in names and "step5_mean_random_per_episode.svg" in names
    assert _md5(db) == before


def test_sql_views_formats_and_refusals(db, tmp_path, capsys):
    before = _md5(db)
    assert cli.main(["sql", "--db", str(db), "SELECT count(*) AS n FROM steps", "--format", "json"]) == 0
    n = open_db(db).execute("SELECT count(*) FROM steps").fetchall()[0][0]
    assert capsys.readouterr().out.strip() == f'[{{"n": {n}}}]'
    assert cli.main(["sql", "--db", str(db), "SELECT joint, episodes FROM episode_summary WHERE run_id = 'run-a' "
                     "AND n_strides = 2 AND phase = 'learn' ORDER BY joint", "--format", "csv"]) == 0
    assert capsys.readouterr().out.split() == ["joint,episodes", "ankle,4", "hip,4", "knee,4"]
    con = open_db(db)
    for q in ("DROP TABLE steps", "INSERT INTO meta VALUES ('a', 'b')", f"COPY (SELECT 1) TO '{tmp_path}/x.csv'",
              "CREATE TABLE t AS SELECT 1", f"ATTACH '{tmp_path}/y.duckdb'", "SELECT 1; SELECT 2"):
        with pytest.raises(Exception):
            run_query(con, q)
    with pytest.raises(Exception):  # file access stays off even inside a SELECT
        run_query(con, f"SELECT * FROM read_csv('{db}')")
    assert not list(tmp_path.iterdir()) and _md5(db) == before


def _run(args):
    return subprocess.run([sys.executable, "-m", "biplab.analysis", *args], capture_output=True, text=True)


@pytest.mark.parametrize("case", ["missing", "not_duckdb", "no_runs", "unknown_run", "bad_query", "drop", "insert",
                                  "copy_to"])
def test_bad_input_is_one_line_exit_2_and_the_file_unchanged(case, db, tmp_path):
    path = db
    if case == "missing":
        path = tmp_path / "nope.duckdb"
    elif case == "not_duckdb":
        path = tmp_path / "text.duckdb"
        path.write_text("not a database\n" * 10)
    elif case == "no_runs":
        path = tmp_path / "empty.duckdb"
        DuckDBSink(path).close()
    before = _md5(path) if path.exists() else None
    query = {"bad_query": "SELECT nope FROM steps", "drop": "DROP TABLE steps",
             "insert": "INSERT INTO meta VALUES ('k', 'v')", "copy_to": f"COPY steps TO '{tmp_path}/out.csv'"}
    if case in query:
        args = ["sql", "--db", str(path), query[case]]
    else:
        args = ["figures", "--db", str(path), "--out", str(tmp_path / "out")]
        if case == "unknown_run":
            args += ["--run", "run-zzz"]
    r = _run(args)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "error" in r.stderr, r.stderr
    assert (_md5(path) if path.exists() else None) == before
    assert not (tmp_path / "out").exists() and not (tmp_path / "out.csv").exists()


def test_report_writes_everything_and_the_side_by_side_table(db, tmp_path):
    r = _run(["report", "--db", str(db), "--out", str(tmp_path), "--run", "run-a"])
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "report.md").read_text()
    assert "| paper max | this max |" in text
    assert "| 2 | hip | learn | 51 |" in text and "| 2 | hip | execute | 18 |" in text
    rows = [ln.split(" | ")[:3] for ln in text.splitlines() if ln.startswith("| 2 |") or ln.startswith("| 3 |")]
    assert [r[1:] for r in rows[:6]] == [["hip", "learn"], ["hip", "execute"], ["knee", "learn"],
                                         ["knee", "execute"], ["ankle", "learn"], ["ankle", "execute"]]
    con = open_db(db)
    (n_cap,) = con.execute("SELECT count(*) FROM episodes WHERE run_id = 'run-a' AND joint = 'hip' AND "
                           f"phase = 'learn' AND NOT reached_goal AND iterations = {HIP_CAP}").fetchall()[0]
    assert f"- **hip learning**: the maximum, {HIP_CAP}, is a cap, not learning: {n_cap} episodes ended at " \
           f"{HIP_CAP} iterations" in text
    (lo, n_short) = con.execute("SELECT min(iterations), count(*) FROM episodes WHERE run_id = 'run-a' AND "
                                "joint = 'knee' AND phase = 'learn'").fetchall()[0]
    (hi,) = con.execute("SELECT max(iterations) FROM episodes WHERE run_id = 'run-a' AND joint = 'knee' AND "
                        "phase = 'learn'").fetchall()[0]
    assert f"- **knee learning**: the longest episode took {hi} iterations against the paper's 51; the minimum, {lo}, is " \
           f"below the paper's 21: {n_short} episode(s) that reached a goal a median 10.0 deg away in 1-20 iterations" \
           in text  # the synthetic goals lie 10 deg from the start
    assert "fig11_hip_iterations_learning_vs_execution.png): Figure 11. Hip: iterations, learning vs execution. " \
           "Departs from the paper (see above): hip learning." in text
    for name in ("intermediate_results.xlsx", "final_results.xlsx", "iterations_durations.xlsx",
                 "fig19_execution_all_joints.svg"):
        assert (tmp_path / name).exists()


def test_bench_reports_numbers(db):
    r = _run(["bench", "--db", str(db), "--json", "--workers", "1"])
    assert r.returncode == 0, r.stderr
    import json

    out = json.loads(r.stdout)
    assert out["steps_rows"] > 0 and out["sql_aggregate_s"] >= 0 and out["figures_and_workbooks_s"] > 0


def test_analysis_never_loads_sim_rl_vision_experiment_or_rerun():
    code = ("import sys, biplab.analysis, biplab.analysis.cli, biplab.analysis.figures, biplab.analysis.excel, "
            "biplab.analysis.report, biplab.analysis.sql; print(' '.join(sys.modules))")
    loaded = set(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
                 .stdout.split())
    banned = ("biplab.sim", "biplab.rl", "biplab.vision", "biplab.experiment", "mujoco", "dm_control", "rerun",
              "matplotlib", "openpyxl")
    assert not [m for m in loaded if m.startswith(banned)]


def test_figures_split_over_workers_write_every_figure_once(db, tmp_path):
    from biplab.analysis.report import FIGURE_CHUNKS, _figure_chunk, write_all

    chunks = [_figure_chunk(f"figures:{i}/{FIGURE_CHUNKS}") for i in range(FIGURE_CHUNKS)]
    assert sorted(k for c in chunks for k in c) == sorted(figures.FIGURES)
    seconds = write_all(db, ["run-a"], tmp_path, parts=("figures",), workers=2)
    assert list(seconds) == ["figures"] and seconds["figures"] > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        f"{s.stem}.{ext}" for s in figures.FIGURES.values() for ext in ("png", "svg"))


def test_excel_layout_and_all_q_rows_options_reach_the_workbook(db, tmp_path):
    calamine = pytest.importorskip("python_calamine")
    assert cli.main(["excel", "--db", str(db), "--out", str(tmp_path / "t"), "--run", "run-a"]) == 0
    assert cli.main(["excel", "--db", str(db), "--out", str(tmp_path / "p"), "--run", "run-a", "--layout", "paper",
                     "--all-q-rows"]) == 0
    tables = calamine.CalamineWorkbook.from_path(str(tmp_path / "t" / "final_results.xlsx"))
    paper = calamine.CalamineWorkbook.from_path(str(tmp_path / "p" / "final_results.xlsx"))
    (n_eps,) = open_db(db).execute("SELECT count(*) FROM episodes WHERE run_id = 'run-a'").fetchall()[0]
    assert len(tables.sheet_names) == 2 + 2 * 2  # runs, totals, per session: rewards and Q
    assert len(paper.sheet_names) == 2 + 2 + n_eps  # a sheet per episode
    left_out = [r[15] for r in paper.get_sheet_by_name("totals").to_python()[1:]]
    assert left_out == [0] * n_eps  # --all-q-rows: the zero rows of state 0 are written
    assert all(r[15] > 0 for r in tables.get_sheet_by_name("totals").to_python()[1:])


def test_the_falls_view_lists_the_strides_that_fell_or_were_lost_with_what_touched(tmp_path):
    from biplab.record.synthetic import synthetic_episode, synthetic_run

    path = tmp_path / "f.duckdb"
    rows = {1: (False, None, False), 2: (True, "left_shank / green_cylinder", False), 3: (False, None, True)}
    with DuckDBSink(path) as sink:
        sink.start_run(synthetic_run("run-f", seed=0))
        for stride, (fell, contact, lost) in rows.items():
            b = synthetic_episode("run-f", n_strides=3, stride=stride, step0=10 * stride, with_stride_rows=True)
            b.gait.update(fell=[fell], contact=[contact], contact_s=[4.25 if contact else None], lost=[lost])
            sink.write_episode(b)
        sink.finish_run("run-f", "complete")
    _, rows = run_query(open_db(path), "SELECT stride, fell, lost, contact, contact_s FROM falls")
    assert [tuple(r) for r in rows] == [(2, True, False, "left_shank / green_cylinder", 4.25),
                                        (3, False, True, None, None)]
    from biplab.analysis.report import falls_lines

    con = open_db(path)
    assert falls_lines(con, runs_frame(con))[-2:] == ["| r1 | 3 | learn | 2 | yes | no | left_shank / green_cylinder | "
                                                      "4.25 |", "| r1 | 3 | learn | 3 | no | yes |  |  |"]
