"""Body stages: the subject's lean angles, the postural model against them, and MIIs.

* ``angles``: gamma (lean from the deck normal) from the triangulated LED at
  CoM height, alpha (lean from the vertical) from the person's MTx, phi (the
  deck's tilt in the sway plane) from the ship IMU; alpha = gamma + phi is
  checked and its residual reported (DESIGN.md conventions, thesis 5.5.3).
* ``posture``: the thesis' model driven by the measured deck motion at the
  ankle, compared with the measured alpha, and (optionally) fitted to it.
* ``mii``: Graham's estimators on the deck motion at the subject, the risk
  level, and the comparison of Graham, Boccadamo and the active model with
  the interruptions seen in the measured alpha.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...manifest import Manifest
from ...types import Stream
from ..stage import Stage, StageContext, StageOutput

__all__ = ["angles_stage", "posture_stage", "mii_stage", "AnglesParams"]


@dataclass(frozen=True)
class AnglesParams:
    """``[params.angles]``: :func:`trialproc.biomech.angles.check_inverted_pendulum`."""

    #: the CoM may leave the sway plane by this much, deg
    max_out_of_plane_deg: float = 2.0
    #: the LED's height may change by this much, m
    max_height_change_m: float = 0.03

Array = NDArray[np.float64]


def angles_stage(ctx: StageContext) -> StageOutput:
    """gamma from video, alpha from the MTx, phi from the deck; the alpha = gamma + phi residual."""
    from ...biomech import alpha_from_imu, check_alpha_gamma_phi, gamma_from_led, phi_from_ship_attitude
    from ...biomech.angles import check_inverted_pendulum
    from ...biomech.subject_led import subject_led_segment
    from ...io.streams import read_stream, write_stream

    m = ctx.manifest
    facing = m.subject.facing
    out = StageOutput()
    summary: dict[str, Any] = {"facing": facing}
    deck = read_stream(ctx.upstream["deck_motion"].files["ship_at_subject_unfiltered"])
    person = m.imu("person") if any(i.id == "person" for i in m.imus) else None
    alpha = None
    if person is not None and "sync" in ctx.upstream and ctx.upstream["sync"].status != "skipped":
        from ...imu.kinematics import R_enu_from_global

        p = read_stream(ctx.upstream["sync"].files["imu_person_trial"])
        # the ship's heading (ENU, from the ship IMU) in the person IMU's own global frame
        R = R_enu_from_global(str(p.meta.get("global_frame", "ENU")))
        yaw = np.interp(p.t, deck.t, np.unwrap(deck.column("yaw"))) - np.arctan2(R[1, 0], R[0, 0])
        alpha = alpha_from_imu(p, facing=facing, R_body_from_sensor=np.asarray(person.R_ship_from_sensor),
                               ship_yaw=yaw)
        out.files["alpha_measured"] = write_stream(alpha.replace(source="angles:alpha"),
                                                   m.out_dir / "streams" / "alpha_measured.parquet")
    phi = Stream.from_arrays(deck.t, {"phi": phi_from_ship_attitude(deck.column("roll"), deck.column("pitch"),
                                                                    facing=facing)}, {"phi": "rad"},
                             frame=f"sway:{facing}", source="angles:phi")
    out.files["phi"] = write_stream(phi, m.out_dir / "streams" / "phi.parquet")
    if "triangulate" in ctx.upstream and ctx.upstream["triangulate"].status != "skipped":
        pts = read_stream(ctx.upstream["triangulate"].files["points3d_led"])
        ankle = np.asarray(m.subject.ankle_position_m)
        sel = subject_led_segment(pts, ankle)
        if sel.sum() >= 10:
            led = pts.replace(data=pts.data[sel])
            gamma = gamma_from_led(led.select(["x", "y", "z"]), tuple(float(v) for v in ankle), facing=facing)
            out.files["gamma_video"] = write_stream(gamma.replace(source="angles:gamma"),
                                                    m.out_dir / "streams" / "gamma_video.parquet")
            out.files["points3d_subject"] = write_stream(led, m.out_dir / "streams" / "points3d_subject.parquet")
            summary["subject_led"] = {"n": int(sel.sum()), "t_first_s": float(led.t[0]), "t_last_s": float(led.t[-1])}
            # the LED is worn off the sway plane (on the hip, towards the cameras): its constant out-of-plane
            # angle is where it sits, only a change of it is a lean out of the plane
            oop = gamma.column("out_of_plane")
            lean = gamma.with_columns({"out_of_plane": oop - np.nanmedian(oop)}, {"out_of_plane": "rad"})
            pend = check_inverted_pendulum(
                lean, max_out_of_plane_rad=np.radians(ctx.params.max_out_of_plane_deg),
                max_height_change_m=ctx.params.max_height_change_m)
            summary["pendulum"] = {"flagged": bool(not np.all(pend.holds)),
                                   "fraction_holding": float(np.mean(pend.holds)),
                                   "led_offset_rad": float(np.nanmedian(oop)),
                                   "max_out_of_plane_rad": float(np.nanmax(np.abs(lean.column("out_of_plane"))))}
            if alpha is not None:
                a = np.interp(gamma.t, alpha.t, alpha.column("alpha"), left=np.nan, right=np.nan)
                f = np.interp(gamma.t, phi.t, phi.column("phi"), left=np.nan, right=np.nan)
                ok = np.isfinite(a) & np.isfinite(f)
                res = check_alpha_gamma_phi(a[ok], gamma.column("gamma")[ok], f[ok])
                summary["alpha_gamma_phi"] = {"rms_rad": float(res.rms), "mean_rad": float(res.mean),
                                              "max_abs_rad": float(res.max_abs), "n": int(res.n)}
        else:
            summary["subject_led"] = {"n": 0, "note": "no stretch of LED points looks like the subject's LED"}
    out.summary = summary
    return out


def _body(m: Manifest, ctx: StageContext) -> Any:
    from ...posture import anthropometry

    com = m.subject.com_height_m
    st = ctx.upstream.get("static_com")
    if com is None and st is not None and st.status != "skipped":
        com = st.summary.get("com_height_m")
    return anthropometry(m.subject.mass_kg, m.subject.height_m, com_height_m=com)


def _bandpassed(s: Stream, m: Manifest, column: str) -> Stream:
    from ...filters import bandpass

    lo, hi = m.processing.band_hz
    return bandpass(s.select([column]), low_hz=lo, high_hz=hi, method=m.processing.filter)


def posture_stage(ctx: StageContext) -> StageOutput:
    """Simulate the model on the measured deck motion; compare with (and fit to) the measured alpha."""
    from ...io.streams import read_stream, write_stream
    from ...posture import design_controller, identify_posture, simulate_posture, sway_inputs
    from ...validation.compare import compare_signals

    m = ctx.manifest
    body = _body(m, ctx)
    deck = read_stream(ctx.upstream["deck_motion"].files["ship_at_subject"])
    ok = np.isfinite(deck.data[["roll", "pitch", "acc_x", "acc_y", "acc_z"]].to_numpy()).all(1)
    inputs = sway_inputs(deck.replace(data=deck.data[ok]), facing=m.subject.facing)
    md = m.model
    design = design_controller(body, wn=md.wn, zeta=md.zeta, third_pole=md.third_pole, ff_kp_frac=md.ff_kp_frac,
                               ff_kd_frac=md.ff_kd_frac)
    observer = None if md.observer == "none" else md.observer
    sim = simulate_posture(inputs, body, design, observer=observer, alpha_ref=md.alpha_ref, delay_s=md.delay_s)
    out = StageOutput()
    out.files["simulation"] = write_stream(sim.to_stream().replace(source="posture:design"),
                                           m.out_dir / "streams" / "simulation.parquet")
    summary: dict[str, Any] = {"body": body.to_dict(), "gains": {"K_P": design.K_P, "K_D": design.K_D,
                                                                  "K_I": design.K_I, "K_Pff": design.K_Pff,
                                                                  "K_Dff": design.K_Dff},
                               "observer": md.observer}
    alpha_file = ctx.upstream["angles"].files.get("alpha_measured") if "angles" in ctx.upstream else None
    if alpha_file is not None:
        meas = _bandpassed(read_stream(alpha_file), m, "alpha")
        t = sim.t
        y = np.interp(t, meas.t, meas.column("alpha"), left=np.nan, right=np.nan)
        dt = float(np.median(np.diff(t)))
        summary["agreement"] = compare_signals(y, sim.outputs["alpha"], dt=dt).to_dict()
        if md.identify:
            keep = np.isfinite(y)
            target = Stream.from_arrays(t[keep], {"alpha": y[keep]}, {"alpha": "rad"}, frame=inputs.frame,
                                        source="alpha band-passed")
            ident = identify_posture(target, inputs, body, observer=observer, alpha_ref=md.alpha_ref)
            summary["identification"] = {
                "parameters": [{"name": k, "value": float(v), "sigma": float(ident.std.get(k, float("nan"))),
                                "identifiable": k not in ident.not_identifiable} for k, v in ident.params.items()],
                "rmse": float(ident.rmse), "fit_percent": float(ident.fit_percent), "success": bool(ident.success),
                "not_identifiable": list(ident.not_identifiable)}
            out.files["simulation_identified"] = write_stream(
                ident.simulation.to_stream().replace(source="posture:identified"),
                m.out_dir / "streams" / "simulation_identified.parquet")
    out.summary = summary
    return out


def mii_stage(ctx: StageContext) -> StageOutput:
    """MII counts and rates of every estimator, the risk level, and the model comparison."""
    from ...io.streams import read_stream
    from ...validation.criteria import mii_risk_level
    from ...validation.mii import FACING_RAD, MIIParameters, count_mii
    from ...validation.mii_compare import compare_mii

    m = ctx.manifest
    body = _body(m, ctx)
    deck = read_stream(ctx.upstream["deck_motion"].files["ship_at_subject"])
    params = MIIParameters(height_m=body.com_height, mu_s=m.mii.mu, b_over_h=m.mii.b_over_h,
                           d_over_h=m.mii.d_over_h, facing_rad=FACING_RAD[m.subject.facing])
    counts = count_mii(deck, params=params)
    table = []
    for name, e in counts.estimators.items():
        table.append({"model": "Graham", "estimator": name, "count": len(e.times),
                      "per_minute": float(len(e.times) / (e.duration_s / 60.0)) if e.duration_s > 0 else 0.0,
                      "risk": mii_risk_level(len(e.times) / (e.duration_s / 60.0)).name if e.duration_s else ""})
    merged = counts.merged()
    dur_min = counts.duration_s / 60.0
    summary: dict[str, Any] = {"table": table, "graham_per_minute": float(len(merged) / dur_min) if dur_min else 0.0,
                               "graham_risk": mii_risk_level(len(merged) / dur_min).name if dur_min else "",
                               "notes": [f"subject CoM height {body.com_height:.3f} m; mu {m.mii.mu}, b/h "
                                         f"{m.mii.b_over_h}, d/h {m.mii.d_over_h}"]}
    alpha_file = ctx.upstream["angles"].files.get("alpha_measured") if "angles" in ctx.upstream else None
    if alpha_file is not None:
        comp = compare_mii(deck, params=params, alpha=read_stream(alpha_file))
        summary["comparison"] = comp.to_dict()
        summary["observed"] = int(len(comp.observed_times))
    out = StageOutput(summary=summary)
    return out


STAGES = (
    Stage("angles", angles_stage, params=AnglesParams, needs=("deck_motion", "sync", "triangulate")),
    Stage("posture", posture_stage, needs=("deck_motion", "angles", "static_com")),
    Stage("mii", mii_stage, needs=("deck_motion", "angles", "static_com")),
)
