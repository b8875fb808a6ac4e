"""The mount's and the envelope's defaults are the parameter schema's, not numbers of their own."""

from __future__ import annotations

import pytest

from aroa_bt.core.params import Params
from aroa_bt.perception.geometry import Envelope, Mount


def test_defaults_are_the_schemas():
    p = Params()
    assert Envelope() == Envelope.from_params(p)
    assert Mount() == Mount.from_params(p)
    assert Envelope().half_width == pytest.approx(p.robot_width / 2 + p.envelope_margin)
    assert Envelope().top == pytest.approx(p.robot_height + p.envelope_margin)
