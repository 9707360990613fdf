"""``trialproc inspect FILE [--json]``: what is in an IMU log, and what is damaged."""

from __future__ import annotations

import argparse
import json
from typing import Any

__all__ = ["NAME", "HELP", "register", "run", "describe_log"]

NAME = "inspect"
HELP = "show the format, devices, data items, rate, time span and damage of an Xsens log"


def register(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``inspect``."""
    parser.add_argument("file", metavar="FILE", help="Xsens .txt export, .mtb/.bin Xbus log or ROS 2 .mcap bag")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    parser.add_argument("--device", default=None, help="device id to keep (multi-device logs) or to give")
    parser.add_argument("--strict", action="store_true", help="fail at the first damage instead of recovering")
    parser.add_argument("--rate-hz", type=float, default=None, metavar="HZ",
                        help="update rate of an ASCII export without SampleTimeFine and without a single rate "
                             "in its header (no rate line, or 'Update Rate: Various')")


def describe_log(log: Any, damage: Any) -> dict[str, Any]:
    """A JSON-friendly description of an :class:`XsensLog` and its :class:`Damage`."""
    import numpy as np

    devices = {}
    for key, s in log.devices.items():
        t = s.t
        dt = np.diff(t)
        # a log without a time base is indexed by sample number: no rate, a span in samples
        in_samples = s.meta.get("time_unit") == "sample"
        rate = float(1.0 / np.median(dt)) if dt.size and not in_samples else None
        devices[key] = {
            "samples": len(s),
            "rate_hz": None if rate is None else round(rate, 6),
            "time_unit": "sample" if in_samples else "s",
            "t_start_s": float(t[0]) if t.size else None,
            "t_end_s": float(t[-1]) if t.size else None,
            "duration_s": float(t[-1] - t[0]) if t.size else 0.0,
            "frame": s.frame,
            "global_frame": s.meta.get("global_frame"),
            "columns": {c: s.units[c] for c in s.data.columns},
            "nan_counts": {c: int(v) for c, v in s.data.isna().sum().items() if v},
            "not_measured": dict(s.meta.get("not_measured") or {}),
        }
    return {
        "file": str(log.path),
        "format": log.format,
        "devices": devices,
        "header": _jsonable(dict(log.header)),
        "damage": damage.to_dict(),
    }


def _jsonable(o: Any) -> Any:
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_jsonable(v) for v in o]
    if isinstance(o, str | int | float | bool) or o is None:
        return o
    if hasattr(o, "item"):
        return o.item()
    return str(o)


def _text(d: dict[str, Any]) -> str:
    lines = [f"file:    {d['file']}", f"format:  {d['format']}"]
    for key, v in d["header"].items():
        if key in ("items", "output_configuration", "skipped_topics", "topics") and v:
            vals = v if key != "output_configuration" else [f"{n} @ {r or 'max'}" for n, r in v]
            lines.append(f"{key}: " + ", ".join(str(x) for x in vals))
        elif key in ("rate_hz", "rate_text", "time_source", "master_id", "output_mode", "output_settings", "messages"):
            lines.append(f"{key}: {v}")
    for key, s in d["devices"].items():
        if s["time_unit"] == "sample":
            lines.append(f"device {key}: {s['samples']} samples, no time base (no SampleTimeFine, no single update "
                         f"rate): sample numbers {s['t_start_s']:.0f} .. {s['t_end_s']:.0f}, give --rate-hz for "
                         f"seconds; frame {s['frame']} (global {s['global_frame']})")
        else:
            rate = "?" if s["rate_hz"] is None else f"{s['rate_hz']:.3f} Hz"
            lines.append(f"device {key}: {s['samples']} samples at {rate}, t {s['t_start_s']} .. {s['t_end_s']} s "
                         f"({s['duration_s']:.3f} s), frame {s['frame']} (global {s['global_frame']})")
        lines.append("  columns: " + ", ".join(s["columns"]))
        if s["nan_counts"]:
            lines.append("  missing: " + ", ".join(f"{c} x{n}" for c, n in s["nan_counts"].items()))
        reasons: dict[str, list[str]] = {}
        for c, e in s["not_measured"].items():
            reasons.setdefault(e["reason"], []).append(f"{c} x{e['count']}")
        for reason, cols in reasons.items():
            lines.append(f"  not measured: {', '.join(cols)}: {reason}")
    dm = d["damage"]
    lines.append(f"damage:  {dm['good']} good, {dm['damaged']} damaged")
    for kind, e in dm["kinds"].items():
        lines.append(f"  {kind}: {e['count']} (first at {e['unit']} {e['first_offset']})")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Read the log, print its description; 0 when sound, 0 too when damage was recovered."""
    from ..io.imu_log import read_imu_log

    log, damage = read_imu_log(args.file, strict=args.strict, device=args.device, rate_hz=args.rate_hz)
    d = describe_log(log, damage)
    print(json.dumps(d, indent=2, sort_keys=True) if args.json else _text(d))
    return 0
