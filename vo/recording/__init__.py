"""The parts of a VO run's Rerun recording, composed by :class:`vo.viz.RecordingLogger`.

Entity paths come from :data:`vo.viz.ENTITY` only. One concept per module: argument checks (``args``),
the per-flush column buffer (``columns``), the camera track (``camera``), images (``images``),
keypoints, flow and points (``observations``), trajectory blocks (``paths``), ground truth and its
alignment (``ground_truth``, ``legend``), time series (``series``), the window's keyframes
(``keyframes``), the layout (``blueprint``), what is logged once (``statics``), colours (``style``),
all of them composed per frame (``scene``), and the file writer's lifecycle (``writer``).
"""
