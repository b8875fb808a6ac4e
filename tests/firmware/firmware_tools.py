"""Building the firmware and running it in simavr, for the firmware tests.

Every helper skips (with the reason) when a tool is missing: the test script installs gcc-avr,
avr-libc, arduino-core-avr, simavr, libsimavr-dev and g++ with apt-get.
"""

from __future__ import annotations

import os
import queue
import shutil
import subprocess
import threading
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = ROOT / "firmware"
BUILD = FIRMWARE / "build"
ELF = BUILD / "aroa_rover.elf"
WDT_ELF = BUILD / "wdt" / "aroa_rover.elf"  # make AVR_WDT=1: the AVR's own watchdog on
SIM = BUILD / "simavr" / "aroa_sim"
CORE = Path("/usr/share/arduino/hardware/arduino/avr/cores/arduino")


def need(tool: str, package: str) -> None:
    if shutil.which(tool) is None:
        pytest.skip(f"{tool} not found (install the Debian package {package})")


def make(*targets: str, timeout: float = 300) -> subprocess.CompletedProcess:
    need("make", "make")
    return subprocess.run(["make", "-C", str(FIRMWARE), *targets], capture_output=True, text=True,
                          timeout=timeout)


def build_avr() -> None:
    need("avr-gcc", "gcc-avr")
    if not CORE.is_dir():
        pytest.skip(f"the Arduino AVR core is not at {CORE} (install arduino-core-avr)")
    r = make("all")
    assert r.returncode == 0, f"firmware build failed:\n{r.stdout}\n{r.stderr}"


def build_avr_wdt() -> None:
    build_avr()
    r = make("AVR_WDT=1", "all")
    assert r.returncode == 0, f"firmware build with AVR_WDT=1 failed:\n{r.stdout}\n{r.stderr}"


def build_sim() -> None:
    build_avr()
    need("cc", "gcc")
    if not Path("/usr/include/simavr/sim_avr.h").exists():
        pytest.skip("simavr headers missing (install libsimavr-dev)")
    r = make("simavr")
    assert r.returncode == 0, f"simavr harness build failed:\n{r.stdout}\n{r.stderr}"


class Simulation:
    """aroa_sim running the firmware; ``port`` is its UART0 pty."""

    def __init__(self, *flags: str, elf: Path = ELF) -> None:
        self.proc = subprocess.Popen([str(SIM), str(elf), *flags], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     bufsize=1)
        self.lines: queue.Queue[str] = queue.Queue()
        self.speeds: list[tuple[int, int]] = []
        self.serial_timeouts: list[int] = []  # RoboClaw packet timeouts set, 100 ms units
        self.seen: set[str] = set()  # the first word of every line it printed
        self.sim_ms: dict[str, int] = {}  # simulated ms of the events that report it (HANG, TIMEOUT_STOP)
        self.port = ""
        found = threading.Event()

        def read() -> None:
            for line in self.proc.stdout:
                line = line.strip()
                if line.startswith("PTY "):
                    self.port = line.split(None, 1)[1]
                    found.set()
                elif line.startswith("SPEED "):
                    _, a, b = line.split()
                    self.speeds.append((int(a), int(b)))
                elif line.startswith("SERIAL_TIMEOUT "):
                    self.serial_timeouts.append(int(line.split()[1]))
                word, *rest = line.split() or [""]
                self.seen.add(word)
                if word in ("HANG", "TIMEOUT_STOP") and rest:
                    self.sim_ms[word] = int(rest[0])
                self.lines.put(line)

        threading.Thread(target=read, daemon=True).start()
        if not found.wait(10):
            self.close()
            raise AssertionError(f"aroa_sim printed no PTY line: {self.proc.stderr.read()}")

    def command(self, line: str) -> None:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.command("quit")
                self.proc.wait(2)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()


def inject(port: str, data: bytes) -> None:
    """Write bytes onto the line towards the rover, beside the driver (a second opener)."""
    fd = os.open(port, os.O_WRONLY | os.O_NOCTTY)
    try:
        os.write(fd, data)
    finally:
        os.close(fd)
