"""Which layout a sequence has: synthetic / kitti / euroc / tum / folder, or a video file (or a DatasetError)."""
from __future__ import annotations

from pathlib import Path

from vo.errors import DatasetError
from vo.io.euroc import mav_root
from vo.io.folder import IMAGE_EXTENSIONS, list_images
from vo.io.kitti import image_dir
from vo.io.video import is_video_file

LAYOUTS = ("synthetic", "kitti", "euroc", "tum", "folder", "video")


def detect_layout(root) -> str:
    """The layout of ``root``; DatasetError naming the folder when it is missing, empty or unknown.

    Checked in this order: ``synthetic.json`` + ``image_0/`` (synthetic, read as KITTI);
    ``mav0/cam0/`` (EuRoC); ``rgb.txt`` (TUM RGB-D); ``image_0/`` or ``image_2/`` (KITTI);
    image files directly in the folder (plain folder). A file is a video (any file but an image: what
    ``cv2.VideoCapture`` cannot read is reported when it is opened).
    """
    root = Path(root)
    if not root.exists():
        raise DatasetError(f"{root}: sequence folder does not exist")
    if root.is_file():
        if root.suffix.lower() in IMAGE_EXTENSIONS:
            raise DatasetError(f"{root}: expected a sequence folder, got a file (one image: give the folder of "
                               f"images, or a video file)")
        return "video"
    if not root.is_dir():
        raise DatasetError(f"{root}: expected a sequence folder or a video file")
    try:
        entries = list(root.iterdir())
    except OSError as exc:
        raise DatasetError(f"{root}: cannot list the folder ({exc})") from None
    if not entries:
        raise DatasetError(f"{root}: sequence folder is empty")
    if (root / "synthetic.json").is_file() and image_dir(root) is not None:
        return "synthetic"
    if mav_root(root) is not None:
        return "euroc"
    if (root / "rgb.txt").is_file():
        return "tum"
    if image_dir(root) is not None:
        return "kitti"
    if list_images(root):
        return "folder"
    videos = sorted(p.name for p in entries if p.is_file() and is_video_file(p))
    hint = f"; it holds a video ({', '.join(videos[:3])}): give the video file itself" if videos else ""
    raise DatasetError(
        f"{root}: matches no known layout: expected image_0/ or image_2/ (KITTI), rgb.txt (TUM RGB-D), "
        f"mav0/cam0/ (EuRoC) or image files ({', '.join(IMAGE_EXTENSIONS)}) with a calibration file{hint}")
