"""A renderer built from a generator in a state seen before takes the bank drawn then (render.
_BANKS): the same numbers, read-only, and the generator left where drawing them leaves it."""

from __future__ import annotations

import numpy as np
import pytest

from aroa_bt.core.params import Params
from aroa_bt.drivers.rover import Pose
from aroa_bt.drivers.sim import render as render_mod
from aroa_bt.drivers.sim.render import DepthRenderer
from aroa_bt.drivers.sim.world import Box
from aroa_bt.perception.geometry import Mount

MOUNT = Mount.from_params(Params())


def _bank(r: DepthRenderer) -> tuple:
    return r.noise, r.drop, r.mix, r.noisy_floor


@pytest.mark.parametrize("flying", [False, True])
def test_a_kept_bank_is_the_one_drawing_gives(monkeypatch, flying):
    monkeypatch.setattr(render_mod, "_BANKS", type(render_mod._BANKS)())
    drawn_rng = np.random.default_rng(7)
    drawn = DepthRenderer(MOUNT, drawn_rng, flying_pixels=flying)
    kept_rng = np.random.default_rng(7)
    kept = DepthRenderer(MOUNT, kept_rng, flying_pixels=flying)
    assert all(a is b for a, b in zip(_bank(kept), _bank(drawn)))  # taken, not drawn again
    # ... the numbers drawing gives, and the generator where drawing leaves it.
    monkeypatch.setattr(render_mod, "_BANKS", type(render_mod._BANKS)())
    fresh_rng = np.random.default_rng(7)
    fresh = DepthRenderer(MOUNT, fresh_rng, flying_pixels=flying)
    for a, b in zip(_bank(kept), _bank(fresh)):
        assert (a is None and b is None) or np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
    assert kept_rng.bit_generator.state == fresh_rng.bit_generator.state == drawn_rng.bit_generator.state
    assert kept_rng.random() == fresh_rng.random()
    box = [(Box(center=(0.0, 1.5), height=0.5, size=(0.4, 0.4)), (0.0, 1.5))]
    a, b = kept.render(Pose(0, 0, 0), box, 3), fresh.render(Pose(0, 0, 0), box, 3)
    assert np.array_equal(a, b, equal_nan=True)
    assert not any(x.flags.writeable for x in _bank(kept) if x is not None)


def test_other_states_settings_and_generators_draw_their_own(monkeypatch):
    monkeypatch.setattr(render_mod, "_BANKS", type(render_mod._BANKS)())
    base = DepthRenderer(MOUNT, np.random.default_rng(7))
    other_seed = DepthRenderer(MOUNT, np.random.default_rng(8))
    noisier = DepthRenderer(MOUNT, np.random.default_rng(7), depth_noise=2.0)
    lower = DepthRenderer(Mount.from_params(Params(camera_height=0.3)), np.random.default_rng(7))
    for r in (other_seed, noisier, lower):
        assert r.noisy_floor is not base.noisy_floor and not np.array_equal(r.noisy_floor, base.noisy_floor,
                                                                            equal_nan=True)
    mt = np.random.Generator(np.random.MT19937(7))
    a, b = DepthRenderer(MOUNT, mt), DepthRenderer(MOUNT, np.random.Generator(np.random.MT19937(7)))
    assert a.noise is not b.noise and np.array_equal(a.noise, b.noise)


def test_only_the_last_few_are_kept(monkeypatch):
    monkeypatch.setattr(render_mod, "_BANKS", type(render_mod._BANKS)())
    for seed in range(render_mod.BANKS_KEPT + 2):
        DepthRenderer(MOUNT, np.random.default_rng(seed))
    assert len(render_mod._BANKS) == render_mod.BANKS_KEPT
