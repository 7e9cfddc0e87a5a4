"""A plain NumPy X-means, written from the description in kernels/xmeans.py, for the tests.

It draws its random numbers from the same JAX keys (``jax.random.split`` and
``kernels.kmeans.seeding_uniforms``) so that both implementations seed alike; everything
else is NumPy in float64, loops and all."""

import math

import jax
import numpy as np

from kernels.kmeans import seeding_uniforms


def sqd(X, C):
    return ((X[:, None, :] - C[None, :, :]) ** 2).sum(-1)


def draw(weights, u):
    w = weights if weights.sum() > 0 else np.ones_like(weights)
    cdf = np.cumsum(w)
    return np.clip(np.searchsorted(cdf, u * cdf[-1], side="right"), 0, len(w) - 1)


def plusplus(X, k, key, w):
    u = np.asarray(seeding_uniforms(key, k), np.float64)
    centers = [X[draw(w, u[0, :1])[0]]]
    closest = sqd(X, np.array(centers))[:, 0]
    for i in range(1, k):
        cand = draw(w * closest, u[i])
        new = np.minimum(closest[None, :], sqd(X, X[cand]).T)
        best = int(np.argmin((new * w[None, :]).sum(1)))
        centers.append(X[cand[best]])
        closest = new[best]
    return np.array(centers)


def lloyd(X, w, centers, active, max_iter, tol):
    centers = centers.copy()
    for _ in range(max_iter):
        d = np.where(active[None, :], sqd(X, centers), np.inf)
        labels = d.argmin(1)
        new = centers.copy()
        far = np.where(w > 0, d[np.arange(len(X)), labels], -1.0)
        order = np.argsort(-far, kind="stable")
        r = 0
        for j in range(len(centers)):
            if not active[j]:
                continue
            m = w[labels == j].sum()
            if m > 0:
                new[j] = (w[labels == j, None] * X[labels == j]).sum(0) / m
            else:
                new[j] = X[order[min(r, len(X) - 1)]]
                r += 1
        shift = ((new - centers) ** 2).sum()
        centers = new
        if shift <= tol:
            break
    d = np.where(active[None, :], sqd(X, centers), np.inf)
    return centers, d.argmin(1)


def bic(sse, counts, dim):
    k, r = len(sse), counts.sum()
    var = sse.sum() / (dim * (r - k)) if r > k else 0.0
    if r <= k or var <= 0 or (counts <= 0).any():
        return -np.inf
    loglik = (counts * np.log(counts / r)).sum() - 0.5 * r * dim * math.log(2 * math.pi * var)
    loglik -= 0.5 * dim * (r - k)
    return loglik - 0.5 * k * (dim + 1) * math.log(r)


def stats(X, w, centers, labels, idx):
    d = sqd(X, centers)
    sse = np.array([(w * d[:, j])[labels == j].sum() for j in idx])
    cnt = np.array([w[labels == j].sum() for j in idx])
    return sse, cnt


def xmeans(X, key, kmax=20, kmin=1, tol=1e-4, max_iter=300, patience=3):
    """BIC X-means with full search, as kernels.xmeans.xmeans (criterion "bic")."""
    X = np.asarray(X, np.float64)
    n, dim = X.shape
    w = np.ones(n)
    abs_tol = tol * X.var(0).mean()
    key, sub = jax.random.split(key)
    centers = np.zeros((kmax, dim))
    centers[:kmin] = plusplus(X, kmin, sub, w)
    active = np.arange(kmax) < kmin
    best = (-np.inf, centers.copy(), active.copy())
    stale = 0
    for _ in range(kmax):
        if active.sum() >= kmax or stale >= patience:
            break
        key, sub = jax.random.split(key)
        centers, labels = lloyd(X, w, centers, active, max_iter, abs_tol)
        idx = np.flatnonzero(active)
        score = bic(*stats(X, w, centers, labels, idx), dim)
        if score > best[0]:
            best = (score, centers.copy(), active.copy())
            stale = 0
        else:
            stale += 1
        keys = jax.random.split(sub, kmax)
        gains, kids = np.full(kmax, -np.inf), np.zeros((kmax, 2, dim))
        for j in idx:
            wc = np.where(labels == j, w, 0.0)
            if wc.sum() < 2:
                continue
            c2, l2 = lloyd(X, wc, plusplus(X, 2, keys[j], wc), np.ones(2, bool), max_iter, abs_tol)
            d2 = sqd(X, c2)
            c_sse = np.array([(wc * d2[:, i])[l2 == i].sum() for i in range(2)])
            c_n = np.array([wc[l2 == i].sum() for i in range(2)])
            p_sse = (wc * sqd(X, centers[j][None])[:, 0]).sum()
            g = bic(c_sse, c_n, dim) - bic(np.array([p_sse]), np.array([wc.sum()]), dim)
            gains[j], kids[j] = (g if np.isfinite(g) else -np.inf), c2
        order = np.argsort(-gains, kind="stable")
        free = kmax - active.sum()
        accept = [j for r, j in enumerate(order) if gains[j] > 0 and r < free]
        if not accept and np.isfinite(gains[order[0]]):
            accept = [order[0]]
        if not accept:
            break
        slots = [j for j in range(kmax) if not active[j]]
        for r, j in enumerate(accept):
            centers[j] = kids[j][0]
            centers[slots[r]] = kids[j][1]
            active[slots[r]] = True
    centers, labels = lloyd(X, w, centers, active, max_iter, abs_tol)
    last = bic(*stats(X, w, centers, labels, np.flatnonzero(active)), dim)
    if best[0] > last:
        centers, active = best[1], best[2]
        centers, labels = lloyd(X, w, centers, active, max_iter, abs_tol)
    return centers, active, labels
