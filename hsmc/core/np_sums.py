"""Sums in numpy's own orders, compiled: a kernel that sums as numpy does keeps numpy's
bits, so the compiled EM (:mod:`hsmc.core.em_kernels`) and the succession matrix
(:mod:`hsmc.core.succession`) give exactly the estimates of their numpy paths.

numpy sums a contiguous run pairwise (8 accumulators per block of up to 128, halves
above that) and a reduction over an outer axis row by row; a skipped zero term would
have added +0.0, so skipping one is allowed.
"""

from __future__ import annotations

import numpy as np

from .jit import njit

__all__ = ["axis1_sums", "block_sum", "outer_sums", "pairwise_sum", "plane_sum", "row_sum",
           "row_sums"]


@njit(cache=True, nogil=True)
def block_sum(a, lo, n):  # pragma: no cover - compiled
    # numpy's pairwise_sum for n <= 128: 8 accumulators, combined as a tree
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r = np.empty(8)
    for j in range(8):
        r[j] = a[lo + j]
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            r[j] += a[lo + i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True, nogil=True)
def pairwise_sum(a, lo, n):  # pragma: no cover - compiled
    # numpy's pairwise_sum of a[lo:lo + n]: above 128 it halves (at a multiple of 8) and
    # adds the halves' sums. Walked with explicit stacks (numba's cache cannot hold a
    # recursive kernel): left half first, then the right, then left + right
    if n <= 128:
        return block_sum(a, lo, n)
    span_lo, span_n = np.empty(128, np.int64), np.empty(128, np.int64)
    phase, vals = np.empty(128, np.int64), np.empty(128)
    top, nv = 1, 0
    span_lo[0], span_n[0], phase[0] = lo, n, 0
    while top > 0:
        top -= 1
        s_lo, s_n, ph = span_lo[top], span_n[top], phase[top]
        if s_n <= 128:
            vals[nv] = block_sum(a, s_lo, s_n)
            nv += 1
        elif ph == 1:
            nv -= 1
            vals[nv - 1] = vals[nv - 1] + vals[nv]
        else:
            n2 = s_n // 2
            n2 -= n2 % 8
            span_lo[top], span_n[top], phase[top] = s_lo, s_n, 1
            span_lo[top + 1], span_n[top + 1], phase[top + 1] = s_lo + n2, s_n - n2, 0
            span_lo[top + 2], span_n[top + 2], phase[top + 2] = s_lo, n2, 0
            top += 3
    return vals[0]


@njit(cache=True, nogil=True)
def row_sum(x, t, k):  # pragma: no cover - compiled
    # pairwise_sum(x[t], 0, k) for rows of up to 128, without the call
    if k < 8:
        res = 0.0
        for j in range(k):
            res += x[t, j]
        return res
    if k > 128:
        return pairwise_sum(x[t], 0, k)
    r0, r1, r2, r3 = x[t, 0], x[t, 1], x[t, 2], x[t, 3]
    r4, r5, r6, r7 = x[t, 4], x[t, 5], x[t, 6], x[t, 7]
    i = 8
    while i < k - (k % 8):
        r0 += x[t, i]
        r1 += x[t, i + 1]
        r2 += x[t, i + 2]
        r3 += x[t, i + 3]
        r4 += x[t, i + 4]
        r5 += x[t, i + 5]
        r6 += x[t, i + 6]
        r7 += x[t, i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < k:
        res += x[t, i]
        i += 1
    return res


@njit(cache=True, nogil=True)
def row_sums(x):  # pragma: no cover - compiled
    # x.sum(axis=1) of a C-contiguous (n, k) array
    n, k = x.shape
    out = np.empty(n)
    for t in range(n):
        out[t] = row_sum(x, t, k)
    return out


@njit(cache=True, nogil=True)
def outer_sums(x):  # pragma: no cover - compiled
    # x.sum(axis=1) of a C-contiguous (a, b, c) array (x.sum(0) of (b, c): a = 1);
    # with c == 1 the summed axis is contiguous and numpy sums it pairwise
    a, b, c = x.shape
    out = np.zeros((a, c))
    for i in range(a):
        if c == 1:
            out[i, 0] = pairwise_sum(np.ascontiguousarray(x[i, :, 0]), 0, b)
            continue
        for j in range(b):
            for q in range(c):
                out[i, q] += x[i, j, q]
    return out


@njit(cache=True, nogil=True)
def plane_sum(x, out):  # pragma: no cover - compiled
    # one row of outer_sums: x (b, c) summed over b into out (c,), as x[None].sum(axis=1)
    # (a kernel working on one row of an (a, b, c) array at a time keeps its bits)
    b, c = x.shape
    if c == 1:
        out[0] = pairwise_sum(np.ascontiguousarray(x[:, 0]), 0, b)
        return
    for q in range(c):
        out[q] = 0.0
    for j in range(b):
        for q in range(c):
            out[q] += x[j, q]


def axis1_sums(x: np.ndarray) -> np.ndarray:
    """``x.sum(axis=1)`` of an (a, b, c) array in one compiled pass, numpy's bits (numpy's
    own loop over a short last axis costs a call per row: the co-occurrence blocks of
    :func:`hsmc.core.succession.together`, every EM iteration)."""
    return outer_sums(np.ascontiguousarray(x, dtype=float))
