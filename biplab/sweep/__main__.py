"""``python -m biplab.sweep``: one record run per seed and algorithm, merged into DIR/biplab.duckdb.

    python -m biplab.sweep --seeds 0-9 [--algorithms paper_decay q_learning ...] [--strides 25 50 75 100]
                           [--config FILE.toml] [--set KEY=VALUE ...] [--no-vision] [--engine local|ray]
                           [--address HOST:PORT] [--jobs N] [--no-rerun] --out DIR [--json]

Each run records into a shard of its own (DIR/shards/<run_id>/biplab.duckdb; the recording at
DIR/runs/<run_id>.rrd unless --no-rerun; its output in DIR/logs/<run_id>.log) and this process merges each
finished shard into DIR/biplab.duckdb, one transaction per run. Killed at any moment, the same command run again
skips the complete runs, resumes the interrupted ones and starts the rest. Bad input (an unknown algorithm or key,
a bad seed range, an --address nobody answers at, a DIR holding another sweep's database) is one line and exit 2,
before anything is written; a run that fails is reported (exit 1) and resumes at the next sweep.
"""

from __future__ import annotations

import json
import os
import pathlib
import sys
import time

from biplab import cli

DEFAULT_JOBS = max(1, min(os.cpu_count() or 1, 2))


def _parser() -> cli.ArgumentParser:
    p = cli.ArgumentParser(prog="python -m biplab.sweep", description=__doc__.splitlines()[0])
    p.add_argument("--seeds", nargs="+", required=True, metavar="SEEDS",
                   help="seeds: 0-9, 3, 0-4,10 (several allowed)")
    p.add_argument("--algorithms", nargs="+", default=None, metavar="NAME",
                   help="one run per algorithm and seed (default: the config's algorithm, paper_decay)")
    p.add_argument("--strides", type=cli.positive_int, nargs="+", default=None,
                   help="stride counts, one session each (default: 25 50 75 100)")
    p.add_argument("--config", default=None, metavar="FILE.toml", help="experiment config (TOML), as for record")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one config field (a TOML value: 0.8, false, [25, 50]); repeatable")
    p.add_argument("--no-vision", action="store_true", help="walk to the target's true position")
    p.add_argument("--engine", choices=("local", "ray"), default="local",
                   help="local: worker processes here (default); ray: Ray tasks")
    p.add_argument("--address", default=None, metavar="HOST:PORT",
                   help="a running Ray cluster's head (with --engine ray; default: a one-machine Ray started here)")
    p.add_argument("--jobs", type=cli.positive_int, default=None, metavar="N",
                   help=f"runs at once (default {DEFAULT_JOBS}; with --address: as many as the cluster takes)")
    p.add_argument("--no-rerun", action="store_true", help="DuckDB only: no Rerun recordings")
    p.add_argument("--out", required=True, metavar="DIR", help="the sweep's directory")
    p.add_argument("--json", action="store_true", help="end with one JSON object")
    return p


def open_db(plan, out: pathlib.Path):
    """The sweep's database, claimed for ``plan``; a bad, locked or foreign file raises RecordError/ValueError."""
    from biplab.sweep import merge

    return merge.SweepDB(out, plan.sweep_key)


def sweep(plan, db, engine, rerun: bool = True, log=sys.stderr) -> dict:
    """Run ``plan`` into the open sweep database ``db`` (``open_db``; closed here) on the started ``engine``
    (``engines.make_engine``; the caller closes it): every task not yet complete in the database, merged as it
    finishes. Returns the result dict (runs, complete, failed, failed_runs, skipped, wall_s, merge_s, engine, jobs,
    db)."""
    from biplab.record import RecordError
    from biplab.sweep.plan import toml_text

    t0 = time.perf_counter()
    out = db.out
    try:
        done_before = set(db.complete_runs())
        for task in plan.tasks:  # merged but not yet cleaned up when the last sweep stopped
            if task.run_id in done_before:
                db.drop_shard(task.run_id)
        todo = [t for t in plan.tasks if t.run_id not in done_before]
        n_jobs = engine.n_workers
        print(f"sweep {out}: {len(plan.tasks)} runs, {len(done_before & {t.run_id for t in plan.tasks})} complete "
              f"already, {len(todo)} to run on {engine.name}" + (f" ({n_jobs} at once)" if n_jobs else ""), file=log)
        failed: list[str] = []
        state = {"k": 0}

        def on_done(result: dict) -> None:
            state["k"] += 1
            run_id, merged = result["run_id"], ""
            if result["status"] == "complete":
                m0 = time.perf_counter()
                try:
                    db.merge(run_id)
                    db.drop_shard(run_id)
                    merged = f", merged in {time.perf_counter() - m0:.2f} s"
                except RecordError as exc:  # the shard stays: the next sweep merges it
                    failed.append(run_id)
                    merged = f", not merged: {exc}"
            else:
                failed.append(run_id)
                merged = f" (exit {result['returncode']}; see {result['log']})"
            how = {"fresh": f"run in {result['wall_s']:.1f} s", "resume": f"resumed, {result['wall_s']:.1f} s",
                   "none": "found complete in its shard"}.get(result["action"], result["action"])
            print(f"  [{state['k']}/{len(todo)}] {run_id}: {result['status']} ({how}){merged}", file=log, flush=True)

        # tasks side by side (or on a cluster's shared nodes) spend the least CPU a run can (run_task's shared):
        # --jobs 2 over --jobs 1 measured 0.98x with llvmpipe rendering on both cores in each task, 1.53x without
        work = [(str(out), t.run_id, toml_text(t.config), rerun, None, n_jobs != 1) for t in todo]
        if work:
            engine.run(work, on_done)
        complete = set(db.complete_runs())
        return dict(runs=[t.run_id for t in plan.tasks], complete=sum(t.run_id in complete for t in plan.tasks),
                    failed=len(failed), failed_runs=failed, skipped=len(plan.tasks) - len(todo),
                    wall_s=time.perf_counter() - t0, merge_s=db.merge_s, engine=engine.name, jobs=n_jobs,
                    db=str(db.path))
    finally:
        db.close()


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit code (2 for usage and input errors, 1 when a run failed)."""
    parser = _parser()
    args = parser.parse_args(argv)
    from biplab.record import RecordError
    from biplab.sweep import engines
    from biplab.sweep.plan import make_plan, parse_seeds, parse_set

    try:
        plan = make_plan(parse_seeds(args.seeds), args.algorithms, args.strides, args.config, parse_set(args.set),
                         vision=False if args.no_vision else None)
        engine = engines.make_engine(args.engine, args.jobs, args.address, DEFAULT_JOBS)  # Ray joined here
    except ValueError as exc:
        parser.error(str(exc).strip().splitlines()[0])
    out = pathlib.Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        engine.close()
        parser.error(f"--out {str(out)!r} cannot be created: {exc.strerror or exc}")
    try:
        db = open_db(plan, out)
    except (RecordError, ValueError) as exc:
        engine.close()
        parser.error(str(exc).strip().splitlines()[0])
    try:
        result = sweep(plan, db, engine, rerun=not args.no_rerun)
    except (RecordError, OSError, RuntimeError) as exc:  # a merge that failed, a full disk, Ray gone, ...
        first = cli.first_line(exc)
        print(f"{parser.prog}: failed ({type(exc).__name__}: {first}); the merged runs are kept, the same command "
              f"goes on", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"\ninterrupted: the merged runs are in {out / 'biplab.duckdb'}; the same command finishes the rest",
              file=sys.stderr)
        return 130
    finally:
        engine.close()
    print(f"{result['complete']}/{len(result['runs'])} runs complete in {result['wall_s']:.1f} s (merging "
          f"{result['merge_s']:.2f} s) -> {result['db']}" + (f"; failed: {', '.join(result['failed_runs'])}"
                                                            if result["failed"] else ""), file=sys.stderr)
    if args.json:
        print(json.dumps(result))
    return 1 if result["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
