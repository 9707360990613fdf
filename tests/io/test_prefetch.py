"""Items made ahead by a thread: in order, errors raised to the consumer, an early stop closes the producer."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest

from trialproc.errors import FormatError
from trialproc.io.prefetch import prefetched


def test_items_arrive_in_order_and_at_most_depth_ahead() -> None:
    made: list[int] = []

    def produce() -> Iterator[int]:
        for i in range(50):
            made.append(i)
            yield i

    got = []
    for x in prefetched(produce(), depth=3):
        time.sleep(0.002)
        # the item being handed over, those waiting in the queue, and the one the producer holds while it waits
        assert len(made) - len(got) <= 3 + 2
        got.append(x)
    assert got == list(range(50))


def test_the_producers_error_is_raised_to_the_consumer_after_its_items() -> None:
    def produce() -> Iterator[int]:
        yield 1
        yield 2
        raise FormatError("cam1.mp4", 4096, "cannot decode the video (Invalid data)", "re-encode it with ffmpeg")

    got = []
    with pytest.raises(FormatError, match=r"cam1.mp4.*4096.*cannot decode the video \(Invalid data\)"):
        for x in prefetched(produce()):
            got.append(x)
    assert got == [1, 2]


def test_a_consumer_that_stops_early_stops_and_closes_the_producer() -> None:
    closed = threading.Event()

    def produce() -> Iterator[int]:
        try:
            i = 0
            while True:
                yield i
                i += 1
        finally:
            closed.set()

    before = threading.active_count()
    gen = prefetched(produce(), depth=2)
    assert [next(gen) for _ in range(5)] == [0, 1, 2, 3, 4]
    gen.close()
    assert closed.wait(2.0)
    assert threading.active_count() == before
