"""The forgetting study's outputs: its figures (iterations per stride with bands, before and after the change;
recovery per algorithm) and ``study.md``, from ``biplab.study.forgetting``'s cells and per-run table."""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pandas as pd

from biplab.analysis.seeds import interval, iqm
from biplab.study import forgetting

FORMATS = ("png", "svg")


def _bands(table: pd.DataFrame, reps: int) -> pd.DataFrame:
    """Per change, algorithm and stride: the IQM of the seeds' scores and its 95 % bootstrap interval over seeds."""
    rows = []
    for (change, algorithm), d in table.groupby(["change", "algorithm"]):
        s = np.stack(d["scores"].to_numpy())  # seeds x strides
        for k in range(s.shape[1]):
            v = s[:, k][np.isfinite(s[:, k])]
            if v.size:
                lo, hi = interval([v], reps)
                rows.append(dict(change=change, algorithm=algorithm, stride=k + 1, iqm=float(iqm(v)), lo=lo, hi=hi))
    return pd.DataFrame(rows)


def plot_iterations(bands: pd.DataFrame, table: pd.DataFrame, change: str):
    """Iterations per episode over a session, one line per algorithm (IQM over seeds, 95 % band), the change dashed."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 4.2), layout="constrained")
    ax = fig.subplots()
    d = bands[bands["change"] == change]
    for algorithm in forgetting.ordered(d["algorithm"], ()):
        q = d[d["algorithm"] == algorithm]
        (ln,) = ax.plot(q["stride"], q["iqm"], lw=1.3, label=algorithm)
        ax.fill_between(q["stride"], q["lo"], q["hi"], color=ln.get_color(), alpha=0.2, lw=0)
    at = int(table[table["change"] == change]["at"].iloc[0])
    ax.axvline(at - 0.5, color="black", ls="--", lw=1, label=f"{change} at stride {at}" if change != "none"
               else f"(no change; stride {at} marked)")
    seeds = int(table[table["change"] == change].groupby("algorithm").size().max())
    ax.set_title(f"{change}: iterations per episode (mean of a stride's six), IQM over {seeds} seeds, 95 % band",
                 fontsize=10)
    ax.set_xlabel("learning stride")
    ax.set_ylabel("iterations per episode")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncols=2)
    return fig


def plot_recovery(cells: list[dict]):
    """Recovery episodes per algorithm, grouped by change: the IQM over seeds with its 95 % interval."""
    from matplotlib.figure import Figure

    changes = forgetting.ordered([c["change"] for c in cells], forgetting.CHANGE_ORDER)
    algorithms = forgetting.ordered([c["algorithm"] for c in cells], ())
    fig = Figure(figsize=(8.0, 4.0), layout="constrained")
    ax = fig.subplots()
    width = 0.8 / max(1, len(algorithms))
    for i, algorithm in enumerate(algorithms):
        xs, ys, err = [], [], [[], []]
        for j, change in enumerate(changes):
            c = next((c for c in cells if c["change"] == change and c["algorithm"] == algorithm), None)
            if c is None:
                continue
            lo, hi = c["recovery_episodes_ci95"]
            xs.append(j + (i - (len(algorithms) - 1) / 2) * width)
            ys.append(c["recovery_episodes"])
            err[0].append(c["recovery_episodes"] - lo)
            err[1].append(hi - c["recovery_episodes"])
        ax.bar(xs, ys, width, yerr=err, capsize=2, label=algorithm)
    ax.set_xticks(range(len(changes)), changes)
    ax.set_ylabel("episodes of a joint until back within 10 %")
    ax.set_title("recovery after the change: IQM over seeds, 95 % bootstrap interval", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8, ncols=2)
    return fig


def write_figures(cells: list[dict], table: pd.DataFrame, out: pathlib.Path, reps: int = 2000) -> list[pathlib.Path]:
    """Write ``iterations_<change>`` and ``recovery`` (PNG and SVG) under ``out``; returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    bands = _bands(table, reps)
    figs = [(f"iterations_{change}", plot_iterations(bands, table, change))
            for change in forgetting.ordered(table["change"], forgetting.CHANGE_ORDER)]
    figs.append(("recovery", plot_recovery(cells)))
    paths = []
    for stem, fig in figs:
        for fmt in FORMATS:
            p = out / f"{stem}.{fmt}"
            fig.savefig(p, dpi=100)
            paths.append(p)
    return paths


def _num(x, digits=1) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def table_markdown(cells: list[dict]) -> list[str]:
    """The cells as a Markdown table."""
    lines = ["| change | algorithm | seeds | IQM iterations before | IQM iterations after [95 % CI] | recovery "
             "episodes [95 % CI] (not recovered) | falls after (before) | P(better than q_learning) [95 % CI] |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for c in cells:
        ci, rci = c["ci95"] or [None, None], c["recovery_episodes_ci95"]
        lines.append(f"| {c['change']} | {c['algorithm']} | {c['seeds']} | {_num(c['iqm_iterations_before'], 2)} | "
                     f"{_num(c['iqm_iterations_after'], 2)} [{_num(ci[0], 2)}, {_num(ci[1], 2)}] | "
                     f"{_num(c['recovery_episodes'])} [{_num(rci[0])}, {_num(rci[1])}] ({c['not_recovered']}) | "
                     f"{c['falls']} ({c['falls_before']}) | "
                     f"{_pi_text(c)} |")
    return lines


def verdicts(cells: list[dict]) -> list[str]:
    """Which algorithm recovers fastest from each change, and whether the paper's forgetting beats q_learning."""
    lines = []
    for change, best in forgetting.fastest(cells).items():
        names = " and ".join(f"**{c['algorithm']}**" for c in best)
        cis = "; ".join(f"{c['algorithm']} {_num(c['recovery_episodes_ci95'][0])}-"
                        f"{_num(c['recovery_episodes_ci95'][1])}" for c in best)
        lines.append(f"- {change}: fastest back {'are' if len(best) > 1 else 'is'} {names} "
                     f"({_num(best[0]['recovery_episodes'])} episodes, 95 % CI {cis}; intervals that overlap "
                     f"another algorithm's do not separate them).")
    for c in cells:
        if c["algorithm"] in ("paper_decay", "paper_threshold") and c["probability_of_improvement_over_q_learning"] \
                is not None:
            p, (lo, hi) = c["probability_of_improvement_over_q_learning"], c["probability_of_improvement_ci95"]
            word = "beats" if lo > 0.5 else ("is beaten by" if hi < 0.5 else "is not shown to differ from")
            lines.append(f"- {c['change']}: {c['algorithm']} {word} q_learning after the change (P(fewer "
                         f"iterations) = {p:.2f}, 95 % CI {lo:.2f}-{hi:.2f}; IQM iterations after "
                         f"{_num(c['iqm_iterations_after'], 2)} against {_num(_baseline(cells, c['change']), 2)}).")
    return lines


def _pi_text(c: dict) -> str:
    p, ci = c["probability_of_improvement_over_q_learning"], c["probability_of_improvement_ci95"]
    return "n/a" if p is None else f"{p:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]"


def _baseline(cells, change):
    return next((c["iqm_iterations_after"] for c in cells if c["change"] == change
                 and c["algorithm"] == forgetting.BASELINE), None)


def study_markdown(cells: list[dict], figures: list[pathlib.Path], run: dict) -> str:
    """``study.md``: how the study ran (``run``: command, wall_s, load, runs, db), its table, its verdicts and
    how to trace a number to its episodes."""
    n = max((c["strides_after"] + c["change_stride"] - 1 for c in cells), default=0)
    at = cells[0]["change_stride"] if cells else 0
    lines = ["# Does forgetting help when the world changes?", "",
             f"`{run['command']}`: {run['runs']} runs into `{run['db']}` in {run['wall_s']:.0f} s "
             f"(load average {run['load']}).", "",
             f"Each run is one session of {n} learning strides from fresh Q tables, no execution phase; the change "
             f"of the world is made at the start of stride {at} (`weak_servo`: one leg's hip and knee pitch servos "
             "lose a share of their gain and torque; `new_goals`: the pattern generator's steps are scaled, so "
             "every joint's goals move; `none`: nothing changes, the same stride is marked). The biped walks to the "
             "targets' true positions (ground-truth navigation: no vision, so nothing is rendered) and the runs "
             "record DuckDB only (no Rerun recordings).", "",
             "Scores: a stride's mean iterations per joint episode (its six: both legs' hip, knee and ankle; lower "
             "is better), strides with a fall left out and counted as falls. IQM: interquartile mean over seeds and "
             "the strides after the change, 95 % stratified bootstrap interval (Agarwal et al. 2021). Recovery: "
             f"episodes of a joint (two a stride) until the rolling mean over {forgetting.WINDOW_STRIDES} strides "
             f"is back within 10 % of the mean of the {forgetting.LEVEL_STRIDES} strides before the change (at most "
             "1.1 x it; a seed that "
             "never gets back counts the rest of its run, and is counted as not recovered). P(better than "
             "q_learning): the probability of improvement, P(X < Y) of a seed's mean iterations after the change "
             "over the two algorithms' seeds (Mann-Whitney U / nm), per joint, averaged over the joints; 0.5 is "
             "no difference, above 0.5 the algorithm needs fewer iterations than q_learning.", ""]
    lines += table_markdown(cells) + ["", *verdicts(cells), ""]
    lines += ["Figures: " + ", ".join(f"[{p.name}]({p.name})" for p in figures if p.suffix == ".png"), "",
              "Every number comes from the runs in the database: a cell's `run_ids` (in `--json`) are the runs, "
              "e.g. `python -m biplab.analysis sql --db DB \"SELECT stride, joint, leg, iterations, fell FROM "
              "episodes WHERE run_id = 'q_learning-weak_servo-s0' ORDER BY ALL\"`, and `events` holds each "
              "change's stride, step and parameters.", ""]
    return "\n".join(lines)
