"""Sessions in worker processes (``python -m biplab.record --jobs N``, N >= 1); this process owns every sink.

Each worker runs whole sessions with a ``QueueSink`` that forwards the session's batches to this process, which
writes them to the real sink in the order they arrive (so there is one writer: no lock errors, one Rerun file,
and the writing never holds the simulating interpreter's lock).
Sessions are independent (their own seed streams, their own tick numbers), so the tables equal those of one
process. The queue is bounded: a worker waits when the writer falls behind, nothing piles up in memory.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import queue as queue_mod

from biplab.record.sinks import BaseSink

_QUEUE = None  # the worker's end of the queue (set by _init_worker)
_PARENT = None  # the recording process's pid: a worker whose parent is gone stops
QUEUE_SIZE = 2  # batches (and progress notes) in flight: what a SIGKILL of this process can lose before a commit


class QueueSink(BaseSink):
    """A worker's sink: every batch goes to the parent process, which validates and writes it."""

    def __init__(self, queue, wants_trace: bool, wants_checkpoints: bool = True):
        super().__init__()
        self.queue, self.wants_trace, self.wants_checkpoints = queue, wants_trace, wants_checkpoints

    def write_episode(self, batch) -> None:
        """Forward the batch (a worker whose recording process has died stops here)."""
        _put(("batch", batch))

    def write_scene(self, run_id: str, scene) -> None:
        """The parent writes the scene."""

    def close(self) -> None:
        """Nothing to release."""


def _put(item) -> None:
    """Put on the queue to the recording process, waiting while it is full; end this worker if that process has
    died (nothing here is worth keeping without it, and the pool's own pipes would keep an orphan waiting)."""
    while True:
        if os.getppid() != _PARENT:
            os._exit(1)
        try:
            _QUEUE.put(item, timeout=0.5)
            return
        except queue_mod.Full:
            continue


def _init_worker(queue) -> None:
    global _QUEUE, _PARENT
    _QUEUE, _PARENT = queue, os.getppid()
    try:  # Linux: die with the recording process, even while idle in the pool's own pipe
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != _PARENT:  # it died before the line above
        os._exit(1)


def _session(run_session, config_dict: dict, index: int, run_id: str, wants: tuple[bool, bool],
             checkpoint) -> list[dict]:
    """Run one session in this worker (``run_session``: the loop's, passed by the caller, which pickles it by
    name, so this module never imports the loop that imports it)."""
    from biplab.experiment.config import ExperimentConfig

    config = ExperimentConfig.from_mapping(config_dict)
    sink = QueueSink(_QUEUE, *wants)

    def progress(n, phase, stride):
        _put(("progress", (n, phase, stride)))

    try:
        return run_session(config, index, sink, run_id, progress, checkpoint)
    finally:
        _put(("done", index))


def run_sessions(config, sink, run_id: str, progress, jobs: int, resume: dict, run_session) -> list[list[dict]]:
    """Run every session of ``config`` in ``jobs`` processes with ``run_session`` (a module-level function, e.g.
    ``loop.run_session``), writing their batches to ``sink`` here."""
    ctx = multiprocessing.get_context("spawn")  # EGL contexts do not survive fork
    q = ctx.Queue(maxsize=QUEUE_SIZE)
    wants = (bool(getattr(sink, "wants_trace", False)), bool(getattr(sink, "wants_checkpoints", True)))
    n = len(config.strides)
    others = set(multiprocessing.active_children())  # children that are not this pool's workers
    with cf.ProcessPoolExecutor(max_workers=min(jobs, n), mp_context=ctx, initializer=_init_worker,
                                initargs=(q,)) as pool:
        # futures in the config's order; with two or more workers submitted longest session first, so that the
        # last to start is a short one (25+100 | 50+75); one worker walks them in the config's order
        order = sorted(range(n), key=lambda k: -config.strides[k]) if min(jobs, n) > 1 else range(n)
        futures = [None] * n
        for i in order:
            futures[i] = pool.submit(_session, run_session, config.to_dict(), i, run_id, wants,
                                     resume.get(config.strides[i]))
        try:
            _drain(q, futures, sink, progress)
        except BaseException:
            for proc in set(multiprocessing.active_children()) - others:  # the workers may block on a full queue
                proc.terminate()
            raise
        return [f.result() for f in futures]


def _drain(q, futures, sink, progress) -> None:
    """Write what the workers send until each session has said it is done."""
    finished, n = 0, len(futures)
    while finished < n:
        try:
            kind, payload = q.get(timeout=1.0)
        except queue_mod.Empty:
            broken = [f for f in futures if f.done() and f.exception() is not None]
            if broken:  # a worker died before it could say so
                raise broken[0].exception()
            continue
        if kind == "batch":
            sink.write_episode(payload)
        elif kind == "progress":
            if progress is not None:
                progress(*payload)
        else:
            finished += 1
