"""The paper's figures: episode data -> plotted frame -> matplotlib Figure (never saved here), plus one writer.

Numbering follows the paper (reading notes item 5): 9/10/11 iterations of learning vs execution for ankle/knee/hip,
one panel per stride count; 12/13 ankle, 14/15 hip, 16/17 knee total time of learning/execution per episode, one
line per stride count; 18/19 learning/execution iterations of all three joints. Algorithm step 5's total reward and
mean random value per episode have no number in the paper and are written as ``step5_*``. The x axis is the joint's
episode number within the session (view ``episode_index``). Several runs of one configuration plot their mean with a
95 % Student-t band; several configurations (algorithms) get one line each.
"""

from __future__ import annotations

import dataclasses
import pathlib

from biplab.analysis.stats import mean_band


@dataclasses.dataclass(frozen=True)
class FigureSpec:
    """One figure: file stem, title, which metric, which rows, and what splits panels and lines."""

    stem: str
    title: str
    metric: str  # iterations | duration_ms | total_reward | mean_random
    panel: str  # column that makes the panels ('' for one axes)
    line: str  # column that makes the lines
    phases: tuple[str, ...] = ("learn", "execute")
    joints: tuple[str, ...] = ("hip", "knee", "ankle")


YLABELS = {"iterations": "iterations (control ticks of 10 ms)", "duration_ms": "total time per episode (ms, wall)",
           "total_reward": "total reward per episode (dimensionless)",
           "mean_random": "mean random value per episode (0..1)"}
_SQL = {"iterations": "iterations::DOUBLE", "duration_ms": "duration_s * 1000.0", "total_reward": "total_reward",
        "mean_random": "mean_random"}


def _specs() -> dict[str, FigureSpec]:
    s = {}
    for num, joint in ((9, "ankle"), (10, "knee"), (11, "hip")):
        s[f"{num}"] = FigureSpec(f"fig{num:02d}_{joint}_iterations_learning_vs_execution",
                                 f"Figure {num}. Comparison of {joint} for 25, 50, 75, 100 strides: iterations, "
                                 "learning vs execution", "iterations", "n_strides", "phase", joints=(joint,))
    for num, joint, phase in ((12, "ankle", "learn"), (13, "ankle", "execute"), (14, "hip", "learn"),
                              (15, "hip", "execute"), (16, "knee", "learn"), (17, "knee", "execute")):
        word = "learning" if phase == "learn" else "execution"
        s[f"{num}"] = FigureSpec(f"fig{num:02d}_{joint}_{word}_time",
                                 f"Figure {num}. Comparison of {joint} {word} for 25, 50, 75, 100 strides: total "
                                 "time", "duration_ms", "", "n_strides", phases=(phase,), joints=(joint,))
    s["18"] = FigureSpec("fig18_learning_all_joints", "Figure 18. Learning phase of all three joints: iterations",
                         "iterations", "n_strides", "joint", phases=("learn",))
    s["19"] = FigureSpec("fig19_execution_all_joints", "Figure 19. Execution phase of all three joints: iterations",
                         "iterations", "n_strides", "joint", phases=("execute",))
    s["reward"] = FigureSpec("step5_total_reward_per_episode", "Total reward per episode (algorithm step 5)",
                             "total_reward", "n_strides", "joint_phase")
    s["random"] = FigureSpec("step5_mean_random_per_episode",
                             "Mean random value per episode, learning (algorithm step 5; execution draws none)",
                             "mean_random", "n_strides", "joint", phases=("learn",))
    return s


FIGURES: dict[str, FigureSpec] = _specs()


def figure_data(con, runs, spec: FigureSpec):
    """The plotted frame of one figure: panel, line, episode, n (runs), mean, lo, hi (95 % band)."""
    phases = ", ".join(f"'{p}'" for p in spec.phases)
    joints = ", ".join(f"'{j}'" for j in spec.joints)
    ids = ", ".join("'" + r.replace("'", "''") + "'" for r in runs["run_id"])
    df = con.sql(
        f"SELECT run_id, phase, n_strides, joint, episode, {_SQL[spec.metric]} AS value FROM episode_index "
        f"WHERE run_id IN ({ids}) AND phase IN ({phases}) AND joint IN ({joints}) AND {_SQL[spec.metric]} IS NOT NULL"
    ).fetchdf()
    group = dict(zip(runs["run_id"], runs["group"]))
    df["group"] = df["run_id"].map(group)
    df["joint_phase"] = df["joint"] + " " + df["phase"]
    df["panel"] = (df[spec.panel].map(lambda v: f"{v} strides") if spec.panel else "")
    line = df[spec.line].map(lambda v: f"{v} strides") if spec.line == "n_strides" else df[spec.line].astype(str)
    several = runs["group"].nunique() > 1
    df["line"] = line + (" · " + df["group"] if several else "")
    out = mean_band(df, ["panel", "line", "n_strides", "phase", "joint", "episode"])
    order = {p: i for i, p in enumerate(("learn", "execute"))}
    jorder = {j: i for i, j in enumerate(("hip", "knee", "ankle"))}
    out["_p"] = out["phase"].map(order)
    out["_j"] = out["joint"].map(jorder)
    return out.sort_values(["n_strides", "_p", "_j", "line", "episode"]).drop(columns=["_p", "_j"]).reset_index(
        drop=True)


def plot(data, spec: FigureSpec):
    """A Figure of one plotted frame: a panel per `panel` value, a line (mean) and band (95 %) per `line`."""
    from matplotlib.figure import Figure

    panels = list(dict.fromkeys(data["panel"])) or [""]
    cols = min(2, len(panels))
    rows = (len(panels) + cols - 1) // cols
    fig = Figure(figsize=(6.0 * cols, 3.4 * rows + 0.6))
    fig.subplots_adjust(left=0.08 if cols > 1 else 0.12, right=0.98, bottom=0.1, top=0.9, wspace=0.2, hspace=0.4)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax, panel in zip(axes, panels):
        part = data[data["panel"] == panel]
        for label in dict.fromkeys(part["line"]):
            d = part[part["line"] == label]
            (ln,) = ax.plot(d["episode"].to_numpy(), d["mean"].to_numpy(), label=label, lw=1.2)
            if (d["n"] > 1).any():
                ax.fill_between(d["episode"].to_numpy(), d["lo"].to_numpy(), d["hi"].to_numpy(),
                                color=ln.get_color(), alpha=0.2, lw=0, label="_band")
        ax.set_title(panel or None, fontsize=10)
        ax.set_xlabel("episode of the joint in the session (2 per stride)")
        ax.set_ylabel(YLABELS[spec.metric])
        ax.grid(alpha=0.3)
        if len(part):
            ax.legend(fontsize=8)
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    n_runs = int(data["n"].max()) if len(data) else 0
    band = f"; mean of {n_runs} runs with 95 % band" if n_runs > 1 else ""
    fig.suptitle(spec.title + band, fontsize=11)
    return fig


def write_figures(con, runs, out: pathlib.Path, formats=("png", "svg"), dpi: int = 100,
                  keys=None) -> list[pathlib.Path]:
    """Write every figure in FIGURES (or only those keys) to out as each format; returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for key, spec in FIGURES.items():
        if keys is not None and key not in keys:
            continue
        fig = plot(figure_data(con, runs, spec), spec)
        for fmt in formats:
            p = out / f"{spec.stem}.{fmt}"
            # zlib level 1: the same pixels, ~10 % larger files, a third less encoding time
            fig.savefig(p, dpi=dpi, **({"pil_kwargs": {"compress_level": 1}} if fmt == "png" else {}))
            paths.append(p)
    return paths
