"""Iterate an MCAP recording as the zenoh traffic it captured.

Why a separate module: ``hsmc learn --input``, ``hsmc replay`` and ``hsmc score`` all need
the same thing -- (key, payload, encoding, log time) in log-time order -- and the same
one-line error on a damaged file, instead of three different tracebacks from the reader.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from typing import Any

from .channels import channel_encoding, channel_key, is_derived

__all__ = ["iter_mcap", "open_summary", "McapFileError"]


class McapFileError(ValueError):
    """A missing, corrupt or truncated MCAP file (the message is one line)."""


def _fail(path: str, exc: BaseException | str) -> McapFileError:
    why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return McapFileError(
        f"{path}: corrupt or truncated MCAP file ({why}); "
        f"'hsmc mcap recover {path} OUT.mcap' may rescue its complete chunks"
    )


def open_summary(path: str) -> tuple[Any, Any]:
    """(open file, reader) after checking that the file exists and has a summary section."""
    from mcap.reader import make_reader

    if not os.path.isfile(path):
        raise McapFileError(f"{path}: no such file")
    f = open(path, "rb")  # noqa: SIM115 (caller closes)
    try:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
    except Exception as exc:  # the mcap package raises many unrelated types
        f.close()
        if "record has length" in str(exc):  # a summary offset into the void
            raise McapFileError(
                f"{path}: truncated MCAP file, no readable summary (was the recorder "
                f"killed?); 'hsmc mcap recover {path} OUT.mcap' rewrites its complete chunks "
                "into a readable file"
            ) from None
        raise _fail(path, exc) from None
    if summary is None:
        f.close()
        raise _fail(path, "no summary section")
    return f, reader


def iter_mcap(
    path: str,
    topics: Iterable[str] | None = None,
    start_time: int | None = None,
    *,
    include_derived: bool = False,
    publish_time: bool = False,
) -> Iterator[Any]:
    """Yield ``(zenoh key, payload, zenoh encoding, log_time_ns)`` in log-time order.

    ``topics`` filters on MCAP topics (``/hsmc/a/samples``) or zenoh keys; ``start_time``
    skips messages logged before it; derived (viewer-only) channels are skipped unless
    ``include_derived``. Raises :class:`McapFileError` (a ``ValueError`` with a
    one-line message) on a missing, truncated or corrupt file, possibly after yielding the
    messages before the damage. ``publish_time``: yield the message's publish time too, as
    a fifth element.
    """
    f, reader = open_summary(path)
    wanted = None if topics is None else {"/" + t.lstrip("/") for t in topics}
    cache: dict[int, tuple[str, str]] = {}
    try:
        with f:
            for schema, channel, message in reader.iter_messages(
                topics=sorted(wanted) if wanted is not None else None,
                start_time=start_time,
                log_time_order=True,
            ):
                ke = cache.get(channel.id)
                if ke is None:
                    skip = is_derived(channel) and not include_derived
                    ke = (channel_key(channel), channel_encoding(channel, schema), skip)
                    cache[channel.id] = ke
                if ke[2]:
                    continue
                if publish_time:
                    yield ke[0], message.data, ke[1], message.log_time, message.publish_time
                else:
                    yield ke[0], message.data, ke[1], message.log_time
    except McapFileError:
        raise
    except Exception as exc:
        raise _fail(path, exc) from None
