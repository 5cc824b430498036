"""Headless review of a VO run's Rerun recording: what a person opening it would see, checked.

:func:`review_recording` reads the ``.rrd`` back with Rerun's own reader (``rerun.chunk.RrdReader``) at
the entity paths :data:`vo.viz.ENTITY` declares and checks: one camera pose per frame, equal to the
written TUM trajectory (camera-to-world; translation to 1e-6 relative to max(1, |t|), rotation entries to
1e-6: Rerun stores float32); the estimate's polyline through those camera centres; the raw ground truth
and the aligned one, whose drawn positions at the last frame give the recorded (and metrics.json's) ATE;
a JPEG image (3 channels for colour input) and class-labelled keypoints per frame; flow arrows and
keyframe frustums where logged; the pinhole; the time series; the final blueprint, what its views show
and that every entity it names exists. It also runs ``rerun rrd verify`` (``python -m rerun rrd verify``).
:func:`screenshot` renders the last frame with the headless viewer.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vo.errors import VOError

__all__ = ["ReviewReport", "Check", "review_recording", "run_rrd_verify", "RecordingReviewError", "screenshot",
           "resolve_run_paths", "ScreenshotUnavailable", "screenshot_unavailable", "vulkan_drivers"]

_GREEN_MIN_G = 150  # keypoint colour classes: inliers are logged green, outliers red


class RecordingReviewError(VOError):
    """The recording cannot be read at all (missing file, not an .rrd, no recording inside)."""


class ScreenshotUnavailable(VOError):
    """The headless Rerun viewer cannot render on this machine (no Vulkan driver, no render context)."""


_NO_RENDER_HINT = ("without a GPU the viewer needs a software Vulkan driver: Debian's mesa-vulkan-drivers "
                   "(lavapipe), `apt-get install mesa-vulkan-drivers`")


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


# ------------------------------------------------------------------------------ arrow helpers
def _list_parts(col):
    """(valid (R,), offsets (R+1,), child array) of an Arrow list column (one list per row)."""
    valid = np.asarray(col.is_valid().to_numpy(zero_copy_only=False), dtype=bool)
    offsets = np.asarray(col.offsets.to_numpy(zero_copy_only=False), dtype=np.int64)
    return valid, offsets, col.values


def _fixed_floats(child, width: int) -> np.ndarray:
    """A fixed_size_list<float>[width] array as (n, width) float64."""
    return np.asarray(child.flatten().to_numpy(zero_copy_only=False), dtype=np.float64).reshape(-1, width)


def _time_seconds(col) -> np.ndarray:
    import pyarrow as pa

    arr = col.cast(pa.int64()) if not pa.types.is_integer(col.type) else col
    return np.asarray(arr.to_numpy(zero_copy_only=False), dtype=np.float64) * 1e-9


def _first_rows_fixed(col, width):
    """Per row: first instance as (width,) (NaN where the row has none) -> (R, width)."""
    valid, off, child = _list_parts(col)
    vals = _fixed_floats(child, width)
    out = np.full((len(valid), width), np.nan)
    has = valid & (off[1:] > off[:-1])
    out[has] = vals[off[:-1][has]]
    return out, has


# ------------------------------------------------------------------------------ blueprint
def _filter_includes(rules: list[str], origin: str, path: str) -> bool:
    """Whether a view's entity-path filter (``+ a/**``, ``- a/b``, ``$origin/**``) includes ``path``."""
    inc = exc = False
    for rule in rules:
        r = rule.strip()
        sign = "+"
        if r[:1] in "+-":
            sign, r = r[0], r[1:].strip()
        r = r.replace("$origin", origin).strip("/")
        if r.endswith("**"):
            pre = r[:-2].rstrip("/")
            hit = pre == "" or path == pre or path.startswith(pre + "/")
        else:
            hit = path == r
        if hit:
            inc, exc = (True, exc) if sign == "+" else (inc, True)
    return inc and not exc


def _read_blueprint(reader, store) -> list[dict]:
    """The views of one blueprint store: [{kind, name, origin, contents}]."""
    views: dict[str, dict] = {}
    for chunk in reader.stream(store=store):
        ent = chunk.entity_path.strip("/")
        if not ent.startswith("view/"):
            continue
        d = chunk.to_record_batch().to_pydict()
        vid = ent.split("/")[1]
        v = views.setdefault(vid, {"kind": None, "name": None, "origin": "", "contents": [], "overrides": {}})
        if "/ViewContents/overrides/" in ent:  # per-entity overrides: .../overrides/<entity path>/visualizers
            target = ent.split("/ViewContents/overrides/", 1)[1].rsplit("/visualizers", 1)[0]
            vis = [x for x in d.get("EntityBehavior:visible", []) if x]
            v["overrides"][target] = {"visible": bool(vis[-1][0])} if vis else {}
            continue

        def last(key):
            vals = [x for x in d.get(key, []) if x]
            return vals[-1] if vals else None

        if last("ViewBlueprint:class_identifier"):
            v["kind"] = last("ViewBlueprint:class_identifier")[0]
        if last("ViewBlueprint:display_name"):
            v["name"] = last("ViewBlueprint:display_name")[0]
        if last("ViewBlueprint:space_origin"):
            v["origin"] = last("ViewBlueprint:space_origin")[0].strip("/")
        if last("ViewContents:query"):
            v["contents"] = list(last("ViewContents:query"))
    return [v for v in views.values() if v["kind"]]


def _latest_blueprint(reader, blueprints):
    """The blueprint store written last (by its rows' log_time): the final layout the logger sends at close
    (``RrdReader.blueprints()`` is not in file order)."""
    def last_time(bp):
        t = 0
        for chunk in reader.stream(store=bp):
            rb = chunk.to_record_batch()
            if "log_time" in rb.schema.names:
                vals = [v for v in rb.column("log_time").cast("int64").to_pylist() if v is not None]
                t = max([t] + vals)
        return t
    return max(blueprints, key=last_time) if len(blueprints) > 1 else blueprints[0]


def _views_showing(views: list[dict], path: str, kinds) -> list[str]:
    return [v["name"] or v["kind"] for v in views
            if v["kind"] in kinds and _filter_includes(v["contents"], v["origin"], path)]


# ------------------------------------------------------------------------------ rrd verify
def run_rrd_verify(path, *, check_footers: bool = True, timeout: float = 300.0) -> tuple[bool | None, str]:
    """Run ``rerun rrd verify`` (via ``python -m rerun``) on ``path``: (ok, output).

    ok is None when the Rerun CLI cannot be run at all (the output says why).
    """
    cmd = [sys.executable, "-m", "rerun", "rrd", "verify",
           f"--check-footers={'true' if check_footers else 'false'}", str(path)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return None, f"could not run {' '.join(cmd[1:4])} ({exc})"
    out = (proc.stdout + proc.stderr).strip()
    # drop the CLI's first-run analytics banner, keep the verdict lines
    keep = [ln for ln in out.splitlines()
            if any(k in ln.lower() for k in ("verif", "error", "footer", "fail", "manifest"))]
    return proc.returncode == 0, "; ".join(keep) if keep else out[-500:]


# ------------------------------------------------------------------------------ review
class _Collected:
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


def _collect(reader) -> _Collected:
    from vo.viz import ENTITY as E, block_index

    col = _Collected()
    for chunk in reader.stream():
        ent = chunk.entity_path.lstrip("/")
        rb = chunk.to_record_batch()
        names = [n for n in rb.schema.names if not n.startswith("rerun.controls")
                 and n not in ("frame", "log_time", "time")]
        col.entities.setdefault(ent, set()).update(names)
        frames = None
        if "frame" in rb.schema.names:
            frames = np.asarray(rb.column("frame").to_numpy(zero_copy_only=False), dtype=np.int64)

        def c(name):
            return rb.column(name) if name in rb.schema.names else None

        if ent == E["camera"] and frames is not None and c("Transform3D:translation") is not None:
            t, has_t = _first_rows_fixed(c("Transform3D:translation"), 3)
            if c("Transform3D:mat3x3") is not None:
                m, has_m = _first_rows_fixed(c("Transform3D:mat3x3"), 9)
            else:
                m, has_m = np.full((len(t), 9), np.nan), np.zeros(len(t), bool)
            rows = has_t | has_m
            col.pose_frames.append(frames[rows])
            col.pose_t.append(t[rows])
            # Rerun stores 3x3 matrices column-major
            col.pose_R.append(m[rows].reshape(-1, 3, 3).transpose(0, 2, 1))
            tm = c("time")
            col.pose_time.append(_time_seconds(tm)[rows] if tm is not None else np.full(rows.sum(), np.nan))
        if ent == E["camera"] and c("Pinhole:image_from_camera") is not None:
            k, has_k = _first_rows_fixed(c("Pinhole:image_from_camera"), 9)
            res = (_first_rows_fixed(c("Pinhole:resolution"), 2)[0] if c("Pinhole:resolution") is not None
                   else np.full((len(k), 2), np.nan))
            for r in np.flatnonzero(has_k):
                col.pinholes.append((k[r].reshape(3, 3).T, res[r]))
        if ent == E["world"] and c("ViewCoordinates:xyz") is not None:
            col.view_coordinates = True
        if ent == E["image"] and frames is not None and c("EncodedImage:blob") is not None:
            blobs = c("EncodedImage:blob")
            media = c("EncodedImage:media_type")
            media_list = media.to_pylist() if media is not None else [None] * len(frames)
            valid, off, child = _list_parts(blobs)  # child: list<uint8> per instance
            b_valid, b_off, b_bytes = _list_parts(child)
            raw = np.asarray(b_bytes.to_numpy(zero_copy_only=False), dtype=np.uint8)
            for r, f in enumerate(frames):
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
                        col.image_samples = {k: v for k, v in col.image_samples.items() if k in keep}
        if ent == E["keypoints"] and frames is not None and c("Points2D:positions") is not None:
            valid, off, _ = _list_parts(c("Points2D:positions"))
            cols = c("Points2D:colors")
            cls = c("Points2D:class_ids")
            if cls is not None:  # class ids of the annotation context: 1 inlier, 2 outlier
                col.kp_classes = True
                cv, coff, cchild = _list_parts(cls)
                ids = np.asarray(cchild.to_numpy(zero_copy_only=False), dtype=np.int64)
                cg = np.concatenate([[0], np.cumsum(ids == 1)])
                cr = np.concatenate([[0], np.cumsum(ids == 2)])
                cols = cls
            elif cols is not None:
                cv, coff, cchild = _list_parts(cols)
                rgba = np.asarray(cchild.to_numpy(zero_copy_only=False), dtype=np.uint64)
                g = ((rgba >> 16) & 0xFF).astype(np.int64)
                r_ = ((rgba >> 24) & 0xFF).astype(np.int64)
                green = (g >= _GREEN_MIN_G) & (r_ < 100)
                red = (r_ >= _GREEN_MIN_G) & (g < 100)
                cg = np.concatenate([[0], np.cumsum(green)])
                cr = np.concatenate([[0], np.cumsum(red)])
            for r, f in enumerate(frames):
                if not valid[r]:
                    continue
                n = int(off[r + 1] - off[r])
                ni = no = 0
                if cols is not None and cv[r]:
                    ni = int(cg[coff[r + 1]] - cg[coff[r]])
                    no = int(cr[coff[r + 1]] - cr[coff[r]])
                col.kp_frames[int(f)] = (n, ni, no)
        if ent == E["points"] and frames is not None and c("Points3D:positions") is not None:
            valid, off, _ = _list_parts(c("Points3D:positions"))
            for r, f in enumerate(frames):
                if valid[r]:
                    col.point_frames[int(f)] = int(off[r + 1] - off[r])
        if ent == E["image"] and c("AnnotationContext:context") is not None:
            for row in c("AnnotationContext:context").to_pylist():  # rows -> instances -> class entries
                for ctx in row or []:
                    for item in ctx or []:
                        info = (item.get("class_description") or {}).get("info") or {}
                        if "id" in info:
                            col.annotations.setdefault(ent, {})[int(info["id"])] = info.get("label")
        if ent == E["flow"] and frames is not None and c("Arrows2D:vectors") is not None:
            valid, off, _ = _list_parts(c("Arrows2D:vectors"))
            for r, f in enumerate(frames):
                if valid[r]:
                    col.flow_frames[int(f)] = int(off[r + 1] - off[r])
        if (ent.startswith(E["keyframes"] + "/") and frames is not None and c("Transform3D:translation") is not None
                and c("Pinhole:image_from_camera") is not None):
            col.keyframe_frames.setdefault(ent, set()).update(int(f) for f in frames)
        if ent == E["legend"] and c("TextDocument:text") is not None:
            texts = [t for t in c("TextDocument:text").to_pylist() if t]
            if texts:
                col.legend = texts[-1][0]
        if ent == E["gt_aligned"] and frames is not None and c("Transform3D:mat3x3") is not None:
            t, has_t = _first_rows_fixed(c("Transform3D:translation"), 3)
            m, has_m = _first_rows_fixed(c("Transform3D:mat3x3"), 9)
            for r in np.flatnonzero(has_t & has_m):  # the latest frame wins; a later row at the same frame too
                if col.gt_transform is None or frames[r] >= col.gt_transform[0]:
                    col.gt_transform = (int(frames[r]), m[r].reshape(3, 3).T, t[r])  # stored column-major
        if c("LineStrips3D:strips") is not None:
            strips_col = c("LineStrips3D:strips")
            valid, off, child = _list_parts(strips_col)  # child: list<fixed3> per strip
            s_valid, s_off, s_pts = _list_parts(child)
            pts = _fixed_floats(s_pts, 3)
            rows = [r for r in range(len(valid)) if valid[r]]
            if ent == E["gt_raw"]:
                if rows:
                    r = rows[-1]
                    col.gt_strips = [pts[s_off[s]:s_off[s + 1]] for s in range(off[r], off[r + 1])]
            elif block_index(ent, E["gt_aligned"]) is not None and frames is not None:
                for r in rows:  # the last vertex of the strip logged at frame f is frame f's ground truth
                    if off[r + 1] > off[r] and s_off[off[r] + 1] > s_off[off[r]]:
                        col.gt_vertex[int(frames[r])] = pts[s_off[off[r] + 1] - 1]
            elif block_index(ent, E["estimate"]) is not None or block_index(ent, E["live"]) is not None:
                blocks = col.est_blocks if block_index(ent, E["estimate"]) is not None else col.live_blocks
                for r in rows:
                    f = int(frames[r]) if frames is not None else -1
                    prev = blocks.get(ent)
                    if prev is None or f >= prev[0]:
                        strip = (pts[s_off[off[r]]:s_off[off[r] + 1]] if off[r + 1] > off[r]
                                 else np.zeros((0, 3)))
                        blocks[ent] = (f, strip)
        if ent.startswith(E["stats"] + "/") and frames is not None and c("Scalars:scalars") is not None:
            valid, off, child = _list_parts(c("Scalars:scalars"))
            vals = np.asarray(child.to_numpy(zero_copy_only=False), dtype=np.float64)
            d = col.stats.setdefault(ent[len(E["stats"]) + 1:], {})
            for r, f in enumerate(frames):
                if valid[r] and off[r + 1] > off[r]:
                    d[int(f)] = float(vals[off[r]])
        if ent == E["status"] and frames is not None and c("TextLog:text") is not None:
            texts = c("TextLog:text").to_pylist()
            levels = c("TextLog:level").to_pylist() if c("TextLog:level") is not None else [None] * len(texts)
            for f, t, lv in zip(frames, texts, levels):
                if t:
                    col.status[int(f)] = ((lv or [""])[0] or "", t[0])
        if ent.startswith("__properties/"):
            props = col.props if ent == "__properties/vo" else col.props_other.setdefault(ent.split("/", 1)[1], {})
            for n in rb.schema.names:
                if n.startswith("rerun.") or n in ("frame", "log_time", "time"):
                    continue
                v = rb.column(n).to_pylist()[-1]
                props[n.split(":")[-1]] = v[0] if isinstance(v, list) and len(v) == 1 else v
    return col


def _frames_text(frames) -> str:
    frames = list(frames)
    if len(frames) <= 6:
        return ", ".join(str(f) for f in frames)
    return ", ".join(str(f) for f in frames[:5]) + f", ... ({len(frames)} in all)"


def _path_vertices(blocks: dict) -> np.ndarray:
    """The polyline of ``{entity: (frame, strip)}`` blocks in order (each block repeats the last point of
    the one before)."""
    parts = [strip if j == 0 else strip[1:] for j, (_, (_, strip)) in enumerate(sorted(blocks.items()))]
    return np.concatenate(parts) if parts else np.zeros((0, 3))


def _aligned_gt_check(rep: ReviewReport, col: _Collected, pf, pt, want_gt, metrics_path) -> Check:
    """The ground truth as drawn (its block vertices through the ground_truth_aligned transform at the last
    frame) against the camera centres: ``s`` x RMSE must equal the ATE of the recording's ``alignment``
    property and, where the alignment modes agree, of ``metrics_path`` (metrics.json). Rerun stores float32,
    so the tolerance is 1e-6 relative or the float32 rounding of the coordinates, whichever is larger."""
    import json

    from vo.viz import ENTITY as E

    name = "aligned ground truth"
    if not want_gt:
        return Check(name, None if not col.gt_vertex else False,
                     "run without ground truth" if not col.gt_vertex else "present although the run had none")
    if col.gt_transform is None or not col.gt_vertex:
        return Check(name, False, f"no Transform3D on {E['gt_aligned']} or no ground-truth blocks under it")
    f_t, M, tr = col.gt_transform
    pos = {int(f): p for f, p in zip(pf, pt)}
    both = sorted(f for f in col.gt_vertex if f in pos)
    if not both:
        return Check(name, False, "no frame has both a camera pose and a drawn ground-truth position")
    P_e = np.array([pos[f] for f in both])
    P_g = np.array([col.gt_vertex[f] for f in both]) @ M.T + tr
    det = float(np.linalg.det(M))
    s = 1.0 / np.cbrt(det) if det > 0 else float("nan")
    rmse_units = float(np.sqrt(np.mean(np.sum((P_e - P_g) ** 2, axis=1))))
    ate = s * rmse_units
    al = col.props_other.get("alignment", {})
    rep.aligned_gt_ate_m, rep.aligned_gt_scale, rep.aligned_gt_mode = ate, s, al.get("mode")
    # |RMSE(a) - RMSE(b)| <= max |a - b|: float32 positions and transform, a few roundings each
    extent = max(1.0, float(np.abs(P_e).max()), float(np.abs(P_g).max()))
    tol_abs = s * 16 * float(np.finfo(np.float32).eps) * extent

    def agrees(ref):
        return abs(ate - ref) <= max(1e-6 * abs(ref), tol_abs)

    last = int(pf[-1]) if len(pf) else None
    ok = f_t == last
    detail = (f"{len(both)} frames, alignment {al.get('mode', '?')} at frame {f_t}"
              + ("" if ok else f" (the last frame is {last})")
              + f", scale {s:.6g}; s x RMSE(estimate, drawn ground truth) = {ate:.6g} m")
    ref = al.get("ate_rmse_m")
    if ref is None and not rep.footer:  # an interrupted run: only the fits of the flushed frames
        detail += "; no final alignment (the recording was not closed)"
        return Check(name, None if ok else False, detail)
    if ref is None:
        ok = False
        detail += "; no 'alignment' recording property"
    else:
        ok = ok and agrees(float(ref)) and int(al.get("frames", -1)) == len(both)
        detail += f"; recording's alignment {float(ref):.6g} m over {al.get('frames')} frames"
    if metrics_path is not None and Path(metrics_path).is_file():
        try:
            ev = json.loads(Path(metrics_path).read_text()).get("evaluation") or {}
        except (OSError, ValueError):
            ev = {}
        m_ate = (ev.get("ate") or {}).get("rmse")
        m_mode = (ev.get("alignment") or {}).get("mode")
        if m_ate is None:
            detail += f"; {metrics_path} has no ATE"
        elif m_mode == al.get("mode"):
            rel = abs(ate - m_ate) / m_ate if m_ate else float("nan")
            ok = ok and agrees(float(m_ate))
            detail += f"; metrics.json ATE ({m_mode}) {m_ate:.6g} m, relative difference {rel:.2g}"
        else:
            detail += f"; metrics.json's ATE is {m_mode}-aligned ({m_ate:.6g} m): not compared"
    return Check(name, bool(ok), detail)


def review_recording(rrd_path, trajectory_tum_path=None, *, expect_ground_truth: bool | None = None,
                     allow_missing_footer: bool = False, verify: bool = True,
                     pose_tol: float = 1e-6, metrics_path=None) -> ReviewReport:
    """Open ``rrd_path`` headlessly and check what a reviewer would see; see the module docstring.

    ``trajectory_tum_path``: the run's TUM file (camera-to-world, one line per frame) to compare the
    camera poses with. ``expect_ground_truth``: require (True) or forbid (False) the ground-truth
    trajectory; by default it is required when the recording says the run had ground truth.
    ``allow_missing_footer``: accept a recording whose writer never closed (an interrupted run).
    ``metrics_path``: the run's metrics.json, whose ATE the aligned ground truth must reproduce.
    Raises :class:`RecordingReviewError` when the file cannot be read as a recording at all;
    every other problem is a failed :class:`Check` in the report (``report.ok`` is False).
    """
    from rerun.chunk import RrdReader

    from vo.viz import ENTITY as E, STAT_PANELS, blueprint_entities, classify_stat

    path = Path(rrd_path)
    if not path.is_file():
        raise RecordingReviewError(f"{path}: recording file does not exist")
    rep = ReviewReport(path=str(path))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            reader = RrdReader(path)
            recordings = reader.recordings()
            blueprints = reader.blueprints()
        except Exception as exc:  # rerun raises its own (Rust-side) error types
            raise RecordingReviewError(f"{path}: not a readable Rerun recording ({exc})") from None
    rep.footer = not any(k in str(w.message).lower() for w in caught for k in ("footer", "manifest"))
    if not recordings:
        raise RecordingReviewError(f"{path}: contains no recording (only {len(blueprints)} blueprints)")
    checks = rep.checks
    apps = sorted({r.application_id for r in recordings})
    checks.append(Check("recording", len(recordings) == 1 and apps == ["vo"],
                        f"{len(recordings)} recording store(s), application id {', '.join(apps)}"))
    checks.append(Check("footer", True if rep.footer else (None if allow_missing_footer else False),
                        "RRD footer present (writer closed cleanly)" if rep.footer else
                        "no RRD footer: the writer was not closed (interrupted run)"))
    views = []
    if blueprints:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                views = _read_blueprint(reader, _latest_blueprint(reader, blueprints))
        except Exception as exc:
            checks.append(Check("blueprint", False, f"blueprint cannot be read ({exc})"))
    kinds = sorted(v["kind"] for v in views)
    if not blueprints:
        checks.append(Check("blueprint", False, "no blueprint in the file: the viewer would guess a layout"))
    elif views:
        # the blueprint sent when the file opened, and the final one (y ranges from the data) at close
        checks.append(Check("blueprint", len(blueprints) in (1, 2) and {"3D", "2D", "TimeSeries"} <= set(kinds),
                            f"{len(blueprints)} blueprint(s); views: " + ", ".join(
                                f"{v['kind']} '{v['name']}'" for v in views)))

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            col = _collect(reader)
    except Exception as exc:
        raise RecordingReviewError(f"{path}: reading the recording failed ({exc})") from None
    rep.entities = {k: sorted(v) for k, v in sorted(col.entities.items())}
    rep.sequence = col.props.get("sequence")
    gt_flag = col.props.get("has_ground_truth")
    rep.has_ground_truth = None if gt_flag is None else bool(gt_flag)

    # ---- camera poses: exactly one per frame, consecutive frames
    if col.pose_frames:
        pf = np.concatenate(col.pose_frames)
        pt = np.concatenate(col.pose_t)
        pR = np.concatenate(col.pose_R)
        ptime = np.concatenate(col.pose_time)
    else:
        pf, pt, pR, ptime = (np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros(0))
    order = np.argsort(pf, kind="stable")
    pf, pt, pR, ptime = pf[order], pt[order], pR[order], ptime[order]
    uniq, counts = np.unique(pf, return_counts=True)
    frames = [int(f) for f in uniq]
    rep.frames = len(frames)
    if frames:
        rep.first_frame, rep.last_frame = frames[0], frames[-1]
    dup = uniq[counts > 1]
    gaps = (sorted(set(range(frames[0], frames[-1] + 1)) - set(frames)) if frames else [])
    finite = np.all(np.isfinite(pt), axis=1) & np.all(np.isfinite(pR.reshape(-1, 9)), axis=1)
    ok = bool(frames) and dup.size == 0 and not gaps and bool(finite.all())
    detail = f"{len(frames)} frames with a Transform3D on {E['camera']}"
    if dup.size:
        detail += f"; frames with more than one pose: {_frames_text(dup)}"
    if gaps:
        detail += f"; frames without a pose: {_frames_text(gaps)}"
    if not finite.all():
        detail += f"; {int((~finite).sum())} poses with missing translation or rotation"
    checks.append(Check("camera poses", ok, detail))

    # ---- against the written TUM trajectory
    if trajectory_tum_path is not None:
        from vo.trajectory import read_tum

        traj = read_tum(trajectory_tum_path)
        n = len(traj)
        prefix_note = ""
        if not rep.footer and allow_missing_footer and 0 < len(pf) < n and not dup.size:
            # a killed run: the recording holds the frames flushed before the kill, the TUM file
            # (flushed per line) may hold a few more; compare the frames both have
            prefix_note = f" (interrupted: first {len(pf)} of {n} TUM poses compared)"
            traj = traj.subset(slice(0, len(pf)))
            n = len(traj)
        if n != len(pf) or dup.size:
            checks.append(Check("poses match trajectory", False,
                                f"{trajectory_tum_path} has {n} poses, the recording {len(pf)} camera poses"))
        else:
            t_ref = traj.positions
            scale = np.maximum(1.0, np.linalg.norm(t_ref, axis=1))
            et = np.linalg.norm(pt - t_ref, axis=1)
            er = np.abs(pR - traj.rotations).reshape(n, -1).max(axis=1)
            rep.pose_max_translation_error = float(np.nanmax(et)) if n else 0.0
            rep.pose_max_rotation_error = float(np.nanmax(er)) if n else 0.0
            bad_t = ~(et <= pose_tol * scale)
            bad_r = ~(er <= pose_tol)
            bad = np.flatnonzero(bad_t | bad_r)
            d = (f"{n} poses{prefix_note}; max |dt| {rep.pose_max_translation_error:.3g} "
                 f"(tol {pose_tol:g} x max(1,|t|)), max |dR| {rep.pose_max_rotation_error:.3g} (tol {pose_tol:g})")
            if bad.size:
                d += f"; differ at frames {_frames_text(pf[bad])}"
            checks.append(Check("poses match trajectory", bad.size == 0, d))
            if np.all(np.isfinite(ptime)):
                te = np.abs(ptime - traj.timestamps)
                tol_t = 1e-6 + 1e-15 * np.abs(traj.timestamps)
                rep.time_max_error_s = float(te.max()) if n else 0.0
                badt = np.flatnonzero(te > np.maximum(tol_t, 2e-6))
                checks.append(Check("timestamps match trajectory", badt.size == 0,
                                    f"max |dt| {rep.time_max_error_s:.3g} s on the 'time' timeline"
                                    + (f"; differ at frames {_frames_text(pf[badt])}" if badt.size else "")))
            else:
                checks.append(Check("timestamps match trajectory", False, "camera poses lack the 'time' timeline"))

    # ---- estimated trajectory polyline through the camera centres
    if col.est_blocks:
        blocks = sorted(col.est_blocks.items())
        verts = _path_vertices(col.est_blocks)
        if frames and len(np.unique(pf)) == len(pf):
            m = len(pf)
            if len(verts) != m:
                checks.append(Check("estimated trajectory", False,
                                    f"{len(blocks)} strip block(s) with {len(verts)} vertices for {m} camera poses"))
            else:
                e = np.linalg.norm(verts - pt, axis=1)
                rep.trajectory_max_error = float(e.max())
                okv = bool(np.all(e <= pose_tol * np.maximum(1.0, np.linalg.norm(pt, axis=1))))
                checks.append(Check("estimated trajectory", okv,
                                    f"{len(blocks)} LineStrips3D block(s) under {E['estimate']}, "
                                    f"{len(verts)} vertices, max distance to the camera centres "
                                    f"{rep.trajectory_max_error:.3g}"))
        else:
            checks.append(Check("estimated trajectory", len(verts) > 1, f"{len(verts)} vertices"))
    else:
        checks.append(Check("estimated trajectory", False if len(frames) > 1 else None,
                            f"no LineStrips3D under {E['estimate']}"))

    # ---- the window backend's live path: one vertex per frame, beside the final one
    if col.live_blocks or col.keyframe_frames:
        live = _path_vertices(col.live_blocks)
        checks.append(Check("live path", len(live) == len(frames),
                            f"{len(live)} vertices under {E['live']} for {len(frames)} frames" if col.live_blocks
                            else f"a window run without {E['live']}"))
    else:
        checks.append(Check("live path", None, "no live path (frame-to-frame backend)"))

    # ---- ground truth trajectory (raw, unaligned)
    want_gt = expect_ground_truth if expect_ground_truth is not None else rep.has_ground_truth
    n_gt = sum(len(s) for s in col.gt_strips) if col.gt_strips else 0
    gt_finite = bool(col.gt_strips) and all(np.all(np.isfinite(s)) for s in col.gt_strips)
    if want_gt:
        checks.append(Check("ground-truth trajectory", n_gt >= 2 and gt_finite,
                            f"{len(col.gt_strips or [])} strip(s), {n_gt} points on {E['gt_raw']}"
                            if col.gt_strips else f"missing: no LineStrips3D on {E['gt_raw']}"))
    elif want_gt is False and col.gt_strips:
        checks.append(Check("ground-truth trajectory", False, "present although the run had no ground truth"))
    else:
        checks.append(Check("ground-truth trajectory", None,
                            "run without ground truth" if col.gt_strips is None else f"{n_gt} points"))

    # ---- ground truth in the estimate's frame: the drawn GT reproduces the run's ATE
    checks.append(_aligned_gt_check(rep, col, pf, pt, want_gt, metrics_path))

    # ---- images
    missing_img = [f for f in frames if f not in col.image_frames]
    detail = f"{len(col.image_frames)} JPEG images on {E['image']}"
    okimg = bool(frames) and not missing_img and not col.image_bad
    if missing_img:
        detail += f"; frames without an image: {_frames_text(missing_img)}"
    if col.image_bad:
        detail += f"; not JPEG (media type or bytes): frames {_frames_text(col.image_bad)}"
    size = (col.props.get("image_width"), col.props.get("image_height"))
    colour = col.props_other.get("image", {}).get("colour")
    if col.image_samples:
        import cv2

        for f, data in sorted(col.image_samples.items()):
            img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
            if img is None:
                okimg = False
                detail += f"; frame {f}: JPEG does not decode"
                continue
            rep.image_channels[int(f)] = 1 if img.ndim == 2 else int(img.shape[2])
            if None not in size and (img.shape[1], img.shape[0]) != tuple(size):
                okimg = False
                detail += f"; frame {f}: decoded {img.shape[1]}x{img.shape[0]}, expected {size[0]}x{size[1]}"
            if colour and rep.image_channels[int(f)] != 3:
                okimg = False
                detail += f"; frame {f}: gray although the input is colour"
        if okimg:
            ch = sorted(set(rep.image_channels.values()))
            detail += (f"; decoded frames {', '.join(map(str, sorted(col.image_samples)))} OK, "
                       f"{'/'.join(map(str, ch))} channel(s)"
                       + ("" if colour is None else f" ({'colour' if colour else 'gray'} input)"))
    checks.append(Check("images", okimg, detail))

    # ---- keypoints
    missing_kp = [f for f in frames if f not in col.kp_frames]
    if col.kp_frames:
        n_all = np.array([v[0] for v in col.kp_frames.values()])
        n_in = np.array([v[1] for v in col.kp_frames.values()])
        n_out = np.array([v[2] for v in col.kp_frames.values()])
        how = "class" if col.kp_classes else "green/red"
        detail = (f"{len(col.kp_frames)} frames of Points2D on {E['keypoints']}, median "
                  f"{int(np.median(n_all))} keypoints ({int(np.median(n_in))} inliers, "
                  f"{int(np.median(n_out))} outliers by {how})")
    else:
        detail = f"no Points2D on {E['keypoints']}"
    if missing_kp:
        detail += f"; frames without keypoints: {_frames_text(missing_kp)}"
    checks.append(Check("keypoints", bool(frames) and not missing_kp, detail))
    labels = col.annotations.get(E["image"], {})
    ok_ann = labels.get(1) == "inlier" and labels.get(2) == "outlier"
    checks.append(Check("keypoint labels", ok_ann if col.kp_classes or labels else None,
                        f"AnnotationContext on {E['image']}: " + ", ".join(f"{k} {v!r}" for k, v in sorted(labels.items()))
                        if labels else f"no AnnotationContext on {E['image']}"))
    n_flow = len(col.flow_frames)
    checks.append(Check("inlier flow", True if n_flow else None,
                        f"Arrows2D on {E['flow']} in {n_flow} frames, median "
                        f"{int(np.median(list(col.flow_frames.values())))} arrows" if n_flow
                        else f"no Arrows2D on {E['flow']} (the front end gave no match origins)"))
    n_kf = len(col.keyframe_frames)
    checks.append(Check("window keyframes", True if n_kf else None,
                        f"{n_kf} keyframe slot(s) under {E['keyframes']} (Transform3D + Pinhole), logged at "
                        f"{len(set().union(*col.keyframe_frames.values()))} frames" if n_kf
                        else "no keyframe frustums (frame-to-frame backend, or no window)"))

    # ---- pinhole
    if col.pinholes:
        K_rec, res = col.pinholes[-1]
        Kp = col.props.get("K")
        okp = bool(np.all(np.isfinite(K_rec)) and K_rec[0, 0] > 0 and K_rec[1, 1] > 0)
        detail = f"fx {K_rec[0, 0]:.2f} fy {K_rec[1, 1]:.2f} cx {K_rec[0, 2]:.2f} cy {K_rec[1, 2]:.2f}, resolution {res.tolist()}"
        if Kp is not None and len(Kp) == 9:
            Kp = np.asarray(Kp, dtype=np.float64).reshape(3, 3)
            if not np.allclose(K_rec, Kp, rtol=1e-6, atol=1e-4):
                okp = False
                detail += "; differs from the run's K"
        if None not in size and not np.allclose(res, size):
            okp = False
            detail += f"; expected resolution {list(size)}"
        checks.append(Check("pinhole", okp, detail))
    else:
        checks.append(Check("pinhole", False, f"no Pinhole on {E['camera']}"))

    # ---- time series
    rep.stats = {k: len(v) for k, v in sorted(col.stats.items())}
    full = [k for k, v in col.stats.items() if frames and all(f in v for f in frames)]
    checks.append(Check("time series", bool(col.stats) and bool(full),
                        (f"{len(col.stats)} series under {E['stats']}/ ({', '.join(f'{k}: {n}' for k, n in rep.stats.items())}); "
                         f"{len(full)} cover every frame") if col.stats else f"no Scalars under {E['stats']}/"))
    # the RANSAC introspection a reviewer looks for: inlier count, inlier ratio, samples, and the
    # per-frame error when the run had ground truth (panel names from vo.viz.STAT_PANELS)
    have = {classify_stat(k) for k, v in col.stats.items() if any(math.isfinite(x) for x in v.values())}
    wanted = [p[0] for p in STAT_PANELS[:3]] + ([STAT_PANELS[3][0]] if rep.has_ground_truth else [])
    lacking = [t for t in wanted if t not in have]
    checks.append(Check("RANSAC time series", not lacking,
                        f"series for: {', '.join(t for t in wanted if t in have)}"
                        + (f"; none with finite values for: {', '.join(lacking)}" if lacking else "")))

    # ---- status log (informational)
    rep.degraded_frames = sum(1 for lv, _ in col.status.values() if lv.upper() != "INFO")
    checks.append(Check("status log", None if not col.status else True,
                        f"{len(col.status)} status lines, {rep.degraded_frames} degraded frames"
                        if col.status else f"no TextLog on {E['status']}"))
    checks.append(Check("world view coordinates", col.view_coordinates, f"ViewCoordinates on {E['world']}"
                        if col.view_coordinates else f"no ViewCoordinates on {E['world']}"))

    # ---- what the blueprint's views show
    if views:
        missing = []
        est0 = next(iter(sorted(col.est_blocks)), E["estimate"] + "/b0000")
        for path_, kinds_ in ([(E["camera"], ("3D",)), (est0, ("3D",)),
                               (E["points"], ("3D",)), (E["image"], ("2D", "3D")),
                               (E["keypoints"], ("2D",))]
                              + ([(E["gt_aligned"], ("3D",)), (E["gt_raw"], ("3D",))] if col.gt_strips else [])
                              + [(f"{E['stats']}/{k}", ("TimeSeries",)) for k in sorted(col.stats)]):
            if not _views_showing(views, path_, kinds_):
                missing.append(path_)
        panels = {k: _views_showing(views, f"{E['stats']}/{k}", ("TimeSeries",)) for k in sorted(col.stats)}
        checks.append(Check("blueprint shows the data", not missing,
                            ("every entity is in a view; stats panels: "
                             + "; ".join(f"{k} -> {', '.join(v)}" for k, v in panels.items()))
                            if not missing else f"not shown by any view: {', '.join(missing)}"))
        # every entity the blueprint names (the logger's declared paths) holds data
        named = set(blueprint_entities(bool(col.gt_strips)))
        named |= {v["origin"] for v in views if v["origin"]} | {p_ for v in views for p_ in v["overrides"]}
        absent = sorted(n for n in named if not any(e == n or e.startswith(n + "/") for e in col.entities))
        checks.append(Check("blueprint entities exist", not absent,
                            f"{len(named)} entity paths named, all present" if not absent
                            else f"named by the blueprint but not in the recording: {', '.join(absent)}"))
        if col.gt_strips:
            hidden = [v["name"] for v in views if v["kind"] == "3D"
                      and v["overrides"].get(E["gt_raw"], {}).get("visible") is False]
            checks.append(Check("raw ground truth hidden", bool(hidden),
                                f"{E['gt_raw']} hidden by default in: {', '.join(hidden)}" if hidden
                                else f"{E['gt_raw']} is visible by default in the 3D view"))

    # ---- rerun rrd verify
    if verify:
        ok_v, out = run_rrd_verify(path, check_footers=True)
        if ok_v is False and not rep.footer:
            # an interrupted recording lacks the footer; verify the data itself
            ok_v, out2 = run_rrd_verify(path, check_footers=False)
            out = f"{out} | without footer check: {out2}"
        rep.verify_ok, rep.verify_output = ok_v, out
        checks.append(Check("rrd verify", ok_v, "rerun rrd verify: " + (out or "no output")))
    return rep


# ------------------------------------------------------------------------------ run folders
def resolve_run_paths(target) -> tuple[Path, Path | None]:
    """(recording, trajectory_tum or None) for a run folder (``recording.rrd`` and ``trajectory_tum.txt``
    in it) or a ``.rrd`` path (the TUM file next to it, if any); RecordingReviewError naming what is missing."""
    p = Path(target)
    if not p.exists():
        raise RecordingReviewError(f"{p}: does not exist (expected a run folder or a .rrd recording)")
    if p.is_dir():
        rrd = p / "recording.rrd"
        if not rrd.is_file():
            raise RecordingReviewError(f"{p}: no recording.rrd in this run folder (was it run with --no-rerun?)")
    else:
        rrd = p
    tum = rrd.parent / "trajectory_tum.txt"
    return rrd, (tum if tum.is_file() else None)


# ------------------------------------------------------------------------------ headless screenshot
def vulkan_drivers() -> list[str]:
    """Vulkan driver manifests the loader would find (``VK_ICD_FILENAMES`` / ``VK_DRIVER_FILES``, else the
    standard ``icd.d`` folders)."""
    env = os.environ.get("VK_DRIVER_FILES") or os.environ.get("VK_ICD_FILENAMES")
    if env:
        return [f for f in env.split(os.pathsep) if Path(f).is_file()]
    dirs = ["/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d", "/usr/share/vulkan/icd.d",
            str(Path.home() / ".local/share/vulkan/icd.d")]
    return sorted(str(f) for d in dirs if Path(d).is_dir() for f in Path(d).glob("*.json"))


def screenshot_unavailable() -> str | None:
    """Why the headless viewer cannot render here (one line), or None when it may."""
    if not vulkan_drivers():
        return f"--screenshot: no Vulkan driver on this machine for the headless Rerun viewer; {_NO_RENDER_HINT}"
    return None


def _free_local_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sk:
        sk.bind(("127.0.0.1", 0))
        return sk.getsockname()[1]


def screenshot(rrd: Path, png: Path, size: str = "1280x800", timeout: float = 120.0) -> tuple[bool, str, list[str]]:
    """Render ``rrd`` with the headless Rerun viewer at its last frame into ``png``.

    Returns (ok, message, view_reports): the viewer's own warnings/errors per view (what failed
    to visualize), which a reviewer would see as error badges. Raises :class:`ScreenshotUnavailable` when
    the viewer cannot render here (no Vulkan driver, or it exits without a render context).
    """
    import tempfile
    import time

    why = screenshot_unavailable()
    if why is not None:
        raise ScreenshotUnavailable(why)
    env = dict(os.environ)
    lvp = Path("/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")
    if lvp.is_file() and "VK_ICD_FILENAMES" not in env and not Path("/dev/dri").exists():
        env["VK_ICD_FILENAMES"] = str(lvp)  # no GPU: Mesa's software Vulkan (lavapipe)
    env.setdefault("XDG_RUNTIME_DIR", "/tmp")
    png = Path(png).resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    port = _free_local_port()
    cmd = [sys.executable, "-m", "rerun", "--headless", "--bind", "127.0.0.1", "--port", str(port),
           "--hide-welcome-screen", "--window-size", size]
    log = tempfile.TemporaryFile(mode="w+")  # the viewer logs a lot: a pipe could fill and block it
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log, text=True, env=env)
    try:
        from rerun.experimental import ViewerClient

        deadline = time.monotonic() + timeout
        client = None
        while client is None:
            if proc.poll() is not None:
                log.seek(0)
                text = log.read()
                err = [ln.strip() for ln in text.splitlines() if "panicked" in ln or "rror" in ln]
                if "render context" in text or "adapter" in text.lower():
                    raise ScreenshotUnavailable(f"--screenshot: the headless Rerun viewer cannot render here "
                                                f"({'; '.join(err[:1]) or 'no render context'}); {_NO_RENDER_HINT}")
                return False, f"headless viewer exited ({proc.returncode}): {'; '.join(err[:3])}", []
            try:
                client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
                client.get_state()
            except Exception:
                client = None
                if time.monotonic() > deadline:
                    return False, "headless viewer did not start", []
                time.sleep(0.5)
        client.open(str(Path(rrd).resolve()))
        while client.get_state().loading and time.monotonic() < deadline:
            time.sleep(0.5)
        state = client.get_state()
        last = None
        for rec in state.recordings:
            for tl in rec.timelines:
                if tl.name == "frame" and tl.end is not None:
                    last = tl.end
        if last is not None:
            client.set_time("frame", sequence=int(last), play_state="paused")
        time.sleep(8.0)  # let the start-up notifications fade and the views settle
        client.save_screenshot(str(png))
        reports = [f"{v.name}: {r.severity}: {r.summary}" for v in client.get_state().views for r in v.reports]
        return png.is_file(), f"screenshot of frame {last} written to {png}", reports
    except ScreenshotUnavailable:
        raise
    except Exception as exc:
        return False, f"headless viewer failed ({exc})", []
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
        log.close()


def screenshot_lines(rrd, png, size: str = "1280x800") -> tuple[bool, list[str]]:
    """:func:`screenshot`, as (ok, lines to print): ok is False when the viewer failed or a view reports an
    error (a reviewer would see an error badge instead of the data)."""
    ok, msg, reports = screenshot(Path(rrd), Path(png), size)
    lines = [msg] + [f"viewer report: {r}" for r in reports]
    ok = ok and not any(": error: " in r for r in reports)
    lines.append(f"viewer: {'no view reports an error' if ok else 'FAILED'}")
    return ok, lines
