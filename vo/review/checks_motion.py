"""Checks of the camera's motion: one pose per frame on consecutive frames; the poses and timestamps
equal the written TUM trajectory (camera-to-world; translation to ``pose_tol`` relative to max(1, |t|),
rotation entries to ``pose_tol``: Rerun stores float32); the estimate's polyline through the camera
centres; the live path (window backend) with one vertex per frame."""
from __future__ import annotations

import numpy as np

from vo.review.context import Review, frames_text
from vo.review.report import Check
from vo.viz import ENTITY as E


def camera_poses(r: Review):
    p, rep = r.poses, r.rep
    rep.frames = len(p.frames)
    if p.frames:
        rep.first_frame, rep.last_frame = p.frames[0], p.frames[-1]
    gaps = sorted(set(range(p.frames[0], p.frames[-1] + 1)) - set(p.frames)) if p.frames else []
    finite = np.all(np.isfinite(p.t), axis=1) & np.all(np.isfinite(p.R.reshape(-1, 9)), axis=1)
    ok = bool(p.frames) and p.dup.size == 0 and not gaps and bool(finite.all())
    detail = f"{len(p.frames)} frames with a Transform3D on {E['camera']}"
    if p.dup.size:
        detail += f"; frames with more than one pose: {frames_text(p.dup)}"
    if gaps:
        detail += f"; frames without a pose: {frames_text(gaps)}"
    if not finite.all():
        detail += f"; {int((~finite).sum())} poses with missing translation or rotation"
    yield Check("camera poses", ok, detail)


def _tum(r: Review):
    """The TUM trajectory to compare with and a note; an interrupted run's first frames only."""
    from vo.trajectory import read_tum

    p = r.poses
    traj = read_tum(r.trajectory_tum_path)
    n = len(traj)
    if not r.rep.footer and r.allow_missing_footer and 0 < len(p.frame) < n and not p.dup.size:
        # a killed run: the recording holds the frames flushed before the kill, the TUM file
        # (flushed per line) may hold a few more; compare the frames both have
        return traj.subset(slice(0, len(p.frame))), f" (interrupted: first {len(p.frame)} of {n} TUM poses compared)"
    return traj, ""


def poses_match_trajectory(r: Review):
    if r.trajectory_tum_path is None:
        return
    p, rep, tol = r.poses, r.rep, r.pose_tol
    traj, note = _tum(r)
    n = len(traj)
    if n != len(p.frame) or p.dup.size:
        yield Check("poses match trajectory", False,
                    f"{r.trajectory_tum_path} has {n} poses, the recording {len(p.frame)} camera poses")
        return
    scale = np.maximum(1.0, np.linalg.norm(traj.positions, axis=1))
    et = np.linalg.norm(p.t - traj.positions, axis=1)
    er = np.abs(p.R - traj.rotations).reshape(n, -1).max(axis=1)
    rep.pose_max_translation_error = float(np.nanmax(et)) if n else 0.0
    rep.pose_max_rotation_error = float(np.nanmax(er)) if n else 0.0
    bad = np.flatnonzero(~(et <= tol * scale) | ~(er <= tol))
    d = (f"{n} poses{note}; max |dt| {rep.pose_max_translation_error:.3g} "
         f"(tol {tol:g} x max(1,|t|)), max |dR| {rep.pose_max_rotation_error:.3g} (tol {tol:g})")
    if bad.size:
        d += f"; differ at frames {frames_text(p.frame[bad])}"
    yield Check("poses match trajectory", bad.size == 0, d)
    if not np.all(np.isfinite(p.time)):
        yield Check("timestamps match trajectory", False, "camera poses lack the 'time' timeline")
        return
    te = np.abs(p.time - traj.timestamps)
    tol_t = 1e-6 + 1e-15 * np.abs(traj.timestamps)
    rep.time_max_error_s = float(te.max()) if n else 0.0
    badt = np.flatnonzero(te > np.maximum(tol_t, 2e-6))
    yield Check("timestamps match trajectory", badt.size == 0,
                f"max |dt| {rep.time_max_error_s:.3g} s on the 'time' timeline"
                + (f"; differ at frames {frames_text(p.frame[badt])}" if badt.size else ""))


def path_vertices(blocks: dict) -> np.ndarray:
    """The polyline of ``{entity: (frame, strip)}`` blocks in order (each block repeats the last point of
    the one before)."""
    parts = [strip if j == 0 else strip[1:] for j, (_, (_, strip)) in enumerate(sorted(blocks.items()))]
    return np.concatenate(parts) if parts else np.zeros((0, 3))


def estimated_trajectory(r: Review):
    col, p = r.col, r.poses
    if not col.est_blocks:
        yield Check("estimated trajectory", False if len(p.frames) > 1 else None,
                    f"no LineStrips3D under {E['estimate']}")
        return
    n_blocks = len(col.est_blocks)
    verts = path_vertices(col.est_blocks)
    if not (p.frames and len(np.unique(p.frame)) == len(p.frame)):
        yield Check("estimated trajectory", len(verts) > 1, f"{len(verts)} vertices")
        return
    m = len(p.frame)
    if len(verts) != m:
        yield Check("estimated trajectory", False,
                    f"{n_blocks} strip block(s) with {len(verts)} vertices for {m} camera poses")
        return
    e = np.linalg.norm(verts - p.t, axis=1)
    r.rep.trajectory_max_error = float(e.max())
    okv = bool(np.all(e <= r.pose_tol * np.maximum(1.0, np.linalg.norm(p.t, axis=1))))
    yield Check("estimated trajectory", okv,
                f"{n_blocks} LineStrips3D block(s) under {E['estimate']}, {len(verts)} vertices, "
                f"max distance to the camera centres {r.rep.trajectory_max_error:.3g}")


def live_path(r: Review):
    """The window backend's live path: one vertex per frame, beside the final one."""
    col, n = r.col, len(r.poses.frames)
    if not (col.live_blocks or col.keyframe_frames):
        yield Check("live path", None, "no live path (frame-to-frame backend)")
        return
    live = path_vertices(col.live_blocks)
    yield Check("live path", len(live) == n,
                f"{len(live)} vertices under {E['live']} for {n} frames" if col.live_blocks
                else f"a window run without {E['live']}")
