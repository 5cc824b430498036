"""The camera image as JPEG (``world/camera/image``): the gray frame, or the input file in colour when
the input is colour (probed on the first file; a JPEG file is sent as it is). Encoding runs on one
worker thread (OpenCV releases the GIL) unless ``in_thread`` is False; :meth:`ImageEncoder.submit`
returns the bytes or a future of them."""
from __future__ import annotations

from pathlib import Path

import numpy as np

_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".pgm", ".webp")


def check_image(img) -> np.ndarray:
    """``img`` as an array: uint8, (H, W), (H, W, 1) or (H, W, 3) BGR; else ValueError."""
    img = np.asarray(img)
    if img.dtype != np.uint8:
        raise ValueError(f"image: expected uint8 (gray or BGR), got dtype {img.dtype}")
    if not (img.ndim == 2 or (img.ndim == 3 and img.shape[2] in (1, 3))):
        raise ValueError(f"image: expected shape (H, W) or (H, W, 3), got {img.shape}")
    return img


def is_colour(path: Path) -> bool:
    """Whether ``path`` is an 8-bit image file whose channels differ somewhere."""
    import cv2

    if path.suffix.lower() not in _IMAGE_SUFFIXES or not path.is_file():
        return False
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None or img.ndim != 3 or img.shape[2] < 3 or img.dtype != np.uint8:
        return False
    c = img[..., :3]
    return not (np.array_equal(c[..., 0], c[..., 1]) and np.array_equal(c[..., 1], c[..., 2]))


class ImageEncoder:
    """JPEG at ``quality`` (1..100) of frames of ``size`` (width, height) pixels."""

    def __init__(self, quality: int, size: tuple[int, int], in_thread: bool = True):
        self.quality, self.size, self._in_thread = quality, size, in_thread
        self._pool = None
        self.colour = None  # whether the input files are colour (probed on the first image_file)

    def encode(self, image: np.ndarray) -> bytes:
        import cv2

        img = check_image(image)
        ok, buf = cv2.imencode(".jpg", img, [int(cv2.IMWRITE_JPEG_QUALITY), self.quality])
        if not ok:
            raise ValueError("image: JPEG encoding failed")
        return buf.tobytes()

    def encode_file(self, path: Path, fallback) -> bytes:
        """The colour image of ``path`` as JPEG (a JPEG file as it is); ``fallback`` (the gray frame) when
        the file cannot be read or has another size."""
        import cv2

        try:
            if path.suffix.lower() in (".jpg", ".jpeg"):
                data = path.read_bytes()
                img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_REDUCED_COLOR_8)
                if img is not None:  # a cheap size check on the 1/8 decode
                    w, h = self.size
                    if (img.shape[1], img.shape[0]) == ((w + 7) // 8, (h + 7) // 8):
                        return data
            else:
                img = cv2.imread(str(path), cv2.IMREAD_COLOR)
                if img is not None and (img.shape[1], img.shape[0]) == self.size:
                    return self.encode(img)
        except OSError:
            pass
        if fallback is None:
            raise ValueError(f"image_file: {path} cannot be read")
        return self.encode(fallback)

    def submit(self, image, image_file=None):
        """The JPEG of the frame (bytes, or a future resolved at emit), or None without either input."""
        img = None if image is None else check_image(image)
        path = None
        if image_file is not None:
            path = Path(image_file)
            if self.colour is None:
                self.colour = is_colour(path)
            if not self.colour:
                path = None
        if path is None and img is None:
            return None
        if path is not None:
            job, args = self.encode_file, (path, None if img is None else img.copy())
        else:
            job, args = self.encode, (img.copy(),)  # copy: the caller may reuse its buffer
        if not self._in_thread:
            return job(*args)
        if self._pool is None:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vo-jpeg")
        return self._pool.submit(job, *args)

    def shutdown(self) -> None:
        """Wait for the jobs submitted."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
