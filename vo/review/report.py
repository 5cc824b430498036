"""The result of a review: one :class:`Check` per thing a reviewer looks at, in a :class:`ReviewReport`."""
from __future__ import annotations

from dataclasses import dataclass, field

from vo.errors import VOError


class RecordingReviewError(VOError):
    """The recording cannot be read at all (missing file, not an .rrd, no recording inside)."""


@dataclass
class Check:
    name: str
    ok: bool | None  # None: not applicable (e.g. no ground truth in this run)
    detail: str

    def line(self) -> str:
        mark = {True: "PASS", False: "FAIL", None: "n/a "}[self.ok]
        return f"[{mark}] {self.name}: {self.detail}"


@dataclass
class ReviewReport:
    """Result of :func:`review_recording`. ``ok`` is True when no check failed."""

    path: str
    frames: int = 0  # frames with a camera pose
    first_frame: int | None = None
    last_frame: int | None = None
    sequence: str | None = None
    has_ground_truth: bool | None = None
    footer: bool | None = None  # False for an interrupted (never closed) recording
    pose_max_translation_error: float | None = None  # metres (or run units), vs the TUM file
    pose_max_rotation_error: float | None = None  # max abs difference of rotation-matrix entries
    time_max_error_s: float | None = None  # 'time' timeline vs the TUM timestamps
    trajectory_max_error: float | None = None  # estimate polyline vertices vs camera centres
    verify_ok: bool | None = None
    verify_output: str = ""
    entities: dict[str, list[str]] = field(default_factory=dict)  # entity path -> components
    stats: dict[str, int] = field(default_factory=dict)  # stats/<name> -> frames with a value
    degraded_frames: int = 0  # frames whose status was not "ok"
    image_channels: dict[int, int] = field(default_factory=dict)  # decoded sample frames -> channels
    aligned_gt_ate_m: float | None = None  # s x RMSE(estimate, drawn ground truth) at the last frame
    aligned_gt_scale: float | None = None  # s of the logged alignment at the last frame
    aligned_gt_mode: str | None = None
    checks: list[Check] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(c.ok is not False for c in self.checks)

    @property
    def failed(self) -> list[Check]:
        return [c for c in self.checks if c.ok is False]

    def check(self, name: str) -> Check | None:
        return next((c for c in self.checks if c.name == name), None)

    def summary(self) -> str:
        head = (f"recording {self.path}: sequence {self.sequence!r}, {self.frames} frames"
                + (f" ({self.first_frame}..{self.last_frame})" if self.frames else "")
                + f", {len(self.entities)} entities, footer {'present' if self.footer else 'MISSING'}")
        lines = [head] + [c.line() for c in self.checks]
        lines.append("RESULT: " + ("OK" if self.ok else f"FAILED ({len(self.failed)} checks)"))
        return "\n".join(lines)

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in (
            "path", "frames", "first_frame", "last_frame", "sequence", "has_ground_truth", "footer",
            "pose_max_translation_error", "pose_max_rotation_error", "time_max_error_s",
            "trajectory_max_error", "verify_ok", "verify_output", "entities", "stats",
            "degraded_frames", "image_channels", "aligned_gt_ate_m", "aligned_gt_scale", "aligned_gt_mode")}
        d["ok"] = self.ok
        d["checks"] = [{"name": c.name, "ok": c.ok, "detail": c.detail} for c in self.checks]
        return d
