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


MAGIC = b"\x89MCAP0\r\n"
OP_CHUNK = 0x06
OP_DATA_END = 0x0F
OP_FOOTER = 0x02


def _top_records(data: bytes) -> Any:
    """(offset, opcode, whole record bytes) of the top-level records after the magic, up
    to the data end; a record whose length runs past the file ends the walk (truncation),
    and the walk resyncs on the next plausible chunk header after a damaged length."""
    pos, n = len(MAGIC), len(data)
    while pos + 9 <= n:
        op = data[pos]
        length = int.from_bytes(data[pos + 1 : pos + 9], "little")
        end = pos + 9 + length
        if op == OP_FOOTER:
            return
        if op == 0 or op > 0x10 or end > n:
            nxt = data.find(bytes([OP_CHUNK]), pos + 1)
            while nxt != -1 and nxt + 9 <= n:  # next chunk whose length fits the file
                ln = int.from_bytes(data[nxt + 1 : nxt + 9], "little")
                if 0 < ln and nxt + 9 + ln <= n:
                    break
                nxt = data.find(bytes([OP_CHUNK]), nxt + 1)
            yield pos, -1, b""  # damage marker
            if nxt == -1 or nxt + 9 > n:
                return
            pos = nxt
            continue
        yield pos, op, data[pos:end]
        pos = end


def recover(src: str, dst: str) -> dict[str, Any]:
    """Copy every schema, channel, metadata record and message of ``src`` that lies in an
    intact record (a chunk whose CRC holds) into a new, indexed ``dst``: a damaged chunk is
    skipped and the chunks after it are kept. Returns counts and the damage seen."""
    import io

    from mcap.exceptions import EndOfFile
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    from mcap.writer import CompressionType, Writer

    schemas: dict[int, int] = {0: 0}
    channels: dict[int, int] = {}
    pending: dict[int, Channel] = {}
    n_msg = n_lost_channel = bad_records = 0
    first_damage = ""
    with open(src, "rb") as fin:
        data = fin.read()
    if not data.startswith(MAGIC):
        raise McapFileError(f"{src}: not an MCAP file (no magic)")
    intact: list[list[Any]] = []
    for pos, op, raw in _top_records(data):
        if op == -1:
            bad_records += 1
            first_damage = first_damage or f"damaged record at byte {pos}"
            continue
        recs: list[Any] = []
        try:
            for rec in StreamReader(io.BytesIO(raw), skip_magic=True,
                                    validate_crcs=True).records:
                recs.append(rec)
        except EndOfFile:  # the one record we fed has been read whole
            pass
        except Exception as exc:  # a damaged chunk: skip it, keep the others
            bad_records += 1
            why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            first_damage = first_damage or f"record at byte {pos}: {why}"
            continue
        intact.append(recs)
    # schemas and channels from anywhere (a chunk or the summary): a damaged first chunk
    # must not orphan the messages of the intact ones
    known_schemas = {r.id: r for recs in intact for r in recs if isinstance(r, Schema)}
    for recs in intact:
        for r in recs:
            if isinstance(r, Channel):
                pending.setdefault(r.id, r)
    seen_meta: set[tuple[str, str]] = set()
    with open(dst, "wb") as fout:
        w = Writer(fout, compression=CompressionType.ZSTD)
        w.start(profile="hsmc", library="hsmc mcap recover")
        for recs in intact:
            for rec in recs:
                if isinstance(rec, Metadata):
                    sig = (rec.name, json.dumps(dict(rec.metadata), sort_keys=True))
                    if sig not in seen_meta:  # a record may appear twice: keep one
                        seen_meta.add(sig)
                        w.add_metadata(rec.name, dict(rec.metadata))
                elif isinstance(rec, Message):
                    cid = channels.get(rec.channel_id)
                    if cid is None:
                        ch = pending.get(rec.channel_id)
                        if ch is None:
                            n_lost_channel += 1
                            continue
                        sid = 0
                        if ch.schema_id:
                            if ch.schema_id not in schemas and ch.schema_id in known_schemas:
                                sc = known_schemas[ch.schema_id]
                                schemas[sc.id] = w.register_schema(sc.name, sc.encoding,
                                                                   sc.data)
                            sid = schemas.get(ch.schema_id, 0)
                        cid = channels[rec.channel_id] = w.register_channel(
                            ch.topic, ch.message_encoding, sid, dict(ch.metadata),
                        )
                    w.add_message(cid, rec.log_time, rec.data, rec.publish_time, rec.sequence)
                    n_msg += 1
        w.finish()
    return {"messages": n_msg, "orphans": n_lost_channel, "damaged": first_damage,
            "damaged_records": bad_records}


def verify(path: str) -> str:
    """"" (intact) or the first damage: every record of the file read with its CRCs."""
    from mcap.stream_reader import StreamReader

    try:
        with open(path, "rb") as f:
            for _ in StreamReader(f, validate_crcs=True).records:
                pass
    except Exception as exc:
        return str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return ""


def _run_info(args: argparse.Namespace) -> int:
    d = info(args.file)
    damage = verify(args.file)
    d["damaged"] = damage
    if damage:
        print(f"hsmc mcap info: {args.file}: damaged ({damage}); 'hsmc mcap recover "
              f"{args.file} OUT.mcap' keeps every intact chunk", file=sys.stderr)
    if args.json:
        print(json.dumps(d, indent=2))
        return 1 if damage else 0
    span = (d["end_ns"] - d["start_ns"]) / 1e9
    print(f"{d['path']}: {d['messages']} messages in {d['chunks']} chunks, "
          f"{_fmt_time(d['start_ns'])} .. {_fmt_time(d['end_ns'])} ({span:.3f} s)")
    for c in d["channels"]:
        tag = "  (viewer only, not replayed)" if c["derived"] else ""
        print(f"  {c['topic']:<32} {c['messages']:>8}  {c['encoding']:<36} {c['schema']}{tag}")
    for name, md in d["metadata"].items():
        print(f"  metadata {name}: " + ", ".join(f"{k}={v}" for k, v in md.items()))
    return 1 if damage else 0


def _run_recover(args: argparse.Namespace) -> int:
    if args.input == args.output:
        print("hsmc mcap recover: OUT must differ from IN", file=sys.stderr)
        return 2
    try:
        r = recover(args.input, args.output)
    except FileNotFoundError:
        print(f"hsmc mcap recover: {args.input}: no such file", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"hsmc mcap recover: {exc.filename or args.input}: {exc.strerror or exc}",
              file=sys.stderr)
        return 1
    if r["damaged"] and not r["messages"]:
        print(f"hsmc mcap recover: {args.input}: nothing recoverable ({r['damaged']})",
              file=sys.stderr)
        return 1
    tail = (f" (skipped {r['damaged_records']} damaged record(s); first: {r['damaged']})"
            if r["damaged"] else "")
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
