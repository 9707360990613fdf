"""The identification on synthetic trials of known truth: right values, honest sigmas (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

from trialproc.manifest import ModelInfo
from trialproc.posture import anthropometry
from trialproc.posture.trial import analyse_posture
from trialproc.validation.posture_honesty import (
    TruthModel,
    slowest_decay,
    synthetic_lean_case,
    z_table,
    z_table_lines,
)


def _fit(seed: int, duration_s: float, truth: TruthModel) -> list[tuple[str, float | None, float | None]]:
    case = synthetic_lean_case(seed, duration_s=duration_s, truth=truth)
    res = analyse_posture(case.deck, case.body, facing=case.facing, model=ModelInfo(), measured_alpha=case.alpha,
                          band_hz=case.band_hz)
    assert res.identification is not None
    rows = []
    for e in res.identification.estimates():
        if e["name"] in ("wn", "zeta", "delay_s"):
            err = None if e["value"] is None else e["value"] - getattr(truth, e["name"])
            rows.append((e["name"], err, e["sigma"]))
            if e["name"] != "delay_s" and err is not None:
                rows.append((e["name"] + "_rel", err / getattr(truth, e["name"]), None))
    return rows


def _check(rows: list[tuple[str, float | None, float | None]], per_quantity: tuple[float, float]) -> None:
    table = z_table(rows)
    for name in ("wn", "zeta", "delay_s"):
        row = table[name]
        assert row["n_without_value"] == 0 and row["n_sigma_zero"] == 0, (name, row)
        assert per_quantity[0] <= row["z_rms"] <= per_quantity[1], (name, row)
        assert row["max_abs_z"] < 3.5, (name, row)
    pooled = z_table([("all", e, s) for k, e, s in rows if not k.endswith("_rel")])["all"]
    assert 0.5 <= pooled["z_rms"] <= 1.5, pooled
    # the accuracy of issue 15 (wn and zeta within 5 %, the delay within 10 ms) as RMS over the trials; a single
    # short trial may miss it, and its sigma then says so (the z above)
    assert table["delay_s"]["error_rms"] < 0.010
    assert table["wn_rel"]["error_rms"] < 0.05 and table["zeta_rel"]["error_rms"] < 0.05


def test_z_table_counts_what_it_is_given():
    rows = [("a", 1.0, 1.0), ("a", -3.0, 1.0), ("a", 0.5, 0.25), ("a", None, None), ("b", 0.0, 0.0), ("c", 0.2, None),
            ("d", 3.2, 1.0), ("d", 3.6, 1.0), ("d", 0.1, 1.0), ("d", 0.0, 1.0)]
    t = z_table(rows)
    assert t["d"]["share_beyond_3"] == 0.5 and t["d"]["share_beyond_3_5"] == 0.25
    assert z_table_lines(t)[0].split() == ["quantity", "n", "error", "RMS", "z", "RMS", "max|z|", ">3", ">3.5", "no",
                                           "value", "sigma", "0"]
    assert t["a"]["n"] == 3 and t["a"]["n_without_value"] == 1
    assert t["a"]["z_rms"] == pytest.approx(np.sqrt((1 + 9 + 4) / 3)) and t["a"]["max_abs_z"] == 3.0
    assert t["a"]["share_beyond_3"] == 0.0 and t["a"]["error_rms"] == pytest.approx(np.sqrt((1 + 9 + 0.25) / 3))
    assert t["b"]["n_sigma_zero"] == 1 and np.isnan(t["b"]["z_rms"])
    assert t["c"]["error_rms"] == pytest.approx(0.2) and np.isnan(t["c"]["z_rms"]) and t["c"]["n_without_value"] == 0


def test_a_delayed_subject_is_identified_with_honest_sigmas():
    # the synthetic subject of the sample trials (60 ms delay) on five 40 s trials the other tests never use;
    # held at 0, the delay would put zeta 40 % low with |z| near 100
    rows = [r for seed in (101, 102, 103, 104, 105) for r in _fit(seed, 40.0, TruthModel())]
    # 5 z per quantity scatter by about 0.3 in their RMS, 15 pooled by 0.2
    _check(rows, (0.35, 2.0))


@pytest.mark.slow
def test_honest_sigmas_across_durations_delays_and_subjects():
    rng = np.random.default_rng(15)
    rows = []
    body = anthropometry(77.3, 1.754)
    for i in range(12):
        truth = TruthModel(wn=float(rng.uniform(1.9, 2.7)), zeta=float(rng.uniform(0.8, 1.1)),
                           delay_s=float(rng.uniform(0.0, 0.2)))
        if slowest_decay(truth, body) < 0.2:
            continue  # barely stable: no standing subject
        rows += _fit(200 + i, float(rng.uniform(40.0, 120.0)), truth)
    _check(rows, (0.5, 1.5))
