"""Normalized linear recursions of the switching filter.

The context filter and its smoother are both recursions of the form

    x_t = a_t * x_{t-1} + c_t * (d_t . x_{t-1})

(a diagonal plus a rank-one update: "stay in a context" plus "switch from anywhere").
A plain Python loop costs a few microseconds a step. For long sequences the run is cut
into blocks: one vectorized sweep over all blocks at once builds each block's transfer
matrix, a short loop chains the blocks, and a second vectorized sweep fills in every
step. Work is O(T k^2) with only about 2 sqrt(T) Python-level iterations.

When numba is installed (it is a dependency of the package) the plain loop is compiled
instead, which is another 10-50x faster; the numpy path stays as the fallback and as the
reference the tests compare against.
"""

from __future__ import annotations

import numpy as np

__all__ = ["forward", "backward", "filter_chain", "COMPILED"]

_LOOP_MAX = 48  # below this many steps the plain loop is faster


def _loop(a, c, d, x0):
    n, k = a.shape
    out = np.empty((n, k))
    logz = np.empty(n)
    x = x0
    for t in range(n):
        y = a[t] * x + c[t] * (d[t] @ x)
        s = y.sum()
        if not s > 0:
            raise FloatingPointError("recursion underflow: every context has zero likelihood")
        x = y / s
        out[t] = x
        logz[t] = np.log(s)
    return out, logz


def _blocked(a, c, d, x0):
    n, k = a.shape
    length = max(8, int(np.sqrt(n)))
    nb = -(-n // length)
    pad = nb * length - n
    if pad:  # identity steps: a = 1, c = 0
        a = np.vstack([a, np.ones((pad, k))])
        c = np.vstack([c, np.zeros((pad, k))])
        d = np.vstack([d, np.zeros((pad, k))])
    a = a.reshape(nb, length, k)
    c = c.reshape(nb, length, k)
    d = d.reshape(nb, length, k)
    # Sweep 1: transfer matrices P_b = M_L ... M_1 of every block (rescaled each step).
    p = np.broadcast_to(np.eye(k), (nb, k, k)).copy()
    for t in range(length):
        p = a[:, t, :, None] * p + c[:, t, :, None] * (d[:, t, None, :] @ p)
        p /= p.max(axis=(1, 2), keepdims=True)
    # Chain the blocks: the starting vector of each block.
    starts = np.empty((nb, k))
    x = x0
    for b in range(nb):
        starts[b] = x
        y = p[b] @ x
        x = y / y.sum()
    # Sweep 2: every step of every block from its starting vector.
    out = np.empty((nb, length, k))
    logz = np.empty((nb, length))
    x = starts
    for t in range(length):
        y = a[:, t] * x + c[:, t] * np.einsum("bk,bk->b", d[:, t], x)[:, None]
        s = y.sum(axis=1)
        if not np.all(s > 0):
            raise FloatingPointError("recursion underflow: every context has zero likelihood")
        x = y / s[:, None]
        out[:, t] = x
        logz[:, t] = np.log(s)
    return out.reshape(-1, k)[:n], logz.reshape(-1)[:n]


def _compiled():
    try:
        from numba import njit
    except ImportError:  # pragma: no cover - numba is a declared dependency
        return None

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
        beta, x, y = np.empty((n, k)), start.copy(), np.empty(k)
        for j in range(k):
            beta[n - 1, j] = start[j]
        for t in range(n - 2, -1, -1):
            dx = 0.0
            for j in range(k):
                dx += sw[t + 1, j] * x[j]
            for j in range(k):
                y[j] = stay[t + 1, j] * x[j] + 1.0 * dx
            s = 0.0
            for j in range(k):
                s += y[j]
            if not s > 0.0:
                return beta, t
            for j in range(k):
                x[j] = y[j] / s
                beta[t, j] = x[j]
        return beta, -1

    return loop, chain, smoother


_NB_LOOP, _NB_CHAIN, _NB_BACKWARD = _compiled() or (None, None, None)
COMPILED = _NB_LOOP is not None  # numba kernels in use (False: the numpy fallbacks)


def _underflow() -> FloatingPointError:
    return FloatingPointError("recursion underflow: every context has zero likelihood")


def _run(a, c, d, x0):
    if _NB_LOOP is not None:
        out, logz, bad = _NB_LOOP(
            np.ascontiguousarray(a), np.ascontiguousarray(c), np.ascontiguousarray(d),
            np.ascontiguousarray(x0, dtype=float),
        )
        if bad >= 0:
            raise _underflow()
        return out, logz
    if len(a) <= _LOOP_MAX:
        return _loop(a, c, d, x0)
    return _blocked(a, c, d, x0)


def forward(stay: np.ndarray, switch: np.ndarray, alpha0: np.ndarray):
    """Filter x_t = stay_t * x_{t-1} + switch_t * sum(x_{t-1}).

    ``stay`` and ``switch`` are (T, k) likelihood factors, ``alpha0`` the normalized
    prior. Returns the normalized posteriors (T, k) and the log normalizers (T,), whose
    values are log P(observation_t | observations before t).
    """
    stay = np.ascontiguousarray(stay, dtype=float)
    switch = np.ascontiguousarray(switch, dtype=float)
    if _NB_LOOP is not None:  # no rows of d: all ones
        return _run(stay, switch, np.zeros((0, stay.shape[1])), alpha0)
    return _run(stay, switch, np.ones_like(stay), np.asarray(alpha0, dtype=float))


def backward(stay: np.ndarray, switch: np.ndarray) -> np.ndarray:
    """Smoother messages for :func:`forward`'s model, each normalized to sum 1.

    Returns beta (T, k) with beta[t] proportional to P(observations after t | context_t).
    """
    stay = np.asarray(stay, dtype=float)
    n, k = stay.shape
    if n == 0:
        return np.empty((0, k))
    start = np.full(k, 1.0 / k)
    if _NB_BACKWARD is not None:
        beta, bad = _NB_BACKWARD(np.ascontiguousarray(stay),
                                 np.ascontiguousarray(switch, dtype=float), start)
        if bad >= 0:
            raise _underflow()
        return beta
    # beta_{t-1} = stay_t * beta_t + 1 * (switch_t . beta_t), run in reverse time.
    a = stay[::-1][:-1]
    d = np.asarray(switch, dtype=float)[::-1][:-1]
    c = np.ones_like(a)
    if len(a) == 0:
        return start[None, :]
    rev, _ = _run(a, c, d, start)
    return np.vstack([rev[::-1], start[None, :]])


def filter_chain(trans, entry, weights, switch: float, prev: np.ndarray, cur: np.ndarray,
                 alpha0: np.ndarray, compiled: bool = True):
    """:func:`forward` over the switching model's factors of the transitions prev -> cur
    (``stay = (1 - switch) trans[prev, cur]``, ``sw = switch weights entry[cur]``, as in
    ``ContextModels.factors``), in one compiled pass: the learner's per-sample filter.
    Bit-identical to ``forward(*models.factors(prev, cur), alpha0)`` on the compiled path;
    ``compiled=False`` (or no numba) runs exactly that."""
    if compiled and _NB_CHAIN is not None:
        out, logz, bad = _NB_CHAIN(trans, entry, weights, float(switch),
                                   np.asarray(prev, dtype=np.int64),
                                   np.asarray(cur, dtype=np.int64),
                                   np.ascontiguousarray(alpha0, dtype=float))
        if bad >= 0:
            raise _underflow()
        return out, logz
    stay = (1.0 - switch) * trans[prev, cur]
    sw = switch * weights * entry[cur]
    if not compiled:
        return (_loop if len(stay) <= _LOOP_MAX else _blocked)(
            stay, sw, np.ones_like(stay), np.asarray(alpha0, dtype=float))
    return forward(stay, sw, alpha0)
