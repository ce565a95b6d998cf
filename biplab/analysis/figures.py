"""The paper's figures: episode data -> plotted frame -> matplotlib Figure (never saved here), plus one writer.

Numbering follows the paper (reading notes item 5): 9/10/11 iterations of learning vs execution for ankle/knee/hip;
12/13 ankle, 14/15 hip, 16/17 knee time per episode of learning/execution; 18/19 learning/execution iterations of
all three joints. Algorithm step 5's total reward and mean random value per episode have no number in the paper and
are written as ``step5_*``. Every figure has a panel per stride count; the panels share a y axis, from 0 for counts
and times, and a learning figure shares its scale with its execution twin (12 with 13, 18 with 19, ...). The x axis
is the joint's episode number within the session in time order (view ``episode_index``). Each episode is drawn
faintly with a rolling mean over it; several runs of one configuration plot their mean with a 95 % Student-t band;
several configurations (algorithms) get one line each. A cap that bounds a curve (episodes that ended neither at
their goal nor by a fall all at one iteration count, such as a swing window closing) is drawn and labelled, read
from the episodes themselves. The time figures show simulated time (each episode's own, view ``episode_index``)
by default, or the wall-clock time this machine took.
"""

from __future__ import annotations

import dataclasses
import pathlib
import textwrap

from biplab.analysis.queries import in_runs
from biplab.analysis.stats import mean_band

ROLLING = 10  # episodes in the rolling mean (five strides: one episode per leg and stride)
JOINTS = ("hip", "knee", "ankle")
PHASES = ("learn", "execute")


@dataclasses.dataclass(frozen=True)
class FigureSpec:
    """One figure: file stem, title, which metric, which rows, and what splits the lines within a panel."""

    stem: str
    title: str
    metric: str  # iterations | time | total_reward | mean_random
    line: str  # column that makes the lines ('' for one line)
    phases: tuple[str, ...] = PHASES
    joints: tuple[str, ...] = JOINTS


YLABELS = {"iterations": "iterations per episode",
           "time_sim": "simulated time per episode (ms)",
           "time_wall": "wall-clock time per episode (ms)\n(this machine: simulate, render, learn)",
           "total_reward": "total reward per episode", "mean_random": "mean random value per episode"}
_SQL = {"iterations": "iterations::DOUBLE", "time_sim": "sim_duration_s * 1000.0", "time_wall": "duration_s * 1000.0",
        "total_reward": "total_reward", "mean_random": "mean_random"}
XLABEL = "episode of the joint in its session, in time order\n(two per stride: one per leg)"


def _specs() -> dict[str, FigureSpec]:
    s = {}
    for num, joint in ((9, "ankle"), (10, "knee"), (11, "hip")):
        s[f"{num}"] = FigureSpec(f"fig{num:02d}_{joint}_iterations_learning_vs_execution",
                                 f"Figure {num}. {joint.capitalize()}: iterations, learning vs execution",
                                 "iterations", "phase", joints=(joint,))
    for num, joint, phase in ((12, "ankle", "learn"), (13, "ankle", "execute"), (14, "hip", "learn"),
                              (15, "hip", "execute"), (16, "knee", "learn"), (17, "knee", "execute")):
        word = "learning" if phase == "learn" else "execution"
        s[f"{num}"] = FigureSpec(f"fig{num:02d}_{joint}_{word}_time",
                                 f"Figure {num}. {joint.capitalize()} {word}: time per episode", "time", "",
                                 phases=(phase,), joints=(joint,))
    s["18"] = FigureSpec("fig18_learning_all_joints", "Figure 18. Learning phase of all three joints: iterations",
                         "iterations", "joint", phases=("learn",))
    s["19"] = FigureSpec("fig19_execution_all_joints", "Figure 19. Execution phase of all three joints: iterations",
                         "iterations", "joint", phases=("execute",))
    s["reward"] = FigureSpec("step5_total_reward_per_episode", "Total reward per episode (algorithm step 5)",
                             "total_reward", "joint_phase")
    s["random"] = FigureSpec("step5_mean_random_per_episode",
                             "Mean random value per episode, learning (algorithm step 5; execution draws none)",
                             "mean_random", "joint", phases=("learn",))
    return s


FIGURES: dict[str, FigureSpec] = _specs()


def metric_key(spec: FigureSpec, time: str = "sim") -> str:
    """The metric's key in YLABELS and _SQL (the time figures' depends on ``time``: sim or wall)."""
    if time not in ("sim", "wall"):
        raise ValueError(f"time: sim or wall, got {time!r}")
    return f"time_{time}" if spec.metric == "time" else spec.metric


def _where(runs, phases, joints) -> str:
    return (f"{in_runs(runs)} AND phase IN ({', '.join(repr(p) for p in phases)}) "
            f"AND joint IN ({', '.join(repr(j) for j in joints)})")


@dataclasses.dataclass(frozen=True)
class Episodes:
    """The selected runs' episodes as one frame (view episode_index, one query for every figure): the plotted
    values under their metric keys, how each episode ended, and the runs (their configuration groups)."""

    frame: object  # pandas.DataFrame
    runs: object  # runs_frame(...)


def episodes(con, runs) -> Episodes:
    """Fetch the episodes every figure draws from."""
    names = {d[0] for d in con.execute("SELECT * FROM episodes LIMIT 0").description}
    reason = "end_reason" if "end_reason" in names else "NULL::VARCHAR AS end_reason"
    values = ", ".join(f"{sql} AS {key}" for key, sql in _SQL.items())
    df = con.sql(f"SELECT run_id, phase, n_strides, joint, episode, iterations, reached_goal, fell, {reason}, "
                 f"{values} FROM episode_index "
                 f"WHERE {_where(runs, PHASES, JOINTS)}").fetchdf()
    df["group"] = df["run_id"].map(dict(zip(runs["run_id"], runs["group"])))
    return Episodes(df, runs)


def _rows(eps: Episodes, phases, joints):
    df = eps.frame
    return df[df["phase"].isin(list(phases)) & df["joint"].isin(list(joints))]


def figure_data(eps: Episodes, spec: FigureSpec, time: str = "sim"):
    """The plotted frame of one figure: panel, line, episode, n (runs), mean, lo, hi (95 % band)."""
    key = metric_key(spec, time)
    df = _rows(eps, spec.phases, spec.joints)
    df = df[df[key].notna()].rename(columns={key: "value"})[
        ["run_id", "group", "phase", "n_strides", "joint", "episode", "value"]].copy()
    df["joint_phase"] = df["joint"] + " " + df["phase"]
    df["panel"] = df["n_strides"].map(lambda v: f"{v} strides")
    line = df[spec.line].astype(str) if spec.line else df["joint"] + " " + df["phase"]
    several = eps.runs["group"].nunique() > 1
    df["line"] = line + (" · " + df["group"] if several else "")
    out = mean_band(df, ["panel", "line", "n_strides", "phase", "joint", "episode"])
    out["_p"] = out["phase"].map({p: i for i, p in enumerate(PHASES)})
    out["_j"] = out["joint"].map({j: i for i, j in enumerate(JOINTS)})
    return out.sort_values(["n_strides", "_p", "_j", "line", "episode"]).drop(columns=["_p", "_j"]).reset_index(
        drop=True)


def scale_top(eps: Episodes, spec: FigureSpec, time: str = "sim") -> float | None:
    """The y axis' top for counts and times: the largest episode value of the figure's joints in both phases, so
    that a learning figure and its execution twin share a scale. None for rewards and random values."""
    key = metric_key(spec, time)
    if key not in ("iterations", "time_sim", "time_wall"):
        return None
    top = _rows(eps, PHASES, spec.joints)[key].max()
    return float(top) if top == top else None  # NaN: no episodes


def caps(eps: Episodes, spec: FigureSpec, time: str = "sim"):
    """Per stride count and joint of the figure: a cap that bounds its curve, read from the episodes, with the
    value in the figure's unit, the episodes that ended there and why. An episode that ended neither at its goal
    nor by a fall (``end_reason`` where the table has it, else not ``reached_goal`` and not ``fell``) stopped at
    a limit; when all such episodes of a joint and session share one iteration count, that count is its cap.
    ``stuck`` is no cap: the stuck rule moves the joint on after a time, at whatever iteration it has come to."""
    key = metric_key(spec, time)
    if key not in ("iterations", "time_sim"):
        return []
    df = _rows(eps, spec.phases, spec.joints)
    has_reason = df["end_reason"].notna().any()
    cut = ~df["end_reason"].isin(["goal", "fall", "stuck"]) if has_reason else ~df["reached_goal"] & ~df["fell"]
    out = []
    for (n, joint), g in df[cut].groupby(["n_strides", "joint"], sort=True):
        if g["iterations"].nunique() == 1 and (not has_reason or g["end_reason"].nunique() == 1):
            value = float(g[key].iloc[0])
            if value == value:
                out.append(dict(n_strides=int(n), joint=joint, value=value, episodes=len(g),
                                reason=str(g["end_reason"].iloc[0]) if has_reason else "window closed"))
    return sorted(out, key=lambda c: (c["n_strides"], JOINTS.index(c["joint"])))


def _cap_label(cap: dict, key: str) -> str:
    return f"{cap['joint']} cap: {cap['value']:g} {'iterations' if key == 'iterations' else 'ms'} ({cap['reason']})"


def _panel(ax, part, colour: dict, cap_rows, key: str) -> None:
    """One stride count's panel: per line each episode faintly, its band, its rolling mean; the caps dashed."""
    from matplotlib.ticker import MaxNLocator

    for label in dict.fromkeys(part["line"]):
        d = part[part["line"] == label]
        x, c = d["episode"].to_numpy(), colour[label]
        ax.plot(x, d["mean"].to_numpy(), color=c, lw=0.7, alpha=0.3, label="_each episode")
        if (d["n"] > 1).any():
            ax.fill_between(x, d["lo"].to_numpy(), d["hi"].to_numpy(), color=c, alpha=0.12, lw=0, label="_band")
        ax.plot(x, d["mean"].rolling(ROLLING, min_periods=1, center=True).mean().to_numpy(), color=c, lw=1.8,
                label=label)
    n = int(part["n_strides"].iloc[0]) if len(part) else None
    for cap in cap_rows:
        if cap["n_strides"] == n:
            ax.axhline(cap["value"], color=colour.get(cap["joint"], "0.35"), ls="--", lw=1.0,
                       label=_cap_label(cap, key))
    ax.set_title(part["panel"].iloc[0] if len(part) else None, fontsize=10)
    ax.grid(alpha=0.3)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    if key == "iterations":
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))


# The layout, in inches: fixed margins for the texts around the panels (no layout engine: it would lay every
# figure out again at each save; tests/test_analysis_figures.py checks that no text leaves the figure).
_PANEL_W, _PANEL_H, _LEFT, _RIGHT, _GAP_W, _GAP_H = 5.2, 2.5, 1.0, 0.2, 0.25, 0.65
_TITLE_LINE, _XLABEL, _LEGEND_LINE = 0.22, 0.72, 0.19


def plot(data, spec: FigureSpec, time: str = "sim", top: float | None = None, cap_rows=()):
    """A Figure of one plotted frame: a panel per stride count (shared y axis), per line each episode faintly
    and a rolling mean over it (with the 95 % band when several runs), caps dashed, one legend below the panels."""
    from matplotlib.figure import Figure

    key = metric_key(spec, time)
    panels = list(dict.fromkeys(data["panel"])) or [""]
    cols = 2 if len(panels) > 1 else 1
    rows = (len(panels) + cols - 1) // cols
    labels = list(dict.fromkeys(data["line"]))
    entries = labels + list(dict.fromkeys(_cap_label(c, key) for c in cap_rows))
    title = textwrap.wrap(spec.title, 95)
    top_in = 0.2 + _TITLE_LINE * len(title) + 0.3
    bottom_in = _XLABEL + 0.15 + _LEGEND_LINE * (1 + -(-len(entries) // 3)) + 0.1
    width = _LEFT + cols * _PANEL_W + (cols - 1) * _GAP_W + _RIGHT
    height = top_in + rows * _PANEL_H + (rows - 1) * _GAP_H + bottom_in
    fig = Figure(figsize=(width, height))
    fig.subplots_adjust(left=_LEFT / width, right=1 - _RIGHT / width, bottom=bottom_in / height,
                        top=1 - top_in / height, wspace=_GAP_W / _PANEL_W, hspace=_GAP_H / _PANEL_H)
    axes = fig.subplots(rows, cols, squeeze=False, sharey=True).ravel()
    colour = {label: f"C{i % 10}" for i, label in enumerate(labels)}
    for ax, panel in zip(axes, panels):
        _panel(ax, data[data["panel"] == panel], colour, cap_rows, key)
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    for i in range(len(panels)):
        if i + cols >= len(panels):  # the lowest panel of its column
            axes[i].set_xlabel(XLABEL, fontsize=9)
    if top is not None:
        axes[0].set_ylim(0, max(top, 1e-9) * 1.08)
    elif key == "mean_random":
        axes[0].set_ylim(0, 1)
    fig.supylabel(YLABELS[key], fontsize=9, x=0.1 / width, ha="left")
    handles = {}
    for ax in axes[:len(panels)]:
        for ln in ax.get_lines():
            if not ln.get_label().startswith("_"):
                handles.setdefault(ln.get_label(), ln)
    n_runs = int(data["n"].max()) if len(data) else 0
    band = f"; mean of {n_runs} runs, band: 95 % interval" if n_runs > 1 else ""
    if handles:
        fig.legend([handles[k] for k in entries if k in handles], [k for k in entries if k in handles],
                   loc="lower center", bbox_to_anchor=(0.5, 0.05 / height), ncols=min(3, len(handles)), fontsize=8,
                   frameon=False, borderaxespad=0, title_fontsize=8,
                   title=f"solid: rolling mean over {ROLLING} episodes; faint: each episode{band}")
    fig.suptitle("\n".join(title), fontsize=11, y=1 - 0.12 / height, va="top")
    return fig


def draw(eps: Episodes, spec: FigureSpec, time: str = "sim"):
    """The Figure of spec from the episodes: its data, shared scale and caps."""
    return plot(figure_data(eps, spec, time), spec, time, scale_top(eps, spec, time), caps(eps, spec, time))


def write_figures(con, runs, out: pathlib.Path, formats=("png", "svg"), dpi: int = 100,
                  keys=None, time: str = "sim") -> list[pathlib.Path]:
    """Write every figure in FIGURES (or only those keys) to out as each format; returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    eps = episodes(con, runs)
    for key, spec in FIGURES.items():
        if keys is not None and key not in keys:
            continue
        fig = draw(eps, spec, time)
        for fmt in formats:
            p = out / f"{spec.stem}.{fmt}"
            # zlib level 1: the same pixels, ~10 % larger files, a third less encoding time
            fig.savefig(p, dpi=dpi, **({"pil_kwargs": {"compress_level": 1}} if fmt == "png" else {}))
            paths.append(p)
    return paths
