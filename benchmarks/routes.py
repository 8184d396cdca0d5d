"""The switching model's recursions with succession routes, with and without the rank-one
shortcut for routes whose rows are equal (a local move lands by the flat weights).

``python -m benchmarks.routes``: forward, backward and posteriors over 30 000 transitions,
k = 8, 90 % local moves, best of 30 runs each. The baseline is the same route matrices
with one entry moved by 1e-12, so no row set is equal and every step takes the k^2 sums:
both run in this process, so the ratio is what the shortcut gives on this machine.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hsmc.core.em_kernels import posterior_follow
from hsmc.core.recursion import backward, flat_rows, forward


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def measure(n: int = 30000, k: int = 8, jump_share: float = 0.1, repeats: int = 30,
            seed: int = 0) -> dict[str, dict[str, float]]:
    """Seconds (best of ``repeats``) of each pass, for the flat routes and the baseline."""
    rng = np.random.default_rng(seed)
    w = rng.dirichlet(np.ones(k))
    flat = np.stack([np.tile(w, (k, 1)), rng.dirichlet(np.ones(k), k)])
    full = flat.copy()
    full[0, 0, 0] += 1e-12
    assert flat_rows(flat).tolist() == [True, False] and not flat_rows(full).any()
    route = (rng.random(n) < jump_share).astype(np.int64)
    a, b = rng.random((n, k)) * 0.9, rng.random((n, k)) * 0.05
    x0 = np.full(k, 1.0 / k)
    out = {}
    for name, f in (("shortcut", flat), ("k^2 sums", full)):
        routes = (f, route)
        alpha, logz = forward(a, b, x0, routes)
        beta = backward(a, b, routes)
        out[name] = {
            "forward": _best(lambda r=routes: forward(a, b, x0, r), repeats),
            "backward": _best(lambda r=routes: backward(a, b, r), repeats),
            "posteriors": _best(lambda r=routes, al=alpha, lz=logz, be=beta:
                                posterior_follow(al, lz, be, x0, a, b, r), repeats),
        }
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=30)
    args = ap.parse_args(argv)
    got = measure(k=args.k, repeats=args.repeats)
    print(f"{'pass':<12}{'k^2 sums':>12}{'shortcut':>12}{'ratio':>8}")
    for step in ("forward", "backward", "posteriors"):
        slow, fast = got["k^2 sums"][step], got["shortcut"][step]
        print(f"{step:<12}{slow * 1e3:>10.2f}ms{fast * 1e3:>10.2f}ms{fast / slow:>8.2f}")


if __name__ == "__main__":
    main()
