"""Levenberg-Marquardt bundle adjustment of a pinhole window, Schur complement on the cameras (numba).

Conventions: camera ``c`` maps world to camera as ``X_cam = R[c] @ X + t[c]`` (cam_from_world); pixels
are undistorted, ``u = fx x/z + cx``, ``v = fy y/z + cy``. Cameras ``c < nfix`` are held constant (the
gauge); all others and every point seen by at least two usable observations are free. A pose update is
applied on the left in the camera frame: ``X_cam' = Exp(w) X_cam + dt``. The cost is
``sum 0.5 * rho(|r|^2)`` with the Cauchy ``rho(s) = c^2 log(1 + s/c^2)``, minimised by iteratively
reweighted Gauss-Newton with LM damping on the Hessian's diagonal (Ceres' trust-region rule). An
observation in front of no camera (depth <= 1e-9) adds a constant cost and no gradient. One call releases
the GIL for its whole solve, so it can run on a worker thread beside the front end.
"""
from __future__ import annotations

import numpy as np
from numba import njit

_BEHIND_S = 1e8  # squared pixel error charged to an observation behind its camera


@njit(cache=True, nogil=True, inline="always")
def _to_cam(R, t, c, X, p):
    """Camera ``c``'s coordinates of point ``p``: R[c] X[p] + t[c]."""
    x = R[c, 0, 0] * X[p, 0] + R[c, 0, 1] * X[p, 1] + R[c, 0, 2] * X[p, 2] + t[c, 0]
    y = R[c, 1, 0] * X[p, 0] + R[c, 1, 1] * X[p, 1] + R[c, 1, 2] * X[p, 2] + t[c, 1]
    z = R[c, 2, 0] * X[p, 0] + R[c, 2, 1] * X[p, 1] + R[c, 2, 2] * X[p, 2] + t[c, 2]
    return x, y, z


@njit(cache=True, nogil=True)
def _pose_jacobian(Jc, a0, a2, b1, b2, x, y, z):
    """Rows d(u, v) / d(w, dt) of the left perturbation X_cam' = Exp(w) X_cam + dt, where d X_cam / d(w, dt)
    = [-[X_cam]x | I] and (a0, a2), (b1, b2) are d u / d(x, z), d v / d(y, z)."""
    Jc[0, 0], Jc[0, 1], Jc[0, 2] = a2 * y, a0 * z - a2 * x, -a0 * y
    Jc[1, 0], Jc[1, 1], Jc[1, 2] = b2 * y - b1 * z, -b2 * x, b1 * x
    Jc[0, 3], Jc[0, 4], Jc[0, 5] = a0, 0.0, a2
    Jc[1, 3], Jc[1, 4], Jc[1, 5] = 0.0, b1, b2


@njit(cache=True, nogil=True)
def _cost(R, t, X, cam, pt, uv, use, fx, fy, cx, cy, c2):
    total = 0.0
    for o in range(cam.size):
        if not use[o]:
            continue
        c, p = cam[o], pt[o]
        x, y, z = _to_cam(R, t, c, X, p)
        if z <= 1e-9:
            s = _BEHIND_S
        else:
            ru = fx * x / z + cx - uv[o, 0]
            rv = fy * y / z + cy - uv[o, 1]
            s = ru * ru + rv * rv
        total += 0.5 * c2 * np.log1p(s / c2)
    return total


@njit(cache=True, nogil=True)
def _exp_so3(w):
    """Rodrigues' formula, written out (numba's ``@`` calls BLAS even for 3 x 3)."""
    th2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    if th2 < 1e-24:
        a, b = 1.0, 0.5
    else:
        th = np.sqrt(th2)
        a, b = np.sin(th) / th, (1.0 - np.cos(th)) / th2
    E = np.empty((3, 3))
    E[0, 0] = 1.0 - b * (w[1] * w[1] + w[2] * w[2])
    E[1, 1] = 1.0 - b * (w[0] * w[0] + w[2] * w[2])
    E[2, 2] = 1.0 - b * (w[0] * w[0] + w[1] * w[1])
    E[0, 1], E[1, 0] = b * w[0] * w[1] - a * w[2], b * w[0] * w[1] + a * w[2]
    E[0, 2], E[2, 0] = b * w[0] * w[2] + a * w[1], b * w[0] * w[2] - a * w[1]
    E[1, 2], E[2, 1] = b * w[1] * w[2] - a * w[0], b * w[1] * w[2] + a * w[0]
    return E


@njit(cache=True, nogil=True)
def _linearize(R, t, X, cam, pt, uv, use, nfix, fx, fy, cx, cy, c2, U, gc, V, gp, W):
    """Weighted normal equations: camera blocks ``U`` (F,6,6) and ``gc`` (F,6), point blocks ``V`` (P,3,3)
    and ``gp`` (P,3), camera-point blocks ``W`` (N,6,3) per observation; gradients are J^T w r."""
    U.fill(0.0)
    gc.fill(0.0)
    V.fill(0.0)
    gp.fill(0.0)
    Jc = np.empty((2, 6))
    Jx = np.empty((2, 3))
    for o in range(cam.size):
        if not use[o]:
            continue
        c, p = cam[o], pt[o]
        x, y, z = _to_cam(R, t, c, X, p)
        if z <= 1e-9:
            W[o].fill(0.0)
            continue
        iz = 1.0 / z
        ru = fx * x * iz + cx - uv[o, 0]
        rv = fy * y * iz + cy - uv[o, 1]
        w = 1.0 / (1.0 + (ru * ru + rv * rv) / c2)
        a0, a2 = fx * iz, -fx * x * iz * iz  # d(u)/d(x, z)
        b1, b2 = fy * iz, -fy * y * iz * iz  # d(v)/d(y, z)
        for k in range(3):
            Jx[0, k] = a0 * R[c, 0, k] + a2 * R[c, 2, k]
            Jx[1, k] = b1 * R[c, 1, k] + b2 * R[c, 2, k]
        for i in range(3):
            for j in range(3):
                V[p, i, j] += w * (Jx[0, i] * Jx[0, j] + Jx[1, i] * Jx[1, j])
            gp[p, i] += w * (Jx[0, i] * ru + Jx[1, i] * rv)
        if c < nfix:
            W[o].fill(0.0)
            continue
        _pose_jacobian(Jc, a0, a2, b1, b2, x, y, z)
        f = c - nfix
        for i in range(6):
            for j in range(6):
                U[f, i, j] += w * (Jc[0, i] * Jc[0, j] + Jc[1, i] * Jc[1, j])
            gc[f, i] += w * (Jc[0, i] * ru + Jc[1, i] * rv)
            for j in range(3):
                W[o, i, j] = w * (Jc[0, i] * Jx[0, j] + Jc[1, i] * Jx[1, j])


@njit(cache=True, nogil=True)
def _inv3(A, out):
    """``out`` = inverse of the symmetric 3x3 ``A`` (cofactors); False when singular."""
    c00 = A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]
    c01 = A[0, 2] * A[2, 1] - A[0, 1] * A[2, 2]
    c02 = A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1]
    det = A[0, 0] * c00 + A[1, 0] * c01 + A[2, 0] * c02
    if not abs(det) > 0.0:
        return False
    i = 1.0 / det
    out[0, 0], out[0, 1], out[0, 2] = c00 * i, c01 * i, c02 * i
    out[1, 0], out[2, 0] = out[0, 1], out[0, 2]
    out[1, 1] = (A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0]) * i
    out[1, 2] = (A[0, 2] * A[1, 0] - A[0, 0] * A[1, 2]) * i
    out[2, 1] = out[1, 2]
    out[2, 2] = (A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]) * i
    return True


@njit(cache=True, nogil=True)
def _cholesky_solve(A, b):
    """Solve A x = b in place (``b`` becomes x; ``A``'s lower triangle becomes its Cholesky factor); False
    when A is not positive definite. Our own loop, not LAPACK: a multithreaded BLAS spinning beside the
    front end's threads costs more than this 150 x 150 factorisation."""
    n = b.size
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        if not d > 0.0:
            return False
        d = np.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for i in range(n):  # L z = b, then L^T x = z
        s = b[i]
        for k in range(i):
            s -= A[i, k] * b[k]
        b[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= A[k, i] * b[k]
        b[i] = s / A[i, i]
    return True


@njit(cache=True, nogil=True)
def _step(U, gc, V, gp, W, cam, order, start, free_pt, nfix, lam):
    """LM step (dc (F,6), dp (P,3), predicted decrease) for damping ``lam``; ok False when the reduced
    camera system is not positive definite. The reduced system is S = U - sum_p W_p V_p^-1 W_p^T,
    assembled on its upper block triangle and mirrored."""
    F, P = U.shape[0], V.shape[0]
    S = np.zeros((6 * F, 6 * F))
    b = np.zeros(6 * F)
    for f in range(F):
        for i in range(6):
            b[6 * f + i] = -gc[f, i]
            for j in range(6):
                S[6 * f + i, 6 * f + j] = U[f, i, j]
            S[6 * f + i, 6 * f + i] += lam * min(max(U[f, i, i], 1e-6), 1e32)
    Vinv = np.zeros((P, 3, 3))
    Va = np.empty((3, 3))
    Y = np.empty((W.shape[0], 6, 3))
    for p in range(P):
        if not free_pt[p]:
            continue
        for i in range(3):
            for j in range(3):
                Va[i, j] = V[p, i, j]
            Va[i, i] += lam * min(max(V[p, i, i], 1e-6), 1e32)
        Vi = Vinv[p]
        if not _inv3(Va, Vi):
            return np.zeros((F, 6)), np.zeros((P, 3)), 0.0, False
        for a in range(start[p], start[p + 1]):
            o = order[a]
            if cam[o] < nfix:
                continue
            fa = cam[o] - nfix
            for i in range(6):
                w0, w1, w2 = W[o, i, 0], W[o, i, 1], W[o, i, 2]
                y0 = w0 * Vi[0, 0] + w1 * Vi[1, 0] + w2 * Vi[2, 0]
                y1 = w0 * Vi[0, 1] + w1 * Vi[1, 1] + w2 * Vi[2, 1]
                y2 = w0 * Vi[0, 2] + w1 * Vi[1, 2] + w2 * Vi[2, 2]
                Y[o, i, 0], Y[o, i, 1], Y[o, i, 2] = y0, y1, y2
                b[6 * fa + i] += y0 * gp[p, 0] + y1 * gp[p, 1] + y2 * gp[p, 2]
            for a2 in range(start[p], start[p + 1]):
                o2 = order[a2]
                if cam[o2] < nfix or cam[o2] < cam[o]:
                    continue
                fb = cam[o2] - nfix
                for i in range(6):
                    y0, y1, y2 = Y[o, i, 0], Y[o, i, 1], Y[o, i, 2]
                    row = 6 * fa + i
                    for j in range(6):
                        S[row, 6 * fb + j] -= y0 * W[o2, j, 0] + y1 * W[o2, j, 1] + y2 * W[o2, j, 2]
    for fa in range(F):  # mirror the off-diagonal blocks
        for fb in range(fa + 1, F):
            for i in range(6):
                for j in range(6):
                    S[6 * fb + j, 6 * fa + i] = S[6 * fa + i, 6 * fb + j]
    dc = np.zeros((F, 6))
    dp = np.zeros((P, 3))
    if F > 0:
        if not _cholesky_solve(S, b):
            return dc, dp, 0.0, False
        x = b
        for f in range(F):
            for i in range(6):
                dc[f, i] = x[6 * f + i]
    pred = 0.0
    for f in range(F):
        for i in range(6):
            d = min(max(U[f, i, i], 1e-6), 1e32)
            pred += 0.5 * dc[f, i] * (lam * d * dc[f, i] - gc[f, i])
    r = np.empty(3)
    for p in range(P):
        if not free_pt[p]:
            continue
        for i in range(3):
            r[i] = -gp[p, i]
        for a in range(start[p], start[p + 1]):
            o = order[a]
            if cam[o] < nfix:
                continue
            fa = cam[o] - nfix
            for i in range(3):
                for k in range(6):
                    r[i] -= W[o, k, i] * dc[fa, k]
        for i in range(3):
            dp[p, i] = Vinv[p, i, 0] * r[0] + Vinv[p, i, 1] * r[1] + Vinv[p, i, 2] * r[2]
        for i in range(3):
            d = min(max(V[p, i, i], 1e-6), 1e32)
            pred += 0.5 * dp[p, i] * (lam * d * dp[p, i] - gp[p, i])
    return dc, dp, pred, True


@njit(cache=True, nogil=True)
def _trust_region(rho, radius, nu):
    """Ceres' Levenberg-Marquardt radius rule for a step whose gain ratio (actual / predicted decrease)
    is ``rho``: (step accepted, new radius, new nu)."""
    if rho > 1e-3:
        return True, radius / max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3), 2.0
    return False, radius / nu, 2.0 * nu


@njit(cache=True, nogil=True)
def solve_window(R, t, X, cam, pt, uv, active, nfix, fx, fy, cx, cy, loss_px, max_iterations,
                 function_tolerance):
    """Adjust ``R`` (C,3,3), ``t`` (C,3) and ``X`` (P,3) in place over the ``active`` observations (camera
    ``cam``, point row ``pt``, pixel ``uv``); returns (iterations, initial cost, final cost). A point with
    fewer than two active observations keeps its position and its observations are ignored."""
    C, P, N = R.shape[0], X.shape[0], cam.size
    F = max(C - nfix, 0)
    c2 = loss_px * loss_px
    count = np.zeros(P, dtype=np.int64)
    for o in range(N):
        if active[o]:
            count[pt[o]] += 1
    free_pt = np.empty(P, dtype=np.bool_)
    for p in range(P):
        free_pt[p] = count[p] >= 2
    use = np.zeros(N, dtype=np.bool_)
    for o in range(N):
        use[o] = active[o] and free_pt[pt[o]]
    start = np.zeros(P + 1, dtype=np.int64)  # usable observations grouped by point
    for o in range(N):
        if use[o]:
            start[pt[o] + 1] += 1
    for p in range(P):
        start[p + 1] += start[p]
    order = np.empty(start[P], dtype=np.int64)
    fill = np.empty(P, dtype=np.int64)
    for p in range(P):
        fill[p] = start[p]
    for o in range(N):
        if use[o]:
            order[fill[pt[o]]] = o
            fill[pt[o]] += 1
    U, gc = np.empty((F, 6, 6)), np.empty((F, 6))
    V, gp = np.empty((P, 3, 3)), np.empty((P, 3))
    W = np.empty((N, 6, 3))
    cost = _cost(R, t, X, cam, pt, uv, use, fx, fy, cx, cy, c2)
    cost0 = cost
    radius, nu = 1e4, 2.0
    it = 0
    R1, t1, X1 = R.copy(), t.copy(), X.copy()
    relinearize = True
    while it < max_iterations:
        it += 1
        if relinearize:
            _linearize(R, t, X, cam, pt, uv, use, nfix, fx, fy, cx, cy, c2, U, gc, V, gp, W)
        dc, dp, pred, ok = _step(U, gc, V, gp, W, cam, order, start, free_pt, nfix, 1.0 / radius)
        if ok and pred > 0.0:
            for f in range(F):
                c = f + nfix
                E = _exp_so3(dc[f, :3])
                for i in range(3):
                    for j in range(3):
                        R1[c, i, j] = E[i, 0] * R[c, 0, j] + E[i, 1] * R[c, 1, j] + E[i, 2] * R[c, 2, j]
                    t1[c, i] = E[i, 0] * t[c, 0] + E[i, 1] * t[c, 1] + E[i, 2] * t[c, 2] + dc[f, 3 + i]
            for p in range(P):
                for i in range(3):
                    X1[p, i] = X[p, i] + dp[p, i]
            new = _cost(R1, t1, X1, cam, pt, uv, use, fx, fy, cx, cy, c2)
            rho = (cost - new) / pred
        else:
            new, rho = cost, -1.0
        relinearize, radius, nu = _trust_region(rho, radius, nu)
        if relinearize:
            for c in range(nfix, C):
                for i in range(3):
                    t[c, i] = t1[c, i]
                    for j in range(3):
                        R[c, i, j] = R1[c, i, j]
            for p in range(P):
                for i in range(3):
                    X[p, i] = X1[p, i]
            done = (cost - new) <= function_tolerance * cost
            cost = new
            if done:
                break
        elif radius < 1e-32:
            break
    return it, cost0, cost


@njit(cache=True, nogil=True)
def reprojection(R, t, X, cam, uv, fx, fy, cx, cy):
    """(pixel error, depth) of observation ``o``: point ``X[o]`` seen by camera ``cam[o]`` at ``uv[o]``
    (rows match; error inf where the depth is not positive)."""
    n = cam.size
    err, z = np.empty(n), np.empty(n)
    for o in range(n):
        c = cam[o]
        x, y, d = _to_cam(R, t, c, X, o)
        z[o] = d
        dd = d if abs(d) > 1e-12 else 1e-12
        ru = x / dd * fx + cx - uv[o, 0]
        rv = y / dd * fy + cy - uv[o, 1]
        err[o] = np.sqrt(ru * ru + rv * rv)
    return err, z


class NumbaWindowSolve:
    """``solve(removed, iterations) -> (T_world_cam, X)`` on one :class:`vo.backend.BundleJob` (the
    interface of :class:`vo.bundle_ceres.CeresWindowSolve`); ``removed`` (mask over the job's observations,
    or None) leaves those out from then on."""

    def __init__(self, K, image_size, opt, job, row):
        K = np.asarray(K, dtype=np.float64)
        self.intr = (float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
        self.opt, self.job = opt, job
        T = np.asarray(job.T_world_cam, dtype=np.float64)
        self.R = np.ascontiguousarray(np.transpose(T[:, :3, :3], (0, 2, 1)))  # cam_from_world
        self.t = np.ascontiguousarray(-np.einsum("nij,nj->ni", self.R, T[:, :3, 3]))
        self.X = np.array(job.X, dtype=np.float64, copy=True)
        self.cam = np.ascontiguousarray(job.ki, dtype=np.int64)
        self.pt = np.ascontiguousarray(row, dtype=np.int64)
        self.uv = np.ascontiguousarray(job.uv, dtype=np.float64)
        self.active = np.ones(self.cam.size, dtype=np.bool_)
        self.iterations = 0

    def solve(self, removed, iterations: int):
        if removed is not None:
            self.active &= ~np.asarray(removed, dtype=bool)
        it, _, _ = solve_window(self.R, self.t, self.X, self.cam, self.pt, self.uv, self.active,
                                int(self.job.nfix), *self.intr, float(self.opt.loss_px), int(iterations),
                                float(self.opt.function_tolerance))
        self.iterations += int(it)
        T = np.zeros((self.R.shape[0], 4, 4))
        T[:, :3, :3] = np.transpose(self.R, (0, 2, 1))
        T[:, :3, 3] = -np.einsum("nji,nj->ni", self.R, self.t)
        T[:, 3, 3] = 1.0
        T[: self.job.nfix] = self.job.T_world_cam[: self.job.nfix]  # bit-exact gauge
        return T, self.X.copy()


@njit(cache=True, nogil=True)
def refine_pose(R, t, X, uv, fx, fy, cx, cy, loss_px, max_iterations, function_tolerance):
    """Pose-only version of :func:`solve_window`: camera ``(R, t)`` (cam_from_world, adjusted in place) on
    fixed points ``X`` (N,3) seen at pixels ``uv`` (N,2), same cost and step rule; returns (iterations,
    initial cost, final cost)."""
    n = X.shape[0]
    cam = np.zeros(n, dtype=np.int64)
    pt = np.arange(n)
    use = np.ones(n, dtype=np.bool_)
    c2 = loss_px * loss_px
    Rs, ts = np.empty((1, 3, 3)), np.empty((1, 3))  # the current pose as camera 0 of a one-camera window
    for i in range(3):
        ts[0, i] = t[i]
        for j in range(3):
            Rs[0, i, j] = R[i, j]
    cost = _cost(Rs, ts, X, cam, pt, uv, use, fx, fy, cx, cy, c2)
    cost0 = cost
    H, g = np.zeros((6, 6)), np.zeros(6)
    A, x = np.empty((6, 6)), np.empty(6)
    R1, t1 = np.empty((1, 3, 3)), np.empty((1, 3))
    Jc = np.empty((2, 6))
    radius, nu = 1e4, 2.0
    it = 0
    relinearize = True
    while it < max_iterations:
        it += 1
        if relinearize:
            for i in range(6):
                g[i] = 0.0
                for j in range(6):
                    H[i, j] = 0.0
            for o in range(n):
                Xc0, Xc1, z = _to_cam(Rs, ts, 0, X, o)
                if z <= 1e-9:
                    continue
                iz = 1.0 / z
                ru = fx * Xc0 * iz + cx - uv[o, 0]
                rv = fy * Xc1 * iz + cy - uv[o, 1]
                w = 1.0 / (1.0 + (ru * ru + rv * rv) / c2)
                a0, a2 = fx * iz, -fx * Xc0 * iz * iz
                b1, b2 = fy * iz, -fy * Xc1 * iz * iz
                _pose_jacobian(Jc, a0, a2, b1, b2, Xc0, Xc1, z)
                for i in range(6):
                    for j in range(6):
                        H[i, j] += w * (Jc[0, i] * Jc[0, j] + Jc[1, i] * Jc[1, j])
                    g[i] += w * (Jc[0, i] * ru + Jc[1, i] * rv)
        lam = 1.0 / radius
        for i in range(6):
            for j in range(6):
                A[i, j] = H[i, j]
            A[i, i] += lam * min(max(H[i, i], 1e-6), 1e32)
            x[i] = -g[i]
        ok = _cholesky_solve(A, x)
        pred = 0.0
        if ok:
            for i in range(6):
                pred += 0.5 * x[i] * (lam * min(max(H[i, i], 1e-6), 1e32) * x[i] - g[i])
        if ok and pred > 0.0:
            E = _exp_so3(x[:3])
            for i in range(3):
                for j in range(3):
                    R1[0, i, j] = E[i, 0] * R[0, j] + E[i, 1] * R[1, j] + E[i, 2] * R[2, j]
                t1[0, i] = E[i, 0] * t[0] + E[i, 1] * t[1] + E[i, 2] * t[2] + x[3 + i]
            new = _cost(R1, t1, X, cam, pt, uv, use, fx, fy, cx, cy, c2)
            rho = (cost - new) / pred
        else:
            new, rho = cost, -1.0
        relinearize, radius, nu = _trust_region(rho, radius, nu)
        if relinearize:
            for i in range(3):
                t[i] = ts[0, i] = t1[0, i]
                for j in range(3):
                    R[i, j] = Rs[0, i, j] = R1[0, i, j]
            done = (cost - new) <= function_tolerance * cost
            cost = new
            if done:
                break
        elif radius < 1e-32:
            break
    return it, cost0, cost


def _warm_problem():
    rng = np.random.default_rng(0)
    X = np.c_[rng.uniform(-2, 2, 12), rng.uniform(-1, 1, 12), rng.uniform(4, 8, 12)]
    R = np.repeat(np.eye(3)[None], 3, axis=0)
    t = np.c_[np.zeros(3), np.zeros(3), -0.3 * np.arange(3)]
    cam, pt = np.repeat(np.arange(3), 12), np.tile(np.arange(12), 3)
    Xc = X[pt] + t[cam]
    uv = 100.0 * Xc[:, :2] / Xc[:, 2:] + 50.0
    return R, t, X, cam, pt, uv


def warm_up_window() -> None:
    """Compile (or load from the cache) the window solve on a tiny problem."""
    R, t, X, cam, pt, uv = _warm_problem()
    solve_window(R, t, X.copy(), cam, pt, uv, np.ones(cam.size, dtype=np.bool_), 1, 100.0, 100.0, 50.0, 50.0,
                 1.0, 2, 1e-6)


def warm_up_pose() -> None:
    """Compile (or load from the cache) the pose on the map (pose-only refinement, reprojection errors)."""
    R, t, X, cam, pt, uv = _warm_problem()
    refine_pose(np.eye(3), np.zeros(3), X, uv[:12], 100.0, 100.0, 50.0, 50.0, 1.0, 2, 1e-6)
    reprojection(R, t, X[pt], cam, uv, 100.0, 100.0, 50.0, 50.0)


def warm_up() -> None:
    """Compile (or load from the cache) both solves on a tiny problem, so no frame of a run waits for it:
    :func:`warm_up_window` and :func:`warm_up_pose`."""
    warm_up_window()
    warm_up_pose()
