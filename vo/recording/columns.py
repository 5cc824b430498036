"""Frames buffered per entity and sent as one column chunk per entity at each flush.

A row is ``(frame, timestamp, *payload)``; the entity's kind (declared with its first row) says what
the payload is and which Rerun archetype its columns become (:data:`_COLUMNS`). An entity key may carry
a ``#suffix`` to keep a second buffer for the same entity path (the camera's Pinhole beside its pose).
Timelines: ``frame`` (sequence) and ``time`` (seconds; a timestamp when the first logged time looks
like Unix epoch seconds, a duration otherwise).
"""
from __future__ import annotations

import numpy as np

from vo.recording.style import KF_COLOR


def _epoch_like(t: float) -> bool:
    # Unix-epoch seconds (TUM, EuRoC) rather than seconds since the start (KITTI, synthetic)
    return t > 1e8


def _pinhole(rr, cam, planes, **extra):
    K, size = cam
    n = len(planes)
    return rr.Pinhole.columns(image_from_camera=np.repeat(K[None], n, axis=0),
                              resolution=np.tile(np.asarray(size, float), (n, 1)),
                              camera_xyz=[rr.ViewCoordinates.RDF] * n, image_plane_distance=planes, **extra)


def _pose(rr, rows, cam):  # (pos (3,), R (3, 3))
    return rr.Transform3D.columns(translation=np.stack([r[2] for r in rows]), mat3x3=np.stack([r[3] for r in rows]))


def _keyframe(rr, rows, cam):  # (pos, R, image-plane distance): a frustum
    return list(_pose(rr, rows, cam)) + list(_pinhole(rr, cam, [r[4] for r in rows], color=[KF_COLOR] * len(rows)))


def _image(rr, rows, cam):  # (JPEG bytes or a future of them)
    blobs = [r[2] if isinstance(r[2], bytes) else r[2].result() for r in rows]
    return rr.EncodedImage.columns(blob=blobs, media_type=["image/jpeg"] * len(rows))


def _keypoints(rr, rows, cam):  # ((M, 2) pixels, (M,) class ids)
    lengths = [len(r[2]) for r in rows]
    return rr.Points2D.columns(positions=np.concatenate([r[2] for r in rows]).reshape(-1, 2),
                               class_ids=np.concatenate([r[3] for r in rows])).partition(lengths)


def _arrows(rr, rows, cam):  # ((M, 2) origins, (M, 2) vectors) in pixels
    lengths = [len(r[2]) for r in rows]
    return rr.Arrows2D.columns(origins=np.concatenate([r[2] for r in rows]).reshape(-1, 2),
                               vectors=np.concatenate([r[3] for r in rows]).reshape(-1, 2),
                               class_ids=np.ones(sum(lengths), np.uint16)).partition(lengths)


def _points(rr, rows, cam):  # ((P, 3) world points)
    lengths = [len(r[2]) for r in rows]
    return rr.Points3D.columns(positions=np.concatenate([r[2] for r in rows]).reshape(-1, 3)).partition(lengths)


_COLUMNS = {
    "pose": _pose,
    "pinhole": lambda rr, rows, cam: _pinhole(rr, cam, [r[2] for r in rows]),  # (image-plane distance)
    "keyframe": _keyframe,
    "clear": lambda rr, rows, cam: rr.Clear.columns(is_recursive=[False] * len(rows)),  # ()
    "image": _image,
    "keypoints": _keypoints,
    "arrows": _arrows,
    "points": _points,
    "head": lambda rr, rows, cam: rr.Points3D.columns(  # (one 3-D point)
        positions=np.stack([r[2] for r in rows]).astype(np.float32)),
    "strip": lambda rr, rows, cam: rr.LineStrips3D.columns(strips=[r[2] for r in rows]),  # ((n, 3) polyline)
    "scalar": lambda rr, rows, cam: rr.Scalars.columns(  # (float)
        scalars=np.array([r[2] for r in rows], dtype=np.float64)),
    "text": lambda rr, rows, cam: rr.TextLog.columns(  # (text, level)
        text=[r[2] for r in rows], level=[r[3] for r in rows]),
}


class FrameBuffer:
    """Rows per entity until :meth:`emit`; ``camera`` is (K 3x3, (width, height)) for the Pinholes."""

    def __init__(self, rr, rec, camera):
        self._rr, self._rec, self._camera = rr, rec, camera
        self._pending: dict[str, list] = {}
        self._kinds: dict[str, str] = {}
        self.time_as_timestamp = None  # fixed by the first timestamp seen

    def note_time(self, ts: float) -> None:
        if self.time_as_timestamp is None:
            self.time_as_timestamp = _epoch_like(ts)

    def add(self, entity: str, kind: str, row: tuple) -> None:
        assert kind in _COLUMNS, kind
        self._kinds.setdefault(entity, kind)
        self._pending.setdefault(entity, []).append(row)

    def indexes(self, rows: list):
        """The ``frame`` and ``time`` index columns of ``rows``."""
        rr = self._rr
        frames = np.fromiter((r[0] for r in rows), dtype=np.int64, count=len(rows))
        times = np.fromiter((r[1] for r in rows), dtype=np.float64, count=len(rows))
        time_col = (rr.TimeColumn("time", timestamp=times) if self.time_as_timestamp
                    else rr.TimeColumn("time", duration=times))
        return [rr.TimeColumn("frame", sequence=frames), time_col]

    def emit(self) -> None:
        """Send the buffered rows as one column chunk per entity (few SDK calls per flush)."""
        pending, self._pending = self._pending, {}
        for entity, rows in pending.items():
            if not rows:
                continue
            cols = _COLUMNS[self._kinds[entity]](self._rr, rows, self._camera)
            self._rec.send_columns(entity.split("#")[0], indexes=self.indexes(rows), columns=cols)
