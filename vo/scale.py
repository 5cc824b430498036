"""Translation scale of each keyframe pair (monocular E gives the direction of t only).

Modes (``SCALE_MODES``), recorded in every output:

- ``"triangulation"`` (default, honest monocular): the first keyframe pair has unit baseline; each next
  pair's baseline is chained from the points its tracks triangulated before (:class:`TrackMapScale`: each
  track's point is triangulated between its first view and its latest keyframe, and the new baseline is
  the robust 1-D fit that puts those points on the new image's rays). When too few such points exist,
  the pair falls back to :class:`TriangulationScale` (median of distance ratios between corresponding
  points triangulated in consecutive pairs), else to the scene-depth prior, else to the last scale (the
  loop, :mod:`vo.pipeline`, later corrects such a break with the camera's height above the ground plane,
  :mod:`vo.ground`, where the map shows one). Scale-free in absolute terms
  (the trajectory is up to one global scale, so evaluate after Sim(3) alignment).
- ``"gt"``: the ground-truth step length between the two keyframes (like the classic mono-VO demos).
- ``"depth"``: metric, median of depth-image value / triangulated unit-baseline depth over inliers.
- ``"none"``: unit steps.

Points here are in the *keyframe* (camera-1) frame of a pair, triangulated for |t| = 1 (X2 = R X1 + t).
"""
from __future__ import annotations

import numpy as np

SCALE_MODES = ("triangulation", "gt", "depth", "none")


def parallax_deg(points: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Angle (degrees) between the two viewing rays of each point X1 (camera 1 at 0, camera 2 at -R^T t)."""
    c2 = -R.T @ t
    r1 = points
    r2 = points - c2
    cos = np.einsum("ij,ij->i", r1, r2) / np.maximum(np.linalg.norm(r1, axis=1) * np.linalg.norm(r2, axis=1), 1e-300)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def distance_ratio_scale(prev_points: np.ndarray, cur_points: np.ndarray, *, max_offsets: int = 12,
                         min_pairs: int = 10) -> float | None:
    """Median of |P_i - P_j| / |Q_i - Q_j| over point pairs (P: previous pair's metric points, Q: unit points).

    Rows correspond (same track). Pairs are (i, i + k mod M) for a few evenly spread offsets k, so every
    point takes part and most pairs are far apart. None when there are too few usable pairs.
    """
    m = prev_points.shape[0]
    if m < 3:
        return None
    offsets = np.unique(np.linspace(1, m - 1, num=min(max_offsets, m - 1)).astype(np.int64))
    i = np.tile(np.arange(m), offsets.size)
    j = (i + np.repeat(offsets, m)) % m
    dp = np.linalg.norm(prev_points[i] - prev_points[j], axis=1)
    dq = np.linalg.norm(cur_points[i] - cur_points[j], axis=1)
    ok = (dq > 1e-9) & (dp > 1e-9) & np.isfinite(dp) & np.isfinite(dq)
    if ok.sum() < min_pairs:
        return None
    # very short pairs are dominated by triangulation noise
    dmed = np.median(dq[ok])
    ok &= dq > 0.05 * dmed
    if ok.sum() < min_pairs:
        return None
    s = float(np.median(dp[ok] / dq[ok]))
    return s if np.isfinite(s) and s > 0 else None


class TriangulationScale:
    """Chains relative scale through consecutive keyframe pairs (see module docstring).

    ``update`` gets the pair's (R, t) with |t| = 1, its triangulated unit-baseline points in the keyframe
    frame, and the feature ids of those points in the keyframe and in the new image; it returns the pair's
    baseline length in the units of the first pair (1.0) and whether it was measured (else the last value).
    """

    def __init__(self, *, min_common: int = 12, min_parallax_deg: float = 0.5, max_depth: float = 150.0):
        self.min_common = int(min_common)
        self.min_parallax_deg = float(min_parallax_deg)
        self.max_depth = float(max_depth)
        self.last_scale = 1.0
        self._ids: np.ndarray | None = None  # sorted ids of points in the shared keyframe
        self._pts: np.ndarray | None = None  # their metric positions (in that keyframe's frame)
        self.started = False

    def break_chain(self) -> None:
        """The next pair does not share a keyframe with the last measured one."""
        self._ids = None
        self._pts = None

    def _good(self, X, R, t):
        z2 = (X @ R.T + t)[:, 2]
        ok = (X[:, 2] > 0) & (z2 > 0) & (X[:, 2] < self.max_depth) & np.isfinite(X).all(axis=1)
        return ok & (parallax_deg(X, R, t) >= self.min_parallax_deg)

    def update(self, R, t, points, ref_ids, cur_ids) -> tuple[float, bool]:
        R = np.asarray(R, dtype=np.float64)
        t = np.asarray(t, dtype=np.float64).ravel()
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        ref_ids = np.asarray(ref_ids, dtype=np.int64)
        cur_ids = np.asarray(cur_ids, dtype=np.int64)
        good = self._good(points, R, t) if points.shape[0] else np.zeros(0, dtype=bool)
        scale, measured = None, False
        if not self.started:
            scale, measured = 1.0, True
            self.started = True
        elif self._ids is not None and good.any():
            ids_g, pts_g = ref_ids[good], points[good]
            order = np.argsort(ids_g, kind="stable")
            ids_g, pts_g = ids_g[order], pts_g[order]
            common, ia, ib = np.intersect1d(self._ids, ids_g, assume_unique=False, return_indices=True)
            if common.size >= self.min_common:
                scale = distance_ratio_scale(self._pts[ia], pts_g[ib])
                measured = scale is not None
        if scale is None:
            scale = self.last_scale
        self.last_scale = float(scale)
        # points of this pair in the new keyframe's frame, metric (units of the first pair)
        if good.any():
            Xc = (points[good] @ R.T + t) * scale
            ids = cur_ids[good]
            order = np.argsort(ids, kind="stable")
            self._ids, self._pts = ids[order], Xc[order]
        else:
            self._ids, self._pts = None, None
        return float(scale), measured


def gt_step_scale(T_world_kf_gt: np.ndarray | None, T_world_cur_gt: np.ndarray | None) -> float | None:
    """Distance between the two ground-truth camera centres, or None when either pose is unknown."""
    if T_world_kf_gt is None or T_world_cur_gt is None:
        return None
    d = np.asarray(T_world_cur_gt)[:3, 3] - np.asarray(T_world_kf_gt)[:3, 3]
    if not np.all(np.isfinite(d)):
        return None
    return float(np.linalg.norm(d))


def depth_scale(depth: np.ndarray | None, pixels: np.ndarray, points: np.ndarray, *,
                min_valid: int = 8, max_depth_m: float = 80.0) -> float | None:
    """Metric scale from a keyframe depth image (metres, 0 = unknown) at the points' keyframe pixels.

    ``points`` are unit-baseline triangulated points in the keyframe frame (rows match ``pixels``);
    the scale is median(depth / z) over points with valid depth. None when too few are valid.
    """
    if depth is None or points.shape[0] == 0:
        return None
    h, w = depth.shape[:2]
    u = np.rint(pixels[:, 0]).astype(np.int64)
    v = np.rint(pixels[:, 1]).astype(np.int64)
    inside = (u >= 0) & (v >= 0) & (u < w) & (v < h)
    d = np.zeros(points.shape[0])
    d[inside] = depth[v[inside], u[inside]]
    z = points[:, 2]
    ok = inside & (d > 0) & (d < max_depth_m) & (z > 1e-6) & np.isfinite(z)
    if ok.sum() < min_valid:
        return None
    s = float(np.median(d[ok] / z[ok]))
    return s if np.isfinite(s) and s > 0 else None


def _midpoint(c1, r1, c2, r2):
    """Midpoints of the closest approach of rays c1 + a r1 and c2 + b r2 (rows), with a, b and parallax (deg)."""
    w = c1 - c2
    aa = np.einsum("ij,ij->i", r1, r1)
    bb = np.einsum("ij,ij->i", r1, r2)
    cc = np.einsum("ij,ij->i", r2, r2)
    dd = np.einsum("ij,ij->i", r1, w)
    ee = np.einsum("ij,ij->i", r2, w)
    den = aa * cc - bb * bb
    den = np.where(np.abs(den) < 1e-15, np.nan, den)
    a = (bb * ee - cc * dd) / den
    b = (aa * ee - bb * dd) / den
    X = 0.5 * (c1 + a[:, None] * r1 + c2 + b[:, None] * r2)
    cos = bb / np.sqrt(aa * cc)
    return X, a, b, np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


class TrackMapScale:
    """Relative scale chained through the tracks' triangulated points ("triangulation" mode).

    Each track keeps its first observation (camera centre and bearing in the world frame) and a world
    point triangulated (midpoint) between that first view and the latest keyframe that saw it, so the
    points of long tracks use long baselines. A new keyframe pair (R, t) with |t| = 1 gets the baseline
    ``s`` that best places the points already triangulated *before* this pair on the new image's rays:
    with X the point in the keyframe frame and (u, v) its normalised observation, X_cur = R X + s t gives
    per point a 1-D least-squares equation in s; the robust solution (weighted median, then a trimmed
    least-squares fit) is the pair's scale. The first pair has s = 1. When too few points qualify, the
    pair falls back to the distance-ratio estimate of :class:`TriangulationScale` on the pair's own
    triangulated points, else to the last scale. Memory: only tracks alive in the newest keyframe.
    """

    # off-chain frames (measure) may use map points of lower parallax than the chain: the resection's
    # weights already discount them, and right after a slow first pair few points reach even 0.3 deg (30
    # of 1171 on rotation seed 1, too few for frames that then got no translation at all)
    measure_min_parallax_deg = 0.2
    max_weight_ratio = 1e9  # cap of a point's weight in the resection's least squares (x median weight)
    # the pairwise chain keeps this pair's points in the scale finally chosen (map, pairwise or prior), not
    # in its own candidate's: otherwise its next distance ratio is off by their quotient
    rescale_pairwise = True
    start_max_share = 0.1  # share of all weight one point may hold in the resection's robust start (1: no cap)

    def __init__(self, *, min_points: int = 15, min_parallax_deg: float = 0.5, max_depth: float = 150.0,
                 min_depth: float = 0.5, inlier_px: float = 2.0, min_support: float = 0.3):
        self.min_points = int(min_points)
        self.min_depth = float(min_depth)  # in units of the last baseline
        self.min_support = float(min_support)
        self.min_parallax_deg = float(min_parallax_deg)
        self.max_depth = float(max_depth)
        self.inlier_px = float(inlier_px)
        self.pairwise = TriangulationScale()
        self.last_scale = 1.0
        self.started = False
        self.last_source = "first"
        # when no tracked point links a pair to the earlier ones (e.g. after a long pure rotation lost every
        # track), its baseline is set so that its points' median depth equals the last measured median scene
        # depth (scene-depth continuity), instead of repeating the last baseline. False: last baseline
        self.depth_prior = True
        self._depth_ref = None  # median depth of the last measured pair's own points (map units)
        self._clear()

    def _clear(self):
        self._ids = np.zeros(0, dtype=np.int64)
        self._c0 = np.zeros((0, 3))  # first camera centre (world)
        self._r0 = np.zeros((0, 3))  # first bearing (world)
        self._P = np.zeros((0, 3))  # triangulated world point (NaN: not yet)
        self._b = np.zeros(0)  # parallax of that triangulation (deg)

    def break_chain(self) -> None:
        """Forget all tracks (after a failure the next pair cannot be related to the earlier ones)."""
        self._clear()
        self.pairwise.break_chain()

    def map_points(self) -> tuple[np.ndarray, np.ndarray]:
        """The tracks' world points (M, 3) (NaN rows: not triangulated) and their parallax (M,) in degrees."""
        return self._P, self._b

    def rescale_about(self, C: np.ndarray, lam: float) -> None:
        """Scale the map by ``lam`` about the world point ``C`` (points, first camera centres, baselines)."""
        self._P = C + lam * (self._P - C)
        self._c0 = C + lam * (self._c0 - C)
        self.last_scale *= lam
        if self._depth_ref is not None:
            self._depth_ref *= lam
        if self.pairwise._pts is not None:
            self.pairwise._pts = self.pairwise._pts * lam
        self.pairwise.last_scale *= lam

    def _resect(self, X_kf, R, t, xn_cur, f, parallax_deg):
        """Robust s with X_cur = R X_kf + s t through the normalised observations (see class docstring).

        Each point's equation is weighted by the inverse of its expected variance in s: observation noise
        (grows with depth, shrinks with the distance to the epipole) plus the depth uncertainty of the
        map point (depth / parallax of its triangulation).
        """
        a = X_kf @ R.T
        u, v = xn_cur[:, 0], xn_cur[:, 1]
        c = np.stack([a[:, 0] - u * a[:, 2], a[:, 1] - v * a[:, 2]], 1)
        e = np.stack([t[0] - u * t[2], t[1] - v * t[2]], 1)
        ee = np.einsum("ij,ij->i", e, e)
        ok = ee > 1e-10
        if ok.sum() < self.min_points:
            return None
        c, e, ee, a = c[ok], e[ok], ee[ok], a[ok]
        depth = np.maximum(a[:, 2], 1e-9)
        par = np.radians(np.maximum(parallax_deg[ok], 1e-3))
        si = -np.einsum("ij,ij->i", c, e) / ee
        s0 = self.last_scale
        var = (depth + s0) ** 2 / ee + (depth / par) ** 2
        w = 1.0 / var
        # no single point may dominate (a mis-triangulated near point would get a huge weight)
        w = np.minimum(w, self.max_weight_ratio * np.median(w))
        # weighted median first (robust start), then weighted least squares on the points that agree
        order = np.argsort(si)
        # the start only: no single point may hold more than start_max_share of the weight (one near,
        # mis-tracked point can hold half of it and would become the start); the least squares keep all
        ws = np.minimum(w, self.start_max_share * np.sum(w)) if self.start_max_share < 1.0 else w
        cw = np.cumsum(ws[order])
        s = si[order][np.searchsorted(cw, 0.5 * cw[-1])]
        for _ in range(3):
            z = a[:, 2] + s * t[2]
            r = np.linalg.norm(c + s * e, axis=1) / np.maximum(np.abs(z), 1e-9) * f
            inl = (r < self.inlier_px) & (z > 0)
            if inl.sum() < max(self.min_points, self.min_support * r.size):
                return None
            # s_i has variance var_i; equivalently weight the linear equations by w * ee
            s = float(np.sum(w[inl] * ee[inl] * si[inl]) / np.sum(w[inl] * ee[inl]))
        return s if np.isfinite(s) and s > 0 else None

    def measure(self, *, T_world_kf, R, t, xn_cur, ids, f) -> float | None:
        """Baseline of kf -> cur from the map points alone, without changing any state (None: too few).

        For frames that do not become keyframes (too little parallax): their pose is placed between
        keyframes, the map and the chain stay as they are.
        """
        if not self.started or self._ids.size == 0:
            return None
        R = np.asarray(R, dtype=np.float64)
        t = np.asarray(t, dtype=np.float64).ravel()
        t = t / max(np.linalg.norm(t), 1e-300)
        ids = np.asarray(ids, dtype=np.int64)
        Rk, Ck = T_world_kf[:3, :3], T_world_kf[:3, 3]
        pos = np.clip(np.searchsorted(self._ids, ids), 0, self._ids.size - 1)
        have = self._ids[pos] == ids
        have[have] = np.isfinite(self._P[pos[have], 0]) & (self._b[pos[have]] >= self.measure_min_parallax_deg)
        if have.sum() < self.min_points:
            return None
        X_kf = (self._P[pos[have]] - Ck) @ Rk
        front = (X_kf[:, 2] > self.min_depth * self.last_scale) & (X_kf[:, 2] < self.max_depth * self.last_scale)
        if front.sum() < self.min_points:
            return None
        return self._resect(X_kf[front], R, t, xn_cur[have][front], f, self._b[pos[have]][front])

    def _pair_depth(self, points, R, t, min_parallax_deg: float = 0.3) -> float | None:
        """Median depth (keyframe frame, unit baseline) of a pair's own triangulated points, or None."""
        if points is None:
            return None
        P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        ok = np.isfinite(P).all(axis=1) & (P[:, 2] > 0)
        ok[ok] = parallax_deg(P[ok], R, t) >= min_parallax_deg
        if ok.sum() < self.min_points:
            return None
        z = float(np.median(P[ok, 2]))
        return z if z > 0 else None

    def update(self, *, T_world_kf, R, t, xn_ref, xn_cur, ids, f, points=None, points_index=None):
        """Scale of the pair kf -> cur and the map update; returns (scale, measured).

        ``xn_ref``/``xn_cur`` (N, 2) normalised inlier observations, ``ids`` (N,) their track ids, ``f`` the
        focal length (px, for the residual test); ``points``/``points_index`` the pair's own triangulated
        points (unit baseline, keyframe frame, rows of the inputs) for the fallback.
        """
        R = np.asarray(R, dtype=np.float64)
        t = np.asarray(t, dtype=np.float64).ravel()
        t = t / max(np.linalg.norm(t), 1e-300)
        ids = np.asarray(ids, dtype=np.int64)
        Rk, Ck = T_world_kf[:3, :3], T_world_kf[:3, 3]
        pos = np.searchsorted(self._ids, ids)
        pos = np.clip(pos, 0, max(self._ids.size - 1, 0))
        known = (self._ids.size > 0) & (self._ids[pos] == ids) if self._ids.size else np.zeros(ids.size, bool)
        s, measured = None, False
        if not self.started:
            s, measured, self.last_source = 1.0, True, "first"
            self.started = True
            if points is not None:  # seed the pairwise chain too
                self.pairwise.update(R, t, points, ids[points_index], ids[points_index])
        else:
            have = known.copy()
            have[known] = np.isfinite(self._P[pos[known], 0]) & (self._b[pos[known]] >= self.min_parallax_deg)
            if have.sum() >= self.min_points:
                X_kf = (self._P[pos[have]] - Ck) @ Rk  # world -> keyframe frame
                front = ((X_kf[:, 2] > self.min_depth * self.last_scale)
                         & (X_kf[:, 2] < self.max_depth * self.last_scale))
                if front.sum() >= self.min_points:
                    s = self._resect(X_kf[front], R, t, xn_cur[have][front], f, self._b[pos[have]][front])
                    if s is not None:
                        measured, self.last_source = True, "map"
            if points is not None:
                sp, mp = self.pairwise.update(R, t, points, ids[points_index], ids[points_index])
                if s is None and mp:
                    s, measured, self.last_source = sp, True, "pairwise"
            if s is None and self.depth_prior and self._depth_ref is not None:
                zs = self._pair_depth(points, R, t)
                if zs is not None:
                    s, self.last_source = self._depth_ref / zs, "depth_prior"
            if s is None:
                s, self.last_source = self.last_scale, "last"
            self.pairwise.last_scale = s
            if self.rescale_pairwise and points is not None and self.pairwise._pts is not None and sp > 0:
                self.pairwise._pts = self.pairwise._pts * (s / sp)  # its points in the chosen scale
        self.last_scale = float(s)
        # map update: add new tracks (first seen in the keyframe), re-triangulate all from their first view
        Rc = Rk @ R.T
        Cc = Ck - Rc @ (s * t)
        new = ~known
        ids_all = np.concatenate([self._ids[pos[known]], ids[new]]) if self._ids.size else ids[new]
        c0 = np.concatenate([self._c0[pos[known]], np.broadcast_to(Ck, (int(new.sum()), 3))]) \
            if self._ids.size else np.broadcast_to(Ck, (ids.size, 3)).copy()
        rk = np.c_[xn_ref[new], np.ones(int(new.sum()))] @ Rk.T
        r0 = np.concatenate([self._r0[pos[known]], rk]) if self._ids.size else rk
        cur = np.concatenate([xn_cur[known], xn_cur[new]])
        rc = np.c_[cur, np.ones(cur.shape[0])] @ Rc.T
        X, a, b, par = _midpoint(c0, r0, np.broadcast_to(Cc, c0.shape), rc)
        good = np.isfinite(X).all(axis=1) & (a > 0) & (b > 0)
        X[~good] = np.nan
        order = np.argsort(ids_all, kind="stable")
        self._ids, self._c0, self._r0 = ids_all[order], np.ascontiguousarray(c0[order]), r0[order]
        self._P, self._b = X[order], np.where(good, par, 0.0)[order]
        if measured and self.last_source != "depth_prior":
            zs = self._pair_depth(points, R, t)
            if zs is not None:
                self._depth_ref = s * zs
        return float(s), measured
