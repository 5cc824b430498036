"""What a recording logs once, when the file opens: its name and ``vo`` property (sequence, ground truth
or not, image size in pixels, K row-major, alignment mode or "none"), ``world`` as RDF, and the styling
of entities that never changes (the keypoint classes, radii, colours, the estimate's start label)."""
from __future__ import annotations

from vo.recording import legend
from vo.recording.ground_truth import log_raw
from vo.recording.style import EST_COLOR, POINT_COLOR
from vo.viz import ENTITY, KEYPOINT_CLASSES


def send_properties(rr, rec, *, sequence: str, has_ground_truth: bool, image_size, K, alignment: str) -> None:
    w, h = image_size
    rec.send_recording_name(sequence)
    rec.send_property("vo", rr.AnyValues(
        sequence=sequence,
        has_ground_truth=has_ground_truth,
        image_width=w, image_height=h,
        K=K.ravel().tolist(),
        alignment=alignment if has_ground_truth else "none",
    ))


def log_styles(rr, rec, *, has_ground_truth: bool, alignment: str) -> None:
    """The static styling; without ground truth also the legend, which then never changes."""
    rec.log(ENTITY["world"], rr.ViewCoordinates.RDF, static=True)
    rec.log(ENTITY["image"], rr.AnnotationContext(
        [rr.AnnotationInfo(id=i, label=lab, color=c) for i, lab, c in KEYPOINT_CLASSES]), static=True)
    rec.log(ENTITY["keypoints"], rr.Points2D.from_fields(radii=[2.5]), static=True)
    rec.log(ENTITY["flow"], rr.Arrows2D.from_fields(radii=[0.75]), static=True)
    rec.log(ENTITY["points"], rr.Points3D.from_fields(colors=[POINT_COLOR], radii=[-1.5]), static=True)
    rec.log(ENTITY["estimate"] + "/start", rr.Points3D.from_fields(
        labels=["estimate"], colors=[EST_COLOR], radii=[-4.0], show_labels=True), static=True)
    if not has_ground_truth:
        rec.log(ENTITY["legend"], rr.TextDocument(legend.without_ground_truth(alignment),
                                                  media_type="text/markdown"), static=True)


def log_statics(rr, rec, *, sequence: str, image_size, K, alignment: str, gt_poses) -> None:
    """Everything static, in order: properties, styling, and with ``gt_poses`` (N, 4, 4) the raw ground truth."""
    has_gt = gt_poses is not None
    send_properties(rr, rec, sequence=sequence, has_ground_truth=has_gt, image_size=image_size, K=K,
                    alignment=alignment)
    log_styles(rr, rec, has_ground_truth=has_gt, alignment=alignment)
    if has_gt:
        log_raw(rr, rec, gt_poses)
