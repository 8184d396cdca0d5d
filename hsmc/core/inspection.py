"""What a viewer shows of a learner: prototypes, spectral space, transition matrix."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .learner import Learner

__all__ = ["inspect"]


def inspect(lr: Learner) -> dict[str, Any]:
    """What a viewer shows: prototypes (raw coordinates) with their level-1 context,
    the spectral embedding of the transition graph (the paper's row-normalized
    eigenvector matrix, first three dimensions) with node contexts, and the windowed
    state transition counts with a permutation that groups prototypes by context (the
    paper's block-diagonal picture)."""
    n = lr.config.n_prototypes
    out: dict[str, Any] = {
        "version": lr.version, "levels": lr.summary()["levels"],
        "prototypes": lr.protos.centers.copy() if lr.protos.ready else np.zeros((0, 2)),
        "prototype_context": np.full(n, -1, dtype=np.int64),
        "embedding": np.zeros((0, 3)), "embedding_context": np.zeros(0, dtype=np.int64),
        "transition_matrix": lr.counts.copy(), "order": np.arange(n),
    }
    if lr.partition is None or not lr.protos.ready:
        return out
    ids = lr.level_ids[0]
    local = lr.partition.models.entry.argmax(axis=1)
    out["prototype_context"] = ids[local]
    first = lr.protos.centers[:, 0]
    out["order"] = np.lexsort((first, local)).astype(np.int64)
    emb = lr.partition.embedding
    if emb is not None and len(emb.nodes):
        u = emb.vectors[:, : max(len(ids), 3)]
        vec = (u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12))[:, :3]
        out["embedding"] = np.pad(vec, ((0, 0), (0, 3 - vec.shape[1])))
        if lr.partition.node_labels is not None:
            node_local = np.asarray(lr.partition.node_labels)[emb.nodes]
            out["embedding_context"] = np.where(node_local >= 0, ids[node_local], -1)
    return out
