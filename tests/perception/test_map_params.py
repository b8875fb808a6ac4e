"""The local map's parameters are checked with the rest of the schema."""

from __future__ import annotations

import pytest

from aroa_bt.core.errors import InputError
from aroa_bt.core.params import Params


@pytest.mark.parametrize("values,key", [
    ({"map_occupied": 4.0}, "params.map_occupied"),
    ({"map_free": -3.0}, "params.map_free"),
    ({"ir_min_range": 0.9}, "params.ir_min_range"),
    ({"map_resolution": 0.4, "map_size": 1.0}, "params.map_resolution"),
    ({"map_logodds_min": 0.0}, "params.map_logodds_min"),
])
def test_inconsistent_values_name_the_key(values, key):
    with pytest.raises(InputError) as e:
        Params.from_mapping(values, "mission.yaml")
    assert key in str(e.value) and "mission.yaml" in str(e.value)


def test_defaults_hold_the_maps_promises():
    p = Params()
    assert p.map_hit < p.map_occupied  # one frame never makes a cell occupied
    assert p.map_free < -p.map_miss  # one free ray does not make a cell free either
