"""The route value (detours replace, skipped goals, the route as run) and the operator's edits."""

from __future__ import annotations

import pytest

from aroa_bt.app.operator import RouteEdit, apply_edit
from aroa_bt.core.route import Route
from aroa_bt.core.waypoints import Waypoint


def pts(route):
    return [(w.x, w.y, w.inserted) for w in route.points]


def test_with_detour_replaces_instead_of_stacking():
    r = Route.of([(0.0, 2.0), (1.0, 2.0)]).with_detour([(1.0, 1.0)])
    assert pts(r) == [(1.0, 1.0, True), (0.0, 2.0, False), (1.0, 2.0, False)]
    r2 = r.with_detour([(2.0, 2.0), (3.0, 3.0)])
    assert pts(r2) == [(2.0, 2.0, True), (3.0, 3.0, True), (0.0, 2.0, False), (1.0, 2.0, False)]
    assert [(w.x, w.y) for w in r2.inserted] == [(1.0, 1.0), (2.0, 2.0), (3.0, 3.0)]  # the history
    assert r2.goal == Waypoint(0.0, 2.0) and r2.front == Waypoint(2.0, 2.0, inserted=True)
    assert pts(r2.with_detour([])) == [(0.0, 2.0, False), (1.0, 2.0, False)]
    # The thesis's stack, for contrast: piles up last in, first out.
    stacked = r.with_front(2.0, 2.0)
    assert pts(stacked)[:2] == [(2.0, 2.0, True), (1.0, 1.0, True)]


def test_without_detour_and_popped():
    r = Route.of([(0.0, 2.0)]).with_detour([(1.0, 1.0)])
    assert pts(r.without_detour()) == [(0.0, 2.0, False)]
    p = r.popped()
    assert pts(p) == [(0.0, 2.0, False)] and p.reached == (Waypoint(1.0, 1.0, inserted=True),)


def test_skipping_goal():
    r = Route.of([(0.0, 2.0), (1.0, 3.0)]).with_detour([(1.0, 1.0)])
    s = r.skipping_goal()
    assert pts(s) == [(1.0, 3.0, False)] and s.skipped == (Waypoint(0.0, 2.0),)
    s2 = s.skipping_goal()
    assert s2.points == () and s2.skipped == (Waypoint(0.0, 2.0), Waypoint(1.0, 3.0))
    assert s2.skipping_goal() == s2


def test_as_run():
    r = Route.of([(0.0, 2.0), (1.0, 3.0), (2.0, 3.0)]).with_detour([(0.5, 1.0)])
    r = r.popped().popped()  # the detour corner and (0, 2) reached
    r = r.skipping_goal()  # (1, 3) given up
    assert r.as_run() == [[0.0, 2.0], [2.0, 3.0]]
    assert Route.of([(1 / 3, 2 / 3)]).as_run() == [[0.333, 0.667]]


def own_and_detour():
    return Route.of([(0.0, 2.0), (1.0, 3.0)]).with_detour([(0.5, 1.0)]).popped().with_detour([(0.6, 1.2)])


def test_apply_edit_add_keeps_the_detour():
    r = own_and_detour()
    e = apply_edit(r, RouteEdit("add", 2.0, 4.0))
    assert pts(e) == [(0.6, 1.2, True), (0.0, 2.0, False), (1.0, 3.0, False), (2.0, 4.0, False)]
    assert e.reached == r.reached and e.inserted == r.inserted and e.skipped == r.skipped


def test_apply_edit_moving_the_next_waypoint_drops_the_detour():
    r = own_and_detour()
    e = apply_edit(r, RouteEdit("move", -1.0, 2.0, index=0))
    assert pts(e) == [(-1.0, 2.0, False), (1.0, 3.0, False)]
    e = apply_edit(r, RouteEdit("move", 3.0, 3.0, index=1))  # a later one: the detour still leads on
    assert pts(e) == [(0.6, 1.2, True), (0.0, 2.0, False), (3.0, 3.0, False)]


def test_apply_edit_delete():
    r = own_and_detour()
    e = apply_edit(r, RouteEdit("delete", index=0))
    assert pts(e) == [(1.0, 3.0, False)]
    e = apply_edit(r, RouteEdit("delete", index=1))
    assert pts(e) == [(0.6, 1.2, True), (0.0, 2.0, False)]
    e = apply_edit(apply_edit(r, RouteEdit("delete", index=0)), RouteEdit("delete", index=0))
    assert e.points == ()


@pytest.mark.parametrize("edit", [RouteEdit("delete", index=2), RouteEdit("move", 0, 0, index=-1),
                                  RouteEdit("move", 0, 0, index=5)])
def test_apply_edit_refuses_a_waypoint_that_is_not_there(edit):
    with pytest.raises(IndexError, match=r"no waypoint -?\d+ ahead \(there are 2\)"):
        apply_edit(own_and_detour(), edit)
