"""One camera through the ``video_leds`` stage's task, as its own process (a benchmark's command case).

    python bench/_led_camera.py CAMERA_ID VIDEO OUT_DIR [--decode-only | --start-only]

Runs :func:`trialproc.runner.stages.video_leds.track_camera` (what the pipeline
runs per camera: decode the fields, track the LED, write the LED stream to
``OUT_DIR/streams/``) with the stage's default options, so the process start,
the imports and the writing are counted as ffmpeg's process start is.
``--decode-only`` only iterates the fields (``iter_fields``), the decoding floor
of the same process; ``--start-only`` imports what the task imports and exits
(the process start and import cost inside every run).
"""

from __future__ import annotations

import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    camera, video, out = argv[:3]
    if "--start-only" in argv:
        import trialproc.io.streams
        import trialproc.io.video
        import trialproc.runner.stages.video_leds
        import trialproc.video.pipeline  # noqa: F401

        return 0
    if "--decode-only" in argv:
        from trialproc.io.video import iter_fields

        for _ in iter_fields(video, field_order="auto"):
            pass
        return 0
    from trialproc.runner.stages.video_leds import CameraJob, TrackParams, track_camera

    track_camera(CameraJob(camera, Path(video), "auto", Path(out), TrackParams()))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
