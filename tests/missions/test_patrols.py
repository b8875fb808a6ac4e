"""Patrols: `repeat: N | forever`, the laps in the route, the result and the views."""

from __future__ import annotations

import pytest

from aroa_bt.app.mission import load_mission
from aroa_bt.core.errors import InputError
from aroa_bt.core.route import Route
from aroa_bt.core.waypoints import Waypoint

A, B = Waypoint(0.0, 1.0, name="wp1", index=0), Waypoint(1.0, 1.0, name="wp2", index=1)


def test_a_lap_done_starts_the_next_until_the_laps_are_done():
    r = Route.patrolling((A, B), laps=2)
    r = r.popped().popped()
    assert r.lap == 1 and r.points == (A, B)
    r = r.popped().popped()
    assert r.lap == 2 and len(r) == 0 and r.reached == (A, B, A, B)


def test_a_lap_ends_with_its_last_waypoint_skipped_too():
    r = Route.patrolling((A, B), laps=3).popped().skipping_goal()
    assert r.lap == 1 and r.points == (A, B) and r.skipped == (B,)


def test_forever_never_runs_out_and_a_detour_is_no_lap():
    r = Route.patrolling((A, B), laps=None)
    for _ in range(50):
        r = r.popped()
    assert r.lap == 25 and len(r) == 2
    r = r.popped().with_detour([(0.5, 0.5)]).popped()  # the detour's corner before B
    assert r.lap == 25 and r.front == B


def test_a_route_without_a_patrol_counts_no_laps():
    assert Route.of([(0, 1)]).popped().lap == 0


def test_repeat_is_read(missions):
    assert load_mission(missions.write("waypoints: [[0, 1]]\n")).repeat == 1
    assert load_mission(missions.write("waypoints: [[0, 1]]\nrepeat: 3\n")).repeat == 3
    m = load_mission(missions.write("waypoints: [[0, 1]]\nrepeat: forever\n"))
    assert m.repeat is None and m.route().laps is None


@pytest.mark.parametrize("value", ["0", "-2", "2.5", "true", "always", "1000001"])
def test_a_bad_repeat_names_the_file_and_the_key(missions, value):
    path = missions.write(f"waypoints: [[0, 1]]\nrepeat: {value}\n")
    with pytest.raises(InputError, match=r"repeat: expected a whole number of laps") as e:
        load_mission(path)
    assert str(path) in str(e.value)


@pytest.mark.slow
def test_a_patrol_of_three_laps(missions):
    result, run = missions.run("waypoints: [[0, 1], [1, 1], [1, 0], [0, 0]]\nrepeat: 3\n")
    assert result.arrived and result.laps_done == 3 and result.collisions == 0, result.reason
    reached = [e for e in run.record.events if e.kind == "waypoint_reached"]
    assert len(reached) == 12 and len(result.waypoint_errors) == 12
    assert all(w["error_true_m"] < 0.3 for w in result.waypoint_errors)


@pytest.mark.slow
def test_a_patrol_forever_goes_on_until_stopped(missions):
    def stop_after_two_laps(run):
        if run.route.lap >= 2:
            run.operator.stop("stopped after two laps")

    result, run = missions.run("waypoints: [[0, 1], [0, 0]]\nrepeat: forever\n", every_tick=stop_after_two_laps)
    assert not result.arrived and result.laps_done == 2 and result.last_command == "STOP"
    assert result.reason == "failed safely: stopped after two laps"


@pytest.mark.slow
def test_the_views_say_the_laps(missions):
    from aroa_bt.app.view import laps_text, summary_lines

    result, run = missions.run("waypoints: [[0, 1], [0, 0]]\nrepeat: 2\n")
    assert summary_lines(result, 2)[-1] == "laps done 2 of 2"
    assert not summary_lines(result, 1)[-1].startswith("laps")
    assert laps_text(0, 3) == "lap 1 of 3" and laps_text(4, None) == "lap 5 (forever)"
