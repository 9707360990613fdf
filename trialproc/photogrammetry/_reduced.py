"""The reduced camera system of the bundle adjustment (internal to :mod:`.bundle`).

Unknowns are split into *global* ones (camera pose perturbations and refined
intrinsics, ``gidx``; then points tied by known distances, ``pidx``) and
*local* points (``lidx``), eliminated with their 3x3 blocks. A camera block
has 15 slots: left rotation perturbation (3), translation of ``X_c = R X + t``
(3), intrinsics in :data:`~.camera.INTRINSIC_NAMES` order (9); ``-1`` marks a
slot held fixed. Local points couple only with camera parameters, so ``W`` has
one row block per camera parameter (``n_cam_params``), never per tied point.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .camera import project_with_jacobians, rotation_from_rvec

__all__: list[str] = []

Array = NDArray[np.float64]
State = tuple[Array, Array, Array, Array]  # R (nc,3,3), t (nc,3), q (nc,9), X (np,3)


@dataclass
class Problem:
    """Index bookkeeping and observations of one adjustment."""

    cam: NDArray[np.intp]          # (m,) camera of each observation
    pt: NDArray[np.intp]           # (m,) point of each observation
    uv: Array                      # (m, 2)
    w: Array                       # (m,) inlier mask as float (0/1)
    gidx: NDArray[np.intp]         # (n_cams, 15) global index of each camera parameter or -1
    pidx: NDArray[np.intp]         # (n_points,) global index of a distance-tied point or -1
    lidx: NDArray[np.intp]         # (n_points,) local index or -1
    n_cam_params: int
    n_global: int
    n_local: int
    dists: list[tuple[int, int, float, float]]
    refs: dict[int, tuple[Array, float]]
    q_prior: Array                 # (n_cams, 9)
    q_sigma: Array                 # (n_cams, 9) inf = no prior
    sigma_px: float
    groups: list[NDArray[np.intp]]  # per component size g: (n_comp, 3 g) global columns of distance-tied points
    pidx_sorted_pts: NDArray[np.intp] = field(init=False)
    pidx_sorted_cols: NDArray[np.intp] = field(init=False)
    slots: NDArray[np.intp] = field(init=False)   # camera slots (of 15) that any camera adjusts
    gsub: NDArray[np.intp] = field(init=False)    # gidx restricted to those slots
    pos: NDArray[np.intp] = field(init=False)     # flat (n_cams * n_slots) position of each camera parameter
    cam_obs: list[NDArray[np.intp]] = field(init=False)    # observations of each camera
    tied_obs: list[NDArray[np.intp]] = field(init=False)   # observations of distance-tied points, per camera
    lo: NDArray[np.intp] = field(init=False)                # observations of local points
    cam_sel: list[slice | NDArray[np.intp]] = field(init=False)  # observations of each camera (a slice if contiguous)
    cam_lo: list[NDArray[np.intp]] = field(init=False)      # per camera: where (in its observations) local points are
    cam_loc: list[NDArray[np.intp]] = field(init=False)     # per camera: local index of those points
    want_q: bool = field(init=False)                        # some intrinsics are adjusted
    obs_loc: NDArray[np.intp] = field(init=False)           # (m,) local index of the point, n_local if not local
    cam_cols: list[NDArray[np.intp]] = field(init=False)    # per camera: its adjusted slots (of 15)
    cam_span: list[slice | None] = field(init=False)        # per camera: its global columns as a range, if they are
    ref_pts: NDArray[np.intp] = field(init=False)           # (k,) the reference points (``refs`` in its order)
    ref_xyz: Array = field(init=False)                      # (k, 3) their ship-frame coordinates, m
    ref_sigma: Array = field(init=False)                    # (k,) their sigmas, m
    last: tuple[State, Linearisation] | None = field(init=False, default=None)  # state LM returned, its linearisation

    def __post_init__(self) -> None:
        tied = np.flatnonzero(self.pidx >= 0)
        order = np.argsort(self.pidx[tied])
        self.pidx_sorted_pts = tied[order]
        self.pidx_sorted_cols = self.pidx[tied][order]
        self.slots = np.flatnonzero((self.gidx >= 0).any(axis=0))
        self.gsub = self.gidx[:, self.slots]
        flat = self.gsub.ravel()
        act = np.flatnonzero(flat >= 0)
        self.pos = np.empty(self.n_cam_params, dtype=np.intp)
        self.pos[flat[act]] = act
        tied_o = self.pidx[self.pt] >= 0
        self.cam_obs = [np.flatnonzero(self.cam == c) for c in range(self.gidx.shape[0])]
        self.tied_obs = [np.flatnonzero(tied_o & (self.cam == c)) for c in range(self.gidx.shape[0])]
        self.lo = np.flatnonzero(self.lidx[self.pt] >= 0)
        self.cam_sel, self.cam_lo, self.cam_loc = [], [], []
        for obs in self.cam_obs:
            contiguous = obs.size > 0 and int(obs[-1] - obs[0]) == obs.size - 1
            self.cam_sel.append(slice(int(obs[0]), int(obs[-1]) + 1) if contiguous else obs)
            li = self.lidx[self.pt[obs]]
            self.cam_lo.append(np.flatnonzero(li >= 0))
            self.cam_loc.append(li[li >= 0])
        self.want_q = bool((self.slots >= 6).any())
        self.obs_loc = np.where(self.lidx[self.pt] >= 0, self.lidx[self.pt], self.n_local).astype(np.intp)
        self.ref_pts = np.array(list(self.refs), dtype=np.intp)
        self.ref_xyz = np.array([x for x, _ in self.refs.values()], dtype=np.float64).reshape(-1, 3)
        self.ref_sigma = np.array([sr for _, sr in self.refs.values()], dtype=np.float64)
        self.cam_cols, self.cam_span = [], []
        for c in range(self.gidx.shape[0]):
            cols = np.flatnonzero(self.gidx[c] >= 0)
            ix = self.gidx[c, cols]
            self.cam_cols.append(cols)
            contiguous = cols.size > 0 and bool(np.all(np.diff(ix) == 1))
            self.cam_span.append(slice(int(ix[0]), int(ix[-1]) + 1) if contiguous else None)


def sum_by_point(pb: Problem, values: Array) -> Array:
    """Per-point sums (n_points, ...) of per-observation ``values`` (m, ...), zero for unobserved points.

    One ``bincount`` per component: much cheaper than gathering the
    observations in point order or a fancy-index scatter-add.
    """
    n = pb.lidx.size
    flat = values.reshape(values.shape[0], -1)
    out = np.empty((n, flat.shape[1]))
    for k in range(flat.shape[1]):
        out[:, k] = np.bincount(pb.pt, weights=flat[:, k], minlength=n)
    return out.reshape((n,) + values.shape[1:])


def point_jacobians(pb: Problem, R: Array, Jc: Array) -> Array:
    """d uv / d X_ship (m, 2, 3) from d uv / d X_camera ``Jc`` (m, 2, 3), one BLAS product per camera."""
    Jpt = np.empty_like(Jc)
    for c, sel in enumerate(pb.cam_sel):
        Jpt[sel] = (Jc[sel].reshape(-1, 3) @ R[c]).reshape(-1, 2, 3)
    return Jpt


@dataclass
class Linearisation:
    """Projections and their Jacobians at one state (computed once, used for the cost and the normal equations)."""

    r: Array                # (m, 2) observed minus projected, px
    z: Array                # (m,) depth of every observation, m
    RX: Array               # (m, 3) R X of every observation (camera frame, before the translation)
    Jc: Array               # (m, 2, 3) d uv / d X_camera
    Jq: Array | None        # (m, 2, 9) d uv / d intrinsics, when adjusted


def linearise(pb: Problem, state: State) -> Linearisation:
    """Residuals, depths and Jacobians of every observation at ``state`` (camera by camera, BLAS products).

    The linearisation of the state the last :func:`levenberg_marquardt` returned
    is kept and handed back for that very state object (states are never
    modified in place: :func:`apply_step` builds new arrays).
    """
    if pb.last is not None and pb.last[0] is state:
        return pb.last[1]
    R, t, q, X = state
    Xp = X[pb.pt]
    RX = np.empty_like(Xp)
    for c, sel in enumerate(pb.cam_sel):
        RX[sel] = Xp[sel] @ R[c].T
    Xc = RX + t[pb.cam]
    z = Xc[:, 2].copy()
    Xc[z <= 0] = 1.0
    uv, Jc, Jq = project_with_jacobians(Xc, q[pb.cam], want_intrinsics=pb.want_q)
    return Linearisation(pb.uv - uv, z, RX, Jc, Jq)


def residuals(pb: Problem, R: Array, t: Array, q: Array, X: Array) -> tuple[Array, Array]:
    """Observed minus projected (m, 2) px and the depth (m,) of every observation."""
    Xc = np.einsum("mij,mj->mi", R[pb.cam], X[pb.pt]) + t[pb.cam]
    uv, _, _ = project_with_jacobians(np.where(Xc[:, 2:3] > 0, Xc, 1.0), q[pb.cam])
    return pb.uv - uv, Xc[:, 2]


def _distances(pb: Problem) -> tuple[NDArray[np.intp], NDArray[np.intp], Array, Array]:
    """The known distances as arrays: end points a, b (k,), distance and sigma (k,), m."""
    if not pb.dists:
        e = np.zeros(0, dtype=np.intp)
        return e, e, np.zeros(0), np.ones(0)
    arr = np.array(pb.dists, dtype=np.float64)
    return arr[:, 0].astype(np.intp), arr[:, 1].astype(np.intp), arr[:, 2], arr[:, 3]


def prior_cost(pb: Problem, q: Array, X: Array) -> float:
    """Weighted squared residuals of distances, reference points and intrinsics priors."""
    a, b, d, s = _distances(pb)
    c = float(np.sum(((d - np.linalg.norm(X[a] - X[b], axis=1)) / s) ** 2))
    for term in np.sum(((X[pb.ref_pts] - pb.ref_xyz) / pb.ref_sigma[:, None]) ** 2, axis=1).tolist():
        c += term  # one reference point at a time, as the rounding of the cost always was
    fin = np.isfinite(pb.q_sigma) & (pb.gidx[:, 6:] >= 0)
    c += float(np.sum(((q - pb.q_prior)[fin] / pb.q_sigma[fin]) ** 2))
    return c


def robust(s: Array, loss: str, k: float) -> tuple[Array, Array]:
    """rho(s) and the IRLS weight rho'(s) / (2 s) for normalised residual norms ``s``."""
    if loss == "huber":
        big = s > k
        return np.where(big, 2 * k * s - k * k, s * s), np.where(big, k / np.maximum(s, 1e-300), 1.0)
    if loss == "cauchy":
        return k * k * np.log1p((s / k) ** 2), 1.0 / (1.0 + (s / k) ** 2)
    return s * s, np.ones_like(s)


def cost(pb: Problem, state: State, loss: str, k: float, scale: float, lin: Linearisation | None = None) -> float:
    """Robust cost in units of the a priori weights (inf when a point goes behind a camera)."""
    _, _, q, X = state
    lin = linearise(pb, state) if lin is None else lin
    if np.any(lin.z[pb.w > 0] <= 1e-9):
        return float("inf")
    s = np.hypot(lin.r[:, 0], lin.r[:, 1]) / scale
    rho, _ = robust(s, loss, k)
    return float(np.sum(pb.w * rho) * (scale / pb.sigma_px) ** 2 + prior_cost(pb, q, X))


def normal_equations(pb: Problem, state: State, wts: Array, lin: Linearisation | None = None
                     ) -> tuple[Array, Array, Array, Array, Array]:
    """H (nG,nG), g (nG,), V (nl,3,3), gL (nl,3), W (nl,n_cam_params,3) for weights ``wts`` (m,).

    ``lin`` is the linearisation at ``state`` when the caller has it (the LM
    loop keeps the one of the accepted trial step). Every (point, camera) pair
    is observed once, so per camera the point blocks are scattered with plain
    fancy-index additions; the 2-row products are written out explicitly.
    """
    R, _, q, X = state
    lin = linearise(pb, state) if lin is None else lin
    r, RX, Jc = lin.r, lin.RX, lin.Jc
    nc = R.shape[0]
    m = r.shape[0]
    # row a of Jc times -[RX]x is (RX x a): the left-perturbation rotation Jacobian without 3x3 products
    Jfull = np.empty((m, 2, 15 if lin.Jq is not None else 6))
    x, y, z = RX[:, 0, None], RX[:, 1, None], RX[:, 2, None]
    a0, a1, a2 = Jc[:, :, 0], Jc[:, :, 1], Jc[:, :, 2]
    Jfull[:, :, 0] = y * a2 - z * a1
    Jfull[:, :, 1] = z * a0 - x * a2
    Jfull[:, :, 2] = x * a1 - y * a0
    Jfull[:, :, 3:6] = Jc
    if lin.Jq is not None:
        Jfull[:, :, 6:] = lin.Jq
    Jpt = point_jacobians(pb, R, Jc)                            # (m, 2, 3) d uv / d X_ship
    H = np.zeros((pb.n_global, pb.n_global))
    g = np.zeros(pb.n_global)
    for c, sel in enumerate(pb.cam_sel):
        cols = pb.cam_cols[c]
        if not cols.size:
            continue
        ix = pb.gidx[c, cols]
        # a copy even when cols are all the columns: BLAS rounds this product of a view of Jfull otherwise
        A = Jfull[sel][:, :, cols].reshape(-1, cols.size)         # (2 k, n_act)
        Aw = A * np.repeat(wts[sel], 2)[:, None]
        H[np.ix_(ix, ix)] += Aw.T @ A
        g[ix] += Aw.T @ r[sel].ravel()
    # local points: per-observation blocks, summed over each point's run of observations
    # local points: per-observation blocks summed per point with bincount (other observations go to bin n_local)
    Jw = Jpt * wts[:, None, None]
    # stacked matmul beats broadcasting or einsum on these tiny blocks by a factor of about 4
    Vo = Jw.transpose(0, 2, 1) @ Jpt                                    # (m, 3, 3)
    go = Jw[:, 0, :] * r[:, 0, None] + Jw[:, 1, :] * r[:, 1, None]      # (m, 3)
    nl = pb.n_local
    V = np.empty((nl, 3, 3))
    for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):       # symmetric: 6 distinct entries
        V[:, i, j] = np.bincount(pb.obs_loc, weights=Vo[:, i, j], minlength=nl + 1)[:nl]
        V[:, j, i] = V[:, i, j]
    gL = np.empty((nl, 3))
    for i in range(3):
        gL[:, i] = np.bincount(pb.obs_loc, weights=go[:, i], minlength=nl + 1)[:nl]
    W = np.zeros((pb.n_local, pb.n_cam_params, 3))
    Wo = Jfull.transpose(0, 2, 1) @ Jw                                  # (m, 6 or 15, 3), every observation at once
    for c, sel in enumerate(pb.cam_sel):  # camera by camera: each point appears once, its columns are a range
        cols, lo_c = pb.cam_cols[c], pb.cam_lo[c]
        if not (cols.size and lo_c.size):
            continue
        Wc = Wo[sel]
        if lo_c.size != Wc.shape[0]:
            Wc = Wc[lo_c]
        if cols.size != Wo.shape[1]:
            Wc = Wc[:, cols]
        span = pb.cam_span[c]
        if span is not None:
            W[pb.cam_loc[c], span] = Wc
        else:
            W[pb.cam_loc[c][:, None], pb.gidx[c, cols][None, :]] = Wc
    for c in range(nc):  # observations of distance-tied points: point blocks are global
        sel = pb.tied_obs[c]
        if not sel.size:
            continue
        ip = pb.pidx[pb.pt[sel]][:, None] + np.arange(3)            # (k, 3)
        Jp, Jpw = Jpt[sel], Jpt[sel] * wts[sel, None, None]
        np.add.at(H, (ip[:, :, None], ip[:, None, :]), np.matmul(Jpw.transpose(0, 2, 1), Jp))
        np.add.at(g, ip, np.einsum("mia,mi->ma", Jpw, r[sel]))
        act = pb.gsub[c] >= 0
        if act.any():
            ic = pb.gsub[c, act]
            Hcp = np.matmul(Jfull[sel][:, :, pb.slots[act]].transpose(0, 2, 1), Jpw)  # (k, n_act, 3)
            np.add.at(H, (ic[None, :, None], ip[:, None, :]), Hcp)
            np.add.at(H, (ip[:, :, None], ic[None, None, :]), Hcp.transpose(0, 2, 1))
    add_priors(pb, q, X, H, g, V, gL)
    # a tied point that lost its rays and distances is frozen: identity block, zero gradient
    H[np.diag_indices_from(H)] += np.diag(H) == 0
    return H, g, V, gL, W


def add_priors(pb: Problem, q: Array, X: Array, H: Array, g: Array, V: Array, gL: Array) -> None:
    """Known distances, reference points and intrinsics priors into the normal equations."""
    a, b, d, s = _distances(pb)
    if a.size:
        diff = X[a] - X[b]
        L = np.linalg.norm(diff, axis=1)
        u = diff / L[:, None]
        J = np.concatenate([u, -u], axis=1)                                        # (k, 6)
        idx = np.concatenate([pb.pidx[a, None] + np.arange(3), pb.pidx[b, None] + np.arange(3)], axis=1)
        iw = 1.0 / s**2
        np.add.at(H, (idx[:, :, None], idx[:, None, :]), J[:, :, None] * J[:, None, :] * iw[:, None, None])
        np.add.at(g, idx, J * ((d - L) * iw)[:, None])
    tied, local = pb.pidx[pb.ref_pts] >= 0, (pb.pidx[pb.ref_pts] < 0) & (pb.lidx[pb.ref_pts] >= 0)
    for j, x0, sr in zip(pb.ref_pts[tied], pb.ref_xyz[tied], pb.ref_sigma[tied], strict=True):
        idx1 = pb.pidx[j] + np.arange(3)
        H[idx1, idx1] += 1.0 / sr**2
        g[idx1] += (x0 - X[j]) / sr**2
    if local.any():  # distinct points: plain fancy additions are safe
        j, s2 = pb.ref_pts[local], pb.ref_sigma[local] ** 2
        V[pb.lidx[j]] += np.eye(3) / s2[:, None, None]
        gL[pb.lidx[j]] += (pb.ref_xyz[local] - X[j]) / s2[:, None]
    fin = np.isfinite(pb.q_sigma) & (pb.gidx[:, 6:] >= 0)
    if fin.any():
        gi = pb.gidx[:, 6:][fin]                    # distinct parameters: plain fancy additions are safe
        iw_q = 1.0 / pb.q_sigma[fin] ** 2
        H[gi, gi] += iw_q
        g[gi] += (pb.q_prior[fin] - q[fin]) * iw_q


def inv3(A: Array) -> tuple[Array, Array]:
    """Inverses of stacked 3x3 matrices by the adjugate (much cheaper than LAPACK for tiny blocks) and dets."""
    a, b, c = A[:, 0, 0], A[:, 0, 1], A[:, 0, 2]
    d, e, f = A[:, 1, 0], A[:, 1, 1], A[:, 1, 2]
    g, h, i = A[:, 2, 0], A[:, 2, 1], A[:, 2, 2]
    co = np.stack([e * i - f * h, c * h - b * i, b * f - c * e,
                   f * g - d * i, a * i - c * g, c * d - a * f,
                   d * h - e * g, b * g - a * h, a * e - b * d], axis=1).reshape(-1, 3, 3)
    det = a * co[:, 0, 0] + b * co[:, 1, 0] + c * co[:, 2, 0]
    safe = np.where(det != 0, det, 1.0)
    return co / safe[:, None, None], det


def regular(V: Array) -> Array:
    """Blocks of frozen points (no inlier observation left) become the identity (their W is zero)."""
    empty = np.einsum("pii->p", V) <= 0
    if not empty.any():
        return V
    out = V.copy()
    out[empty] = np.eye(3)
    return out


def schur(H: Array, W: Array, Vinv: Array) -> tuple[Array, Array]:
    """Reduced camera system ``S = H - W V^-1 W^T`` and ``W V^-1`` (nl, nP, 3)."""
    nP = W.shape[1]
    WVi = np.matmul(W, Vinv)
    S = H.copy()
    if W.shape[0]:
        A = WVi.transpose(1, 0, 2).reshape(nP, -1)
        B = W.transpose(1, 0, 2).reshape(nP, -1)
        S[:nP, :nP] -= A @ B.T
    return S, WVi


def eliminate_groups(pb: Problem, H: Array, S: Array, rhs: Array
                     ) -> tuple[Array, Array, list[tuple[NDArray[np.intp], Array, Array]]]:
    """Second elimination: the blocks of distance-tied points, batched per block size.

    ``S`` is the camera block after the local points are out; returns the
    camera-only system, its right-hand side and, per group size, (columns,
    block inverses, block inverse @ block-to-camera coupling) for back substitution.
    """
    nP = pb.n_cam_params
    S = S[:nP, :nP].copy()
    r = rhs[:nP].copy()
    out = []
    for idx in pb.groups:
        Hgg = H[idx[:, :, None], idx[:, None, :]]
        Hgp = H[idx][:, :, :nP]                                    # (n_comp, 3g, nP)
        Ginv = np.asarray(np.linalg.inv(Hgg), dtype=np.float64)
        GiHgp = Ginv @ Hgp
        S -= np.einsum("kia,kib->ab", Hgp, GiHgp)
        r -= np.einsum("kia,ki->a", GiHgp, rhs[idx])
        out.append((idx, Ginv, GiHgp))
    return S, r, out


def solve_reduced(pb: Problem, H: Array, g: Array, V: Array, gL: Array, W: Array, lam: float) -> tuple[Array, Array]:
    """Damped (Marquardt) solve: local points, then distance-tied blocks, eliminated; returns (dG, dL)."""
    nP = W.shape[1]
    Hd = H + lam * np.diag(np.diag(H)) + 1e-12 * np.eye(H.shape[0])
    V = regular(V)
    Vd = V + lam * np.einsum("pii->pi", V)[:, :, None] * np.eye(3)
    Vinv, _ = inv3(Vd)
    S, WVi = schur(Hd, W, Vinv)
    rhs = g.copy()
    rhs[:nP] -= np.einsum("pai,pi->a", WVi, gL)
    S, r, elim = eliminate_groups(pb, Hd, S, rhs)
    dG = np.zeros(H.shape[0])
    dG[:nP] = _solve_spd(S, r) if S.size else np.zeros(0)
    for idx, Ginv, GiHgp in elim:
        dG[idx] = np.einsum("kij,kj->ki", Ginv, g[idx]) - GiHgp @ dG[:nP]
    dL = np.einsum("pij,pj->pi", Vinv, gL - np.einsum("pai,a->pi", W, dG[:nP]))
    return dG, dL


def _solve_spd(S: Array, rhs: Array) -> Array:
    """Solve the (symmetric positive definite) reduced system.

    A few dozen camera unknowns: LAPACK's LU through numpy (no wrapper
    overhead, stable with partial pivoting, also if S is not definite);
    Cholesky for large systems, LU if it is not positive definite.
    """
    if S.shape[0] <= 200:
        return np.asarray(np.linalg.solve(S, rhs), dtype=np.float64)
    import scipy.linalg as sla

    try:
        out: Array = sla.cho_solve(sla.cho_factor(S, check_finite=False), rhs, check_finite=False)
    except np.linalg.LinAlgError:
        out = np.asarray(np.linalg.solve(S, rhs), dtype=np.float64)
    return out


def apply_step(pb: Problem, state: State, dG: Array, dL: Array) -> State:
    """The state moved by the step (rotations composed on the left)."""
    R, t, q, X = state
    full = np.zeros((R.shape[0], 15))
    act = pb.gidx >= 0
    full[act] = dG[pb.gidx[act]]
    X2 = X.copy()
    lo = pb.lidx >= 0
    X2[lo] += dL[pb.lidx[lo]]
    for j in np.flatnonzero(pb.pidx >= 0):
        X2[j] += dG[pb.pidx[j] : pb.pidx[j] + 3]
    return rotation_from_rvec(full[:, :3]) @ R, t + full[:, 3:6], q + full[:, 6:], X2


def levenberg_marquardt(pb: Problem, state: State, *, loss: str, k: float, scale: float, max_iter: int,
                        tol: float, step_tol: float = 1e-10, lam0: float = 1e-3, settle: float = 0.1
                        ) -> tuple[State, int, bool, str]:
    """IRLS Levenberg-Marquardt; returns (state, iterations, success, message).

    ``lam0`` is the initial Marquardt damping (relative to the diagonal): small
    when starting near the solution, so weakly determined directions (the
    scale held by a few distances) are not slowed down by the damping.

    Stops when the relative cost decrease of a step is below ``tol``, or when
    a Gauss-Newton-like step (gain ratio within 10 % of 1: the quadratic model
    holds) lowered the cost by less than ``settle`` times the a posteriori
    variance factor ``cost / redundancy``: the step moved the unknowns by
    about ``sqrt(settle)`` (0.3) of their standard deviations, and the next
    one, quadratically smaller, would be statistically meaningless (this saves
    the confirming iteration of each least-squares phase).
    """
    lam = lam0
    dof = max(2.0 * float(np.count_nonzero(pb.w)) - pb.n_global - 3.0 * pb.n_local, 1.0)
    lin = linearise(pb, state)
    c0 = cost(pb, state, loss, k, scale, lin)
    for it in range(1, max_iter + 1):
        _, w_rob = robust(np.hypot(lin.r[:, 0], lin.r[:, 1]) / scale, loss, k)
        H, g, V, gL, W = normal_equations(pb, state, pb.w * w_rob / pb.sigma_px**2, lin)
        while True:
            dG, dL = solve_reduced(pb, H, g, V, gL, W, lam)
            cand = apply_step(pb, state, dG, dL)
            lin_c = linearise(pb, cand)
            c1 = cost(pb, cand, loss, k, scale, lin_c)
            if np.isfinite(c1) and c1 <= c0:
                break
            lam *= 4.0
            if lam > 1e12:
                return state, it, False, f"no step reduces the cost after {it} iterations (diverged)"
        rel = (c0 - c1) / max(c0, 1e-300)
        pred = float(dG @ g + np.sum(dL * gL))                    # decrease predicted by the (damped) model
        settled = (c0 - c1) < settle * c0 / dof and abs((c0 - c1) / max(pred, 1e-300) - 1.0) < 0.1
        state, c0, lin = cand, c1, lin_c
        lam = max(lam / 10.0, 1e-12)
        small = max(float(np.max(np.abs(dG), initial=0.0)), float(np.max(np.abs(dL), initial=0.0))) < step_tol
        if rel < tol or small or settled:
            pb.last = (state, lin)
            return state, it, True, f"converged after {it} iterations"
    pb.last = (state, lin)
    return state, max_iter, False, f"did not converge in {max_iter} iterations"


def pair_chi2(pb: Problem, state: State, pairs: NDArray[np.intp], owner: NDArray[np.intp],
              n_iter: int = 10) -> Array:
    """Sum of squared reprojection residuals (px^2) of each pair of rays (k, 2), intersected alone.

    Batched Gauss-Newton on the two-view reprojection error with the poses
    held, started from the adjusted point ``owner`` (k,) of the pair.
    """
    R, t, q, X = state
    Xp = X[owner].copy()
    cams = pb.cam[pairs]                                       # (k, 2)
    obs = pb.uv[pairs]                                         # (k, 2, 2)
    ss = np.zeros(len(pairs))
    for it in range(n_iter + 1):
        JtJ = np.zeros((len(pairs), 3, 3))
        Jtr = np.zeros((len(pairs), 3))
        ss = np.zeros(len(pairs))
        for e in range(2):
            Rc = R[cams[:, e]]
            Xc = np.einsum("kij,kj->ki", Rc, Xp) + t[cams[:, e]]
            Xc[Xc[:, 2] <= 0, 2] = 1.0
            uv, Jc, _ = project_with_jacobians(Xc, q[cams[:, e]])
            r = obs[:, e] - uv
            J = Jc @ Rc
            JtJ += J.transpose(0, 2, 1) @ J
            Jtr += np.einsum("kia,ki->ka", J, r)
            ss += np.sum(r**2, axis=1)
        if it == n_iter:
            break
        Ji, det = inv3(JtJ)
        step = np.einsum("kij,kj->ki", Ji, Jtr) * (det > 0)[:, None]
        Xp += step
        if float(np.max(np.abs(step), initial=0.0)) < 1e-10:
            n_iter = it + 1  # one more pass for the residuals at the converged point
    return ss
