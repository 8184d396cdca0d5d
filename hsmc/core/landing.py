"""Where a switch lands: the state left has a say (``LearnerConfig.switch_landing``).

In the switching model a switch into context c lands on state j by c's entry
distribution, its occupancy, wherever the switch came from. One chain over all states
has seen in its rows where a switch from each state lands: between two walls at the
same heading, on the other wall at that heading. With the occupancy landing alone, the
two walls of translate2-far walked slowly (sigma_m 0.25) lose to one context on held-out
data, because one chain predicts their switches better (``benchmarks/switch_landing.py``
measures it: k = 2 - k = 1 was -0.010 to -0.017 nats a transition on seeds 0-4, and
+0.005 to +0.011 with half of the landing by the row). Here a switch at a jump lands by

    entry[j, c] * (mix * row[i, j] / z[i, c] + 1 - mix),   z = row @ entry,

still a distribution over c's states. The occupancy part stays: it also backs off rows
with few counts. A switch at a local move keeps the occupancy landing, else a chain cut
anywhere into pieces would pay almost nothing at the cut.
"""

from __future__ import annotations

import numpy as np

__all__ = ["landing_factor", "occupancy"]


def landing_factor(landing: np.ndarray, z: np.ndarray, prev: np.ndarray, dest: np.ndarray,
                   mix: float, jumps: np.ndarray | None = None) -> np.ndarray:
    """(T, k) what the state left adds to where a switch lands: a switch from row i into
    context c lands on state j by ``entry[j, c]`` times ``mix * landing[i, j] / z[i, c] +
    1 - mix``. ``landing`` is one chain's rows over all contexts (it has seen a switch
    from each state land, e.g. on the other wall at the same heading), ``z = landing @
    entry`` restricts it to c's states. The occupancy part stays: it is also the
    back-off of rows with few counts. ``jumps`` (T,) bool: only switches at a jump (a
    landing neither the state left nor one of its nearest prototypes) land so; a switch
    at a local move lands by occupancy, else a chain cut anywhere into pieces would pay
    almost nothing at the cut (translate1 at mix 0.5: two contexts on two seeds of five)."""
    g = mix * (landing[prev, dest][:, None] / np.maximum(z[prev], 1e-300)) + (1.0 - mix)
    if jumps is not None:
        g[~np.asarray(jumps, dtype=bool)] = 1.0
    return g


def occupancy(dest: np.ndarray, resp: np.ndarray, n_states: int) -> np.ndarray:
    """(P, k) the responsibilities' mass on each state."""
    return np.stack([np.bincount(dest, resp[:, c], minlength=n_states)
                     for c in range(resp.shape[1])], axis=1)
