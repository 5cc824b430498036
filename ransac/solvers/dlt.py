"""Homography solvers: Hartley normalisation, the minimal 4-point solver and the weighted DLT.

Convention: ``H`` maps image-1 pixels to image-2 pixels, ``x2 ~ H @ [x1, y1, 1]``
(as ``cv2.findHomography(pts1, pts2)``). Every solver returns ``H`` scaled to
unit Frobenius norm with ``H[2, 2] >= 0``.
"""
from __future__ import annotations

import numba
import numpy as np

# |det| of a normalised point triple below this counts as collinear (normalised
# points have mean distance sqrt(2) from their centroid, so a triangle's
# determinant is O(1) for a well spread sample)
COLLINEAR_EPS = 1e-6


def hartley_normalization(x: np.ndarray, weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Similarity transforms that move points to their centroid and scale mean distance to sqrt(2).

    ``x`` is (..., n, 2); returns ``(xn, T)`` with xn (..., n, 2) the normalised
    points and T (..., 3, 3) with ``[xn, 1] = T @ [x, 1]``. With ``weights``
    (..., n) the centroid and mean distance are weighted.
    """
    x = np.asarray(x, dtype=np.float64)
    if weights is None:
        c = x.mean(axis=-2, keepdims=True)
        d = np.sqrt(((x - c) ** 2).sum(axis=-1)).mean(axis=-1)
    else:
        w = np.asarray(weights, dtype=np.float64)
        ws = w.sum(axis=-1, keepdims=True)
        c = (w[..., None] * x).sum(axis=-2, keepdims=True) / ws[..., None]
        d = (w * np.sqrt(((x - c) ** 2).sum(axis=-1))).sum(axis=-1) / ws[..., 0]
    s = np.sqrt(2.0) / np.where(d > 0, d, 1.0)
    xn = (x - c) * s[..., None, None]
    T = np.zeros(x.shape[:-2] + (3, 3))
    T[..., 0, 0] = s
    T[..., 1, 1] = s
    T[..., 0, 2] = -s * c[..., 0, 0]
    T[..., 1, 2] = -s * c[..., 0, 1]
    T[..., 2, 2] = 1.0
    return xn, T


def _similarity_inverse(T: np.ndarray) -> np.ndarray:
    """Inverse of the (..., 3, 3) scale-and-translate matrices made by :func:`hartley_normalization`."""
    s = T[..., 0, 0]
    Ti = np.zeros_like(T)
    Ti[..., 0, 0] = 1.0 / s
    Ti[..., 1, 1] = 1.0 / s
    Ti[..., 0, 2] = -T[..., 0, 2] / s
    Ti[..., 1, 2] = -T[..., 1, 2] / s
    Ti[..., 2, 2] = 1.0
    return Ti


def normalize_homography(H: np.ndarray) -> np.ndarray:
    """Scale (..., 3, 3) homographies to unit Frobenius norm with H[2, 2] >= 0."""
    H = np.asarray(H, dtype=np.float64)
    n = np.sqrt((H * H).sum(axis=(-2, -1)))
    sgn = np.where(H[..., 2, 2] < 0, -1.0, 1.0)
    return H * (sgn / np.where(n > 0, n, 1.0))[..., None, None]


def _triangle_dets(x: np.ndarray) -> np.ndarray:
    """Signed doubled areas (..., 4) of the triangles (012), (013), (023), (123) of 4 points (..., 4, 2)."""
    def det(a, b, c):
        return ((x[..., b, 0] - x[..., a, 0]) * (x[..., c, 1] - x[..., a, 1])
                - (x[..., b, 1] - x[..., a, 1]) * (x[..., c, 0] - x[..., a, 0]))
    return np.stack([det(0, 1, 2), det(0, 1, 3), det(0, 2, 3), det(1, 2, 3)], axis=-1)


def four_point_sample_ok(x1n: np.ndarray, x2n: np.ndarray, eps: float = COLLINEAR_EPS) -> np.ndarray:
    """Which 4-point samples can give a physical homography (B,) bool.

    ``x1n``, ``x2n`` are (B, 4, 2) *normalised* points. A sample is rejected when
    any three of its points are collinear in either image, or when the four
    triangles do not all keep (or all flip) their orientation between the
    images: a homography of points on one side of the line at infinity scales
    every triangle's signed area by factors of one sign.
    """
    d1 = _triangle_dets(x1n)
    d2 = _triangle_dets(x2n)
    nondeg = (np.abs(d1) > eps).all(axis=-1) & (np.abs(d2) > eps).all(axis=-1)
    s = np.sign(d1) * np.sign(d2)
    consistent = (s == s[..., :1]).all(axis=-1)
    return nondeg & consistent


def _basis_map(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Homographies (B, 3, 3) sending the projective basis e1, e2, e3, (1,1,1) to 4 points (B, 4, 2).

    Returns ``(A, det)``: with P = [p1 p2 p3] (homogeneous columns) and
    P @ lam = p4, A = P @ diag(lam). ``det`` is det(P) (0 for a degenerate triple).
    """
    B = x.shape[0]
    P = np.ones((B, 3, 3))
    P[:, 0, :] = x[:, :3, 0]
    P[:, 1, :] = x[:, :3, 1]
    p4 = np.ones((B, 3))
    p4[:, 0] = x[:, 3, 0]
    p4[:, 1] = x[:, 3, 1]
    det = np.linalg.det(P)
    ok = np.abs(det) > 1e-300
    P_safe = np.where(ok[:, None, None], P, np.eye(3))
    lam = np.linalg.solve(P_safe, p4[..., None])[..., 0]
    return P_safe * lam[:, None, :], det


def homography_4pt(x1: np.ndarray, x2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact homographies of a batch of 4-point samples.

    ``x1``, ``x2`` are (B, 4, 2) pixel points; returns ``(H, ok)`` with H (B, 3, 3)
    (x2 ~ H x1, unit Frobenius norm) and ok (B,) False for degenerate samples
    (three collinear points in either image or inconsistent orientation),
    whose H is meaningless. Each sample is Hartley-normalised on its own;
    H = A2 @ inv(A1) where Ai maps the projective basis to the sample in image i.
    """
    x1 = np.asarray(x1, dtype=np.float64)
    x2 = np.asarray(x2, dtype=np.float64)
    x1n, T1 = hartley_normalization(x1)
    x2n, T2 = hartley_normalization(x2)
    ok = four_point_sample_ok(x1n, x2n)
    A1, det1 = _basis_map(x1n)
    A2, _ = _basis_map(x2n)
    # inv(A1) = adj(A1) / det(A1); the scale is irrelevant for a homography
    A1i = _adjugate(A1)
    Hn = A2 @ A1i
    H = _similarity_inverse(T2) @ Hn @ T1
    return normalize_homography(H), ok


def _adjugate(A: np.ndarray) -> np.ndarray:
    """Adjugate of (B, 3, 3) matrices (inverse times determinant)."""
    a = A
    C = np.empty_like(a)
    C[:, 0, 0] = a[:, 1, 1] * a[:, 2, 2] - a[:, 1, 2] * a[:, 2, 1]
    C[:, 0, 1] = a[:, 0, 2] * a[:, 2, 1] - a[:, 0, 1] * a[:, 2, 2]
    C[:, 0, 2] = a[:, 0, 1] * a[:, 1, 2] - a[:, 0, 2] * a[:, 1, 1]
    C[:, 1, 0] = a[:, 1, 2] * a[:, 2, 0] - a[:, 1, 0] * a[:, 2, 2]
    C[:, 1, 1] = a[:, 0, 0] * a[:, 2, 2] - a[:, 0, 2] * a[:, 2, 0]
    C[:, 1, 2] = a[:, 0, 2] * a[:, 1, 0] - a[:, 0, 0] * a[:, 1, 2]
    C[:, 2, 0] = a[:, 1, 0] * a[:, 2, 1] - a[:, 1, 1] * a[:, 2, 0]
    C[:, 2, 1] = a[:, 0, 1] * a[:, 2, 0] - a[:, 0, 0] * a[:, 2, 1]
    C[:, 2, 2] = a[:, 0, 0] * a[:, 1, 1] - a[:, 0, 1] * a[:, 1, 0]
    return C


def homography_dlt(x1: np.ndarray, x2: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray | None:
    """Weighted, Hartley-normalised DLT homography from n >= 4 correspondences.

    ``x1``, ``x2`` are (n, 2) pixels, ``weights`` (n,) >= 0 multiply each
    point's two squared algebraic residuals. Returns H (3, 3) (x2 ~ H x1, unit
    Frobenius norm) or None when the points are degenerate (fewer than 4 with
    positive weight, or the null space is not one-dimensional).
    """
    x1 = np.asarray(x1, dtype=np.float64)
    x2 = np.asarray(x2, dtype=np.float64)
    if len(x1) > 8:
        # many rows: the 9x9 normal matrix A^T W A (the points are normalised, so squaring
        # the condition number is harmless), everything in one compiled call
        return homography_dlt_rows(np.hstack([x1[:, :2], x2[:, :2]]), weights)
    if weights is not None:
        w = np.asarray(weights, dtype=np.float64)
        keep = w > 0
        if not keep.all():
            x1, x2, w = x1[keep], x2[keep], w[keep]
    else:
        w = None
    n = len(x1)
    if n < 4:
        return None
    ww = np.ones(n) if w is None else w
    a, T1 = _hartley_2d(x1, ww)
    b, T2 = _hartley_2d(x2, ww)
    # few rows: SVD of the 2n x 9 DLT matrix, two rows per correspondence
    # [0, -a, y2 a] and [a, 0, -x2 a]  (a = (x, y, 1))
    ah = np.empty((n, 3))
    ah[:, :2] = a
    ah[:, 2] = 1.0
    A = np.zeros((n, 2, 9))
    A[:, 0, 3:6] = -ah
    A[:, 0, 6:9] = b[:, 1:2] * ah
    A[:, 1, 0:3] = ah
    A[:, 1, 6:9] = -b[:, 0:1] * ah
    if w is not None:
        A *= np.sqrt(w)[:, None, None]
    _, sv, vt = np.linalg.svd(A.reshape(2 * n, 9), full_matrices=False)
    sv2 = sv * sv
    if len(sv2) < 9:
        sv2 = np.concatenate([sv2, np.zeros(9 - len(sv2))])
    # degenerate when the null space is not one-dimensional
    if sv2[7] <= 1e-20 * sv2[0]:
        return None
    Hn = vt[-1].reshape(3, 3)
    H = _similarity_inverse(T2) @ Hn @ T1
    if not np.isfinite(H).all():
        return None
    return normalize_homography(H)


@numba.njit(cache=True)
def _hartley_2d_kernel(x, w):
    sw = 0.0
    cx = 0.0
    cy = 0.0
    for i in range(x.shape[0]):
        sw += w[i]
        cx += w[i] * x[i, 0]
        cy += w[i] * x[i, 1]
    cx /= sw
    cy /= sw
    d = 0.0
    for i in range(x.shape[0]):
        d += w[i] * np.sqrt((x[i, 0] - cx) ** 2 + (x[i, 1] - cy) ** 2)
    d /= sw
    s = np.sqrt(2.0) / d if d > 0 else 1.0
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        out[i, 0] = (x[i, 0] - cx) * s
        out[i, 1] = (x[i, 1] - cy) * s
    return out, cx, cy, s


def _hartley_2d(x: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`hartley_normalization` of one weighted (n, 2) set, in a single fused pass."""
    xn, cx, cy, s = _hartley_2d_kernel(np.ascontiguousarray(x), np.ascontiguousarray(w))
    T = np.array([[s, 0.0, -s * cx], [0.0, s, -s * cy], [0.0, 0.0, 1.0]])
    return xn, T


# --------------------------------------------------------------------------- fused minimal solver
@numba.njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _normalise4(p, off, out):
    """Hartley-normalise the 4 points p[k, off:off+2] into out (4, 2); returns (cx, cy, s)."""
    cx = 0.25 * (p[0, off] + p[1, off] + p[2, off] + p[3, off])
    cy = 0.25 * (p[0, off + 1] + p[1, off + 1] + p[2, off + 1] + p[3, off + 1])
    d = 0.0
    for k in range(4):
        d += np.sqrt((p[k, off] - cx) ** 2 + (p[k, off + 1] - cy) ** 2)
    d *= 0.25
    s = np.sqrt(2.0) / d if d > 0 else 1.0
    for k in range(4):
        out[k, 0] = (p[k, off] - cx) * s
        out[k, 1] = (p[k, off + 1] - cy) * s
    return cx, cy, s


@numba.njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _tri(x, a, b, c):
    return (x[b, 0] - x[a, 0]) * (x[c, 1] - x[a, 1]) - (x[b, 1] - x[a, 1]) * (x[c, 0] - x[a, 0])


@numba.njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _sample_ok(u, v, eps):
    """Same rule as :func:`four_point_sample_ok` for one pair of normalised 4-point sets."""
    sign = 0.0
    for t in range(4):
        # the triangles (0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3); plain int64 indices (literal arguments
        # would compile _tri once per triangle)
        i0 = 0 if t < 3 else 1
        i1 = 1 if t < 2 else 2
        i2 = 2 if t == 0 else 3
        d1 = _tri(u, i0, i1, i2)
        d2 = _tri(v, i0, i1, i2)
        if not (abs(d1) > eps and abs(d2) > eps):
            return False
        s = 1.0 if (d1 > 0) == (d2 > 0) else -1.0
        if t == 0:
            sign = s
        elif s != sign:
            return False
    return True


@numba.njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _basis(x, A):
    """A (3, 3) = [p1 p2 p3] diag(lam) with [p1 p2 p3] lam = p4 (homogeneous points of x (4, 2))."""
    # columns p_k = (x_k, y_k, 1); solve by Cramer's rule with the adjugate
    a00, a01, a02 = x[0, 0], x[1, 0], x[2, 0]
    a10, a11, a12 = x[0, 1], x[1, 1], x[2, 1]
    c0 = a11 - a12
    c1 = a12 - a10
    c2 = a10 - a11
    det = a00 * c0 + a01 * c1 + a02 * c2
    b0, b1 = x[3, 0], x[3, 1]
    # adj(P) rows times p4 = (b0, b1, 1)
    l0 = (c0 * b0 + (a02 - a01) * b1 + (a01 * a12 - a02 * a11)) / det
    l1 = (c1 * b0 + (a00 - a02) * b1 + (a02 * a10 - a00 * a12)) / det
    l2 = (c2 * b0 + (a01 - a00) * b1 + (a00 * a11 - a01 * a10)) / det
    A[0, 0] = a00 * l0
    A[0, 1] = a01 * l1
    A[0, 2] = a02 * l2
    A[1, 0] = a10 * l0
    A[1, 1] = a11 * l1
    A[1, 2] = a12 * l2
    A[2, 0] = l0
    A[2, 1] = l1
    A[2, 2] = l2


@numba.njit(cache=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _adj3(a, out):
    out[0, 0] = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    out[0, 1] = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
    out[0, 2] = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
    out[1, 0] = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    out[1, 1] = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    out[1, 2] = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
    out[2, 0] = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    out[2, 1] = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    out[2, 2] = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]


@numba.njit(cache=True)
def _valid_kernel(data, samples, eps, ok):
    u = np.empty((4, 2))
    v = np.empty((4, 2))
    p = np.empty((4, 4))
    for b in range(samples.shape[0]):
        for k in range(4):
            for j in range(4):
                p[k, j] = data[samples[b, k], j]
        _normalise4(p, np.int64(0), u)
        _normalise4(p, np.int64(2), v)
        ok[b] = _sample_ok(u, v, eps)


@numba.njit(cache=True)
def _minimal_kernel(data, samples, eps, H, ok):
    u = np.empty((4, 2))
    v = np.empty((4, 2))
    p = np.empty((4, 4))
    A1 = np.empty((3, 3))
    A2 = np.empty((3, 3))
    A1i = np.empty((3, 3))
    Hn = np.empty((3, 3))
    for b in range(samples.shape[0]):
        for k in range(4):
            for j in range(4):
                p[k, j] = data[samples[b, k], j]
        cx1, cy1, s1 = _normalise4(p, np.int64(0), u)
        cx2, cy2, s2 = _normalise4(p, np.int64(2), v)
        if not _sample_ok(u, v, eps):
            ok[b] = False
            continue
        _basis(u, A1)
        _basis(v, A2)
        _adj3(A1, A1i)
        for r in range(3):
            for c in range(3):
                Hn[r, c] = A2[r, 0] * A1i[0, c] + A2[r, 1] * A1i[1, c] + A2[r, 2] * A1i[2, c]
        # H = inv(T2) Hn T1, T = [[s, 0, -s cx], [0, s, -s cy], [0, 0, 1]]
        nrm = 0.0
        for r in range(3):
            for c in range(3):
                # (Hn T1)[r, c]
                if c < 2:
                    g = Hn[r, c] * s1
                else:
                    g = Hn[r, 2] - s1 * (cx1 * Hn[r, 0] + cy1 * Hn[r, 1])
                H[b, r, c] = g
        for c in range(3):
            g0 = H[b, 0, c]
            g1 = H[b, 1, c]
            g2 = H[b, 2, c]
            # inv(T2) = [[1/s, 0, cx], [0, 1/s, cy], [0, 0, 1]]
            H[b, 0, c] = g0 / s2 + cx2 * g2
            H[b, 1, c] = g1 / s2 + cy2 * g2
            H[b, 2, c] = g2
        for r in range(3):
            for c in range(3):
                nrm += H[b, r, c] * H[b, r, c]
        nrm = np.sqrt(nrm)
        good = nrm > 0 and np.isfinite(nrm)
        if good:
            f = (1.0 / nrm) if H[b, 2, 2] >= 0 else (-1.0 / nrm)
            for r in range(3):
                for c in range(3):
                    H[b, r, c] *= f
        ok[b] = good


def homography_4pt_rows(data: np.ndarray, samples: np.ndarray, eps: float = COLLINEAR_EPS):
    """:func:`homography_4pt` on rows ``[x1, y1, x2, y2]`` of ``data`` picked by ``samples`` (B, 4), fused.

    Returns ``(H (B, 3, 3), ok (B,))`` exactly as :func:`homography_4pt` does.
    """
    data = np.ascontiguousarray(data, dtype=np.float64)
    samples = np.ascontiguousarray(samples, dtype=np.int64)
    H = np.zeros((len(samples), 3, 3))
    ok = np.zeros(len(samples), dtype=np.bool_)
    _minimal_kernel(data, samples, eps, H, ok)
    return H, ok


def four_point_rows_ok(data: np.ndarray, samples: np.ndarray, eps: float = COLLINEAR_EPS) -> np.ndarray:
    """:func:`four_point_sample_ok` on rows of ``data`` picked by ``samples`` (B, 4), fused (B,) bool."""
    data = np.ascontiguousarray(data, dtype=np.float64)
    samples = np.ascontiguousarray(samples, dtype=np.int64)
    ok = np.zeros(len(samples), dtype=np.bool_)
    _valid_kernel(data, samples, eps, ok)
    return ok


@numba.njit(cache=True)
def _inverse_kernel(H, Hi):
    a = np.empty((3, 3))
    out = np.empty((3, 3))
    for m in range(H.shape[0]):
        mx = 0.0
        for r in range(3):
            for c in range(3):
                a[r, c] = H[m, r * 3 + c]
                mx = max(mx, abs(a[r, c]))
        _adj3(a, out)
        det = a[0, 0] * out[0, 0] + a[0, 1] * out[1, 0] + a[0, 2] * out[2, 0]
        if abs(det) > 1e-14 * mx * mx * mx:
            for r in range(3):
                for c in range(3):
                    Hi[m, r * 3 + c] = out[r, c] / det
        else:
            for j in range(9):
                Hi[m, j] = 0.0


def inverse_flat(H9: np.ndarray) -> np.ndarray:
    """Inverses of (M, 9) flattened homographies; singular ones give all zeros (infinite transfer)."""
    Hi = np.empty_like(H9)
    _inverse_kernel(H9, Hi)
    return Hi



@numba.njit(cache=True)
def _dlt_rows_kernel(X, w, unit):
    """Weighted normalised DLT straight from rows [x1, y1, x2, y2] of X: (H (3, 3) unit norm, ok).

    Three passes over the rows (centroids, mean distances, normal matrix), no temporaries;
    rows with weight <= 0 are skipped (``unit``: all weights 1).
    """
    n = X.shape[0]
    H = np.zeros((3, 3))
    sw = 0.0
    m = 0
    c1x = c1y = c2x = c2y = 0.0
    for i in range(n):
        wi = 1.0 if unit else w[i]
        if wi > 0:
            m += 1
            sw += wi
            c1x += wi * X[i, 0]
            c1y += wi * X[i, 1]
            c2x += wi * X[i, 2]
            c2y += wi * X[i, 3]
    if m < 4:
        return H, False
    c1x /= sw
    c1y /= sw
    c2x /= sw
    c2y /= sw
    d1 = d2 = 0.0
    for i in range(n):
        wi = 1.0 if unit else w[i]
        if wi > 0:
            d1 += wi * np.sqrt((X[i, 0] - c1x) ** 2 + (X[i, 1] - c1y) ** 2)
            d2 += wi * np.sqrt((X[i, 2] - c2x) ** 2 + (X[i, 3] - c2y) ** 2)
    d1 /= sw
    d2 /= sw
    s1 = np.sqrt(2.0) / d1 if d1 > 0 else 1.0
    s2 = np.sqrt(2.0) / d2 if d2 > 0 else 1.0
    # sums of w p p^T times 1, y2, x2, x2^2 + y2^2 (p = (u, v, 1) normalised image-1 point):
    # six distinct entries (uu, uv, u, vv, v, 1) for each of the four factors
    a0 = a1 = a2 = a3 = a4 = a5 = 0.0
    b0 = b1 = b2 = b3 = b4 = b5 = 0.0
    e0 = e1 = e2 = e3 = e4 = e5 = 0.0
    f0 = f1 = f2 = f3 = f4 = f5 = 0.0
    for i in range(n):
        wi = 1.0 if unit else w[i]
        if wi > 0:
            u = (X[i, 0] - c1x) * s1
            v = (X[i, 1] - c1y) * s1
            x2 = (X[i, 2] - c2x) * s2
            y2 = (X[i, 3] - c2y) * s2
            uu = u * u
            uv = u * v
            vv = v * v
            k1 = wi * y2
            k2 = wi * x2
            k3 = wi * (x2 * x2 + y2 * y2)
            a0 += wi * uu
            a1 += wi * uv
            a2 += wi * u
            a3 += wi * vv
            a4 += wi * v
            a5 += wi
            b0 += k1 * uu
            b1 += k1 * uv
            b2 += k1 * u
            b3 += k1 * vv
            b4 += k1 * v
            b5 += k1
            e0 += k2 * uu
            e1 += k2 * uv
            e2 += k2 * u
            e3 += k2 * vv
            e4 += k2 * v
            e5 += k2
            f0 += k3 * uu
            f1 += k3 * uv
            f2 += k3 * u
            f3 += k3 * vv
            f4 += k3 * v
            f5 += k3
    G = np.empty((4, 3, 3))
    vals = ((a0, a1, a2, a3, a4, a5), (b0, b1, b2, b3, b4, b5), (e0, e1, e2, e3, e4, e5),
            (f0, f1, f2, f3, f4, f5))
    for k in range(4):
        q = vals[k]
        G[k, 0, 0] = q[0]
        G[k, 0, 1] = G[k, 1, 0] = q[1]
        G[k, 0, 2] = G[k, 2, 0] = q[2]
        G[k, 1, 1] = q[3]
        G[k, 1, 2] = G[k, 2, 1] = q[4]
        G[k, 2, 2] = q[5]
    AtA = np.zeros((9, 9))
    for r in range(3):
        for c in range(3):
            AtA[r, c] = G[0, r, c]
            AtA[3 + r, 3 + c] = G[0, r, c]
            AtA[3 + r, 6 + c] = -G[1, r, c]
            AtA[6 + r, 3 + c] = -G[1, r, c]
            AtA[r, 6 + c] = -G[2, r, c]
            AtA[6 + r, c] = -G[2, r, c]
            AtA[6 + r, 6 + c] = G[3, r, c]
    ev, V = np.linalg.eigh(AtA)
    if not (ev[1] > 1e-20 * max(ev[8], 1e-300)):     # null space not one-dimensional
        return H, False
    Hn = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            Hn[r, c] = V[3 * r + c, 0]
    for r in range(3):
        H[r, 0] = Hn[r, 0] * s1
        H[r, 1] = Hn[r, 1] * s1
        H[r, 2] = Hn[r, 2] - s1 * (c1x * Hn[r, 0] + c1y * Hn[r, 1])
    for c in range(3):
        g0 = H[0, c]
        g1 = H[1, c]
        g2 = H[2, c]
        H[0, c] = g0 / s2 + c2x * g2
        H[1, c] = g1 / s2 + c2y * g2
    nrm = 0.0
    for r in range(3):
        for c in range(3):
            nrm += H[r, c] * H[r, c]
    nrm = np.sqrt(nrm)
    if not (nrm > 0 and np.isfinite(nrm)):
        return H, False
    f = (1.0 / nrm) if H[2, 2] >= 0 else (-1.0 / nrm)
    for r in range(3):
        for c in range(3):
            H[r, c] *= f
    return H, True


def homography_dlt_rows(data: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray | None:
    """:func:`homography_dlt` on correspondence rows ``[x1, y1, x2, y2]`` (n, 4) without copying them."""
    data = np.asarray(data, dtype=np.float64)
    if len(data) <= 8:
        return homography_dlt(data[:, 0:2], data[:, 2:4], weights)
    X = data if data.flags.c_contiguous and data.shape[1] == 4 else np.ascontiguousarray(data[:, :4])
    unit = weights is None
    w = np.empty(0) if unit else np.ascontiguousarray(weights, dtype=np.float64).reshape(-1)
    if not unit and len(w) != len(X):
        raise ValueError(f"weights must have {len(X)} entries, got {len(w)}")
    H, ok = _dlt_rows_kernel(X, w, unit)
    return H if ok else None
