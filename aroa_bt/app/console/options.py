"""``aroa run`` options of the browser console: ``--console [HOST:]PORT``, ``--console-read-only``,
``--console-token-file FILE``."""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

from aroa_bt.core.errors import InputError

DEFAULT_HOST = "127.0.0.1"


def address(text: str) -> tuple[str, int]:
    """``PORT``, ``HOST:PORT`` or ``[IPv6]:PORT`` as (host, port); the host is 127.0.0.1 unless given."""
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host = DEFAULT_HOST
    elif host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    try:
        port = int(port_text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535 or (sep and not host) or (":" in host and not text.startswith("[")):
        raise argparse.ArgumentTypeError(f"expected [HOST:]PORT with a port from 0 to 65535 (0: any free one), got {text!r}")
    return host, port


def add_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--console", type=address, default=None, metavar="[HOST:]PORT",
                   help=f"serve the operator console to a browser on HOST:PORT (default host {DEFAULT_HOST}; "
                        "port 0 picks a free one) and print its address with the token. Needs websockets "
                        "(the console extra)")
    p.add_argument("--console-read-only", action="store_true", help="the console only watches: no Stop, pause or route edits")
    p.add_argument("--console-token-file", type=Path, metavar="FILE",
                   help="the console's token from FILE (created with a new token when missing) instead of a new one")


def console_views(args: argparse.Namespace, params) -> list:
    """The console view these options ask for, listening before any driver opens."""
    if getattr(args, "console", None) is None:
        for flag in ("console_read_only", "console_token_file"):
            if getattr(args, flag, None):
                raise InputError(None, "--" + flag.replace("_", "-"), "needs --console [HOST:]PORT")
        return []
    if importlib.util.find_spec("websockets") is None:
        raise InputError(None, "--console", "needs the websockets package: pip install 'aroa-bt[console]'")
    from aroa_bt.app.console import auth
    from aroa_bt.app.console.view import ConsoleView

    token = auth.token_from_file(args.console_token_file) if args.console_token_file else auth.new_token()
    host, port = args.console
    return [ConsoleView(host, port, token, read_only=args.console_read_only, params=params)]
