"""Checks of what the camera shows: a JPEG per frame that decodes at the run's image size (3 channels for
colour input; the first and last frame decoded), class-labelled keypoints per frame, the annotation
context naming the classes, flow arrows and keyframe frustums where logged, and the pinhole (K and
resolution as the run's ``vo`` property says)."""
from __future__ import annotations

import numpy as np

from vo.review.context import Review, frames_text
from vo.review.report import Check
from vo.viz import ENTITY as E


def _decoded_samples(r: Review, size, colour) -> tuple[bool, str]:
    """(ok, detail) of decoding the first and last frame's JPEG (channels into ``rep.image_channels``)."""
    import cv2

    col, rep = r.col, r.rep
    ok, detail = True, ""
    for f, data in sorted(col.image_samples.items()):
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        if img is None:
            ok = False
            detail += f"; frame {f}: JPEG does not decode"
            continue
        rep.image_channels[int(f)] = 1 if img.ndim == 2 else int(img.shape[2])
        if None not in size and (img.shape[1], img.shape[0]) != tuple(size):
            ok = False
            detail += f"; frame {f}: decoded {img.shape[1]}x{img.shape[0]}, expected {size[0]}x{size[1]}"
        if colour and rep.image_channels[int(f)] != 3:
            ok = False
            detail += f"; frame {f}: gray although the input is colour"
    return ok, detail


def images(r: Review):
    col, frames = r.col, r.poses.frames
    missing = [f for f in frames if f not in col.image_frames]
    detail = f"{len(col.image_frames)} JPEG images on {E['image']}"
    ok = bool(frames) and not missing and not col.image_bad
    if missing:
        detail += f"; frames without an image: {frames_text(missing)}"
    if col.image_bad:
        detail += f"; not JPEG (media type or bytes): frames {frames_text(col.image_bad)}"
    size = (col.props.get("image_width"), col.props.get("image_height"))
    colour = col.props_other.get("image", {}).get("colour")
    if col.image_samples:
        ok_s, d = _decoded_samples(r, size, colour)
        ok, detail = ok and ok_s, detail + d
        if ok:
            ch = sorted(set(r.rep.image_channels.values()))
            detail += (f"; decoded frames {', '.join(map(str, sorted(col.image_samples)))} OK, "
                       f"{'/'.join(map(str, ch))} channel(s)"
                       + ("" if colour is None else f" ({'colour' if colour else 'gray'} input)"))
    yield Check("images", ok, detail)


def keypoints(r: Review):
    col, frames = r.col, r.poses.frames
    missing = [f for f in frames if f not in col.kp_frames]
    if col.kp_frames:
        n_all, n_in, n_out = (np.array([v[j] for v in col.kp_frames.values()]) for j in range(3))
        how = "class" if col.kp_classes else "green/red"
        detail = (f"{len(col.kp_frames)} frames of Points2D on {E['keypoints']}, median "
                  f"{int(np.median(n_all))} keypoints ({int(np.median(n_in))} inliers, "
                  f"{int(np.median(n_out))} outliers by {how})")
    else:
        detail = f"no Points2D on {E['keypoints']}"
    if missing:
        detail += f"; frames without keypoints: {frames_text(missing)}"
    yield Check("keypoints", bool(frames) and not missing, detail)
    labels = col.annotations.get(E["image"], {})
    ok_ann = labels.get(1) == "inlier" and labels.get(2) == "outlier"
    yield Check("keypoint labels", ok_ann if col.kp_classes or labels else None,
                f"AnnotationContext on {E['image']}: " + ", ".join(f"{k} {v!r}" for k, v in sorted(labels.items()))
                if labels else f"no AnnotationContext on {E['image']}")


def flow_and_keyframes(r: Review):
    col = r.col
    n_flow = len(col.flow_frames)
    yield Check("inlier flow", True if n_flow else None,
                f"Arrows2D on {E['flow']} in {n_flow} frames, median "
                f"{int(np.median(list(col.flow_frames.values())))} arrows" if n_flow
                else f"no Arrows2D on {E['flow']} (the front end gave no match origins)")
    n_kf = len(col.keyframe_frames)
    yield Check("window keyframes", True if n_kf else None,
                f"{n_kf} keyframe slot(s) under {E['keyframes']} (Transform3D + Pinhole), logged at "
                f"{len(set().union(*col.keyframe_frames.values()))} frames" if n_kf
                else "no keyframe frustums (frame-to-frame backend, or no window)")


def pinhole(r: Review):
    col = r.col
    if not col.pinholes:
        yield Check("pinhole", False, f"no Pinhole on {E['camera']}")
        return
    K_rec, res = col.pinholes[-1]
    Kp = col.props.get("K")
    size = (col.props.get("image_width"), col.props.get("image_height"))
    ok = bool(np.all(np.isfinite(K_rec)) and K_rec[0, 0] > 0 and K_rec[1, 1] > 0)
    detail = f"fx {K_rec[0, 0]:.2f} fy {K_rec[1, 1]:.2f} cx {K_rec[0, 2]:.2f} cy {K_rec[1, 2]:.2f}, resolution {res.tolist()}"
    if Kp is not None and len(Kp) == 9:
        Kp = np.asarray(Kp, dtype=np.float64).reshape(3, 3)
        if not np.allclose(K_rec, Kp, rtol=1e-6, atol=1e-4):
            ok = False
            detail += "; differs from the run's K"
    if None not in size and not np.allclose(res, size):
        ok = False
        detail += f"; expected resolution {list(size)}"
    yield Check("pinhole", ok, detail)
