"""Five-point essential-matrix solver (Nistér's formulation, real roots by Sturm isolation), compiled with numba.

Input: five NORMALISED correspondences (K^-1 applied), epipolar convention x2^T E x1 = 0.
Steps: orthonormal basis {X, Y, Z, W} of the null space of the 5x9 epipolar system (Householder QR);
E = x X + y Y + z Z + W; the ten cubic constraints det(E) = 0 and 2 E E^T E - tr(E E^T) E = 0 as a 10x20
matrix over the monomials of degree <= 3 in (x, y, z); Gauss-Jordan elimination; the 3x3 polynomial matrix
B(z) whose determinant is the degree-10 polynomial n(z); EVERY real root of n (Sturm sequences on [-1, 1]
for n and for its reversal, then safeguarded Newton); for each root, (x, y) from the null vector of B(z)
and E assembled from the exact formula. Returned matrices have unit Frobenius norm (arbitrary sign).

Numerical safeguards (each measured to matter on near-degenerate, small-baseline samples):
- if the elimination is ill-conditioned (smallest pivot < 1e-2) the null basis is re-mixed by fixed
  rotations and the best-conditioned elimination kept; if all are bad (< 1e-3) the sample is solved by the
  eigen-decomposition of the 10x10 action matrix of the cubic-monomial block instead (LAPACK, rare);
- a root whose reduced cubics are not satisfied to rounding is polished by Gauss-Newton in (x, y, z);
- an E still not exactly essential is projected onto the manifold and kept only if it satisfies the
  sample's epipolar constraints (|x2^T E x1| < 1e-7), so every returned matrix is a genuine solution.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from ransac.solvers.eight_point import _check_batch, _project3
from ransac.solvers.poly import make_root_work, real_roots_ws

__all__ = ["five_point", "five_point_batch"]

# ---------------------------------------------------------------------------------------------------------
# monomial bookkeeping (built once at import; numba freezes these global arrays as constants)
# ---------------------------------------------------------------------------------------------------------
# degree <= 1 basis of the entries of E: coefficients of x, y, z, 1
_MON1 = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, 0)]
_MON2 = [(a, b, c) for a in range(3) for b in range(3) for c in range(3) if a + b + c <= 2]
# Nistér's order: the 10 eliminated monomials first, then xz^2 xz x | yz^2 yz y | z^3 z^2 z 1
_MON3 = [(3, 0, 0), (0, 3, 0), (2, 1, 0), (1, 2, 0), (2, 0, 1), (2, 0, 0), (0, 2, 1), (0, 2, 0), (1, 1, 1),
         (1, 1, 0), (1, 0, 2), (1, 0, 1), (1, 0, 0), (0, 1, 2), (0, 1, 1), (0, 1, 0), (0, 0, 3), (0, 0, 2),
         (0, 0, 1), (0, 0, 0)]
_I2 = {m: i for i, m in enumerate(_MON2)}
_I3 = {m: i for i, m in enumerate(_MON3)}
_T11 = np.array([[_I2[tuple(a + b for a, b in zip(p, q))] for q in _MON1] for p in _MON1], dtype=np.int64)
_T21 = np.array([[_I3[tuple(a + b for a, b in zip(p, q))] for q in _MON1] for p in _MON2], dtype=np.int64)

_RANK_TOL = 1e-9  # relative |R_kk| of the 9x5 QR below which the five constraints are dependent (degenerate)
_GJ_TOL = 1e-12
_RETRY_PIVOT = 1e-2  # smallest Gauss-Jordan pivot accepted without trying re-mixed null bases
_FALLBACK_PIVOT = 1e-2  # below this (for every basis mix) the sample goes to the action-matrix eigen-solve
_FIT_TOL = 1e-7  # a returned E must satisfy the sample's epipolar constraints |x2^T E x1| to this (|E| = 1)
_GN_ITERS = 6
_EXACT_REL_RESIDUAL = 1e-12  # relative residual of the reduced cubics regarded as exact (no polish)  # Gauss-Newton polish steps at most (each kept only if it lowers the residual)  # relative pivot of the 10x10 elimination below which the sample is rejected


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _null_basis(x1, x2, idx, basis, M, V, beta):
    """Orthonormal basis (4, 9) of the null space of the 5x9 system by Householder QR of its transpose.

    Scratch: M (9, 5) (column i = epipolar row of correspondence i), V (5, 9), beta (5,)."""
    for i in range(5):
        u1 = x1[idx[i], 0]
        v1 = x1[idx[i], 1]
        u2 = x2[idx[i], 0]
        v2 = x2[idx[i], 1]
        M[0, i] = u2 * u1
        M[1, i] = u2 * v1
        M[2, i] = u2
        M[3, i] = v2 * u1
        M[4, i] = v2 * v1
        M[5, i] = v2
        M[6, i] = u1
        M[7, i] = v1
        M[8, i] = 1.0
    V[:] = 0.0  # Householder vectors
    r00 = 0.0
    for k in range(5):
        nrm = 0.0
        for i in range(k, 9):
            nrm += M[i, k] * M[i, k]
        nrm = np.sqrt(nrm)
        if k == 0:
            r00 = nrm
            if not (nrm > 0.0) or not np.isfinite(nrm):
                return False
        elif nrm <= _RANK_TOL * r00:
            return False
        alpha = -nrm if M[k, k] >= 0.0 else nrm
        vn = 0.0
        for i in range(k, 9):
            V[k, i] = M[i, k]
        V[k, k] -= alpha
        for i in range(k, 9):
            vn += V[k, i] * V[k, i]
        beta[k] = 2.0 / vn
        # apply H_k = I - beta v v^T to the remaining columns
        for j in range(k + 1, 5):
            s = 0.0
            for i in range(k, 9):
                s += V[k, i] * M[i, j]
            s *= beta[k]
            for i in range(k, 9):
                M[i, j] -= s * V[k, i]
    # basis vector j = H_0 H_1 ... H_4 e_{5+j}
    for j in range(4):
        b = basis[j]
        for i in range(9):
            b[i] = 0.0
        b[5 + j] = 1.0
        for k in range(4, -1, -1):
            s = 0.0
            for i in range(k, 9):
                s += V[k, i] * b[i]
            s *= beta[k]
            for i in range(k, 9):
                b[i] -= s * V[k, i]
    return True


def _orthogonal_mixes():
    """_MIX[k] maps the QR null basis to the k-th trial basis: identity, then fixed random rotations
    (relative to the original basis, so attempts do not compound)."""
    rng = np.random.default_rng(20240605)
    mats = [np.eye(4)]
    for _ in range(3):
        q, r = np.linalg.qr(rng.normal(size=(4, 4)))
        mats.append(q * np.sign(np.diag(r)))
    return np.array(mats)


_MIX = _orthogonal_mixes()


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _mix_basis(basis, k, scratch):
    """basis <- _MIX[k] @ basis0, where basis0 = _MIX[k_prev]^T @ basis is recovered from scratch[:4]."""
    # scratch (9, 5): columns 0..3 keep the original QR basis (stored on first use, k == 1)
    if k == 1:
        for i in range(4):
            for j in range(9):
                scratch[j, i] = basis[i, j]
    for i in range(4):
        for j in range(9):
            v = 0.0
            for l in range(4):
                v += _MIX[k, i, l] * scratch[j, l]
            basis[i, j] = v


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _constraint_matrix(basis, A):
    """The ten cubic constraints (rows of A (10, 20), Nistér's monomial order) for E = xX + yY + zZ + W."""
    # E[i, j] as a degree-1 polynomial [x, y, z, 1] coefficients
    Ep = np.empty((3, 3, 4))
    for i in range(3):
        for j in range(3):
            for q in range(4):
                Ep[i, j, q] = basis[q, 3 * i + j]
    # E E^T (degree 2)
    EEt = np.zeros((3, 3, 10))
    for i in range(3):
        for j in range(i, 3):
            for k in range(3):
                for p in range(4):
                    a = Ep[i, k, p]
                    for q in range(4):
                        EEt[i, j, _T11[p, q]] += a * Ep[j, k, q]
            if j != i:
                for c in range(10):
                    EEt[j, i, c] = EEt[i, j, c]
    tr = np.empty(10)
    for c in range(10):
        tr[c] = EEt[0, 0, c] + EEt[1, 1, c] + EEt[2, 2, c]
    for r in range(10):
        for c in range(20):
            A[r, c] = 0.0
    # rows 1..9: 2 (E E^T) E - tr(E E^T) E
    for i in range(3):
        for j in range(3):
            row = A[1 + 3 * i + j]
            for k in range(3):
                for p in range(10):
                    a = 2.0 * EEt[i, k, p]
                    for q in range(4):
                        row[_T21[p, q]] += a * Ep[k, j, q]
            for p in range(10):
                a = tr[p]
                for q in range(4):
                    row[_T21[p, q]] -= a * Ep[i, j, q]
    # row 0: det(E) by the first row's cofactors
    row = A[0]
    for j in range(3):
        j1 = (j + 1) % 3
        j2 = (j + 2) % 3
        minor = np.zeros(10)
        for p in range(4):
            for q in range(4):
                minor[_T11[p, q]] += Ep[1, j1, p] * Ep[2, j2, q] - Ep[1, j2, p] * Ep[2, j1, q]
        for p in range(10):
            for q in range(4):
                row[_T21[p, q]] += minor[p] * Ep[0, j, q]


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _gauss_jordan(A):
    """Reduce the first 10 columns of A (10, 20) to the identity (partial pivoting, rows scaled to max 1).

    Returns the smallest pivot magnitude (a conditioning indicator), 0.0 when the block is singular."""
    for r in range(10):
        m = 0.0
        for c in range(20):
            m = max(m, abs(A[r, c]))
        if not (m > 0.0) or not np.isfinite(m):
            return 0.0
        for c in range(20):
            A[r, c] /= m
    minpiv = np.inf
    for k in range(10):
        p = k
        pv = abs(A[k, k])
        for r in range(k + 1, 10):
            if abs(A[r, k]) > pv:
                pv = abs(A[r, k])
                p = r
        if pv <= _GJ_TOL:
            return 0.0
        minpiv = min(minpiv, pv)
        if p != k:
            for c in range(k, 20):
                tmp = A[k, c]
                A[k, c] = A[p, c]
                A[p, c] = tmp
        inv = 1.0 / A[k, k]
        for c in range(k, 20):
            A[k, c] *= inv
        for r in range(10):
            if r != k:
                f = A[r, k]
                if f != 0.0:
                    for c in range(k, 20):
                        A[r, c] -= f * A[k, c]
    return minpiv


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _pmul_acc(a, b, sign, out):
    """out += sign * a * b (polynomials, low degree first)."""
    for i in range(a.shape[0]):
        ai = sign * a[i]
        for j in range(b.shape[0]):
            out[i + j] += ai * b[j]


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _bmatrix(G, Bx, By, Bc):
    """The rows k = e4 - z e5, l = e6 - z e7, m = e8 - z e9 of the reduced system as polynomials in z.

    Bx[r], By[r] (degree 3) multiply x and y, Bc[r] (degree 4) is the constant; low degree first.
    """
    for r in range(3):
        a = 4 + 2 * r
        b = a + 1
        Bx[r, 0] = G[a, 12]
        Bx[r, 1] = G[a, 11] - G[b, 12]
        Bx[r, 2] = G[a, 10] - G[b, 11]
        Bx[r, 3] = -G[b, 10]
        By[r, 0] = G[a, 15]
        By[r, 1] = G[a, 14] - G[b, 15]
        By[r, 2] = G[a, 13] - G[b, 14]
        By[r, 3] = -G[b, 13]
        Bc[r, 0] = G[a, 19]
        Bc[r, 1] = G[a, 18] - G[b, 19]
        Bc[r, 2] = G[a, 17] - G[b, 18]
        Bc[r, 3] = G[a, 16] - G[b, 17]
        Bc[r, 4] = -G[b, 16]


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _det_poly(Bx, By, Bc, w, n):
    """n = det [[Bx0 By0 Bc0], [Bx1 By1 Bc1], [Bx2 By2 Bc2]], degree 10 (11 coefficients); w (3, 8) scratch."""
    w[:] = 0.0
    n[:] = 0.0
    p1 = w[0]
    p2 = w[1]
    p3 = w[2, :7]
    _pmul_acc(By[1], Bc[2], 1.0, p1)  # degree 7
    _pmul_acc(Bc[1], By[2], -1.0, p1)
    _pmul_acc(Bc[1], Bx[2], 1.0, p2)  # degree 7
    _pmul_acc(Bx[1], Bc[2], -1.0, p2)
    _pmul_acc(Bx[1], By[2], 1.0, p3)  # degree 6
    _pmul_acc(By[1], Bx[2], -1.0, p3)
    _pmul_acc(Bx[0], p1, 1.0, n)
    _pmul_acc(By[0], p2, 1.0, n)
    _pmul_acc(Bc[0], p3, 1.0, n)


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _eval_row(Bx, By, Bc, r, z, rev):
    """Row r of B at z (rev False) or, for rev True and u = 1/z, row r of u^4 B(1/u) (same null vector)."""
    if not rev:
        x = 0.0
        y = 0.0
        c = Bc[r, 4]
        for k in range(3, -1, -1):
            x = x * z + Bx[r, k]
            y = y * z + By[r, k]
            c = c * z + Bc[r, k]
        return x, y, c
    u = z
    # u^3 p(1/u) has the reversed coefficients
    x = 0.0
    y = 0.0
    c = 0.0
    for k in range(4):
        x = x * u + Bx[r, k]
        y = y * u + By[r, k]
    for k in range(5):
        c = c * u + Bc[r, k]
    return x * u, y * u, c


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _monomials(x, y, z, mon, deriv):
    """Values (row 0) and, if deriv, x-, y-, z-derivatives (rows 1-3) of the 20 monomials in Nistér's order."""
    x2 = x * x
    y2 = y * y
    z2 = z * z
    xy = x * y
    xz = x * z
    yz = y * z
    v = mon[0]
    v[0] = x2 * x
    v[1] = y2 * y
    v[2] = x2 * y
    v[3] = x * y2
    v[4] = x2 * z
    v[5] = x2
    v[6] = y2 * z
    v[7] = y2
    v[8] = xy * z
    v[9] = xy
    v[10] = x * z2
    v[11] = xz
    v[12] = x
    v[13] = y * z2
    v[14] = yz
    v[15] = y
    v[16] = z2 * z
    v[17] = z2
    v[18] = z
    v[19] = 1.0
    if not deriv:
        return
    d = mon[1]
    d[:] = 0.0
    d[0] = 3.0 * x2
    d[2] = 2.0 * xy
    d[3] = y2
    d[4] = 2.0 * xz
    d[5] = 2.0 * x
    d[8] = yz
    d[9] = y
    d[10] = z2
    d[11] = z
    d[12] = 1.0
    d = mon[2]
    d[:] = 0.0
    d[1] = 3.0 * y2
    d[2] = x2
    d[3] = 2.0 * xy
    d[6] = 2.0 * yz
    d[7] = 2.0 * y
    d[8] = xz
    d[9] = x
    d[13] = z2
    d[14] = z
    d[15] = 1.0
    d = mon[3]
    d[:] = 0.0
    d[4] = x2
    d[6] = y2
    d[8] = xy
    d[10] = 2.0 * xz
    d[11] = x
    d[13] = 2.0 * yz
    d[14] = y
    d[16] = 3.0 * z2
    d[17] = 2.0 * z
    d[18] = 1.0


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _residual(G, mon, full=False):
    """Max over the ten reduced cubics f_r = mon_r + sum_c G[r, c] mon_c of |f_r| / (sum of |terms|): the
    relative residual, about 1e-15..1e-12 at an exact root (rounding), row 0 of mon = monomial values."""
    res = 0.0
    c0 = 0 if full else 10
    for r in range(10):
        f = 0.0 if full else mon[0, r]
        a = abs(f)
        for c in range(c0, 20):
            t = G[r, c] * mon[0, c]
            f += t
            a += abs(t)
        if a > 0.0:
            res = max(res, abs(f) / a)
    return res


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _refine_xyz(G, x, y, z, mon, full=False):
    """Gauss-Newton on the ten reduced cubics (least squares by modified Gram-Schmidt on [J | -f]);
    at most _GN_ITERS steps, returns the iterate with the smallest residual. mon: (8, 20) scratch.
    full: G is the unreduced constraint matrix (f_r = sum_c G[r, c] mon_c over all 20 monomials)."""
    cstart = 0 if full else 10
    _monomials(x, y, z, mon, np.bool_(False))
    res = _residual(G, mon, full)
    bx = x
    by = y
    bz = z
    best = res
    for _ in range(_GN_ITERS):
        if res <= _EXACT_REL_RESIDUAL:
            break
        _monomials(x, y, z, mon, np.bool_(True))
        j0 = mon[4, :10]
        j1 = mon[5, :10]
        j2 = mon[6, :10]
        b = mon[7, :10]
        for r in range(10):
            if full:
                f = 0.0
                jx = 0.0
                jy = 0.0
                jz = 0.0
            else:
                f = mon[0, r]
                jx = mon[1, r]
                jy = mon[2, r]
                jz = mon[3, r]
            for c in range(cstart, 20):
                gr = G[r, c]
                f += gr * mon[0, c]
                jx += gr * mon[1, c]
                jy += gr * mon[2, c]
                jz += gr * mon[3, c]
            j0[r] = jx
            j1[r] = jy
            j2[r] = jz
            b[r] = -f
        r00 = np.sqrt(np.dot(j0, j0))
        if not (r00 > 0.0):
            break
        j0 /= r00
        r01 = np.dot(j0, j1)
        j1 -= r01 * j0
        r02 = np.dot(j0, j2)
        j2 -= r02 * j0
        c0 = np.dot(j0, b)
        b -= c0 * j0
        r11 = np.sqrt(np.dot(j1, j1))
        if not (r11 > 1e-14 * r00):
            break
        j1 /= r11
        r12 = np.dot(j1, j2)
        j2 -= r12 * j1
        c1 = np.dot(j1, b)
        b -= c1 * j1
        r22 = np.sqrt(np.dot(j2, j2))
        if not (r22 > 1e-14 * r00):
            break
        c2 = np.dot(j2, b) / r22
        d2 = c2 / r22
        d1 = (c1 - r12 * d2) / r11
        d0 = (c0 - r01 * d1 - r02 * d2) / r00
        if not (np.isfinite(d0) and np.isfinite(d1) and np.isfinite(d2)):
            break
        x += d0
        y += d1
        z += d2
        _monomials(x, y, z, mon, np.bool_(False))
        res = _residual(G, mon, full)
        if res < best:
            best = res
            bx = x
            by = y
            bz = z
        if abs(d0) + abs(d1) + abs(d2) <= 1e-15 * (1.0 + abs(x) + abs(y) + abs(z)):
            break
    return bx, by, bz


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _make_work():
    return (np.empty((4, 9)), np.empty((9, 5)), np.empty((5, 9)), np.empty(5), np.empty((10, 20)),
            np.empty((3, 4)), np.empty((3, 4)), np.empty((3, 5)), np.empty((3, 8)), np.empty(11),
            make_root_work(10), np.empty((8, 20)))


@nb.njit(cache=True, nogil=True, inline="always")  # one call site: no library of its own
def _solve_sample(x1, x2, idx, out, m, work):
    """Append the essential matrices of one five-point sample to out starting at row m; returns the new m, or
    -1 (nothing appended) when every elimination is ill-conditioned: the sample is then for
    :func:`_fallback_kernel` (the action-matrix eigen-solve, compiled only when a batch needs it)."""
    basis, M, V, beta, A, Bx, By, Bc, pw, npoly, rw, mon = work
    if not _null_basis(x1, x2, idx, basis, M, V, beta):
        return m
    # the elimination's conditioning depends on which null vector plays W: if it is poor, retry with the
    # basis mixed by fixed orthogonal 4x4 matrices and keep the best-conditioned attempt
    best_piv = 0.0
    best_k = np.int64(-1)  # np.int64: not a literal (a literal argument is one more compiled specialisation)
    for k in range(_MIX.shape[0]):
        if k > 0:
            _mix_basis(basis, k, M)
        _constraint_matrix(basis, A)
        piv = _gauss_jordan(A)
        if k == 0 and piv >= _RETRY_PIVOT:
            best_k = k
            break
        if piv > best_piv:
            best_piv = piv
            best_k = k
    else:
        if best_piv < _FALLBACK_PIVOT:
            # every elimination of Nister's block is ill-conditioned (rare; near-degenerate, mostly small
            # baselines): solve this sample with the action matrix of the cubic-monomial block instead
            return -1
        if best_k != _MIX.shape[0] - 1:
            _mix_basis(basis, best_k, M)
            _constraint_matrix(basis, A)
            _gauss_jordan(A)
    _bmatrix(A, Bx, By, Bc)
    _det_poly(Bx, By, Bc, pw, npoly)
    nr = real_roots_ws(npoly, rw)
    roots = rw[6]
    rev = rw[7]
    for i in range(nr):
        z = roots[i]
        r0x, r0y, r0c = _eval_row(Bx, By, Bc, np.int64(0), z, rev[i])
        r1x, r1y, r1c = _eval_row(Bx, By, Bc, np.int64(1), z, rev[i])
        r2x, r2y, r2c = _eval_row(Bx, By, Bc, np.int64(2), z, rev[i])
        # null vector (x, y, 1) ~ the largest cross product of two rows
        best = -1.0
        v0 = 0.0
        v1 = 0.0
        v2 = 0.0
        for pair in range(3):
            if pair == 0:
                ax, ay, ac, bx, by, bc = r0x, r0y, r0c, r1x, r1y, r1c
            elif pair == 1:
                ax, ay, ac, bx, by, bc = r0x, r0y, r0c, r2x, r2y, r2c
            else:
                ax, ay, ac, bx, by, bc = r1x, r1y, r1c, r2x, r2y, r2c
            c0 = ay * bc - ac * by
            c1 = ac * bx - ax * bc
            c2 = ax * by - ay * bx
            nn = c0 * c0 + c1 * c1 + c2 * c2
            if nn > best:
                best = nn
                v0 = c0
                v1 = c1
                v2 = c2
        if not (best > 0.0) or not np.isfinite(best):
            continue
        # E ~ x X + y Y + z Z + W with (x, y) = (v0, v1) / v2; multiply through by v2 (and by u = 1/z if rev)
        if rev[i]:
            u = z
            cx = u * v0
            cy = u * v1
            cz = v2
            cw = u * v2
        else:
            cx = v0
            cy = v1
            cz = z * v2
            cw = v2
        # polish (x, y, z) on the ten reduced cubics when the root came out inexact (clustered roots make the
        # degree-10 polynomial ill-conditioned; the reduced system is not)
        if abs(cw) > 1e-4 * max(abs(cx), abs(cy), abs(cz)):
            x = cx / cw
            y = cy / cw
            zz = cz / cw
            x, y, zz = _refine_xyz(A, x, y, zz, mon, np.bool_(False))
            cx = x
            cy = y
            cz = zz
            cw = 1.0
        nrm = 0.0
        for k in range(9):
            e = cx * basis[0, k] + cy * basis[1, k] + cz * basis[2, k] + cw * basis[3, k]
            out[m, k // 3, k % 3] = e
            nrm += e * e
        if not (nrm > 0.0) or not np.isfinite(nrm):
            continue
        s = 1.0 / np.sqrt(nrm)
        for a in range(3):
            for b in range(3):
                out[m, a, b] *= s
        if _essential_residual(out[m]) > 1e-11:
            # a root the polish could not make exact (ill-conditioned sample): project onto the manifold
            if not _project_essential(out[m]) or _epipolar_residual(x1, x2, idx, out[m]) > _FIT_TOL:
                continue
        m += 1
    return m


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _epipolar_residual(x1, x2, idx, E):
    """max |x2^T E x1| over the sample's correspondences."""
    r = 0.0
    for i in range(idx.shape[0]):
        u1 = x1[idx[i], 0]
        v1 = x1[idx[i], 1]
        u2 = x2[idx[i], 0]
        v2 = x2[idx[i], 1]
        a0 = E[0, 0] * u1 + E[0, 1] * v1 + E[0, 2]
        a1 = E[1, 0] * u1 + E[1, 1] * v1 + E[1, 2]
        a2 = E[2, 0] * u1 + E[2, 1] * v1 + E[2, 2]
        r = max(r, abs(u2 * a0 + v2 * a1 + a2))
    return r


# Stewenius' monomial order: the ten cubics, then the action basis x^2 xy xz y^2 yz z^2 x y z 1
_MON_S = [(3, 0, 0), (2, 1, 0), (2, 0, 1), (1, 2, 0), (1, 1, 1), (1, 0, 2), (0, 3, 0), (0, 2, 1), (0, 1, 2),
          (0, 0, 3), (2, 0, 0), (1, 1, 0), (1, 0, 1), (0, 2, 0), (0, 1, 1), (0, 0, 2), (1, 0, 0), (0, 1, 0),
          (0, 0, 1), (0, 0, 0)]
_PERM_S = np.array([_I3[m] for m in _MON_S], dtype=np.int64)


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _solve_action_matrix(x1, x2, idx, basis, out, m, A):
    """Fallback for ill-conditioned samples: eigen-decomposition of the 10x10 action matrix of x."""
    _constraint_matrix(basis, A)  # kept unreduced: the polish runs on it
    As = np.empty((10, 20))
    for j in range(20):
        for r in range(10):
            As[r, j] = A[r, _PERM_S[j]]
    mon = np.empty((8, 20))
    if _gauss_jordan(As) == 0.0:
        return m
    Mc = np.zeros((10, 10), dtype=np.complex128)
    for i in range(6):  # x * (x^2, xy, xz, y^2, yz, z^2) are the first six cubics
        for j in range(10):
            Mc[i, j] = -As[i, 10 + j]
    Mc[6, 0] = 1.0  # x * x = x^2, x * y = xy, x * z = xz, x * 1 = x
    Mc[7, 1] = 1.0
    Mc[8, 2] = 1.0
    Mc[9, 6] = 1.0
    w, V = np.linalg.eig(Mc)
    for k in range(10):
        if abs(w[k].imag) > 1e-8 * max(1.0, abs(w[k].real)):
            continue
        # eigenvector ~ (.., x, y, z, 1): rotate its phase to make it real
        j = 6
        for q in range(7, 10):
            if abs(V[q, k]) > abs(V[j, k]):
                j = q
        ph = np.conj(V[j, k]) / abs(V[j, k])
        cx = (V[6, k] * ph).real
        cy = (V[7, k] * ph).real
        cz = (V[8, k] * ph).real
        cw = (V[9, k] * ph).real
        if abs(cw) > 1e-4 * max(abs(cx), abs(cy), abs(cz)):
            cx, cy, cz = _refine_xyz(A, cx / cw, cy / cw, cz / cw, mon, np.bool_(True))
            cw = 1.0
        nrm = 0.0
        for q in range(9):
            e = cx * basis[0, q] + cy * basis[1, q] + cz * basis[2, q] + cw * basis[3, q]
            out[m, q // 3, q % 3] = e
            nrm += e * e
        if not (nrm > 0.0) or not np.isfinite(nrm):
            continue
        sc = 1.0 / np.sqrt(nrm)
        for a in range(3):
            for b in range(3):
                out[m, a, b] *= sc
        if _essential_residual(out[m]) > 1e-11 and not _project_essential(out[m]):
            continue
        if _epipolar_residual(x1, x2, idx, out[m]) > _FIT_TOL:
            continue
        m += 1
    return m


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _essential_residual(E):
    """max(|det E|, max |2 E E^T E - tr(E E^T) E|) for a unit-norm E."""
    det = (E[0, 0] * (E[1, 1] * E[2, 2] - E[1, 2] * E[2, 1]) - E[0, 1] * (E[1, 0] * E[2, 2] - E[1, 2] * E[2, 0])
           + E[0, 2] * (E[1, 0] * E[2, 1] - E[1, 1] * E[2, 0]))
    res = abs(det)
    # E E^T (symmetric) by hand: no temporaries
    s00 = E[0, 0] * E[0, 0] + E[0, 1] * E[0, 1] + E[0, 2] * E[0, 2]
    s11 = E[1, 0] * E[1, 0] + E[1, 1] * E[1, 1] + E[1, 2] * E[1, 2]
    s22 = E[2, 0] * E[2, 0] + E[2, 1] * E[2, 1] + E[2, 2] * E[2, 2]
    s01 = E[0, 0] * E[1, 0] + E[0, 1] * E[1, 1] + E[0, 2] * E[1, 2]
    s02 = E[0, 0] * E[2, 0] + E[0, 1] * E[2, 1] + E[0, 2] * E[2, 2]
    s12 = E[1, 0] * E[2, 0] + E[1, 1] * E[2, 1] + E[1, 2] * E[2, 2]
    tr = s00 + s11 + s22
    for j in range(3):
        c0 = s00 * E[0, j] + s01 * E[1, j] + s02 * E[2, j]
        c1 = s01 * E[0, j] + s11 * E[1, j] + s12 * E[2, j]
        c2 = s02 * E[0, j] + s12 * E[1, j] + s22 * E[2, j]
        res = max(res, abs(2.0 * c0 - tr * E[0, j]), abs(2.0 * c1 - tr * E[1, j]), abs(2.0 * c2 - tr * E[2, j]))
    return res


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _project_essential(E):
    """E <- U diag(1, 1, 0) V^T / sqrt(2) in place (3x3 Jacobi eigen-solve); False if E has rank < 2."""
    M = E.copy()
    return _project3(M, True, E)


@nb.njit(cache=True, nogil=True)
def _batch_kernel(x1, x2, samples):
    """(Es (M, 3, 3), owner (M,), pending (P,)): the solutions of every sample but the ``pending`` ones, whose
    eliminations were all ill-conditioned (rare; see :func:`_fallback_kernel`)."""
    B = samples.shape[0]
    out = np.empty((10 * B + 10, 3, 3))
    owner = np.empty(10 * B + 10, dtype=np.int64)
    pending = np.empty(B, dtype=np.int64)
    m = np.int64(0)
    p = 0
    work = _make_work()
    for b in range(B):
        m2 = _solve_sample(x1, x2, samples[b], out, m, work)
        if m2 < 0:
            pending[p] = b
            p += 1
            continue
        for k in range(m, m2):
            owner[k] = b
        m = m2
    return out[:m].copy(), owner[:m].copy(), pending[:p].copy()


@nb.njit(cache=True, nogil=True)
def _fallback_kernel(x1, x2, samples, pending):
    """(Es, owner) of the samples ``pending`` (rows of samples) by the action-matrix eigen-solve, with the null
    basis exactly as :func:`_solve_sample` left it (the QR basis, mixed by _MIX[0]). A kernel of its own, so
    that its LAPACK eigen-solve (complex) compiles only when a batch has such a sample."""
    P = pending.shape[0]
    out = np.empty((10 * P + 10, 3, 3))
    owner = np.empty(10 * P + 10, dtype=np.int64)
    m = np.int64(0)
    work = _make_work()
    basis, M, V, beta, A = work[0], work[1], work[2], work[3], work[4]
    for q in range(P):
        b = pending[q]
        idx = samples[b]
        if not _null_basis(x1, x2, idx, basis, M, V, beta):
            continue
        _mix_basis(basis, np.int64(1), M)  # stores the QR basis in M, as the first re-mix in _solve_sample does
        _mix_basis(basis, np.int64(0), M)
        m2 = _solve_action_matrix(x1, x2, idx, basis, out, m, A)
        for k in range(m, m2):
            owner[k] = b
        m = m2
    return out[:m].copy(), owner[:m].copy()


def five_point_batch_kernel(x1, x2, samples):
    """Core of :func:`five_point_batch` (no input checks: float64 C-contiguous (N, 2) points, int64 (B, 5)
    samples): (Es (M, 3, 3), owner (M,)), the solutions ordered by sample. Two compiled kernels: the
    elimination for every sample and, only for a batch that has ill-conditioned samples, the action-matrix
    eigen-solve for those (merged back in sample order)."""
    Es, owner, pending = _batch_kernel(x1, x2, samples)
    if len(pending) == 0:
        return Es, owner
    Es2, owner2 = _fallback_kernel(x1, x2, samples, pending)
    owner = np.concatenate([owner, owner2])
    order = np.argsort(owner, kind="stable")
    return np.concatenate([Es, Es2])[order], owner[order]


def five_point_batch(x1, x2, samples) -> tuple[np.ndarray, np.ndarray]:
    """Five-point essential matrices for a batch of samples of NORMALISED correspondences.

    ``x1``, ``x2``: (N, 2); ``samples``: (B, 5) int rows into them. Returns (Es (M, 3, 3), owner (M,)):
    every real solution of every sample (0..10 per sample, unit Frobenius norm), owner = its sample row.
    Degenerate samples (dependent constraints, e.g. coincident or collinear points) give none.
    """
    x1, x2, s = _check_batch(x1, x2, samples, 5)
    return five_point_batch_kernel(x1, x2, s)


def five_point(x1, x2) -> np.ndarray:
    """All real essential matrices (k, 3, 3), k in 0..10, for five NORMALISED correspondences x1, x2 (5, 2)."""
    from ransac._checks import as_points, check_same_length

    x1 = as_points(x1, "x1", 2)
    x2 = as_points(x2, "x2", 2)
    check_same_length(x1, x2, "x1", "x2")
    if len(x1) != 5:
        raise ValueError(f"x1 and x2 must hold exactly 5 correspondences, got {len(x1)}")
    Es, _ = five_point_batch_kernel(x1, x2, np.arange(5, dtype=np.int64)[None])
    return Es
