"""Normalized linear recursions of the switching filter.

The context filter and its smoother are both recursions of the form

    x_t = a_t * x_{t-1} + c_t * (d_t . x_{t-1})

(a diagonal plus a rank-one update: "stay in a context" plus "switch from anywhere").
With succession matrices (``routes = (follows, route)``: transition t's switch lands by
``F_t = follows[route[t]]``, row c: where a switch out of c lands) the update is
``x_t = a_t * x_{t-1} + c_t * (x_{t-1} @ F_t)`` forward and
``b_{t-1} = a_t * b_t + F_t @ (c_t * b_t)`` backward: a few contexts, so a compiled loop
(and a plain one without numba) with the products summed in context order. A route
whose matrix has equal rows (the flat weights w of a local move) is rank one:
``x @ F = sum(x) w`` and ``F @ v = (w . v) 1``, k products instead of k^2 (``flat_rows``
tells which routes are; both paths take the shortcut, so they keep the same bits).
A plain Python loop costs a few microseconds a step. For long sequences the run is cut
into blocks: one vectorized sweep over all blocks at once builds each block's transfer
matrix, a short loop chains the blocks, and a second vectorized sweep fills in every
step. Work is O(T k^2) with only about 2 sqrt(T) Python-level iterations.

When numba is installed (it is a dependency of the package) the plain loop is compiled
instead (:mod:`hsmc.core.recursion_kernels`), which is another 10-50x faster; the numpy
path stays as the fallback and as the reference the tests compare against.
"""

from __future__ import annotations

import numpy as np

from . import recursion_kernels as _kernels

__all__ = ["forward", "forward_mixes", "backward", "filter_chain", "flat_rows", "COMPILED"]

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


def flat_rows(follows: np.ndarray) -> np.ndarray:
    """(R,) whether each route's matrix (R, k, k) has equal rows: a switch by it lands by
    one weight vector wherever it came from, so its products are rank one."""
    follows = np.asarray(follows)
    return (follows == follows[:, :1, :]).all(axis=(1, 2))


def _in_order(x) -> float:
    """sum(x) from 0.0 in index order (the compiled kernels' order)."""
    s = 0.0
    for v in x:
        s += v
    return s


def _through(x, follow, flat=False):
    """x @ F summed over the rows in order from 0.0 (the compiled kernels' order); with
    equal rows (``flat``), sum(x) times the row."""
    if flat:
        return _in_order(x) * follow[0]
    acc = 0.0 * follow[0]
    for r in range(len(x)):
        acc = acc + x[r] * follow[r]
    return acc


def _into(follow, v, flat=False):
    """F @ v summed over the columns in order (the compiled kernels' order); with equal
    rows (``flat``), the one dot product w . v for every row."""
    if flat:
        return np.full(len(v), _in_order(follow[0] * v))
    return _through(v, follow.T)


def _normalized(y):
    """y / sum(y) and the sum, summed in order (the compiled ``settle``'s bits)."""
    s = _in_order(y)
    if not s > 0:
        raise _underflow()
    return y / s, s


def _loop_follow(a, c, follows, route, x0):
    """x_t = a_t x + c_t (x @ F_t), normalized: the forward filter with succession
    matrices (``F_t = follows[route[t]]``)."""
    n, k = a.shape
    out, logz, x = np.empty((n, k)), np.empty(n), np.asarray(x0, dtype=float)
    flat = flat_rows(follows)
    for t in range(n):
        r = route[t]
        x, s = _normalized(a[t] * x + c[t] * _through(x, follows[r], flat[r]))
        out[t] = x
        logz[t] = np.log(s)
    return out, logz


def _back_follow(stay, sw, follows, route, start):
    """b_{t-1} = stay_t b_t + F_t @ (sw_t b_t), normalized, run backwards."""
    n = len(stay)
    beta, x = np.empty_like(stay), start.copy()
    beta[n - 1] = start
    flat = flat_rows(follows)
    for t in range(n - 2, -1, -1):
        r = route[t + 1]
        x, _ = _normalized(stay[t + 1] * x + _into(follows[r], sw[t + 1] * x, flat[r]))
        beta[t] = x
    return beta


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


if _kernels.COMPILED:
    _NB_LOOP, _NB_CHAIN, _NB_BACKWARD = _kernels.loop, _kernels.chain, _kernels.smoother
    _NB_LOOP_F, _NB_CHAIN_F = _kernels.loop_follow, _kernels.chain_follow
    _NB_BACKWARD_F = _kernels.smoother_follow
else:  # pragma: no cover - numba is a declared dependency
    _NB_LOOP = _NB_CHAIN = _NB_BACKWARD = _NB_LOOP_F = _NB_CHAIN_F = _NB_BACKWARD_F = None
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


def _routes(routes):
    follows, route = routes
    follows = np.ascontiguousarray(follows, dtype=float)
    return follows, flat_rows(follows), np.ascontiguousarray(route, dtype=np.int64)


def forward(stay: np.ndarray, switch: np.ndarray, alpha0: np.ndarray, routes=None):
    """Filter x_t = stay_t * x_{t-1} + switch_t * sum(x_{t-1}), or with succession
    matrices ``routes = (follows (R, k, k), route (T,))``
    x_t = stay_t * x_{t-1} + switch_t * (x_{t-1} @ follows[route[t]]).

    ``stay`` and ``switch`` are (T, k) likelihood factors, ``alpha0`` the normalized
    prior. Returns the normalized posteriors (T, k) and the log normalizers (T,), whose
    values are log P(observation_t | observations before t).
    """
    stay = np.ascontiguousarray(stay, dtype=float)
    switch = np.ascontiguousarray(switch, dtype=float)
    if routes is not None:
        follows, flat, route = _routes(routes)
        x0 = np.ascontiguousarray(alpha0, dtype=float)
        if _NB_LOOP_F is None:
            return _loop_follow(stay, switch, follows, route, x0)
        out, logz, bad = _NB_LOOP_F(stay, switch, follows, flat, route, x0,
                                    np.zeros((0, stay.shape[1])))
        if bad >= 0:
            raise _underflow()
        return out, logz
    if _NB_LOOP is not None:  # no rows of d: all ones
        return _run(stay, switch, np.zeros((0, stay.shape[1])), alpha0)
    return _run(stay, switch, np.ones_like(stay), np.asarray(alpha0, dtype=float))


def forward_mixes(stay: np.ndarray, switch: np.ndarray, alpha0: np.ndarray, routes,
                  mix: np.ndarray | None = None):
    """:func:`forward` with succession ``routes`` on the compiled path (callers check
    ``COMPILED``), also returning the (T, k) mix ``x_{t-1} @ follows[route[t]]`` of each
    step: the posterior step of an EM iteration takes it instead of computing it again
    (:func:`hsmc.core.em_kernels.posterior_follow`, the same bits). ``mix``: a C-contiguous
    (T, k) array to write them into (a fit's workspace), or None for a new one."""
    stay = np.ascontiguousarray(stay, dtype=float)
    follows, flat, route = _routes(routes)
    mix = np.empty(stay.shape) if mix is None else mix
    out, logz, bad = _NB_LOOP_F(stay, np.ascontiguousarray(switch, dtype=float), follows, flat,
                                route, np.ascontiguousarray(alpha0, dtype=float), mix)
    if bad >= 0:
        raise _underflow()
    return out, logz, mix


def backward(stay: np.ndarray, switch: np.ndarray, routes=None) -> np.ndarray:
    """Smoother messages for :func:`forward`'s model (with the same ``routes``), each
    normalized to sum 1.

    Returns beta (T, k) with beta[t] proportional to P(observations after t | context_t).
    """
    stay = np.asarray(stay, dtype=float)
    n, k = stay.shape
    if n == 0:
        return np.empty((0, k))
    start = np.full(k, 1.0 / k)
    if routes is not None:
        stay = np.ascontiguousarray(stay)
        switch = np.ascontiguousarray(switch, dtype=float)
        follows, flat, route = _routes(routes)
        if _NB_BACKWARD_F is None:
            return _back_follow(stay, switch, follows, route, start)
        beta, bad = _NB_BACKWARD_F(stay, switch, follows, flat, route, start)
        if bad >= 0:
            raise _underflow()
        return beta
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
                 alpha0: np.ndarray, compiled: bool = True, routes=None):
    """:func:`forward` over the switching model's factors of the transitions prev -> cur
    (``stay = (1 - switch) trans[prev, cur]``, ``sw = switch weights entry[cur]``, as in
    ``ContextModels.factors``; with succession ``routes`` ``sw = switch entry[cur]`` and
    the weights unused), in one compiled pass: the learner's per-sample filter.
    Bit-identical to ``forward(*models.factors(prev, cur), alpha0, routes)`` on the
    compiled path; ``compiled=False`` (or no numba) runs exactly that."""
    ends = (np.asarray(prev, dtype=np.int64), np.asarray(cur, dtype=np.int64),
            np.ascontiguousarray(alpha0, dtype=float))
    if routes is not None:
        follows, flat, route = _routes(routes)
        if compiled and _NB_CHAIN_F is not None:
            return _checked(_NB_CHAIN_F(trans, entry, follows, flat, route, float(switch),
                                        *ends))
        stay, sw = (1.0 - switch) * trans[prev, cur], switch * entry[cur]
        return (_loop_follow(stay, sw, follows, route, ends[2]) if not compiled
                else forward(stay, sw, ends[2], (follows, route)))
    if compiled and _NB_CHAIN is not None:
        return _checked(_NB_CHAIN(trans, entry, weights, float(switch), *ends))
    stay = (1.0 - switch) * trans[prev, cur]
    sw = switch * weights * entry[cur]
    if not compiled:
        return (_loop if len(stay) <= _LOOP_MAX else _blocked)(
            stay, sw, np.ones_like(stay), np.asarray(alpha0, dtype=float))
    return forward(stay, sw, alpha0)


def _checked(result):
    """A compiled filter's (posteriors, log normalizers), raising on its underflow flag."""
    out, logz, bad = result
    if bad >= 0:
        raise _underflow()
    return out, logz
