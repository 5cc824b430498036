"""Template-anchored affine patch alignment: keeps KLT tracks on the corner they started on.

Frame-to-frame Lucas-Kanade adds a small error every frame, and a translation-only window drifts
systematically when the patch scales or shears (forward motion) or when the corner is an occlusion
T-junction whose two sides move differently. Here every track keeps the patch it was detected on (its
*template*); after each LK step the track's affine warp of that template is refined against the new
image (inverse-compositional Gauss-Newton on zero-mean, unit-variance patches, so gain and bias changes
are absorbed), which pulls the position back onto the original corner, and the zero-mean normalised
cross-correlation (ZNCC) of the aligned patch tells whether it is still the same corner.

Conventions: positions are raw image pixels (x right, y down, pixel centres at integers); a warp is
``x_image = c + A @ d`` for template offsets ``d`` (px, centred on the detection), ``A`` (2x2) and ``c``
the track's position. Templates are extracted vectorised over tracks (``cv2.remap`` sampling); the
alignment loop, a few Gauss-Newton steps per track on ~100 pixels, is one compiled (numba) kernel.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np


def _grid(size: int) -> np.ndarray:
    """Template offsets (P*P, 2) of a ``size`` x ``size`` patch centred on 0 (row-major, x fastest)."""
    r = np.arange(size, dtype=np.float64) - 0.5 * (size - 1)
    dx, dy = np.meshgrid(r, r)
    return np.c_[dx.ravel(), dy.ravel()]


def _sample(image: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear samples of a float32 image at (x, y) arrays of one shape (border: replicated)."""
    return cv2.remap(image, x.astype(np.float32, copy=False), y.astype(np.float32, copy=False), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)


def _normalise(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows to zero mean and unit standard deviation; also returns the standard deviations."""
    p = p - p.mean(axis=1, keepdims=True)
    s = np.sqrt(np.mean(p * p, axis=1))
    return p / np.maximum(s, 1e-6)[:, None], s


@numba.njit(cache=True, nogil=True)
def _align_kernel(img, c, A, patch, gx, gy, hinv, d, iterations, tol, size):
    """Inverse-compositional affine alignment of each track; updates ``c`` and ``A`` in place, returns ZNCC.

    Per track and iteration: bilinear samples of ``img`` at c + A d (coordinates clamped to the image),
    normalised to zero mean and unit variance, error against the template, Gauss-Newton step
    dp = H^-1 sum(sd * err), then W <- W o W(dp)^-1. A track stops when its centre moves less than ``tol``
    px and its patch corners less than about 2 ``tol``. The ZNCC is that of the last warp sampled.
    """
    n, m = patch.shape
    h, w = img.shape
    zncc = np.full(n, -1.0)
    buf = np.empty(m)
    b = np.empty(6)
    for k in range(n):
        for it in range(iterations):
            a00, a01, a10, a11 = A[k, 0, 0], A[k, 0, 1], A[k, 1, 0], A[k, 1, 1]
            s1 = 0.0
            s2 = 0.0
            for p in range(m):
                x = c[k, 0] + a00 * d[p, 0] + a01 * d[p, 1]
                y = c[k, 1] + a10 * d[p, 0] + a11 * d[p, 1]
                x = min(max(x, 0.0), w - 1.0)
                y = min(max(y, 0.0), h - 1.0)
                x0 = min(int(x), w - 2)
                y0 = min(int(y), h - 2)
                fx = x - x0
                fy = y - y0
                top = img[y0, x0] + fx * (img[y0, x0 + 1] - img[y0, x0])
                bot = img[y0 + 1, x0] + fx * (img[y0 + 1, x0 + 1] - img[y0 + 1, x0])
                v = top + fy * (bot - top)
                buf[p] = v
                s1 += v
                s2 += v * v
            mean = s1 / m
            sd = np.sqrt(max(s2 / m - mean * mean, 0.0))
            inv = 1.0 / max(sd, 1e-6)
            for i in range(6):
                b[i] = 0.0
            e2 = 0.0
            for p in range(m):
                e = (buf[p] - mean) * inv - patch[k, p]
                e2 += e * e
                ex = gx[k, p] * e
                ey = gy[k, p] * e
                b[0] += ex * d[p, 0]
                b[1] += ex * d[p, 1]
                b[2] += ey * d[p, 0]
                b[3] += ey * d[p, 1]
                b[4] += ex
                b[5] += ey
            zncc[k] = 1.0 - 0.5 * e2 / m
            dp0 = dp1 = dp2 = dp3 = dp4 = dp5 = 0.0
            for j in range(6):
                dp0 += hinv[k, 0, j] * b[j]
                dp1 += hinv[k, 1, j] * b[j]
                dp2 += hinv[k, 2, j] * b[j]
                dp3 += hinv[k, 3, j] * b[j]
                dp4 += hinv[k, 4, j] * b[j]
                dp5 += hinv[k, 5, j] * b[j]
            m00, m01, m10, m11 = 1.0 + dp0, dp1, dp2, 1.0 + dp3
            det = m00 * m11 - m01 * m10
            if abs(det) < 1e-6:
                det = 1e-6
            i00, i01, i10, i11 = m11 / det, -m01 / det, -m10 / det, m00 / det
            tx = -(i00 * dp4 + i01 * dp5)
            ty = -(i10 * dp4 + i11 * dp5)
            sx = a00 * tx + a01 * ty
            sy = a10 * tx + a11 * ty
            c[k, 0] += sx
            c[k, 1] += sy
            A[k, 0, 0] = a00 * i00 + a01 * i10
            A[k, 0, 1] = a00 * i01 + a01 * i11
            A[k, 1, 0] = a10 * i00 + a11 * i10
            A[k, 1, 1] = a10 * i01 + a11 * i11
            lin = max(max(abs(dp0), abs(dp1)), max(abs(dp2), abs(dp3)))
            if max(abs(sx), abs(sy)) <= tol and lin * size <= 4.0 * tol:
                break
    return zncc


@numba.njit(cache=True, nogil=True)
def _hessians(gx, gy, d):
    """Gauss-Newton Hessians (N, 6, 6) of the steepest-descent images sd = (gx dx, gx dy, gy dx, gy dy, gx, gy).

    Those are d(template)/dp at p = 0 for the warp W(d; p) = (I + [[p0, p1], [p2, p3]]) d + (p4, p5).
    """
    n, m = gx.shape
    H = np.zeros((n, 6, 6))
    v = np.empty(6)
    for k in range(n):
        for p in range(m):
            ex, ey, x, y = gx[k, p], gy[k, p], d[p, 0], d[p, 1]
            v[0], v[1], v[2], v[3], v[4], v[5] = ex * x, ex * y, ey * x, ey * y, ex, ey
            for i in range(6):
                for j in range(i, 6):
                    H[k, i, j] += v[i] * v[j]
        for i in range(6):
            for j in range(i):
                H[k, i, j] = H[k, j, i]
    return H


@dataclass
class Templates:
    """Per-track templates (rows match the tracks): normalised patch, its gradients, H^-1, current warp."""

    patch: np.ndarray  # (N, P*P) zero-mean unit-variance template
    gx: np.ndarray  # (N, P*P) its x gradient
    gy: np.ndarray  # (N, P*P) its y gradient
    hinv: np.ndarray  # (N, 6, 6) inverse Gauss-Newton Hessians
    A: np.ndarray  # (N, 2, 2) current warp of each template

    FIELDS = ("patch", "gx", "gy", "hinv", "A")

    def take(self, index) -> "Templates":
        return Templates(*(getattr(self, f)[index] for f in self.FIELDS))

    def put(self, index, other: "Templates") -> None:
        """Replace the rows ``index`` by ``other``'s."""
        for f in self.FIELDS:
            getattr(self, f)[index] = getattr(other, f)

    @staticmethod
    def concat(a: "Templates", b: "Templates") -> "Templates":
        return Templates(*(np.concatenate([getattr(a, f), getattr(b, f)]) for f in Templates.FIELDS))


class PatchAligner:
    """Extracts templates at detections and aligns them in later images (see the module docstring).

    ``size``: template side (px, odd); ``iterations``: Gauss-Newton steps per image; ``min_zncc``: tracks
    whose aligned patch correlates less are reported as lost; ``max_shift``: px the alignment may move a
    track away from its LK position before it counts as lost; ``max_scale``: a template is re-extracted
    from the current image when its warp scales the patch beyond this factor (or below its inverse).
    """

    def __init__(self, *, size: int = 11, iterations: int = 4, min_zncc: float = 0.95, max_shift: float = 2.0,
                 max_scale: float = 1.5, tol: float = 0.01, zncc_mads: float | None = 3.0,
                 min_zncc_floor: float = 0.7):
        if size < 3 or size % 2 == 0:
            raise ValueError(f"template size must be an odd number >= 3, got {size}")
        self.size = int(size)
        self.iterations = int(iterations)
        self.min_zncc = float(min_zncc)
        self.max_shift = float(max_shift)
        self.max_scale = float(max_scale)
        self.tol = float(tol)
        self.zncc_mads = None if zncc_mads is None else float(zncc_mads)
        self.min_zncc_floor = float(min_zncc_floor)
        self._d = _grid(self.size)
        self._d_ext = _grid(self.size + 2)

    def empty(self) -> Templates:
        n = self.size * self.size
        z = np.zeros((0, n), dtype=np.float32)
        return Templates(z, z.copy(), z.copy(), np.zeros((0, 6, 6)), np.zeros((0, 2, 2)))

    def extract(self, image_f: np.ndarray, pts: np.ndarray) -> Templates:
        """Templates at ``pts`` (N, 2) of a float32 image (identity warps)."""
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        n = pts.shape[0]
        if n == 0:
            return self.empty()
        P = self.size
        d = self._d_ext
        big = _sample(image_f, pts[:, :1] + d[None, :, 0], pts[:, 1:] + d[None, :, 1])
        big = big.astype(np.float64).reshape(n, P + 2, P + 2)
        patch = big[:, 1:-1, 1:-1].reshape(n, -1)
        gx = 0.5 * (big[:, 1:-1, 2:] - big[:, 1:-1, :-2]).reshape(n, -1)
        gy = 0.5 * (big[:, 2:, 1:-1] - big[:, :-2, 1:-1]).reshape(n, -1)
        patch, s = _normalise(patch)
        inv = 1.0 / np.maximum(s, 1e-6)[:, None]
        gx, gy = gx * inv, gy * inv
        H = _hessians(gx, gy, self._d)
        H += 1e-9 * np.eye(6)[None] * np.trace(H, axis1=1, axis2=2)[:, None, None]
        hinv = np.linalg.inv(H)
        A = np.broadcast_to(np.eye(2), (n, 2, 2)).copy()
        f32 = np.float32
        return Templates(patch.astype(f32), gx.astype(f32), gy.astype(f32), hinv, A)

    def align(self, image_f: np.ndarray, tpl: Templates, pts: np.ndarray):
        """Refine tracks at LK positions ``pts`` (N, 2) against their templates in a float32 image.

        Returns (positions (N, 2), warps (N, 2, 2), zncc (N,), ok (N,) bool). ``ok`` is False for tracks
        that moved more than ``max_shift`` from ``pts``, correlate below ``min_zncc`` or whose warp became
        degenerate; their outputs are meaningless.
        """
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        n = pts.shape[0]
        if n == 0:
            return pts.copy(), np.zeros((0, 2, 2)), np.zeros(0), np.zeros(0, dtype=bool)
        c = pts.copy()
        A = np.ascontiguousarray(tpl.A, dtype=np.float64).copy()
        img = np.ascontiguousarray(image_f, dtype=np.float32)
        zncc = _align_kernel(img, c, A, tpl.patch, tpl.gx, tpl.gy, tpl.hinv, self._d, self.iterations, self.tol,
                             float(self.size))
        detA = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
        ok = np.isfinite(c).all(axis=1) & (np.linalg.norm(c - pts, axis=1) <= self.max_shift) & (detA > 0.1)
        ok &= zncc >= self.zncc_threshold(zncc[ok])
        return c, A, zncc, ok

    def zncc_threshold(self, zncc: np.ndarray) -> float:
        """Lowest ZNCC kept: ``min_zncc``, or on noisy images ``zncc_mads`` robust deviations below the median."""
        if self.zncc_mads is None or zncc.size < 20:
            return self.min_zncc
        med = float(np.median(zncc))
        mad = 1.4826 * float(np.median(np.abs(zncc - med)))
        return max(min(self.min_zncc, med - self.zncc_mads * mad), self.min_zncc_floor)

    def needs_refresh(self, A: np.ndarray) -> np.ndarray:
        """Tracks whose warp scales the template beyond ``max_scale`` (re-extract them where they are)."""
        s = np.sqrt(np.abs(A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]))
        return (s > self.max_scale) | (s < 1.0 / self.max_scale)
