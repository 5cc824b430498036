"""Feature front ends: matched pixel pairs between the current keyframe and the newest image.

Three front ends share one interface (:class:`Frontend`):

- ``"auto"`` (default): ``"klt"`` that keeps its tracks through fast motion (:class:`AutoFrontend`): when
  most tracks are lost between two images, those are tracked again from motion-predicted positions
  (their neighbours' flow, their own last flow) over more pyramid levels; on ordinary input it is ``"klt"``;
- ``"klt"``: FAST (or GFTT) corners spread evenly by grid bucketing, tracked frame to frame with
  pyramidal Lucas-Kanade and a forward-backward check, re-detected when too few tracks remain; each track
  is then re-aligned to the patch it was detected on (:mod:`vo.patch_align`, ``align=False`` turns it off),
  which removes LK's frame-to-frame drift (which a bundle adjustment over long tracks would fit) and drops
  tracks that no longer look like their corner;
- ``"orb"``: ORB keypoints matched to the keyframe's with a Hamming brute-force matcher, Lowe's ratio test
  and a mutual (cross) check.

Points handed out are pixels of the *undistorted* image (``cv2.undistortPoints`` with ``P=K`` when the
sequence has distortion coefficients), so they go straight into the two-view estimator with ``K``.
Each match carries a quality score (higher is better: minus the forward-backward error for KLT, minus the
descriptor distance for ORB) for PROSAC ordering.

Keyframes: matches always relate the *reference keyframe* to the newest image. The caller decides after
each image whether it becomes the new keyframe (:meth:`Frontend.accept`) or not (:meth:`Frontend.skip`,
e.g. too little parallax); KLT keeps tracking frame to frame in both cases. Only the previous image is kept
(memory is flat in sequence length).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numpy as np

from vo.patch_align import PatchAligner, Templates

FRONTENDS = ("auto", "klt", "orb")


@dataclass
class Matches:
    """Correspondences keyframe -> current image (undistorted pixels, float64).

    ``ref_ids`` identify the keyframe features, ``cur_ids`` the current image's; after :meth:`Frontend.accept`
    the current image's ids become the next keyframe's ids (so the same 3-D point can be followed through
    consecutive pairs: ``cur_ids`` of one pair meet ``ref_ids`` of the next).
    """

    ref: np.ndarray  # (N, 2) pixels in the keyframe
    cur: np.ndarray  # (N, 2) pixels in the current image
    scores: np.ndarray  # (N,) higher is better
    ref_ids: np.ndarray  # (N,) int64
    cur_ids: np.ndarray  # (N,) int64
    num_features: int = 0  # features alive in the current image (tracked or detected)

    def __len__(self) -> int:
        return int(self.ref.shape[0])

    def median_flow(self) -> float:
        """Median displacement keyframe -> current in pixels (0 when there are no matches)."""
        if len(self) == 0:
            return 0.0
        return float(np.median(np.linalg.norm(self.cur - self.ref, axis=1)))

    @staticmethod
    def empty(num_features: int = 0) -> "Matches":
        z2 = np.zeros((0, 2))
        zi = np.zeros(0, dtype=np.int64)
        return Matches(z2, z2.copy(), np.zeros(0), zi, zi.copy(), num_features)


class _Undistorter:
    """Maps raw pixel coordinates to undistorted pixel coordinates (identity without distortion)."""

    def __init__(self, K: np.ndarray, dist: np.ndarray | None):
        self.K = np.asarray(K, dtype=np.float64)
        d = None if dist is None else np.asarray(dist, dtype=np.float64).ravel()
        self.dist = d if d is not None and d.size and np.any(d != 0) else None

    def __call__(self, pts: np.ndarray) -> np.ndarray:
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        if self.dist is None or pts.shape[0] == 0:
            return pts
        out = cv2.undistortPoints(pts.reshape(-1, 1, 2), self.K, self.dist, P=self.K)
        return out.reshape(-1, 2).astype(np.float64)


def bucket_select(pts: np.ndarray, response: np.ndarray, image_size: tuple[int, int], grid: tuple[int, int],
                  per_cell: int, existing: np.ndarray | None = None, min_distance: float = 8.0) -> np.ndarray:
    """Indices of candidate keypoints kept by grid bucketing (strongest first in each cell).

    ``grid`` is (columns, rows); each cell keeps at most ``per_cell`` points *including* the ``existing``
    (N, 2) points already in it, and no candidate is kept within about ``min_distance`` px of an existing
    point or of a stronger candidate (checked on a grid of ``min_distance`` cells).
    """
    w, h = image_size
    cols, rows = grid
    n = pts.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    cand = np.arange(n)
    md = max(float(min_distance), 1.0)
    fw = int(np.ceil(w / md)) + 2
    fh = int(np.ceil(h / md)) + 2
    fine = np.floor(pts / md).astype(np.int64) + 1
    fine[:, 0] = np.clip(fine[:, 0], 0, fw - 1)
    fine[:, 1] = np.clip(fine[:, 1], 0, fh - 1)
    counts = np.zeros(cols * rows, dtype=np.int64)
    if existing is not None and existing.shape[0]:
        occ = np.zeros((fh, fw), dtype=bool)
        ef = np.floor(existing / md).astype(np.int64) + 1
        ef[:, 0] = np.clip(ef[:, 0], 0, fw - 1)
        ef[:, 1] = np.clip(ef[:, 1], 0, fh - 1)
        # dilate by one fine cell so neighbours across a cell border are also blocked
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                occ[np.clip(ef[:, 1] + dy, 0, fh - 1), np.clip(ef[:, 0] + dx, 0, fw - 1)] = True
        free = ~occ[fine[:, 1], fine[:, 0]]
        cand = cand[free]
        ecx = np.clip((existing[:, 0] * cols / w).astype(np.int64), 0, cols - 1)
        ecy = np.clip((existing[:, 1] * rows / h).astype(np.int64), 0, rows - 1)
        counts = np.bincount(ecy * cols + ecx, minlength=cols * rows)
    if cand.size == 0:
        return cand
    # one candidate per fine cell: the strongest
    fid = fine[cand, 1] * fw + fine[cand, 0]
    order = np.lexsort((-response[cand], fid))
    fs = fid[order]
    first = np.ones(fs.size, dtype=bool)
    first[1:] = fs[1:] != fs[:-1]
    cand = cand[order[first]]
    # at most per_cell per bucket, strongest first
    cx = np.clip((pts[cand, 0] * cols / w).astype(np.int64), 0, cols - 1)
    cy = np.clip((pts[cand, 1] * rows / h).astype(np.int64), 0, rows - 1)
    cell = cy * cols + cx
    order = np.lexsort((-response[cand], cell))
    cs = cell[order]
    start = np.searchsorted(cs, cs, side="left")
    rank = np.arange(cs.size) - start
    keep = rank < (per_cell - counts[cs])
    return cand[order[keep]]


def default_grid(image_size: tuple[int, int], cell_px: int = 80) -> tuple[int, int]:
    """Bucketing grid (columns, rows) with cells of roughly ``cell_px`` pixels."""
    w, h = image_size
    return max(1, int(round(w / cell_px))), max(1, int(round(h / cell_px)))


class Frontend:
    """Common interface: ``track(image) -> Matches``, then ``accept(inlier_mask)`` or ``skip()``."""

    name = "base"
    # how far its keypoints lie from where a point projects, relative to KLT's (which the pixel bounds of the
    # window loop are set for); the map pose's outlier bound is multiplied by it
    pixel_noise = 1.0

    def track(self, image: np.ndarray) -> Matches:  # pragma: no cover - interface
        raise NotImplementedError

    def accept(self, keep: np.ndarray | None = None) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def skip(self) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def current_keypoints(self) -> np.ndarray:
        """All features alive in the newest image (undistorted pixels), for display."""
        return np.zeros((0, 2))

    def keyframe_features(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(ids, undistorted pixels, binary descriptors as uint8 rows) of all the keyframe's features, for
        a search by projection (:mod:`vo.refind`); None for a front end without descriptors."""
        return None


class KLTFrontend(Frontend):
    """FAST/GFTT corners with bucketing, pyramidal LK with a forward-backward check, re-detection.

    ``max_features`` is the target number of tracks; corners are re-detected (filling empty buckets only)
    when fewer than ``min_tracks`` survive. ``fb_threshold`` (px) bounds the forward-backward error.
    ``align`` (default): after each LK step, refine every track against its first patch (affine warp, gain and bias,
    :class:`vo.patch_align.PatchAligner` with ``align_options``) and drop those that fail.
    """

    name = "klt"

    def __init__(self, K, image_size, dist=None, *, detector: str = "fast", max_features: int = 1200,
                 min_tracks: int | None = None, grid: tuple[int, int] | None = None, fast_threshold: int = 20,
                 min_distance: float = 8.0, win_size: int = 11, max_level: int = 3, lk_iterations: int = 10,
                 fb_threshold: float = 1.0, fb_max_level: int = 0, border: int = 8, align: bool = True,
                 align_options: dict | None = None):
        if detector not in ("fast", "gftt"):
            raise ValueError(f"detector must be 'fast' or 'gftt', got {detector!r}")
        self.undistort = _Undistorter(K, dist)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.max_features = int(max_features)
        self.min_tracks = int(min_tracks if min_tracks is not None else max(30, 0.6 * max_features))
        self.grid = tuple(grid) if grid is not None else default_grid(self.image_size)
        cells = self.grid[0] * self.grid[1]
        self.per_cell = max(2, int(np.ceil(1.5 * self.max_features / cells)))
        self.min_distance = float(min_distance)
        self.detector_name = detector
        self.fast_threshold = int(fast_threshold)
        self._fast = cv2.FastFeatureDetector_create(self.fast_threshold, True)
        self._gftt = cv2.GFTTDetector_create(maxCorners=4 * self.max_features, qualityLevel=0.005,
                                             minDistance=self.min_distance, blockSize=3)
        self.lk_params = dict(winSize=(int(win_size), int(win_size)), maxLevel=int(max_level),
                              criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, int(lk_iterations), 0.03))
        self.fb_threshold = float(fb_threshold)
        self.fb_max_level = int(fb_max_level)  # pyramid levels of the backward (check) pass
        self.border = int(border)
        self.aligner = PatchAligner(**(align_options or {})) if align else None
        self._next_id = 0
        self.reset()

    def reset(self) -> None:
        """Forget all tracks and the previous image."""
        self._prev_img: np.ndarray | None = None
        self._img_f = None  # float32 copy of the newest image (for the aligner)
        self._clear_tracks()

    def _clear_tracks(self) -> None:
        """Forget all tracks (and their templates), keep the previous image."""
        self._pts = np.zeros((0, 2), dtype=np.float32)  # raw pixels in the newest image
        self._ids = np.zeros(0, dtype=np.int64)
        self._ref = np.zeros((0, 2))  # undistorted pixels in the keyframe (NaN: not in the keyframe)
        self._scores = np.zeros(0)
        self._cur_und = np.zeros((0, 2))
        self._vel = np.zeros((0, 2), dtype=np.float32)  # last image-to-image displacement (NaN: new track)
        self._tpl = self.aligner.empty() if self.aligner is not None else None  # their templates

    def _sync_velocity(self) -> None:
        """Unknown last flows where the track arrays were re-sliced without them (subclasses)."""
        if self._vel.shape[0] != self._pts.shape[0]:
            self._vel = np.full((self._pts.shape[0], 2), np.nan, dtype=np.float32)

    def _float(self, image: np.ndarray) -> np.ndarray:
        if self._img_f is None or self._img_f[0] is not image:
            self._img_f = (image, image.astype(np.float32))
        return self._img_f[1]

    # -- detection -----------------------------------------------------------------------------------
    def _detect(self, image: np.ndarray, existing: np.ndarray, want: int) -> np.ndarray:
        if want <= 0:
            return np.zeros((0, 2), dtype=np.float32)
        if self.detector_name == "fast":
            kps = self._fast.detect(image)
            if len(kps) < want:  # low-texture image: retry more permissively
                self._fast.setThreshold(max(5, self.fast_threshold // 2))
                kps = self._fast.detect(image)
                self._fast.setThreshold(self.fast_threshold)
        else:
            kps = self._gftt.detect(image)
        if not kps:
            return np.zeros((0, 2), dtype=np.float32)
        pts = cv2.KeyPoint_convert(kps).astype(np.float32).reshape(-1, 2)
        resp = np.fromiter((k.response for k in kps), dtype=np.float64, count=len(kps))
        b = self.border
        w, h = self.image_size
        inside = (pts[:, 0] >= b) & (pts[:, 1] >= b) & (pts[:, 0] < w - b) & (pts[:, 1] < h - b)
        pts, resp = pts[inside], resp[inside]
        idx = bucket_select(pts, resp, self.image_size, self.grid, self.per_cell, existing, self.min_distance)
        if idx.size > want:
            idx = idx[np.argsort(-resp[idx], kind="stable")[:want]]
        return pts[idx]

    def _add(self, image: np.ndarray, with_ref: bool) -> None:
        want = self.max_features - self._pts.shape[0]
        new = self._detect(image, self._pts.astype(np.float64), want)
        if new.shape[0] == 0:
            return
        self._sync_velocity()
        ids = np.arange(self._next_id, self._next_id + new.shape[0], dtype=np.int64)
        self._next_id += new.shape[0]
        und = self.undistort(new)
        self._pts = np.concatenate([self._pts, new.astype(np.float32)])
        self._ids = np.concatenate([self._ids, ids])
        self._cur_und = np.concatenate([self._cur_und, und])
        self._ref = np.concatenate([self._ref, und if with_ref else np.full_like(und, np.nan)])
        self._scores = np.concatenate([self._scores, np.zeros(new.shape[0])])
        self._vel = np.concatenate([self._vel, np.full((new.shape[0], 2), np.nan, dtype=np.float32)])
        if self.aligner is not None:
            self._tpl = Templates.concat(self._tpl, self.aligner.extract(self._float(image), new))

    # -- tracking ------------------------------------------------------------------------------------
    def _lk(self, prev: np.ndarray, image: np.ndarray, p0: np.ndarray, guess: np.ndarray | None = None,
            max_level: int | None = None):
        """Pyramidal LK of raw pixels ``p0`` (N, 2) prev -> image with the forward-backward check.

        ``guess`` (N, 2): initial positions in ``image`` (motion prediction); returns (p1, fb error, ok)."""
        params = dict(self.lk_params)
        if max_level is not None:
            params["maxLevel"] = int(max_level)
        p0 = np.ascontiguousarray(p0, dtype=np.float32).reshape(-1, 1, 2)
        if guess is None:
            p1, st, _ = cv2.calcOpticalFlowPyrLK(prev, image, p0, None, **params)
        else:
            p1, st, _ = cv2.calcOpticalFlowPyrLK(prev, image, p0, np.ascontiguousarray(guess, dtype=np.float32)
                                                 .reshape(-1, 1, 2), flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **params)
        # backward pass starts from the original positions: a correct track converges at full resolution
        # (no pyramid: half the cost of a two-level backward pass, same tracks kept)
        params["maxLevel"] = min(self.fb_max_level, params["maxLevel"])
        pb, st2, _ = cv2.calcOpticalFlowPyrLK(image, prev, p1, p0.copy(), flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
                                              **params)
        p1 = p1.reshape(-1, 2)
        fb = np.linalg.norm(pb.reshape(-1, 2) - p0.reshape(-1, 2), axis=1)
        w, h = self.image_size
        ok = ((st.ravel() == 1) & (st2.ravel() == 1) & (fb < self.fb_threshold) & np.isfinite(p1).all(axis=1)
              & (p1[:, 0] >= 0) & (p1[:, 1] >= 0) & (p1[:, 0] <= w - 1) & (p1[:, 1] <= h - 1))
        return p1, fb, ok

    def _rescue(self, prev: np.ndarray, image: np.ndarray, p0: np.ndarray, p1: np.ndarray, fb: np.ndarray,
                ok: np.ndarray) -> None:
        """Tracks lost by plain LK again, from motion-predicted positions; updates p1, fb, ok in place."""

    def track(self, image: np.ndarray) -> Matches:
        """Track the alive features into ``image``; matches keyframe -> ``image``."""
        prev = self._prev_img
        self._prev_img = image
        if prev is None or self._pts.shape[0] == 0:
            self._clear_tracks()
            return Matches.empty()
        self._sync_velocity()
        p0 = self._pts
        p1, fb, ok = self._lk(prev, image, p0)
        self._rescue(prev, image, p0, p1, fb, ok)
        if self.aligner is not None:
            tpl = self._tpl.take(ok)
            c, A, _, good = self.aligner.align(self._float(image), tpl, p1[ok])
            idx = np.flatnonzero(ok)
            ok[idx[~good]] = False
            tpl.A = A
            tpl = tpl.take(good)
            p1[idx[good]] = c[good]
            fresh = self.aligner.needs_refresh(tpl.A)
            if fresh.any():
                tpl.put(fresh, self.aligner.extract(self._float(image), p1[ok][fresh]))
            self._tpl = tpl
        self._vel = (p1[ok] - p0[ok]).astype(np.float32)
        self._pts = p1[ok].astype(np.float32)
        self._ids = self._ids[ok]
        self._ref = self._ref[ok]
        self._scores = -fb[ok]
        self._cur_und = self.undistort(self._pts)
        has_ref = np.isfinite(self._ref[:, 0])
        return Matches(self._ref[has_ref].copy(), self._cur_und[has_ref].copy(), self._scores[has_ref].copy(),
                       self._ids[has_ref].copy(), self._ids[has_ref].copy(), int(self._pts.shape[0]))

    def accept(self, keep: np.ndarray | None = None) -> None:
        """Make the newest image the keyframe; ``keep`` (bool over the last Matches) drops rejected tracks."""
        self._sync_velocity()
        if keep is not None and self._pts.shape[0]:
            has_ref = np.isfinite(self._ref[:, 0])
            mask = np.ones(self._pts.shape[0], dtype=bool)
            keep = np.asarray(keep, dtype=bool)
            if keep.shape[0] == int(has_ref.sum()):
                mask[np.flatnonzero(has_ref)[~keep]] = False
            self._pts, self._ids = self._pts[mask], self._ids[mask]
            self._cur_und, self._scores, self._vel = self._cur_und[mask], self._scores[mask], self._vel[mask]
            if self._tpl is not None:
                self._tpl = self._tpl.take(mask)
        self._ref = self._cur_und.copy()
        if self._prev_img is not None and self._pts.shape[0] < self.min_tracks:
            self._add(self._prev_img, with_ref=True)

    def skip(self) -> None:
        """Keep the current keyframe; top up tracks only if they ran very low (new ones wait for a keyframe)."""
        if self._prev_img is not None and self._pts.shape[0] < self.min_tracks // 2:
            self._add(self._prev_img, with_ref=False)

    def current_keypoints(self) -> np.ndarray:
        return self._cur_und.copy()


class AutoFrontend(KLTFrontend):
    """KLT that keeps tracking through fast motion.

    Plain KLT while at least ``rescue_below`` of the tracks survive an image. Otherwise each lost track is
    tracked again over ``rescue_level`` pyramid levels from a predicted position: the median flow of its
    ``neighbours`` nearest surviving tracks (twice: the second time with the first pass's rescues among
    them), then its own last flow; only where the prediction moves it at least ``min_flow`` px (nearer,
    plain LK has already searched), and kept if it passes the same checks (forward-backward, alignment).
    A pass follows only if the one before rescued at least ``next_pass_above`` of the tracks it tried. With
    fewer than 3 survivors the lost tracks are searched once from where they were.
    """

    name = "auto"

    def __init__(self, K, image_size, dist=None, *, rescue_below: float = 0.6, rescue_level: int = 5,
                 neighbours: int = 8, min_flow: float = 8.0, next_pass_above: float = 0.2, **options):
        super().__init__(K, image_size, dist, **options)
        self.rescue_below = float(rescue_below)
        self.rescue_level = int(rescue_level)
        self.neighbours = int(neighbours)
        self.min_flow = float(min_flow)
        self.next_pass_above = float(next_pass_above)
        self.rescued = 0  # tracks rescued in the last image
        self.rescue_s = 0.0  # seconds spent rescuing, all images (the only work beyond KLT's)

    def _neighbour_flow(self, p0: np.ndarray, p1: np.ndarray, ok: np.ndarray) -> np.ndarray:
        """(N, 2) median flow of each lost track's nearest surviving tracks (NaN for the survivors)."""
        from scipy.spatial import cKDTree

        lost = ~ok
        k = min(self.neighbours, int(ok.sum()))
        _, nn = cKDTree(p0[ok]).query(p0[lost], k=k)
        flow = np.full(p0.shape, np.nan, dtype=np.float32)
        flow[lost] = np.median((p1[ok] - p0[ok])[nn.reshape(-1, k)], axis=1)
        return flow

    def _rescue(self, prev, image, p0, p1, fb, ok) -> None:
        self.rescued = 0
        n = p0.shape[0]
        if n < 20 or ok.sum() >= self.rescue_below * n:
            return
        t0 = time.perf_counter()
        self._predicted_passes(prev, image, p0, p1, fb, ok)
        self.rescue_s += time.perf_counter() - t0

    def _predicted_passes(self, prev, image, p0, p1, fb, ok) -> None:
        for how in ("neighbours", "neighbours", "own"):  # the second pass predicts from the first's rescues
            flow = None if ok.sum() < 3 else self._neighbour_flow(p0, p1, ok) if how == "neighbours" else self._vel
            lost = np.flatnonzero(~ok)
            if flow is not None:
                lost = lost[np.linalg.norm(flow[lost], axis=1) >= self.min_flow]  # NaN (new track): not tried
            if lost.size == 0:
                continue
            q1, qfb, qok = self._lk(prev, image, p0[lost], None if flow is None else p0[lost] + flow[lost],
                                    self.rescue_level)
            idx = lost[qok]
            p1[idx], fb[idx], ok[idx] = q1[qok], qfb[qok], True
            self.rescued += int(idx.size)
            if flow is None or qok.mean() < self.next_pass_above:  # the next prediction would not do better
                break


class ORBFrontend(Frontend):
    """ORB keypoints (bucketed) matched to the keyframe's: Hamming BF, ratio test, mutual check.

    Keypoints found on ORB's coarser pyramid levels are located to that level's pixel: their map-pose
    residuals on KITTI are larger than KLT's (median 0.9 px against 0.3 px), hence ``pixel_noise`` (its value
    was measured, not derived from that ratio: docs/defaults.md, ``RefindOptions``)."""

    name = "orb"
    pixel_noise = 2.0

    def __init__(self, K, image_size, dist=None, *, max_features: int = 1500, ratio: float = 0.8,
                 grid: tuple[int, int] | None = None, max_distance: int = 80):
        self.undistort = _Undistorter(K, dist)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.max_features = int(max_features)
        self.ratio = float(ratio)
        self.max_distance = int(max_distance)
        self.grid = tuple(grid) if grid is not None else default_grid(self.image_size)
        cells = self.grid[0] * self.grid[1]
        self.per_cell = max(2, int(np.ceil(1.5 * self.max_features / cells)))
        self._orb = cv2.ORB_create(nfeatures=3 * self.max_features, fastThreshold=12)
        self._bf = cv2.BFMatcher(cv2.NORM_HAMMING)
        self._next_id = 0
        self.reset()

    def reset(self) -> None:
        self._kf_desc = None
        self._kf_pts = np.zeros((0, 2))
        self._kf_ids = np.zeros(0, dtype=np.int64)
        self._cur_desc = None
        self._cur_pts = np.zeros((0, 2))
        self._cur_ids = np.zeros(0, dtype=np.int64)

    def _features(self, image):
        kps = self._orb.detect(image, None)
        if not kps:
            return np.zeros((0, 2)), None
        pts = cv2.KeyPoint_convert(kps).reshape(-1, 2)
        resp = np.fromiter((k.response for k in kps), dtype=np.float64, count=len(kps))
        idx = bucket_select(pts, resp, self.image_size, self.grid, self.per_cell, None, 4.0)
        idx = idx[np.argsort(-resp[idx], kind="stable")[: self.max_features]]
        kps = [kps[i] for i in idx]
        kps, desc = self._orb.compute(image, kps)
        if desc is None or not kps:
            return np.zeros((0, 2)), None
        return self.undistort(cv2.KeyPoint_convert(kps).reshape(-1, 2)), desc

    def track(self, image: np.ndarray) -> Matches:
        pts, desc = self._features(image)
        self._cur_pts, self._cur_desc = pts, desc
        self._cur_ids = np.arange(self._next_id, self._next_id + pts.shape[0], dtype=np.int64)
        self._next_id += pts.shape[0]
        if self._kf_desc is None or desc is None or len(desc) < 2 or len(self._kf_desc) < 2:
            return Matches.empty(pts.shape[0])
        knn = self._bf.knnMatch(self._kf_desc, desc, k=2)
        pairs = np.array([(m[0].queryIdx, m[0].trainIdx, m[0].distance, m[1].distance) for m in knn if len(m) == 2],
                         dtype=np.float64).reshape(-1, 4)
        if pairs.shape[0] == 0:
            return Matches.empty(pts.shape[0])
        good = (pairs[:, 2] < self.ratio * pairs[:, 3]) & (pairs[:, 2] <= self.max_distance)
        pairs = pairs[good]
        back = self._bf.match(desc, self._kf_desc)
        best_back = np.full(len(desc), -1, dtype=np.int64)
        if back:
            bb = np.array([(m.queryIdx, m.trainIdx) for m in back], dtype=np.int64)
            best_back[bb[:, 0]] = bb[:, 1]
        q = pairs[:, 0].astype(np.int64)
        t = pairs[:, 1].astype(np.int64)
        mutual = best_back[t] == q
        q, t, d = q[mutual], t[mutual], pairs[mutual, 2]
        # a matched keypoint continues the keyframe feature's track (ids persist over keyframes)
        self._cur_ids[t] = self._kf_ids[q]
        return Matches(self._kf_pts[q].copy(), pts[t].copy(), -d, self._kf_ids[q].copy(), self._cur_ids[t].copy(),
                       pts.shape[0])

    def accept(self, keep: np.ndarray | None = None) -> None:
        self._kf_desc, self._kf_pts, self._kf_ids = self._cur_desc, self._cur_pts, self._cur_ids

    def skip(self) -> None:
        pass

    def current_keypoints(self) -> np.ndarray:
        return self._cur_pts.copy()

    def keyframe_features(self):
        if self._kf_desc is None:
            return None
        return self._kf_ids.copy(), self._kf_pts.copy(), self._kf_desc


def make_frontend(name: str, K, image_size, dist=None, **options) -> Frontend:
    """Front end by name: ``"auto"`` (default), ``"klt"`` or ``"orb"``; ``options`` go to its constructor."""
    if name == "klt":
        return KLTFrontend(K, image_size, dist, **options)
    if name == "auto":
        return AutoFrontend(K, image_size, dist, **options)
    if name == "orb":
        return ORBFrontend(K, image_size, dist, **options)
    raise ValueError(f"frontend must be one of {FRONTENDS}, got {name!r}")
