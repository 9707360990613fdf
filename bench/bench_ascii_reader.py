"""Speed of the Xsens ASCII reader against ``pandas.read_csv`` of the same file, on one core and on two.

Writes one hour of 100 Hz MTi-G data (360000 rows: PacketCounter, SampleTimeFine,
UTC, StatusWord, Acc, Gyr, Mag, Quat, Euler, Latitude/Longitude/Altitude,
Vel, Temperature, Pressure) with :func:`write_xsens_ascii` into a temporary
folder and reads it back with :func:`read_xsens_ascii` (header, damage checks,
column mapping, SI units, time base) and with ``pandas.read_csv`` (no checks,
no units): the same columns, every one as float64, the header lines skipped.

Threads: pandas' default C engine parses on one thread, so it is the same on
one core and on two; its ``engine="pyarrow"`` parses blocks on pyarrow's thread
pool (as many threads as cores). trialproc's reader parses with pandas' C
engine (pandas >= 3) after a whole-buffer scan in numpy. Every case runs
pinned to one core (all threads of the process, ``sched_setaffinity``) and
again on both, alternated with the others; CPU time is the process' (all
threads), so a reader that uses both cores shows CPU above wall.

``--profile`` prints where trialproc's reader spends its time (cProfile).

Run: ``python3 dev.py bench bench_ascii_reader`` (``--rows 360000 --rounds 3``).
"""

from __future__ import annotations

import cProfile
import logging
import pstats
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import _harness as h
import numpy as np
import pandas as pd

from trialproc.io.xsens_ascii import read_xsens_ascii, write_xsens_ascii
from trialproc.io.xsens_log import CANONICAL_UNITS, XsensLog
from trialproc.types import Stream


def make_log(n: int, rate: float = 100.0) -> XsensLog:
    """A synthetic MTi-G log with the typical column set, angles made from degrees."""
    rng = np.random.default_rng(20100612)
    ticks = 1_000_000 + np.arange(n, dtype=np.int64) * int(10_000 / rate)
    t = ticks / 10_000.0
    cols: dict[str, np.ndarray] = {
        "packet_counter": (np.arange(n) % 65536).astype(float),
        "sample_time_fine": (ticks % 2**32).astype(float),
        "utc_time": 1276333200.0 + t,
        "status": np.full(n, 7.0),
    }
    for a in "xyz":
        cols[f"acc_{a}"] = rng.normal(0, 2, n).round(6)
        cols[f"gyr_{a}"] = rng.normal(0, 0.3, n).round(6)
        cols[f"mag_{a}"] = rng.normal(0, 1, n).round(6)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    for k, a in enumerate("wxyz"):
        cols[f"q_{a}"] = q[:, k].round(6)
    for name, span in (("roll", 20), ("pitch", 10), ("yaw", 180)):
        cols[name] = np.deg2rad(rng.uniform(-span, span, n).round(6))
    cols["lat"] = np.deg2rad((40.85 + rng.normal(0, 1e-3, n)).round(9))
    cols["lon"] = np.deg2rad((14.27 + rng.normal(0, 1e-3, n)).round(9))
    cols["alt"] = rng.normal(3, 0.5, n).round(3)
    for a in "xyz":
        cols[f"vel_{a}"] = rng.normal(0, 3, n).round(4)
    cols["temp"] = (25 + rng.normal(0, 0.1, n)).round(2)
    cols["pressure"] = (101325 + rng.normal(0, 30, n)).round(0)
    s = Stream.from_arrays(t, cols, {k: CANONICAL_UNITS[k] for k in cols}, frame="sensor:00B42D4B",
                           source="bench", meta={"device_id": "00B42D4B", "rate_hz": rate})
    return XsensLog(Path("bench.txt"), "synthetic", {"00B42D4B": s}, {"rate_hz": rate, "global_frame": "ENU"})


def on_cores(n: int, fn: Callable[[], Any]) -> Callable[[], Any]:
    """``fn`` run with this process pinned to ``n`` cores."""

    def run() -> Any:
        with h.pinned(n):
            return fn()

    return run


def profile(path: Path) -> None:
    """The reader's top functions by cumulative time."""
    prof = cProfile.Profile()
    prof.runcall(read_xsens_ascii, path)
    pstats.Stats(prof).sort_stats("cumulative").print_stats(18)


def main() -> None:
    ap = h.options(__doc__)
    ap.add_argument("--rows", type=int, default=360_000)
    ap.add_argument("--profile", action="store_true", help="print where read_xsens_ascii spends its time")
    a = ap.parse_args()
    logging.disable(logging.WARNING)
    log = make_log(a.rows)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "MT_bench_00B42D4B.txt"
        write_xsens_ascii(log, path)
        size_mb = path.stat().st_size / 1e6
        text = path.read_text()
        n_header = next(i for i, ln in enumerate(text.splitlines()) if not ln.startswith("//"))
        n_cols = len(text.splitlines()[n_header].split("\t"))
        del text
        got, damage = read_xsens_ascii(path)
        if len(got.device()) != a.rows or damage.total:
            raise SystemExit(f"read back {len(got.device())} rows, damage {damage.summary()}")
        pd.testing.assert_frame_equal(got.device().data, log.device().data, check_exact=True)
        kw: dict[str, Any] = {"sep": "\t", "skiprows": n_header, "dtype": np.float64}
        if a.profile:
            profile(path)
        cases = []
        for n in (1, 2):
            tag = f"{n} core{'s' if n > 1 else ''}"
            cases += [h.call(f"trialproc read_xsens_ascii, {tag}", on_cores(n, lambda: read_xsens_ascii(path))),
                      h.call(f"pandas.read_csv (C engine), {tag}", on_cores(n, lambda: pd.read_csv(path, **kw))),
                      h.call(f"pandas.read_csv (pyarrow engine), {tag}",
                             on_cores(n, lambda: pd.read_csv(path, engine="pyarrow", **kw)))]
        rep = h.Report("bench_ascii_reader", f"Xsens ASCII reader, {a.rows} rows x {n_cols} columns, {size_mb:.0f} MB, "
                                             f"pandas {pd.__version__}")
        rep.add_runs(h.alternate(cases, rounds=a.rounds, warmup=a.warmup))
    rep.extra.update({"size_mb": size_mb, "rows": a.rows, "columns": n_cols})
    for n in (1, 2):
        tag = f"{n} core{'s' if n > 1 else ''}"
        ours = rep.stats(f"trialproc read_xsens_ascii, {tag}")
        c_eng = rep.stats(f"pandas.read_csv (C engine), {tag}")
        arrow = rep.stats(f"pandas.read_csv (pyarrow engine), {tag}")
        best = min((f"pandas.read_csv (C engine), {tag}", c_eng), (f"pandas.read_csv (pyarrow engine), {tag}", arrow),
                   key=lambda kv: kv[1].median)
        rep.row(f"ASCII reader, {a.rows / 6000:g} min at 100 Hz ({size_mb:.0f} MB), {tag}",
                f"{size_mb / ours.median:.0f} MB/s ({h.fmt_s(ours)})",
                f"`pandas.read_csv` C engine {h.fmt_s(c_eng)}, pyarrow engine {h.fmt_s(arrow)} (same columns, float64)",
                h.fmt_ratio(rep.ratio(f"trialproc read_xsens_ascii, {tag}", best[0]),
                            unit=f"x the faster ({best[0].split('(')[1].split(')')[0]})"),
                "python3 dev.py bench bench_ascii_reader")
    rep.finish()


if __name__ == "__main__":
    main()
