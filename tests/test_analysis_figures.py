"""The figures as a reader sees them: nothing clipped, legends off the data, panels on one y axis from 0, integer
iterations, each episode faint under a rolling mean, caps drawn, simulated time by default, time order."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402

from _analysis_db import HIP_CAP, make_db  # noqa: E402
from biplab.analysis import figures  # noqa: E402
from biplab.analysis.queries import open_db, runs_frame  # noqa: E402


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    return make_db(tmp_path_factory.mktemp("fig") / "f.duckdb")


def _visible_axes(fig):
    return [a for a in fig.axes if a.get_visible()]


@pytest.mark.parametrize("key,time", [(k, "sim") for k in figures.FIGURES]
                         + [(k, "wall") for k, s in figures.FIGURES.items() if s.metric == "time"])
def test_no_text_is_clipped_and_the_legend_is_off_the_data(db, key, time):
    con = open_db(db)
    fig = figures.draw(figures.episodes(con, runs_frame(con)), figures.FIGURES[key], time)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    box = fig.bbox
    (legend,) = fig.legends
    texts = list(fig.texts) + legend.get_texts() + [legend.get_title()]
    for ax in _visible_axes(fig):
        texts += [ax.title, ax.xaxis.label, ax.yaxis.label, *ax.texts]
        for locs, labels, (lo, hi) in ((ax.get_xticks(), ax.get_xticklabels(), sorted(ax.get_xlim())),
                                       (ax.get_yticks(), ax.get_yticklabels(), sorted(ax.get_ylim()))):
            texts += [t for x, t in zip(locs, labels) if lo <= x <= hi]  # the ticks drawn
    texts = [t for t in texts if t.get_visible() and t.get_text().strip()]
    assert len(texts) > 10
    for t in texts:
        e = t.get_window_extent(renderer)
        assert e.x0 >= box.x0 - 0.5 and e.y0 >= box.y0 - 0.5 and e.x1 <= box.x1 + 0.5 and e.y1 <= box.y1 + 0.5, \
            (key, t.get_text(), e, box)
    lb = legend.get_window_extent(renderer)
    (title,) = [t.get_window_extent(renderer) for t in fig.texts if t.get_text() == fig.get_suptitle()]
    for ax in _visible_axes(fig):
        assert not lb.overlaps(ax.get_window_extent(renderer)), (key, "legend over a panel")
        assert not lb.overlaps(ax.xaxis.label.get_window_extent(renderer)), (key, "legend over an axis label")
        assert not title.overlaps(ax.title.get_window_extent(renderer)), (key, "title over a panel's title")


def test_panels_share_a_y_axis_from_zero_with_integer_ticks_and_faint_episodes_under_a_rolling_mean(db):
    con = open_db(db)
    runs = runs_frame(con)
    spec = figures.FIGURES["9"]  # ankle, learning vs execution, a panel per stride count
    fig = figures.draw(figures.episodes(con, runs), spec)
    axes = _visible_axes(fig)
    assert [a.get_title() for a in axes] == ["2 strides", "3 strides"]
    lims = {a.get_ylim() for a in axes}
    assert len(lims) == 1 and lims.pop()[0] == 0
    top = con.execute("SELECT max(iterations) FROM episodes WHERE joint = 'ankle'").fetchall()[0][0]
    assert axes[0].get_ylim()[1] >= top  # learning and execution on one scale, nothing cut off
    for ax in axes:
        ticks = [t for t in ax.get_yticks() if ax.get_ylim()[0] <= t <= ax.get_ylim()[1]]
        assert ticks and all(float(t).is_integer() for t in ticks)
        assert all(float(t).is_integer() for t in ax.get_xticks())
    expect = con.execute("SELECT n_strides, phase, episode, avg(iterations) FROM episode_index WHERE joint = 'ankle' "
                         "GROUP BY ALL ORDER BY ALL").fetchall()
    for ax in axes:
        n = int(ax.get_title().split()[0])
        faint = [ln for ln in ax.get_lines() if ln.get_label() == "_each episode"]
        solid = [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]
        assert len(faint) == 2 and len(solid) == 2 and ax.collections  # two runs: a 95 % band
        for raw, mean in zip(faint, solid):
            assert raw.get_alpha() < 0.5 and raw.get_linewidth() < mean.get_linewidth()
            phase = mean.get_label()
            want = [r[3] for r in expect if r[0] == n and r[1] == phase]
            assert np.allclose(raw.get_ydata(), want)
            k = figures.ROLLING // 2  # a centred rolling mean: the middle episode's window, by hand
            i = len(want) // 2
            window = want[max(0, i - k):i - k + figures.ROLLING]
            assert mean.get_ydata()[i] == pytest.approx(np.mean(window))
    assert "Figure 9" in fig.get_suptitle()


def test_the_hip_cap_is_read_from_the_episodes_drawn_and_labelled(db):
    con = open_db(db)
    runs = runs_frame(con)
    caps = figures.caps(figures.episodes(con, runs), figures.FIGURES["18"])
    assert {(c["n_strides"], c["joint"], c["value"]) for c in caps} == {(2, "hip", HIP_CAP), (3, "hip", HIP_CAP)}
    fig = figures.draw(figures.episodes(con, runs), figures.FIGURES["18"])
    for ax in _visible_axes(fig):
        (cap,) = [ln for ln in ax.get_lines() if "cap" in ln.get_label()]
        assert set(cap.get_ydata()) == {HIP_CAP} and f"{HIP_CAP} iterations" in cap.get_label()
    assert not figures.caps(figures.episodes(con, runs), figures.FIGURES["10"])  # the knee always reached its goal
    (ms,) = {c["value"] for c in figures.caps(figures.episodes(con, runs), figures.FIGURES["14"])}
    assert ms == pytest.approx(HIP_CAP * 10.0)  # 10 ms ticks


def test_the_stuck_rule_draws_no_cap(tmp_path):
    # the same episodes, ended by the stuck rule instead of a window: the rule moves a joint on after a time, at
    # whatever iteration it has come to, so it bounds no curve
    con = open_db(make_db(tmp_path / "stuck.duckdb", cap_reason="stuck"))
    eps = figures.episodes(con, runs_frame(con))
    assert not figures.caps(eps, figures.FIGURES["18"]) and not figures.caps(eps, figures.FIGURES["14"])
    fig = figures.draw(eps, figures.FIGURES["18"])
    assert not [ln for ax in _visible_axes(fig) for ln in ax.get_lines() if "cap" in ln.get_label()]


def test_time_figures_show_simulated_time_by_default_and_wall_time_as_an_option(db):
    con = open_db(db)
    runs = runs_frame(con, ["run-a"])
    spec = figures.FIGURES["12"]  # ankle learning time
    for time, column, word in (("sim", "iterations * 10.0::DOUBLE", "simulated"),
                               ("wall", "duration_s * 1000", "wall")):
        fig = figures.draw(figures.episodes(con, runs), spec, time)
        assert word in fig.get_supylabel() and "ms" in fig.get_supylabel()
        for ax in _visible_axes(fig):
            n = int(ax.get_title().split()[0])
            (raw,) = [ln for ln in ax.get_lines() if ln.get_label() == "_each episode"]
            want = [r[0] for r in con.execute(
                f"SELECT {column} FROM episode_index WHERE run_id = 'run-a' AND joint = 'ankle' AND "
                f"phase = 'learn' AND n_strides = {n} ORDER BY episode").fetchall()]
            assert np.allclose(raw.get_ydata(), want)
    sim12 = figures.draw(figures.episodes(con, runs), spec)
    sim13 = figures.draw(figures.episodes(con, runs), figures.FIGURES["13"])
    assert sim12.axes[0].get_ylim() == sim13.axes[0].get_ylim()  # the learning figure and its execution twin


def test_episodes_are_numbered_in_time_order_not_right_leg_first(db):
    con = open_db(db)
    rows = con.execute("SELECT n_strides, phase, joint, stride, leg, episode, start_step FROM episode_index "
                       "WHERE run_id = 'run-a' ORDER BY n_strides, phase, joint, episode").fetchall()
    by: dict = {}
    for n, p, j, stride, leg, e, start in rows:
        by.setdefault((n, p, j), []).append((e, start, stride, leg))
    for seq in by.values():
        assert [e for e, *_ in seq] == list(range(1, len(seq) + 1))
        assert [s for _, s, *_ in seq] == sorted(s for _, s, *_ in seq)  # numbers follow the first tick
    # the fixture starts the left leg first in odd strides: stride 1's left hip is episode 1
    assert by[(2, "learn", "hip")][:2] == [(1, 0, 1, "left"), (2, by[(2, "learn", "hip")][1][1], 1, "right")]


def test_every_view_returns_a_defined_order(db):
    con = open_db(db)
    rows = con.execute("SELECT run_id, n_strides, joint FROM phase_comparison").fetchall()
    jo = {"hip": 0, "knee": 1, "ankle": 2}
    assert rows == sorted(rows, key=lambda r: (r[0], r[1], jo[r[2]])) and len(rows) == 12
    rows = con.execute("SELECT run_id, n_strides, joint, phase FROM episode_summary").fetchall()
    assert rows == sorted(rows, key=lambda r: (r[0], r[1], jo[r[2]], r[3] == "execute"))
    (tick,) = con.execute("SELECT DISTINCT tick_s FROM run_tick").fetchall()
    assert tick == (0.01,)


def test_the_reports_reach_sentence_uses_each_joints_own_largest_action():
    from biplab.analysis.report import _joint_step

    ankle4 = {"action_deg": 6.0, "joint_action_deg": {"ankle": 4.0}}
    assert _joint_step([ankle4, ankle4], "ankle", 6.0) == 4.0
    assert _joint_step([ankle4], "hip", 6.0) == 6.0
    assert _joint_step([{"action_deg": 6.0}], "ankle", 6.0) == 6.0  # a run from before the field
    assert _joint_step([ankle4, {"action_deg": 6.0, "joint_action_deg": {}}], "ankle", 6.0) is None  # they differ
    ankle6 = {"action_deg": 6.0, "joint_action_deg": {"ankle": 6.0}}
    assert _joint_step([ankle6, {"action_deg": 6.0, "joint_action_deg": {}}], "ankle", 6.0) == 6.0  # both 6 deg
    assert _joint_step([{"max_step_deg": 8.0}], "hip", 8.0) == 8.0  # before action_deg: the step given
