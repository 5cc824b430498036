"""Spatially coherent inlier masks (the labelling of Graph-Cut RANSAC, Barath & Matas, CVPR 2018).

Real correspondences of one rigid scene come in neighbourhoods: near a correct match (x1, x2) there are other
correct matches, close in image 1 *and* in image 2. A mismatch that happens to fall within the threshold of its
epipolar line often has none: in the 4-D correspondence space (x1, y1, x2, y2) its nearest correspondences are
other mismatches. GC-RANSAC labels the rows by minimising

    E(L) = sum_i D_i(L_i) + lam * #{(i, j) in G : L_i != L_j}  [- lam * (1 - 2 w) * sum_{i inlier} deg_i]

over labellings L in {inlier, outlier}^N, G the neighbourhood graph, with the data term D_i(outlier) = 1,
D_i(inlier) = (r_i / (band * t))^2 for r_i <= band * t (+inf beyond). Here G is the symmetric k-nearest-
neighbour graph in the 4-D space (an edge when either row is among the other's k nearest; exact, a k-d tree), and
E is minimised approximately by iterated conditional modes (sequential sweeps, each row taking its label of lower
energy given its neighbours' labels, from the threshold mask, until no label changes: the energy never rises).
With r_i ~ 0 a row is then dropped when at least 1 / lam more of its neighbours are outliers than inliers; close
to the threshold it needs more support.

The bracketed term, w = min(the inlier ratio of the threshold mask, 1/2): the plain Potts term pulls every row
towards the majority label of its neighbours, so where outliers are the majority (w < 1/2) even spatially random
labels would push true inliers out (measured on synthetic scenes with uniform outliers: 80 % outliers, N = 200, F1
0.455 -> 0.220). The term centres the pull on w there: a row is only pushed out by fewer inlier neighbours than
the inlier ratio predicts (2 lam (w deg_i - n_in,i) in its label decision). For w >= 1/2 it is the plain Potts
energy.

OpenCV's USAC_ACCURATE uses a labelling of this kind inside its local optimisation (max-flow on a grid graph);
here it only *removes* rows from the returned mask (a row is an inlier when r <= t and the labelling says inlier),
so the threshold keeps its meaning (docs/thresholds.md).
"""
from __future__ import annotations

import numba as nb
import numpy as np


_LEAF = 8


@nb.njit(cache=True, nogil=True)
def _kd_build(points):
    """A k-d tree over the rows of ``points``: (perm, node lo, hi, split axis (-1: leaf), split value, children)."""
    n, d = points.shape
    perm = np.arange(n)
    cap = n + 2                                        # leaves hold > _LEAF / 2 rows: under n / 2 nodes
    lo = np.empty(cap, np.int64)
    hi = np.empty(cap, np.int64)
    axis = np.full(cap, -1, np.int64)
    value = np.zeros(cap)
    left = np.full(cap, -1, np.int64)
    right = np.full(cap, -1, np.int64)
    lo[0], hi[0] = 0, n
    count = 1
    stack = np.empty(cap, np.int64)
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        a, b = lo[node], hi[node]
        if b - a <= _LEAF:
            continue
        best, ax = -1.0, 0
        for c in range(d):
            mn, mx = np.inf, -np.inf
            for q in range(a, b):
                v = points[perm[q], c]
                mn = min(mn, v)
                mx = max(mx, v)
            if mx - mn > best:
                best, ax = mx - mn, c
        if best <= 0.0:
            continue                                   # all rows equal: a leaf however many
        seg = perm[a:b].copy()
        order = np.argsort(points[seg, ax], kind="mergesort")
        for q in range(b - a):
            perm[a + q] = seg[order[q]]
        mid = a + (b - a) // 2
        axis[node] = ax
        value[node] = points[perm[mid], ax]
        left[node], right[node] = count, count + 1
        lo[count], hi[count] = a, mid
        lo[count + 1], hi[count + 1] = mid, b
        stack[top] = count
        stack[top + 1] = count + 1
        top += 2
        count += 2
    return perm, lo, hi, axis, value, left, right


@nb.njit(cache=True, nogil=True)
def _knn(points, k, query):
    """Exact k nearest neighbours (N, k) of the rows of ``points`` where ``query`` holds (Euclidean; k-d tree; the
    other rows of the result are -1). Among rows at equal distance the one found first is kept."""
    n, d = points.shape
    perm, lo, hi, axis, value, left, right = _kd_build(points)
    out = np.full((n, k), -1, np.int64)
    best_d = np.empty(k)
    best_i = np.empty(k, np.int64)
    depth = 2 * len(lo) + 2
    stack = np.empty(depth, np.int64)
    gaps = np.empty(depth)
    offs = np.empty((depth, d))        # per stack entry: the query's offset to the node's cell along each axis
    for i in range(n):
        if not query[i]:
            continue
        m = 0
        stack[0] = 0
        gaps[0] = 0.0
        offs[0, :] = 0.0
        top = 1
        while top > 0:
            top -= 1
            node = stack[top]
            if m == k and gaps[top] > best_d[k - 1]:
                continue
            if axis[node] < 0:
                for q in range(lo[node], hi[node]):
                    j = perm[q]
                    if j == i:
                        continue
                    dist = 0.0
                    for c in range(d):
                        e = points[i, c] - points[j, c]
                        dist += e * e
                    if m < k:
                        t = m
                        m += 1
                    elif dist < best_d[k - 1]:
                        t = k - 1
                    else:
                        continue
                    while t > 0 and best_d[t - 1] > dist:
                        best_d[t] = best_d[t - 1]
                        best_i[t] = best_i[t - 1]
                        t -= 1
                    best_d[t] = dist
                    best_i[t] = j
                continue
            ax = axis[node]
            diff = points[i, ax] - value[node]
            near, far = (left[node], right[node]) if diff < 0.0 else (right[node], left[node])
            # the far child: the offset along the split axis becomes |diff| (Arya & Mount's incremental distance)
            g0 = gaps[top]
            o = offs[top, ax]
            for c in range(d):
                offs[top + 1, c] = offs[top, c]
            stack[top], gaps[top] = far, g0 - o * o + diff * diff
            offs[top, ax] = abs(diff)
            stack[top + 1], gaps[top + 1] = near, g0     # the near side first
            top += 2
        for t in range(m):
            out[i, t] = best_i[t]
    return out


@nb.njit(cache=True, nogil=True)
def _symmetric_csr(nn):
    """CSR (ptr, neighbours) of the undirected graph with an edge i - j when j is in row i of ``nn`` or i in row j
    (rows of -1: none)."""
    n, k = nn.shape
    rev_cnt = np.zeros(n + 1, np.int64)
    for i in range(n):
        for t in range(k):
            if nn[i, t] >= 0:
                rev_cnt[nn[i, t] + 1] += 1
    for i in range(n):
        rev_cnt[i + 1] += rev_cnt[i]
    rev = np.empty(n * k, np.int64)
    fill = rev_cnt[:-1].copy()
    for i in range(n):
        for t in range(k):
            j = nn[i, t]
            if j >= 0:
                rev[fill[j]] = i
                fill[j] += 1
    stamp = np.full(n, -1, np.int64)
    ptr = np.zeros(n + 1, np.int64)
    nbr = np.empty(2 * n * k, np.int64)
    e = 0
    for i in range(n):
        for t in range(k):
            j = nn[i, t]
            if j >= 0 and stamp[j] != i:
                stamp[j] = i
                nbr[e] = j
                e += 1
        for q in range(rev_cnt[i], rev_cnt[i + 1]):
            j = rev[q]
            if stamp[j] != i:
                stamp[j] = i
                nbr[e] = j
                e += 1
        ptr[i + 1] = e
    return ptr, nbr[:e]


def knn_graph(points: np.ndarray, k: int, query: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Symmetric k-NN graph of ``points`` (N, d) in CSR form (ptr (N + 1,), neighbours), each edge once per end:
    an edge i - j when j is among the k nearest rows of a row i where ``query`` holds (default: every row)."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    n = len(points)
    k = min(int(k), n - 1)
    if k < 1:
        return np.zeros(n + 1, np.int64), np.zeros(0, np.int64)
    query = np.ones(n, np.bool_) if query is None else np.ascontiguousarray(query, dtype=np.bool_)
    return _symmetric_csr(_knn(points, k, query))


@nb.njit(cache=True, nogil=True)
def coherent_labels(residuals, threshold, band, lam, ptr, nbr, max_sweeps, ratio=0.5):
    """ICM minimisation of the labelling energy of the module docstring (``ratio`` = w; 0.5: plain Potts), from
    the mask r <= threshold. Returns the labels (bool, N) and the sweeps run."""
    n = len(residuals)
    lab = np.empty(n, np.bool_)
    for i in range(n):
        lab[i] = residuals[i] <= threshold
    bt = band * threshold
    sweeps = 0
    for _ in range(max_sweeps):
        sweeps += 1
        changed = 0
        for i in range(n):
            n_in = 0
            for q in range(ptr[i], ptr[i + 1]):
                if lab[nbr[q]]:
                    n_in += 1
            deg = ptr[i + 1] - ptr[i]
            r = residuals[i]
            new = False
            if r <= bt:
                u = r / bt
                new = u * u + 2.0 * lam * (ratio * deg - n_in) < 1.0
            if new != lab[i]:
                lab[i] = new
                changed += 1
        if changed == 0:
            break
    return lab, sweeps


def coherent_mask(data: np.ndarray, residuals: np.ndarray, threshold: float, k: int, lam: float, band: float,
                  max_sweeps: int = 20) -> np.ndarray:
    """The rows with r <= threshold that the spatial-coherence labelling (module docstring) keeps as inliers."""
    residuals = np.ascontiguousarray(residuals, dtype=np.float64)
    inl = residuals <= threshold
    if len(residuals) < 2 or lam <= 0.0:
        return inl
    ptr, nbr = knn_graph(np.ascontiguousarray(data, dtype=np.float64), k)
    lab, _ = coherent_labels(residuals, float(threshold), float(band), float(lam), ptr, nbr, int(max_sweeps),
                             min(float(inl.mean()), 0.5))
    return inl & lab
