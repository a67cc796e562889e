"""The chain fit: an N-link centre polyline fitted to a blob's pixels (Gauss-Newton).

The model lives in pixel coordinates: ``params = (u_1, v_1, phi_1..phi_N)``, shape (2 + N,)
[px, rad], where ``(u_1, v_1)`` is the free end of link 1 and ``phi_i`` is the image angle of
link ``i`` (image ``v`` points down, so ``phi = -theta`` of the world angle); link lengths
``lengths_px``, shape (N,) [px], are known.

* :func:`_chain_px` - params -> joints, shape (N + 1, 2) [px]; :func:`_reverse_params` - the
  same polyline traversed from the other end.
* :func:`_project` - nearest link, link parameter and residual of pixels (M, 2) [px].
* :func:`_fit_chain` - darkness-weighted Gauss-Newton fit of the centre line to pixels, with
  outlier rejection; returns params, weighted mean squared distance [px^2] and per-pixel
  distances [px].
* :func:`_init_from_blob` - a start for (re)acquisition: the blob split along its principal
  axis (:func:`_pca_line`) in proportion to the link lengths.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray


def _chain_px(params: NDArray[np.float64], lengths_px: NDArray[np.float64]) -> NDArray[np.float64]:
    """Joints (N+1, 2) [px] of the pixel-space chain."""
    phi = params[2:]
    steps = np.stack([np.cos(phi), np.sin(phi)], axis=1) * lengths_px[:, None]
    out = np.empty((phi.shape[0] + 1, 2))
    out[0] = params[:2]
    out[1:] = params[:2] + np.cumsum(steps, axis=0)
    return out


def _reverse_params(params: NDArray[np.float64], lengths_px: NDArray[np.float64]) -> NDArray:
    """Same polyline, traversed from the other end."""
    j = _chain_px(params, lengths_px)
    return np.concatenate([j[-1], params[:1:-1] + math.pi])


def _project(
    q: NDArray[np.float64], joints: NDArray[np.float64], lengths_px: NDArray[np.float64]
) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]:
    """Nearest link k (M,), its parameter s in [0, 1] (M,) and residual q - c (M, 2)."""
    n = lengths_px.shape[0]
    qx, qy = q[:, 0], q[:, 1]
    m = qx.shape[0]
    s_all = np.empty((n, m))
    ex_all = np.empty((n, m))
    ey_all = np.empty((n, m))
    for i in range(n):
        ax, ay = joints[i]
        dx, dy = joints[i + 1] - joints[i]
        rx = qx - ax
        ry = qy - ay
        s = np.clip((rx * dx + ry * dy) * (1.0 / (lengths_px[i] ** 2)), 0.0, 1.0)
        s_all[i] = s
        ex_all[i] = rx - s * dx
        ey_all[i] = ry - s * dy
    if n == 1:
        k = np.zeros(m, dtype=np.intp)
        return k, s_all[0], np.stack([ex_all[0], ey_all[0]], axis=1)
    k = np.argmin(ex_all * ex_all + ey_all * ey_all, axis=0)
    idx = np.arange(m)
    return k, s_all[k, idx], np.stack([ex_all[k, idx], ey_all[k, idx]], axis=1)


def _fit_chain(
    q: NDArray[np.float64],
    w: NDArray[np.float64],
    init: NDArray[np.float64],
    lengths_px: NDArray[np.float64],
    outlier_px: float,
    max_iter: int,
    tol_px: float = 1e-3,
) -> tuple[NDArray[np.float64], float, NDArray[np.float64]]:
    """Gauss-Newton fit of the chain centre line to weighted pixels.

    Interior pixels contribute their signed normal distance to their nearest link,
    pixels beyond a link end (round caps, convex side of joints) their 2-D offset
    from that end point.  With ``c(p)`` the closest centre-line point at fixed link
    parameter ``s``, ``dc/dphi_j = L_j n_j f_j`` where ``n_j`` is the normal of link
    ``j`` and ``f_j`` is 1 for links before the pixel's link, ``s`` for its own link
    and 0 after it.

    Parameters
    ----------
    q : ndarray, shape (M, 2)
        Pixel centres ``(u, v)`` [px].
    w : ndarray, shape (M,)
        Pixel weights.
    init : ndarray, shape (2 + N,)
        Start ``(u_1, v_1, phi_1..phi_N)`` [px, rad] (image angles).
    lengths_px : ndarray, shape (N,)
        Link lengths [px].
    outlier_px : float
        Pixels farther than this from the centre line are ignored after two
        iterations [px].
    max_iter : int
        Iteration cap.
    tol_px : float, default 1e-3
        Stop when no joint moves more than this [px].

    Returns
    -------
    params : ndarray, shape (2 + N,)
    cost : float
        Weighted mean squared distance [px^2].
    dist : ndarray, shape (M,)
        Final distance of every pixel to the centre line [px].
    """
    n = lengths_px.shape[0]
    p = init.astype(float).copy()
    m = q.shape[0]
    idx = np.arange(m)
    jn = np.arange(n)
    ltot = float(lengths_px.sum())
    for it in range(max_iter):
        joints = _chain_px(p, lengths_px)
        k, s, r2 = _project(q, joints, lengths_px)
        if it >= 2:
            dist = np.sqrt(r2[:, 0] ** 2 + r2[:, 1] ** 2)
            ww = np.where(dist > outlier_px, 0.0, w)
        else:
            ww = w
        phi = p[2:]
        nx, ny = -np.sin(phi), np.cos(phi)  # link normals (N,)
        f = (jn[None, :] < k[:, None]).astype(float)
        f[idx, k] = s
        f *= lengths_px
        jx = np.empty((m, 2 + n))
        jy = np.empty((m, 2 + n))
        jx[:, 0], jx[:, 1] = 1.0, 0.0
        jy[:, 0], jy[:, 1] = 0.0, 1.0
        jx[:, 2:] = f * nx
        jy[:, 2:] = f * ny
        interior = (s > 1e-9) & (s < 1.0 - 1e-9)
        nkx, nky = nx[k], ny[k]
        # row 0: interior -> -(n_k . J), end -> -J_x ; row 1: interior -> 0, end -> -J_y
        ci = interior[:, None]
        a0 = np.where(ci, -(nkx[:, None] * jx + nky[:, None] * jy), -jx)
        b0 = np.where(interior, nkx * r2[:, 0] + nky * r2[:, 1], r2[:, 0])
        end = ~interior
        a1 = -jy[end]
        b1 = r2[end, 1]
        w1 = ww[end]
        h = a0.T @ (ww[:, None] * a0) + a1.T @ (w1[:, None] * a1)
        g = a0.T @ (ww * b0) + a1.T @ (w1 * b1)
        h[np.diag_indices(2 + n)] *= 1.0 + 1e-6
        h[np.diag_indices(2 + n)] += 1e-9
        try:
            step = -np.linalg.solve(h, g)
        except np.linalg.LinAlgError:
            break
        # guard against wild steps from a poor start
        step[:2] = np.clip(step[:2], -5.0, 5.0)
        step[2:] = np.clip(step[2:], -0.3, 0.3)
        p += step
        if max(abs(step[0]), abs(step[1])) + ltot * float(np.max(np.abs(step[2:]))) < tol_px:
            break
    joints = _chain_px(p, lengths_px)
    k, s, r2 = _project(q, joints, lengths_px)
    dist = np.sqrt(r2[:, 0] ** 2 + r2[:, 1] ** 2)
    cost = float(np.sum(w * dist**2) / max(np.sum(w), 1e-12))
    return p, cost, dist


def _pca_line(
    q: NDArray[np.float64], w: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Weighted centroid (2,) and principal direction (2,) of points."""
    ws = max(float(w.sum()), 1e-12)
    c = (w[:, None] * q).sum(axis=0) / ws
    dq = q - c
    cov = np.einsum("m,mi,mj->ij", w, dq, dq) / ws
    evals, evecs = np.linalg.eigh(cov)
    return c, evecs[:, -1]


def _init_from_blob(
    q: NDArray[np.float64], w: NDArray[np.float64], lengths_px: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Straight-ish chain initial guess: split the blob along its principal axis."""
    c, e1 = _pca_line(q, w)
    t = (q - c) @ e1
    tmin, tmax = float(t.min()), float(t.max())
    n = lengths_px.shape[0]
    edges = tmin + (tmax - tmin) * np.concatenate([[0.0], np.cumsum(lengths_px) / lengths_px.sum()])
    phis = np.empty(n)
    for i in range(n):
        sel = (t >= edges[i]) & (t <= edges[i + 1])
        d = e1
        if np.count_nonzero(sel) >= 3:
            _, d = _pca_line(q[sel], w[sel])
            if d @ e1 < 0:
                d = -d
        phis[i] = math.atan2(d[1], d[0])
    steps = np.stack([np.cos(phis), np.sin(phis)], axis=1) * lengths_px[:, None]
    rel_joints = np.concatenate([[[0.0, 0.0]], np.cumsum(steps, axis=0)])
    mids = 0.5 * (rel_joints[:-1] + rel_joints[1:])
    start = c - (lengths_px[:, None] * mids).sum(axis=0) / lengths_px.sum()
    return np.concatenate([start, phis])
