"""The shipped pipelines' parameters reach the library functions they are meant for."""

from __future__ import annotations

import numpy as np

from trialproc.biomech.angles import check_inverted_pendulum, gamma_from_led
from trialproc.runner.pipeline import load_pipeline
from trialproc.runner.stage import parse_params
from trialproc.runner.table import STAGES


def test_quiet_standing_pendulum_thresholds_are_usable() -> None:
    p = load_pipeline("quiet_standing")
    assert p.stages.index("static_com") < p.stages.index("angles")
    chk = parse_params(STAGES["angles"].params, p.params.get("angles"), where=p.path, prefix="params.angles")
    g = gamma_from_led(np.array([[0.0, 0.0, 1.0], [0.0, 0.05, 1.0]]), (0.0, 0.0, 0.0), facing="forward")
    res = check_inverted_pendulum(g, max_out_of_plane_rad=np.deg2rad(chk.max_out_of_plane_deg),
                                  max_height_change_m=chk.max_height_change_m)
    assert res.holds.tolist() == [True, False]  # 0.05 m sideways at 1 m is 2.9 deg > 2 deg
