"""Colours (RGB) and legend names of what a recording draws."""
from __future__ import annotations

EST_COLOR = [255, 140, 0]
LIVE_COLOR = [220, 60, 200]
GT_COLOR = [60, 140, 255]
GT_RAW_COLOR = [150, 150, 170]
KF_COLOR = [255, 200, 120]
POINT_COLOR = [200, 200, 200]

# legend name and colour of a series ``stats/<name>`` (the entity name and the viewer's colour otherwise)
SERIES_STYLE = {
    "num_inliers": ("inliers", (40, 220, 60)), "num_matches": ("matches", (170, 170, 170)),
    "num_features": ("features", (120, 160, 255)), "inlier_ratio": ("inlier ratio", (40, 220, 60)),
    "ransac_iterations": ("samples drawn", (255, 140, 0)),
    "ransac_required": ("adaptive N at the final inlier ratio", (60, 140, 255)),
    "ate_m": ("ATE per frame (sim3-aligned)", (235, 80, 80)),
    "position_err_m": ("position error (unaligned)", (255, 140, 0)),
    "step_rot_err_deg": ("rotation", (200, 90, 255)), "step_tdir_err_deg": ("translation direction", (255, 200, 60)),
    "scale": ("scale (step length / unit)", (60, 200, 200)),
    "median_flow_px": ("median flow vs keyframe", (120, 160, 255)),
}
