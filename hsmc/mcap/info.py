"""``hsmc mcap info FILE`` and ``hsmc mcap recover IN OUT``.

No ``mcap`` command-line tool is installable here, and a learner killed with SIGKILL leaves
a file without summary or index that the seeking readers refuse; ``recover`` streams its
records up to the damage and rewrites every complete chunk into a well-formed file.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from .channels import channel_encoding, channel_key, is_derived
from .reader import McapFileError, open_summary

__all__ = ["register", "run", "info", "recover"]


def _fmt_time(ns: int) -> str:
    return f"{ns / 1e9:.3f} s"


def info(path: str) -> dict[str, Any]:
    """Channels (topic, key, encoding, schema, count), metadata and time range of a file."""
    f, reader = open_summary(path)
    with f:
        summary = reader.get_summary()
        stats = summary.statistics
        counts = dict(stats.channel_message_counts) if stats else {}
        channels = []
        for cid, ch in sorted(summary.channels.items()):
            schema = summary.schemas.get(ch.schema_id)
            channels.append(
                {
                    "topic": ch.topic,
                    "key": channel_key(ch),
                    "encoding": channel_encoding(ch, schema),
                    "message_encoding": ch.message_encoding,
                    "schema": f"{schema.name} ({schema.encoding})" if schema else "-",
                    "messages": int(counts.get(cid, 0)),
                    "derived": is_derived(ch),
                }
            )
        try:
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        except Exception as exc:
            raise McapFileError(f"{path}: unreadable metadata ({exc})") from None
        return {
            "path": path,
            "messages": int(stats.message_count) if stats else sum(counts.values()),
            "start_ns": int(stats.message_start_time) if stats else 0,
            "end_ns": int(stats.message_end_time) if stats else 0,
            "chunks": len(summary.chunk_indexes),
            "channels": channels,
            "metadata": metadata,
        }


def recover(src: str, dst: str) -> dict[str, int]:
    """Copy every schema, channel, metadata record and message of ``src`` that lies in a
    complete record (chunk) into a new, indexed ``dst``. Returns counts."""
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    from mcap.writer import CompressionType, Writer

    schemas: dict[int, int] = {0: 0}
    channels: dict[int, int] = {}
    pending: dict[int, Channel] = {}
    n_msg = n_lost_channel = 0
    damaged = ""
    with open(src, "rb") as fin, open(dst, "wb") as fout:
        w = Writer(fout, compression=CompressionType.ZSTD)
        w.start(profile="hsmc", library="hsmc mcap recover")
        try:
            for rec in StreamReader(fin, validate_crcs=True).records:
                if isinstance(rec, Schema):
                    if rec.id not in schemas:
                        schemas[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
                elif isinstance(rec, Channel):
                    pending[rec.id] = rec
                elif isinstance(rec, Metadata):
                    w.add_metadata(rec.name, dict(rec.metadata))
                elif isinstance(rec, Message):
                    cid = channels.get(rec.channel_id)
                    if cid is None:
                        ch = pending.get(rec.channel_id)
                        if ch is None:
                            n_lost_channel += 1
                            continue
                        cid = channels[rec.channel_id] = w.register_channel(
                            ch.topic, ch.message_encoding, schemas.get(ch.schema_id, 0),
                            dict(ch.metadata),
                        )
                    w.add_message(cid, rec.log_time, rec.data, rec.publish_time, rec.sequence)
                    n_msg += 1
        except Exception as exc:  # truncation or corruption: keep what came before
            damaged = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        w.finish()
    return {"messages": n_msg, "orphans": n_lost_channel, "damaged": damaged}


def _run_info(args: argparse.Namespace) -> int:
    d = info(args.file)
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    span = (d["end_ns"] - d["start_ns"]) / 1e9
    print(f"{d['path']}: {d['messages']} messages in {d['chunks']} chunks, "
          f"{_fmt_time(d['start_ns'])} .. {_fmt_time(d['end_ns'])} ({span:.3f} s)")
    for c in d["channels"]:
        tag = "  (viewer only, not replayed)" if c["derived"] else ""
        print(f"  {c['topic']:<32} {c['messages']:>8}  {c['encoding']:<36} {c['schema']}{tag}")
    for name, md in d["metadata"].items():
        print(f"  metadata {name}: " + ", ".join(f"{k}={v}" for k, v in md.items()))
    return 0


def _run_recover(args: argparse.Namespace) -> int:
    if args.input == args.output:
        print("hsmc mcap recover: OUT must differ from IN", file=sys.stderr)
        return 2
    try:
        r = recover(args.input, args.output)
    except OSError as exc:
        print(f"hsmc mcap recover: {exc}", file=sys.stderr)
        return 1
    if r["damaged"] and not r["messages"]:
        print(f"hsmc mcap recover: {args.input}: nothing recoverable ({r['damaged']})",
              file=sys.stderr)
        return 1
    tail = f" (stopped at damage: {r['damaged']})" if r["damaged"] else ""
    print(f"recovered {r['messages']} messages into {args.output}{tail}")
    if r["orphans"]:
        print(f"dropped {r['orphans']} messages whose channel record was lost", file=sys.stderr)
    return 0


def run(args: argparse.Namespace) -> int:
    """Dispatch ``hsmc mcap info|recover``; damaged input is one line on stderr, exit 1."""
    try:
        return int(args.mcap_func(args))
    except McapFileError as exc:
        print(f"hsmc mcap: {exc}", file=sys.stderr)
        return 1


def register(subparsers: Any) -> None:
    """Add ``hsmc mcap`` with its ``info`` and ``recover`` sub-commands."""
    p = subparsers.add_parser("mcap", help="inspect or repair MCAP recordings")
    sub = p.add_subparsers(dest="mcap_command", metavar="{info,recover}", required=True)
    pi = sub.add_parser("info", help="channels, message counts, time range, metadata")
    pi.add_argument("file")
    pi.add_argument("--json", action="store_true", help="machine-readable output")
    pi.set_defaults(mcap_func=_run_info)
    pr = sub.add_parser("recover", help="rewrite a truncated file from its complete chunks")
    pr.add_argument("input", metavar="IN")
    pr.add_argument("output", metavar="OUT")
    pr.set_defaults(mcap_func=_run_recover)
    p.set_defaults(func=run)
