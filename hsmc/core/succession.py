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

__all__ = ["FOLLOW_BLOCK", "JUMP", "STEP", "follow_pair", "jump_route", "posterior_routed",
           "succession", "together"]

STEP, JUMP = 0, 1  # routes: a local move (the flat weights), a jump (the succession)


def jump_route(prev: np.ndarray, dest: np.ndarray, near: np.ndarray,
               commands: int = 1) -> np.ndarray:
    """(T,) route of each transition: JUMP where the state landed in is neither the row's
    own sensor state nor one of its ``near`` (P, m) prototypes, else STEP."""
    src = np.asarray(prev, dtype=np.int64) // commands if commands > 1 else prev
    dest = np.asarray(dest, dtype=np.int64)
    local = (near[src] == dest[:, None]).any(1) | (dest == src)
    return np.where(local, STEP, JUMP).astype(np.int64)


def follow_pair(weights: np.ndarray, follow: np.ndarray) -> np.ndarray:
    """(2, k, k): the flat weights as rows (route STEP) and ``follow`` (route JUMP)."""
    w = np.asarray(weights, dtype=float)
    return np.stack([np.broadcast_to(w / w.sum(), follow.shape), follow])


FOLLOW_BLOCK = 2000  # transitions per block of the contexts' co-occurrence


def together(resp: np.ndarray, block: int = FOLLOW_BLOCK) -> np.ndarray:
    """(k, k) co-occurrence of the contexts over consecutive blocks of ``block``
    transitions: sum over blocks of mass(c') mass(c), from responsibilities (T, k). Summed
    block by block in order (no BLAS), so the bits do not depend on the machine."""
    n, k = resp.shape
    nb = max(1, -(-n // block))
    mass = np.zeros((nb, k))
    np.add.at(mass, np.minimum(np.arange(n) // block, nb - 1), resp)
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
    for r in range(k):  # prior @ F_t, summed over r in order
        m = m + prior[:, r, None] * f[:, r, :]
    s_part = stay * prior
    denom = s_part + sw * m
    share = np.divide(s_part, denom, out=np.zeros_like(denom), where=denom > 0)
    stay_resp = gamma * share
    switched = gamma * (1.0 - share)
    return gamma, share, stay_resp, float(logz.sum()), switched.sum(), switched.sum(0)
