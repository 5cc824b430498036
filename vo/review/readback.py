"""One pass over a recording's chunks, keeping what the checks need (:class:`Collected`).

Each reader takes one chunk (:class:`_Chunk`: entity path without the leading slash, record batch,
the ``frame`` index per row or None for static data) and picks out its entity's components; paths come
from :data:`vo.viz.ENTITY`. Rerun stores 3x3 matrices column-major; they are transposed back here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vo.review.arrow import first_rows_fixed, fixed_floats, list_parts, time_seconds
from vo.viz import ENTITY as E, block_index

_GREEN_MIN_G = 150  # keypoint colour classes: inliers are logged green, outliers red


class Collected:
    def __init__(self):
        self.entities: dict[str, set[str]] = {}
        self.pose_frames: list[np.ndarray] = []
        self.pose_t: list[np.ndarray] = []
        self.pose_R: list[np.ndarray] = []
        self.pose_time: list[np.ndarray] = []
        self.pinholes: list[tuple[np.ndarray, np.ndarray]] = []  # (K, resolution)
        self.image_frames: dict[int, int] = {}
        self.image_bad: list[int] = []
        self.image_samples: dict[int, bytes] = {}  # first and last frame's JPEG
        self.kp_frames: dict[int, tuple[int, int, int]] = {}  # frame -> (n, inliers, outliers)
        self.point_frames: dict[int, int] = {}
        self.est_blocks: dict[str, tuple[int, np.ndarray]] = {}  # entity -> latest (frame, strip)
        self.live_blocks: dict[str, tuple[int, np.ndarray]] = {}  # the same for the live path
        self.gt_strips: list[np.ndarray] | None = None  # the raw (unaligned) ground truth
        self.gt_vertex: dict[int, np.ndarray] = {}  # frame -> aligned-GT block vertex logged at that frame
        self.gt_transform: tuple[int, np.ndarray, np.ndarray] | None = None  # latest (frame, M 3x3, t)
        self.annotations: dict[str, dict[int, str]] = {}  # entity -> class id -> label
        self.flow_frames: dict[int, int] = {}  # frame -> arrows
        self.keyframe_frames: dict[str, set[int]] = {}  # keyframe slot entity -> frames with a pose + pinhole
        self.legend: str | None = None
        self.kp_classes = False  # keypoints carry class ids (not colours)
        self.stats: dict[str, dict[int, float]] = {}
        self.status: dict[int, tuple[str, str]] = {}
        self.props: dict[str, object] = {}  # the "vo" recording property
        self.props_other: dict[str, dict[str, object]] = {}  # other recording properties, by name
        self.view_coordinates: bool = False


@dataclass
class _Chunk:
    ent: str
    rb: object  # pyarrow.RecordBatch
    frames: np.ndarray | None

    def c(self, name):
        return self.rb.column(name) if name in self.rb.schema.names else None


def _camera_pose(col: Collected, k: _Chunk) -> None:
    if k.ent != E["camera"] or k.frames is None or k.c("Transform3D:translation") is None:
        return
    t, has_t = first_rows_fixed(k.c("Transform3D:translation"), 3)
    if k.c("Transform3D:mat3x3") is not None:
        m, has_m = first_rows_fixed(k.c("Transform3D:mat3x3"), 9)
    else:
        m, has_m = np.full((len(t), 9), np.nan), np.zeros(len(t), bool)
    rows = has_t | has_m
    col.pose_frames.append(k.frames[rows])
    col.pose_t.append(t[rows])
    col.pose_R.append(m[rows].reshape(-1, 3, 3).transpose(0, 2, 1))
    tm = k.c("time")
    col.pose_time.append(time_seconds(tm)[rows] if tm is not None else np.full(rows.sum(), np.nan))


def _pinhole(col: Collected, k: _Chunk) -> None:
    if k.ent != E["camera"] or k.c("Pinhole:image_from_camera") is None:
        return
    K, has_k = first_rows_fixed(k.c("Pinhole:image_from_camera"), 9)
    res = (first_rows_fixed(k.c("Pinhole:resolution"), 2)[0] if k.c("Pinhole:resolution") is not None
           else np.full((len(K), 2), np.nan))
    for r in np.flatnonzero(has_k):
        col.pinholes.append((K[r].reshape(3, 3).T, res[r]))


def _view_coordinates(col: Collected, k: _Chunk) -> None:
    if k.ent == E["world"] and k.c("ViewCoordinates:xyz") is not None:
        col.view_coordinates = True


def _image(col: Collected, k: _Chunk) -> None:
    """Images per frame, frames whose blob is not a JPEG, and the first and last frame's bytes."""
    if k.ent != E["image"] or k.frames is None or k.c("EncodedImage:blob") is None:
        return
    media = k.c("EncodedImage:media_type")
    media_list = media.to_pylist() if media is not None else [None] * len(k.frames)
    valid, off, child = list_parts(k.c("EncodedImage:blob"))  # child: list<uint8> per instance
    b_valid, b_off, b_bytes = list_parts(child)
    raw = np.asarray(b_bytes.to_numpy(zero_copy_only=False), dtype=np.uint8)
    for r, f in enumerate(k.frames):
        if not valid[r] or off[r + 1] <= off[r]:
            continue
        inst = off[r]
        data = raw[b_off[inst]:b_off[inst + 1]]
        mt = (media_list[r] or [None])[0]
        col.image_frames[int(f)] = col.image_frames.get(int(f), 0) + 1
        if mt != "image/jpeg" or data.size < 4 or data[0] != 0xFF or data[1] != 0xD8:
            col.image_bad.append(int(f))
        if not col.image_samples or f < min(col.image_samples) or f > max(col.image_samples):
            col.image_samples[int(f)] = data.tobytes()
            if len(col.image_samples) > 2:
                keep = {min(col.image_samples), max(col.image_samples)}
                col.image_samples = {key: v for key, v in col.image_samples.items() if key in keep}


def _keypoint_class_counts(k: _Chunk):
    """(column, its parts, cumulative inlier counts, cumulative outlier counts) from the class ids (1
    inlier, 2 outlier) or, without them, from green / red colours; None without either."""
    cls, cols = k.c("Points2D:class_ids"), k.c("Points2D:colors")
    if cls is not None:
        cv, coff, cchild = list_parts(cls)
        ids = np.asarray(cchild.to_numpy(zero_copy_only=False), dtype=np.int64)
        inl, outl = ids == 1, ids == 2
    elif cols is not None:
        cv, coff, cchild = list_parts(cols)
        rgba = np.asarray(cchild.to_numpy(zero_copy_only=False), dtype=np.uint64)
        g = ((rgba >> 16) & 0xFF).astype(np.int64)
        r_ = ((rgba >> 24) & 0xFF).astype(np.int64)
        inl = (g >= _GREEN_MIN_G) & (r_ < 100)
        outl = (r_ >= _GREEN_MIN_G) & (g < 100)
    else:
        return None
    return cv, coff, np.concatenate([[0], np.cumsum(inl)]), np.concatenate([[0], np.cumsum(outl)])


def _keypoints(col: Collected, k: _Chunk) -> None:
    if k.ent != E["keypoints"] or k.frames is None or k.c("Points2D:positions") is None:
        return
    valid, off, _ = list_parts(k.c("Points2D:positions"))
    if k.c("Points2D:class_ids") is not None:  # class ids of the annotation context
        col.kp_classes = True
    counts = _keypoint_class_counts(k)
    for r, f in enumerate(k.frames):
        if not valid[r]:
            continue
        n = int(off[r + 1] - off[r])
        ni = no = 0
        if counts is not None and counts[0][r]:
            cv, coff, cg, cr = counts
            ni = int(cg[coff[r + 1]] - cg[coff[r]])
            no = int(cr[coff[r + 1]] - cr[coff[r]])
        col.kp_frames[int(f)] = (n, ni, no)


def _instance_counts(k: _Chunk, entity: str, component: str, into: dict) -> None:
    """Instances per frame of ``component`` on ``entity`` into ``into`` {frame: count}."""
    if k.ent != entity or k.frames is None or k.c(component) is None:
        return
    valid, off, _ = list_parts(k.c(component))
    for r, f in enumerate(k.frames):
        if valid[r]:
            into[int(f)] = int(off[r + 1] - off[r])


def _points_and_flow(col: Collected, k: _Chunk) -> None:
    _instance_counts(k, E["points"], "Points3D:positions", col.point_frames)
    _instance_counts(k, E["flow"], "Arrows2D:vectors", col.flow_frames)


def _annotations(col: Collected, k: _Chunk) -> None:
    if k.ent != E["image"] or k.c("AnnotationContext:context") is None:
        return
    for row in k.c("AnnotationContext:context").to_pylist():  # rows -> instances -> class entries
        for ctx in row or []:
            for item in ctx or []:
                info = (item.get("class_description") or {}).get("info") or {}
                if "id" in info:
                    col.annotations.setdefault(k.ent, {})[int(info["id"])] = info.get("label")


def _keyframes(col: Collected, k: _Chunk) -> None:
    if (k.ent.startswith(E["keyframes"] + "/") and k.frames is not None
            and k.c("Transform3D:translation") is not None and k.c("Pinhole:image_from_camera") is not None):
        col.keyframe_frames.setdefault(k.ent, set()).update(int(f) for f in k.frames)


def _legend(col: Collected, k: _Chunk) -> None:
    if k.ent == E["legend"] and k.c("TextDocument:text") is not None:
        texts = [t for t in k.c("TextDocument:text").to_pylist() if t]
        if texts:
            col.legend = texts[-1][0]


def _gt_transform(col: Collected, k: _Chunk) -> None:
    if k.ent != E["gt_aligned"] or k.frames is None or k.c("Transform3D:mat3x3") is None:
        return
    t, has_t = first_rows_fixed(k.c("Transform3D:translation"), 3)
    m, has_m = first_rows_fixed(k.c("Transform3D:mat3x3"), 9)
    for r in np.flatnonzero(has_t & has_m):  # the latest frame wins; a later row at the same frame too
        if col.gt_transform is None or k.frames[r] >= col.gt_transform[0]:
            col.gt_transform = (int(k.frames[r]), m[r].reshape(3, 3).T, t[r])


def _strips(col: Collected, k: _Chunk) -> None:
    """The raw ground truth's strips, the aligned ground truth's vertex per frame, and the latest strip of
    each estimate / live block."""
    if k.c("LineStrips3D:strips") is None:
        return
    valid, off, child = list_parts(k.c("LineStrips3D:strips"))  # child: list<fixed3> per strip
    s_valid, s_off, s_pts = list_parts(child)
    pts = fixed_floats(s_pts, 3)
    rows = [r for r in range(len(valid)) if valid[r]]
    if k.ent == E["gt_raw"]:
        if rows:
            r = rows[-1]
            col.gt_strips = [pts[s_off[s]:s_off[s + 1]] for s in range(off[r], off[r + 1])]
    elif block_index(k.ent, E["gt_aligned"]) is not None and k.frames is not None:
        for r in rows:  # the last vertex of the strip logged at frame f is frame f's ground truth
            if off[r + 1] > off[r] and s_off[off[r] + 1] > s_off[off[r]]:
                col.gt_vertex[int(k.frames[r])] = pts[s_off[off[r] + 1] - 1]
    elif block_index(k.ent, E["estimate"]) is not None or block_index(k.ent, E["live"]) is not None:
        blocks = col.est_blocks if block_index(k.ent, E["estimate"]) is not None else col.live_blocks
        for r in rows:
            f = int(k.frames[r]) if k.frames is not None else -1
            prev = blocks.get(k.ent)
            if prev is None or f >= prev[0]:
                strip = pts[s_off[off[r]]:s_off[off[r] + 1]] if off[r + 1] > off[r] else np.zeros((0, 3))
                blocks[k.ent] = (f, strip)


def _stats(col: Collected, k: _Chunk) -> None:
    if not k.ent.startswith(E["stats"] + "/") or k.frames is None or k.c("Scalars:scalars") is None:
        return
    valid, off, child = list_parts(k.c("Scalars:scalars"))
    vals = np.asarray(child.to_numpy(zero_copy_only=False), dtype=np.float64)
    d = col.stats.setdefault(k.ent[len(E["stats"]) + 1:], {})
    for r, f in enumerate(k.frames):
        if valid[r] and off[r + 1] > off[r]:
            d[int(f)] = float(vals[off[r]])


def _status(col: Collected, k: _Chunk) -> None:
    if k.ent != E["status"] or k.frames is None or k.c("TextLog:text") is None:
        return
    texts = k.c("TextLog:text").to_pylist()
    levels = k.c("TextLog:level").to_pylist() if k.c("TextLog:level") is not None else [None] * len(texts)
    for f, t, lv in zip(k.frames, texts, levels):
        if t:
            col.status[int(f)] = ((lv or [""])[0] or "", t[0])


def _properties(col: Collected, k: _Chunk) -> None:
    """Recording properties: ``vo`` into ``props``, the others (``alignment``, ``image``) by name."""
    if not k.ent.startswith("__properties/"):
        return
    props = col.props if k.ent == "__properties/vo" else col.props_other.setdefault(k.ent.split("/", 1)[1], {})
    for n in k.rb.schema.names:
        if n.startswith("rerun.") or n in ("frame", "log_time", "time"):
            continue
        v = k.rb.column(n).to_pylist()[-1]
        props[n.split(":")[-1]] = v[0] if isinstance(v, list) and len(v) == 1 else v


_READERS = (_camera_pose, _pinhole, _view_coordinates, _image, _keypoints, _points_and_flow, _annotations,
            _keyframes, _legend, _gt_transform, _strips, _stats, _status, _properties)


def collect(reader) -> Collected:
    """Read every chunk of ``reader`` (a ``rerun.chunk.RrdReader``) once."""
    col = Collected()
    for chunk in reader.stream():
        ent = chunk.entity_path.lstrip("/")
        rb = chunk.to_record_batch()
        names = [n for n in rb.schema.names if not n.startswith("rerun.controls")
                 and n not in ("frame", "log_time", "time")]
        col.entities.setdefault(ent, set()).update(names)
        frames = None
        if "frame" in rb.schema.names:
            frames = np.asarray(rb.column("frame").to_numpy(zero_copy_only=False), dtype=np.int64)
        k = _Chunk(ent, rb, frames)
        for read in _READERS:
            read(col, k)
    return col
