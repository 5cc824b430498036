"""Keep numba's on-disk cache consistent with the package's sources.

numba (``cache=True``) re-compiles a cached kernel only when *its own* file
changes; a kernel that inlines helpers from another module (five_point uses
poly, models use solvers) keeps stale machine code after that other file
changes, which can crash. On import of :mod:`ransac` we fingerprint every
source file of the package (path, size, mtime) and, when the fingerprint
differs from the one stored beside the cache, drop all cached kernels so they
are compiled afresh. Costs a few dozen ``stat`` calls; never raises.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
_STAMP = _PACKAGE / "__pycache__" / "numba-sources.stamp"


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
        if _STAMP.is_file() and _STAMP.read_text().strip() == fp:
            return False
        removed = False
        for pattern in ("*.nbi", "*.nbc"):
            for f in _PACKAGE.rglob(f"__pycache__/{pattern}"):
                f.unlink(missing_ok=True)
                removed = True
        _STAMP.parent.mkdir(exist_ok=True)
        _STAMP.write_text(fp)
        return removed
    except OSError:  # read-only install: numba then caches elsewhere; nothing we can do here
        return False


_NOTICE = ("compiling numba kernels (first use after an install or a source change, about 1-2 minutes; "
           "cached in the package's __pycache__ afterwards)")
_announced = False


def announce_slow_compiles(after_s: float = 1.0):
    """Log ``_NOTICE`` once per process at INFO on the ``ransac`` logger when a numba compilation (or cache
    load) of any kernel takes longer than ``after_s``: a cold cache, so the call will take long. Returns
    the listener (for ``numba.core.event.unregister("numba:compile", ...)``), None when numba's event API
    is missing. Never raises."""
    try:
        import logging
        import threading

        from numba.core import event
    except Exception:
        return None
    log = logging.getLogger("ransac")
    state = {"depth": 0, "timer": None}

    def fire():
        global _announced
        if not _announced:
            _announced = True
            log.info(_NOTICE)

    class _Listener(event.Listener):
        def on_start(self, ev):
            state["depth"] += 1
            if state["depth"] == 1 and not _announced:
                t = threading.Timer(after_s, fire)
                t.daemon = True
                state["timer"] = t
                t.start()

        def on_end(self, ev):
            state["depth"] = max(0, state["depth"] - 1)
            if state["depth"] == 0 and state["timer"] is not None:
                state["timer"].cancel()
                state["timer"] = None

    listener = _Listener()
    try:
        event.register("numba:compile", listener)
    except Exception:
        return None
    return listener
