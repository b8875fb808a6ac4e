"""Perception depends on no driver: the drivers import the sensor descriptions from perception."""

from __future__ import annotations

import ast
from pathlib import Path

import aroa_bt.perception

PERCEPTION = Path(aroa_bt.perception.__file__).parent


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_perception_imports_no_driver():
    offenders = {p.name: sorted(m for m in _imports(p) if m.startswith("aroa_bt.drivers"))
                 for p in PERCEPTION.glob("*.py")}
    assert {k: v for k, v in offenders.items() if v} == {}


def test_camera_descriptions_have_one_home():
    from aroa_bt.drivers import kinect2, replay
    from aroa_bt.drivers.sim import camera as sim_camera
    from aroa_bt.perception import depth_camera

    for mod in (kinect2, replay, sim_camera):
        assert mod.DepthFrame is depth_camera.DepthFrame and mod.CameraHealth is depth_camera.CameraHealth
