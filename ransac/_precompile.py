"""Cold start on two cores: a helper process compiles the kernels that run after RANSAC.

numba compiles in one thread per process (a global compiler lock), so on an empty cache the first
:func:`ransac.estimate_relative_pose` spends ~30 s on one core while the other idles. On that first call
(only when the cache lacks the later-stage kernels) :func:`start` launches ``python -c`` running
:func:`_child`: one ``estimate_relative_pose(..., solver="8pt")`` on a small synthetic problem, which
compiles the local-optimisation fit, the pose refinement, the cheirality, rotation and planar checks and
the triangulation into the same on-disk cache (same ``NUMBA_CACHE_DIR``, same sources, same
signatures), and no five-point solver (the eight-point one is a fraction of its compile time). Meanwhile
this process compiles the five-point solver and the scoring. Before its own later stage it calls
:func:`wait`, so that it loads those kernels from the cache instead of compiling them a second time.

Everything is best effort: the helper's output is discarded, a helper that fails or is slow
(:data:`WAIT_S`) only means this process compiles what is missing itself, as it would without one; the
results are the same either way (the cache holds the same machine code). ``RANSAC_PARALLEL_COMPILE=0``
turns it off; it is off as well on one CPU, when the 1-minute load average exceeds cores - 1.5 (no core
clearly idle) and when numba's JIT is disabled. ``RANSAC_PARALLEL_COMPILE=1`` starts it whatever the load.

Measured on a 2-core machine (scripts/bench_cold_start.py, cold first call, wall): 18.5 s with the other
core idle (load 1.0; 29.3 s without the helper at load 1.8). With that core taken by other work (load
1.5-3) the two processes share one core and the helper's overhead (it alone: 19.7 s CPU; this process
saves 12-14 s of its ~29) eats the gain: 31.5 / 35.2 / 38.1 s with it, 32.1 / 39.9 / 29.0 s without
(interleaved runs), hence the load check.
"""
from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

#: seconds :func:`wait` waits at most for the helper (it needs ~20 s of CPU)
WAIT_S = 90.0
ENV = "RANSAC_PARALLEL_COMPILE"

_state = {"checked": False, "proc": None, "ready": None}
#: the helper's command line (tests replace it)
_COMMAND = ["-c", "from ransac._precompile import _child; _child()"]


def _enabled() -> bool:
    value = os.environ.get(ENV, "").strip().lower()
    if value in ("0", "false", "no", "off"):
        return False
    ncpu = os.cpu_count() or 1
    if ncpu < 2 or not sys.executable:
        return False
    if value not in ("1", "true", "yes", "on"):
        try:  # a second process pays only where a core is idle: on a busy machine it is ~8 s more work
            if os.getloadavg()[0] > ncpu - 1.5:
                return False
        except (AttributeError, OSError):  # no load average (Windows): assume a free core
            pass
    try:
        from numba.core import config

        return not config.DISABLE_JIT
    except Exception:
        return False


def _later_stage_cached() -> bool:
    """Whether numba's cache holds an index for the refinement kernel (compiled by the helper, and on any
    warm start); True, i.e. no helper, when that cannot be told."""
    try:
        from ransac.refine_pose import _lm_kernel

        return Path(_lm_kernel._cache._cache_file._index_path).is_file()
    except Exception:
        return True


def start() -> None:
    """Launch the helper, once per process, when the later-stage kernels are not cached yet. Never raises."""
    if _state["checked"]:
        return
    _state["checked"] = True
    try:
        if not _enabled() or _later_stage_cached():
            return
        env = dict(os.environ)
        env[ENV] = "0"  # the helper starts no helper
        root = str(Path(__file__).resolve().parents[1])  # import this very ransac in the helper
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        proc = subprocess.Popen([sys.executable, *_COMMAND], env=env, stdin=subprocess.DEVNULL,
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    except Exception:
        return
    ready = threading.Event()

    def _reader():  # "ready" line or end of output (the helper finished or failed): stop waiting
        try:
            proc.stdout.readline()
        except Exception:
            pass
        ready.set()
        try:
            proc.stdout.read()
            proc.stdout.close()
            proc.wait()
        except Exception:
            pass

    threading.Thread(target=_reader, name="ransac-precompile", daemon=True).start()
    _state["proc"], _state["ready"] = proc, ready


def wait(timeout: float = WAIT_S) -> None:
    """Block until the helper has compiled its kernels (or ended, or ``timeout`` s); no-op without one."""
    ready = _state["ready"]
    if ready is None:
        return
    _state["ready"] = None
    ready.wait(timeout)


def _child() -> None:
    """The helper: compile the later-stage kernels by running them once, then say so on stdout."""
    import numpy as np

    import ransac

    rng = np.random.default_rng(0)
    n = 300
    K = np.array([[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]])
    X = np.c_[rng.uniform(-4, 4, n), rng.uniform(-3, 3, n), rng.uniform(4, 20, n)]
    a = 0.05
    R = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    x1 = X @ K.T
    x2 = (X @ R.T + np.array([0.4, 0.05, 0.2])) @ K.T
    p1 = x1[:, :2] / x1[:, 2:] + rng.normal(0, 0.5, (n, 2))
    p2 = x2[:, :2] / x2[:, 2:] + rng.normal(0, 0.5, (n, 2))
    bad = rng.random(n) < 0.3
    p2[bad] = rng.uniform([0, 0], [640, 480], (int(bad.sum()), 2))
    ransac.estimate_relative_pose(p1, p2, K, solver="8pt", seed=0)
    print("ready", flush=True)
