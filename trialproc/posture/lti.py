"""Fast exact simulation of a linear time-invariant system under a zero-order hold.

``z' = A z + B w``, ``y = C z + D w`` with ``w`` held constant over each sample
interval: the discrete system is ``A_d = expm(A dt)``, ``B_d = int_0^dt
expm(A s) ds B``. In modal form (``A = V diag(mu) V^-1``) both are diagonal
and every mode is a first-order recurrence, which :func:`scipy.signal.lfilter`
runs in compiled code; the posture loop (9 states, 6 inputs, 10 outputs) at
1 kHz for 90 s takes about 12 ms this way on one core of the 2-core bench
machine (alone; about 5 ms of it the nine recurrences).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import scipy.linalg as sla
import scipy.signal as ss
from numpy.typing import NDArray

__all__ = ["discretize_zoh", "run_linear", "LinearSystem"]

Array = NDArray[np.float64]


class LinearSystem(Protocol):
    """Anything with state-space matrices ``A, B, C, D`` (e.g. a ``ClosedLoop``)."""

    @property
    def A(self) -> Array: ...

    @property
    def B(self) -> Array: ...

    @property
    def C(self) -> Array: ...

    @property
    def D(self) -> Array: ...


def discretize_zoh(A: Array, B: Array, dt: float) -> tuple[Array, Array]:
    """Exact zero-order-hold discretisation: ``expm([[A, B], [0, 0]] dt)`` -> ``(A_d, B_d)``."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = sla.expm(M * dt)
    return E[:n, :n], E[:n, n:]


#: products of at most this many multiply-adds stay on one BLAS thread (OpenBLAS: 4 x 65536)
_SINGLE_THREAD_FLOPS = 200_000


def _chunk(M: Array) -> int:
    """Columns per product of :func:`_mul`: below the size at which a threaded BLAS wakes its worker threads."""
    return max(256, _SINGLE_THREAD_FLOPS // max(1, M.shape[0] * M.shape[1]))


def _mul_into(M: Array, X: Array, out: Array) -> None:
    """``out[...] = M @ X`` in the column chunks of :func:`_mul`.

    The chunks are those of :func:`_mul` for ``M`` on purpose: BLAS rounds an
    element's last bit by the width of the product it is part of, and the
    identification of the posture parameters (:mod:`.identify`) turns a last
    bit of the simulated sway into 1e-6 of its estimates.
    """
    chunk = _chunk(M)
    for s in range(0, X.shape[1], chunk):
        np.matmul(M, X[:, s : s + chunk], out=out[:, s : s + chunk])


def _mul(M: Array, X: Array) -> Array:
    """``M @ X`` for a small ``M`` and a long ``X``, in column chunks.

    Chunks keep each product below the size at which a threaded BLAS wakes
    its worker threads; for these shapes that wake-up costs more than the
    product (measured: 5-60 ms instead of 0.5 ms for 10 x 9 @ 9 x 90 000).
    """
    out = np.empty((M.shape[0], X.shape[1]), dtype=np.result_type(M, X))
    _mul_into(M, X, out)
    return out


def _modal_states(
    lam: NDArray[np.complex128], V: NDArray[np.complex128], G: NDArray[np.complex128], WT: Array
) -> Array:
    """States ``(n_states, n)`` from the modal recurrence, in real arithmetic where the modes are real.

    The modal inputs and then the modal states ``q`` are written row by row
    into one array ``Q`` (real modes; then the real and the imaginary parts of
    one member of each conjugate pair), and with real modes only the states
    replace ``q`` there, chunk by chunk through a small buffer: no other long
    array is allocated (fresh memory costs a page fault per 4 kB page,
    measured here at about 0.25 ms per MB).
    """
    n, N = V.shape[0], WT.shape[1]
    real = np.abs(lam.imag) <= 1e-12 * np.abs(lam)
    ir, ic = np.flatnonzero(real), np.flatnonzero(~real & (lam.imag > 0))
    nr, nc = ir.size, ic.size
    if nr + nc == 0:
        return np.zeros((n, N))
    Q = np.empty((nr + 2 * nc, N))
    re, im = slice(nr, nr + nc), slice(nr + nc, nr + 2 * nc)
    W0 = WT[:, :-1]  # the inputs of q[1:]; q[0] = 0 (from rest)
    if nr:
        _mul_into(G[ir].real, W0, Q[:nr, :-1])
        for j, lj in enumerate(lam[ir].real):
            Q[j, 1:] = ss.lfilter([1.0], [1.0, -lj], Q[j, :-1])
    if nc:  # one member of each conjugate pair, real part doubled below
        _mul_into(G[ic].real, W0, Q[re, :-1])
        _mul_into(G[ic].imag, W0, Q[im, :-1])
        for j, i in enumerate(ic):
            q = ss.lfilter([1.0], [1.0, -lam[i]], Q[nr + j, :-1] + 1j * Q[nr + nc + j, :-1])
            Q[nr + j, 1:], Q[nr + nc + j, 1:] = q.real, q.imag
    Q[:, 0] = 0.0
    if not nc:  # real modes only: the states replace the modal states in place
        Vr = np.ascontiguousarray(V[:, ir].real)
        chunk = _chunk(Vr)
        buf = np.empty((nr, chunk))
        for s in range(0, N, chunk):
            e = min(s + chunk, N)
            np.copyto(buf[:, : e - s], Q[:, s:e])
            np.matmul(Vr, buf[:, : e - s], out=Q[:, s:e])
        return Q
    ZT = np.empty((n, N))
    if nr:
        _mul_into(V[:, ir].real, Q[:nr], ZT)
    Vc = V[:, ic]
    chunk = _chunk(Vc.real)
    for s in range(0, N, chunk):
        Zc = 2.0 * (Vc.real @ Q[re, s : s + chunk] - Vc.imag @ Q[im, s : s + chunk])
        if nr:
            ZT[:, s : s + chunk] += Zc
        else:
            ZT[:, s : s + chunk] = Zc
    return ZT


def _outputs(C: Array, D: Array, ZT: Array, WT: Array) -> Array:
    """``C ZT + D WT`` (n_out, n), each product in the chunks of :func:`_mul`, without a long temporary."""
    YT = np.empty((C.shape[0], ZT.shape[1]))
    _mul_into(C, ZT, YT)
    chunk = _chunk(D)
    buf = np.empty((D.shape[0], chunk))
    for s in range(0, WT.shape[1], chunk):
        e = min(s + chunk, WT.shape[1])
        np.matmul(D, WT[:, s:e], out=buf[:, : e - s])
        YT[:, s:e] += buf[:, : e - s]
    return YT


def run_linear(loop: LinearSystem, t: Array, W: Array) -> tuple[Array, Array]:
    """States (n, n_states) and outputs (n, n_out) of the ZOH-discretised system from rest.

    Parameters
    ----------
    loop : LinearSystem
        ``A`` (n_states, n_states), ``B`` (n_states, m), ``C``, ``D``.
    t : ndarray, shape (n,)
        Uniform sample times, s.
    W : ndarray, shape (n, m)
        Inputs, held over each interval.


    Exact zero-order hold in modal form: with ``A = V diag(mu) V^-1`` the
    discrete loop is ``A_d = V diag(exp(mu dt)) V^-1`` and
    ``B_d = V diag((exp(mu dt) - 1) / mu) V^-1 B`` (the same matrices as
    ``expm([[A, B], [0, 0]] dt)``), and each mode runs the recurrence
    ``q[k+1] = lambda q[k] + (V^-1 B_d w[k])`` as one first-order
    :func:`scipy.signal.lfilter` (real for real modes; of a conjugate pair
    only one member, its real part doubled). A defective or ill-conditioned
    ``A`` falls back to :func:`discretize_zoh` and the plain recurrence.
    """
    dt = float(t[1] - t[0])
    n = loop.A.shape[0]
    WT = np.ascontiguousarray(W.T)
    mu, V = np.linalg.eig(loop.A)
    if np.linalg.cond(V) < 1e8:
        lam = np.exp(mu * dt)
        small = np.abs(mu * dt) < 1e-8
        gain = np.where(small, dt * (1 + mu * dt / 2), np.expm1(mu * dt) / np.where(small, 1.0, mu))
        G = gain[:, None] * np.linalg.solve(V, loop.B.astype(np.complex128))
        ZT = _modal_states(lam, V, G, WT)
    else:
        Ad, Bd = discretize_zoh(loop.A, loop.B, dt)
        ZT = np.zeros((n, t.size))
        BW = _mul(Bd, WT)
        for k in range(t.size - 1):
            ZT[:, k + 1] = Ad @ ZT[:, k] + BW[:, k]
    YT = _outputs(loop.C, loop.D, ZT, WT)
    return ZT.T, YT.T
