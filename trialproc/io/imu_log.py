"""One entry point for every Xsens log: sniff the content, then call the right reader.

:func:`read_imu_log` looks at the first bytes of the file (MCAP magic, an
Xbus preamble followed by a plausible header, or text) and at its
extension, and dispatches to

* :func:`trialproc.io.xsens_mtb.read_xsens_mtb` for raw Xbus streams and
  ``.mtb`` logs (MTData2, legacy MTData, Xbus Master),
* :func:`trialproc.io.mcap_bag.read_ros2_mcap` for ROS 2 MCAP bags,
* :func:`trialproc.io.xsens_ascii.read_xsens_ascii` for text exports.

Content wins over the extension (an ``.mtb`` that is really a text export is
read as text); files that are neither get an error that says what they look
like and what to do instead (the ``mne.io.read_raw`` pattern).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import FormatError, MissingInputError
from ..types import Damage, Stream
from .xsens_log import UNKNOWN_DEVICE, XsensLog, mask_not_measured
from .xsens_mtb import LegacyMode

__all__ = ["read_imu_log", "read_trial_imu", "TrialImu", "sniff_imu_log", "KINDS"]

#: what :func:`sniff_imu_log` can answer
KINDS = ("xbus", "mcap", "text")

_BINARY_EXT = {".mtb", ".bin", ".xbus", ".raw"}
_TEXT_EXT = {".txt", ".csv", ".tsv", ".dat"}
#: extensions we know and cannot read, with what to do
_HINTS = {
    ".db3": "a ROS 2 SQLite bag: convert it with `ros2 bag convert` to MCAP, or record with `-s mcap`",
    ".bag": "a ROS 1 bag: convert it to MCAP (`mcap convert in.bag out.mcap`)",
    ".mtw": "an MVN/Awinda file: export the sensor data as text from MT Manager",
    ".mvn": "an Xsens MVN file: export the segment data (MVNX or text) instead",
    ".mvnx": "an MVNX export of body segments, not raw IMU data; export the sensor data as text",
    ".xlsx": "a spreadsheet: export the data from MT Manager as tab-separated text",
    ".xls": "a spreadsheet: export the data from MT Manager as tab-separated text",
}


def sniff_imu_log(head: bytes, /) -> str | None:
    """What the first bytes of a file look like: ``"xbus"``, ``"mcap"``, ``"text"`` or None.

    Parameters
    ----------
    head : bytes
        The first few kB of the file.
    """
    if head.startswith(b"\x89MCAP"):
        return "mcap"
    if _looks_xbus(head):
        return "xbus"
    sample = head[:4096]
    if sample.startswith(b"\xef\xbb\xbf"):
        sample = sample[3:]
    if not sample:
        return None
    try:
        text = sample.decode("utf-8")
    except UnicodeDecodeError as err:
        if err.start < len(sample) - 4:  # not just a character cut at the end of the sample
            try:
                text = sample.decode("latin-1")
            except UnicodeDecodeError:
                return None
        else:
            text = sample[: err.start].decode("utf-8")
    printable = sum(ch.isprintable() or ch in "\t\r\n" for ch in text)
    return "text" if printable >= 0.97 * max(len(text), 1) else None


def _looks_xbus(head: bytes) -> bool:
    """An 0xFA preamble with a plausible bus id among the first bytes, twice in a row with the right spacing."""
    for i in range(min(len(head), 512)):
        if head[i] != 0xFA or i + 4 > len(head):
            continue
        bid = head[i + 1]
        if not (bid == 0xFF or 0x01 <= bid <= 0x20):
            continue
        n = head[i + 3]
        if n == 0xFF:
            if i + 6 > len(head):
                continue
            n = head[i + 4] << 8 | head[i + 5]
            hl = 6
        else:
            hl = 4
        end = i + hl + n + 1
        if end > len(head):
            return i == 0  # one long message at the start: trust the preamble
        if sum(head[i + 1 : end]) % 256 == 0:
            return True
    return False


def read_imu_log(
    path: str | Path,
    /,
    *,
    strict: bool = False,
    device: str | None = None,
    output_mode: LegacyMode | None = None,
    rate_hz: float | None = None,
) -> tuple[XsensLog, Damage]:
    """Read any Xsens log trialproc knows.

    Parameters
    ----------
    path : path-like
        An ASCII export (``.txt``), a binary Xbus stream or ``.mtb`` log, or a
        ROS 2 MCAP bag.
    strict : bool
        Raise :class:`FormatError` at the first damage instead of recovering.
    device : str, optional
        Binary logs and bags: device id to keep (multi-device logs) or to give
        (logs that do not name their device).
    output_mode : MTConfiguration or (mode, settings[, rate_hz]), optional
        Layout of legacy MTData when the log holds no Configuration message.
    rate_hz : float, optional
        ASCII exports: the update rate, for exports without SampleTimeFine
        whose header gives no rate (no rate line, or "Update Rate: Various");
        other logs carry their own time base and ignore it.

    Returns
    -------
    log : XsensLog
        Values a device writes for "not measured" (no GNSS fix, no valid UTC,
        all-zero placeholders) are NaN, with the reason in
        ``meta["not_measured"]`` (:func:`~trialproc.io.xsens_log.mask_not_measured`).
    damage : Damage

    Raises
    ------
    MissingInputError
        If the file does not exist.
    FormatError
        If the file is no Xsens log (with a hint naming what it looks like), or
        from the reader.
    """
    log, damage = _read_any(path, strict=strict, device=device, output_mode=output_mode, rate_hz=rate_hz)
    devices = {dev: mask_not_measured(s) for dev, s in log.devices.items()}
    return dataclasses.replace(log, devices=devices), damage


def _read_any(
    path: str | Path, /, *, strict: bool, device: str | None, output_mode: LegacyMode | None, rate_hz: float | None
) -> tuple[XsensLog, Damage]:
    p = Path(path)
    if not p.is_file():
        raise MissingInputError(p)
    ext = p.suffix.lower()
    with open(p, "rb") as fh:
        head = fh.read(8192)
    kind = sniff_imu_log(head)
    if kind == "mcap":
        from .mcap_bag import read_ros2_mcap

        return read_ros2_mcap(p, strict=strict, device=device)
    if kind == "xbus" or (kind is None and ext in _BINARY_EXT and head):
        # a binary extension with a damaged start still goes to the resyncing reader
        from .xsens_mtb import read_xsens_mtb

        return read_xsens_mtb(p, strict=strict, device=device, output_mode=output_mode)
    if kind == "text":
        from .xsens_ascii import read_xsens_ascii

        return read_xsens_ascii(p, strict=strict, rate_hz=rate_hz)
    raise FormatError(p, 0, _what_it_is(head, ext), _hint(ext, head))


@dataclass(frozen=True)
class TrialImu:
    """One ``[[imu]]`` log of a trial as the pipeline keeps it.

    Attributes
    ----------
    stream : Stream
        The named device (or the one with most samples), ``source`` the IMU's
        id; ``meta`` adds ``file``, ``format`` and ``device_id``.
    others : Mapping[str, Stream]
        The log's other single devices by device id, non-empty ones only
        (a deck-fixed MTx on the same Xbus helps the sync), ``source``
        ``"<imu id>/<device id>"``.
    damage : Damage
        What the reader recovered from.
    format : str
        The log's format (``XsensLog.format``).
    devices : tuple of str
        Every device the log holds, sorted.
    file_name : str
        The log's file name.
    """

    stream: Stream
    others: Mapping[str, Stream]
    damage: Damage
    format: str
    devices: tuple[str, ...]
    file_name: str

    def summary(self) -> dict[str, Any]:
        """Key figures for ``summary.json``: samples, rate, span, gaps, columns and the damage report."""
        from ..filters import find_gaps, sample_rate

        t = self.stream.t
        gaps, longest = find_gaps(t)
        return {
            "file": self.file_name,
            "format": self.format,
            "devices": list(self.devices),
            "samples": len(self.stream),
            "rate_hz": round(sample_rate(t), 6) if len(t) > 1 else float("nan"),
            "t_first_s": float(t[0]) if len(t) else None,
            "t_last_s": float(t[-1]) if len(t) else None,
            "gaps": gaps,
            "longest_step_s": longest,
            "columns": list(self.stream.data.columns),
            "damage": self.damage.to_dict(),
        } | ({"not_measured": dict(self.stream.meta["not_measured"])} if self.stream.meta.get("not_measured") else {})


def read_trial_imu(
    path: str | Path, /, *, imu_id: str, device: str | None = None, rate_hz: float | None = None
) -> TrialImu:
    """Read one trial IMU log: every device, the named one kept as the IMU's stream.

    Which device is the IMU's never depends on the file name: a log that
    holds one device needs no id (``device``, when given, names it if the log
    does not: old MT Software exports, renamed files); a log of several
    devices keeps ``device``, by default the one with most samples.

    Parameters
    ----------
    path : path-like
        Any log :func:`read_imu_log` reads.
    imu_id : str
        The ``[[imu]].id`` (the stream's ``source``).
    device : str, optional
        Device id to keep (case-insensitive), or the id of the only device of
        a log that does not name it.
    rate_hz : float, optional
        Update rate of an ASCII export without a time base (no
        SampleTimeFine, no or a "Various" rate line); see :func:`read_imu_log`.

    Returns
    -------
    TrialImu

    Raises
    ------
    MissingInputError, FormatError
        As :func:`read_imu_log`.
    InputError
        ``device`` is not in the log, and the log is not one unnamed device.
    """
    from ..errors import InputError

    p = Path(path)
    log, damage = read_imu_log(p, rate_hz=rate_hz)  # every device: a second, deck-fixed one helps sync
    devices = dict(log.devices)
    if device is not None:
        key = device.upper()
        if key not in devices:
            if list(devices) != [UNKNOWN_DEVICE]:
                raise InputError(f"{p}: no device {device!r} (holds {sorted(devices)}); "
                                 "set [[imu]].device to one of them")
            devices = {key: devices[UNKNOWN_DEVICE]}  # the manifest names the log's only, unnamed device
    else:
        key = max(devices, key=lambda k: len(devices[k]))
    stream = devices[key]
    frame = f"sensor:{key}" if stream.frame == f"sensor:{UNKNOWN_DEVICE}" else stream.frame
    stream = stream.replace(source=imu_id, frame=frame,
                            meta={**stream.meta, "file": p.name, "format": log.format, "device_id": key})
    others = {dev: other.replace(source=f"{imu_id}/{dev}") for dev, other in devices.items()
              if dev != key and len(other) and "/" not in dev}
    return TrialImu(stream, others, damage, log.format, tuple(sorted(devices)), p.name)


def _what_it_is(head: bytes, ext: str) -> str:
    if not head:
        return "empty file"
    if ext in _HINTS:
        return f"{ext} files are not read"
    if ext in _BINARY_EXT:
        return "no Xbus message (preamble 0xFA with a valid checksum) in the first 512 bytes"
    if ext == ".mcap":
        return "no MCAP magic at the start of the file"
    return "neither an Xsens text export, an Xbus binary log nor an MCAP bag"


def _hint(ext: str, head: bytes) -> str:
    if ext in _HINTS:
        return _HINTS[ext]
    if head.startswith(b"SQLite format 3"):
        return _HINTS[".db3"]
    if head.startswith(b"PK"):
        return "a zip/xlsx archive: unpack it or export the data as text"
    if ext in _BINARY_EXT:
        return "the file may be damaged at its start or be another binary format; try `trialproc inspect` on it"
    return "expected an MT Manager .txt export, an .mtb/.bin Xbus log or a ROS 2 .mcap bag"
