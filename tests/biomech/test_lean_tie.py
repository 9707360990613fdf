"""The camera-to-IMU tie by the subject's lean: a swaying subject seen by three cameras and by two MTx, with truth."""

from __future__ import annotations

import numpy as np
import pytest

from trialproc.biomech.angles import sway_basis
from trialproc.biomech.lean_tie import LeanTie, LeanTieOptions, tie_by_lean
from trialproc.errors import ParameterError
from trialproc.photogrammetry.bundle import BundleResult
from trialproc.photogrammetry.camera import CameraModel, CameraPose, project
from trialproc.photogrammetry.exterior import ExteriorResult
from trialproc.photogrammetry.timing import ClockShift, SwitchTie
from trialproc.types import ClockMap, Stream

IDS = ("c0", "c1", "c2")
ANKLE = np.array([2.0, 1.8, 0.2])
FACING = "port"
#: the cameras' fields are really 3 ms later than their clocks (after the switch tie) say
LATE_S = 0.003
#: the person IMU's device clock runs 1.5 s behind the trial clock
PERSON = ClockMap(1.5, 1.0)
OPTIONS = LeanTieOptions(min_samples=100, max_lag_s=0.04, max_sigma_s=0.002)


def gamma(t: np.ndarray) -> np.ndarray:
    """The subject's true lean, rad (a few degrees of sway)."""
    return 0.04 * np.sin(2 * np.pi * 0.31 * t) + 0.02 * np.sin(2 * np.pi * 0.73 * t + 1.0)


def cameras() -> tuple[list[CameraModel], list[CameraPose]]:
    centres = np.array([[0.0, -0.5, 2.0], [4.0, -0.3, 2.1], [2.0, 4.5, 2.2]])
    model = CameraModel(1920, 1080, 1400.0, 1400.0, 962.0, 538.0, k1=-0.12, k2=0.03)
    return [model] * 3, [CameraPose.look_at(c, ANKLE + [0, 0, 0.8]) for c in centres]


#: six switch hits over three cameras, their spread about the mean 0.6 ms
SWITCH = SwitchTie((0.002, -0.002, 0.001, -0.001, 0.0, 0.0), 0.0, 0.0006)


def exterior(switch: SwitchTie = SWITCH) -> ExteriorResult:
    models, poses = cameras()
    bundle = BundleResult(poses, np.zeros((0, 3)), np.zeros((0, 0)), np.zeros((3, 0, 2)), 0.1, 1, True, "", 0,
                          np.zeros((0, 3)), models=models)
    shifts = {c: ClockShift(0.0, 0.0, 10.0) for c in IDS}
    return ExteriorResult(IDS, bundle, (), {}, np.zeros(0), np.zeros((3, 0, 2)), shifts, switch, ())


def led_tracks(duration_s: float = 20.0, *, height_m: float = 1.0) -> dict[str, Stream]:
    """The subject's LED at ``height_m`` above the ankle, leaning by gamma, seen LATE_S after each field's time."""
    d, _, n = sway_basis(FACING)
    models, poses = cameras()
    tracks = {}
    for k, cid in enumerate(IDS):
        t = np.arange(1.0, duration_s, 0.02) + 0.005 * k
        g = gamma(t + LATE_S)[:, None]
        X = ANKLE + height_m * (np.sin(g) * d + np.cos(g) * n)
        uv = project(X, models[k], poses[k])
        tracks[cid] = Stream.from_arrays(t, {"t_device": t, "x": uv[:, 0], "y": uv[:, 1]},
                                         {"t_device": "s", "x": "px", "y": "px"}, frame=f"image:{cid}", source=cid)
    return tracks


def imus(duration_s: float = 21.0) -> tuple[Stream, Stream]:
    """The person's MTx rolls with gamma (its own 100 Hz clock); the deck MTx sits still."""
    tau = np.arange(0.0, duration_s, 0.01) - PERSON.offset_s
    g = gamma(PERSON.to_trial(tau))
    z = np.zeros_like(tau)
    units = {"roll": "rad", "pitch": "rad", "yaw": "rad"}
    person = Stream.from_arrays(tau, {"roll": g, "pitch": z, "yaw": z + 0.3}, units, frame="xsens-global",
                                source="person")
    deck = Stream.from_arrays(tau, {"roll": z, "pitch": z, "yaw": z + 0.3}, units, frame="xsens-global",
                              source="deck")
    return person, deck


def test_the_lean_finds_the_cameras_late_and_weighs_the_switch() -> None:
    person, deck = imus()
    ext = exterior()
    tie = tie_by_lean(ext, led_tracks(), person, deck, PERSON, ankle_m=ANKLE, facing=FACING, options=OPTIONS,
                      deck_id="00300A03")
    assert tie.used and tie.source == "person MTx relative to deck MTx 00300A03"
    # gamma from video at t is the MTx's lean at t + 3 ms: the video lags by -3 ms
    assert tie.lag_s == pytest.approx(-LATE_S, abs=2e-5) and tie.correlation > 0.99 and tie.n_samples > 800
    var_switch = 0.01**2 / 12 / 2 + 0.0006**2  # 100 Hz samples, 6 hits over 3 cameras, the cameras' spread
    assert tie.switch_sigma_s == pytest.approx(np.sqrt(var_switch))
    assert tie.weight == pytest.approx(var_switch / (var_switch + tie.sigma_s**2))
    assert tie.step_s == pytest.approx(-tie.weight * tie.lag_s) and tie.step_s == pytest.approx(LATE_S, abs=3e-5)
    assert all(tie.shifts[c].offset_s == pytest.approx(tie.step_s) for c in IDS)
    s = tie.summary()
    assert s["used"] is True and s["correction_ms"] == pytest.approx(1e3 * tie.step_s) and s["n"] == tie.n_samples


def _wander(rng: np.random.Generator, n: int, sd: float, tau_s: float, dt: float = 0.01) -> np.ndarray:
    """A slowly wandering error (first-order Gauss-Markov, ``sd`` stationary, correlation time ``tau_s``)."""
    a = np.exp(-dt / tau_s)
    e = np.empty(n)
    e[0] = rng.normal(0, sd)
    w = rng.normal(0, sd * np.sqrt(1 - a * a), n)
    for k in range(1, n):
        e[k] = a * e[k - 1] + w[k]
    return e


def test_the_lean_s_sigma_counts_the_mtx_orientation_wandering() -> None:
    """The MTx orientation's error wanders (0.15 deg, 2 s): the lean's residual is correlated in time.

    Over 12 draws the delay's z RMS is near 1; an independent-residual sigma was several times too small
    (on synthetic trials the delay came 6-13 ms off against 1-2 ms stated).
    """
    rng = np.random.default_rng(3)
    ext, tracks = exterior(), led_tracks()
    z = []
    for _ in range(12):
        person, deck = imus()
        roll = person.column("roll") + _wander(rng, person.t.size, np.radians(0.15), 2.0)
        person = person.with_columns({"roll": roll}, {"roll": "rad"})
        tie = tie_by_lean(ext, tracks, person, deck, PERSON, ankle_m=ANKLE, facing=FACING,
                          options=LeanTieOptions(100, 0.04, 1.0))
        z.append((tie.lag_s + LATE_S) / tie.sigma_s)
    assert 0.5 < np.sqrt(np.mean(np.square(z))) < 1.6 and np.max(np.abs(z)) < 3.5


def test_an_undetermined_switch_spread_counts_as_none() -> None:
    person, deck = imus()
    one = tie_by_lean(exterior(SwitchTie((0.002,), -0.002, float("nan"))), led_tracks(), person, deck, PERSON,
                      ankle_m=ANKLE, facing=FACING, options=OPTIONS)
    assert one.used and one.switch_sigma_s == pytest.approx(0.01 / np.sqrt(12)) and np.isfinite(one.step_s)


def test_reasons_to_keep_the_switch_tie() -> None:
    person, deck = imus()
    ext, tracks = exterior(), led_tracks()
    kw = {"ankle_m": ANKLE, "facing": FACING, "options": OPTIONS}
    cases = [
        (tie_by_lean(ext, tracks, None, None, None, **kw), "no person IMU"),
        (tie_by_lean(ext, tracks, person, None, PERSON, **kw), "no second (deck) MTx in the person IMU's log"),
        # an LED 2 m above the ankle is not the subject's (the wand, a fixed LED)
        (tie_by_lean(ext, led_tracks(height_m=2.0), person, deck, PERSON, **kw),
         "the subject's LED seen at 0 instants (< 100)"),
        (tie_by_lean(ext, tracks, person, deck, PERSON, ankle_m=ANKLE, facing=FACING,
                     options=LeanTieOptions(100, 0.04, 1e-7)), "too uncertain (sigma "),
    ]
    for tie, why in cases:
        assert not tie.used and tie.why.startswith(why) and tie.step_s == 0.0
        assert tie.shifts == ext.shifts and tie.summary()["why"] == tie.why
    # the IMU record ends before the video begins: refine_lag says why
    short = Stream.from_arrays(person.t[:80], {k: person.data[k].to_numpy()[:80] for k in person.data},
                               dict(person.units), frame=person.frame, source="person")
    tie = tie_by_lean(ext, tracks, short, deck, PERSON, **kw)
    assert not tie.used and "barely overlap" in tie.why and tie.source and tie.shifts == ext.shifts


def test_options_are_checked() -> None:
    with pytest.raises(ParameterError, match="lean_min_samples: must be at least 2, got 1"):
        LeanTieOptions(1, 0.04, 0.002)
    with pytest.raises(ParameterError, match="lean_max_lag_s: must be finite and > 0"):
        LeanTieOptions(100, 0.0, 0.002)
    with pytest.raises(ParameterError, match="lean_max_sigma_s: must be finite and > 0"):
        LeanTieOptions(100, 0.04, -1.0)
    assert LeanTie().summary() == {"used": False}
