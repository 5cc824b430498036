"""One blocked MSAC / RANSAC scoring kernel, generated per residual.

A model supplies ``residual2(p, X, i) -> float``, an ``@numba.njit(inline="always")`` function: the
squared residual (squared data units) of data row ``i`` of ``X`` (N, d) under the parameters ``p`` of
one model; NaN (any value failing ``r2 <= t2``) counts as an outlier. ``p = params(P, m)`` is taken
once per (block, model); by default it is the row view ``P[m]`` (P of shape (M, ...)), and a model
whose parameters are not one array (several arrays, a mode) passes its own ``params``.

:func:`score_kernel` returns ``kernel(P, X, t2, msac, bound, cost, count)`` that writes, for the M
models of ``P`` (``cost`` and ``count`` have length M), the MSAC cost ``sum(min(r^2, t2))`` (with
``msac`` False the RANSAC cost ``-#inliers``) and the inlier counts (``r^2 <= t2``). Rows are taken in
blocks of ``block`` so a block stays in L1 while every model is scored on it. MSAC only: a model whose
partial cost exceeds ``bound`` after a block is not scored further (its cost is then a lower bound,
already above ``bound``, and its count partial); ``bound = inf`` scores every model fully.

The kernel is cached on disk under ``name`` (unique per kernel). The cached code includes the
model's residual from another file, so it relies on :mod:`ransac._numba_cache` to drop the cache
when any package source changes.
"""
from __future__ import annotations

import builtins
import types

import numba

# reassociation lets the reductions vectorise; no nnan/ninf so NaN still counts as an outlier
FASTMATH = {"reassoc", "contract", "arcp", "nsz"}

_names: set[str] = set()


@numba.njit(inline="always")
def _row(P, m):
    return P[m]


def _template(P, X, t2, msac, bound, cost, count):
    M = cost.shape[0]
    N = X.shape[0]
    for m in range(M):
        cost[m] = 0.0
        count[m] = 0
    for start in range(0, N, _BLOCK):  # noqa: F821 (set per kernel by score_kernel)
        end = min(N, start + _BLOCK)  # noqa: F821
        for m in range(M):
            if msac and cost[m] > bound:
                continue
            p = _params(P, m)  # noqa: F821
            acc = 0.0
            k = 0
            for i in range(start, end):
                r2 = _residual2(p, X, i)  # noqa: F821
                inl = r2 <= t2          # False for NaN
                acc += r2 if inl else t2
                k += inl
            cost[m] += acc
            count[m] += k
    if not msac:
        for m in range(M):
            cost[m] = -float(count[m])


def score_kernel(name: str, residual2, block: int, params=_row, module: str | None = None):
    """The blocked scoring kernel of ``residual2`` (see the module docstring), cached as ``name``.

    ``params`` and ``residual2`` are bound as the kernel's globals, not as closure variables: numba
    keys the cache of a closure on its pickled cells, and a pickled dispatcher carries a per-process
    id, so a closure over dispatchers would never load from the cache.
    """
    if name in _names:
        raise ValueError(f"score kernel {name!r} already exists")
    _names.add(name)
    glb = {"__builtins__": builtins, "_params": params, "_residual2": residual2, "_BLOCK": int(block)}
    fn = types.FunctionType(_template.__code__, glb, name)
    fn.__qualname__ = name
    if module is not None:
        fn.__module__ = module
    fn.__doc__ = (f"MSAC / RANSAC cost and inlier count per model, blocks of {block} rows "
                  f"(ransac.models._score).")
    return numba.njit(cache=True, fastmath=FASTMATH, error_model="numpy")(fn)
