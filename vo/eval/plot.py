"""PNG plots of evaluated trajectories (matplotlib Agg, no display needed).

Top view: the world plane perpendicular to the cameras' common "down" axis (x-z for KITTI's
camera-frame world, x-y for TUM), else the two axes of largest extent; equal aspect. Beside it: x, y, z
against time and the ATE error against the distance travelled (a 0.05 m error on a 60 m drive shows
there, not in the top view). Units are metres, or "units of the first baseline" for a relative scale.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from vo.errors import VOError
from vo.trajectory import Trajectory

__all__ = ["plot_trajectories", "trajectory_figure", "estimate_label", "top_view_axes", "METRIC", "RELATIVE"]

_AXIS_NAMES = "xyz"


def top_view_axes(positions: np.ndarray, rotations: np.ndarray | None = None) -> tuple[int, int]:
    """Indices (a, b), a < b, of the two world axes to plot as the top view.

    When ``rotations`` (N, 3, 3, camera-to-world) are given and the cameras' y axes (image
    "down") agree on one world axis, that vertical axis is dropped (KITTI: x-z; TUM: x-y);
    otherwise the two axes along which ``positions`` (N, 3) extend most are used.
    """
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    if rotations is not None and len(rotations):
        down = np.asarray(rotations, dtype=np.float64)[:, :, 1].mean(axis=0)
        norm = np.linalg.norm(down)
        k = int(np.argmax(np.abs(down)))
        if norm > 0.7 and abs(down[k]) > 0.8 * norm:
            a, b = [i for i in range(3) if i != k]
            return a, b
    extent = p.max(axis=0) - p.min(axis=0) if p.size else np.zeros(3)
    a, b = sorted(np.argsort(-extent, kind="stable")[:2].tolist())
    return int(a), int(b)


METRIC = "m"
RELATIVE = "units of the first baseline"


def estimate_label(alignment: str | None = None, scale: float | None = None) -> str:
    """Legend text of the estimate: "estimate (aligned: sim3, scale 0.247)" when aligned onto GT, else "estimate"."""
    if alignment in (None, "none"):
        return "estimate"
    return f"estimate (aligned: {alignment}" + (f", scale {scale:.3g})" if scale is not None else ")")


def trajectory_figure(gt: Trajectory | None, est: Trajectory, title: str = "trajectory", errors=None,
                      est_label: str = "estimate (aligned)", unit: str = METRIC):
    """The matplotlib Figure of :func:`plot_trajectories` (not saved; tests inspect its axes).

    Left: top view, equal axes. Right: x, y and z against time (GT and estimate per axis, each on its
    own scale, so a few centimetres on a long drive show), and, with ``errors``, the ATE error against
    the distance travelled along the ground truth. Axes say ``unit`` ("m", or "units of the first
    baseline" for a relative scale that no ground truth aligns).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ref = gt if gt is not None and len(gt) else est
    a, b = top_view_axes(ref.positions, ref.rotations)
    has_err = errors is not None and len(errors) > 0
    has_gt = gt is not None and len(gt) > 0
    fig = Figure(figsize=(13.0, 8.0))
    FigureCanvasAgg(fig)
    rows = 4 if has_err else 3
    gs = fig.add_gridspec(rows, 2, width_ratios=(1.15, 1.0), hspace=0.55, wspace=0.22,
                          left=0.07, right=0.98, top=0.9, bottom=0.08)
    ax = fig.add_subplot(gs[:, 0])
    gt_style = dict(color="0.2", lw=1.8)
    est_style = dict(color="tab:red", lw=1.2)
    if has_gt:
        ax.plot(gt.positions[:, a], gt.positions[:, b], "-", label="ground truth", **gt_style)
        ax.plot(gt.positions[0, a], gt.positions[0, b], "o", color="0.2", ms=6)
    if len(est):
        ax.plot(est.positions[:, a], est.positions[:, b], "-", label=est_label, **est_style)
        ax.plot(est.positions[0, a], est.positions[0, b], "o", color="tab:red", ms=4, label="start")
    u = f"[{unit}]"
    ax.set_xlabel(f"{_AXIS_NAMES[a]} {u}")
    ax.set_ylabel(f"{_AXIS_NAMES[b]} {u}")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=9, framealpha=0.85)
    ax.set_title(f"top view ({_AXIS_NAMES[a]}-{_AXIS_NAMES[b]}, equal axes)", fontsize=10)
    t_est = est.timestamps - (ref.timestamps[0] if len(ref) else 0.0)
    t_gt = gt.timestamps - ref.timestamps[0] if has_gt else None
    axes_t = []
    for r, k in enumerate(range(3)):
        axk = fig.add_subplot(gs[r, 1], sharex=axes_t[0] if axes_t else None)
        if has_gt:
            axk.plot(t_gt, gt.positions[:, k], "-", **gt_style, label="ground truth")
        axk.plot(t_est, est.positions[:, k], "-", **est_style, label=est_label)
        axk.set_ylabel(f"{_AXIS_NAMES[k]} {u}", fontsize=9)
        axk.set_title(f"{_AXIS_NAMES[k]} against time", fontsize=9, loc="left")
        axk.grid(True, alpha=0.3)
        axk.tick_params(labelsize=8)
        axes_t.append(axk)
    axes_t[-1].set_xlabel("time since the first frame [s]", fontsize=9)
    if has_err:
        e = np.asarray(errors, dtype=np.float64).ravel()
        if has_gt and len(gt) == e.size:
            dist = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(gt.positions, axis=0), axis=1))])
            xlabel = "distance travelled along the ground truth [m]"
        else:
            dist = np.arange(e.size, dtype=np.float64)
            xlabel = "matched pose index"
        ax_err = fig.add_subplot(gs[3, 1])
        ax_err.plot(dist, e, color="tab:blue", lw=1.0)
        rmse = float(np.sqrt(np.mean(e * e)))
        ax_err.axhline(rmse, color="tab:blue", ls="--", lw=0.8, label=f"RMSE {rmse:.3g} m")
        ax_err.set_xlabel(xlabel, fontsize=9)
        ax_err.set_ylabel("ATE [m]", fontsize=9)
        ax_err.set_title("position error against distance travelled", fontsize=9, loc="left")
        ax_err.set_xlim(0, max(float(dist[-1]), 1e-9))
        ax_err.set_ylim(bottom=0, top=max(float(e.max()) * 1.15, 1e-6))
        ax_err.grid(True, alpha=0.3)
        ax_err.tick_params(labelsize=8)
        ax_err.legend(loc="upper left", fontsize=8)
    fig.suptitle(title, fontsize=11)
    return fig


def plot_trajectories(gt: Trajectory | None, est_aligned: Trajectory, path, title: str = "trajectory",
                      errors=None, dpi: int = 100, est_label: str = "estimate (aligned)",
                      unit: str = METRIC) -> Path:
    """Write a PNG (:func:`trajectory_figure`): top view of GT (if given) and the estimate, x/y/z against
    time, and ``errors`` (m, per matched pose; panel omitted when None) against distance travelled.

    ``est_label``: see :func:`estimate_label`; ``unit``: METRIC or RELATIVE. Returns the written path.
    """
    path = Path(path)
    fig = trajectory_figure(gt, est_aligned, title, errors, est_label, unit)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=dpi, format="png")
    except OSError as exc:
        raise VOError(f"{path}: cannot write plot ({exc})") from None
    return path
