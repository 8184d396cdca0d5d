"""What a viewer shows of a learner: prototypes, spectral space, transition matrix.

It works on a :class:`ModelView` (``Learner.view()``), a read-only picture of the model,
never on the learner itself: the learner estimates, the view is what it has estimated.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .recluster import Partition

__all__ = ["ModelView", "inspect"]


@dataclass(frozen=True)
class ModelView:
    """The model at one moment: partition version, the summary's levels, prototypes in
    raw coordinates (None during the warm-up), the windowed state transition counts, the
    partition in effect (frozen; None before the first) and the public ids per level."""

    version: int
    levels: list[dict[str, Any]]
    n_prototypes: int
    prototypes: np.ndarray | None
    transition_counts: np.ndarray
    partition: Partition | None
    level_ids: tuple[np.ndarray, ...]


def inspect(view: ModelView) -> dict[str, Any]:
    """What a viewer shows: prototypes (raw coordinates) with their level-1 context,
    the spectral embedding of the transition graph (the paper's row-normalized
    eigenvector matrix, first three dimensions) with node contexts, and the windowed
    state transition counts with a permutation that groups prototypes by context (the
    paper's block-diagonal picture)."""
    n = view.n_prototypes
    out: dict[str, Any] = {
        "version": view.version, "levels": view.levels,
        "prototypes": view.prototypes if view.prototypes is not None else np.zeros((0, 2)),
        "prototype_context": np.full(n, -1, dtype=np.int64),
        "embedding": np.zeros((0, 3)), "embedding_context": np.zeros(0, dtype=np.int64),
        "transition_matrix": view.transition_counts, "order": np.arange(n),
    }
    if view.partition is None or view.prototypes is None:
        return out
    ids = view.level_ids[0]
    local = view.partition.models.entry.argmax(axis=1)
    out["prototype_context"] = ids[local]
    first = view.prototypes[:, 0]
    out["order"] = np.lexsort((first, local)).astype(np.int64)
    emb = view.partition.embedding
    if emb is not None and len(emb.nodes):
        u = emb.vectors[:, : max(len(ids), 3)]
        vec = (u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12))[:, :3]
        out["embedding"] = np.pad(vec, ((0, 0), (0, 3 - vec.shape[1])))
        if view.partition.node_labels is not None:
            node_local = np.asarray(view.partition.node_labels)[emb.nodes]
            out["embedding_context"] = np.where(node_local >= 0, ids[node_local], -1)
    return out
