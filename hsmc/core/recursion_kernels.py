"""The switching recursions' compiled kernels (numba), for :mod:`hsmc.core.recursion`.

Module-level functions, not closures: numba's on-disk cache finds a kernel that calls
other kernels (``settle``, ``through``, ``into``) only when they are globals; as closures
the six recursions were compiled again in every process (about 5 s at start-up, in every
``hsmc`` command and test subprocess). Each kernel's numpy reference is in
:mod:`hsmc.core.recursion`, and the tests hold the two to the same bits.
"""

from __future__ import annotations

import numpy as np

from .jit import COMPILED, njit

__all__ = ["COMPILED", "chain", "chain_follow", "loop", "loop_follow", "smoother",
           "smoother_follow"]


# nogil: the re-clustering job runs these in a thread next to the receive path, which
# must not wait for the GIL while a long recursion runs. cache: no compile at start-up.
@njit(cache=True, nogil=True, inline="always")
def settle(y, x, out, logz, t):  # pragma: no cover - compiled
    """Normalize step t's y into x and the outputs; False on underflow."""
    s = 0.0
    for j in range(len(y)):
        s += y[j]
    if not s > 0.0:
        return False
    for j in range(len(y)):
        x[j] = y[j] / s
        out[t, j] = x[j]
    logz[t] = np.log(s)
    return True

@njit(cache=True, nogil=True)
def loop(a, c, d, x0):  # pragma: no cover - compiled
    # d with no rows: all ones (the forward filter), without the (T, k) array
    n, k = a.shape
    ones = d.shape[0] == 0
    out, logz, x, y = np.empty((n, k)), np.empty(n), x0.copy(), np.empty(k)
    for t in range(n):
        dx = 0.0
        for j in range(k):
            dx += (1.0 if ones else d[t, j]) * x[j]
        for j in range(k):
            y[j] = a[t, j] * x[j] + c[t, j] * dx
        if not settle(y, x, out, logz, t):
            return out, logz, t
    return out, logz, -1

@njit(cache=True, nogil=True)
def chain(trans, entry, weights, switch, prev, cur, x0):  # pragma: no cover - compiled
    # ``loop`` on the factors of ContextModels.factors, gathered as it goes: the same
    # floating-point operations in the same order (1.0 * x is exact), so the same bits,
    # without building the (T, k) factor arrays first.
    n, k = len(prev), trans.shape[2]
    out, logz, x, y = np.empty((n, k)), np.empty(n), x0.copy(), np.empty(k)
    keep = 1.0 - switch
    for t in range(n):
        p, q = prev[t], cur[t]
        dx = 0.0
        for j in range(k):
            dx += 1.0 * x[j]
        for j in range(k):
            y[j] = (keep * trans[p, q, j]) * x[j] + ((switch * weights[j]) * entry[q, j]) * dx
        if not settle(y, x, out, logz, t):
            return out, logz, t
    return out, logz, -1

@njit(cache=True, nogil=True)
def smoother(stay, sw, start):  # pragma: no cover - compiled
    # ``loop`` over the reversed factors (a = stay, c = 1, d = sw, one step later),
    # walked backwards in place: the same operations without the reversed copies
    n, k = stay.shape
    beta, x, y, scratch = np.empty((n, k)), start.copy(), np.empty(k), np.empty(n)
    for j in range(k):
        beta[n - 1, j] = start[j]
    for t in range(n - 2, -1, -1):
        dx = 0.0
        for j in range(k):
            dx += sw[t + 1, j] * x[j]
        for j in range(k):
            y[j] = stay[t + 1, j] * x[j] + 1.0 * dx
        if not settle(y, x, beta, scratch, t):  # (scratch: its log, unused)
            return beta, t
    return beta, -1

@njit(cache=True, nogil=True, inline="always")
def through(x, follow, xf, flat):  # pragma: no cover - compiled
    # xf = x @ F, each column summed over the rows in order from 0.0 (numpy: _through);
    # equal rows: sum(x) times the row
    k = len(x)
    if flat:
        s = 0.0
        for r in range(k):
            s += x[r]
        for j in range(k):
            xf[j] = s * follow[0, j]
        return
    for j in range(k):
        acc = 0.0
        for r in range(k):
            acc += x[r] * follow[r, j]
        xf[j] = acc

@njit(cache=True, nogil=True, inline="always")
def into(follow, v, fv, flat):  # pragma: no cover - compiled
    # fv = F @ v, each row summed over the columns in order from 0.0 (numpy: _into);
    # equal rows: the one dot product w . v
    if not flat:
        through(v, follow.T, fv, False)
        return
    acc = 0.0
    for r in range(len(v)):
        acc += follow[0, r] * v[r]
    fv[:] = acc

@njit(cache=True, nogil=True)
def loop_follow(a, c, follows, flat, route, x0, mix):  # pragma: no cover - compiled
    # ``mix`` (n, k): also keeps each step's x_{t-1} @ F_t, which the EM's posterior
    # step needs again (:func:`hsmc.core.em_kernels.posterior_follow`); (0, k): not kept
    n, k = a.shape
    out, logz, x, y, xf = np.empty((n, k)), np.empty(n), x0.copy(), np.empty(k), np.empty(k)
    keep = mix.shape[0] > 0
    for t in range(n):
        through(x, follows[route[t]], xf, flat[route[t]])
        if keep:
            for j in range(k):
                mix[t, j] = xf[j]
        for j in range(k):
            y[j] = a[t, j] * x[j] + c[t, j] * xf[j]
        if not settle(y, x, out, logz, t):
            return out, logz, t
    return out, logz, -1

@njit(cache=True, nogil=True)
def chain_follow(trans, entry, follows, flat, route, switch, prev, cur,
                 x0):  # pragma: no cover - compiled
    # loop_follow on ContextModels.factors, gathered as it goes (the same bits)
    n, k = len(prev), trans.shape[2]
    out, logz, x, y, xf = np.empty((n, k)), np.empty(n), x0.copy(), np.empty(k), np.empty(k)
    keep = 1.0 - switch
    for t in range(n):
        p, q = prev[t], cur[t]
        through(x, follows[route[t]], xf, flat[route[t]])
        for j in range(k):
            y[j] = (keep * trans[p, q, j]) * x[j] + (switch * entry[q, j]) * xf[j]
        if not settle(y, x, out, logz, t):
            return out, logz, t
    return out, logz, -1

@njit(cache=True, nogil=True)
def smoother_follow(stay, sw, follows, flat, route, start):  # pragma: no cover
    # b_{t-1} = stay_t b_t + F_t @ (sw_t b_t)
    n, k = stay.shape
    beta, x, y, scratch = np.empty((n, k)), start.copy(), np.empty(k), np.empty(n)
    v, fv = np.empty(k), np.empty(k)
    for j in range(k):
        beta[n - 1, j] = start[j]
    for t in range(n - 2, -1, -1):
        for j in range(k):
            v[j] = sw[t + 1, j] * x[j]
        into(follows[route[t + 1]], v, fv, flat[route[t + 1]])
        for j in range(k):
            y[j] = stay[t + 1, j] * x[j] + fv[j]
        if not settle(y, x, beta, scratch, t):  # (scratch: its log, unused)
            return beta, t
    return beta, -1
