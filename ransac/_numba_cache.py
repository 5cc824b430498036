"""Keep numba's on-disk cache consistent with the package's sources.

numba (``cache=True``) re-compiles a cached kernel only when *its own* file
changes; a kernel that inlines helpers from another module (five_point uses
poly, models use solvers) keeps stale machine code after that other file
changes, which can crash. On import of :mod:`ransac` we fingerprint every
source file of the package (path, size, mtime) and, when the fingerprint
differs from the one stored beside the cache, drop all cached kernels so they
are compiled afresh. Costs a few dozen ``stat`` calls; never raises.

The cache is where numba puts it: with ``NUMBA_CACHE_DIR`` set, one folder per source folder D,
``$NUMBA_CACHE_DIR/<name of D>_<sha1 of D's absolute path>`` (numba.core.caching.UserProvidedCacheLocator),
else ``D/__pycache__``; the stamp lies in the package folder's cache folder, so each location has its own.

Also the notice while kernels compile (:func:`announce_compiles`: numba's compile events, which fire on a
cache miss only).
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

# unresolved, as numba names its cache folders after os.path.abspath of a module's file
_PACKAGE = Path(os.path.abspath(os.path.dirname(__file__)))
_STAMP_NAME = "numba-sources.stamp"


def _numba_cache_root() -> str:
    """numba's NUMBA_CACHE_DIR ('' when unset)."""
    try:
        from numba.core import config

        return str(config.CACHE_DIR or "")
    except Exception:
        return os.environ.get("NUMBA_CACHE_DIR", "")


def _cache_dir(folder: Path, root: str) -> Path:
    """The folder numba caches the kernels of the modules in ``folder`` in (module docstring)."""
    if not root:
        return folder / "__pycache__"
    path = os.path.abspath(str(folder))
    return Path(root) / f"{os.path.basename(path)}_{hashlib.sha1(path.encode()).hexdigest()}"


def _fingerprint() -> str:
    h = hashlib.sha1()
    for path in sorted(_PACKAGE.rglob("*.py")):
        st = path.stat()
        h.update(f"{path.relative_to(_PACKAGE)}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()


def ensure_consistent_cache() -> bool:
    """Remove numba cache files if any source changed since they were written; True if it removed any."""
    try:
        fp = _fingerprint()
        root = _numba_cache_root()
        stamp = _cache_dir(_PACKAGE, root) / _STAMP_NAME
        if stamp.is_file() and stamp.read_text().strip() == fp:
            return False
        removed = False
        for top, dirs, _ in os.walk(_PACKAGE):
            dirs[:] = [d for d in dirs if d != "__pycache__"]
            cache = _cache_dir(Path(top), root)
            for pattern in ("*.nbi", "*.nbc"):
                for f in cache.glob(pattern):
                    f.unlink(missing_ok=True)
                    removed = True
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(fp)
        return removed
    except OSError:  # read-only install: numba then caches elsewhere; nothing we can do here
        return False


#: seconds the kernels of a first estimate_relative_pose take to compile on an empty cache (measured on 2
#: cores: scripts/bench_cold_start.py); only quoted in the notice
COLD_COMPILE_S = 30
NOTICE = (f"ransac: compiling numba kernels (first use, ~{COLD_COMPILE_S} s; cached afterwards)")
_announced = False


def announce_compiles(callback, prefixes=("ransac",)):
    """Call ``callback()`` once, when the first numba compilation of a kernel defined in a module named by
    ``prefixes`` starts: numba fires ``numba:compile`` only on a cache miss, so nothing happens while every
    kernel loads from the cache (a warm start). Returns the listener (for
    ``numba.core.event.unregister("numba:compile", ...)``), None when numba's event API is missing. Never
    raises; the callback's own exceptions are swallowed."""
    try:
        from numba.core import event
    except Exception:
        return None
    prefixes = tuple(prefixes)
    state = {"fired": False}

    class _Listener(event.Listener):
        def on_start(self, ev):
            if state["fired"]:
                return
            try:
                module = ev.data["dispatcher"].py_func.__module__ or ""
            except Exception:
                return
            if any(module == p or module.startswith(p + ".") for p in prefixes):
                state["fired"] = True
                try:
                    callback()
                except Exception:
                    pass

        def on_end(self, ev):
            pass

    listener = _Listener()
    try:
        event.register("numba:compile", listener)
    except Exception:
        return None
    return listener


def _log_notice():
    global _announced
    if not _announced:
        _announced = True
        import logging

        logging.getLogger("ransac").info(NOTICE)


def announce_library_compiles():
    """The library's notice: one INFO line (:data:`NOTICE`) on the ``ransac`` logger per process, as the first
    of its kernels starts compiling (a cold cache); none on a warm start."""
    return announce_compiles(_log_notice, ("ransac",))
