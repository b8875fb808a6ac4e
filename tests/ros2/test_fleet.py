"""Two rovers on one router, each an ``aroa run`` process of its own in its namespace: a
subscriber sees both, and a stop sent to one stops only that one. And ``--ros2`` with no router
at the endpoint: a clear error, and nothing opened."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from ros2_kit import Listener, free_port, put, session

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
AROA = Path(sys.executable).with_name("aroa")


def rover_mission(tmp_path: Path, namespace: str) -> Path:
    """box_avoidance in ``namespace``, control on."""
    data = yaml.safe_load((ROOT / "missions" / "box_avoidance.yaml").read_text())
    data["world"] = str(ROOT / "missions" / data["world"])
    data["ros2"] = {"namespace": namespace, "control": True, "depth_rate": 0}
    path = tmp_path / f"{namespace.strip('/')}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def aroa_run(mission: Path, endpoint: str, result: Path) -> subprocess.Popen:
    return subprocess.Popen([str(AROA), "run", str(mission), "--fast", "--view", "quiet", "--ros2", endpoint,
                             "--result", str(result)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_two_rovers_on_one_router_a_stop_to_one(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = session("router", endpoint)
    lst = Listener(endpoint)
    procs = {}
    try:
        for name in ("rover1", "rover2"):
            procs[name] = aroa_run(rover_mission(tmp_path, f"/{name}"), endpoint, tmp_path / f"{name}.json")
        stop_token = "/MS/%/%rover1/aroa/%rover1%aroa%stop/"
        assert lst.wait(lambda: any(stop_token in k for k in lst.tokens), timeout=60), sorted(lst.tokens)
        put(lst.session, 0, "/rover1/aroa/stop", "std_msgs/msg/Empty", b"\x00\x01\x00\x00\x00\x00\x00\x00")
        outputs = {name: p.communicate(timeout=120) for name, p in procs.items()}
        results = {name: json.loads((tmp_path / f"{name}.json").read_text()) for name in procs}
        assert "stopped over ROS 2 (aroa/stop)" in results["rover1"]["reason"], outputs["rover1"]
        assert procs["rover1"].returncode != 0 and not results["rover1"]["arrived"]
        assert results["rover2"]["arrived"] and procs["rover2"].returncode == 0, (results["rover2"], outputs["rover2"])
        # One subscriber on the router saw both nodes, and each one's odometry under its namespace.
        nodes = {k.split("/")[7] for k in lst.tokens if k.split("/")[5] == "NN"}
        assert nodes == {"%rover1", "%rover2"}
        for name in procs:
            assert lst.on(f"{name}/odom"), name
            assert lst.on(f"{name}/rosout")
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.communicate()
        lst.close()
        router.close()


def test_no_router_at_all(tmp_path):
    """Said before anything opens: no rig, no result, the endpoint and what to do named."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    result = tmp_path / "result.json"
    p = aroa_run(ROOT / "missions" / "box_avoidance.yaml", endpoint, result)
    out, err = p.communicate(timeout=60)
    assert p.returncode != 0
    assert f"no Zenoh router at {endpoint}" in err and "rmw_zenohd" in err, err
    assert not result.exists()
