"""The compiled gather of a block's estimates gives exactly the numpy assembly."""

import numpy as np
import pytest

from hsmc.core import estimate
from hsmc.core.estimate import assemble


@pytest.mark.parametrize("seed", range(6))
def test_compiled_assembly_is_the_numpy_one(seed):
    rng = np.random.default_rng(seed)
    n, k, levels = int(rng.integers(1, 120)), int(rng.integers(1, 6)), 2
    states = rng.integers(0, 9, n)
    move = rng.random(n) < 0.7
    move[0] = seed % 2 == 0  # with and without samples before the first transition
    t = int(move.sum())
    ids = rng.permutation(20)[:k]
    post = rng.random((t, k))
    ctxs = [rng.integers(0, 20, (t, levels))]
    bits, vers = rng.random(t), rng.integers(0, 4, t)
    start = (rng.random(k), ids, rng.integers(0, 20, levels), 3)
    args = (states, move, [(ids, post)], bits, vers, ctxs, start, 0.3, levels)
    a = assemble(*args)
    b = assemble(*args, compiled=False)
    for f in ("states", "contexts", "posterior", "context_ids", "surprise", "version"):
        x, y = getattr(a, f), getattr(b, f)
        assert x.dtype == y.dtype, f
        np.testing.assert_array_equal(x, y, err_msg=f)
    assert estimate._NB_GATHER is None or a.posterior.shape == (n, k)
