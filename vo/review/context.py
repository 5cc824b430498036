"""What every check of a review reads: the report being filled, the options, the blueprint's views,
the collected recording and its camera poses sorted by frame."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vo.review.readback import Collected
from vo.review.report import ReviewReport


def frames_text(frames) -> str:
    """At most 6 frame numbers, then the count."""
    frames = list(frames)
    if len(frames) <= 6:
        return ", ".join(str(f) for f in frames)
    return ", ".join(str(f) for f in frames[:5]) + f", ... ({len(frames)} in all)"


@dataclass
class Poses:
    """The camera poses by frame: ``frame`` (n,), ``t`` (n, 3) camera centres, ``R`` (n, 3, 3) world-from-
    camera rotations, ``time`` (n,) seconds on the ``time`` timeline (NaN without); ``frames`` the
    distinct frames, ``dup`` those with more than one pose."""
    frame: np.ndarray
    t: np.ndarray
    R: np.ndarray
    time: np.ndarray
    frames: list[int]
    dup: np.ndarray

    @classmethod
    def of(cls, col: Collected) -> "Poses":
        if col.pose_frames:
            pf, pt = np.concatenate(col.pose_frames), np.concatenate(col.pose_t)
            pR, ptime = np.concatenate(col.pose_R), np.concatenate(col.pose_time)
        else:
            pf, pt, pR, ptime = (np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros(0))
        order = np.argsort(pf, kind="stable")
        uniq, counts = np.unique(pf[order], return_counts=True)
        return cls(pf[order], pt[order], pR[order], ptime[order], [int(f) for f in uniq], uniq[counts > 1])


@dataclass
class Review:
    """A review in progress; the check functions read it and add to ``rep`` (its numbers besides the checks)."""
    rep: ReviewReport
    path: Path
    col: Collected
    poses: Poses
    recordings: list
    blueprints: list
    views: list[dict] = field(default_factory=list)
    blueprint_error: str | None = None  # why the latest blueprint could not be read
    trajectory_tum_path: object = None
    expect_ground_truth: bool | None = None
    allow_missing_footer: bool = False
    verify: bool = True
    pose_tol: float = 1e-6
    metrics_path: object = None

    @property
    def want_gt(self) -> bool | None:
        """Whether the ground truth must be there (True), must not (False), or either (None)."""
        return self.expect_ground_truth if self.expect_ground_truth is not None else self.rep.has_ground_truth
