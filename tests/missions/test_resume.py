"""Resume: `aroa run M --resume result.json` carries on from the first waypoint not reached."""

from __future__ import annotations

import json

import pytest

from aroa_bt.app.mission import load_mission, resumed
from aroa_bt.cli import main
from aroa_bt.core.errors import InputError
from aroa_bt.core.route import Route
from aroa_bt.core.waypoints import Waypoint

A, B, C = (Waypoint(float(i), 1.0, name=f"wp{i + 1}", index=i) for i in range(3))


def test_the_next_waypoint_is_the_first_of_the_mission_still_ahead():
    r = Route.patrolling((A, B, C), laps=2)
    assert r.next_index == 0
    r = r.popped().with_detour([(0.5, 0.5)])
    assert r.front.inserted and r.next_index == 1
    assert r.popped().popped().popped().next_index == 0  # the second lap begun
    home = r.heading_home([Waypoint(0.0, 0.0, name="home")])
    assert home.next_index == 1  # where it was going when it turned for home
    assert Route.patrolling((A, B, C), laps=2, lap=1, first=2).points == (C,)


def _result(tmp_path, **fields):
    data = {"arrived": False, "mission": "m", "next_waypoint": 1, "laps_done": 0, "final_pose": [0.5, 1.0, 90.0]}
    data.update(fields)
    path = tmp_path / "r.json"
    path.write_text(json.dumps(data))
    return path


def test_a_resumed_mission_starts_where_the_run_ended(missions, tmp_path):
    m = load_mission(missions.write("waypoints: [[0, 1], [1, 1], [1, 0]]\nrepeat: 2\n"))
    r = resumed(m, _result(tmp_path, laps_done=1, next_waypoint=2))
    assert r.start.x == 0.5 and r.start.heading == 90.0 and r.home == m.home  # home stays the first start
    route = r.route()
    assert route.points == (m.waypoints[2],) and route.lap == 1 and route.patrol == m.waypoints


@pytest.mark.parametrize("fields, key, words", [
    ({"arrived": True}, "arrived", "nothing is left"),
    ({"mission": "other"}, "mission", "not of 'm'"),
    ({"next_waypoint": 3}, "next_waypoint", "0 to 2"),
    ({"next_waypoint": None}, "next_waypoint", "0 to 2"),
    ({"laps_done": 1}, "laps_done", "0 to 0"),
    ({"final_pose": [1, 2]}, "final_pose", "[x, y, heading]"),
    ({"final_pose": [1, "a", 0]}, "final_pose[1]", "expected a number"),
])
def test_a_result_that_cannot_be_resumed_names_the_file_and_the_key(missions, tmp_path, fields, key, words):
    m = load_mission(missions.write("waypoints: [[0, 1], [1, 1], [1, 0]]\n"))
    path = _result(tmp_path, **fields)
    with pytest.raises(InputError) as e:
        resumed(m, path)
    assert str(path) in str(e.value) and f"{key}:" in str(e.value) and words in str(e.value), str(e.value)


def test_a_result_that_is_not_json_is_bad_input(missions, tmp_path):
    m = load_mission(missions.write("waypoints: [[0, 1]]\n"))
    (tmp_path / "r.json").write_text("{not json")
    with pytest.raises(InputError, match="not a result file"):
        resumed(m, tmp_path / "r.json")


@pytest.mark.slow
def test_a_mission_stopped_part_way_resumes_from_the_first_waypoint_not_reached(missions, tmp_path):
    # Stopped by its time limit after the first waypoint, then resumed to the end.
    body = "name: m\nwaypoints: [[0, 1], [1, 1], {x: 1, y: 0, action: snapshot}]\n"
    first = missions.write(body + "params: {time_limit: 12}\n")
    out = tmp_path / "first.json"
    assert main(["run", str(first), "--fast", "--view", "quiet", "--result", str(out)]) == 1
    r1 = json.loads(out.read_text())
    assert r1["next_waypoint"] == 1 and [w["waypoint"] for w in r1["waypoint_errors"]] == [[0.0, 1.0]]
    second = missions.write(body)
    out2 = tmp_path / "second.json"
    assert main(["run", str(second), "--fast", "--view", "quiet", "--resume", str(out), "--result", str(out2)]) == 0
    r2 = json.loads(out2.read_text())
    # Only the waypoints not reached are driven, from where the first run ended.
    assert [w["waypoint"] for w in r2["waypoint_errors"]] == [[1.0, 1.0], [1.0, 0.0]]
    assert r2["arrived"] and r2["next_waypoint"] is None and r2["final_error_true_m"] < 0.3
    assert r2["path_length_m"] < 2.3  # about (0.5, 1) -> (1, 1) -> (1, 0), not from the start again
    assert [p.rsplit("/", 1)[-1] for p in r2["snapshots"]] == ["wp3.png", "wp3.json"]
