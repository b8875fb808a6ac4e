"""A hand-written mutation pass: small deliberate bugs in the behaviours, the safety guard and the
link protocol, each run against the tests of its area; a mutant the tests let through survives.

    .venv/bin/python tools/mutate.py [--list]

Prints each mutant, killed or SURVIVED, and the kill rate. The working tree is restored after
each mutant (and on Ctrl-C).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PY = str(ROOT / ".venv/bin/python")

SAFETY_TESTS = ["tests/executive/test_safety.py", "tests/navigation/test_nav_safety.py", "tests/executive/test_aroa_tree.py"]
PATH_TESTS = ["tests/executive/test_behaviours.py", "tests/executive/test_aroa_tree.py", "tests/navigation/test_navigation_leaves.py"]
NAV_TESTS = ["tests/navigation/test_navigation_leaves.py", "tests/navigation/test_planner.py", "tests/navigation/test_nav_safety.py"]
LINK_TESTS = ["tests/drivers/test_protocol.py", "tests/executive/test_behaviours.py", "tests/executive/test_link.py"]

#: (file, text, replacement, tests): each replaces the first occurrence of ``text``.
MUTANTS = [
    ("behaviours/safety.py", "if age > p.pose_timeout:", "if age > p.pose_timeout * 10:", SAFETY_TESTS),
    ("behaviours/safety.py", "if not tel.pose_valid:", "if False:", SAFETY_TESTS),
    ("behaviours/safety.py", "if jump > p.pose_jump_limit:", "if jump > p.pose_jump_limit * 100:", SAFETY_TESTS),
    ("behaviours/safety.py", "if cam_age > p.camera_timeout:", "if cam_age > p.camera_timeout + 5:", SAFETY_TESTS),
    ("behaviours/safety.py", "if health is None or not health.ok:", "if health is None:", SAFETY_TESTS),
    ("behaviours/safety.py", "if still > p.pose_freeze_timeout:", "if still > p.pose_freeze_timeout * 100:", SAFETY_TESTS),
    ("behaviours/safety.py", "if seen < hold:", "if seen < 0:", SAFETY_TESTS),
    ("behaviours/safety.py", "return Status.FAILURE if reason else Status.SUCCESS", "return Status.SUCCESS", SAFETY_TESTS),
    ("behaviours/safety.py", "self.request(Command.STOP, why=\"holding the rover stopped\")", "pass", SAFETY_TESTS),
    ("behaviours/path.py", "return Status.SUCCESS if d <= self.tunable(\"waypoint_radius\") else Status.FAILURE",
     "return Status.SUCCESS if d < 0 else Status.FAILURE", PATH_TESTS),
    ("behaviours/path.py", "if off > p.heading_tolerance:", "if off > 1000:", PATH_TESTS),
    ("behaviours/path.py", "if now - self.started > p.turn_timeout:", "if False:", PATH_TESTS),
    ("behaviours/path.py", "self.turn = Turn(pose.heading + err, err > 0, self.ctx.clock.now())",
     "self.turn = Turn(pose.heading + err, err >= 0, self.ctx.clock.now())", PATH_TESTS),
    ("behaviours/path.py", "if not stopped(tel, sent):", "if False:", PATH_TESTS),
    ("behaviours/avoidance.py", "if self.ctx.clock.now() < self.until or scan is None or scan.stamp < self.until:",
     "if self.ctx.clock.now() < self.until or scan is None:", PATH_TESTS),
    ("behaviours/avoidance.py", "if self.total + self.tunable(\"scan_step\") > self.tunable(\"scan_max_total\") + 1e-9:",
     "if False:", PATH_TESTS + ["tests/missions/test_sim_missions.py::test_impossible_mission_ends_at_the_thesis_scan_bound"]),
    ("behaviours/avoidance.py", "return False  # still turning", "return True", PATH_TESTS),
    ("aroa_bt/perception/footprint.py", "pose.heading, 0.0, length, half_width)",
     "pose.heading, 0.0, length, half_width / 2)", NAV_TESTS),
    ("behaviours/detours.py", "if self.missing >= 3:", "if self.missing >= 300:", NAV_TESTS),
    ("behaviours/detours.py", "if scan is None or scan.stamp <= self.done_at:", "if scan is None:", NAV_TESTS),
    ("behaviours/following.py", "if blind is None or blind:", "if blind is None:", NAV_TESTS),
    ("behaviours/recovery.py", "if self.attempts >= p.max_recoveries:", "if False:", NAV_TESTS),
    ("behaviours/acting.py", "self.reset_port(\"command\")", "pass", SAFETY_TESTS + PATH_TESTS),
    ("drivers/link.py", "if not math.isfinite(parameter):", "if False:", LINK_TESTS),
    ("drivers/link.py", "if want.command in TURNS and s.taken_by(self.driver.telemetry()):", "if False:", LINK_TESTS),
    ("drivers/link.py", "if self.clock.now() - s.at < self.resend_period:", "if False:", LINK_TESTS),
    ("drivers/protocol.py", "if len(payload) < MIN_PAYLOAD", "if len(payload) < 0", ["tests/drivers"]),
]


def run(tests: list[str]) -> bool:
    """True when the tests pass (the mutant survives)."""
    r = subprocess.run([PY, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests], cwd=ROOT,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return r.returncode == 0


def main() -> int:
    if "--list" in sys.argv:
        for f, a, b, _ in MUTANTS:
            print(f"{f}: {a!r} -> {b!r}")
        return 0
    killed = 0
    for f, a, b, tests in MUTANTS:
        path = ROOT / f
        text = path.read_text()
        if a not in text:
            print(f"MISSING  {f}: {a!r}")
            continue
        try:
            path.write_text(text.replace(a, b, 1))
            survived = run(tests)
        finally:
            path.write_text(text)
        killed += not survived
        print(f"{'SURVIVED' if survived else 'killed  '} {f}: {a[:60]!r}", flush=True)
    print(f"kill rate {killed}/{len(MUTANTS)} = {killed / len(MUTANTS):.0%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
