"""The learner's context memory at work: contexts that leave the window are remembered
by their signature (:mod:`hsmc.core.memory`), looked for after a detected change, handed
to the job as seeds, and given their old ids back when they return.

A mixin of :class:`~hsmc.core.learner.Learner`: these are the steps of the stream and of
a partition's installation that read or write the memory, kept in one place so the
thresholds below are read together.
"""

from __future__ import annotations

import numpy as np

from .memory import Signature, Taken, density, signature, similarity
from .recluster import Partition
from .tracker import IdTable

__all__ = ["Recall"]

MIN_REMEMBERED = 1000  # window transitions a context must hold to be remembered
MIN_RECALLED = 200  # ... and to be compared with the remembered ones
RECALL_SIMILARITY = 0.3  # a look after a change: least likeness to a remembered context
SEED_DENSITY = 0.02  # least kernel density of a signature where it seeds a transition


class Recall:
    """Memory steps of a learner (``Learner`` inherits them)."""

    def _probe(self) -> None:
        """A look at the memory ``recall_delay`` transitions after a detected change: if
        the data since the change lands where a remembered context lived more than where
        any context in effect lives, the world has likely gone back to it, so its
        re-clustering runs now and takes effect ``recall_apply_delay`` later (a false
        alarm in a world that did not change keeps the slower path, with more data)."""
        self.recall_at = -1
        recent = self.n_transitions - self.change_at
        seq = self.window.ordered()[0][-recent:]
        occ = np.bincount(self.protos.dest(seq), minlength=self.config.n_prototypes)
        sig = signature(occ.astype(float), self.protos.centers)
        scale, width = self._likeness()
        mem = max((similarity(sig, s, scale, width) for s in self.memory.sigs), default=0.0)
        cur = max((similarity(sig, s, scale, width) for s in self.signatures.values()),
                  default=0.0)
        if mem >= RECALL_SIMILARITY and mem > cur:
            self._trigger(fast=True)

    def _memory_seeds(self, states: np.ndarray, recent: int | None) -> np.ndarray | None:
        """For each transition since a detected change, the remembered context whose
        signature is densest where it lands, if that is denser than every context in
        effect there (else -1): the memory's guess at which old contexts are back, for
        the job to try (:func:`recluster`'s ``seeds``). None when there is nothing to
        guess (no change, an empty memory, no transition seeded, or ``recall_seeds``
        off)."""
        if not (self.config.recall_seeds and recent and self.memory.ids):
            return None
        scale, width = self._likeness()
        dens = np.stack([density(sig, self.protos.centers, scale, width)
                         for sig in self.memory.sigs + list(self.signatures.values())])
        m = len(self.memory.ids)
        best = np.argmax(dens, axis=0)  # (P,) the densest signature at each prototype
        floor = dens.max(0) >= SEED_DENSITY
        pick = np.where((best < m) & floor, best, -1)
        n = min(int(recent), len(states) - 1)  # transitions: the window's, at most
        seeds = pick[self.protos.dest(np.asarray(states[len(states) - n:]))]
        return seeds if (seeds >= 0).any() else None

    def _remember(self, table: IdTable, new: list[int], retired: list[int],
                  part: Partition, states: np.ndarray | None, trigger: int = 0) -> list[int]:
        """Context memory (:mod:`hsmc.core.memory`): retired contexts are stored with their
        last signature; a new context that matches a stored one takes back its id (the
        table is changed in place). Returns the ids that came back. A signature is the
        context's occupancy in the window (states its transitions land in); only contexts
        that held ``MIN_REMEMBERED`` transitions are remembered (a context of an early,
        over-split partition is not worth recognizing), and a context is compared with
        the remembered ones from the first time it holds ``MIN_RECALLED`` until it holds
        ``MIN_REMEMBERED`` (a returning context's first few hundred transitions can still
        lie on the states of the phase before it, so its first likeness may be too low).

        A context found again in data from before it left (a re-split of what the window
        still held) keeps the signature it was remembered by while that is all its data
        (``frozen``: its id -> the transition it had left at; ``trigger``: the transition
        the job's window ends at): that data has been re-read onto the prototypes of
        later regions (:meth:`_relocate`), and a signature taken from it now drifts from
        the context it was (the unnamed ``20000:0,2;40000:1,3,4;20000:0,2`` seed 3: the
        returning wall 2 met its first signature at 0.692, one taken 550 prototype moves
        later at 0.467)."""
        if not self.config.memory or states is None:
            return []
        for cid in retired:
            sig = self.signatures.pop(cid, None)
            self.frozen.pop(cid, None)
            if sig is not None and sig.mass >= MIN_REMEMBERED:
                self.memory.store(cid, sig, trigger)
        centers = self.protos.centers
        scale, width = self._likeness()
        k, n = part.models.n_contexts, self.config.n_prototypes
        occ = np.zeros((n, k))
        ok = part.labels >= 0
        np.add.at(occ, (self.protos.dest(states[1:][ok]), part.labels[ok]), 1.0)
        sigs = {int(cid): signature(occ[:, j], centers)
                for j, cid in enumerate(table.ids) if occ[:, j].sum() >= MIN_RECALLED}
        back, before = [], self.signatures
        when = trigger - len(part.labels) + np.arange(len(part.labels))  # each transition's
        for j, cid in enumerate(table.ids.tolist()):  # a frozen signature stays while all
            at = self.frozen.get(cid)  # the context holds is from before it left
            if at is not None:
                if cid in sigs and cid in before and _before(when[part.labels == j], at):
                    sigs[cid] = before[cid]
                else:
                    del self.frozen[cid]
        looks = []  # (index, id) of the young contexts no remembered one was like enough
        for j, cid in enumerate(table.ids.tolist()):
            if cid not in sigs:
                continue
            young = cid not in before or before[cid].mass < MIN_REMEMBERED
            if cid in new or young:  # the first looks at this context, while it is light
                found = self.memory.take(sigs[cid], scale, width)
                if found is None:
                    looks.append((j, cid))
                else:
                    back.append(self._take_back(table, j, cid, found, sigs, new, retired,
                                                when[part.labels == j]))
        if looks:  # those that choose a remembered context by far, and it them
            found = self.memory.take_mutual([sigs[c] for _, c in looks], scale, width)
            for (j, cid), got in zip(looks, found, strict=True):
                if got is not None:
                    back.append(self._take_back(table, j, cid, got, sigs, new, retired,
                                                when[part.labels == j]))
        for cid, sig in list(sigs.items()):  # a fading context keeps its best likeness
            prev = before.get(cid)
            if prev is not None and cid not in back and sig.mass < 0.8 * prev.mass and \
                    similarity(sig, prev, scale, width) >= 0.3:
                sigs[cid] = prev
        self.signatures = sigs
        return back

    def _take_back(self, table: IdTable, j: int, cid: int, found: Taken,
                   sigs: dict[int, Signature], new: list[int], retired: list[int],
                   when: np.ndarray) -> int:
        """:func:`_give_back`; found in data from before it left, the context keeps the
        signature it was remembered by (``frozen``). Position mode only: with commands,
        contexts are laws over shared states, their occupancies tell them apart less,
        and they leave and come back at every job (car seed 4: one context from sample
        20 500 on), where an old signature kept only moves the churn (ari_top 0.207 ->
        0.142)."""
        old = _give_back(table, j, cid, found, sigs, new, retired)
        if found[2] > 0 and self.config.motor != "command" and _before(when, found[2]):
            sigs[old] = found[1]
            self.frozen[old] = int(found[2])
        return old

    def _likeness(self) -> tuple[np.ndarray, float]:
        """Feature scale and kernel width that signatures are compared in (three typical
        sample-to-prototype distances)."""
        return self.protos.scale, 3.0 * max(self.protos.typical, 1e-6)


def _before(when: np.ndarray, at: int) -> bool:
    """Most of a context's window transitions (at transitions ``when``) are from before
    transition ``at``."""
    return bool(len(when)) and float(np.median(when)) < at


def _give_back(table: IdTable, j: int, cid: int, found: Taken,
               sigs: dict[int, Signature], new: list[int], retired: list[int]) -> int:
    """Context ``j`` of the table (id ``cid``) is the remembered one ``found``: it takes
    back the old id. Seen again for a moment (a few hundred transitions), it keeps the
    likeness it was remembered by until its new data outweighs it: else, leaving again
    before it grows, it would be too light to remember. A kept id that gives way to the
    old one is retired (said so in the events). Returns the old id."""
    old, kept, _ = found
    table.ids[j] = old
    seen = sigs.pop(cid)
    sigs[old] = seen if seen.mass >= kept.mass else kept
    if cid not in new:
        retired.append(cid)
    return old
