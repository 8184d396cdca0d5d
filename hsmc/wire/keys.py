"""zenoh keys of the wire contract: ``hsmc/<agent>/<channel>``, one agent id (which may
itself contain ``/``) and one channel name per key."""

from __future__ import annotations

__all__ = ["PREFIX", "SAMPLES", "TRUTH", "ESTIMATES", "EVENTS", "MODEL", "LOG",
           "MESSAGE_OF", "key", "split"]

PREFIX = "hsmc"
SAMPLES, TRUTH, ESTIMATES, EVENTS, MODEL = "samples", "truth", "estimates", "events", "model"
LOG = "log"  # the events as text, written to MCAP for viewers only

# channel -> protobuf message of the wire contract
MESSAGE_OF = {
    SAMPLES: "hsmc.SampleBatch",
    TRUTH: "hsmc.TruthBatch",
    ESTIMATES: "hsmc.EstimateBatch",
    EVENTS: "hsmc.Event",
}


def key(agent: str, channel: str) -> str:
    """``hsmc/<agent>/<channel>`` (``agent`` may be a key-expression chunk such as ``*``)."""
    return f"{PREFIX}/{agent}/{channel}"


def split(key_expr: str) -> tuple[str, str] | None:
    """``(agent, channel)`` of an hsmc key, None for any other key."""
    parts = str(key_expr).split("/")
    if len(parts) < 3 or parts[0] != PREFIX:
        return None
    return "/".join(parts[1:-1]), parts[-1]
