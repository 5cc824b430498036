"""The numba cache guard drops cached kernels when any source of the package changes."""
import os

from ransac import _numba_cache as guard


def test_cached_kernels_are_kept_while_sources_are_unchanged(tmp_path, monkeypatch):
    pkg = tmp_path / "pkg"
    (pkg / "__pycache__").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    monkeypatch.setattr(guard, "_PACKAGE", pkg)
    monkeypatch.setattr(guard, "_STAMP", pkg / "__pycache__" / "numba-sources.stamp")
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
    monkeypatch.setattr(guard, "_STAMP", pkg / "__pycache__" / "numba-sources.stamp")
    guard.ensure_consistent_cache()
    kernels = [pkg / "sub" / "__pycache__" / "b.k-1.py311.nbi", pkg / "sub" / "__pycache__" / "b.k-1.py311.1.nbc"]
    for k in kernels:
        k.write_bytes(b"cached")
    (pkg / "a.py").write_text("x = 2  # an edited helper another kernel inlines\n")
    os.utime(pkg / "a.py", ns=(1, 1))
    assert guard.ensure_consistent_cache() is True
    assert not any(k.exists() for k in kernels)


def test_a_slow_compilation_is_announced_once_at_info(caplog, monkeypatch):
    import logging

    import numba

    from numba.core import event

    monkeypatch.setattr(guard, "_announced", False)
    listener = guard.announce_slow_compiles(0.0)  # every compilation counts as slow
    caplog.set_level(logging.INFO, logger="ransac")

    @numba.njit(cache=False)
    def add_one(x):
        return x + 1

    @numba.njit(cache=False)
    def add_two(x):
        return x + 2

    add_one(1)
    add_two(1)
    import time
    time.sleep(0.05)  # the notice comes from a timer thread
    event.unregister("numba:compile", listener)
    notices = [r for r in caplog.records if r.name == "ransac" and "compiling numba kernels" in r.message]
    assert len(notices) == 1


def test_a_fast_compilation_is_not_announced(caplog, monkeypatch):
    import logging

    import numba

    from numba.core import event

    monkeypatch.setattr(guard, "_announced", False)
    listener = guard.announce_slow_compiles(30.0)
    caplog.set_level(logging.INFO, logger="ransac")

    @numba.njit(cache=False)
    def add_three(x):
        return x + 3

    add_three(1)
    event.unregister("numba:compile", listener)
    assert not [r for r in caplog.records if "compiling numba kernels" in r.message]
