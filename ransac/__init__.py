"""ransac: a general robust-estimation library.

One hypothesize-and-verify engine (:func:`ransac.ransac`) and pluggable models
(lines, circles, planes, homographies, rigid transforms, fundamental and
essential matrices). Image points are pixels at every public API and are
normalised inside; relative poses follow X2 = R @ X1 + t (camera 2 from camera 1).

Results and errors, the same for every ``fit_*``, ``find_*``, ``estimate_*`` function and the engine:
a result has ``success``, ``message`` (quoting the result's own ``num_inliers``), ``stop_reason`` and
``degenerate``. ``success`` is False, with the model None and the reason in ``message``, when the data
cannot give a trustworthy model: fewer points than one minimal sample (``degenerate="too_few_points"``),
no sample giving a model (``stop_reason="no_valid_model"``), a consensus no better than chance
(``degenerate="not_significant"``, the test of :mod:`ransac.significance`), and for relative poses no
motion. Malformed arguments (wrong shapes, NaN/inf, bad options) raise ``ValueError`` naming the
argument; an unknown keyword raises ``TypeError`` naming the function called.

Names are imported lazily so that ``import ransac`` stays cheap and the numba
kernels compile only when a two-view estimator is first used.
"""
import importlib as _importlib

from ransac._numba_cache import ensure_consistent_cache as _ensure_consistent_cache
from ransac._numba_cache import announce_library_compiles as _announce_library_compiles

__version__ = "0.1.0"

# drop numba kernels cached from older sources before any kernel module is imported
_ensure_consistent_cache()
_announce_library_compiles()  # one INFO line on the 'ransac' logger when its kernels compile (a cold cache)

# public name -> module that defines it
_EXPORTS = {
    # engine
    "ransac": "ransac.engine",
    "RansacResult": "ransac.engine",
    "required_iterations": "ransac.engine",
    "sequential_ransac": "ransac.multi",
    # model protocol
    "Model": "ransac.models.base",
    # one-call entry points of the simple models
    "fit_line": "ransac.api",
    "fit_circle": "ransac.api",
    "fit_plane": "ransac.api",
    "fit_rigid": "ransac.api",
    "find_homography": "ransac.api",
    "LineResult": "ransac.api",
    "CircleResult": "ransac.api",
    "PlaneResult": "ransac.api",
    "RigidResult": "ransac.api",
    "HomographyResult": "ransac.api",
    # two-view geometry
    "estimate_relative_pose": "ransac.two_view",
    "find_essential": "ransac.two_view",
    "find_fundamental": "ransac.two_view",
    "recover_pose": "ransac.two_view",
    "RelativePoseResult": "ransac.two_view",
    "EssentialResult": "ransac.two_view",
    "FundamentalResult": "ransac.two_view",
    "RelativePoseOptions": "ransac.two_view",
    "FundamentalOptions": "ransac.two_view",
    "sampson_distance": "ransac.geometry",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'ransac' has no attribute {name!r}")
    value = getattr(_importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(list(globals()) + __all__)
