"""The manual clock at a pace: its wall time only ever checked from below (a loaded machine is only
ever slower)."""

from __future__ import annotations

import time

from aroa_bt.core.clock import ManualClock


def test_a_pace_set_again_is_kept_from_then_not_caught_up_in_a_burst():
    clock = ManualClock(pace=1.0)
    clock.advance(0.01)  # the pace is kept from here
    held = time.monotonic()
    clock.on_advance(lambda t0, t1: time.sleep(0.3) if t1 < 0.02 else None)  # a listener holds the clock once
    clock.advance(0.005)
    assert time.monotonic() - held >= 0.3
    clock.pace = 1.0
    t = time.monotonic()
    clock.advance(0.01)  # the first advance at the pace sets where it is kept from
    clock.advance(0.1)
    assert time.monotonic() - t >= 0.1  # not the 0.3 s held taken back at once
    clock.pace = 0.5
    t = time.monotonic()
    clock.advance(0.01)
    clock.advance(0.2)
    assert time.monotonic() - t >= 0.1  # half a wall second per simulated one, from the change on
