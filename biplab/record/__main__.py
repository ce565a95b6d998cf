"""``python -m biplab.record``: run the paper's experiment into ``DIR/biplab.duckdb`` and ``DIR/runs/<run_id>.rrd``.

    python -m biplab.record [--strides 25 50 75 100] [--seed S] [--algorithm NAME] [--config FILE.toml]
                            [--out DIR] [--no-vision] [--no-rerun] [--jobs N] [--run-id ID]
    python -m biplab.record --resume RUN_ID [--out DIR] [--jobs N]

The configuration is resolved and validated before anything is written; a bad value names its field and exits 2,
as do an output directory that cannot be written, a file that is not a DuckDB database, a database another
process holds, a run id that exists already, and an unknown or complete run for ``--resume``. Progress goes to
stderr; a summary table per stride count and joint ends the run. A crash (even SIGKILL) keeps every stride
written before it: ``--resume RUN_ID`` goes on from there, and the finished tables equal an uninterrupted run's.
"""

from __future__ import annotations

import datetime as _dt
import json
import pathlib
import re
import sys
import time
import uuid

from biplab import cli

_RUN_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$")
# Where the recording shares its cores with simulation (--jobs 0: one process, as runs side by side; --jobs 2 or
# more: a worker on every core) it commits this many strides a transaction: DuckDB's share of a run's CPU falls
# about threefold (a crash loses at most these, which --resume redoes). --jobs 1 leaves the recording a core of its
# own and commits every stride.
SHARED_CORES_GROUP = 5


def _progress(parallel: bool, stream=sys.stderr):
    """A progress display: one bar per session, or one line of every session's state when they run in parallel."""
    state = {"key": None, "t0": time.perf_counter(), "all": {}}

    def show(n: int, phase: str, stride: int) -> None:
        state["all"][n] = (phase, stride)
        if parallel:
            line = " | ".join(f"{k}: {p[:5]} {s}/{k}" for k, (p, s) in sorted(state["all"].items()))
            stream.write(f"\r  {line}  {time.perf_counter() - state['t0']:6.1f} s")
            stream.flush()
            return
        if state["key"] != n:
            if state["key"] is not None:
                stream.write("\n")
            state["key"], state["t0"] = n, time.perf_counter()
        done = stride + (n if phase == "execute" else 0)
        width = 30
        bar = "#" * (width * done // (2 * n))
        stream.write(f"\r  {n:>4} strides [{bar:<{width}}] {phase:<7} {stride:>4}/{n}  "
                     f"{time.perf_counter() - state['t0']:6.1f} s")
        stream.flush()

    return show


def summary_table(rows: list[dict]) -> str:
    """Format the run's summary: one table of per-session values (a row per stride count), then one of
    per-joint iterations (a row per stride count and joint), each column saying what it counts."""
    sessions = list({r["n_strides"]: r for r in rows}.values())  # falls, objects and times are per session
    head = "  ".join(("strides", "falls (both phases)", "objects reached", "wall s per stride: learning",
                      "execution"))
    lines = ["Per session (a stride is one walking step of each leg):", head, "-" * len(head)]
    for r in sessions:
        lines.append(f"{r['n_strides']:>7}  {r['falls']:>19}  {r['objects_reached']:>15}  "
                     f"{r['learn_wall_per_stride_s']:>27.3f}  {r['execute_wall_per_stride_s']:>9.3f}")
    head = "  ".join(("strides", "joint ", "learning: first 10", "last 10", "execution: median"))
    lines += ["", "Iterations per episode (each an action and the joint's move to its next stable state; both",
              "legs): learning as the mean over the session's first and last 10 episodes, execution as the median",
              "of its episodes:", head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['n_strides']:>7}  {r['joint']:<6}  {r['learn_first']:>18.1f}  {r['learn_last']:>7.1f}  "
                     f"{r['execute_median']:>17.1f}")
    lost = [(r["n_strides"], r.get("lost", 0)) for r in sessions if r.get("lost", 0)]
    if lost:  # the lost rule's resets (ExperimentConfig.lost_after_s): the robot started again, not a fall
        lines += ["", "Lost (no step of a stride's own for lost_after_s; started again): " +
                  ", ".join(f"{k} in the {n}-stride session" for n, k in lost)]
    return "\n".join(lines)


def _parser() -> cli.ArgumentParser:
    parser = cli.ArgumentParser(prog="python -m biplab.record", description=__doc__.splitlines()[0])
    parser.add_argument("--strides", type=cli.positive_int, nargs="+", default=None,
                        help="stride counts, one session each (default: 25 50 75 100)")
    parser.add_argument("--seed", type=int, default=None, help="root seed (default 0)")
    parser.add_argument("--algorithm", default=None,
                        help="paper_decay (default), paper_threshold or q_learning")
    parser.add_argument("--config", default=None, metavar="FILE.toml", help="experiment config (TOML)")
    parser.add_argument("--out", default="data", metavar="DIR", help="output directory (default: data/)")
    parser.add_argument("--no-vision", action="store_true", help="walk to the target's true position")
    parser.add_argument("--no-rerun", action="store_true", help="DuckDB only: no Rerun recording")
    parser.add_argument("--jobs", type=cli.count, default=1, metavar="N",
                        help="run the sessions in N worker processes while this one records (default 1); 0: in "
                             "this process, each stride recorded after it, committed five at a time (the least "
                             "CPU, for runs side by side)")
    parser.add_argument("--run-id", default=None, metavar="ID", help="name the run (default: time, seed, random)")
    parser.add_argument("--resume", default=None, metavar="RUN_ID",
                        help="continue an interrupted run from its last recorded stride")
    return parser


def _config(parser, args):
    """The run's validated config (None with ``--resume``: the recorded one is read later); exits 2 on bad input."""
    from biplab.experiment.config import ExperimentConfig

    for flag, run_id in (("--run-id", args.run_id), ("--resume", args.resume)):
        if run_id is not None and not _RUN_ID.match(run_id):
            parser.error(f"{flag} {run_id!r}: a run id is 1-100 letters, digits, '.', '_' or '-', "
                         f"starting with a letter or digit")
    if args.resume is not None:
        given = [f"--{k.replace('_', '-')}" for k in ("strides", "seed", "algorithm", "config", "run_id")
                 if getattr(args, k) is not None] + [f for f, on in (("--no-vision", args.no_vision),
                                                                    ("--no-rerun", args.no_rerun)) if on]
        if given:
            parser.error(f"--resume continues a run with its recorded config; {', '.join(given)} cannot be given")
        return None
    overrides = dict(strides=tuple(args.strides) if args.strides else None, seed=args.seed,
                     algorithm=args.algorithm, vision=False if args.no_vision else None)
    try:
        if args.config:
            return ExperimentConfig.from_toml(args.config, **overrides)
        return ExperimentConfig.from_mapping({}, **overrides)
    except (ValueError, TypeError) as exc:
        parser.error(str(exc))


def _resumed(db, run_id: str):
    """(config, checkpoints, rrd path) of an unfinished run; ValueError when it cannot be resumed."""
    from biplab.experiment import checkpoint, loop  # noqa: F401  (loop: the session's classes a checkpoint names)
    from biplab.experiment.config import ExperimentConfig

    row = db.run_row(run_id)
    if row is None:
        raise ValueError(f"--resume: no run {run_id!r} in {db.path}")
    if row["status"] == "complete":
        raise ValueError(f"--resume: run {run_id!r} is complete; there is nothing to resume")
    config = ExperimentConfig.from_recorded(json.loads(row["config"]))
    resume = db.checkpoints(run_id)
    for n, saved in resume.items():  # data only: a tampered one is refused before anything runs
        checkpoint.check(saved.state, n)
    return config, resume, row["rrd_path"]


def _new_run(db, out: pathlib.Path, config, args) -> tuple[str, str | None]:
    """(run id, rrd path) of a new run; ValueError when the id or its recording exists already."""
    from biplab.record import rerun_layout

    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    run_id = args.run_id or f"{stamp}-s{config.seed}-{uuid.uuid4().hex[:6]}"
    rrd = None if args.no_rerun else rerun_layout.rrd_relpath(run_id)
    if db.run_row(run_id) is not None:
        raise ValueError(f"--run-id: run {run_id!r} exists already in {db.path}")
    if rrd is not None and (out / rrd).exists():
        raise ValueError(f"--run-id: a recording {out / rrd} exists already")
    return run_id, rrd


def _open(parser, args, config):
    """Open the output: (sink, run id, config, checkpoints or None, rrd path); exits 2 on bad input, having
    written nothing."""
    from biplab.record import DuckDBSink, FanOutSink, RecordError
    from biplab.record.background import BackgroundSink

    out = pathlib.Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        parser.error(f"--out {str(out)!r} cannot be created: {exc.strerror or exc}")
    try:
        db = DuckDBSink(out / "biplab.duckdb", group=1 if args.jobs == 1 else SHARED_CORES_GROUP)
    except (RecordError, ValueError) as exc:
        parser.error(str(exc))
    try:
        resume = None
        if args.resume is not None:
            run_id = args.resume
            config, resume, rrd = _resumed(db, run_id)
        else:
            run_id, rrd = _new_run(db, out, config, args)
        sinks = [db]
        if rrd is not None:
            from biplab.record.rerun_sink import RerunSink

            sinks.insert(0, RerunSink(out))  # Rerun first: the recording holds every stride DuckDB commits
        sink = FanOutSink(*sinks) if len(sinks) > 1 else db
        if args.jobs:  # beside the workers, a writer thread; in one process, each stride written after it is run
            sink = BackgroundSink(sink)
    except (RecordError, ValueError) as exc:
        db.close()
        parser.error(str(exc))
    return sink, run_id, config, resume, rrd


def _run(parser, args, sink, run_id: str, config, resume, rrd) -> int:
    """Run the experiment into the open sink, report, and return the exit code (1: failed, 130: interrupted)."""
    from biplab.experiment import loop
    from biplab.record import RecordError

    out = pathlib.Path(args.out)
    t0 = time.perf_counter()
    verb = "resuming" if resume is not None else "run"
    print(f"{verb} {run_id}: strides {list(config.strides)}, algorithm {config.algorithm}, seed {config.seed}"
          + (f", {args.jobs} jobs" if args.jobs > 1 else ""), file=sys.stderr)
    try:
        with sink:
            summary = loop.run(config, sink, run_id, progress=_progress(parallel=args.jobs > 1), jobs=args.jobs,
                               resume=resume, rrd_path=rrd)
    except KeyboardInterrupt:
        print(f"\ninterrupted: run {run_id} keeps every stride written so far; continue it with "
              f"python -m biplab.record --resume {run_id} --out {out}", file=sys.stderr)
        return 130
    except (RecordError, ValueError, RuntimeError, OSError) as exc:  # a worker died, a disk filled, ...
        then = ("; a resume would walk the same stride again: change the config" if isinstance(exc, loop.StrideStalled)
                else f": python -m biplab.record --resume {run_id} --out {out}")
        print(f"\n{parser.prog}: run {run_id} failed ({type(exc).__name__}: {cli.first_line(exc)}); the strides "
              f"written so far are kept{then}", file=sys.stderr)
        return 1
    print(file=sys.stderr)
    print(summary_table(summary))
    where = f"{out / 'biplab.duckdb'}" + (f" and {out / rrd}" if rrd else "")
    print(f"run {run_id} complete in {time.perf_counter() - t0:.1f} s -> {where}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit code (2 for usage and input errors)."""
    parser = _parser()
    args = parser.parse_args(argv)
    config = _config(parser, args)  # validated before anything is opened or written
    sink, run_id, config, resume, rrd = _open(parser, args, config)
    return _run(parser, args, sink, run_id, config, resume, rrd)


if __name__ == "__main__":
    sys.exit(main())
