"""BackgroundSink keeps the order of calls, waits where it must, and raises a failed write at the next call."""

import threading

import pytest

from biplab.record import MemorySink, RecordError
from biplab.record.background import BackgroundSink
from biplab.record.synthetic import synthetic_episode, synthetic_run


class Slow(MemorySink):
    """A MemorySink whose writes wait for a gate, to show that write_episode returns before the write is done."""

    def __init__(self):
        super().__init__()
        self.gate = threading.Event()
        self.order = []

    def write_episode(self, batch):
        self.gate.wait(5)
        self.order.append(int(batch.tables()["episodes"].column("stride")[0].as_py()))
        super().write_episode(batch)


def test_writes_are_queued_in_order_and_finish_waits_for_them():
    inner = Slow()
    sink = BackgroundSink(inner, depth=2)
    sink.start_run(synthetic_run("r"))
    sink.write_episode(synthetic_episode("r", stride=1))
    sink.write_episode(synthetic_episode("r", stride=2))  # both return while the first write is held
    assert inner.order == []
    inner.gate.set()
    sink.finish_run("r", "complete")
    assert inner.order == [1, 2] and len(inner.frame("episodes")) == 2
    assert inner.frame("runs").status.tolist() == ["complete"]
    sink.close()
    with pytest.raises(RecordError, match="closed"):
        sink.write_episode(synthetic_episode("r", stride=3))


def test_a_failed_write_is_raised_by_the_next_call_and_nothing_after_it_is_written():
    inner = MemorySink()
    with pytest.raises(ValueError, match="episodes.leg"):
        with BackgroundSink(inner) as sink:
            sink.start_run(synthetic_run("r"))
            bad = synthetic_episode("r", stride=1)
            bad.episodes["leg"] = ["middle"]
            sink.write_episode(bad)
            sink.flush()
    assert inner.frame("episodes").empty
    assert inner.frame("runs").status.tolist() == ["failed"]  # the context finishes the open run as failed
