"""Bridges between zenoh and MCAP files (``hsmc record``, ``hsmc replay``), and the zenoh
command-line flags they share with zenoh's own example programs.

The flag handling lives here rather than in each bridge so both accept exactly the same
``-m/-e/-l/-c/--no-multicast-scouting/--cfg`` set as the service commands: it delegates to
``hsmc.service.zconfig`` when that is installed, with a local fallback. zenoh itself is
imported lazily.
"""

from __future__ import annotations

import argparse
import json
import os
from typing import Any

__all__ = ["add_zenoh_args", "zenoh_config"]


def add_zenoh_args(p: argparse.ArgumentParser) -> None:
    """The connection flags of zenoh's examples."""
    try:
        from hsmc.service.zconfig import add_zenoh_args as shared
    except ImportError:
        shared = None
    if shared is not None:
        shared(p)
        return
    g = p.add_argument_group("zenoh")
    g.add_argument("-m", "--mode", choices=["peer", "client", "router"], help="session mode")
    g.add_argument("-e", "--connect", action="append", default=[], metavar="ENDPOINT",
                   help="endpoint to connect to (repeatable), e.g. tcp/127.0.0.1:7447")
    g.add_argument("-l", "--listen", action="append", default=[], metavar="ENDPOINT",
                   help="endpoint to listen on (repeatable)")
    g.add_argument("-c", "--config", metavar="FILE", help="zenoh config file (json5)")
    g.add_argument("--no-multicast-scouting", action="store_true",
                   help="disable multicast scouting")
    g.add_argument("--cfg", action="append", default=[], metavar="KEY:VALUE",
                   help="any config key, VALUE as JSON5 (repeatable)")


def zenoh_config(args: argparse.Namespace) -> Any:
    """A ``zenoh.Config`` from the flags (``-c`` file, else ``ZENOH_CONFIG``, else default).
    Raises ``ValueError`` with a one-line message on a bad option."""
    try:
        from hsmc.service.zconfig import make_config
    except ImportError:
        make_config = None
    if make_config is not None and hasattr(args, "_zenoh_default_mode"):
        return make_config(args)
    import zenoh

    path = getattr(args, "config", None) or os.environ.get("ZENOH_CONFIG")
    conf = zenoh.Config.from_file(path) if path else zenoh.Config()
    if getattr(args, "mode", None):
        conf.insert_json5("mode", json.dumps(args.mode))
    if getattr(args, "connect", None):
        conf.insert_json5("connect/endpoints", json.dumps(args.connect))
    if getattr(args, "listen", None):
        conf.insert_json5("listen/endpoints", json.dumps(args.listen))
    if getattr(args, "no_multicast_scouting", False):
        conf.insert_json5("scouting/multicast/enabled", "false")
    for item in getattr(args, "cfg", None) or []:
        key, sep, value = item.partition(":")
        if not sep:
            raise ValueError(f"--cfg expects KEY:VALUE, got {item!r}")
        conf.insert_json5(key, value)
    return conf
