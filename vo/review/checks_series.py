"""Checks of the time series and the status log: series under ``stats/`` (at least one covering every
frame); the RANSAC introspection a reviewer looks for (inlier count, inlier ratio, samples drawn and,
with ground truth, the per-frame error: panels of :data:`vo.viz.STAT_PANELS` with finite values); the
status lines and how many frames degraded."""
from __future__ import annotations

import math

from vo.review.context import Review
from vo.review.report import Check
from vo.viz import ENTITY as E, STAT_PANELS, classify_stat


def time_series(r: Review):
    col, rep, frames = r.col, r.rep, r.poses.frames
    rep.stats = {k: len(v) for k, v in sorted(col.stats.items())}
    full = [k for k, v in col.stats.items() if frames and all(f in v for f in frames)]
    yield Check("time series", bool(col.stats) and bool(full),
                (f"{len(col.stats)} series under {E['stats']}/ ({', '.join(f'{k}: {n}' for k, n in rep.stats.items())}); "
                 f"{len(full)} cover every frame") if col.stats else f"no Scalars under {E['stats']}/")
    have = {classify_stat(k) for k, v in col.stats.items() if any(math.isfinite(x) for x in v.values())}
    wanted = [p[0] for p in STAT_PANELS[:3]] + ([STAT_PANELS[3][0]] if rep.has_ground_truth else [])
    lacking = [t for t in wanted if t not in have]
    yield Check("RANSAC time series", not lacking,
                f"series for: {', '.join(t for t in wanted if t in have)}"
                + (f"; none with finite values for: {', '.join(lacking)}" if lacking else ""))


def status_log(r: Review):
    col, rep = r.col, r.rep
    rep.degraded_frames = sum(1 for lv, _ in col.status.values() if lv.upper() != "INFO")
    yield Check("status log", None if not col.status else True,
                f"{len(col.status)} status lines, {rep.degraded_frames} degraded frames"
                if col.status else f"no TextLog on {E['status']}")
