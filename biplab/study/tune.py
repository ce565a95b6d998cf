"""``python -m biplab.study.tune``: the same small tuning budget for every algorithm, on seeds the study never reports.

    python -m biplab.study.tune [--algorithms NAME ...] [--seeds 9000-9002] [--strides 25] [--vision] [--jobs N]
                                [--set KEY=VALUE ...] --out DIR [--json]

Every algorithm gets three values of one hyper-parameter (``GRID``); each value is one sweep
(``python -m biplab.sweep --no-rerun``, ground-truth navigation unless ``--vision``) over the tuning seeds into
``DIR/<algorithm>/<key>=<value>/``. The score of a value is the interquartile mean of the learning iterations of
the last five learning strides (every joint episode of strides n-4..n of the session, all seeds pooled; lower is
better), with its 95 % stratified bootstrap interval (strata: leg and joint); falls are counted beside it (a fall
cuts its episode short). The chosen value is the one of the lowest score. ``--set`` passes further config fields to
every sweep (the world the tuning runs in, say; the tuned key itself is the grid's). The table goes to stdout and
``DIR/tune.md``; with ``--json`` the last line is one JSON object: ``metric``, ``seeds``, ``strides``, ``sets``,
``rows`` (algorithm, key, value, score, ci95, episodes, falls, wall_s) and ``chosen`` ({algorithm: {key: value}}).
Run again, each sweep skips its complete runs.
"""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys
import time

from biplab import cli

# algorithm -> (the hyper-parameter tuned, its three values); the ExperimentConfig default is among them.
GRID: dict[str, tuple[str, tuple]] = {
    "paper_threshold": ("learning_rate", (0.2, 0.5, 0.8)),
    "paper_decay": ("learning_rate", (0.2, 0.5, 0.8)),
    "q_learning": ("learning_rate", (0.2, 0.5, 0.8)),
    "q_decay": ("q_decay_rate", (0.001, 0.01, 0.1)),
    "dyna_q_plus": ("kappa", (0.001, 0.01, 0.1)),
    "ruql": ("learning_rate", (0.2, 0.5, 0.8)),
    "restart_oracle": ("learning_rate", (0.2, 0.5, 0.8)),
}
TUNING_SEEDS = "9000-9002"  # the study reports seeds from 0: these are never among them
LAST_STRIDES = 5
METRIC = (f"IQM of learning iterations per joint episode over the last {LAST_STRIDES} learning strides, "
          f"all seeds pooled (lower is better)")


def _parser() -> cli.ArgumentParser:
    p = cli.ArgumentParser(prog="python -m biplab.study.tune", description=__doc__.splitlines()[0])
    p.add_argument("--algorithms", nargs="+", default=list(GRID), metavar="NAME",
                   help=f"algorithms to tune (default: all: {', '.join(GRID)})")
    p.add_argument("--seeds", nargs="+", default=[TUNING_SEEDS], metavar="SEEDS",
                   help=f"tuning seeds (default {TUNING_SEEDS}; the study's are 0 and up)")
    p.add_argument("--strides", type=cli.positive_int, default=25, help="strides of the one session (default 25)")
    p.add_argument("--vision", action="store_true", help="walk to the object the camera locates (default: truth)")
    p.add_argument("--jobs", type=cli.positive_int, default=None, metavar="N", help="runs at once (the sweep's)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="one more config field for every sweep (as the sweep's --set); repeatable")
    p.add_argument("--out", required=True, metavar="DIR", help="the tuning's directory")
    p.add_argument("--json", action="store_true", help="end with one JSON object")
    return p


def point_dir(out: pathlib.Path, algorithm: str, key: str, value) -> pathlib.Path:
    """The sweep directory of one grid point."""
    return out / algorithm / f"{key}={value}"


def run_point(out: pathlib.Path, algorithm: str, key: str, value, seeds: list[str], strides: int, vision: bool,
              jobs: int | None, sets: tuple[str, ...] = ()) -> float:
    """One grid point's sweep (a ``python -m biplab.sweep`` process); returns its wall time; RuntimeError when it
    fails."""
    argv = [sys.executable, "-m", "biplab.sweep", "--seeds", *seeds, "--algorithms", algorithm, "--strides",
            str(strides), "--set", f"{key}={value}", "--no-rerun", "--out", str(point_dir(out, algorithm, key, value))]
    for item in sets:
        argv += ["--set", item]
    argv += [] if vision else ["--no-vision"]
    argv += [] if jobs is None else ["--jobs", str(jobs)]
    t0 = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"the sweep of {algorithm} {key}={value} failed (exit {done.returncode}): {last}")
    return time.perf_counter() - t0


def score(db: pathlib.Path, strides: int) -> dict:
    """The grid point's score from its database: IQM, stratified 95 % interval, episodes and falls counted."""
    from biplab.analysis.seeds import interval, iqm
    from biplab.record import connect_readonly

    con = connect_readonly(db)
    try:
        rows = con.execute("SELECT e.leg, e.joint, e.iterations, e.fell FROM episodes e JOIN runs r USING (run_id) "
                           "WHERE r.status = 'complete' AND e.phase = 'learn' AND e.n_strides = ? AND e.stride > ?",
                           [strides, strides - LAST_STRIDES]).fetchall()
        falls = con.execute("SELECT count(*) FROM episodes WHERE fell").fetchall()[0][0]
    finally:
        con.close()
    if not rows:
        raise RuntimeError(f"{db} holds no complete learning episode of the last {LAST_STRIDES} strides")
    strata: dict = {}
    for leg, joint, iterations, _ in rows:
        strata.setdefault((leg, joint), []).append(iterations)
    lo, hi = interval(list(strata.values()))
    return dict(score=float(iqm([r[2] for r in rows])), ci95=[lo, hi], episodes=len(rows), falls=int(falls))


def table(rows: list[dict], chosen: dict) -> str:
    """The tuning table as markdown (the chosen value of each algorithm in bold)."""
    lines = ["| algorithm | hyper-parameter | value | IQM iterations | 95 % interval | episodes | falls |",
             "| --- | --- | ---: | ---: | --- | ---: | ---: |"]
    for r in rows:
        mark = "**" if chosen[r["algorithm"]][r["key"]] == r["value"] else ""
        lines.append(f"| {r['algorithm']} | {r['key']} | {mark}{r['value']}{mark} | {r['score']:.2f} | "
                     f"{r['ci95'][0]:.2f}-{r['ci95'][1]:.2f} | {r['episodes']} | {r['falls']} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point: 0, 2 for usage and input errors, 1 when a sweep failed."""
    parser = _parser()
    args = parser.parse_args(argv)
    from biplab.sweep.plan import make_plan, parse_seeds, parse_set

    unknown = [a for a in args.algorithms if a not in GRID]
    if unknown:
        parser.error(f"--algorithms: unknown {unknown[0]!r}; known: {', '.join(GRID)}")
    try:
        parse_seeds(args.seeds)
        tuned = {GRID[a][0] for a in args.algorithms} & set(parse_set(args.set))
        if tuned:
            raise ValueError(f"--set {sorted(tuned)[0]}: that is a tuned hyper-parameter (the grid sets it)")
        make_plan(parse_seeds(args.seeds), args.algorithms, [args.strides], None, parse_set(args.set))
    except ValueError as exc:
        parser.error(str(exc).strip().splitlines()[0])
    out = pathlib.Path(args.out)
    rows: list[dict] = []
    for algorithm in args.algorithms:
        key, values = GRID[algorithm]
        for value in values:
            try:
                wall = run_point(out, algorithm, key, value, args.seeds, args.strides, args.vision, args.jobs,
                                 tuple(args.set))
                found = score(point_dir(out, algorithm, key, value) / "biplab.duckdb", args.strides)
            except RuntimeError as exc:
                print(f"{parser.prog}: {exc}; the same command goes on from the complete runs", file=sys.stderr)
                return 1
            rows.append(dict(algorithm=algorithm, key=key, value=value, wall_s=round(wall, 1), **found))
            print(f"  {algorithm} {key}={value}: {found['score']:.2f} ({wall:.0f} s)", file=sys.stderr, flush=True)
    chosen = {}
    for algorithm in args.algorithms:
        best = min((r for r in rows if r["algorithm"] == algorithm), key=lambda r: r["score"])
        chosen[algorithm] = {best["key"]: best["value"]}
    where = f"; --set {' '.join(args.set)}" if args.set else ""
    text = f"{METRIC}; seeds {' '.join(args.seeds)}, {args.strides} strides{where}.\n\n" + table(rows, chosen)
    (out / "tune.md").write_text(text)
    print(text)
    if args.json:
        print(json.dumps(dict(metric=METRIC, seeds=args.seeds, strides=args.strides, sets=args.set, rows=rows,
                              chosen=chosen)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
