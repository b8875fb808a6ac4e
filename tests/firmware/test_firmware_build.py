"""The firmware builds for the ATmega328P within its budget, and its logic passes on the host."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from firmware_tools import build_avr, make, need

pytestmark = pytest.mark.firmware


def test_builds_within_flash_and_ram_budget():
    build_avr()
    r = make("size")
    assert r.returncode == 0, r.stdout + r.stderr
    flash = int(re.search(r"Flash:\s+(\d+) bytes", r.stdout).group(1))
    ram = int(re.search(r"RAM:\s+(\d+) bytes", r.stdout).group(1))
    assert 4000 < flash <= 16384, r.stdout  # <= 50 % of 32 KB, and more than an empty sketch
    assert 300 < ram <= 819, r.stdout  # <= 40 % of 2 KB


def test_the_avr_watchdog_build_is_within_budget_and_differs():
    build_avr()
    r = make("AVR_WDT=1", "all")
    assert r.returncode == 0, r.stdout + r.stderr
    flash = int(re.search(r"Flash:\s+(\d+) bytes", r.stdout).group(1))
    ram = int(re.search(r"RAM:\s+(\d+) bytes", r.stdout).group(1))
    assert flash <= 16384 and ram <= 819, r.stdout
    plain = make("size")
    assert int(re.search(r"Flash:\s+(\d+) bytes", plain.stdout).group(1)) < flash  # wdt code is in


def test_host_logic_tests_pass():
    need("g++", "g++")
    r = make("host-test")
    m = re.search(r"(\d+) passed, (\d+) failed", r.stdout)
    assert m, f"no summary from the host tests:\n{r.stdout}\n{r.stderr}"
    passed, failed = int(m.group(1)), int(m.group(2))
    assert failed == 0 and r.returncode == 0, r.stdout
    assert passed >= 100, r.stdout


def test_arduino_mk_builds_the_same_sketch():
    need("avr-gcc", "gcc-avr")
    if not Path("/usr/share/arduino/Arduino.mk").exists():
        pytest.skip("arduino-mk is not installed (Debian package arduino-mk)")
    r = make("arduino-mk")
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    m = re.search(r"Program:\s+(\d+) bytes", r.stdout)
    assert m and int(m.group(1)) <= 16384, r.stdout[-2000:]
