"""Files the commands write (results, plots, recordings, trees), checked before any work starts:
on a rover, a result that cannot be written must be found out before it drives, not after."""

from __future__ import annotations

import os
from pathlib import Path

from aroa_bt.core.errors import InputError


def check_output_path(path: str | Path | None, what: str) -> Path | None:
    """``path`` as a Path when a file can be written there (None passes through); else an
    InputError naming the path: its folder is missing or not a folder, it is a folder itself, or
    neither it nor its folder is writable. ``what`` says what the file is, e.g. "result (--result)"."""
    if path is None:
        return None
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise InputError(p, None, f"cannot write the {what} here: it is a folder, expected a file name")
    if not folder.exists():
        raise InputError(p, None, f"cannot write the {what} here: the folder {folder} does not exist")
    if not folder.is_dir():
        raise InputError(p, None, f"cannot write the {what} here: {folder} is not a folder")
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError(p, None, f"cannot write the {what} here: the file is not writable")
    if not p.exists() and not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(p, None, f"cannot write the {what} here: the folder {folder} is not writable")
    return p
