"""Progress reporting without printing from the library.

Long computations accept ``progress: ProgressFn | None``, a callable
``progress(done, total, label)``. The CLI passes a :class:`ProgressBar`
(tqdm bars, one per label); tests and scripts pass nothing.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from typing import Any, TextIO

__all__ = ["ProgressFn", "ProgressBar", "report", "unit_of", "UNITS"]

ProgressFn = Callable[[int, int, str], None]

#: the unit counted under a label, by the label's first word (``"led c1"`` counts fields);
#: a label not listed counts its own last word (``"imu logs"``: logs, ``"trials"``: trials)
UNITS: Mapping[str, str] = {"led": "fields", "render": "fields", "decode": "frames", "video": "frames"}


def report(progress: ProgressFn | None, done: int, total: int, label: str) -> None:
    """Call ``progress`` if there is one."""
    if progress is not None:
        progress(done, total, label)


def unit_of(label: str) -> str:
    """What a bar labelled ``label`` counts (:data:`UNITS`, else the label's last word)."""
    words = label.split()
    if not words:
        return "it"
    return UNITS.get(words[0], words[-1])


class ProgressBar:
    """tqdm bars on stderr, one per label, each counting the unit of its label (:func:`unit_of`).

    A bar opens at its label's first call and closes when ``done`` reaches
    ``total``; tqdm computes the rate over a smoothed window and shows none
    before it has two ticks, so a first tick never reads as an absurd rate.

    Parameters
    ----------
    stream : file, optional
        Where the bars are drawn (stderr by default).
    enabled : bool
        False: draw nothing (``--quiet``, output not a terminal).
    """

    def __init__(self, stream: TextIO | None = None, *, enabled: bool = True) -> None:
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self._bars: dict[str, Any] = {}

    def __call__(self, done: int, total: int, label: str) -> None:
        if not self.enabled:
            return
        bar = self._bars.get(label)
        if bar is None:
            try:
                from tqdm import tqdm
            except ImportError:  # an install without the dependency: no bars rather than a failed run
                self.enabled = False
                return
            bar = tqdm(total=total if total > 0 else None, desc=label, unit=unit_of(label), file=self.stream,
                       leave=True, dynamic_ncols=True, mininterval=0.2)
            self._bars[label] = bar
        if total > 0 and bar.total != total:
            bar.total = total
        bar.update(max(done - bar.n, 0))
        if total > 0 and done >= total:
            bar.close()
            del self._bars[label]

    def write(self, line: str) -> None:
        """Print a line on the bars' stream without breaking an open bar (the runner's "stage X ...")."""
        if self._bars:
            from tqdm import tqdm

            tqdm.write(line, file=self.stream)
        else:
            print(line, file=self.stream)

    def close(self) -> None:
        """Close the bars still open (a stage that ended short of its total)."""
        for bar in self._bars.values():
            bar.close()
        self._bars.clear()
