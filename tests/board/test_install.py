"""Installing on the rover's board (Debian armhf): what pip is asked for there, and the floors the
suite is also run on (tools/floors.txt), against Debian's own versions."""

from __future__ import annotations

import re
import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest
from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.version import Version

REPO = Path(__file__).resolve().parents[2]
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
FLOORS = REPO / "tools" / "floors.txt"
#: The Debian package that gives each dependency on the board (tools/install-rover installs them).
DEBIAN = {"numpy": "python3-numpy", "opencv-python-headless": "python3-opencv", "pyserial": "python3-serial",
          "pyyaml": "python3-yaml", "rich": "python3-rich"}


def requirements(group: str | None = None) -> list[Requirement]:
    project = PYPROJECT["project"]
    texts = project["dependencies"] if group is None else project["optional-dependencies"][group]
    return [Requirement(t) for t in texts]


def asked_for(machine: str) -> set[str]:
    """The dependencies pip installs on a machine of this ``platform.machine()``."""
    env = default_environment() | {"platform_machine": machine}
    return {r.name.lower() for r in requirements() if r.marker is None or r.marker.evaluate(env)}


def lower_bound(req: Requirement) -> Version | None:
    bounds = [Version(s.version) for s in req.specifier if s.operator in (">=", "==", "~=")]
    return min(bounds) if bounds else None


def floors() -> dict[str, Version]:
    pins = {}
    for line in FLOORS.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, version = line.split("==")
            pins[name.strip().lower()] = Version(version.strip())
    return pins


@pytest.mark.parametrize("machine", ["armv7l", "armv8l"])
def test_on_32_bit_arm_opencv_is_left_to_debian(machine):
    # PyPI has no 32-bit ARM wheel of OpenCV; Debian's python3-opencv is not seen as that package.
    asked = asked_for(machine)
    assert "opencv-python-headless" not in asked
    # numpy stays asked for: Debian's counts for pip, so `pip check` proves its version there.
    assert {"numpy", "py-trees", "pyserial", "pyyaml", "rich"} <= asked


@pytest.mark.parametrize("machine", ["x86_64", "aarch64", "AMD64", "arm64"])
def test_elsewhere_every_dependency_comes_from_pypi(machine):
    assert asked_for(machine) == {r.name.lower() for r in requirements()}


def test_every_runtime_floor_is_pinned_and_every_pin_is_a_floor():
    pins = floors()
    runtime = {r.name.lower(): r for r in requirements() if r.name.lower() != "py-trees"}  # py-trees: pinned
    assert set(runtime) <= set(pins), f"runtime dependencies without a pin in {FLOORS.name}"
    declared = {r.name.lower(): r for r in requirements("test")} | runtime
    for name, pin in pins.items():
        req = declared.get(name)
        assert req is not None and lower_bound(req) is not None, f"{FLOORS.name} pins {name}, which has no floor"
        bound = lower_bound(req)
        assert pin in req.specifier, f"{name}=={pin} is outside {req.specifier}"
        # The first release of the bound's series: 4.6 is tested as 4.6.0.x, 1.24 as 1.24.0.
        assert pin.release[:len(bound.release)] == bound.release, f"{name}: floor {bound}, tested {pin}"
        assert all(p == 0 for p in pin.release[len(bound.release):3]), f"{name}: {pin} is not the first {bound}"


def debian_version(package: str) -> Version | None:
    out = subprocess.run(["apt-cache", "show", "--no-all-versions", package], capture_output=True, text=True).stdout
    m = re.search(r"^Version: (?:\d+:)?([0-9.]+)", out, re.M)
    return Version(m.group(1)) if m else None


@pytest.mark.skipif(shutil.which("apt-cache") is None, reason="not a Debian system: no apt-cache")
@pytest.mark.parametrize("name", sorted(DEBIAN))
def test_debian_meets_each_floor(name):
    have = debian_version(DEBIAN[name])
    if have is None:
        pytest.skip(f"apt-cache knows no {DEBIAN[name]} here")
    req = next(r for r in requirements() if r.name.lower() == name)
    assert have in req.specifier, f"Debian's {DEBIAN[name]} {have} does not meet {req}"
    # opencv-python's fourth number counts its wheel builds of OpenCV's own version.
    assert Version(".".join(map(str, floors()[name].release[:3]))) <= have


def test_install_rover_installs_the_debian_packages():
    script = (REPO / "tools" / "install-rover").read_text()
    listed = set(re.search(r"^packages=\(([^)]*)\)", script, re.M).group(1).split())
    assert set(DEBIAN.values()) | {"python3-venv"} == listed
    assert "--system-site-packages" in script and "--only-binary :all:" in script
    assert re.search(r'pip" check|-m pip check', script)


def test_run_tests_runs_the_suite_on_the_floors_too():
    run_tests = (REPO / "run-tests").read_text()
    assert "-r tools/floors.txt" in run_tests and ".venv-floor/bin/python -m pytest" in run_tests
    # The floors venv takes only the test libraries the floors tests use, as the test extra asks for them.
    floors_test = re.findall(r'"([^"$]+)"', re.search(r"^floors_test=\(([^)]*)\)", run_tests, re.M).group(1))
    assert floors_test and set(floors_test) <= set(PYPROJECT["project"]["optional-dependencies"]["test"])
    assert '"${floors_test[@]}"' in run_tests and "--floors-only" in run_tests
    # CI runs run-tests, which runs both.
    assert re.search(r"^exec \./run-tests\b", (REPO / ".ci" / "run").read_text(), re.M)
