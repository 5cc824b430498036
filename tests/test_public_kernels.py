"""Every public numba kernel of ransac (no leading underscore) can be called from Python: a kernel
compiled without its CPython wrapper crashes the interpreter when Python calls it."""
import importlib
import pkgutil

import numba
import numpy as np
import pytest

import ransac


def _modules():
    for info in pkgutil.walk_packages(ransac.__path__, "ransac."):
        yield importlib.import_module(info.name)


@pytest.mark.parametrize("mod", list(_modules()), ids=lambda m: m.__name__)
def test_public_kernels_keep_their_python_wrapper(mod):
    for name, obj in vars(mod).items():
        if name.startswith("_") or not isinstance(obj, numba.core.registry.CPUDispatcher):
            continue
        if obj.py_func.__module__ == mod.__name__:
            assert not obj.targetoptions.get("no_cpython_wrapper", False), f"{mod.__name__}.{name}"


def test_public_poly_magsac_and_sampson_kernels_run_from_python():
    from ransac.geometry import sampson_terms
    from ransac.magsac import magsac_constants
    from ransac.solvers.poly import horner

    assert horner(np.array([1.0, 2.0]), 1, 0.5) == (2.0, 2.0)  # p = 1 + 2x, p' = 2
    assert np.isfinite(magsac_constants(1.0, 4, 3.64)).all()
    e, den = sampson_terms(np.eye(3), 0.1, 0.2, 0.3, 0.4)
    assert (e, den) == pytest.approx((0.1 * 0.3 + 0.2 * 0.4 + 1.0, 0.1 ** 2 + 0.2 ** 2 + 0.3 ** 2 + 0.4 ** 2))
