"""The report: every figure, the three workbooks and a Markdown report comparing this run with the paper."""

from __future__ import annotations

import dataclasses
import math
import pathlib
import time

import pandas as pd

from biplab.analysis.figures import JOINTS, PHASES
from biplab.analysis.queries import in_runs

PAPER = {"learn": (51, 21), "execute": (18, 2)}  # (max, min) iterations per joint, paper section 3


FIGURE_CHUNKS = 3  # the figures split into this many jobs, so the worker done with its workbooks draws some too


def _figure_chunk(kind: str):
    """The FIGURES keys of job ``figures:k/n`` (every n-th figure from the k-th: big and small ones mixed)."""
    from biplab.analysis.figures import FIGURES

    k, n = (int(x) for x in kind.split(":")[1].split("/"))
    return list(FIGURES)[k::n]


def _job(kind: str, db: str, run_ids: list, out: str, opts: dict) -> tuple[str, float]:
    """One unit of work in its own read-only connection (run in a worker process); returns (kind, seconds).
    kind is "figures", "figures:k/n" (a share of them) or a workbook's file name; opts holds the commands'
    options (``all_q_rows``, ``layout``, ``time``)."""
    from biplab.analysis import excel, figures
    from biplab.analysis.queries import open_db, runs_frame

    t0 = time.perf_counter()
    con = open_db(db)
    try:
        runs = runs_frame(con, run_ids)
        path = pathlib.Path(out)
        if kind.startswith("figures"):
            figures.write_figures(con, runs, path, keys=_figure_chunk(kind) if ":" in kind else None,
                                  time=opts.get("time", "sim"))
        elif kind == "final_results.xlsx":
            excel.write_final(con, runs, path / kind, all_q_rows=opts.get("all_q_rows", False),
                              layout=opts.get("layout", "tables"))
        else:
            excel.WORKBOOKS[kind](con, runs, path / kind)
    finally:
        con.close()
    return kind, time.perf_counter() - t0


def write_all(db, run_ids, out: pathlib.Path, parts=("figures", "intermediate_results.xlsx", "final_results.xlsx",
              "iterations_durations.xlsx"), opts: dict | None = None, workers: int = 2) -> dict[str, float]:
    """Write the figures and workbooks, in parallel worker processes (each opens the file read-only); returns
    seconds per part (for the figures, the sum over their jobs). Longest job first; the figures go in
    FIGURE_CHUNKS jobs that whichever worker is free picks up, so two workers finish together."""
    out.mkdir(parents=True, exist_ok=True)
    opts = dict(opts or {})
    order = sorted(parts, key=["final_results.xlsx", "figures", "intermediate_results.xlsx",
                               "iterations_durations.xlsx"].index)
    if workers <= 1:
        return dict(_job(k, str(db), list(run_ids), str(out), opts) for k in order)
    import concurrent.futures as cf
    import multiprocessing

    jobs = [j for k in order for j in ([f"figures:{i}/{FIGURE_CHUNKS}" for i in range(FIGURE_CHUNKS)]
                                      if k == "figures" else [k])]
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("fork")) as pool:
        futures = [pool.submit(_job, k, str(db), list(run_ids), str(out), opts) for k in jobs]
        seconds: dict[str, float] = {}
        for f in futures:
            kind, s = f.result()
            kind = kind.split(":")[0]
            seconds[kind] = seconds.get(kind, 0.0) + s
        return seconds


def comparison_frame(con, runs):
    """Per stride count, joint and phase: this run's max and min iterations beside the paper's (ordered by stride
    count, hip-knee-ankle, learning before execution)."""
    from biplab.analysis.figures import _where

    df = con.sql(f"SELECT n_strides, joint, phase, max(iterations) AS max_it, min(iterations) AS min_it, "
                 f"median(iterations) AS median_it, count(*) AS episodes, sum(sim_duration_s) AS sim_s, "
                 f"sum(duration_s) AS wall_s FROM episode_index WHERE {_where(runs, PHASES, JOINTS)} "
                 "GROUP BY ALL").fetchdf()
    df["paper_max"] = df["phase"].map(lambda p: PAPER[p][0])
    df["paper_min"] = df["phase"].map(lambda p: PAPER[p][1])
    df["_j"] = df["joint"].map({j: i for i, j in enumerate(JOINTS)})
    df["_p"] = df["phase"].map({p: i for i, p in enumerate(PHASES)})
    return df.sort_values(["n_strides", "_j", "_p"]).drop(columns=["_j", "_p"]).reset_index(drop=True)


def _config_value(runs_config: list[dict], name: str):
    values = {c.get(name) for c in runs_config}
    return values.pop() if len(values) == 1 else None


def _joint_step(runs_config: list[dict], joint: str, step):
    """A joint's largest action (deg): each run's own (its ``joint_action_deg`` for the joint, else its
    ``action_deg``) where the runs agree on it; ``step`` for runs from before ``action_deg``; None where they
    disagree."""
    values = {(c.get("joint_action_deg") or {}).get(joint, c.get("action_deg")) for c in runs_config}
    if len(values) != 1:
        return None
    value = values.pop()
    return step if value is None else value


def _iterations(n: int) -> str:
    return f"{n} iteration" + ("" if n == 1 else "s")


def departures(con, runs) -> dict[tuple[str, str], list[str]]:
    """Per (joint, phase): sentences, read from the episodes, on why this run's maximum or minimum iterations
    depart from the paper's (a cap that ends episodes, episodes cut by a fall, goals already reached or a few
    ticks away); empty where both lie within the paper's range and no cap bounds the curve."""
    import json

    from biplab.analysis.figures import FIGURES, _where, caps, episodes

    configs = [json.loads(c) for (c,) in con.execute(f"SELECT config FROM runs WHERE {in_runs(runs)}").fetchall()]
    # an action steps the joint's target by up to action_deg (runs before it existed: max_step_deg a tick)
    tol = _config_value(configs, "goal_tolerance_deg")
    step = _config_value(configs, "action_deg") or _config_value(configs, "max_step_deg")
    out: dict = {}
    eps = episodes(con, runs)
    for phase in PHASES:
        cap_rows = caps(eps, dataclasses.replace(FIGURES["18"], phases=(phase,)))
        for joint in JOINTS:
            where = _where(runs, (phase,), (joint,))
            (hi, lo, n) = con.execute(f"SELECT max(iterations), min(iterations), count(*) FROM episode_index "
                                      f"WHERE {where}").fetchall()[0]
            if n:
                said = _max_sentence(hi, PAPER[phase], [c for c in cap_rows if c["joint"] == joint])
                if lo < PAPER[phase][1]:
                    said += [_min_sentence(con, where, lo, PAPER[phase][1], tol, _joint_step(configs, joint, step))]
                out[(joint, phase)] = said
    return out


def _max_sentence(hi: int, paper: tuple[int, int], mine: list[dict]) -> list[str]:
    paper_max, paper_min = paper
    values = sorted({int(c["value"]) for c in mine})
    if mine and max(values) == hi:
        return [f"the maximum, {hi}, is a cap, not learning: {sum(c['episodes'] for c in mine)} episodes ended at "
                f"{'/'.join(map(str, values))} iterations neither at their goal nor by a fall ({mine[0]['reason']}), "
                f"against the paper's {paper_max}"]
    if hi > paper_max or hi < paper_min:
        return [f"the longest episode took {hi} iterations against the paper's {paper_max}"]
    return []


def _min_sentence(con, where: str, lo: int, paper_min: int, tol, step) -> str:
    quick = f"reached_goal AND iterations > 0 AND iterations < {paper_min}"
    (zero_fell, zero_goal, short, dist) = con.execute(
        "SELECT count(*) FILTER (WHERE iterations = 0 AND fell), "
        "count(*) FILTER (WHERE iterations = 0 AND NOT fell), "
        f"count(*) FILTER (WHERE {quick}), median(abs(goal_deg - start_deg)) FILTER (WHERE {quick}) "
        f"FROM episode_index WHERE {where}").fetchall()[0]
    parts = []
    if zero_fell:
        parts.append(f"{zero_fell} episode(s) of 0 iterations, cut by a fall before the joint's turn came (the episode "
                     "never opened)")
    if zero_goal:
        parts.append(f"{zero_goal} episode(s) of 0 iterations that began at their goal"
                     + (f" (within {tol:g} deg)" if tol is not None else ""))
    if short:
        fewest = max(1, math.ceil((dist - (tol or 0)) / step)) if step and dist is not None else None
        reach = f", reachable in {_iterations(fewest)} of up to {step:g} deg" if fewest else ""
        span = _iterations(1) if paper_min == 2 else f"1-{paper_min - 1} iterations"
        parts.append(f"{short} episode(s) that reached a goal a median {dist:.1f} deg away in {span}{reach} (the "
                     "paper's joints move 20-45 deg)")
    return f"the minimum, {lo}, is below the paper's {paper_min}: " + "; ".join(parts)


def falls_lines(con, runs) -> list[str]:
    """The strides that fell or that the lost rule reset (view ``falls``), each with the stride's first contact
    other than a foot on the floor: what touched, often seconds before the fall."""
    label = dict(zip(runs["run_id"], runs["label"]))
    df = con.sql(f"SELECT * FROM falls WHERE {in_runs(runs)}").fetchdf()
    if df.empty:
        return ["No stride fell, and the lost rule reset none."]
    out = ["View `falls`; `contact` is the stride's first contact other than a foot on the floor (NULL: none, or a "
           "file recorded before schema 5), at `contact_s` simulated seconds of the session's clock.", "",
           "| run | strides | phase | stride | fell | lost | contact | contact s |",
           "| --- | ---: | --- | ---: | --- | --- | --- | ---: |"]
    for r in df.itertuples():
        when = f"{r.contact_s:.2f}" if pd.notna(r.contact_s) else ""
        lost = ("yes" if r.lost else "no") if pd.notna(r.lost) else ""
        contact = r.contact if pd.notna(r.contact) else ""
        out.append(f"| {label[r.run_id]} | {r.n_strides} | {r.phase} | {r.stride} | {'yes' if r.fell else 'no'} | "
                   f"{lost} | {contact} | {when} |")
    return out


def markdown(con, runs, files: list[str]) -> str:
    """The Markdown report: runs, the side-by-side table with the paper, why the figures depart from the paper's,
    and the files written."""
    from biplab.analysis.figures import FIGURES

    cmp = comparison_frame(con, runs)
    ticks = sorted({t for (t,) in con.execute("SELECT tick_s FROM run_tick").fetchall() if t is not None})
    tick = " or ".join(f"{t * 1000:g} ms" for t in ticks) or "unknown (no steps)"
    lines = ["# biplab analysis report", "", "## Runs", "", "| label | run id | algorithm | seed | status | group |",
             "| --- | --- | --- | --- | --- | --- |"]
    lines += [f"| {r.label} | {r.run_id} | {r.algorithm} | {r.seed} | {r.status} | {r.group} |"
              for r in runs.itertuples()]
    lines += ["", "## Iterations per joint episode: the paper beside this run", "",
              "Paper, section 3: learning at most 51 and at least 21 iterations per joint; execution at most 18 "
              f"and at least 2. One iteration is, as in the paper, an action and the joint's move to its next stable "
              f"state, a few 10 ms control ticks (the median iteration: {tick} of simulated time, view `run_tick`; "
              "runs recorded before schema 4: one tick). Simulated seconds are the episodes' own.", "",
              "| strides | joint | phase | paper max | this max | paper min | this min | this median | episodes "
              "| sim s | wall s |", "| ---: | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in cmp.itertuples():
        lines.append(f"| {r.n_strides} | {r.joint} | {r.phase} | {r.paper_max} | {r.max_it} | {r.paper_min} | "
                     f"{r.min_it} | {r.median_it:g} | {r.episodes} | {r.sim_s:.2f} | {r.wall_s:.3f} |")
    why = departures(con, runs)
    word = {"learn": "learning", "execute": "execution"}
    lines += ["", "## Where this run departs from the paper, and why", "",
              "Read from the episodes (view `episode_index`; `python -m biplab.analysis sql` reproduces each count).",
              ""]
    lines += [f"- **{j} {word[p]}**: " + "; ".join(said) + "." for (j, p), said in why.items() if said]
    lines += ["", "## Falls and resets", ""] + falls_lines(con, runs)
    lines += ["", "## Figures", "",
              "Each figure has a panel per stride count on one y axis (from 0 for counts and times), each episode "
              "faint under a rolling mean, and its caps dashed. The time figures (12-17) show simulated time per "
              "episode (`--time wall`: the wall-clock time this machine took).", ""]
    for spec in FIGURES.values():
        away = [f"{j} {word[p]}" for p in spec.phases for j in spec.joints if why.get((j, p))]
        lines.append(f"- [{spec.stem}.png]({spec.stem}.png): {spec.title}. "
                     + (f"Departs from the paper (see above): {', '.join(away)}." if away and spec.metric in
                        ("iterations", "time") else "Within the paper's range." if spec.metric in
                        ("iterations", "time") else "No counterpart figure in the paper."))
    lines += ["", "## Files", ""] + [f"- [{f}]({f})" for f in files] + [""]
    return "\n".join(lines)
