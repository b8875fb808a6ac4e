"""Who may use the console: the holder of the run's token, from a page the console served.

The token is 192 random bits, new each run, unless the operator names a file: an existing file
gives the token (so a bookmark on a phone keeps working), a missing one is created with a new
token, readable by its owner only. Every request is checked in constant time.
"""

from __future__ import annotations

import hmac
import os
import re
import secrets
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

from aroa_bt.core.errors import InputError
from aroa_bt.core.outputs import check_output_path

#: 24 random bytes = 192 bits, URL-safe base64 (32 characters).
TOKEN_BYTES = 24
#: A token read from a file must be URL-safe and at least this long (22 base64 characters hold 128 bits).
MIN_TOKEN_CHARS = 22
_TOKEN_CHARS = re.compile(r"[A-Za-z0-9_\-]+")


def new_token() -> str:
    return secrets.token_urlsafe(TOKEN_BYTES)


def token_from_file(path: str | Path) -> str:
    """The token in ``path``; a new one written there (mode 0600) when the file does not exist."""
    p = Path(path)
    if not p.exists():
        check_output_path(p, "console token (--console-token-file)")
        token = new_token()
        fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(token + "\n")
        return token
    try:
        token = p.read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(p, None, f"cannot read the console token: {e}") from None
    if not _TOKEN_CHARS.fullmatch(token) or len(token) < MIN_TOKEN_CHARS:
        raise InputError(p, None, f"expected one console token of at least {MIN_TOKEN_CHARS} characters "
                                  "A-Z a-z 0-9 _ - (for example from `python3 -c 'import secrets; "
                                  "print(secrets.token_urlsafe(24))'`)")
    return token


def request_token(path: str) -> str | None:
    """The ``token`` query parameter of a request path, or None."""
    values = parse_qs(urlsplit(path).query).get("token")
    return values[0] if values else None


def token_matches(given: str | None, token: str) -> bool:
    if given is None:
        return False
    return hmac.compare_digest(given.encode("utf-8", "replace"), token.encode("ascii"))


def origin_allowed(origin: str | None, host: str | None) -> bool:
    """A WebSocket may only come from a page this console served: its Origin is the Host it asked."""
    if not origin or not host:
        return False
    return origin.lower() in (f"http://{host}".lower(), f"https://{host}".lower())
