"""The events hsmc reports: what the learner says about its model (re-clusterings, new and
retired contexts) and what the service says about a stream (bad, lost or out-of-order
input, a failed learner).

Events travel as plain JSON-able dicts -- in ``Learner.pop_events()``, on
``hsmc/<agent>/events``, to the sinks, inside snapshots -- so any zenoh client reads them
without hsmc code. This module is their vocabulary: one constant per ``kind``, the fields
of each kind as a ``TypedDict``, and which kinds are warnings.
"""

from __future__ import annotations

from typing import Any, Literal, TypedDict

__all__ = [
    "RECLUSTER", "NEW_CONTEXT", "RETIRED_CONTEXT", "CONTEXT_RETURNED", "CHANGE_DETECTED",
    "NEW_STATES", "MALFORMED", "DROPPED", "GAP", "EPISODE", "END", "REFUSED",
    "REORDERED", "ERROR", "WARNINGS", "Event", "Recluster", "ContextChange", "Malformed",
    "Dropped", "Gap", "Reordered", "Error", "ContextReturned", "ChangeDetected", "NewStates",
    "level",
]

# -- the learner ---------------------------------------------------------------------
RECLUSTER = "recluster"  # a new partition took effect
NEW_CONTEXT = "new_context"  # a context id appeared at some level
RETIRED_CONTEXT = "retired_context"  # a context id is no longer in the partition
CONTEXT_RETURNED = "context_returned"  # a remembered context came back with its old id
CHANGE_DETECTED = "change_detected"  # surprise says the world changed: re-cluster early
NEW_STATES = "new_states"  # prototypes moved to a region never seen before
# -- the service (added with the agent id) -----------------------------------------------
MALFORMED = "malformed"  # a message failed validation and was dropped
DROPPED = "dropped"  # messages lost in the service's bounded queue
GAP = "gap"  # seq jumped forward
REORDERED = "reordered"  # samples whose seq is not above the previous maximum
ERROR = "error"  # the agent's learner raised; its input is dropped from now on
EPISODE = "episode"  # the stream restarted (seq back to its start, or a jump): a new episode
END = "end"  # the publisher's end-of-stream marker (with the samples it says were lost)
REFUSED = "refused"  # a new agent beyond --max-agents: its messages are not learned

WARNINGS = frozenset({MALFORMED, DROPPED, GAP, ERROR, REFUSED})


class Recluster(TypedDict):
    kind: Literal["recluster"]
    sample: int  # samples learned when it took effect
    transition: int
    version: int  # partition version, 1 for the first
    contexts: list[int]  # contexts per level
    switch_rate: float | None


class ContextChange(TypedDict):
    kind: Literal["new_context", "retired_context"]
    level: int  # 1 = level 1
    id: int
    sample: int
    version: int


class ContextReturned(TypedDict):
    kind: Literal["context_returned"]
    level: int  # always 1: level-1 contexts are remembered
    id: int  # the id it had before it left
    sample: int
    version: int


class ChangeDetected(TypedDict):
    kind: Literal["change_detected"]
    sample: int  # samples learned when the change was seen
    transition: int  # transition at which the surprise test fired
    recluster_at: int  # transition of the re-clustering it scheduled


class NewStates(TypedDict):
    kind: Literal["new_states"]
    sample: int
    states: list[int]  # prototypes moved to novel samples


class Malformed(TypedDict):
    kind: Literal["malformed"]
    agent: str
    sample: int
    reason: str
    bytes: int
    total: int  # malformed messages so far


class Dropped(TypedDict):
    kind: Literal["dropped"]
    agent: str
    sample: int
    messages: int
    total: int


class Gap(TypedDict):
    kind: Literal["gap"]
    agent: str
    sample: int
    missing: int  # seq numbers skipped
    seq: int  # the first seq after the jump


class Reordered(TypedDict):
    kind: Literal["reordered"]
    agent: str
    sample: int
    samples: int
    seq: int


class Error(TypedDict):
    kind: Literal["error"]
    agent: str
    reason: str


Event = (Recluster | ContextChange | ContextReturned | ChangeDetected | NewStates | Malformed
         | Dropped | Gap | Reordered | Error)


def level(event: dict[str, Any]) -> str:
    """``"WARN"`` for the kinds that report lost or bad input or a failure, else ``"INFO"``."""
    return "WARN" if event.get("kind") in WARNINGS else "INFO"
