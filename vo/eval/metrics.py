"""Trajectory error metrics (pure numpy): ATE, RPE (evo's conventions), KITTI segment errors, scale drift.

All metrics compare an estimate with ground truth pose by pose after association and alignment;
positions in metres (GT units), angles in degrees. Poses are 4x4 ``T_world_cam``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vo.errors import VOError
from vo.eval.align import ALIGN_MODES, align as align_trajectories, umeyama
from vo.trajectory import Trajectory, associate
from vo.transforms import invert_pose, rotation_angle

__all__ = [
    "statistics", "ate_errors", "ate", "rpe_pairs", "rpe_errors", "rpe", "kitti_segment_errors",
    "kitti_metric", "kitti_devkit_metric", "scale_drift", "match_trajectories", "evaluate", "evaluate_detailed",
    "EvaluationResult", "KITTI_LENGTHS",
]

KITTI_LENGTHS = (100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0)
KITTI_STEP = 10  # start frames every 10 frames, as the KITTI devkit


def statistics(errors) -> dict:
    """rmse, mean, median, max, std, min (population std, as evo) of a 1-D error array."""
    e = np.asarray(errors, dtype=np.float64).ravel()
    if e.size == 0:
        return {k: None for k in ("rmse", "mean", "median", "max", "std", "min")}
    return {
        "rmse": float(np.sqrt(np.mean(e * e))),
        "mean": float(np.mean(e)),
        "median": float(np.median(e)),
        "max": float(np.max(e)),
        "std": float(np.std(e)),
        "min": float(np.min(e)),
    }


# --------------------------------------------------------------------------------------- ATE
def ate_errors(gt: Trajectory, est_aligned: Trajectory) -> np.ndarray:
    """Per-pose position errors ``|p_est - p_gt|`` (N,) of already aligned, matched trajectories."""
    _check_matched(gt, est_aligned)
    return np.linalg.norm(est_aligned.positions - gt.positions, axis=1)


def ate_rotation_errors_deg(gt: Trajectory, est_aligned: Trajectory) -> np.ndarray:
    """Per-pose rotation errors (degrees) ``angle(R_est^T R_gt)`` of aligned, matched trajectories."""
    _check_matched(gt, est_aligned)
    E = np.swapaxes(est_aligned.rotations, 1, 2) @ gt.rotations
    return np.degrees(rotation_angle(E))


def ate(gt: Trajectory, est_aligned: Trajectory) -> dict:
    """ATE statistics (metres) of aligned, matched trajectories."""
    return statistics(ate_errors(gt, est_aligned))


# --------------------------------------------------------------------------------------- RPE
def rpe_pairs(poses: np.ndarray, delta: float, delta_unit: str = "frames", all_pairs: bool = False,
              rel_tol: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) for the RPE, as evo's ``id_pairs_from_delta``.

    ``delta_unit`` "frames": consecutive pairs (0, d), (d, 2d), ... or, with ``all_pairs``, every
    (i, i + d). "m": consecutive pairs each ending where the travelled path since the pair's start
    reaches ``delta`` metres, or with ``all_pairs`` for every i the j whose path distance is closest
    to ``delta`` (kept when within ``rel_tol * delta``).
    """
    n = poses.shape[0]
    if delta_unit == "frames":
        if not float(delta).is_integer() or delta < 1:
            raise VOError(f"delta: must be a positive integer number of frames, got {delta!r}")
        d = int(delta)
        if all_pairs:
            i = np.arange(max(n - d, 0))
            return i, i + d
        ids = np.arange(0, n, d)
        return ids[:-1], ids[1:]
    if delta_unit not in ("m", "meters", "metres"):
        raise VOError(f"delta_unit: expected 'frames' or 'm', got {delta_unit!r}")
    if not (np.isfinite(delta) and delta > 0):
        raise VOError(f"delta: must be a positive distance in metres, got {delta!r}")
    steps = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(steps)])
    if all_pairs:
        if n < 2:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        i = np.arange(n - 1)
        target = cum[i] + delta
        k = np.searchsorted(cum, target)  # first index with cum >= target
        k = np.maximum(k, i + 1)
        lo = np.clip(k - 1, i + 1, n - 1)
        hi = np.clip(k, i + 1, n - 1)
        j = np.where(np.abs(cum[lo] - target) <= np.abs(cum[hi] - target), lo, hi)
        ok = np.abs(cum[j] - cum[i] - delta) <= delta * rel_tol
        return i[ok], j[ok]
    ids = [0]
    while True:
        k = int(np.searchsorted(cum, cum[ids[-1]] + delta, side="left"))
        if k >= n:
            break
        k = max(k, ids[-1] + 1)
        ids.append(k)
    ids = np.asarray(ids, dtype=np.int64)
    return ids[:-1], ids[1:]


def rpe_errors(gt: Trajectory, est: Trajectory, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translation (m) and rotation (deg) parts of ``E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`` per pair.

    Q: ground truth, P: estimate (evo's RPE convention).
    """
    _check_matched(gt, est)
    Q = gt.poses
    P = est.poses
    Q_rel = invert_pose(Q[i]) @ Q[j]
    P_rel = invert_pose(P[i]) @ P[j]
    E = invert_pose(Q_rel) @ P_rel
    return np.linalg.norm(E[:, :3, 3], axis=1), np.degrees(rotation_angle(E[:, :3, :3]))


def rpe(gt: Trajectory, est: Trajectory, delta: float = 1, delta_unit: str = "frames",
        all_pairs: bool = False, pairs_from: str = "est") -> dict:
    """RPE statistics: ``trans`` (m) and ``rot`` (deg) over pose pairs ``delta`` frames / metres apart.

    Pairs are chosen on the estimate (``pairs_from="est"``, evo's default) or on the ground truth.
    """
    if pairs_from not in ("est", "gt"):
        raise VOError(f"pairs_from: expected 'est' or 'gt', got {pairs_from!r}")
    i, j = rpe_pairs((est if pairs_from == "est" else gt).poses, delta, delta_unit, all_pairs)
    t_err, r_err = rpe_errors(gt, est, i, j)
    trans, rot = statistics(t_err), statistics(r_err)
    return {
        "delta": float(delta) if delta_unit != "frames" else int(delta),
        "delta_unit": "frames" if delta_unit == "frames" else "m",
        "all_pairs": bool(all_pairs),
        "pairs_from": pairs_from,
        "n_pairs": int(i.size),
        "trans": trans,
        "rot": rot,
        "trans_unit": "m",
        "rot_unit": "deg",
        "trans_rmse": trans["rmse"],
        "rot_rmse": rot["rmse"],
    }


# ------------------------------------------------------------------------------------- KITTI
def _segment_lengths(gt_length: float, lengths=None) -> tuple[np.ndarray, str]:
    if lengths is not None:
        arr = np.asarray(lengths, dtype=np.float64).ravel()
        if arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise VOError(f"kitti segment lengths must be positive numbers, got {lengths!r}")
        return arr, f"segment lengths given by the caller: {_fmt_lengths(arr)} m"
    if not gt_length > 0:
        return np.zeros(0), "the ground truth does not move: no KITTI segments"
    if gt_length >= KITTI_LENGTHS[-1]:
        return np.asarray(KITTI_LENGTHS), "KITTI devkit segment lengths 100..800 m, start frames every 10 frames"
    scaled = gt_length * np.arange(1, 9) / 10.0
    note = (f"trajectory shorter than 800 m (GT path {gt_length:.2f} m): segment lengths scaled to 10%..80% "
            f"of the GT path length ({_fmt_lengths(scaled)} m) instead of KITTI's 100..800 m; "
            f"start frames every 10 frames")
    return scaled, note


def _fmt_lengths(arr) -> str:
    return ", ".join(f"{x:.3g}" for x in arr)


def kitti_segment_errors(gt: Trajectory, est: Trajectory, lengths, step: int = KITTI_STEP) -> dict:
    """Per-segment errors as the KITTI odometry devkit computes them.

    For start frames 0, step, 2*step, ... and each length L: the last frame is the first whose GT
    path distance from the start exceeds L; ``E = (P_a^-1 P_b)^-1 (Q_a^-1 Q_b)``; t_err = |t(E)| / L,
    r_err = angle(R(E)) / L (rad/m). Returns arrays ``first``, ``last``, ``length``, ``t_err``, ``r_err``.
    """
    _check_matched(gt, est)
    lengths = np.asarray(lengths, dtype=np.float64).ravel()
    n = len(gt)
    if lengths.size == 0 or n < 2:
        empty = np.zeros(0)
        return {"first": empty.astype(np.int64), "last": empty.astype(np.int64), "length": empty,
                "t_err": empty, "r_err": empty}
    steps = np.linalg.norm(np.diff(gt.positions, axis=0), axis=1)
    dist = np.concatenate([[0.0], np.cumsum(steps)])
    first = np.arange(0, n, int(step))
    F, L = np.meshgrid(first, lengths, indexing="ij")
    F, L = F.ravel(), L.ravel()
    last = np.searchsorted(dist, dist[F] + L, side="right")  # first index with dist > dist[first] + L
    ok = last < n
    F, L, last = F[ok], L[ok], last[ok]
    Q, P = gt.poses, est.poses
    dq = invert_pose(Q[F]) @ Q[last]
    dp = invert_pose(P[F]) @ P[last]
    E = invert_pose(dp) @ dq
    # the devkit: acos(max(min(0.5*(trace-1), 1), -1)); atan2 form is the same angle, better conditioned
    r = rotation_angle(E[:, :3, :3])
    t = np.linalg.norm(E[:, :3, 3], axis=1)
    return {"first": F, "last": last, "length": L, "t_err": t / L, "r_err": r / L}


def kitti_metric(gt: Trajectory, est: Trajectory, lengths=None, step: int = KITTI_STEP) -> dict:
    """KITTI odometry metric: mean t_err (%) and r_err (deg / 100 m) over all (start, length) segments.

    Averages over all segments of all lengths together (as the devkit's overall figure); lengths
    100..800 m, or scaled to the GT path length for shorter trajectories (stated in ``note``).
    """
    gt_length = gt.path_length()
    seg_lengths, note = _segment_lengths(gt_length, lengths)
    seg = kitti_segment_errors(gt, est, seg_lengths, step)
    out = {
        "t_err_pct": None,
        "r_err_deg_per_100m": None,
        "segment_lengths": [float(x) for x in seg_lengths],
        "n_segments": int(seg["t_err"].size),
        "gt_path_length": float(gt_length),
        "step_frames": int(step),
        "per_length": [],
        "note": note,
    }
    if seg["t_err"].size == 0:
        out["note"] = note + "; no segment fits in the trajectory, so no KITTI figure"
        return out
    out["t_err_pct"] = float(np.mean(seg["t_err"]) * 100.0)
    out["r_err_deg_per_100m"] = float(np.degrees(np.mean(seg["r_err"])) * 100.0)
    for L in seg_lengths:
        m = seg["length"] == L
        if np.any(m):
            out["per_length"].append({"length": float(L), "n": int(m.sum()),
                                      "t_err_pct": float(np.mean(seg["t_err"][m]) * 100.0),
                                      "r_err_deg_per_100m": float(np.degrees(np.mean(seg["r_err"][m])) * 100.0)})
    return out


def kitti_devkit_metric(gt: Trajectory, est: Trajectory, step: int = KITTI_STEP) -> dict:
    """The KITTI figure as the devkit defines it: only segments of 100..800 m (those that fit the path).

    Unlike :func:`kitti_metric`, lengths are never scaled to a short path: below 100 m of GT path there
    is no segment, ``t_err_pct`` / ``r_err_deg_per_100m`` are None and ``na`` says why (e.g.
    "path 52 m < 100 m"), so a summary never shows a per-100-m rate computed from a few metres.
    """
    out = kitti_metric(gt, est, KITTI_LENGTHS, step)
    out["lengths"] = "devkit"
    out["na"] = None
    gt_length = out["gt_path_length"]
    out["segment_lengths"] = [L for L in out["segment_lengths"] if L <= gt_length]
    if out["t_err_pct"] is None:
        out["na"] = (f"path {gt_length:.3g} m < {KITTI_LENGTHS[0]:.0f} m" if gt_length < KITTI_LENGTHS[0]
                     else f"no {KITTI_LENGTHS[0]:.0f} m segment fits")
        out["note"] = (f"KITTI devkit segments 100..800 m: none fits ({out['na']}); the short-segment variant "
                       "(lengths scaled to the path) is under 'kitti' (lengths: scaled_to_path)")
    else:
        out["note"] = ("KITTI devkit segment lengths 100..800 m (those the path holds: "
                       f"{_fmt_lengths(out['segment_lengths'])} m), start frames every {int(step)} frames")
    return out


# ------------------------------------------------------------------------------- scale drift
def scale_drift(gt: Trajectory, est: Trajectory) -> dict:
    """Ratio of estimated to GT path length per quarter of the run (steps between matched poses).

    ``first_quarter`` / ``last_quarter`` are est/GT step-length ratios over the first and last
    quarter of the steps; ``ratio_last_to_first`` = last / first (1 = no drift). ``sim3_*``: the
    same from the scale of a Sim(3) fit (GT -> est) of each quarter alone, insensitive to jitter.
    """
    _check_matched(gt, est)
    g = np.linalg.norm(np.diff(gt.positions, axis=0), axis=1)
    e = np.linalg.norm(np.diff(est.positions, axis=0), axis=1)
    out = {"first_quarter": None, "last_quarter": None, "ratio_last_to_first": None, "overall": None,
           "note": "est/GT travelled-distance ratio (after alignment) over the first and last quarter of steps"}
    m = g.size
    if m < 4:
        out["note"] = "fewer than 5 matched poses: no scale-drift figure"
        return out
    q = m // 4
    g1, g4, gall = g[:q].sum(), g[m - q:].sum(), g.sum()

    def ratio(a, b):
        return float(a / b) if b > 0 else None

    out["first_quarter"] = ratio(e[:q].sum(), g1)
    out["last_quarter"] = ratio(e[m - q:].sum(), g4)
    out["overall"] = ratio(e.sum(), gall)
    if out["first_quarter"] and out["last_quarter"] is not None:
        out["ratio_last_to_first"] = out["last_quarter"] / out["first_quarter"]
    if out["first_quarter"] is None or out["last_quarter"] is None:
        out["note"] += "; the ground truth does not move in a quarter, ratio undefined there"
    # jitter lengthens the estimated path; a Sim(3) fit per quarter gives a jitter-robust local scale
    out["sim3_first_quarter"] = _local_scale(gt.positions[:q + 1], est.positions[:q + 1])
    out["sim3_last_quarter"] = _local_scale(gt.positions[m - q:], est.positions[m - q:])
    a, b = out["sim3_first_quarter"], out["sim3_last_quarter"]
    out["sim3_ratio_last_to_first"] = b / a if a and b is not None else None
    return out


def _local_scale(gt_pos: np.ndarray, est_pos: np.ndarray):
    """est/GT scale of a Sim(3) Umeyama fit of one stretch (None when it is degenerate)."""
    if gt_pos.shape[0] < 3:
        return None
    try:
        s, _, _ = umeyama(gt_pos, est_pos, with_scale=True)
    except VOError:
        return None
    return float(s) if np.isfinite(s) and s > 0 else None


# ------------------------------------------------------------------------------ association
def match_trajectories(gt: Trajectory, est: Trajectory, match: str = "auto",
                       max_dt: float = 0.02) -> tuple[Trajectory, Trajectory, str]:
    """Pair poses of ``gt`` and ``est``; returns (gt_matched, est_matched, how).

    "index": pose k with pose k (equal lengths required); "timestamp": one-to-one nearest
    timestamps within ``max_dt`` seconds; "auto": timestamps, except that equal-length
    trajectories whose stamps mostly do not associate (e.g. frame indices vs. seconds) are
    paired by index (how = "index (timestamps did not associate)").
    """
    if match not in ("auto", "index", "timestamp"):
        raise VOError(f"match: expected 'auto', 'index' or 'timestamp', got {match!r}")
    if len(gt) == 0 or len(est) == 0:
        raise VOError("evaluate: empty trajectory")
    if match == "index":
        if len(gt) != len(est):
            raise VOError(f"cannot pair poses by index: ground truth has {len(gt)} poses, estimate has "
                          f"{len(est)} (files without timestamps must have equal length)")
        return gt, est, "index"
    ig, ie = associate(gt.timestamps, est.timestamps, max_dt)
    if match == "auto" and len(gt) == len(est) and 2 * ig.size < len(gt):
        return gt, est, "index (timestamps did not associate)"
    if ig.size == 0:
        raise VOError(f"no timestamps associate within max_dt={max_dt} s (GT {gt.timestamps[0]:.6g}.."
                      f"{gt.timestamps[-1]:.6g} s, estimate {est.timestamps[0]:.6g}.."
                      f"{est.timestamps[-1]:.6g} s)")
    order = np.argsort(est.timestamps[ie], kind="stable")
    return gt.subset(ig[order]), est.subset(ie[order]), "timestamp"


def _check_matched(gt: Trajectory, est: Trajectory) -> None:
    if len(gt) != len(est):
        raise VOError(f"trajectories must be matched pose by pose: {len(gt)} vs {len(est)} poses")


# ---------------------------------------------------------------------------------- evaluate
@dataclass
class EvaluationResult:
    """Metrics dict plus the matched GT and aligned estimate (for plotting)."""

    metrics: dict
    gt: Trajectory
    est_aligned: Trajectory


def evaluate_detailed(gt: Trajectory, est: Trajectory, align: str = "sim3", *, delta: float = 1,
                      delta_unit: str = "frames", max_dt: float = 0.02, match: str = "auto",
                      rpe_all_pairs: bool = False, rpe_pairs_from: str = "est",
                      kitti_lengths=None) -> EvaluationResult:
    """As :func:`evaluate`, also returning the matched GT and the aligned estimate."""
    if align not in ALIGN_MODES:
        raise VOError(f"align: expected one of {', '.join(ALIGN_MODES)}, got {align!r}")
    g, e, how = match_trajectories(gt, est, match, max_dt)
    n = len(g)
    need = 3 if align in ("sim3", "se3", "scale") else 2
    if n < need:
        raise VOError(f"only {n} poses could be matched ({how}); need at least {need} for evaluation")
    e_al, T, s = align_trajectories(e, g, align)
    errs = ate_errors(g, e_al)
    align_note = ""
    if align in ("sim3", "se3"):
        sv = np.linalg.svd(g.positions - g.positions.mean(axis=0), compute_uv=False)
        if sv[0] > 0 and sv[1] < 1e-2 * sv[0]:
            align_note = ("ground truth is nearly a straight line: the rotation about the direction of travel "
                          "is poorly determined by the alignment, so ate_rot_deg is unreliable (position ATE, "
                          "RPE and KITTI figures are not affected)")
    metrics = {
        "n_gt": len(gt),
        "n_est": len(est),
        "n_matched": n,
        "association": how,
        "max_dt": float(max_dt),
        "alignment": {"mode": align, "scale": s, "transform": T.tolist(), "note": align_note},
        "scale": s,
        "ate": statistics(errs),
        "ate_rot_deg": statistics(ate_rotation_errors_deg(g, e_al)),
        "rpe": rpe(g, e_al, delta, delta_unit, rpe_all_pairs, rpe_pairs_from),
        "kitti": kitti_metric(g, e_al, kitti_lengths),
        "kitti_devkit": kitti_devkit_metric(g, e_al),
        "scale_drift": scale_drift(g, e_al),
        "gt_path_length": g.path_length(),
        "est_path_length": e_al.path_length(),
        "ate_errors": [float(x) for x in errs],
    }
    # "kitti" keeps its meaning (read by vo.batch, scripts/bench_vo.py): devkit lengths on paths of 800 m
    # or more, lengths scaled to the path below; "lengths" says which. "kitti_devkit" never scales.
    metrics["kitti"]["lengths"] = "devkit" if g.path_length() >= KITTI_LENGTHS[-1] or kitti_lengths is not None \
        else "scaled_to_path"
    for key in ("kitti", "kitti_devkit"):
        if align in ("se3", "origin", "none"):
            metrics[key]["note"] += "; estimate not scale-corrected (alignment %s)" % align
        else:
            metrics[key]["note"] += "; computed on the %s-aligned estimate" % align
    return EvaluationResult(metrics, g, e_al)


def evaluate(gt: Trajectory, est: Trajectory, align: str = "sim3", **kwargs) -> dict:
    """All metrics of ``est`` against ``gt`` as a JSON-serialisable dict.

    ``align``: "sim3" | "se3" | "scale" | "origin" | "none". Keyword options: ``delta`` /
    ``delta_unit`` ("frames" | "m") for the RPE, ``max_dt`` (s) and ``match`` ("auto" | "index" |
    "timestamp", see :func:`match_trajectories`) for the association, ``rpe_all_pairs``, ``rpe_pairs_from`` ("est" | "gt"),
    ``kitti_lengths``. Keys: n_gt, n_est, n_matched, association, alignment{mode, scale,
    transform}, scale, ate{rmse, mean, median, max, std, min} (m), ate_rot_deg, rpe{trans, rot,
    ...}, kitti{t_err_pct, r_err_deg_per_100m, segment_lengths, note, ...}, scale_drift,
    gt_path_length, est_path_length, ate_errors (per matched pose, m).
    """
    return evaluate_detailed(gt, est, align, **kwargs).metrics
