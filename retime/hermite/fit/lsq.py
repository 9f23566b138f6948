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

    A loop (``tr.seam``) has one slope at its seam: its last key's slope is ``s`` times its
    first's (:func:`_solve_loops`).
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
    matrix, rhs = diag + weight, rhs + weight[:, None] * prior
    if tr.seam is not None and tr.seam.any():
        return _solve_loops(matrix, off, rhs, keys, tr.seam)
    return solve_tridiagonal(matrix, off, rhs)


def _solve_loops(diag: Array, off: Array, rhs: Array, keys: Keys, seam: Array) -> Array:
    """The normal equations of :func:`c1_slopes` with the slope of each loop's last key ``l``
    tied to its first's ``f``: ``m_l = s m_f`` (``s = seam``, per track).

    Substituting it restricts the positive definite quadratic form to that subspace, still
    positive definite: row ``l`` folds into row ``f`` (``A_ff += A_ll``, ``y_f += s y_l``) and
    its coupling to key ``l-1`` becomes one between ``f`` and ``l-1``, ``e = s A_{l-1,l}``,
    a corner of the otherwise tridiagonal matrix (beside the diagonal where the loop has
    two or three keys). Row ``l`` is then ``m_l = 0``, and ``s m_f`` afterwards. The corner
    is removed by Sherman-Morrison: ``A = T + γ w wᵀ`` with ``w = e_f + (e/γ) e_{l-1}`` and
    ``γ = -A_ff``, so ``T`` is ``A`` without the corner, ``2 A_ff`` at ``f`` and
    ``A_{l-1,l-1} + e²/A_ff`` at ``l-1``: ``A + |γ| w wᵀ``, positive definite, which the
    tridiagonal solver takes as it is. Then, per loop,
    ``x = z - q (wᵀz) / (1/γ + wᵀq)`` with ``T z = y`` and ``T q = w``; the loops do not
    couple, so one extra right-hand column holds every loop's ``w``.
    """
    diag, off, rhs = diag.copy(), off.copy(), rhs.copy()
    loops = np.flatnonzero(seam)
    f, last = keys.first[loops], keys.last[loops]
    s = seam[loops].astype(np.float64)
    diag[f] += diag[last]
    rhs[f] += s[:, None] * rhs[last]
    e = s * off[last - 1]
    off[last - 1] = 0.0
    diag[last], rhs[last] = 1.0, 0.0
    two = last - 1 == f  # keys f and l only: the corner is f with itself
    diag[f[two]] += 2.0 * e[two]
    three = last - 1 == f + 1  # three keys: the corner is beside the diagonal
    off[f[three]] += e[three]
    far = ~(two | three)
    f, near, e = f[far], last[far] - 1, e[far]
    gamma = -diag[f]
    diag[f] *= 2.0
    diag[near] += e * e / -gamma
    w = np.zeros((diag.size, 1))
    w[f, 0] = 1.0
    w[near, 0] = e / gamma
    solved = solve_tridiagonal(diag, off, np.concatenate([rhs, w], axis=1))
    z, q = solved[:, :-1], solved[:, -1]
    wz = z[f] + (e / gamma)[:, None] * z[near]
    wq = q[f] + (e / gamma) * q[near]
    scale = wz / (1.0 / gamma + wq)[:, None]
    # every row of a loop moves with its own loop's correction
    owner = np.full(diag.size, -1)
    for i, (a, b) in enumerate(zip(f, near, strict=True)):
        owner[a : b + 1] = i
    rows = np.flatnonzero(owner >= 0)
    z[rows] -= q[rows, None] * scale[owner[rows]]
    z[last] = s[:, None] * z[keys.first[loops]]
    return z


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
