"""Where a switch of the world lands: the contexts in play together.

In the flat switching model a switch lands in context c with one weight per context,
whatever context it left. With a succession matrix ``follow`` (k, k) a jump out of c
lands by c's row: worlds whose contexts come in phases (walls 0 and 2 alternate, then 1
and 3) then pay at each switch only for the contexts in play with the one left, not for
every context of the window. The row of c is the contexts' share of the window's blocks
of ``FOLLOW_BLOCK`` transitions that c is in (their co-occurrence), mixed with the flat
weights (``follow_mix``) so a switch to a context not seen together with c stays
possible.

Not the counts of which context follows which: those make any fixed succession cheap,
and one wall cut into pieces that follow each other in order then predicts better than
the wall (measured: translate1 split into 3-4 contexts, 3x2 at sigma 0.25 into 7-12). In
a world without phases every context is in every block, the rows are the flat weights
and nothing changes. A switch of the world is a jump (the reading lands away from the
state's nearest prototypes, as in :mod:`hsmc.core.manifolds`): a local move explained by
a switch keeps the flat weights.

The recursions take the matrices as ``routes = (follows, route)``: transition t's switch
lands by ``follows[route[t]]``, the flat weights' rows (STEP) or the matrix (JUMP).
"""

from __future__ import annotations

import numpy as np

from .jit import COMPILED
from .np_sums import axis1_sums
from .recursion import flat_rows

__all__ = ["FOLLOW_BLOCK", "JUMP", "STEP", "follow_pair", "jump_route", "posterior_routed",
           "succession", "together"]

STEP, JUMP = 0, 1  # routes: a local move (the flat weights), a jump (the succession)


def _jumps_np(src, dest, near):
    local = (near[src] == dest[:, None]).any(1) | (dest == src)
    return np.where(local, STEP, JUMP).astype(np.int64)


try:
    from numba import njit

    @njit(cache=True, nogil=True)
    def _jumps(src, dest, near):  # pragma: no cover - compiled
        # _jumps_np without its (T, m) temporaries: the tracker calls it every batch
        out = np.empty(len(src), np.int64)
        for t in range(len(src)):
            s, d = src[t], dest[t]
            hit = d == s
            for j in range(near.shape[1]):
                hit = hit or near[s, j] == d
            out[t] = STEP if hit else JUMP
        return out
except ImportError:  # pragma: no cover - numba is a declared dependency
    _jumps = _jumps_np


def jump_route(prev: np.ndarray, dest: np.ndarray, near: np.ndarray,
               commands: int = 1, compiled: bool = True) -> np.ndarray:
    """(T,) route of each transition: JUMP where the state landed in is neither the row's
    own sensor state nor one of its ``near`` (P, m) prototypes, else STEP."""
    src = np.asarray(prev, dtype=np.int64)
    src = src // commands if commands > 1 else src
    dest = np.ascontiguousarray(dest, dtype=np.int64)
    near = np.ascontiguousarray(near, dtype=np.int64)
    return (_jumps if compiled else _jumps_np)(np.ascontiguousarray(src), dest, near)


def follow_pair(weights: np.ndarray, follow: np.ndarray) -> np.ndarray:
    """(2, k, k): the flat weights as rows (route STEP) and ``follow`` (route JUMP)."""
    w = np.asarray(weights, dtype=float)
    return np.stack([np.broadcast_to(w / w.sum(), follow.shape), follow])


FOLLOW_BLOCK = 2000  # transitions per block of the contexts' co-occurrence


def together(resp: np.ndarray, block: int = FOLLOW_BLOCK, compiled: bool = True) -> np.ndarray:
    """(k, k) co-occurrence of the contexts over consecutive blocks of ``block``
    transitions (the last one may be shorter): sum over blocks of mass(c') mass(c), from
    responsibilities (T, k). Each block's mass is summed in transition order (no BLAS),
    so the bits do not depend on the machine. ``compiled``: the blocks' masses in one
    compiled pass (:func:`hsmc.core.np_sums.axis1_sums`, the same bits)."""
    n, k = resp.shape
    full = n // block
    blocks = resp[: full * block].reshape(full, block, k)
    mass = axis1_sums(blocks) if compiled and COMPILED else blocks.sum(1)
    if n > full * block or full == 0:
        mass = np.vstack([mass, resp[full * block:].sum(0)[None]])
    return (mass[:, :, None] * mass[:, None, :]).sum(0)


def succession(pairs: np.ndarray, weights: np.ndarray, mix: float) -> np.ndarray:
    """The succession matrix from (k, k) weights of context pairs (:func:`together`):
    each row's shares, mixed with the flat weights by ``mix`` (an empty row is the
    weights)."""
    w = np.asarray(weights, dtype=float)
    w = w / w.sum()
    rows = pairs.sum(axis=1, keepdims=True)
    shares = np.divide(pairs, rows, out=np.zeros_like(pairs), where=rows > 0)
    return np.where(rows > 0, (1.0 - mix) * shares + mix * w[None, :], w[None, :])


def posterior_routed(alpha, logz, beta, a0, stay, sw, routes):
    """numpy reference of :func:`hsmc.core.em_kernels.posterior_follow`, same bits: the
    posteriors, the stay shares and responsibilities, the log-likelihood and the
    switched mass (all and per context) under succession ``routes``."""
    follows, route = routes
    k = alpha.shape[1]
    gamma = alpha * beta
    gamma /= gamma.sum(axis=1, keepdims=True)
    prior = np.vstack([a0[None, :], alpha[:-1]])
    f = follows[route]  # (T, k, k)
    m = 0.0 * f[:, 0, :]
    total = 0.0 * prior[:, 0]
    for r in range(k):  # prior @ F_t, summed over r in order; and sum(prior), in order
        m = m + prior[:, r, None] * f[:, r, :]
        total = total + prior[:, r]
    flat = flat_rows(follows)[route]  # equal rows: sum(prior) times the row (kernel's bits)
    m = np.where(flat[:, None], total[:, None] * f[:, 0, :], m)
    s_part = stay * prior
    denom = s_part + sw * m
    share = np.divide(s_part, denom, out=np.zeros_like(denom), where=denom > 0)
    stay_resp = gamma * share
    switched = gamma * (1.0 - share)
    return gamma, share, stay_resp, float(logz.sum()), switched.sum(), switched.sum(0)
