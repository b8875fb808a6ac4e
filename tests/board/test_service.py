"""``aroa service``: the systemd unit that runs a mission on the rover and the udev rules, checked
with systemd's own tools where this machine has them, and the unit's stop signal sent to its command."""

from __future__ import annotations

import configparser
import os
import shlex
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from aroa_bt.cli import main
from aroa_bt.app.commands.service import device_unit, packaged, unit

REPO = Path(__file__).resolve().parents[2]
BOX = REPO / "missions" / "box_avoidance.yaml"


def parse_unit(text: str) -> configparser.ConfigParser:
    cp = configparser.ConfigParser(interpolation=None, strict=True, delimiters=("=",), comment_prefixes=("#",))
    cp.optionxform = str  # systemd keys are case-sensitive
    cp.read_string(text)
    return cp


@pytest.fixture
def arduino_mission(tmp_path) -> Path:
    m = tmp_path / "rover.yaml"
    m.write_text("waypoints: [[0, 1]]\nrover: {driver: arduino, port: /dev/aroa-arduino}\ncamera: {driver: kinect2}\n")
    return m


def test_print_writes_a_unit_that_runs_the_mission_with_the_event_log(capsys):
    assert main(["service", "--print", "--mission", str(BOX), "--user", "odroid"]) == 0
    cp = parse_unit(capsys.readouterr().out)
    s = cp["Service"]
    argv = shlex.split(s["ExecStart"])
    assert Path(argv[0]).is_absolute() and argv[1:] == ["run", str(BOX), "--view", "log"]
    assert s["User"] == "odroid" and s["WorkingDirectory"] == str(BOX.parent)
    assert s["Restart"] == "on-failure"
    # The stop signal is one the executive turns into STOP; bad input and a person's stop are final.
    assert s["KillSignal"] in ("SIGTERM", "SIGINT")
    assert s["SuccessExitStatus"] == "130"
    # Nothing is run when it ends: the last word to the rover is the executive's STOP (or the watchdog's).
    assert not {"ExecStop", "ExecStopPost"} & set(s)
    assert cp["Install"]["WantedBy"] == "multi-user.target"
    assert "BindsTo" not in cp["Unit"]  # the simulator needs no device


def _restarts(service: configparser.SectionProxy, code: int) -> bool:
    """Whether systemd starts the unit again after the executive exits with ``code``
    (systemd.service: Restart=on-failure restarts on an unclean exit code, less the ones listed)."""
    assert service["Restart"] == "on-failure"
    clean = {0} | {int(c) for c in service.get("SuccessExitStatus", "").split()}
    prevent = {int(c) for c in service.get("RestartPreventExitStatus", "").split()}
    return code not in clean and code not in prevent


def test_the_unit_starts_the_mission_again_only_after_a_crash(capsys):
    """A mission that ended safely waits for a person; only an unexpected error (70) restarts it
    (a death by a signal is unclean too, and restarts under on-failure)."""
    from aroa_bt.cli import EXIT_ARRIVED, EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED, EXIT_SOFTWARE

    assert main(["service", "--print", "--mission", str(BOX), "--user", "odroid"]) == 0
    s = parse_unit(capsys.readouterr().out)["Service"]
    assert EXIT_SOFTWARE == 70
    assert _restarts(s, EXIT_SOFTWARE)
    for code in (EXIT_ARRIVED, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED):
        assert not _restarts(s, code), code


def test_an_arduino_mission_binds_the_unit_to_its_port(arduino_mission):
    cp = parse_unit(unit(arduino_mission, "odroid"))
    assert cp["Unit"]["BindsTo"] == cp["Unit"]["After"] == r"dev-aroa\x2darduino.device"


@pytest.mark.parametrize("path", ["/dev/aroa-arduino", "/dev/ttyUSB0", "/dev/serial/by-id/usb-FTDI_FT232R_A9-if00-port0",
                                  "/dev/.hidden", "/dev/odd name"])
def test_device_unit_names_are_systemds(path):
    if shutil.which("systemd-escape") is None:
        pytest.skip("systemd-escape not found (package systemd)")
    want = subprocess.run(["systemd-escape", "--path", "--suffix=device", path], capture_output=True, text=True,
                          check=True).stdout.strip()
    assert device_unit(path) == want


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze not found (package systemd)")
def test_systemd_finds_nothing_wrong_in_the_unit(tmp_path, arduino_mission):
    for mission in (BOX, arduino_mission):
        f = tmp_path / "aroa.service"
        f.write_text(unit(mission, "root"))
        r = subprocess.run(["systemd-analyze", "verify", "--man=no", str(f)], capture_output=True, text=True)
        ours = [line for line in r.stderr.splitlines() if "aroa.service" in line and "dev-aroa" not in line]
        assert r.returncode == 0 and not ours, r.stderr
    # The check is real: a misspelt key is reported.
    f.write_text(unit(BOX, "root").replace("KillSignal=", "KillSignl="))
    r = subprocess.run(["systemd-analyze", "verify", "--man=no", str(f)], capture_output=True, text=True)
    assert "KillSignl" in r.stderr


def test_a_bad_mission_is_an_input_error_and_prints_no_unit(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("waypoints: []\n")
    assert main(["service", "--print", "--mission", str(bad)]) == 2
    out = capsys.readouterr()
    assert out.out == "" and "bad.yaml" in out.err


def test_udev_rules_name_the_arduino_and_open_the_kinect(capsys):
    assert main(["service", "--udev"]) == 0
    rules = [line for line in capsys.readouterr().out.splitlines() if line.strip() and not line.startswith("#")]
    parsed = []
    for line in rules:
        keys = {}
        for part in line.split(", "):
            key, op, value = part.partition("==") if "==" in part else part.partition("+=") if "+=" in part \
                else part.partition("=")
            assert value.startswith('"') and value.endswith('"'), part
            keys[key] = value.strip('"')
        parsed.append(keys)
    arduino = [k for k in parsed if k.get("SYMLINK") == "aroa-arduino"]
    assert len(arduino) == 1 and arduino[0]["SUBSYSTEM"] == "tty" and arduino[0]["GROUP"] == "dialout"
    assert arduino[0]["TAG"] == "systemd"  # the device unit the service binds to
    kinect = {k["ATTR{idProduct}"] for k in parsed if k.get("ATTR{idVendor}") == "045e"}
    assert kinect == {"02c4", "02d8", "02d9"}
    assert packaged("90-aroa.rules").count("\n") > len(rules)


@pytest.mark.slow
def test_the_units_stop_signal_stops_the_rover_and_the_log_suits_journald(tmp_path):
    """The unit's command and stop signal, as systemd would run it (no terminal)."""
    cp = parse_unit(unit(BOX, "root", aroa=f"{sys.executable} -m aroa_bt.cli"))
    s = cp["Service"]
    result = tmp_path / "r.json"
    argv = shlex.split(s["ExecStart"]) + ["--result", str(result)]
    env = {**os.environ, **dict(kv.split("=", 1) for kv in s["Environment"].split())}
    proc = subprocess.Popen(argv, cwd=s["WorkingDirectory"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, env=env)
    lines = [proc.stdout.readline()]
    while b"obstacle" not in lines[-1] and lines[-1]:  # driving, an obstacle seen: the tree is ticking
        lines.append(proc.stdout.readline())
    proc.send_signal(getattr(signal, s["KillSignal"]))
    out, _ = proc.communicate(timeout=30)
    text = b"".join(lines) + out
    assert proc.returncode == 130 and s["SuccessExitStatus"] == "130"  # a clean stop: not restarted
    import json

    r = json.loads(result.read_text())
    assert r["interrupted"] and r["commands"].get("STOP", 0) >= 1
    # One plain line per event: no colours, cursor moves or redraws for journald to show as junk.
    assert b"\x1b" not in text and b"\r" not in text
    assert text.decode().splitlines()[0].startswith("mission ")


def test_the_unit_and_rules_are_packaged():
    import fnmatch
    import tomllib

    data = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["aroa_bt"]
    for name in ("aroa.service", "90-aroa.rules"):
        assert (REPO / "aroa_bt" / "system" / name).is_file()
        assert any(fnmatch.fnmatch(f"system/{name}", pattern) for pattern in data), name
