"""The model protocol the engine runs on.

A model object describes one *kind* of model (a line, a homography, ...); the
model *parameters* it estimates are plain float64 arrays of a fixed shape
(``param_shape``), so many candidates stack into one array of shape
``(M, *param_shape)`` and are scored together.

Data is one float64 array of shape (N, d), one row per datum (for point
correspondences the row is ``[x1, y1, x2, y2]`` or the 3-D equivalent).
Residuals are non-negative distances in the same units as the engine's
``threshold``.

Optional attributes: ``data_dim`` (the number of columns, checked by the engine),
``point_dim`` (coordinates per point of a row, e.g. 2 for [x1, y1, x2, y2]: the
significance test draws each point of its structureless background on its own,
see :mod:`ransac.significance`), ``valid_samples`` and a fused ``score``.
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Model(Protocol):
    #: number of data rows in a minimal sample
    sample_size: int
    #: shape of one parameter array, e.g. (3,) for a 2-D line, (3, 3) for a homography
    param_shape: tuple[int, ...]

    def minimal_fit(self, data: np.ndarray, samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fit candidates to a batch of minimal samples.

        ``samples`` is an int array (B, sample_size) of row indices into ``data``.
        Returns ``(models, owner)``: models (M, *param_shape) and owner (M,) int,
        the row of ``samples`` each candidate came from. A solver may return
        zero or several candidates per sample (degenerate samples give none).
        """
        ...

    def fit(self, data: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray | None:
        """Non-minimal (weighted) least-squares fit to all rows of ``data``.

        Returns one parameter array (*param_shape) or None when the rows are
        degenerate for this model.
        """
        ...

    def residuals(self, models: np.ndarray, data: np.ndarray) -> np.ndarray:
        """Distances (M, N) of every datum to every model in ``models`` (M, *param_shape)."""
        ...


def valid_samples(model: Model, data: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """Boolean (B,) mask of samples the model accepts (all True if it has no check).

    A model may define ``valid_samples(data, samples)`` to reject degenerate
    minimal samples (e.g. collinear points for a homography) before fitting.
    """
    check = getattr(model, "valid_samples", None)
    if check is None:
        return np.ones(len(samples), dtype=bool)
    return np.asarray(check(data, samples), dtype=bool)
