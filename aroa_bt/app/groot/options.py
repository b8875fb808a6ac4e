"""``aroa run`` options that attach BehaviorTree.CPP's tools: ``--groot2 [PORT]`` and ``--btlog FILE``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from aroa_bt.app.groot.protocol import DEFAULT_PORT
from aroa_bt.core.errors import InputError


def port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 65534:  # PORT + 1 must be a port too
        raise argparse.ArgumentTypeError(f"expected a port from 0 to 65534 (0: any free one), got {text!r}")
    return value


def add_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--groot2", type=port, nargs="?", const=DEFAULT_PORT, default=None, metavar="PORT",
                   help=f"serve the running tree to Groot2 (BehaviorTree.CPP 4's protocol): ZeroMQ REP on PORT "
                        f"(default {DEFAULT_PORT}; 0 picks a free one and prints it) and PUB on PORT+1. Listens on "
                        "127.0.0.1 only: Groot2's protocol has no token (reach it from elsewhere through an SSH "
                        "tunnel). Needs pyzmq and msgpack (the groot2 extra)")
    p.add_argument("--btlog", type=Path, metavar="FILE",
                   help="write the tree's status changes as BehaviorTree.CPP's FileLogger2 (.btlog) for Groot2 "
                        "to replay")


def monitor_views(args: argparse.Namespace) -> list:
    """The views these options ask for, ready before any driver opens (a busy port moves nothing)."""
    views: list = []
    if getattr(args, "btlog", None) is not None:
        from aroa_bt.app.groot.btlog import BtlogView

        views.append(BtlogView(args.btlog))
    if getattr(args, "groot2", None) is not None:
        from aroa_bt.app.groot.publisher import Groot2View, missing_pyzmq

        missing = missing_pyzmq()
        if missing:
            raise InputError(None, "--groot2", missing)
        groot2 = Groot2View(args.groot2)
        print(f"groot2: {groot2.address} (publisher {groot2.publisher_address})", file=sys.stderr, flush=True)
        views.append(groot2)
    return views
