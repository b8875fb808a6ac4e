import pytest

from aroa_bt.core.errors import InputError
from aroa_bt.core.params import Params, describe


def test_defaults_are_the_thesis_numbers():
    p = Params()
    # But the waypoint radius: 0.04 m, not the thesis's 0.10 (with the localisation "arrived"
    # can mean a few centimetres; the thesis's trees pin 0.10).
    assert p.waypoint_radius == 0.04 and p.heading_tolerance == 2.0 and p.resend_period == 0.5
    assert p.near_threshold == 0.75 and p.scan_step == 10.0 and p.confirm_wait == 2.0
    # The envelope is derived from the footprint with wheels, not the chassis.
    assert p.envelope_half_width == pytest.approx(0.343 / 2 + 0.05)


def test_every_parameter_has_a_unit_and_a_meaning():
    rows = describe()
    assert len(rows) == len(Params.schema()) > 20
    for name, default, unit, doc in rows:
        assert unit and doc, name


def test_override_is_checked():
    assert Params.from_mapping({"confirm_wait": 1}).confirm_wait == 1.0
    with pytest.raises(InputError, match=r"m.yaml: params.confirm_wiat: unknown parameter \(did you mean confirm_wait"):
        Params.from_mapping({"confirm_wiat": 1}, file="m.yaml")
    with pytest.raises(InputError, match=r"params.waypoint_radius: expected a number in m, got 'ten'"):
        Params.from_mapping({"waypoint_radius": "ten"})
    with pytest.raises(InputError, match=r"params.waypoint_radius: expected > 0 m, got 0"):
        Params.from_mapping({"waypoint_radius": 0})
    with pytest.raises(InputError, match=r"params.min_range: expected < max_range"):
        Params.from_mapping({"min_range": 5.0, "max_range": 4.0})
    with pytest.raises(InputError, match="expected a number"):
        Params.from_mapping({"tick_rate": True})
