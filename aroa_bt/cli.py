"""aroa: the AROA rover's mission executive: run missions, show trees, detect obstacles, calibrate the camera."""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback

from aroa_bt import __version__
from aroa_bt.core.errors import DeviceError, InputError

#: Subcommands, each a module of ``aroa_bt.app.commands`` with ``register(subparsers)``.
COMMANDS = ("run", "check", "params", "tree", "detect", "calibrate", "replay", "service", "map", "mission")

#: Exit codes (``aroa run --help`` explains them). 70 is sysexits' EX_SOFTWARE: an exception that
#: nothing handles is a bug, and the service starts the mission again only after one (or a crash).
EXIT_ARRIVED, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_SOFTWARE, EXIT_INTERRUPTED = 0, 1, 2, 70, 130


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or of ``only`` that one: a command's module imports what it
    needs (OpenCV, the simulator), which on the rover's board takes seconds."""
    parser = argparse.ArgumentParser(prog="aroa", description=__doc__)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        if only in (None, name):
            importlib.import_module(f"aroa_bt.app.commands.{name}").register(sub)
    return parser


def named_command(argv: list[str]) -> str | None:
    """The command ``argv`` names (its first word), if it is one."""
    first = next((a for a in argv if not a.startswith("-")), None)
    return first if first in COMMANDS else None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(named_command(argv))
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except InputError as e:
        print(f"aroa: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except DeviceError as e:  # nothing has moved: a device could not be opened
        print(f"aroa: error: {e}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt as e:
        print(f"aroa: interrupted ({getattr(e, 'reason', 'Ctrl-C')})", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception:  # a bug outside the tick (whose own errors the runner ends in STOP): not a safe failure
        traceback.print_exc()
        print("aroa: unexpected error (the traceback above)", file=sys.stderr)
        return EXIT_SOFTWARE


if __name__ == "__main__":
    sys.exit(main())
