"""The recording's layout: the 3-D view and the camera image large, the time series (:data:`vo.viz.STAT_PANELS`)
in two tab groups, legend and status log as tabs; the time panel collapsed on the ``frame`` timeline.

The final layout (sent at close) adds y ranges from the data (0 up to 1.08 x the maximum for the
quantities that start at 0) and puts the 3-D eye above (-y in RDF) and a little behind (-z) the whole
trajectory, looking at its centre."""
from __future__ import annotations

import math

import numpy as np

from vo.viz import ENTITY, OTHER_PANEL, STAT_PANELS


def _time_panel(rrb):
    """Collapsed on the frame timeline; "following" the latest frame where this rerun-sdk has a play state
    (rerun-sdk 0.46 has no such argument)."""
    import inspect

    kw = dict(timeline="frame", state="collapsed")
    if "play_state" in inspect.signature(rrb.TimePanel.__init__).parameters:
        kw["play_state"] = "following"
    return rrb.TimePanel(**kw)


def _series_views(rrb, maxima: dict[str, float] | None) -> list:
    """One TimeSeriesView per panel and the catch-all; ``maxima`` (final layout) sets the zero-based ranges."""
    st = ENTITY["stats"]

    def series(title, names, axis):
        kw = {}
        top = max(((maxima or {}).get(n, -math.inf) for n in names), default=-math.inf)
        if axis == "unit":
            kw["axis_y"] = rrb.ScalarAxis(range=(0.0, 1.05))
        elif axis == "zero" and maxima is not None and math.isfinite(top) and top > 0:
            kw["axis_y"] = rrb.ScalarAxis(range=(0.0, 1.08 * top))
        return rrb.TimeSeriesView(name=title, origin=st, contents=[f"+ {st}/{n}" for n in names],
                                  plot_legend=rrb.PlotLegend(corner="LeftTop"), **kw)

    known = [n for _, names, _ in STAT_PANELS for n in names]
    other = rrb.TimeSeriesView(name=OTHER_PANEL, origin=st, contents=[f"+ {st}/**"] + [f"- {st}/{n}" for n in known])
    return [series(*p) for p in STAT_PANELS] + [other]


def _view3d(rrb, has_ground_truth: bool, extent) -> object:
    """The 3-D view; ``extent`` (lo (3,), hi (3,)) of the camera centres puts the eye on the whole path."""
    overrides = {ENTITY["gt_raw"]: rrb.EntityBehavior(visible=False)} if has_ground_truth else {}
    title = ("3D: estimate (orange) and ground truth (blue, aligned)" if has_ground_truth
             else "3D: estimate (orange)")
    kw = {}
    if extent is not None:
        lo, hi = extent
        centre = 0.5 * (lo + hi)
        size = max(float(np.max(hi - lo)), 1.0)
        d = np.array([0.0, -1.0, -0.35]) / np.linalg.norm([0.0, -1.0, -0.35])
        kw["eye_controls"] = rrb.EyeControls3D(position=centre + 1.5 * size * d, look_target=centre,
                                               eye_up=[0.0, -1.0, 0.0])
    return rrb.Spatial3DView(name=title, origin=ENTITY["world"], overrides=overrides, **kw)


def blueprint(has_ground_truth: bool, *, maxima: dict[str, float] | None = None, extent=None):
    """The layout; the final one with the series' ``maxima`` and the trajectory's ``extent`` (lo, hi) or None."""
    import rerun.blueprint as rrb

    panels = _series_views(rrb, maxima)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                _view3d(rrb, has_ground_truth, extent),
                rrb.Tabs(rrb.TextDocumentView(name="Legend", origin=ENTITY["legend"]),
                         rrb.TextLogView(name="Status", origin=ENTITY["status"]), name="Legend and status"),
                row_shares=[6, 1],
            ),
            rrb.Vertical(
                rrb.Spatial2DView(name="Camera: keypoints (inlier, outlier) and inlier flow", origin=ENTITY["image"]),
                rrb.Tabs(*panels[:3], name="RANSAC"),
                rrb.Tabs(*panels[3:], name="Accuracy and motion"),
                row_shares=[2, 2, 2],
            ),
            column_shares=[11, 10],
        ),
        # open on the frame timeline at the latest frame: the whole trajectory is in view at once
        _time_panel(rrb),
        collapse_panels=True,
    )
