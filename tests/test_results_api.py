"""One result contract for every entry point: too few points, messages, exports, named models, reprs,
namespace, documented keyword options, unknown keywords."""
from __future__ import annotations

import inspect
import re
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import ransac
from ransac import api
from ransac.engine import ENGINE_OPTIONS

sys.path.insert(0, str(Path(__file__).parent))
from test_two_view_api import K, make_scene  # noqa: E402

P2 = np.random.default_rng(0).uniform(0, 100, (3, 2))
P3 = np.random.default_rng(1).uniform(0, 100, (2, 3))

TOO_FEW = {  # one point fewer than a minimal sample
    "fit_line": (lambda: ransac.fit_line(P2[:1], 1.0), "line"),
    "fit_circle": (lambda: ransac.fit_circle(P2[:2], 1.0), "circle"),
    "fit_plane": (lambda: ransac.fit_plane(P3, 1.0), "plane"),
    "fit_rigid": (lambda: ransac.fit_rigid(P3, P3, 1.0), "T"),
    "find_homography": (lambda: ransac.find_homography(P2, P2), "H"),
    "find_fundamental": (lambda: ransac.find_fundamental(np.vstack([P2, P2]), np.vstack([P2, P2])), "F"),
    "find_essential": (lambda: ransac.find_essential(np.vstack([P2[:2], P2[:2]]), np.vstack([P2[:2], P2[:2]]), K),
                       "E"),
    "estimate_relative_pose": (lambda: ransac.estimate_relative_pose(P2, P2, K), None),
    "ransac": (lambda: ransac.ransac(P2[:1], api.CircleModel(), 1.0), "model"),
}


@pytest.mark.parametrize("name", TOO_FEW)
def test_too_few_points_is_success_false_with_the_reason_not_an_exception(name):
    call, model_attr = TOO_FEW[name]
    res = call()
    assert not res.success and res.degenerate == "too_few_points" and res.message.startswith("too few points")
    assert res.num_inliers == 0 and res.inliers.dtype == bool and not res.inliers.any()
    if model_attr is not None:
        assert getattr(res, model_attr) is None


def test_sequential_ransac_with_too_few_points_finds_nothing():
    assert ransac.sequential_ransac(P2[:1], api.CircleModel(), 1.0) == []


# ----------------------------------------------------------------------------------- message = num_inliers
def _scene(seed, n=300, w=0.6):
    s = make_scene(seed, n=n, outlier_ratio=1 - w)
    return s["p1"], s["p2"]


MESSAGE_CALLS = {
    "estimate_relative_pose": lambda: ransac.estimate_relative_pose(*_scene(20), K, seed=0),
    "find_essential": lambda: ransac.find_essential(*_scene(21), K, seed=0),
    "find_fundamental": lambda: ransac.find_fundamental(*_scene(22), seed=0),
    "find_homography": lambda: ransac.find_homography(*(lambda p: (p, p + 5.0 + np.random.default_rng(2).normal(
        0, 0.5, p.shape)))(np.random.default_rng(3).uniform(0, 600, (200, 2))), seed=0),
}


@pytest.mark.parametrize("name", MESSAGE_CALLS)
def test_the_message_quotes_the_results_own_inlier_count(name):
    res = MESSAGE_CALLS[name]()
    m = re.search(r"(\d+)/(\d+) inliers", res.message)
    assert res.success and m, res.message
    assert int(m.group(1)) == res.num_inliers and int(m.group(2)) == len(res.inliers)


def test_relative_pose_message_counts_the_refined_inliers_not_ransacs():
    # the final refinement changes the inlier set; the message must follow it
    for seed in range(20, 30):
        res = ransac.estimate_relative_pose(*_scene(seed, w=0.4), K, seed=0)
        if res.num_inliers != res.info["engine"]["loop_num_inliers"]:
            break
    else:
        pytest.skip("no scene where the refinement changed the inlier count")
    assert f"({res.num_inliers}/{len(res.inliers)} inliers)" in res.message


# --------------------------------------------------------------------------------- exports and named models
@pytest.mark.parametrize("name", ["RansacResult", "LineResult", "CircleResult", "PlaneResult", "RigidResult",
                                  "HomographyResult", "RelativePoseResult", "EssentialResult", "FundamentalResult"])
def test_every_result_class_is_exported(name):
    assert name in ransac.__all__ and isinstance(getattr(ransac, name), type)


def test_each_result_holds_its_model_under_its_own_name():
    x = np.linspace(0, 10, 40)
    line = ransac.fit_line(np.column_stack([x, 0.5 * x + 1]), 0.1, seed=0)
    assert isinstance(line, ransac.LineResult) and line.line is line.model
    a = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    circle = ransac.fit_circle(np.column_stack([np.cos(a), np.sin(a)]) * 2 + 3, 0.05, seed=0)
    assert isinstance(circle, ransac.CircleResult) and circle.circle is circle.model
    xyz = np.random.default_rng(4).uniform(0, 10, (50, 3))
    xyz[:, 2] = 0.1 * xyz[:, 0] + 2
    plane = ransac.fit_plane(xyz, 0.05, seed=0)
    assert isinstance(plane, ransac.PlaneResult) and plane.plane is plane.model
    assert np.allclose(plane.plane[:3], plane.normal) and plane.plane[3] == plane.offset
    rigid = ransac.fit_rigid(xyz, xyz + [1.0, 2.0, 3.0], 0.05, seed=0)
    assert isinstance(rigid, ransac.RigidResult) and rigid.T is rigid.model
    assert np.allclose(rigid.t, [1, 2, 3], atol=1e-6)


def test_reprs_are_short():
    p1, p2 = _scene(23, n=1000)
    results = [ransac.estimate_relative_pose(p1, p2, K, seed=0), ransac.find_essential(p1, p2, K, seed=0),
               ransac.find_fundamental(p1, p2, seed=0), ransac.find_homography(p1, p2, seed=0),
               ransac.fit_line(p1, 1.0, seed=0)]
    for res in results:
        text = repr(res)
        assert len(text) < 600 and "False, False" not in text, text
        assert text.startswith(type(res).__name__ + "(success=")
    assert "<bool (1000,)" not in repr(results[0])          # masks are not printed at all
    assert "H=[[" in repr(results[3]) or "H=None" in repr(results[3])


def test_the_package_namespace_holds_only_its_api_and_submodules():
    leaked = [n for n, v in vars(ransac).items()
              if not n.startswith("_") and n not in ransac.__all__ and not isinstance(v, types.ModuleType)]
    assert leaked == []
    assert not hasattr(ransac, "annotations") and not hasattr(ransac, "importlib")


# -------------------------------------------------------------------------------------------- keywords
PUBLIC = ["ransac", "sequential_ransac", "fit_line", "fit_circle", "fit_plane", "fit_rigid", "find_homography",
          "find_essential", "find_fundamental", "estimate_relative_pose", "recover_pose"]


@pytest.mark.parametrize("name", PUBLIC)
def test_every_keyword_option_is_in_the_docstring(name):
    fn = getattr(ransac, name)
    sig = inspect.signature(fn)
    doc = fn.__doc__
    options = [p.name for p in sig.parameters.values() if p.default is not inspect.Parameter.empty]
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in sig.parameters.values()):
        options += [o for o in ENGINE_OPTIONS if o not in sig.parameters]
    missing = [o for o in options if not re.search(rf"\b{o}\b", doc)]
    assert missing == [], f"{name}() does not document {missing}"


def test_engine_options_are_the_engines_keywords():
    sig = inspect.signature(ransac.ransac)
    assert list(ENGINE_OPTIONS) == [p.name for p in sig.parameters.values()
                                    if p.kind is inspect.Parameter.KEYWORD_ONLY]


UNKNOWN = {
    "fit_line": lambda: ransac.fit_line(np.zeros((5, 2)), 1.0, method=8),
    "find_homography": lambda: ransac.find_homography(np.zeros((5, 2)), np.zeros((5, 2)), method=8),
    "find_fundamental": lambda: ransac.find_fundamental(np.zeros((9, 2)), np.zeros((9, 2)), method=8),
    "estimate_relative_pose": lambda: ransac.estimate_relative_pose(np.zeros((9, 2)), np.zeros((9, 2)), K,
                                                                    method=8),
    "sequential_ransac": lambda: ransac.sequential_ransac(np.zeros((9, 2)), api.CircleModel(), 1.0, method=8),
}


@pytest.mark.parametrize("name", UNKNOWN)
def test_an_unknown_keyword_names_the_function_called(name):
    with pytest.raises(TypeError, match=rf"^{name}\(\) got an unexpected keyword argument 'method'"):
        UNKNOWN[name]()
