"""``aroa service``: the systemd unit that runs a mission on the rover, and udev rules for its devices."""

from __future__ import annotations

import argparse
import getpass
import sys
from importlib.resources import files
from pathlib import Path
from string import Template

#: Where the unit looks for its mission unless told otherwise: one stable place on the rover.
DEFAULT_MISSION = Path("/etc/aroa/mission.yaml")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("service", help="print the systemd unit that runs a mission, or the udev rules")
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--print", action="store_true", help="print the systemd unit (aroa.service)")
    what.add_argument("--udev", action="store_true", help="print udev rules: /dev/aroa-arduino, the Kinect v2")
    p.add_argument("--mission", type=Path, default=DEFAULT_MISSION, metavar="FILE",
                   help=f"the mission the unit runs (default {DEFAULT_MISSION})")
    p.add_argument("--user", default=None, metavar="NAME", help="the user it runs as (default: you)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    if args.udev:
        sys.stdout.write(packaged("90-aroa.rules"))
    else:
        sys.stdout.write(unit(args.mission, args.user or getpass.getuser()))
    return 0


def packaged(name: str) -> str:
    return (files("aroa_bt") / "system" / name).read_text(encoding="utf-8")


def unit(mission: Path, user: str, aroa: str | None = None) -> str:
    """aroa.service for ``mission``. A mission that is already there is checked as ``aroa run``
    checks it, and when it drives the Arduino the unit waits for its port and stops with it."""
    mission = mission.absolute()
    device = ""
    if mission.exists():
        from aroa_bt.app.mission import load_mission

        rover = load_mission(mission).rover
        if rover.get("driver") == "arduino":
            dev = device_unit(str(rover["port"]))
            device = (f"# Started once the Arduino's port is there, stopped if it goes away.\n"
                      f"BindsTo={dev}\nAfter={dev}\n")
    return Template(packaged("aroa.service")).substitute(
        mission=mission, device=device, user=user, workdir=mission.parent, aroa=aroa or executable())


def executable() -> str:
    """This installation's ``aroa``: the script beside the interpreter (a venv's bin/), else ``python -m``."""
    script = Path(sys.executable).with_name("aroa")
    return str(script) if script.exists() else f"{sys.executable} -m aroa_bt.cli"


def device_unit(path: str) -> str:
    """systemd's name for the device unit of ``path`` (``systemd-escape --path --suffix=device``)."""
    name = "/".join(p for p in Path(path).as_posix().split("/") if p)

    def keep(i: int, c: str) -> bool:
        return c == "/" or (c.isascii() and (c.isalnum() or c in "_.") and not (i == 0 and c == "."))

    return "".join("-" if c == "/" else c if keep(i, c) else "".join(f"\\x{b:02x}" for b in c.encode())
                   for i, c in enumerate(name)) + ".device"
