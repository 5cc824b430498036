"""Real-root isolation of univariate polynomials (numba): Sturm sequences + safeguarded Newton/bisection.

Coefficients are stored LOW degree first: p(x) = c[0] + c[1] x + ... + c[d] x^d. :func:`real_roots` finds
every real root (simple roots; a numerically multiple root is reported once) by searching (-1, 1] for p
and (-1, 1) for the reversed polynomial x^d p(1/x), so no root bound is needed and roots of any magnitude
are found with a bounded number of bisections.
"""
from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["real_roots", "real_roots_ws", "make_root_work", "sturm_chain", "sturm_count", "horner"]

_MAXDEG = 16


@nb.njit(cache=True, nogil=True)
def horner(c, deg, x):
    """p(x) and p'(x) for coefficients c[0..deg] (low degree first)."""
    p = c[deg]
    dp = 0.0
    for k in range(deg - 1, -1, -1):
        dp = dp * x + p
        p = p * x + c[k]
    return p, dp


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _strip(c, deg, rel):
    """Degree after dropping leading coefficients below rel * max|c|."""
    m = 0.0
    for k in range(deg + 1):
        a = abs(c[k])
        if a > m:
            m = a
    while deg > 0 and abs(c[deg]) <= rel * m:
        deg -= 1
    return deg


@nb.njit(cache=True, nogil=True)
def sturm_chain(c, deg, S, degs, r):
    """Build the Sturm sequence of p = c[0..deg] into rows of S; returns its length.

    S[0] = p, S[1] = p', S[k+1] = -rem(S[k-1], S[k]), each row scaled to max |coef| = 1 (a positive scale:
    signs are kept). A remainder that vanishes to rounding ends the chain (p has a multiple root). Leading
    coefficients below 1e-13 of a row's size are dropped.
    """
    # S[0]
    m = 0.0
    for k in range(deg + 1):
        m = max(m, abs(c[k]))
    for k in range(deg + 1):
        S[0, k] = c[k] / m
    degs[0] = deg
    if deg == 0:
        return 1
    # S[1] = p'
    m = 0.0
    for k in range(1, deg + 1):
        S[1, k - 1] = k * S[0, k]
        m = max(m, abs(S[1, k - 1]))
    for k in range(deg):
        S[1, k] /= m
    degs[1] = _strip(S[1], deg - 1, 1e-13)
    n = 2
    while degs[n - 1] > 0:
        a = S[n - 2]
        da = degs[n - 2]
        b = S[n - 1]
        db = degs[n - 1]
        for k in range(da + 1):
            r[k] = a[k]
        # long division of a by b; remainder left in r[0..db-1]
        lb = b[db]
        for k in range(da - db, -1, -1):
            q = r[k + db] / lb
            for j in range(db + 1):
                r[k + j] -= q * b[j]
        dr = db - 1
        m = 0.0
        for k in range(dr + 1):
            m = max(m, abs(r[k]))
        if m <= 1e-14:
            break  # b divides a: multiple root, chain ends at the gcd
        for k in range(dr + 1):
            S[n, k] = -r[k] / m
        degs[n] = _strip(S[n], dr, 1e-13)
        n += 1
    return n


@nb.njit(cache=True, nogil=True)
def sturm_count(S, degs, n, x):
    """Number of sign changes of the Sturm sequence at x (zeros skipped)."""
    changes = 0
    last = 0.0
    for i in range(n):
        v, _ = horner(S[i], degs[i], x)
        if v != 0.0:
            if last != 0.0 and (v > 0.0) != (last > 0.0):
                changes += 1
            last = v
    return changes


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _polish(c, deg, lo, hi, flo, fhi):
    """Root of p in [lo, hi] where p changes sign (flo = p(lo), fhi = p(hi)): Newton steps from the secant
    point, kept inside a shrinking bracket (bisection when a step leaves it)."""
    x = lo + (hi - lo) * (flo / (flo - fhi))
    if not (lo < x < hi):
        x = 0.5 * (lo + hi)
    for _ in range(100):
        f, df = horner(c, deg, x)
        if f == 0.0:
            return x
        if (f > 0.0) == (flo > 0.0):
            lo = x
            flo = f
        else:
            hi = x
        if df != 0.0:
            step = f / df
            if abs(step) <= 1e-15 * max(1.0, abs(x)):
                return x  # converged: the next step is below rounding
            xn = x - step
            if not (lo < xn < hi):
                xn = 0.5 * (lo + hi)
        else:
            xn = 0.5 * (lo + hi)
        if hi - lo <= 4e-16 * max(1.0, abs(x)):
            return xn
        x = xn
    return x


@nb.njit(cache=True, nogil=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)
def _roots_in(c, deg, lo0, hi0, out, nout, S, degs, r, stk, stv):
    """Append to out the roots of c[0..deg] in (lo0, hi0]; returns the new count.

    Workspace: S (d+1, d+1), degs (d+1,) int, r (d+1,), stk (256, 2), stv (256, 2) int.
    """
    if deg <= 0:
        return nout
    n = sturm_chain(c, deg, S, degs, r)
    stk_lo = stk[:, 0]
    stk_hi = stk[:, 1]
    stk_vl = stv[:, 0]
    stk_vh = stv[:, 1]
    sp = 0
    stk_lo[0] = lo0
    stk_hi[0] = hi0
    stk_vl[0] = sturm_count(S, degs, n, lo0)
    stk_vh[0] = sturm_count(S, degs, n, hi0)
    sp = 1
    while sp > 0:
        sp -= 1
        lo = stk_lo[sp]
        hi = stk_hi[sp]
        vl = stk_vl[sp]
        vh = stk_vh[sp]
        k = vl - vh
        if k <= 0:
            continue
        width_ok = hi - lo > 1e-15 * max(1.0, abs(lo), abs(hi))
        if k == 1:
            flo, _ = horner(c, deg, lo)
            fhi, _ = horner(c, deg, hi)
            if fhi == 0.0:
                out[nout] = hi
                nout += 1
                continue
            if flo != 0.0 and (flo > 0.0) != (fhi > 0.0):
                out[nout] = _polish(c, deg, lo, hi, flo, fhi)
                nout += 1
                continue
            if not width_ok:
                out[nout] = 0.5 * (lo + hi)
                nout += 1
                continue
        elif not width_ok or sp >= 250:
            # roots closer than rounding: report one
            out[nout] = 0.5 * (lo + hi)
            nout += 1
            continue
        mid = 0.5 * (lo + hi)
        vm = sturm_count(S, degs, n, mid)
        stk_lo[sp] = lo
        stk_hi[sp] = mid
        stk_vl[sp] = vl
        stk_vh[sp] = vm
        sp += 1
        stk_lo[sp] = mid
        stk_hi[sp] = hi
        stk_vl[sp] = vm
        stk_vh[sp] = vh
        sp += 1
    return nout


@nb.njit(cache=True, nogil=True)
def make_root_work(d):
    """Workspace tuple for :func:`real_roots_ws` with polynomials of degree <= d."""
    return (np.zeros((d + 1, d + 1)), np.zeros(d + 1, dtype=np.int64), np.zeros(d + 1), np.zeros(d + 1),
            np.zeros((256, 2)), np.zeros((256, 2), dtype=np.int64), np.zeros(2 * d + 2),
            np.zeros(2 * d + 2, dtype=np.bool_))


@nb.njit(cache=True, nogil=True)
def real_roots(c):
    """All real roots of c (low degree first): see :func:`real_roots_ws` (this variant allocates)."""
    ws = make_root_work(c.shape[0] - 1)
    k = real_roots_ws(c, ws)
    return ws[6][:k].copy(), ws[7][:k].copy()


@nb.njit(cache=True, nogil=True)
def real_roots_ws(c, ws):
    """Number k of real roots of the polynomial c (low degree first), written to ws[6][:k] (roots) and
    ws[7][:k] (flags); ws from :func:`make_root_work`.

    flags[i] is False for a root found directly in [-1, 1] and True for one found as u = 1/root of the
    reversed polynomial (|root| > 1); roots[i] holds the ROOT for flag False and u = 1/root for flag True
    (so huge roots stay representable and callers can work in u). The polynomial is taken with its nominal
    degree d = len(c) - 1: a (near-)vanishing leading coefficient is a root at (near) infinity, u ~ 0 (for
    the projective uses in the solvers that is a genuine solution, e.g. F = F2 in the seven-point solver).
    """
    S, degs, r, rc, stk, stv, out, flags = ws
    d = c.shape[0] - 1
    dg = _strip(c, d, 1e-15)
    # direct search on [-1, 1] (the interval is half-open on the left: start just below -1)
    n1 = _roots_in(c, dg, -1.0 - 2.3e-16, 1.0, out, np.int64(0), S, degs, r, stk, stv)
    for k in range(d + 1):
        rc[k] = c[d - k]
    dr = _strip(rc, d, 1e-15)
    # open interval: u = +-1 belongs to the direct search
    n2 = _roots_in(rc, dr, -1.0, 1.0 - 1.2e-16, out, n1, S, degs, r, stk, stv)
    k = 0
    for i in range(n2):
        if i >= n1:
            u = out[i]
            if abs(u) >= 1.0:
                continue
            flags[k] = True
        else:
            flags[k] = False
        out[k] = out[i]
        k += 1
    return k
