"""Every model's fused ``score`` hook agrees with scoring its residual matrix."""
from __future__ import annotations

import numpy as np
import pytest

from ransac.models.circle import CircleModel
from ransac.models.homography import HomographyModel
from ransac.models.line import LineModel
from ransac.models.plane import PlaneModel
from ransac.models.rigid import RigidModel
from ransac.scoring import cost_from_residuals


def cases():
    rng = np.random.default_rng(0)
    circles = np.column_stack([rng.normal(0, 1, (5, 2)), rng.uniform(1, 4, 5)])
    yield CircleModel(), rng.normal(0, 3, (2100, 2)), circles, 0.5
    planes = rng.normal(size=(5, 4))
    planes[:, :3] /= np.linalg.norm(planes[:, :3], axis=1)[:, None]
    yield PlaneModel(), rng.normal(0, 2, (2100, 3)), planes, 0.3
    T = np.tile(np.eye(4), (5, 1, 1))
    T[:, :3, :3] += rng.normal(0, 0.05, (5, 3, 3))
    T[:, :3, 3] = rng.normal(0, 0.1, (5, 3))
    src = rng.normal(0, 1, (2100, 3))
    yield RigidModel(), np.hstack([src, src + rng.normal(0, 0.2, src.shape)]), T, 0.25
    H = np.tile(np.eye(3), (5, 1, 1)) + rng.normal(0, 1e-3, (5, 3, 3))
    x1 = rng.uniform(0, 500, (2100, 2))
    yield HomographyModel("sampson"), np.hstack([x1, x1 + rng.normal(0, 2, x1.shape)]), H, 2.0
    yield HomographyModel("transfer"), np.hstack([x1, x1 + rng.normal(0, 2, x1.shape)]), H, 2.0
    a = rng.uniform(0, np.pi, 5)
    lines = np.column_stack([np.cos(a), np.sin(a), rng.normal(0, 0.5, 5)])
    yield LineModel(), rng.normal(0, 2, (2100, 2)), lines, 0.5


@pytest.mark.parametrize("scoring", ["msac", "ransac"])
@pytest.mark.parametrize("model, data, models, t", list(cases()), ids=["circle", "plane", "rigid", "homography-sampson", "homography-transfer", "line"])
def test_score_hook_equals_residual_scoring(model, data, models, t, scoring):
    want_cost, want_n = cost_from_residuals(model.residuals(models, data), t, scoring, counts=True)
    cost, n = model.score(models, data, t, scoring)
    assert n.tolist() == want_n.tolist()
    assert 0 < want_n.min() and want_n.max() < len(data)      # the case mixes inliers and outliers
    np.testing.assert_allclose(cost, want_cost, rtol=1e-10)
