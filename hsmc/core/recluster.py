"""One re-clustering of the window: a pure function from the window's state sequence to a
new :class:`Partition`, so it can run in the background and still give the same result.

Steps: transition-level spectral embedding -> for candidate k, NJW labels seed EM of
the switching model on three of every four chunks of the window (at most
``score_budget`` transitions of it, :func:`hsmc.core.heldout.folds`), scored by how well
it predicts the fourth -> EM on the whole window with the best k -> prune tiny
contexts -> merge overlapping clones that predict no worse merged -> meta-state levels.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .config import LearnerConfig
from .contexts import ContextModels, EMIndex, posteriors
from .heldout import Scorer, dense, fit_labels, not_worse
from .hierarchy import meta_levels
from .manifolds import manifold_labels, pooled
from .segments import segment_features, segment_labels
from .spectral import Embedding, embed, largest_component, njw_labels, symmetrize
from .window import transition_graph

__all__ = ["Partition", "recluster"]

Map = Callable[..., Iterable]  # builtins.map, or a pool's map (the same results, in order)

RECENT_SHARE = 5.0  # x min_share of the transitions since a change keeps a context
RECENT_K_MAX = 8  # fresh contexts searched among the transitions since a change, at most


@dataclass(frozen=True)
class Partition:
    """What a re-clustering produced (level-1 contexts are local indices 0..k-1)."""

    models: ContextModels
    labels: np.ndarray  # (T,) smoothed level-1 label of each window transition
    level_maps: list[np.ndarray]  # level l -> l+1 group arrays
    embedding: Embedding | None = None
    node_labels: np.ndarray | None = None  # level-1 label per transition-graph node
    info: dict = field(default_factory=dict)


def _merge_clones(score: Scorer, gamma: np.ndarray, entry: np.ndarray):
    """Merge pairs of contexts that cover overlapping states when the merged model
    predicts the held-out quarter at least as well: a curve cut into two pieces by an
    unlucky seeding is one contingency (pooling its data then predicts better), while
    two neighbouring wall distances are not. Returns labels (T,) and the merges done."""
    labels = gamma.argmax(1)
    k = gamma.shape[1]
    bc = np.sqrt(entry.T[:, None, :] * entry.T[None, :, :]).sum(-1)
    np.fill_diagonal(bc, 0.0)
    best = bc.argmax(1)
    pairs = sorted(
        {(min(a, b), max(a, b)) for a, b in enumerate(best) if best[b] == a and bc[a, b] > 0.15},
        key=lambda ab: -bc[ab],
    )
    if not pairs:
        return labels, []
    ref = score(labels)
    merged = []
    for a, b in pairs:
        trial = np.where(labels == b, a, labels)
        got = score(trial)
        # judged where the pair lives: elsewhere the two fits differ only by EM noise,
        # which would decide for a pair of small (recent) contexts
        mine = np.isin(labels[score.test], (a, b))
        if mine.any() and got[mine].mean() >= ref[mine].mean() and len(merged) < k - 1:
            labels, ref = trial, got
            merged.append((int(a), int(b)))
    return labels, merged


def _call(job: Callable[[], object]) -> object:
    return job()


def _search_k(
    score, k_hint: int | None, k_max: int, parsimony: bool, k_manifolds: int = 0,
    pmap: Map = map, side: Sequence[Callable[[], object]] = (), narrow: bool = False,
    cover: Callable[[list[int]], None] | None = None,
) -> tuple[int, dict[int, float]]:
    """Integer hill-climb on the held-out log-likelihood (from the previous k when there
    is one). With ``parsimony`` the one-standard-error rule then takes the smallest k not
    worse than the best by more than one paired standard error. Off by default: clones
    are merged afterwards by a held-out test, and a continuous world keeps its finer
    contexts. ``k_manifolds``: the number of disjoint manifolds (:mod:`hsmc.core.manifolds`),
    tried too, and taken over a smaller best k when it predicts no worse (pooled and
    apart, disjoint manifolds tie by nature); never over a larger one.

    The k of a step are scored through ``pmap``, and the first step also runs the ``side``
    jobs (other labellings of the job, memoized by the scorer): each score is a pure
    function of its k, so a pool's map gives the same choice as ``map``, sooner.
    ``narrow``: the first step is the previous k and its neighbours only (no coarse look
    lower); the climb goes on from the best of them as usual. ``cover``: called with the
    k of each step before they are scored (in this thread, so what it prepares, the
    embedding's eigenvectors, depends on the search's path and not on a pool's timing)."""
    logs: dict[int, np.ndarray] = {}

    def score_all(ks, extra=()) -> None:
        todo = [k for k in sorted(set(ks)) if k not in logs]
        if cover is not None and todo:
            cover(todo)
        jobs = [lambda k=k: score(k) for k in todo] + list(extra)
        done = list(pmap(_call, jobs))  # all of them: map is lazy
        logs.update(zip(todo, done[: len(todo)], strict=True))

    def f(k: int) -> float:
        if k not in logs:
            score_all([k])
        return float(logs[k].mean())

    if k_hint is None:
        grid = {k for k in (1, 2, 3, 4, 6, 8, 12, 16) if k <= k_max}
    elif narrow:
        grid = {k for k in (k_hint - 1, k_hint, k_hint + 1) if 1 <= k <= k_max}
    else:  # around the previous k, plus a coarse look lower to escape early over-splits
        grid = {k for k in (1, 2, 4, k_hint // 2, k_hint - 1, k_hint, k_hint + 1)
                if 1 <= k <= k_max}
    if 2 <= k_manifolds <= k_max:
        grid.add(k_manifolds)
    score_all(grid, side)
    best = max(sorted(grid), key=f)
    while True:
        around = [k for k in (best - 1, best, best + 1) if 1 <= k <= k_max]
        score_all(around)
        nxt = max(around, key=f)
        if nxt == best and best + 2 <= k_max and not_worse(logs[best + 1], logs[best]):
            score_all([best + 2])  # a tie one up: look one further before stopping
            if f(best + 2) > f(best):
                nxt = best + 2
        if nxt == best:
            break
        best = nxt
    chosen = best
    if best < k_manifolds <= k_max and not_worse(logs[k_manifolds], logs[best]):
        return k_manifolds, {k: float(v.mean()) for k, v in logs.items()}
    if parsimony:
        for k in range(best - 1, 0, -1):
            f(k)
            if not not_worse(logs[k], logs[best]):
                break
            chosen = k
    return chosen, {k: float(v.mean()) for k, v in logs.items()}


def _manifolds(states, n_states, p: LearnerConfig, neighbours, motor=None) -> np.ndarray | None:
    """Labels of the window's transitions by disjoint manifold (:mod:`hsmc.core.manifolds`),
    in position mode: a switch between positional contingencies is a jump at one motor
    position; with commands, laws share their states and a component is a region.
    ``motor`` (the states' motor coordinates) lets nearly disjoint manifolds count too."""
    if neighbours is None or p.motor == "command":
        return None
    if not p.near_cut:
        motor = None
    return manifold_labels(states, neighbours, n_states, motor=motor, cut=p.near_cut)


def _vectors_for(ks: Sequence[int], asked: int, k_max: int) -> int:
    """Eigenvectors to embed before scoring ``ks`` when ``asked`` are at hand (0: none
    yet); 0 when those do (k needs k + 1). The first step gets two k beyond its largest
    (the climb's next step and its look further); a climb past them gets all k_max + 1."""
    if max(ks) + 1 <= asked:
        return 0
    return k_max + 1 if asked else min(k_max, max(ks) + 2) + 1


def _spectral_labels(states, n_states, p: LearnerConfig, k_hint, heldout: Scorer,
                     parts: np.ndarray | None = None, pmap: Map = map,
                     side: Sequence[Callable[[], object]] = (), narrow: bool = False):
    """Fresh labels of a state sequence's transitions: NJW on its transition graph with k
    fixed or chosen by held-out prediction (``heldout``, a scorer of these states; the
    candidates through ``pmap``, with the ``side`` jobs, see :func:`_search_k`).
    Returns labels, k, the embedding, the graph, each transition's node and the held-out
    scores of the k tried."""
    # with commands the graph is over sensor states: which reading follows which is what
    # the contexts' manifolds are made of; the command only says how fast one moves on it
    graph, node = transition_graph(states // p.commands, n_states)
    n_nodes = len(largest_component(symmetrize(graph)))
    emb: Embedding | None = None
    asked = 0

    def cover(ks: list[int]) -> None:
        """Eigenvectors for the k about to be scored and two more (the climb's next step
        and its look further): most jobs score k near the contexts in effect, and the
        sparse solver's cost grows with the vectors asked for (72 -> 25 ms for 17 -> 9 on
        a 30 000-transition window). A cold search asks for all k_max + 1 at once, and so
        does a climb past the first set: at most two embeddings per search (growing one
        at a time cost a translate5 job at 2 000 transitions three). k needs k + 1."""
        nonlocal emb, asked
        want = _vectors_for(ks, asked, p.k_max)
        if want:
            asked, emb = want, embed(graph, want, seed=p.seed)

    def node_labels(k: int) -> np.ndarray:
        lab = np.full(graph.shape[0], -1, dtype=np.int64)
        lab[emb.nodes] = njw_labels(emb.vectors, max(1, min(k, n_nodes)), seed=p.seed)
        return lab

    dest = states[1:] // p.commands
    with_segments = p.motor == "command"
    picked: dict[int, np.ndarray] = {}

    feats = segment_features(states[:-1], dest, n_states) if with_segments else None
    k_parts = int(parts.max()) + 1 if parts is not None else 0

    def candidates(k: int) -> list[np.ndarray]:
        out = [node_labels(k)[node]]
        if feats is not None:
            out.append(segment_labels(feats, len(dest), k, seed=p.seed))
        return out

    def score(k: int) -> np.ndarray:
        best = None
        for lab in candidates(k):
            ll = heldout(lab)
            if best is None or ll.mean() > best.mean():
                best, picked[k] = ll, lab
        if k == k_parts:  # disjoint manifolds: taken unless clearly worse
            ll = heldout(parts)
            if not_worse(ll, best):
                best, picked[k] = ll, parts
        return best

    scores: dict[int, float] = {}
    if p.k:
        k = p.k  # (no side jobs: with k fixed there are no contexts in effect to compare)
        cover([k])
        if with_segments:
            score(k)
    else:
        k, scores = _search_k(score, k_hint, min(p.k_max, max(2, n_nodes - 1)), p.parsimony,
                              k_parts, pmap, side, narrow, cover)  # (k was scored)
    labels = dense(picked[k] if k in picked else node_labels(k)[node])
    if labels.max() < 0:
        labels[:] = 0
    return labels, k, emb, graph, node, scores


def _with_recent(warm: np.ndarray, states, recent: int, n_states, p, neighbours, motor=None):
    """The contexts in effect for the window, plus fresh contexts for its last ``recent``
    transitions (those since a detected change), clustered on their own: a context that
    appeared since the change is seeded from its own data instead of being outvoted by
    the rest of the window. Clones of old contexts are merged back later. At most
    ``RECENT_K_MAX`` of them: a few thousand transitions show a few new contexts (2-6
    measured), and searching and embedding a fuller range cost most of this side job."""
    sub_states = states[-(recent + 1):]
    if p.k_max > RECENT_K_MAX:
        p = replace(p, k_max=RECENT_K_MAX)
    sub, *_ = _spectral_labels(sub_states, n_states, p, None,
                               Scorer(sub_states, n_states, p, neighbours),
                               _manifolds(sub_states, n_states, p, neighbours, motor))
    out = warm.copy()
    out[-recent:] = int(warm.max()) + 1 + sub
    return dense(out)


def _with_memory(warm: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """The contexts in effect for the window, with the transitions since a change that
    land where a remembered context lived (``seeds`` >= 0: which one) given to that
    context: a returning context is seeded from what the learner knew of it, not
    re-guessed from the few hundred transitions it has shown so far."""
    out = warm.copy()
    tail = out[len(out) - len(seeds):]
    hit = seeds >= 0
    tail[hit] = int(warm.max()) + 1 + seeds[hit]
    return dense(out)


def recluster(
    states: np.ndarray,
    n_states: int,
    p: LearnerConfig,
    k_hint: int | None = None,
    prev_models: ContextModels | None = None,
    neighbours: np.ndarray | None = None,
    recent: int | None = None,
    steady: bool = False,
    pmap: Map = map,
    seeds: np.ndarray | None = None,
    motor: np.ndarray | None = None,
    narrow: bool = False,
) -> Partition:
    """Partition the window's duplicate-free state sequence ``states``.

    ``prev_models`` (the partition in effect) also seed a candidate: the old contexts
    re-fitted to the new window. It wins when it predicts the held-out quarter better,
    so a good solution is refined over time instead of being re-guessed from scratch.
    ``neighbours`` (P, m): each state's nearest prototypes, for the rows' back-off.
    ``recent``: transitions since a detected change (at the end of the window).
    ``steady``: the world has not changed since a partition that held (no change
    detected, the window full): the contexts in effect are re-fitted to the window and
    nothing else is searched (no candidate k, no fresh seeds, no clone merges, no
    spectral embedding), which is most of a job's cost. Its partition has no embedding
    (``embedding`` None) when it keeps the contexts' count: the learner then keeps the
    previous one for the views. The learner asks for a steady job; the change detector,
    a partition that moved, or a window still growing bring the full search back.
    ``pmap``: how the job's independent scores run (builtins.map, or a thread pool's map:
    the kernels release the GIL); the partition does not depend on it. ``seeds``: for
    the last ``len(seeds)`` transitions, the remembered context each lands in (-1: none),
    from the learner's context memory; the contexts in effect with those transitions
    given to the remembered contexts are one more candidate. ``motor`` (P, dm): the
    prototypes' motor coordinates (position mode), for the nearly disjoint manifolds.
    ``narrow``: the last partition held and nothing changed since, so the candidate k
    start at ``k_hint`` and its neighbours (see :func:`_search_k`)."""
    prev, cur = states[:-1], states[1:]
    usable = prev_models is not None and not p.k and prev_models.n_states == n_states
    steady = steady and usable
    if steady:  # no spectral step: the views keep the embedding of the last full job
        graph, node = transition_graph(states // p.commands, n_states)
        emb = None
        labels = dense(posteriors(prev_models, prev, cur)[0].argmax(1))
        info: dict = {"steady": True}
    else:
        heldout = Scorer(states, n_states, p, neighbours, recent)
        parts = _manifolds(states, n_states, p, neighbours, motor)
        side, combo_of = [], {}
        if usable:  # the contexts in effect, and fresh ones since a change, are scored
            warm = dense(posteriors(prev_models, prev, cur)[0].argmax(1))
            side.append(lambda: heldout(warm))  # alongside the candidate k
            if recent and 200 <= recent < len(cur) // 2:
                def recent_job():
                    combo_of["labels"] = _with_recent(warm, states, recent, n_states, p,
                                                      neighbours, motor)
                    return heldout(combo_of["labels"])
                side.append(recent_job)
            if seeds is not None and (seeds >= 0).any() and len(seeds) < len(cur):
                combo_of["memory"] = _with_memory(warm, np.asarray(seeds, dtype=np.int64))
                side.append(lambda: heldout(combo_of["memory"]))
        labels, k, emb, graph, node, scores = _spectral_labels(states, n_states, p, k_hint,
                                                               heldout, parts, pmap, side,
                                                               narrow)
        info = {"eigenvalues": emb.values.tolist()}
        if scores:
            info["heldout"] = {str(kk): v for kk, v in sorted(scores.items())}
    if usable and not steady:
        fresh_score = heldout(labels)  # the chosen k's score: looked up
        warm_score = heldout(warm)
        # the contexts in effect stay unless a fresh partition predicts clearly better
        # (by more than one paired standard error): a near tie must not flip the model
        better = not_worse(warm_score, fresh_score)
        if (better and parts is not None and not_worse(fresh_score, warm_score)
                and pooled(labels, parts) < pooled(warm, parts)):
            better = False  # a tie, and the contexts in effect pool disjoint manifolds
            info["manifolds"] = True  # that the fresh partition keeps apart
        info["warm_start"] = bool(better)
        best, best_score = (warm, warm_score) if better else (labels, fresh_score)
        if "labels" in combo_of:
            combo = combo_of["labels"]
            combo_score = heldout(combo)  # looked up
            info["recent"] = bool(not not_worse(best_score, combo_score))
            if info["recent"]:
                best, best_score = combo, combo_score
        if "memory" in combo_of:  # remembered contexts back: taken unless clearly worse
            mem_score = heldout(combo_of["memory"])  # looked up
            info["memory"] = not_worse(mem_score, best_score)
            if info["memory"]:
                best = combo_of["memory"]
        labels = best
    index = EMIndex(prev, cur, n_states, neighbours, p.commands)  # for every final fit

    def fit(lab: np.ndarray):
        return fit_labels(prev, cur, lab, n_states, p, nbrs=neighbours, index=index)

    models, gamma, ll = fit(labels)
    share = gamma.mean(0)
    keep = share >= p.min_share
    if recent and not steady:  # a context that appeared since the change holds little of
        keep |= gamma[-recent:].mean(0) >= RECENT_SHARE * p.min_share  # the window yet
    if keep.sum() > p.k_max:  # old contexts plus fresh ones since a change: the largest
        keep &= share >= np.sort(share)[-p.k_max]  # k_max stay, so k stays bounded
    if not p.k and not keep.all() and keep.any():  # prune contexts that explain ~nothing
        models, gamma, ll = fit(gamma[:, keep].argmax(1))
    if not p.k and not steady:
        merged_labels, merges = _merge_clones(heldout, gamma, models.entry)
        info["merges"] = merges
        if merges:
            models, gamma, ll = fit(dense(merged_labels))
    labels = gamma.argmax(1)
    k = models.n_contexts
    if emb is None and k != prev_models.n_contexts:  # a steady re-fit pruned a context:
        emb = embed(graph, p.k_max + 1, seed=p.seed)  # the old view no longer fits
    maps = meta_levels(labels, k, p.n_levels, p.meta_threshold)
    info.update(k=int(k), loglik=float(ll), switch=float(models.switch))
    votes = np.zeros((graph.shape[0], k))
    np.add.at(votes, node, gamma)
    node_out = np.where(votes.sum(1) > 0, votes.argmax(1), -1)
    return Partition(models, labels, maps, emb, node_out, info)
