"""BackgroundSink: a sink's writes on a thread of their own, so that recording overlaps the simulation.

DuckDB's inserts and Rerun's encoding and file writes run in native code without Python's global lock, so on a
second core they cost the experiment loop almost nothing; the writer thread runs at a lower priority (``nice``),
so that it takes the CPU the simulation leaves idle rather than competing with it. Calls keep their order; ``write_episode`` returns once
the stride is queued (at most ``depth`` strides wait: memory stays bounded and the loop slows down to the
writer's pace rather than hoarding); every other call waits until everything before it is written. A write that
fails is raised by the next call, and nothing after it is written. A crash (SIGKILL) loses at most the ``depth``
strides still queued, and never separates a stride's rows from its checkpoint: ``--resume`` redoes them.
"""

from __future__ import annotations

import os
import queue
import threading

from biplab.record.sinks import RecordError

_STOP = object()


class BackgroundSink:
    """Wraps a sink; its calls run in order on one writer thread."""

    def __init__(self, sink, depth: int = 1, nice: int = 10):
        if depth < 1:
            raise ValueError(f"depth must be at least 1, got {depth!r}")
        self.nice = nice
        self.sink = sink
        self.wants_trace = bool(getattr(sink, "wants_trace", False))
        self.wants_checkpoints = bool(getattr(sink, "wants_checkpoints", True))
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._work, name="biplab-writer", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        try:  # the writer yields the CPU to the simulation; on Linux a thread's priority is its own
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), self.nice)
        except (AttributeError, OSError):
            pass
        while True:
            item = self._queue.get()
            try:
                if item is _STOP:
                    return
                call, args, done = item
                if self._error is None:
                    try:
                        call(*args)
                    except BaseException as exc:  # kept for the caller's next call
                        self._error = exc
                if done is not None:
                    done.set()
            finally:
                self._queue.task_done()

    def _raise(self) -> None:
        if self._error is not None:
            exc, self._error = self._error, None
            self._error = RecordError("an earlier write failed; nothing after it was written")
            raise exc

    def _submit(self, call, *args, wait: bool) -> None:
        if self._closed:
            raise RecordError("the sink is closed")
        self._raise()
        done = threading.Event() if wait else None
        self._queue.put((call, args, done))
        if wait:
            done.wait()
            self._raise()

    def start_run(self, run) -> None:
        """Start the run (waits)."""
        self._submit(self.sink.start_run, run, wait=True)

    def resume_run(self, run, committed) -> None:
        """Resume the run (waits)."""
        self._submit(self.sink.resume_run, run, committed, wait=True)

    def write_scene(self, run_id: str, scene) -> None:
        """Queue the scene."""
        self._submit(self.sink.write_scene, run_id, scene, wait=False)

    def write_episode(self, batch) -> None:
        """Queue the stride (blocks while ``depth`` strides are waiting)."""
        self._submit(self.sink.write_episode, batch, wait=False)

    def write_lookup(self, run_id: str, rows) -> None:
        """Queue lookup rows."""
        self._submit(self.sink.write_lookup, run_id, rows, wait=False)

    def finish_run(self, run_id: str, status: str) -> None:
        """Write everything queued, then finish the run (waits)."""
        self._submit(self.sink.finish_run, run_id, status, wait=True)

    def flush(self) -> None:
        """Wait until everything queued is written."""
        self._queue.join()
        self._raise()

    def _stop(self) -> None:
        """Write everything queued and end the thread."""
        if not self._closed:
            self._queue.join()
            self._closed = True
            self._queue.put(_STOP)
            self._thread.join()

    def close(self) -> None:
        """Write everything queued, stop the thread and close the sink; idempotent."""
        self._stop()
        self.sink.close()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        """Write everything queued, then let the sink finish its open runs and close (as its own context does)."""
        self._stop()
        return self.sink.__exit__(exc_type, exc, tb)
