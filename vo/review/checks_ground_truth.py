"""Checks of the ground truth: the raw path is there exactly when the run had ground truth, and the
aligned one as drawn (its block vertices through the ``ground_truth_aligned`` transform at the last
frame) gives, as ``s`` x RMSE against the camera centres, the ATE of the recording's ``alignment``
property and, where the alignment modes agree, of metrics.json. Rerun stores float32, so the tolerance
is 1e-6 relative or the float32 rounding of the coordinates, whichever is larger."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from vo.review.context import Review
from vo.review.report import Check
from vo.viz import ENTITY as E

_NAME = "aligned ground truth"


def ground_truth_trajectory(r: Review):
    col, want = r.col, r.want_gt
    n_gt = sum(len(s) for s in col.gt_strips) if col.gt_strips else 0
    finite = bool(col.gt_strips) and all(np.all(np.isfinite(s)) for s in col.gt_strips)
    if want:
        yield Check("ground-truth trajectory", n_gt >= 2 and finite,
                    f"{len(col.gt_strips or [])} strip(s), {n_gt} points on {E['gt_raw']}"
                    if col.gt_strips else f"missing: no LineStrips3D on {E['gt_raw']}")
    elif want is False and col.gt_strips:
        yield Check("ground-truth trajectory", False, "present although the run had no ground truth")
    else:
        yield Check("ground-truth trajectory", None,
                    "run without ground truth" if col.gt_strips is None else f"{n_gt} points")


def _drawn_ate(r: Review):
    """(frames compared, ATE in m, s, tolerance in m) of the drawn ground truth, or a failed Check."""
    col, p = r.col, r.poses
    if col.gt_transform is None or not col.gt_vertex:
        return Check(_NAME, False, f"no Transform3D on {E['gt_aligned']} or no ground-truth blocks under it")
    _, M, tr = col.gt_transform
    pos = {int(f): x for f, x in zip(p.frame, p.t)}
    both = sorted(f for f in col.gt_vertex if f in pos)
    if not both:
        return Check(_NAME, False, "no frame has both a camera pose and a drawn ground-truth position")
    P_e = np.array([pos[f] for f in both])
    P_g = np.array([col.gt_vertex[f] for f in both]) @ M.T + tr
    det = float(np.linalg.det(M))
    s = 1.0 / np.cbrt(det) if det > 0 else float("nan")
    ate = s * float(np.sqrt(np.mean(np.sum((P_e - P_g) ** 2, axis=1))))
    # |RMSE(a) - RMSE(b)| <= max |a - b|: float32 positions and transform, a few roundings each
    extent = max(1.0, float(np.abs(P_e).max()), float(np.abs(P_g).max()))
    return both, ate, s, s * 16 * float(np.finfo(np.float32).eps) * extent


def _metrics_ate(metrics_path, mode, ate: float, agrees) -> tuple[bool, str]:
    """(agrees, detail) of metrics.json's ATE where its alignment mode is ``mode``."""
    try:
        ev = json.loads(Path(metrics_path).read_text()).get("evaluation") or {}
    except (OSError, ValueError):
        ev = {}
    m_ate = (ev.get("ate") or {}).get("rmse")
    m_mode = (ev.get("alignment") or {}).get("mode")
    if m_ate is None:
        return True, f"; {metrics_path} has no ATE"
    if m_mode != mode:
        return True, f"; metrics.json's ATE is {m_mode}-aligned ({m_ate:.6g} m): not compared"
    rel = abs(ate - m_ate) / m_ate if m_ate else float("nan")
    return agrees(float(m_ate)), f"; metrics.json ATE ({m_mode}) {m_ate:.6g} m, relative difference {rel:.2g}"


def aligned_ground_truth(r: Review):
    col, rep = r.col, r.rep
    if not r.want_gt:
        yield Check(_NAME, None if not col.gt_vertex else False,
                    "run without ground truth" if not col.gt_vertex else "present although the run had none")
        return
    drawn = _drawn_ate(r)
    if isinstance(drawn, Check):
        yield drawn
        return
    both, ate, s, tol_abs = drawn
    al = col.props_other.get("alignment", {})
    rep.aligned_gt_ate_m, rep.aligned_gt_scale, rep.aligned_gt_mode = ate, s, al.get("mode")

    def agrees(ref):
        return abs(ate - ref) <= max(1e-6 * abs(ref), tol_abs)

    f_t = col.gt_transform[0]
    last = int(r.poses.frame[-1]) if len(r.poses.frame) else None
    ok = f_t == last
    detail = (f"{len(both)} frames, alignment {al.get('mode', '?')} at frame {f_t}"
              + ("" if ok else f" (the last frame is {last})")
              + f", scale {s:.6g}; s x RMSE(estimate, drawn ground truth) = {ate:.6g} m")
    ref = al.get("ate_rmse_m")
    if ref is None and not rep.footer:  # an interrupted run: only the fits of the flushed frames
        yield Check(_NAME, None if ok else False, detail + "; no final alignment (the recording was not closed)")
        return
    if ref is None:
        ok = False
        detail += "; no 'alignment' recording property"
    else:
        ok = ok and agrees(float(ref)) and int(al.get("frames", -1)) == len(both)
        detail += f"; recording's alignment {float(ref):.6g} m over {al.get('frames')} frames"
    if r.metrics_path is not None and Path(r.metrics_path).is_file():
        ok_m, d = _metrics_ate(r.metrics_path, al.get("mode"), ate, agrees)
        ok, detail = ok and ok_m, detail + d
    yield Check(_NAME, bool(ok), detail)
