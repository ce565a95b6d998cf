"""Across seeds: the interquartile mean (IQM) of iterations with a 95 % stratified bootstrap interval, the paper's
shape checks counted over seeds, the ``seed_summary`` view, figures with those bands and the report's section.

The method is Agarwal et al., "Deep Reinforcement Learning at the Edge of the Statistical Precipice" (NeurIPS 2021):
the IQM is the mean of the middle 50 % of the scores (``scipy.stats.trim_mean(x, 0.25)``: int(n / 4) cut from each
end); the interval is the percentile interval of the IQM over bootstrap resamples in which the runs (here: seeds)
are drawn with replacement *within each task*, independently (a stratified bootstrap). Per algorithm (a config
group of ``runs_frame``), stride count, joint and phase the scores are the iterations of each complete run's
episodes, and a task is an episode's place in the session (``episode_index.episode``: its 2 x n values, one per
leg and stride). Resampling each episode place on its own follows the paper; it treats a seed's episodes as
independent of each other, which they are not quite (one seed's walk is one walk), so read the interval as the
paper's, not as a bound on a seed's whole curve. Only complete runs count.
"""

from __future__ import annotations

import pathlib

import numpy as np
import pandas as pd

from biplab.analysis.queries import in_runs
from biplab.record.schema import sql_text

REPS = 2000  # bootstrap resamples (Agarwal et al. used 2,000 for their figures' intervals)
LEVEL = 0.95
SEED = 0  # the bootstrap's own seed: the report and the view give the same numbers every time
CHUNK = 4_000_000  # values drawn at once (32 MB): 1,000 seeds x 200 episodes x 2,000 resamples go in blocks
ORDER = {"phase": ("learn", "execute"), "joint": ("hip", "knee", "ankle")}


def iqm(values, axis: int = -1):
    """The interquartile mean along ``axis``: sorted, int(n / 4) values cut from each end, the rest averaged."""
    x = np.sort(np.asarray(values, dtype=float), axis=axis)
    n = x.shape[axis]
    k = int(0.25 * n)
    return np.take(x, np.arange(k, n - k), axis=axis).mean(axis=axis)


def bootstrap_iqms(tasks: list, reps: int = REPS, seed: int = SEED) -> np.ndarray:
    """The stratified bootstrap distribution of the IQM: ``tasks`` holds one array per task (the runs' scores on
    it); each resample draws, for every task independently, as many runs as it has, with replacement, and takes
    the IQM of everything drawn. Returns the ``reps`` IQMs."""
    rng = np.random.default_rng(seed)
    tasks = [np.asarray(t, dtype=float) for t in tasks if len(t)]
    total = sum(t.size for t in tasks)
    out = []
    for start in range(0, reps, max(1, CHUNK // total)):  # a bounded block of resamples at a time
        n = min(reps, start + max(1, CHUNK // total)) - start
        drawn = [t[rng.integers(0, t.size, size=(n, t.size))] for t in tasks]
        out.append(iqm(np.concatenate(drawn, axis=1), axis=1))
    return np.concatenate(out)


def interval(tasks: list, reps: int = REPS, level: float = LEVEL, seed: int = SEED) -> tuple[float, float]:
    """The percentile interval of ``bootstrap_iqms`` at ``level`` (0.95: its 2.5th and 97.5th percentiles)."""
    dist = bootstrap_iqms(tasks, reps, seed)
    tail = 100 * (1 - level) / 2
    lo, hi = np.percentile(dist, [tail, 100 - tail])
    return float(lo), float(hi)


def _complete(runs):
    return runs[runs["status"] == "complete"]


def _episodes(con, runs) -> pd.DataFrame:
    df = con.sql(f"SELECT run_id, n_strides, joint, phase, leg, stride, episode, iterations FROM episode_index "
                 f"WHERE {in_runs(runs)}").fetchdf()
    df["algorithm"] = df["run_id"].map(dict(zip(runs["run_id"], runs["group"])))
    df["seed"] = df["run_id"].map(dict(zip(runs["run_id"], runs["seed"])))
    return df


def _sort(df: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    rank = {k: df[k].map({v: i for i, v in enumerate(ORDER[k])}) if k in ORDER else df[k] for k in keys}
    return df.assign(**{f"_{k}": v for k, v in rank.items()}).sort_values([f"_{k}" for k in keys]).drop(
        columns=[f"_{k}" for k in keys]).reset_index(drop=True)


def seed_summary(con, runs, reps: int = REPS) -> pd.DataFrame:
    """Per algorithm, stride count, joint and phase: seeds (complete runs), episodes, the IQM of iterations over
    seeds and episodes with its 95 % stratified bootstrap interval (iqm_lo, iqm_hi), and the plain mean and
    median beside it."""
    eps = _episodes(con, _complete(runs))
    rows = []
    for (algorithm, n, joint, phase), d in eps.groupby(["algorithm", "n_strides", "joint", "phase"]):
        tasks = [g["iterations"].to_numpy() for _, g in d.groupby("episode")]
        lo, hi = interval(tasks, reps)
        rows.append(dict(algorithm=algorithm, n_strides=int(n), joint=joint, phase=phase,
                         seeds=int(d["run_id"].nunique()), episodes=len(d),
                         iqm_iterations=float(iqm(d["iterations"].to_numpy())), iqm_lo=lo, iqm_hi=hi,
                         mean_iterations=float(d["iterations"].mean()),
                         median_iterations=float(d["iterations"].median())))
    cols = ["algorithm", "n_strides", "joint", "phase", "seeds", "episodes", "iqm_iterations", "iqm_lo", "iqm_hi",
            "mean_iterations", "median_iterations"]
    return _sort(pd.DataFrame(rows, columns=cols), ["algorithm", "n_strides", "joint", "phase"])


VIEW_DOC = ("per algorithm, stride count, joint and phase: the IQM of iterations over seeds (complete runs) with "
            "its 95 % stratified bootstrap interval (Agarwal et al. 2021), as python -m biplab.analysis report")


def register_view(con, runs) -> None:
    """Make ``seed_summary`` a TEMP view of the connection (computed here: SQL has no bootstrap)."""
    con.register("_biplab_seed_summary", seed_summary(con, runs))
    con.execute("CREATE OR REPLACE TEMP VIEW seed_summary AS SELECT * FROM _biplab_seed_summary")


# --- the paper's shape (issue 11, item 5), per run, counted over seeds --------------------------------------------
_CELLS_SQL = """
WITH e AS (SELECT run_id, n_strides, leg, joint, phase, stride, iterations FROM episodes WHERE run_id IN ({ids}))
SELECT run_id, n_strides, leg, joint,
       avg(iterations) FILTER (WHERE phase = 'learn' AND stride <= 5) AS learn_first5,
       avg(iterations) FILTER (WHERE phase = 'learn' AND stride > n_strides - 5) AS learn_last5,
       median(iterations) FILTER (WHERE phase = 'learn') AS learn_median,
       median(iterations) FILTER (WHERE phase = 'execute') AS execute_median
FROM e GROUP BY ALL"""
# A stride's simulated time: the end of its last episode minus the end of the stride before (the session's clock;
# it restarts after a fall, so a stride whose difference is negative is left out).
_SESSIONS_SQL = """
WITH ends AS (SELECT run_id, n_strides, phase, stride, max(sim_time_s) AS t_end FROM episodes
              WHERE run_id IN ({ids}) GROUP BY ALL),
     d AS (SELECT *, t_end - coalesce(lag(t_end) OVER (PARTITION BY run_id, n_strides
                                                       ORDER BY phase = 'execute', stride), 0.0) AS dt FROM ends),
     sim AS (SELECT run_id, n_strides, avg(dt) FILTER (WHERE phase = 'learn' AND dt > 0) AS learn_sim_per_stride,
                    avg(dt) FILTER (WHERE phase = 'execute' AND dt > 0) AS execute_sim_per_stride
             FROM d GROUP BY ALL),
     g AS (SELECT run_id, n_strides, sum(fell::INT) FILTER (WHERE phase = 'execute') AS execute_falls,
                  avg(zmp_inside_ratio) FILTER (WHERE phase = 'learn') AS learn_zmp,
                  avg(zmp_inside_ratio) FILTER (WHERE phase = 'execute') AS execute_zmp
           FROM gait WHERE run_id IN ({ids}) GROUP BY ALL)
SELECT * FROM sim LEFT JOIN g USING (run_id, n_strides)"""

CHECKS = {  # name -> (what it counts, what a seed must reach to meet it: 'all' or a fraction of the cells)
    "learning_falls": ("cells (stride count x leg x joint) whose learning mean over the first five strides is above "
                       "the last five's", 22 / 24),
    "execution_median": ("cells whose execution median is at most half the learning median", 1.0),
    "no_execution_falls": ("sessions without a fall in execution", 1.0),
    "execution_faster": ("sessions whose execution takes less simulated time per stride than learning", 1.0),
    "execution_zmp": ("sessions whose execution ZMP-inside ratio is at least learning's", 1.0),
}


def shape_checks(con, runs) -> pd.DataFrame:
    """Per complete run: algorithm, seed, and for every check of CHECKS how many of its cells or sessions pass
    (``<check>``) out of how many (``<check>_of``)."""
    runs = _complete(runs)
    cols = ["algorithm", "run_id", "seed"] + [c for k in CHECKS for c in (k, f"{k}_of")]
    if runs.empty:
        return pd.DataFrame(columns=cols)
    ids = ", ".join(map(sql_text, runs["run_id"]))
    cells = con.sql(_CELLS_SQL.format(ids=ids)).fetchdf()
    sessions = con.sql(_SESSIONS_SQL.format(ids=ids)).fetchdf()
    cells["learning_falls"] = cells["learn_first5"] > cells["learn_last5"]
    cells["execution_median"] = cells["execute_median"] <= 0.5 * cells["learn_median"]
    sessions["no_execution_falls"] = sessions["execute_falls"].fillna(0) == 0
    sessions["execution_faster"] = sessions["execute_sim_per_stride"] < sessions["learn_sim_per_stride"]
    sessions["execution_zmp"] = sessions["execute_zmp"] >= sessions["learn_zmp"]
    rows = []
    for r in runs.itertuples():
        c, s = cells[cells["run_id"] == r.run_id], sessions[sessions["run_id"] == r.run_id]
        row = dict(algorithm=r.group, run_id=r.run_id, seed=int(r.seed))
        for name in CHECKS:
            part = c if name in ("learning_falls", "execution_median") else s
            row[name], row[f"{name}_of"] = int(part[name].fillna(False).astype(bool).sum()), len(part)
        rows.append(row)
    return pd.DataFrame(rows, columns=cols).sort_values(["algorithm", "seed"]).reset_index(drop=True)


def checks_over_seeds(checks: pd.DataFrame) -> pd.DataFrame:
    """Per algorithm and check: seeds, how many meet it (at least its share of cells or sessions), and the range
    of passing cells or sessions per seed."""
    rows = []
    for algorithm, d in checks.groupby("algorithm", sort=True):
        for name, (_, share) in CHECKS.items():
            meets = (d[name] >= np.ceil(share * d[f"{name}_of"] - 1e-9)) & (d[f"{name}_of"] > 0)
            rows.append(dict(algorithm=algorithm, check=name, seeds=len(d), seeds_meeting=int(meets.sum()),
                             min_passing=int(d[name].min()), max_passing=int(d[name].max()),
                             of=int(d[f"{name}_of"].max())))
    return pd.DataFrame(rows, columns=["algorithm", "check", "seeds", "seeds_meeting", "min_passing", "max_passing",
                                       "of"])


# --- figures ------------------------------------------------------------------------------------------------------
def episode_bands(con, runs, reps: int = REPS) -> pd.DataFrame:
    """Per algorithm, stride count, joint, phase and episode place: seeds, the IQM of iterations over seeds and its
    95 % bootstrap interval over seeds (one task: the episode place)."""
    eps = _episodes(con, _complete(runs))
    rows = []
    for (algorithm, n, joint, phase), d in eps.groupby(["algorithm", "n_strides", "joint", "phase"]):
        wide = d.pivot_table(index="seed", columns="episode", values="iterations", aggfunc="first")
        wide = wide.dropna(axis=1)  # episode places every seed has
        s = wide.to_numpy(dtype=float)  # seeds x episodes
        rng = np.random.default_rng(SEED)
        block = max(1, CHUNK // s.size)
        dist = np.concatenate([iqm(s[rng.integers(0, s.shape[0], size=(min(block, reps - k), s.shape[0]))], axis=1)
                               for k in range(0, reps, block)])  # reps x episodes: the IQM over drawn seeds
        lo, hi = np.percentile(dist, [2.5, 97.5], axis=0)
        rows.append(pd.DataFrame(dict(algorithm=algorithm, n_strides=int(n), joint=joint, phase=phase,
                                      episode=wide.columns.astype(int), seeds=s.shape[0], iqm=iqm(s, axis=0),
                                      lo=lo, hi=hi)))
    if not rows:
        return pd.DataFrame(columns=["algorithm", "n_strides", "joint", "phase", "episode", "seeds", "iqm", "lo",
                                     "hi"])
    return pd.concat(rows, ignore_index=True)


FIGURE_STEMS = {"episodes": "seeds_iterations_{joint}", "strides": "seeds_iqm_by_strides"}


def plot_episodes(bands: pd.DataFrame, joint: str):
    """Iterations per episode of one joint, a panel per stride count: the IQM over seeds (line) and its 95 %
    bootstrap interval (band), learning and execution per algorithm."""
    from matplotlib.figure import Figure

    d = bands[bands["joint"] == joint]
    panels = sorted(d["n_strides"].unique())
    cols = min(2, max(1, len(panels)))
    rows = max(1, (len(panels) + cols - 1) // cols)
    fig = Figure(figsize=(6.0 * cols, 3.4 * rows + 0.6), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    several = d["algorithm"].nunique() > 1
    for ax, n in zip(axes, panels):
        p = d[d["n_strides"] == n]
        for (algorithm, phase), q in _sort(p, ["algorithm", "phase", "episode"]).groupby(["algorithm", "phase"],
                                                                                          sort=False):
            label = phase + (f" · {algorithm}" if several else "")
            (ln,) = ax.plot(q["episode"], q["iqm"], lw=1.2, label=label)
            ax.fill_between(q["episode"], q["lo"], q["hi"], color=ln.get_color(), alpha=0.25, lw=0, label="_band")
        ax.set_title(f"{n} strides", fontsize=10)
        ax.set_xlabel("episode of the joint in the session (2 per stride)")
        ax.set_ylabel("iterations per episode")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    seeds = int(d["seeds"].max()) if len(d) else 0
    fig.suptitle(f"{joint}: iterations per episode, IQM over {seeds} seeds with 95 % bootstrap band", fontsize=11)
    return fig


def plot_strides(summary: pd.DataFrame):
    """The IQM of iterations per stride count, a panel per joint, with its 95 % stratified bootstrap interval."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(15.0, 3.8), layout="constrained")
    axes = fig.subplots(1, 3).ravel()
    several = summary["algorithm"].nunique() > 1
    for ax, joint in zip(axes, ORDER["joint"]):
        d = summary[summary["joint"] == joint]
        for (algorithm, phase), q in _sort(d, ["algorithm", "phase", "n_strides"]).groupby(["algorithm", "phase"],
                                                                                          sort=False):
            label = phase + (f" · {algorithm}" if several else "")
            (ln,) = ax.plot(q["n_strides"], q["iqm_iterations"], marker="o", lw=1.2, label=label)
            ax.fill_between(q["n_strides"], q["iqm_lo"], q["iqm_hi"], color=ln.get_color(), alpha=0.25, lw=0,
                            label="_band")
            ax.errorbar(q["n_strides"], q["iqm_iterations"], yerr=[q["iqm_iterations"] - q["iqm_lo"],
                        q["iqm_hi"] - q["iqm_iterations"]], fmt="none", ecolor=ln.get_color(), capsize=3, lw=1,
                        label="_interval")  # visible with one stride count too
        if len(d):
            ax.set_xticks(sorted(d["n_strides"].unique()))
        ax.set_title(joint, fontsize=10)
        ax.set_xlabel("strides in the session")
        ax.set_ylabel("IQM of iterations (ticks)")
        ax.grid(alpha=0.3)
        if len(d):
            ax.legend(fontsize=8)
    seeds = int(summary["seeds"].max()) if len(summary) else 0
    fig.suptitle(f"Iterations per joint episode: IQM over {seeds} seeds and the session's episodes, 95 % "
                 "stratified bootstrap interval", fontsize=11)
    return fig


def write_figures(con, runs, out: pathlib.Path, summary: pd.DataFrame | None = None,
                  formats=("png", "svg"), dpi: int = 100) -> list[pathlib.Path]:
    """Write the across-seed figures (seeds_iterations_<joint>, seeds_iqm_by_strides); returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    summary = seed_summary(con, runs) if summary is None else summary
    bands = episode_bands(con, runs)
    figs = [(FIGURE_STEMS["episodes"].format(joint=j), plot_episodes(bands, j)) for j in ORDER["joint"]]
    figs.append((FIGURE_STEMS["strides"], plot_strides(summary)))
    paths = []
    for stem, fig in figs:
        for fmt in formats:
            p = out / f"{stem}.{fmt}"
            fig.savefig(p, dpi=dpi)
            paths.append(p)
    return paths


# --- the report's section -------------------------------------------------------------------------------------------
def markdown(summary: pd.DataFrame, checks: pd.DataFrame) -> str:
    """The report's "Across seeds" section: the IQM table and the shape checks counted over seeds."""
    over = checks_over_seeds(checks)
    lines = ["## Across seeds", "",
             "Iterations per joint episode over the complete runs of each algorithm: the interquartile mean (IQM) "
             "over seeds and the session's episodes, with its 95 % stratified bootstrap interval (Agarwal et al., "
             f"NeurIPS 2021; {REPS} resamples of the seeds within each episode place). The same numbers: "
             "`python -m biplab.analysis sql --db DB \"SELECT * FROM seed_summary\"`. Figures: "
             "`seeds_iterations_<joint>` (per episode) and `seeds_iqm_by_strides`.", "",
             "| algorithm | strides | joint | phase | seeds | IQM | 95 % interval | mean | median |",
             "| --- | ---: | --- | --- | ---: | ---: | --- | ---: | ---: |"]
    for r in summary.itertuples():
        lines.append(f"| {r.algorithm} | {r.n_strides} | {r.joint} | {r.phase} | {r.seeds} | "
                     f"{r.iqm_iterations:.2f} | {r.iqm_lo:.2f}-{r.iqm_hi:.2f} | {r.mean_iterations:.2f} | "
                     f"{r.median_iterations:g} |")
    lines += ["", "### The paper's shape, counted over seeds", "",
              "A seed meets a check when at least the share given passes of its cells (stride count x leg x joint) "
              "or sessions.", "", "| algorithm | check | what passes | share needed | seeds meeting it | passing "
              "per seed |", "| --- | --- | --- | ---: | ---: | --- |"]
    for r in over.itertuples():
        what, share = CHECKS[r.check]
        lines.append(f"| {r.algorithm} | {r.check} | {what} | {int(np.ceil(share * r.of - 1e-9))} of {r.of} | "
                     f"{r.seeds_meeting} of {r.seeds} | {r.min_passing}-{r.max_passing} of {r.of} |")
    lines += ["", "Per seed:", "", "| algorithm | seed | run | " + " | ".join(CHECKS) + " |",
              "| --- | ---: | --- |" + " ---: |" * len(CHECKS)]
    for r in checks.itertuples():
        cells = " | ".join(f"{getattr(r, k)}/{getattr(r, k + '_of')}" for k in CHECKS)
        lines.append(f"| {r.algorithm} | {r.seed} | {r.run_id} | {cells} |")
    return "\n".join(lines) + "\n"


def report_section(con, runs, out: pathlib.Path) -> tuple[str, list[pathlib.Path]]:
    """Write the across-seed figures into ``out`` and return (the Markdown section, the figure paths); an empty
    section when no algorithm has two complete runs of distinct seeds."""
    done = _complete(runs)
    if done.empty or done.groupby("group")["seed"].nunique().max() < 2:
        return "", []
    summary = seed_summary(con, runs)
    paths = write_figures(con, runs, out, summary)
    return markdown(summary, shape_checks(con, runs)), paths

