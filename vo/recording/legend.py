"""The legend (``log/legend``, markdown): what the colours are and, with ground truth, the current alignment."""
from __future__ import annotations

from vo.viz import ENTITY

LIVE_LEGEND = (f"**magenta** (window backend): the live estimate, each frame's pose when it was processed "
               f"(`{ENTITY['live']}`); orange is the final path after bundle adjustment")


def without_ground_truth(alignment_mode: str) -> str:
    """The legend of a run without ground truth (it never changes)."""
    unit = "m" if alignment_mode == "se3" else "relative scale, no ground truth to fix it"
    return f"**orange**: estimate (`{ENTITY['estimate']}`, {unit})  \n{LIVE_LEGEND}"


def alignment_label(a: dict) -> str:
    """The aligned ground truth's label for the fit ``a`` (mode "origin", "se3" or "sim3")."""
    if a["mode"] == "origin":
        return "ground truth (aligned: first pose)"
    if a["mode"] == "se3":
        return "ground truth (aligned: se3)"
    return f"ground truth (aligned: sim3, scale {a['scale']:.4g})"


def with_alignment(a: dict, alignment_mode: str) -> str:
    """The legend with the fit ``a`` (frames, ate_rmse_m) of the ground truth so far."""
    unit = "m" if alignment_mode == "se3" else "estimate units"
    return (f"**orange**: estimate (`{ENTITY['estimate']}`, {unit})  \n"
            f"**blue**: {alignment_label(a)}, fitted on the {a['frames']} frames so far, ATE {a['ate_rmse_m']:.4g} m "
            f"(`{ENTITY['gt_aligned']}`)  \n"
            f"**grey** (hidden, toggle it in the 3D view): ground truth as given (`{ENTITY['gt_raw']}`)  \n"
            f"{LIVE_LEGEND}")
