"""Exact-track front end for rendered sequences: separates front-end error from the estimator's.

:class:`OracleKLT` is the KLT front end that also knows the scene. When a corner is detected it records
the corner's 3-D point (the ray through its pixel meets the quad the renderer drew there). Then, per mode:

- ``"klt"``: tracks exactly as :class:`vo.frontend.KLTFrontend` (only measured against the truth);
- ``"clean"``: KLT positions, but only tracks whose corner lies inside one quad (2 px from its border)
  are kept; corners on object outlines or quad borders (T-junctions, mixed depths) are dropped;
- ``"exact"``: the clean tracks at the exact projections of their points, plus white Gaussian noise
  of ``noise_px`` per axis and frame.

``errors`` collects, per frame, the distance (px) of each KLT position from the true projection of its
track's point (clean tracks only, before any replacement). The front end counts frames by its ``track``
calls, so it must see every frame of the sequence from ``start`` on (no unreadable frames).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from vo.frontend import KLTFrontend, Matches

ORACLE_MODES = ("klt", "clean", "exact")


def world_of(sequence_dir) -> "World":  # noqa: F821 - vo.synthetic.world.World
    """The synthetic world that rendered ``sequence_dir`` (from its synthetic.json), checked against its poses."""
    from vo.synthetic.world import build_world

    meta_path = Path(sequence_dir) / "synthetic.json"
    if not meta_path.is_file():
        raise ValueError(f"{sequence_dir} is not a rendered sequence (no synthetic.json)")
    meta = json.loads(meta_path.read_text())
    return build_world(meta["preset"], meta["frames"], meta["seed"], meta["width"], meta["height"])


class OracleKLT(KLTFrontend):
    """KLT tracking measured against (and optionally replaced by) the scene's exact geometry (module doc)."""

    def __init__(self, world, K, image_size, dist=None, *, mode: str = "klt", noise_px: float = 0.0,
                 start: int = 0, seed: int = 0, border_px: int = 2, **options):
        if mode not in ORACLE_MODES:
            raise ValueError(f"mode must be one of {ORACLE_MODES}, got {mode!r}")
        if dist is not None:
            raise ValueError("the oracle front end needs an undistorted (synthetic) camera")
        self.world = world
        self.mode = mode
        self.noise_px = float(noise_px)
        self.border_px = int(border_px)
        self._rng = np.random.default_rng(seed)
        self._frame = int(start) - 1  # index of the image last passed to track()
        self._quads = None  # (frame, quad_id image) of the last render
        self._X = {}  # track id -> world point of its corner (clean tracks only)
        self.errors: list[np.ndarray] = []
        super().__init__(K, image_size, dist, **options)
        self._K = np.asarray(K, dtype=np.float64)

    def _quad_ids(self, frame: int) -> np.ndarray:
        if self._quads is None or self._quads[0] != frame:
            self._quads = (frame, self.world.render(frame).quad_id)
        return self._quads[1]

    def _add(self, image: np.ndarray, with_ref: bool) -> None:
        n0 = self._ids.size
        super()._add(image, with_ref)
        if self._ids.size == n0:
            return
        frame = max(self._frame, 0)
        q = self._quad_ids(frame)
        h, w = q.shape
        b = self.border_px
        pts = self._pts[n0:].astype(np.float64)
        u = np.clip(np.rint(pts[:, 0]).astype(np.int64), b, w - 1 - b)
        v = np.clip(np.rint(pts[:, 1]).astype(np.int64), b, h - 1 - b)
        quad = q[v, u]
        same = np.ones(u.size, dtype=bool)
        for dv in range(-b, b + 1):
            for du in range(-b, b + 1):
                same &= q[v + dv, u + du] == quad
        clean = (quad >= 0) & same
        T = self.world.poses[frame]
        K = self._K
        rays = np.c_[(pts[:, 0] - K[0, 2]) / K[0, 0], (pts[:, 1] - K[1, 2]) / K[1, 1], np.ones(len(pts))] @ T[:3, :3].T
        geo = self.world.scene.arrays()
        qs = np.where(clean, quad, 0)
        n, o = geo["n"][qs], geo["origin"][qs]
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.einsum("ij,ij->i", n, o - T[:3, 3]) / np.einsum("ij,ij->i", n, rays)
        clean &= np.isfinite(lam) & (lam > 0)
        X = T[:3, 3] + lam[:, None] * rays
        for k in np.flatnonzero(clean):
            self._X[int(self._ids[n0 + k])] = X[k]

    def track(self, image: np.ndarray) -> Matches:
        self._frame += 1
        m = super().track(image)
        if self._ids.size == 0:
            return m
        T_cam_world = np.linalg.inv(self.world.poses[self._frame])
        clean = np.array([int(i) in self._X for i in self._ids], dtype=bool)
        exact = self._pts.astype(np.float64).copy()
        if clean.any():
            X = np.array([self._X[int(i)] for i in self._ids[clean]])
            p = X @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
            front = p[:, 2] > 1e-6
            idx = np.flatnonzero(clean)
            clean[idx[~front]] = False
            K = self._K
            exact[idx[front]] = p[front, :2] / p[front, 2:] * np.diag(K)[:2] + K[:2, 2]
            self.errors.append(np.linalg.norm(exact[clean] - self._pts[clean], axis=1))
        if self.mode == "klt":
            return m
        if self.mode == "exact":
            self._pts = (exact + self._rng.normal(0.0, self.noise_px, exact.shape)).astype(np.float32)
        keep = clean
        self._pts, self._ids, self._ref, self._scores = (self._pts[keep], self._ids[keep], self._ref[keep],
                                                         self._scores[keep])
        if self._tpl is not None:
            self._tpl = self._tpl.take(keep)
        self._cur_und = self.undistort(self._pts)
        has_ref = np.isfinite(self._ref[:, 0])
        return Matches(self._ref[has_ref].copy(), self._cur_und[has_ref].copy(), self._scores[has_ref].copy(),
                       self._ids[has_ref].copy(), self._ids[has_ref].copy(), int(self._pts.shape[0]))
