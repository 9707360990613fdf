"""Bundle adjustment: trialproc against Ceres (through pycolmap) doing the same robust recipe on the same problems.

Three 1920x1080 cameras on cabin walls (the rig of tests/photogrammetry),
300 or 3000 LED points 1.3-4.6 m away, 0.3 px image noise, clean or with 2 %
of the observations given a gross error of 5-40 px. Both tools start from the
same perturbed poses (1 deg, 3 cm) and the same points triangulated from them,
with the same fixed parameters: the intrinsics and three control points
(points every camera sees, at their true positions: the datum and the scale;
trialproc takes them as priors of 1e-7 m, Ceres as constant points). Neither
gets the wand distances (pycolmap's Python interface takes no extra residuals),
so the datum is the same for both.

The recipe, on both sides: a Huber loss at 1.345 times the robust residual
scale (the median 2-D residual over the Rayleigh median, measured at the
start), then rejection of each point's worst observation beyond 3.717 sigma
(sqrt of chi-square 2 dof at 0.999) with a least-squares solve after each
pass until nothing more is rejected, points left with one ray dropped.
trialproc runs :func:`trialproc.photogrammetry.bundle.bundle_adjust` (which
also re-estimates the scale during the robust phase, tests standardised
residuals and may re-admit an observation); the peer runs pycolmap's Ceres
bundle adjuster (``HUBER``, then ``TRIVIAL``) with the rejection between its
solves in numpy. Building pycolmap's reconstruction (cameras, images, tracks
through its Python API) is setup, outside the timing, as is nothing on
trialproc's side (its inputs are arrays).

Each solution is aligned to the truth by a similarity (the datum does not
count) and scored twice: on the points it kept, and on the points both kept.

Run: ``python3 dev.py bench bench_bundle`` (``--rounds N``; ``--aniposelib`` adds
aniposelib's scipy bundle adjustment, another recipe, for reference).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import _harness as h
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "photogrammetry"))
from conftest import make_cabin_rig  # noqa: E402

from trialproc.photogrammetry.bundle import bundle_adjust  # noqa: E402
from trialproc.photogrammetry.camera import CameraPose, project, rotation_from_rvec  # noqa: E402
from trialproc.photogrammetry.triangulate import triangulate  # noqa: E402

SIGMA_PX = 0.3
HUBER_K = 1.345
REJECT = float(np.sqrt(13.815510557964274))  # sqrt(chi2_2(0.999)) = 3.717
RAYLEIGH_MEDIAN = float(np.sqrt(2 * np.log(2)))
Solution = tuple[list[np.ndarray], list[np.ndarray], np.ndarray]


def _problem(n_points: int, gross: bool, seed: int) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    rig = make_cabin_rig(rng, n_points=n_points, noise_px=SIGMA_PX)
    uv = rig.uv.copy()
    bad = np.zeros(uv.shape[:2], bool)
    if gross:
        bad = (rng.random(uv.shape[:2]) < 0.02) & np.isfinite(uv[..., 0])
        uv[bad] += rng.choice([-1, 1], size=(bad.sum(), 2)) * rng.uniform(5, 40, size=(bad.sum(), 2))
    poses0 = [rig.poses[0]] + [
        CameraPose(rotation_from_rvec(rng.normal(scale=np.radians(1.0) / np.sqrt(3), size=3)) @ p.R_ship_from_camera,
                   p.position_m + rng.normal(scale=0.03 / np.sqrt(3), size=3))
        for p in rig.poses[1:]
    ]
    X0 = triangulate(uv, rig.models, poses0).points
    X0 = np.where(np.isfinite(X0), X0, 0.0)
    cand = np.flatnonzero(np.isfinite(uv[..., 0]).all(axis=0) & ~bad.any(axis=0))
    ref = [int(cand[0]), int(cand[cand.size // 2]), int(cand[-1])]  # control points: seen by all, no gross error
    X0[ref] = rig.points[ref]
    return {"rig": rig, "uv": uv, "bad": bad, "poses0": poses0, "X0": X0, "ref": ref}


def _similarity(A: np.ndarray, B: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """s, R, t minimising |s R A + t - B| (Umeyama 1991)."""
    ma, mb = A.mean(0), B.mean(0)
    a, b = A - ma, B - mb
    U, S, Vt = np.linalg.svd(b.T @ a)
    D = np.diag([1, 1, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    s = float(np.trace(np.diag(S) @ D) / np.sum(a**2))
    return s, R, mb - s * R @ ma


def _score(pb: dict[str, Any], sol: Solution, use: np.ndarray) -> dict[str, float]:
    """Errors after a similarity alignment on the points ``use`` (a boolean mask)."""
    R_cs, t_c, X = sol
    rig = pb["rig"]
    s, R, t = _similarity(X[use], rig.points[use])
    Xa = s * X @ R.T + t
    cen, ang = [], []
    for c in range(3):
        C = -R_cs[c].T @ t_c[c]
        cen.append(np.linalg.norm(s * R @ C + t - rig.poses[c].position_m))
        dR = (R_cs[c] @ R.T) @ rig.poses[c].R_ship_from_camera
        ang.append(np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1))))
    clean = np.isfinite(pb["uv"][..., 0]) & ~pb["bad"]
    poses = [CameraPose(R_cs[c].T, -R_cs[c].T @ t_c[c]) for c in range(3)]
    res = [pb["uv"][c, clean[c] & use] - project(X[clean[c] & use], rig.models[c], poses[c]) for c in range(3)]
    r = np.concatenate(res)
    return {"points": int(use.sum()), "rms_px": float(np.sqrt(np.mean(np.sum(r**2, axis=1)))),
            "pt_mm": 1e3 * float(np.sqrt(np.mean(np.sum((Xa[use] - rig.points[use]) ** 2, axis=1)))),
            "cam_mm": 1e3 * float(np.max(cen)), "rot_deg": float(np.max(ang))}


def run_trialproc(pb: dict[str, Any]) -> tuple[Solution, np.ndarray]:
    rig = pb["rig"]
    res = bundle_adjust(pb["uv"], rig.models, pb["poses0"], pb["X0"], sigma_px=SIGMA_PX, loss="huber",
                        loss_scale=HUBER_K, fix_camera=None,
                        reference_points={j: (rig.points[j], 1e-7) for j in pb["ref"]})
    kept = np.isfinite(res.points[:, 0]) & (res.inliers.sum(axis=0) >= 2)
    return ([p.R_camera_from_ship for p in res.poses], [p.t_camera for p in res.poses], res.points), kept


def ceres_setup(pb: dict[str, Any]) -> dict[str, Any]:
    """pycolmap's reconstruction of the problem (cameras, posed images, tracks) and its observation table."""
    import pycolmap

    rig, uv = pb["rig"], pb["uv"]
    rec = pycolmap.Reconstruction()
    for c, (m, p) in enumerate(zip(rig.models, pb["poses0"], strict=True)):
        cam = pycolmap.Camera(model="OPENCV", width=m.width, height=m.height, camera_id=c + 1,
                              params=[m.fx, m.fy, m.cx + 0.5, m.cy + 0.5, m.k1, m.k2, m.p1, m.p2])
        rec.add_camera_with_trivial_rig(cam)
        seen = np.isfinite(uv[c, :, 0])
        kp = np.where(seen[:, None], uv[c], -1e6) + 0.5  # COLMAP puts (0, 0) at the pixel corner
        img = pycolmap.Image(name=f"c{c}", keypoints=kp, camera_id=c + 1, image_id=c + 1)
        rec.add_image_with_trivial_frame(img, pycolmap.Rigid3d(pycolmap.Rotation3d(p.R_camera_from_ship), p.t_camera))
    seen_all = np.isfinite(uv[..., 0])
    pids = np.full(uv.shape[1], -1)
    for j in np.flatnonzero(seen_all.sum(0) >= 2):
        pids[j] = rec.add_point3D(pb["X0"][j], pycolmap.Track())
        for c in np.flatnonzero(seen_all[:, j]):
            rec.add_observation(int(pids[j]), pycolmap.TrackElement(int(c) + 1, int(j)))
    cc, jj = np.nonzero(seen_all & (pids >= 0)[None, :])
    return {"rec": rec, "pids": pids, "obs_c": cc, "obs_j": jj, "alive": np.ones(cc.size, bool), "pb": pb}


def _ceres_solve(st: dict[str, Any], loss: Any, scale: float) -> None:
    import pycolmap

    rec, pb = st["rec"], st["pb"]
    opts = pycolmap.BundleAdjustmentOptions()
    opts.refine_focal_length = opts.refine_principal_point = opts.refine_extra_params = False
    opts.print_summary = False
    opts.ceres.loss_function_type = loss
    opts.ceres.loss_function_scale = scale
    opts.ceres.solver_options.function_tolerance = 1e-10
    config = pycolmap.BundleAdjustmentConfig()
    for c in range(3):
        config.add_image(c + 1)
        config.set_constant_cam_intrinsics(c + 1)
    for j in pb["ref"]:
        config.add_constant_point(int(st["pids"][j]))
    pycolmap.create_default_bundle_adjuster(opts, config, rec).solve()


def _ceres_residuals(st: dict[str, Any]) -> np.ndarray:
    """2-D residual (px) of every observation still in the reconstruction (NaN for removed ones)."""
    rec, pb, cc, jj = st["rec"], st["pb"], st["obs_c"], st["obs_j"]
    r = np.full(cc.size, np.nan)
    for c in range(3):
        sel = np.flatnonzero((cc == c) & st["alive"])
        X = np.array([rec.point3D(int(st["pids"][j])).xyz for j in jj[sel]])
        img = rec.image(c + 1)
        uv = rec.camera(c + 1).img_from_cam(img.cam_from_world() * X) - 0.5
        r[sel] = np.linalg.norm(uv - pb["uv"][c, jj[sel]], axis=1)
    return r


def _ceres_reject(st: dict[str, Any], r: np.ndarray) -> bool:
    """Remove each point's worst observation beyond REJECT sigma; True if any was removed."""
    scale = float(np.nanmedian(r)) / RAYLEIGH_MEDIAN
    bad = np.flatnonzero(r > REJECT * scale)
    if not bad.size:
        return False
    worst = bad[np.argsort(-r[bad])]
    _, first = np.unique(st["obs_j"][worst], return_index=True)
    rec, pids = st["rec"], st["pids"]
    for k in worst[first]:
        j = st["obs_j"][k]
        if j in st["pb"]["ref"] or not rec.exists_point3D(int(pids[j])):
            continue
        two_left = (st["alive"] & (st["obs_j"] == j)).sum() <= 2
        rec.delete_observation(int(st["obs_c"][k]) + 1, int(j))  # deletes the point when it had two rays
        st["alive"][st["obs_j"] == j if two_left else k] = False
    return True


def run_ceres(st: dict[str, Any]) -> tuple[Solution, np.ndarray]:
    """The same recipe on Ceres: Huber at 1.345 robust sigma, then reject and least squares until stable."""
    import pycolmap

    r0 = _ceres_residuals(st)
    _ceres_solve(st, pycolmap.LossFunctionType.HUBER, HUBER_K * float(np.nanmedian(r0)) / RAYLEIGH_MEDIAN)
    for _ in range(10):
        if not _ceres_reject(st, _ceres_residuals(st)):
            break
        _ceres_solve(st, pycolmap.LossFunctionType.TRIVIAL, 1.0)
    rec, pids = st["rec"], st["pids"]
    R = [np.asarray(rec.image(c + 1).cam_from_world().rotation.matrix()) for c in range(3)]
    t = [np.asarray(rec.image(c + 1).cam_from_world().translation).ravel() for c in range(3)]
    X = np.full((pids.size, 3), np.nan)
    for j in np.flatnonzero(pids >= 0):
        if rec.exists_point3D(int(pids[j])):
            X[j] = rec.point3D(int(pids[j])).xyz
    return (R, t, X), np.isfinite(X[:, 0])


def run_aniposelib(pb: dict[str, Any]) -> tuple[Solution, np.ndarray]:
    from aniposelib.cameras import Camera, CameraGroup

    rig = pb["rig"]
    cams = [Camera(matrix=m.K, dist=m.dist, size=m.size, rvec=p.rvec, tvec=p.t_camera)
            for m, p in zip(rig.models, pb["poses0"], strict=True)]
    group = CameraGroup(cams)
    group.bundle_adjust(pb["uv"].astype(np.float64), loss="huber", threshold=1.0, only_extrinsics=True,
                        verbose=False, ftol=1e-8)
    R = [rotation_from_rvec(np.asarray(c.get_rotation()).ravel()) for c in group.cameras]
    t = [np.asarray(c.get_translation(), dtype=np.float64).ravel() for c in group.cameras]
    X = np.asarray(group.triangulate(pb["uv"]), dtype=np.float64)  # aniposelib does not return adjusted points
    return (R, t, X), np.isfinite(X[:, 0])


def _bench_case(rep: h.Report, n: int, gross: bool, a: Any) -> None:
    pb = _problem(n, gross, seed=11)
    data = f"3 x {n}, {'2 % gross' if gross else 'clean'}"
    sols = {"trialproc": run_trialproc(pb), "ceres": run_ceres(ceres_setup(pb))}
    cases = [h.call("trialproc bundle_adjust", lambda: run_trialproc(pb)),
             h.call("Ceres (pycolmap), same recipe", run_ceres, setup=lambda: ceres_setup(pb))]
    if a.aniposelib:
        sols["aniposelib"] = run_aniposelib(pb)
        cases.append(h.call("aniposelib (scipy, Huber, no rejection)", lambda: run_aniposelib(pb)))
    rep.add_runs(h.alternate(cases, rounds=a.rounds, warmup=a.warmup), group=data)
    common = sols["trialproc"][1] & sols["ceres"][1]
    scores = {k: {"kept": _score(pb, sol, kept), "common": _score(pb, sol, common)} for k, (sol, kept) in sols.items()}
    rep.extra[data] = scores
    tp, ce = rep.stats(f"{data}: trialproc bundle_adjust"), rep.stats(f"{data}: Ceres (pycolmap), same recipe")
    st, sc = scores["trialproc"], scores["ceres"]
    rep.row(f"bundle adjustment, {data}",
            f"{h.fmt_s(tp, scale=1e3, unit='ms', digits=1)}; {st['kept']['points']} points kept at "
            f"{st['kept']['pt_mm']:.2f} mm, {st['common']['pt_mm']:.2f} mm on the common {st['common']['points']}",
            f"Ceres same recipe {h.fmt_s(ce, scale=1e3, unit='ms', digits=1)}; {sc['kept']['points']} kept at "
            f"{sc['kept']['pt_mm']:.2f} mm, {sc['common']['pt_mm']:.2f} mm on the common",
            h.fmt_ratio(rep.ratio(f"{data}: trialproc bundle_adjust", f"{data}: Ceres (pycolmap), same recipe"),
                        unit="x Ceres' time"),
            "python3 dev.py bench bench_bundle")


def main() -> None:
    ap = h.options(__doc__, rounds=5)
    ap.add_argument("--aniposelib", action="store_true", help="also time aniposelib (slow; another recipe)")
    a = ap.parse_args()
    import pycolmap

    rep = h.Report("bench_bundle", f"bundle adjustment, same recipe against Ceres (pycolmap {pycolmap.__version__})")
    for n in (300, 3000):
        for gross in (False, True):
            _bench_case(rep, n, gross, a)
    rep.finish()


if __name__ == "__main__":
    main()
