"""Least squares: the C¹ slopes that fit all samples best, and the tridiagonal solver."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..._lazy import module
from ..playback import hermite_basis
from .model import Keys, Tracks

np = module("numpy")

if TYPE_CHECKING:
    from .model import Array

#: Relative weight of the pull of each slope towards the samples' finite-difference slope in
#: the least-squares fit. It only decides slopes the samples leave free (a key whose
#: neighbouring samples are all keys) and shifts the others by about this fraction.
PRIOR_WEIGHT = 1e-9


def c1_slopes(tr: Tracks, keys: Keys) -> Array:
    """One slope per key minimising the squared error over all samples (float64).

    Sample ``s`` in segment ``j`` (keys ``j``, ``j+1``) gives the residual
    ``r_s - c0_s m_j - c1_s m_{j+1}`` with ``r_s = v_s - h00 v_j - h01 v_{j+1}``,
    ``c0 = h10 Δ_j``, ``c1 = h11 Δ_j``. The normal equations are tridiagonal::

        A_jj = Σ_{s in j} c0² + Σ_{s in j-1} c1²,   A_j,j+1 = Σ_{s in j} c0 c1
        y_j  = Σ_{s in j} c0 r + Σ_{s in j-1} c1 r

    plus ``λ_j (m_j - g_j)`` with ``g_j`` the samples' central-difference slope at the key and
    ``λ_j = 1e-9 A_jj`` (1 where ``A_jj = 0``), which keeps the matrix positive definite and
    only decides slopes no sample constrains. Tracks do not couple (no sample lies between
    a track's last key and the next track's first), so one system serves all tracks.
    """
    k = tr.v.shape[1]
    n_keys = keys.idx.size
    s = np.flatnonzero(~keys.is_key)
    j = keys.num[s]
    ia, ib = keys.idx[j], keys.idx[j + 1]
    dt = tr.t[ib] - tr.t[ia]
    u = (tr.t[s] - tr.t[ia]) / dt
    h00, h01, h10, h11 = hermite_basis(u)
    c0, c1 = h10 * dt, h11 * dt
    diag = np.bincount(j, c0 * c0, n_keys) + np.bincount(j + 1, c1 * c1, n_keys)
    off = np.bincount(j, c0 * c1, n_keys)[:-1]
    rhs = np.empty((n_keys, k))
    j1 = j + 1
    for c in range(k):  # 1-D per component: no (N, k) gathers
        vc = tr.vc[c]
        r = vc.take(s)
        r -= h00 * vc.take(ia)
        r -= h01 * vc.take(ib)
        rhs[:, c] = np.bincount(j, c0 * r, n_keys)
        r *= c1
        rhs[:, c] += np.bincount(j1, r, n_keys)
    g = keys.idx
    lo = np.maximum(g - 1, tr.first[tr.track[g]])
    hi = np.minimum(g + 1, tr.last[tr.track[g]])
    prior = (tr.v[hi] - tr.v[lo]) / (tr.t[hi] - tr.t[lo])[:, None]
    weight = np.where(diag > 0, PRIOR_WEIGHT * diag, 1.0)
    return solve_tridiagonal(diag + weight, off, rhs + weight[:, None] * prior)


def solve_tridiagonal(diag: Array, off: Array, rhs: Array) -> Array:
    """Solve the symmetric positive definite tridiagonal system ``A x = rhs``.

    ``A`` has ``diag`` ``(n,)`` on its diagonal and ``off`` ``(n-1,)`` beside it; ``rhs`` is
    ``(n, k)``. Cyclic reduction: each level eliminates the odd rows from the even ones,

        b'_i = b_i - a_i c_{i-1} / b_{i-1} - c_i a_{i+1} / b_{i+1}

    (``a``, ``c`` the sub- and super-diagonal), halving the system; then the odd unknowns
    follow from ``x_i = (d_i - a_i x_{i-1} - c_i x_{i+1}) / b_i``. That is Gaussian
    elimination in odd-even order, stable without pivoting for a positive definite matrix,
    and vectorised: ``log2 n`` numpy levels instead of a loop over ``n`` rows.
    """
    n = diag.shape[0]
    a = np.concatenate([[0.0], off])
    b = diag.astype(np.float64, copy=True)
    c = np.concatenate([off, [0.0]])
    d = np.array(rhs, dtype=np.float64, copy=True)
    levels = []
    while n > 1:
        ne, no = (n + 1) // 2, n // 2
        alpha = np.zeros(ne)
        gamma = np.zeros(ne)
        alpha[1:] = -a[2::2] / b[1::2][: ne - 1]
        gamma[:no] = -c[0::2][:no] / b[1::2]
        nb = b[0::2].copy()
        nb[1:] += alpha[1:] * c[1::2][: ne - 1]
        nb[:no] += gamma[:no] * a[1::2]
        na = np.zeros(ne)
        na[1:] = alpha[1:] * a[1::2][: ne - 1]
        nc = np.zeros(ne)
        nc[:no] = gamma[:no] * c[1::2]
        nd = d[0::2].copy()
        nd[1:] += alpha[1:, None] * d[1::2][: ne - 1]
        nd[:no] += gamma[:no, None] * d[1::2]
        levels.append((a, b, c, d))
        a, b, c, d, n = na, nb, nc, nd, ne
    x = d / b[:, None]
    for a, b, c, d in reversed(levels):
        n = b.shape[0]
        full = np.empty((n, d.shape[1]))
        full[0::2] = x
        odd = d[1::2] - a[1::2, None] * x[: n // 2]
        nxt = x[1 : n // 2 + 1]
        odd[: nxt.shape[0]] -= c[1::2][: nxt.shape[0], None] * nxt
        full[1::2] = odd / b[1::2, None]
        x = full
    return x
