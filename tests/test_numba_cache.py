"""The numba cache guard drops cached kernels when any source of the package changes."""
import os

import pytest

from ransac import _numba_cache as guard


def test_cached_kernels_are_kept_while_sources_are_unchanged(tmp_path, monkeypatch):
    pkg = tmp_path / "pkg"
    (pkg / "__pycache__").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    monkeypatch.setattr(guard, "_PACKAGE", pkg)
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(guard, "_numba_cache_root", lambda: "")
    guard.ensure_consistent_cache()
    kernel = pkg / "__pycache__" / "a.k-1.py311.nbi"
    kernel.write_bytes(b"cached")
    assert guard.ensure_consistent_cache() is False
    assert kernel.exists()


def test_cached_kernels_are_dropped_when_a_source_changes(tmp_path, monkeypatch):
    pkg = tmp_path / "pkg"
    (pkg / "sub" / "__pycache__").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    monkeypatch.setattr(guard, "_PACKAGE", pkg)
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(guard, "_numba_cache_root", lambda: "")
    guard.ensure_consistent_cache()
    kernels = [pkg / "sub" / "__pycache__" / "b.k-1.py311.nbi", pkg / "sub" / "__pycache__" / "b.k-1.py311.1.nbc"]
    for k in kernels:
        k.write_bytes(b"cached")
    (pkg / "a.py").write_text("x = 2  # an edited helper another kernel inlines\n")
    os.utime(pkg / "a.py", ns=(1, 1))
    assert guard.ensure_consistent_cache() is True
    assert not any(k.exists() for k in kernels)


def _kernel_in(module, offset):
    import numba

    def add(x):
        return x + offset

    add.__module__ = module
    return numba.njit(cache=False)(add)


def test_a_compilation_of_a_ransac_kernel_is_announced_once(monkeypatch):
    from numba.core import event

    calls = []
    listener = guard.announce_compiles(lambda: calls.append(1), ("ransac",))
    try:
        _kernel_in("ransac.fake_kernels", 1)(1)
        _kernel_in("ransac.fake_kernels", 2)(1)
    finally:
        event.unregister("numba:compile", listener)
    assert calls == [1]


def test_a_compilation_outside_the_package_is_not_announced():
    from numba.core import event

    calls = []
    listener = guard.announce_compiles(lambda: calls.append(1), ("ransac",))
    try:
        _kernel_in("ransacky_user_code", 3)(1)  # a prefix of the name only
        _kernel_in("user_code", 4)(1)
    finally:
        event.unregister("numba:compile", listener)
    assert calls == []


_CHILD = """
import logging, sys
logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(name)s %(message)s")
import numpy as np
from ransac.sampling import floyd_sample
floyd_sample(np.random.default_rng(0), 50, 5, 4)
"""


def test_the_notice_is_logged_on_a_cold_cache_and_not_on_a_warm_one(tmp_path):
    # a fresh process with an empty numba cache: the first kernel compiles (notice); the same process
    # again loads it from the cache (no notice). One small kernel, not the two-view set (about a minute)
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), PYTHONPATH=str(root))
    runs = [subprocess.run([sys.executable, "-c", _CHILD], env=env, cwd=root, capture_output=True, text=True,
                           timeout=120) for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr
    cold, warm = (r.stderr for r in runs)
    assert cold.count(guard.NOTICE) == 1, cold
    assert guard.NOTICE not in warm, warm


# ---- the cold-start helper process (ransac._precompile)
@pytest.fixture
def fresh_precompile(monkeypatch):
    from ransac import _precompile as pc

    monkeypatch.setattr(pc, "_state", {"checked": False, "proc": None, "ready": None})
    monkeypatch.delenv(pc.ENV, raising=False)
    return pc


def test_no_helper_when_turned_off_or_when_the_later_kernels_are_cached(fresh_precompile, monkeypatch):
    pc = fresh_precompile
    monkeypatch.setattr(pc, "_later_stage_cached", lambda: False)
    monkeypatch.setenv(pc.ENV, "0")
    pc.start()
    assert pc._state["proc"] is None
    pc.wait()  # nothing to wait for
    monkeypatch.delenv(pc.ENV)
    monkeypatch.setattr(pc, "_state", {"checked": False, "proc": None, "ready": None})
    monkeypatch.setattr(pc, "_later_stage_cached", lambda: True)
    pc.start()
    assert pc._state["proc"] is None


def test_a_failing_helper_does_not_hold_up_the_caller(fresh_precompile, monkeypatch):
    import time

    pc = fresh_precompile
    monkeypatch.setattr(pc, "_later_stage_cached", lambda: False)
    monkeypatch.setattr(pc, "_enabled", lambda: True)
    monkeypatch.setattr(pc, "_COMMAND", ["-c", "raise SystemExit(3)"])
    pc.start()
    assert pc._state["proc"] is not None
    pc.start()  # once per process
    t0 = time.perf_counter()
    pc.wait(timeout=60)
    assert time.perf_counter() - t0 < 30  # ended at the helper's exit, not at the timeout
    assert pc._state["proc"].wait(timeout=30) == 3


def test_the_helper_compiles_the_later_kernels_into_the_shared_cache_and_says_ready():
    # the helper in this test's (shared, usually warm) cache: it prints its line and leaves the refinement
    # kernel's cache index behind, which is what makes a later start() launch none
    import subprocess
    import sys
    from pathlib import Path

    from ransac import _precompile as pc

    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=str(root))
    env[pc.ENV] = "0"
    r = subprocess.run([sys.executable, *pc._COMMAND], env=env, cwd=root, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout == "ready\n"
    assert pc._later_stage_cached()


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="the helper needs a second CPU")
def test_the_helper_waits_for_an_idle_core_unless_forced(fresh_precompile, monkeypatch):
    pc = fresh_precompile
    ncpu = os.cpu_count()
    monkeypatch.setattr(os, "getloadavg", lambda: (ncpu - 1.0, 0.0, 0.0))  # all but one core busy
    assert not pc._enabled()
    monkeypatch.setenv(pc.ENV, "1")
    assert pc._enabled()
    monkeypatch.setenv(pc.ENV, "0")
    assert not pc._enabled()
    monkeypatch.delenv(pc.ENV)
    monkeypatch.setattr(os, "getloadavg", lambda: (ncpu - 2.0, 0.0, 0.0))  # a core and more idle
    assert pc._enabled()


_GUARD_CHILD = """
import sys
from pathlib import Path
from ransac import _numba_cache as guard
guard._PACKAGE = Path(sys.argv[1])
print(guard.ensure_consistent_cache())
if len(sys.argv) > 2:
    import pkg.a
    pkg.a.f(1)
"""


def test_the_guard_drops_kernels_cached_under_numba_cache_dir(tmp_path):
    # with NUMBA_CACHE_DIR set numba writes the cache there (not to the sources' __pycache__): a changed
    # source must drop those files
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    pkg = tmp_path / "src" / "pkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("import numba\n\n\n@numba.njit(cache=True)\ndef f(x):\n    return x + 1\n")
    (pkg / "b.py").write_text("y = 1\n")
    cache = tmp_path / "numba"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=os.pathsep.join([str(root), str(pkg.parent)]))

    def child(*extra):
        r = subprocess.run([sys.executable, "-c", _GUARD_CHILD, str(pkg), *extra], env=env, cwd=root,
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        return r.stdout.strip()

    def cached():
        return sorted(p for p in cache.rglob("*") if p.suffix in (".nbi", ".nbc"))

    child("compile")
    kernels = cached()
    assert kernels and not list(pkg.rglob("*.nbi"))          # the premise: numba cached under NUMBA_CACHE_DIR
    assert child() == "False" and cached() == kernels         # unchanged sources: kept
    (pkg / "b.py").write_text("y = 2  # an edited helper another kernel inlines\n")
    os.utime(pkg / "b.py", ns=(1, 1))
    assert child() == "True"
    assert cached() == []
