"""biplab.analysis: figures by content, workbooks read back, the row-limit split, read-only SQL, bad input."""

import hashlib
import subprocess
import sys

import numpy as np
import pytest

from biplab.analysis import cli, excel, figures
from biplab.analysis.queries import open_db, runs_frame
from biplab.analysis.sql import run_query
from biplab.record import DuckDBSink
from biplab.record.synthetic import synthetic_episode, synthetic_run


def _make_db(path, run_ids=("run-a", "run-b"), strides=(2, 3)):
    with DuckDBSink(path) as sink:
        for k, run_id in enumerate(run_ids):
            sink.start_run(synthetic_run(run_id, seed=k))
            step, seed = 0, 100 * k
            for n in strides:
                for phase in ("learn", "execute"):
                    for stride in range(1, n + 1):
                        for leg in ("right", "left"):
                            for joint in ("hip", "knee", "ankle"):
                                seed += 1
                                n_steps = 3 + seed % 5
                                sink.write_episode(synthetic_episode(
                                    run_id, phase=phase, n_strides=n, stride=stride, leg=leg, joint=joint,
                                    n_steps=n_steps, step0=step, seed=seed))
                                step += n_steps
            sink.finish_run(run_id, "complete")
    return path


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    return _make_db(tmp_path_factory.mktemp("an") / "a.duckdb")


def _md5(p):
    return hashlib.md5(p.read_bytes()).hexdigest()


def test_figure_lines_equal_the_query_and_two_runs_give_a_band(db):
    con = open_db(db)
    runs = runs_frame(con)
    assert runs["group"].nunique() == 1 and len(runs) == 2
    spec = figures.FIGURES["9"]  # ankle, learning vs execution, a panel per stride count
    fig = figures.plot(figures.figure_data(con, runs, spec), spec)
    expect = con.execute(
        "SELECT n_strides, phase, episode, avg(iterations) FROM episode_index WHERE joint = 'ankle' "
        "GROUP BY ALL ORDER BY ALL").fetchall()
    seen = 0
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        n = int(ax.get_title().split()[0])
        for line in ax.get_lines():
            want = [r[3] for r in expect if r[0] == n and r[1] == line.get_label()]
            assert np.allclose(line.get_ydata(), want)
            seen += 1
        assert ax.collections, "two runs of one configuration must draw a 95 % band"
        assert "iterations" in ax.get_ylabel() and ax.get_xlabel()
    assert seen == 4 and "Figure 9" in fig._suptitle.get_text()


def test_time_figure_one_line_per_stride_count(db):
    con = open_db(db)
    runs = runs_frame(con, ["run-a"])
    spec = figures.FIGURES["12"]  # ankle learning time
    fig = figures.plot(figures.figure_data(con, runs, spec), spec)
    (ax,) = [a for a in fig.axes if a.get_visible()]
    for line in ax.get_lines():
        n = int(line.get_label().split()[0])
        want = [r[0] for r in con.execute(
            "SELECT duration_s * 1000 FROM episode_index WHERE run_id = 'run-a' AND joint = 'ankle' AND "
            f"phase = 'learn' AND n_strides = {n} ORDER BY episode").fetchall()]
        assert np.allclose(line.get_ydata(), want)
    assert not ax.collections and "ms" in ax.get_ylabel()


def test_figures_command_writes_every_number_as_png_and_svg(db, tmp_path):
    before = _md5(db)
    assert cli.main(["figures", "--db", str(db), "--out", str(tmp_path)]) == 0
    names = {p.name for p in tmp_path.iterdir()}
    for num in range(9, 20):
        assert any(n.startswith(f"fig{num:02d}_") and n.endswith(".png") for n in names), num
        assert any(n.startswith(f"fig{num:02d}_") and n.endswith(".svg") for n in names), num
    assert "step5_total_reward_per_episode.png" in names and "step5_mean_random_per_episode.svg" in names
    assert _md5(db) == before


def test_workbooks_read_back(db, tmp_path):
    import openpyxl

    con = open_db(db)
    runs = runs_frame(con, ["run-a"])
    s1 = excel.write_intermediate(con, runs, tmp_path / "1.xlsx")
    s2 = excel.write_final(con, runs, tmp_path / "2.xlsx", full_q=True)
    s3 = excel.write_iterations(con, runs, tmp_path / "3.xlsx")
    assert all(len(n) <= 31 for n in s1 + s2 + s3)
    wb1 = openpyxl.load_workbook(tmp_path / "1.xlsx")
    assert wb1.sheetnames == ["runs", "r1 s2 learn", "r1 s2 exec", "r1 s3 learn", "r1 s3 exec"]
    ws = wb1["r1 s2 learn"]
    head = [c.value for c in ws[1]]
    assert head[5:10] == ["current state", "action selected", "following state", "total time (s, simulated)",
                          "immediate reward"]
    assert ws.freeze_panes == "A2"
    want = con.execute("SELECT state, action, next_state, sim_time_s, reward FROM steps WHERE run_id = 'run-a' "
                       "AND n_strides = 2 AND phase = 'learn' ORDER BY step").fetchall()
    got = [tuple(r[5:10]) for r in ws.iter_rows(min_row=2, values_only=True)]
    assert np.allclose(np.array(got, float), np.array(want, float))
    assert ws.cell(2, 10).number_format == "0.0000"

    wb2 = openpyxl.load_workbook(tmp_path / "2.xlsx")
    n_eps = con.execute("SELECT count(*) FROM episodes WHERE run_id = 'run-a'").fetchall()[0][0]
    ep_sheets = [n for n in wb2.sheetnames if n not in ("runs", "totals") and not n.endswith("rewards")]
    assert len(ep_sheets) == n_eps and "r1 s3 exec 2 L knee" in ep_sheets
    ws = wb2["r1 s3 exec 2 L knee"]
    q = con.execute("SELECT state, action, q FROM q_values WHERE run_id = 'run-a' AND n_strides = 3 AND "
                    "phase = 'execute' AND stride = 2 AND leg = 'left' AND joint = 'knee' ORDER BY ALL").fetchall()
    n_act = max(r[1] for r in q) + 1
    mat = np.array([r[2] for r in q]).reshape(-1, n_act)
    rows = list(ws.iter_rows(min_row=2, values_only=True))
    got = np.array([r[1:1 + n_act] for r in rows[:len(mat)]], float)
    assert np.allclose(got, mat)
    assert [r[1 + n_act] for r in rows[:len(mat)]] == mat.argmax(axis=1).tolist()  # optimal strategy
    total = con.execute("SELECT total_reward FROM episodes WHERE run_id = 'run-a' AND n_strides = 3 AND "
                        "phase = 'execute' AND stride = 2 AND leg = 'left' AND joint = 'knee'").fetchall()[0][0]
    assert rows[0][-2] == "total reward" and rows[0][-1] == pytest.approx(total)
    assert len(wb2["r1 s2 rewards"]._charts) == 2

    wb3 = openpyxl.load_workbook(tmp_path / "3.xlsx")
    assert wb3.sheetnames == ["runs", "episodes", "r1 s2", "r1 s3"]
    its = [r[7] for r in wb3["episodes"].iter_rows(min_row=2, values_only=True)]
    assert its == [r[0] for r in con.execute(
        "SELECT iterations FROM episode_index WHERE run_id = 'run-a' ORDER BY n_strides, phase, joint, episode"
    ).fetchall()]
    assert len(wb3["r1 s2"]._charts) == 4
    assert wb3["runs"]["B2"].value == "run-a"


def test_a_sheet_past_the_row_limit_continues_on_the_next(db, tmp_path):
    import openpyxl

    con = open_db(db)
    runs = runs_frame(con, ["run-a"])
    sheets = excel.write_intermediate(con, runs, tmp_path / "1.xlsx", max_rows=11)
    n = con.execute("SELECT count(*) FROM steps WHERE run_id = 'run-a' AND n_strides = 2 AND phase = 'learn'"
                    ).fetchall()[0][0]
    parts = [s for s in sheets if s.startswith("r1 s2 learn")]
    assert parts[:3] == ["r1 s2 learn", "r1 s2 learn (2)", "r1 s2 learn (3)"] and len(parts) == -(-n // 10)
    wb = openpyxl.load_workbook(tmp_path / "1.xlsx")
    rows = [r for p in parts for r in wb[p].iter_rows(min_row=2, values_only=True)]
    assert all(wb[p].max_row <= 11 and wb[p]["A1"].value == "stride" for p in parts)
    assert len(rows) == n


def test_sheet_names_fit_and_stay_unique():
    used = set()
    a = excel.sheet_name("r10", "s100", "learn", 100, "R", "ankle/long[name]*", used=used)
    b = excel.sheet_name("r10", "s100", "learn", 100, "R", "ankle/long[name]*", used=used)
    assert len(a) <= 31 and len(b) <= 31 and a != b and not set("[]:*?/\\") & set(a + b)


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
    assert "| paper max | this max |" in text and "| 2 | hip | learn | 51 |" in text and "| 2 | hip | execute | 18 |" in text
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


def test_final_q_sheets_leave_out_zero_rows_and_match_each_episode(db, tmp_path):
    import openpyxl

    con = open_db(db)
    runs = runs_frame(con, ["run-b"])
    excel.write_final(con, runs, tmp_path / "2.xlsx")
    wb = openpyxl.load_workbook(tmp_path / "2.xlsx")
    eps = con.execute("SELECT phase, n_strides, stride, leg, joint, episode FROM episode_index "
                      "WHERE run_id = 'run-b'").fetchall()
    seen = 0
    for phase, n, stride, leg, joint, _ in eps:
        q = con.execute("SELECT state, action, q FROM q_values WHERE run_id = 'run-b' AND phase = ? AND n_strides = ? "
                        "AND stride = ? AND leg = ? AND joint = ? ORDER BY state, action",
                        [phase, n, stride, leg, joint]).fetchall()
        ws = wb[excel.sheet_name(runs["label"][0], f"s{n}", excel.PHASE_WORD[phase], stride, leg[0].upper(), joint)]
        rows = list(ws.iter_rows(min_row=2, values_only=True))
        facts = {r[-2]: r[-1] for r in rows if r[-2]}
        states = sorted({s for s, _, _ in q})
        n_act = max((a for _, a, _ in q), default=-1) + 1
        mat = {s: [0.0] * n_act for s in states}
        for s, a, v in q:
            mat[s][a] = v
        nonzero = [s for s in states if any(mat[s])]
        assert facts["states in Q matrix"] == len(states)
        assert facts["zero rows left out"] == len(states) - len(nonzero)
        got = [r for r in rows if r[0] is not None]
        assert [r[0] for r in got] == nonzero
        for r in got:
            assert np.allclose(r[1:1 + n_act], mat[r[0]])
            assert r[1 + n_act] == int(np.argmax(mat[r[0]]))
        assert ws.freeze_panes == "A2" and ws["A1"].font.b
        seen += 1
    assert seen == len(eps) > 0


def test_writer_escapes_text_leaves_nan_empty_and_keeps_formats_and_charts(tmp_path):
    import openpyxl

    path = tmp_path / "w.xlsx"
    with excel._Writer(path) as w:
        (ws,) = w.table("a & <b> 'c'", ["x", "text & <tag>", "f", "ms"], ["int", "text", "float", "ms"],
                        [[1, " pad & <x> ", float("nan"), 0.5], [2, "ok", float("inf"), None], [3, None, 2.25, 1.0]],
                        widths={"B": 22})
        w.line_chart(ws, "T", "y", 2, 4, [3], "G2")
        w.save()
    assert not (tmp_path / "w.xlsx.part").exists()
    wb = openpyxl.load_workbook(path)
    ws = wb["a & <b> 'c'"]
    assert [c.value for c in ws[1]] == ["x", "text & <tag>", "f", "ms"] and all(c.font.b for c in ws[1])
    assert list(ws.iter_rows(min_row=2, values_only=True)) == [(1, " pad & <x> ", None, 0.5), (2, "ok", None, None),
                                                               (3, None, 2.25, 1.0)]
    assert ws["A2"].number_format == "0" and ws["C4"].number_format == "0.0000" and ws["D2"].number_format == "0.000"
    assert ws.column_dimensions["B"].width == 22 and ws.freeze_panes == "A2"
    (chart,) = ws._charts
    assert chart.series[0].val.numRef.f == "'a & <b> ''c'''!$C$2:$C$4"


def test_a_failed_workbook_leaves_no_file(tmp_path):
    path = tmp_path / "bad.xlsx"
    with pytest.raises(RuntimeError), excel._Writer(path) as w:
        w.table("t", ["a"], ["int"], [[1], [2]])
        raise RuntimeError("boom")
    assert not list(tmp_path.iterdir())


def test_figures_split_over_workers_write_every_figure_once(db, tmp_path):
    from biplab.analysis.report import FIGURE_CHUNKS, _figure_chunk, write_all

    chunks = [_figure_chunk(f"figures:{i}/{FIGURE_CHUNKS}") for i in range(FIGURE_CHUNKS)]
    assert sorted(k for c in chunks for k in c) == sorted(figures.FIGURES)
    seconds = write_all(db, ["run-a"], tmp_path, parts=("figures",), workers=2)
    assert list(seconds) == ["figures"] and seconds["figures"] > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        f"{s.stem}.{ext}" for s in figures.FIGURES.values() for ext in ("png", "svg"))
