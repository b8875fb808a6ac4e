"""The pieces as the executive joins them: wide scans into the rolling ``LocalMap``, its log-odds
into a ``MatchField`` (same corner, same cells), the next wide scan's hits (``scan_points``)
matched on it round a wrong pose."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
from localisation_synth import living_room, wide_scan

from aroa_bt.core.params import Params
from aroa_bt.perception.local_map import LocalMap
from aroa_bt.perception.pose_filter import TRACKING, PoseFilter
from aroa_bt.perception.scan import ObstacleScan
from aroa_bt.perception.scan_match import MatchField, ScanMatcher, scan_points


def obstacle_scan(wide) -> ObstacleScan:
    return ObstacleScan(stamp=wide.stamp, seq=wide.seq, column_offsets=np.zeros(1), column_nearest=np.full(1, np.inf),
                        valid_fraction=1.0, blind=False, wide=wide)


def test_a_scan_matches_the_local_map_it_helped_build():
    params = Params(map_size=10.0, map_decay=0.0)
    room = living_room()
    rng = np.random.default_rng(4)
    local = LocalMap(params)
    # The rover turns on the spot, then drives a little: the map of what it saw.
    seq = 0
    poses = [SimpleNamespace(x=0.0, y=-1.0, heading=h) for h in range(-180, 180, 6)]
    poses += [SimpleNamespace(x=0.02 * k, y=-1.0, heading=60.0) for k in range(20)]
    for p in poses:
        seq += 1
        w = wide_scan(room, p.x, p.y, p.heading, seq * 0.2, seq, noise=0.01, rng=rng)
        local.update(p, obstacle_scan(w), (), seq * 0.2)
    assert local.occupied().sum() > 300
    field = MatchField.from_logodds(local.logodds, local.origin, local.resolution, params)
    assert field.inside(0.4, -1.0, params.max_range)
    # A new view from a pose the map has not been built at, matched round a wrong guess.
    true = SimpleNamespace(x=0.5, y=-0.9, heading=40.0)
    off, fwd = scan_points(wide_scan(room, true.x, true.y, true.heading, 99.0, 999, noise=0.01, rng=rng),
                           params.max_range)
    guess = SimpleNamespace(x=0.58, y=-0.97, heading=43.0)
    filt = PoseFilter(guess, params.with_overrides(loc_start_sigma=0.05, loc_start_heading_sigma=2.0))
    m = ScanMatcher(params).match(field, off, fwd, guess, filt.search_window())
    assert m.score > 0.8
    assert math.hypot(m.x - true.x, m.y - true.y) < params.map_resolution
    assert abs(m.heading - true.heading) < 1.0
    out = filt.update(m)
    assert out.kind in ("accepted", "partial") and filt.state == TRACKING
    assert math.hypot(filt.pose.x - true.x, filt.pose.y - true.y) < params.map_resolution
