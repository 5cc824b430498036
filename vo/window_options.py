"""Options of the windowed loop (:mod:`vo.tracking`): the keyframe policy and everything beyond
:class:`vo.pipeline.VOConfig` (map pose, triangulation, fixed lag, bundle adjustment, scale across breaks)."""
from __future__ import annotations

from dataclasses import dataclass, field

from vo.backend import BundleOptions
from vo.height import HeightOptions
from vo.refind import RefindOptions


@dataclass
class KeyframePolicy:
    """When a tracked frame becomes a keyframe: its median flow from the keyframe is at least
    ``min_flow_px`` and either reaches ``flow_px``, or the map points it tracks fall below
    ``min_tracked_ratio`` of the keyframe's, or ``max_gap`` frames passed since the keyframe."""

    min_flow_px: float = 2.0
    flow_px: float = 40.0
    min_tracked_ratio: float = 0.6
    max_gap: int = 20

    def wants(self, flow_px: float, tracked: int, kf_tracked: int, gap: int) -> bool:
        """Whether a frame ``gap`` frames after its keyframe, with median flow ``flow_px`` and ``tracked``
        map points (the keyframe had ``kf_tracked``), asks for a keyframe (``min_flow_px`` not checked)."""
        return flow_px >= self.flow_px or tracked < self.min_tracked_ratio * kf_tracked or gap >= self.max_gap


@dataclass
class WindowOptions:
    """Settings of the windowed loop beyond :class:`VOConfig`: map pose, triangulation, fixed lag."""

    bundle: BundleOptions = field(default_factory=BundleOptions)
    keyframes: KeyframePolicy = field(default_factory=KeyframePolicy)
    min_map_points: int = 20  # map points a frame must see to be posed on the map
    # map observations above this error (times the front end's pixel_noise) after the pose refinement are outliers
    pose_outlier_px: float = 1.0
    tri_min_parallax_deg: float = 0.5  # a new point needs this ray angle between its two views
    init_flow_px: float = 10.0  # median flow the first pair of a segment needs (it fixes map and scale)
    init_min_points: int = 50  # ... and points it triangulates within the parallax and error bounds
    tri_max_error_px: float = 2.0  # ... and reprojects within this in both
    max_pending_frames: int = 60  # frames held for a segment's first pair or its height correction
    height: HeightOptions = field(default_factory=HeightOptions)  # scale across a break (vo.height)
    refind: RefindOptions = field(default_factory=RefindOptions)  # search by projection (front ends with descriptors)

    @staticmethod
    def from_dict(d: dict | None) -> "WindowOptions":
        """Options from ``{"bundle": {...}, "keyframes": {...}, field: value}`` (or ``"bundle.window"`` keys;
        groups: bundle, keyframes, height, refind);
        an unknown key is a ValueError naming it."""
        o = WindowOptions()
        for k, v in (d or {}).items():
            head, _, tail = k.partition(".")
            if tail or isinstance(v, dict):
                sub = getattr(o, head, None)
                if not isinstance(sub, (BundleOptions, KeyframePolicy, HeightOptions, RefindOptions)):
                    raise ValueError(f"window option {k!r}: no such group")
                for kk, vv in ({tail: v} if tail else v).items():
                    if not hasattr(sub, kk):
                        raise ValueError(f"window option {head}.{kk!r} does not exist")
                    setattr(sub, kk, type(getattr(sub, kk))(vv))
            elif hasattr(o, k):
                setattr(o, k, type(getattr(o, k))(v))
            else:
                raise ValueError(f"window option {k!r} does not exist")
        return o
