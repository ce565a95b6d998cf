"""``python -m biplab.sweep.bench [--seeds 0-3] [--strides 25] [--no-vision] [--repeats 1] [--json]``: the sweep's
throughput with ``--jobs 2`` against ``--jobs 1``, and the merge's share of the wall time.

The same sweep (the seeds given, one algorithm, recordings on as a sweep makes them) runs with --jobs 1 and with
--jobs 2, side by side in this one command, each into a fresh directory (``--repeats 2`` runs 1, 2, 2, 1 so that a
drift in the machine's load weighs on both). Printed: runs per hour of each, their ratio (target >= 1.7 on two
cores), the seconds spent merging over the sweep's wall time (target <= 5 %), the CPU seconds a run takes with
each (its processes: --jobs 1 runs a record process and a session worker, --jobs 2 one process a run) and what
that allows: 2 x (a run's wall alone) / (a run's CPU seconds at --jobs 2) is the most --jobs 2 can gain on two idle
cores (measured on a loaded machine, the wall inflates and so does this figure).
"""

from __future__ import annotations

import io
import pathlib
import resource
import sys
import tempfile

from biplab import cli


def _children_cpu() -> float:
    """User + system CPU seconds of this process's ended children (and theirs, once waited for)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main(argv=None) -> int:
    p = cli.ArgumentParser(prog="python -m biplab.sweep.bench", description=__doc__.splitlines()[0])
    p.add_argument("--seeds", nargs="+", default=["0-3"], help="seeds of each sweep (default 0-3)")
    p.add_argument("--strides", type=cli.positive_int, nargs="+", default=[25], help="stride counts (default 25)")
    p.add_argument("--no-vision", action="store_true")
    p.add_argument("--no-rerun", action="store_true")
    p.add_argument("--repeats", type=cli.positive_int, default=1, help="pairs of sweeps, run 1 2 2 1 ...")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    from biplab.sweep.__main__ import open_db, sweep
    from biplab.sweep.engines import LocalEngine
    from biplab.sweep.plan import make_plan, parse_seeds

    try:
        plan = make_plan(parse_seeds(args.seeds), None, args.strides, None, {},
                         vision=False if args.no_vision else None)
    except ValueError as exc:
        p.error(str(exc))
    order = []
    for k in range(args.repeats):
        order += [1, 2] if k % 2 == 0 else [2, 1]
    totals = {1: [0.0, 0.0, 0], 2: [0.0, 0.0, 0]}  # jobs -> [wall s, merge s, runs]
    cpu = {1: 0.0, 2: 0.0}  # jobs -> CPU seconds of the runs' processes
    with tempfile.TemporaryDirectory(prefix="biplab-sweep-bench-") as tmp:
        for i, jobs in enumerate(order):
            out = pathlib.Path(tmp) / f"{i}-jobs{jobs}"
            out.mkdir()
            cpu0 = _children_cpu()
            print(f"sweep {i + 1}/{len(order)}: --jobs {jobs}, {len(plan.tasks)} runs", file=sys.stderr, flush=True)
            r = sweep(plan, open_db(plan, out), LocalEngine(jobs), rerun=not args.no_rerun, log=io.StringIO())
            if r["failed"]:
                print(f"{p.prog}: {r['failed']} run(s) failed: {r['failed_runs']}", file=sys.stderr)
                return 1
            totals[jobs][0] += r["wall_s"]
            totals[jobs][1] += r["merge_s"]
            totals[jobs][2] += r["complete"]
            cpu[jobs] += _children_cpu() - cpu0  # the record processes and their workers, once they have ended
    rate = {j: t[2] / t[0] * 3600 for j, t in totals.items()}
    share = {j: t[1] / t[0] for j, t in totals.items()}
    result = {"runs_per_sweep": len(plan.tasks), "sweeps_per_jobs": args.repeats,
              "runs_per_hour_jobs1": rate[1], "runs_per_hour_jobs2": rate[2],
              "ratio_jobs2_over_jobs1": rate[2] / rate[1],
              "ratio_target": 1.7, "merge_share_jobs1": share[1], "merge_share_jobs2": share[2],
              "merge_share_target": 0.05, "cpu_s_per_run_jobs1": cpu[1] / totals[1][2],
              "cpu_s_per_run_jobs2": cpu[2] / totals[2][2], "wall_s_per_run_jobs1": totals[1][0] / totals[1][2]}
    # Two runs at a time on two cores need at least cpu_s_per_run_jobs2 / 2 of wall each: the most --jobs 2 can
    # gain over --jobs 1 on an otherwise idle 2-core machine is 2 x (one run's wall alone) / (that CPU).
    result["ratio_ceiling_2_idle_cores"] = 2 * result["wall_s_per_run_jobs1"] / result["cpu_s_per_run_jobs2"]
    result["targets_met"] = bool(result["ratio_jobs2_over_jobs1"] >= 1.7 and max(share.values()) <= 0.05)
    cli.print_result(result, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
