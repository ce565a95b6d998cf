"""``python -m biplab.record``: run the paper's experiment and append it to ``DIR/biplab.duckdb`` (the main job).

    python -m biplab.record [--strides 25 50 75 100] [--seed S] [--algorithm NAME] [--config FILE.toml]
                            [--out DIR] [--no-vision]

The configuration is resolved and validated before anything is written; a bad value names its field and exits 2.
A progress bar per session goes to stderr; a summary table per stride count and joint ends the run.
"""

from __future__ import annotations

import datetime as _dt
import pathlib
import sys
import time
import uuid

from biplab import cli


def _progress(stream=sys.stderr):
    state = {"key": None, "t0": time.perf_counter()}

    def show(n: int, phase: str, stride: int) -> None:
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
    """Format the per-(stride count, joint) summary as a text table."""
    head = f"{'strides':>7} {'joint':<6} {'learn first':>11} {'learn last':>10} {'exec median':>11} " \
           f"{'falls':>5} {'reached':>7} {'s/stride learn':>14} {'s/stride exec':>13}"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['n_strides']:>7} {r['joint']:<6} {r['learn_first']:>11.1f} {r['learn_last']:>10.1f} "
                     f"{r['execute_median']:>11.1f} {r['falls']:>5} {r['objects_reached']:>7} "
                     f"{r['learn_wall_per_stride_s']:>14.3f} {r['execute_wall_per_stride_s']:>13.3f}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit code (2 for usage and input errors)."""
    parser = cli.ArgumentParser(prog="python -m biplab.record", description=__doc__.splitlines()[0])
    parser.add_argument("--strides", type=cli.positive_int, nargs="+", default=None,
                        help="stride counts, one session each (default: 25 50 75 100)")
    parser.add_argument("--seed", type=int, default=None, help="root seed (default 0)")
    parser.add_argument("--algorithm", default=None,
                        help="paper_decay (default), paper_threshold or q_learning")
    parser.add_argument("--config", default=None, metavar="FILE.toml", help="experiment config (TOML)")
    parser.add_argument("--out", default="data", metavar="DIR", help="output directory (default: data/)")
    parser.add_argument("--no-vision", action="store_true", help="walk to the target's true position")
    args = parser.parse_args(argv)

    from biplab.experiment.config import ExperimentConfig

    overrides = dict(strides=tuple(args.strides) if args.strides else None, seed=args.seed,
                     algorithm=args.algorithm, vision=False if args.no_vision else None)
    try:
        if args.config:
            config = ExperimentConfig.from_toml(args.config, **overrides)
        else:
            config = ExperimentConfig.from_mapping({}, **overrides)
    except (ValueError, TypeError) as exc:
        parser.error(str(exc))

    from biplab.experiment import loop
    from biplab.record import DuckDBSink, RecordError

    out = pathlib.Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        parser.error(f"--out {str(out)!r} cannot be created: {exc.strerror or exc}")
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    run_id = f"{stamp}-s{config.seed}-{uuid.uuid4().hex[:6]}"
    try:
        sink = DuckDBSink(out / "biplab.duckdb")
    except (RecordError, ValueError) as exc:
        parser.error(str(exc))
    t0 = time.perf_counter()
    print(f"run {run_id}: strides {list(config.strides)}, algorithm {config.algorithm}, seed {config.seed}",
          file=sys.stderr)
    with sink:
        summary = loop.run(config, sink, run_id, progress=_progress())
    print(file=sys.stderr)
    print(summary_table(summary))
    print(f"run {run_id} complete in {time.perf_counter() - t0:.1f} s -> {out / 'biplab.duckdb'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
