"""The generated score kernels (ransac.models._score): distinct on-disk cache entries, loaded without compiling."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ransac.models import _score, circle, homography, line, plane, rigid

KERNELS = {m.__name__: m._score_kernel for m in (circle, line, plane, rigid)}
KERNELS.update(("homography-" + k.__name__, k) for k in homography._score_kernels)

# first score() of each model in a fresh process; prints the score kernels numba compiled
_CHILD = r"""
import json
import numpy as np
from numba.core import event
from ransac.models.circle import CircleModel
from ransac.models.homography import HomographyModel
from ransac.models.line import LineModel
from ransac.models.plane import PlaneModel
from ransac.models.rigid import RigidModel
compiled = []
class Listener(event.Listener):
    def on_start(self, ev):
        compiled.append(ev.data["dispatcher"].__qualname__)
    def on_end(self, ev):
        pass
event.register("numba:compile", Listener())
x = np.random.default_rng(0).normal(size=(40, 6))
CircleModel().score(np.array([[0.0, 0.0, 1.0]]), x[:, :2], 1.0, "msac")
PlaneModel().score(np.array([[0.0, 0.0, 1.0, 0.0]]), x[:, :3], 1.0, "msac")
RigidModel().score(np.eye(4)[None], x, 1.0, "msac")
LineModel().score(np.array([[0.0, 1.0, 0.0]]), x[:, :2], 1.0, "msac", bound=5.0)
HomographyModel("transfer").score(np.eye(3)[None], x[:, :4], 1.0, "msac")
HomographyModel("sampson").score(np.eye(3)[None], x[:, :4], 1.0, "msac")
print(json.dumps(sorted(q for q in set(compiled) if q.endswith("_score"))))
"""


def test_each_kernel_has_its_own_name_and_no_closure():
    names = {k.py_func.__qualname__ for k in KERNELS.values()}
    assert len(names) == len(KERNELS)
    for k in KERNELS.values():
        # a closure over dispatchers would key numba's cache on a per-process id: never a cache hit
        assert k.py_func.__closure__ is None
        assert k._cache.__class__.__name__ == "FunctionCache"


def test_a_name_is_taken_once():
    with pytest.raises(ValueError, match="already exists"):
        _score.score_kernel("plane_score", plane._residual2, 64)


def test_a_second_process_loads_the_kernels_from_the_disk_cache(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), RANSAC_PARALLEL_COMPILE="0",
               PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    runs = [json.loads(subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True,
                                      check=True, timeout=600).stdout.splitlines()[-1]) for _ in range(2)]
    assert runs[0] == sorted(f"{m}_score" for m in ("circle", "homography_sampson", "homography_transfer", "line", "plane", "rigid"))
    assert runs[1] == []


def test_bound_stops_scoring_a_line_after_the_block_that_exceeds_it():
    rng = np.random.default_rng(1)
    x = np.c_[rng.normal(0, 0.3, 3 * line._BLOCK + 7), rng.normal(0, 5, 3 * line._BLOCK + 7)]
    L = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 100.0]])  # x = 0 near every point; y = -100 far from all
    full, n_full = line.LineModel().score(L, x, 1.0, "msac")
    cost, n = line.LineModel().score(L, x, 1.0, "msac", bound=1.5 * line._BLOCK)
    assert full[0] < 1.5 * line._BLOCK
    assert cost[0] == full[0] and n[0] == n_full[0]       # below the bound after every block: scored fully
    assert cost[1] == 2.0 * line._BLOCK and n[1] == 0     # above it after the second block: stopped there
