"""``python -m biplab.bench``: what recording costs, measured side by side in one invocation.

    python -m biplab.bench [--strides N] [--rounds R] [--naive-batches K] [--no-memory] [--json]

(a) The same short experiment (one session of ``--strides`` strides, vision on, seed 0) end to end with no
    recording, DuckDB only, Rerun only and both, ``--rounds`` times in rotating order; the medians' wall-time
    ratios to no recording (``duckdb_over_none``, ``rerun_over_none``, ``both_over_none``).
(b) The stream of records of that experiment, captured once in memory, written through our recorders (DuckDB and
    Rerun together) and through a naive one (one ``executemany`` call per row, one ``rr.log`` per value), as step
    records (``steps`` rows, each with its share of the other tables and the trace) per second:
    ``ours_over_naive_records_per_s``. The naive recorder writes only the first ``--naive-batches`` strides (it is
    slow); records per second compare rates.
(c) Peak memory of ``python -m biplab.record`` with one 100-stride session against one 25-stride session (the
    recording process's and its worker's peak resident sets added up), ``peak_rss_100_over_25``; skipped with
    ``--no-memory``.
"""

from __future__ import annotations

import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

from biplab import cli

MODES = ("none", "duckdb", "rerun", "both")


class _NullSink:
    """No recording: accepts everything, keeps nothing (so the loop builds neither traces nor checkpoints)."""

    wants_trace = False
    wants_checkpoints = False

    def start_run(self, run):  # noqa: D102 - the Sink protocol
        pass

    def resume_run(self, run, committed):  # noqa: D102
        pass

    def write_scene(self, run_id, scene):  # noqa: D102
        pass

    def write_episode(self, batch):  # noqa: D102
        pass

    def write_lookup(self, run_id, rows):  # noqa: D102
        pass

    def finish_run(self, run_id, status):  # noqa: D102
        pass

    def close(self):  # noqa: D102
        pass


class _Capture(_NullSink):
    """Keeps every batch (with its trace and checkpoint) as the loop hands it over."""

    wants_trace = True
    wants_checkpoints = True

    def __init__(self):
        self.batches, self.scene, self.run = [], None, None

    def start_run(self, run):  # noqa: D102
        self.run = run

    def write_scene(self, run_id, scene):  # noqa: D102
        self.scene = scene

    def write_episode(self, batch):  # noqa: D102
        self.batches.append(batch)


def _sink(mode: str, out: pathlib.Path):
    """The recorders of ``mode`` as ``python -m biplab.record`` composes them (on the writer thread)."""
    from biplab.record import DuckDBSink, FanOutSink
    from biplab.record.background import BackgroundSink
    from biplab.record.rerun_sink import RerunSink

    if mode == "none":
        return _NullSink()
    if mode == "duckdb":
        return BackgroundSink(DuckDBSink(out / "biplab.duckdb"))
    if mode == "rerun":
        return BackgroundSink(RerunSink(out))
    return BackgroundSink(FanOutSink(RerunSink(out), DuckDBSink(out / "biplab.duckdb")))


def end_to_end(strides: int, rounds: int) -> dict:
    """Median wall time of the experiment per recording mode, the modes interleaved round by round."""
    from biplab.experiment import loop
    from biplab.experiment.config import ExperimentConfig

    config = ExperimentConfig(strides=(strides,), seed=0)
    times = {m: [] for m in MODES}
    for r in range(rounds):
        for mode in MODES[r % len(MODES):] + MODES[:r % len(MODES)]:
            with tempfile.TemporaryDirectory(prefix="biplab-bench-") as tmp:
                t0 = time.perf_counter()
                sink = _sink(mode, pathlib.Path(tmp))
                try:
                    loop.run(config, sink, f"bench-{mode}-{r}", rrd_path=None, jobs=1)  # as the CLI runs it
                finally:
                    sink.close()
                times[mode].append(time.perf_counter() - t0)
    return {m: statistics.median(v) for m, v in times.items()}


def capture(strides: int) -> _Capture:
    """The batches of one experiment, with traces."""
    from biplab.experiment import loop
    from biplab.experiment.config import ExperimentConfig

    cap = _Capture()
    loop.run(ExperimentConfig(strides=(strides,), seed=0), cap, "captured")
    return cap


def _replay(sink, cap: _Capture, batches) -> float:
    t0 = time.perf_counter()
    sink.start_run(cap.run)
    sink.write_scene(cap.run.run_id, cap.scene)
    for b in batches:
        sink.write_episode(b)
    sink.finish_run(cap.run.run_id, "complete")
    sink.close()
    return time.perf_counter() - t0


def _step_rows(batches) -> int:
    return sum(b.tables()["steps"].num_rows for b in batches)


def ours_records_per_s(cap: _Capture) -> float:
    """Step records per second through DuckDBSink and RerunSink together."""
    with tempfile.TemporaryDirectory(prefix="biplab-bench-") as tmp:
        seconds = _replay(_sink("both", pathlib.Path(tmp)), cap, cap.batches)
    return _step_rows(cap.batches) / seconds


def naive_records_per_s(cap: _Capture, n_batches: int) -> float:
    """Step records per second through the naive recorder (first ``n_batches`` strides)."""
    from biplab.bench.naive import NaiveRecorder

    batches = cap.batches[:n_batches]
    with tempfile.TemporaryDirectory(prefix="biplab-bench-") as tmp:
        seconds = _replay(NaiveRecorder(pathlib.Path(tmp)), cap, batches)
    return _step_rows(batches) / seconds


def _hwm_mb(pid: int) -> float | None:
    """The peak resident set (VmHWM) of a live process, in MB; None once it is gone."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def peak_rss_mb(strides: int) -> float:
    """Peak memory (MB) of ``python -m biplab.record`` with one session of ``strides`` strides: the sum of the peak
    resident sets of the recording process and its worker (each read from /proc until it exits)."""
    import psutil  # a dependency of rerun-sdk

    peaks: dict[int, float] = {}
    with tempfile.TemporaryDirectory(prefix="biplab-bench-") as tmp:
        proc = subprocess.Popen([sys.executable, "-m", "biplab.record", "--strides", str(strides), "--out", tmp],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        parent = psutil.Process(proc.pid)
        while proc.poll() is None:
            try:
                pids = [proc.pid] + [c.pid for c in parent.children(recursive=True)]
            except psutil.Error:
                pids = [proc.pid]
            for pid in pids:
                hwm = _hwm_mb(pid)
                if hwm is not None:
                    peaks[pid] = max(peaks.get(pid, 0.0), hwm)
            time.sleep(0.2)
        if proc.returncode != 0:
            raise RuntimeError(f"python -m biplab.record --strides {strides} exited {proc.returncode}")
    return sum(peaks.values())


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit code (2 for usage errors)."""
    parser = cli.ArgumentParser(prog="python -m biplab.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--strides", type=cli.positive_int, default=10, help="strides of the short experiment")
    parser.add_argument("--rounds", type=cli.positive_int, default=5, help="repetitions of each mode")
    parser.add_argument("--naive-batches", type=cli.positive_int, default=2, help="strides the naive recorder writes")
    parser.add_argument("--no-memory", action="store_true", help="skip the 25- vs 100-stride memory comparison")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)

    wall = end_to_end(args.strides, args.rounds)
    cap = capture(args.strides)
    ours = ours_records_per_s(cap)
    naive = naive_records_per_s(cap, args.naive_batches)
    result = {f"{m}_over_none": wall[m] / wall["none"] for m in MODES[1:]}
    result.update(ours_over_naive_records_per_s=ours / naive, ours_records_per_s=ours, naive_records_per_s=naive)
    result.update({f"wall_{m}_s": wall[m] for m in MODES})
    if not args.no_memory:
        small, large = peak_rss_mb(25), peak_rss_mb(100)
        result.update(peak_rss_25_mb=small, peak_rss_100_mb=large, peak_rss_100_over_25=large / small)
    cli.print_result(result, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
