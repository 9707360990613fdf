"""Items made ahead by a background thread: decoding the next picture while the caller works on this one.

A video decoder (PyAV) and OpenCV's detectors both leave Python's lock while
they work, so on two cores a board search on one frame and the decoding of
the next run at once. The items arrive in their order, an error of the
producer is raised to the consumer as it was raised, and a consumer that
stops early stops the producer (its generator is closed in its own thread).
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Generator, Iterable
from typing import Any, TypeVar

__all__ = ["prefetched"]

T = TypeVar("T")

_END = object()


def prefetched(items: Iterable[T], depth: int = 2) -> Generator[T, None, None]:
    """Yield ``items`` in order, produced by a thread at most ``depth`` items ahead.

    Parameters
    ----------
    items : iterable
        Consumed in the background thread only.
    depth : int
        Items made ahead (memory: ``depth`` of them wait at most).
    """
    box: queue.Queue[tuple[bool, Any]] = queue.Queue(maxsize=max(int(depth), 1))
    stop = threading.Event()

    def put(entry: tuple[bool, Any]) -> bool:
        while not stop.is_set():
            try:
                box.put(entry, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def produce() -> None:
        it = iter(items)
        try:
            for x in it:
                if not put((True, x)):
                    break
            else:
                put((True, _END))
        except BaseException as err:  # handed to the consumer, raised there
            put((False, err))
        finally:
            close = getattr(it, "close", None)
            if close is not None:
                close()

    worker = threading.Thread(target=produce, name="trialproc-prefetch", daemon=True)
    worker.start()
    try:
        while True:
            ok, x = box.get()
            if not ok:
                raise x
            if x is _END:
                return
            yield x
    finally:
        stop.set()
        worker.join()
