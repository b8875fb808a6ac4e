"""Measure the link through the simulated AVR: telemetry rate (wall and rover clock), command
round trip, and how fast simavr runs the firmware unpaced.

    .venv/bin/python firmware/simavr/link_bench.py [seconds]

Needs `make -C firmware simavr` first. Prints numbers only; nothing here is a test.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from pathlib import Path

from aroa_bt.drivers.arduino import ArduinoRover
from aroa_bt.drivers.rover import Command

HERE = Path(__file__).resolve().parent
SIM = HERE.parent / "build" / "simavr" / "aroa_sim"
ELF = HERE.parent / "build" / "aroa_rover.elf"


def start(*flags: str) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([str(SIM), str(ELF), *flags], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    for line in proc.stdout:
        if line.startswith("PTY "):
            return proc, line.split()[1]
    raise SystemExit("aroa_sim printed no PTY line")


def wait(cond, timeout=5.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not cond():
        time.sleep(0.005)
    return cond()


def main() -> None:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 5.0
    proc, port = start()
    rover = ArduinoRover(port, 57600)
    try:
        if not wait(lambda: rover.health().ok):
            raise SystemExit(f"no link: {rover.health().reason}")
        c0, t0 = rover.health().counters, time.monotonic()
        rtts = []
        while time.monotonic() - t0 < seconds:
            seq = rover.send(Command.STOP)
            sent = time.monotonic()
            if wait(lambda: rover.result(seq) is not None, 1.0):
                rtts.append(time.monotonic() - sent)
            time.sleep(0.1)
        c1, t1 = rover.health().counters, time.monotonic()
        frames = c1["telemetry_frames"] - c0["telemetry_frames"]
        rover_s = (c1["rover_uptime_ms"] - c0["rover_uptime_ms"]) / 1000
        print(f"telemetry: {frames / (t1 - t0):.1f} Hz wall, {frames / rover_s:.1f} Hz rover clock")
        print(f"command -> ack: median {statistics.median(rtts) * 1000:.1f} ms, "
              f"max {max(rtts) * 1000:.1f} ms over {len(rtts)} commands")
        print(f"drops {c1['drops']:g}, crc errors {c1['crc_errors']:g}, "
              f"rover rx_bad {c1['rover_rx_bad']:g}")
    finally:
        rover.close()
        proc.kill()
    proc, port = start("--fast")
    rover = ArduinoRover(port, 57600)
    try:
        wait(lambda: rover.telemetry() is not None)
        u0, t0 = rover.health().counters["rover_uptime_ms"], time.monotonic()
        time.sleep(2.0)
        u1, t1 = rover.health().counters["rover_uptime_ms"], time.monotonic()
        print(f"simavr unpaced: {(u1 - u0) / 1000 / (t1 - t0):.2f} x real time")
    finally:
        rover.close()
        proc.kill()


if __name__ == "__main__":
    main()
