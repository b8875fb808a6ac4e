"""The console's pieces on their own: addresses, tokens, images, the byte budget."""

from __future__ import annotations

import argparse
import base64
import os
import stat

import cv2
import numpy as np
import pytest

from aroa_bt.app.console import auth, wire
from aroa_bt.app.console.options import address
from aroa_bt.app.rate import TokenBucket
from aroa_bt.core.errors import InputError


def decode(url: str, flags=cv2.IMREAD_UNCHANGED) -> np.ndarray:
    data = base64.b64decode(url.split(",", 1)[1])
    return cv2.imdecode(np.frombuffer(data, np.uint8), flags)


@pytest.mark.parametrize("text, expected", [("8080", ("127.0.0.1", 8080)), ("0", ("127.0.0.1", 0)),
                                            ("0.0.0.0:9000", ("0.0.0.0", 9000)), ("[::1]:80", ("::1", 80)),
                                            ("rover.local:1", ("rover.local", 1))])
def test_address(text, expected):
    assert address(text) == expected


@pytest.mark.parametrize("text", ["", "x", "65536", "-1", ":80", "host:", "::1:80", "a:b"])
def test_bad_address(text):
    with pytest.raises(argparse.ArgumentTypeError, match=r"\[HOST:\]PORT"):
        address(text)


def test_new_tokens_hold_at_least_128_random_bits():
    tokens = {auth.new_token() for _ in range(100)}
    assert len(tokens) == 100
    assert all(len(base64.urlsafe_b64decode(t + "=" * (-len(t) % 4))) * 8 >= 128 for t in tokens)


def test_token_file_is_created_private_then_reused(tmp_path):
    f = tmp_path / "console.token"
    t = auth.token_from_file(f)
    assert stat.S_IMODE(os.stat(f).st_mode) == 0o600
    assert auth.token_from_file(f) == t


@pytest.mark.parametrize("content", ["short", "has spaces in it but is long enough", "é" * 30, ""])
def test_bad_token_file_names_the_file(tmp_path, content):
    f = tmp_path / "bad.token"
    f.write_bytes(content.encode())
    with pytest.raises(InputError, match="bad.token"):
        auth.token_from_file(f)


def test_token_file_in_a_missing_folder(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        auth.token_from_file(tmp_path / "nope" / "t")


def test_token_and_origin_checks():
    t = auth.new_token()
    assert auth.token_matches(t, t) and not auth.token_matches(t[:-1], t) and not auth.token_matches(None, t)
    assert auth.request_token(f"/ws?token={t}&x=1") == t and auth.request_token("/ws") is None
    assert auth.origin_allowed("http://127.0.0.1:8080", "127.0.0.1:8080")
    assert not auth.origin_allowed("http://127.0.0.1:8081", "127.0.0.1:8080")
    assert not auth.origin_allowed("null", "127.0.0.1:8080") and not auth.origin_allowed(None, "127.0.0.1:8080")


def test_depth_image_is_small_colour_mapped_and_marks_the_hits():
    depth = np.full((424, 512), 2.0, np.float32)
    depth[:, :100] = np.nan  # no depth
    hits = np.zeros(depth.shape, bool)
    hits[200:204, 300:302] = True  # a small obstacle: it must survive the downscale
    url, w, h = wire.depth_image(depth, hits, max_range=4.5)
    assert url.startswith("data:image/jpeg;base64,") and w <= wire.DEPTH_WIDTH and len(url) < 20000
    img = decode(url).astype(int)
    assert img.shape == (h, w, 3)
    assert img[h // 2, 5].max() < 30  # invalid: black
    hx, hy = 301 * w // 512, 202 * h // 424
    b, g, r = img[hy, hx]
    assert r > 140 and b > 140 and g < 100  # magenta (OpenCV 4.6's JPEG gives a darker one)
    assert abs(int(img[h // 2, w - 10][0]) - b) + abs(int(img[h // 2, w - 10][2]) - r) > 60  # elsewhere not magenta


def test_map_image_puts_far_y_on_top_and_shades_by_evidence():
    grid = np.full((10, 20), 128, np.uint8)
    grid[9, 0] = 255  # the far row (largest y), left: occupied
    grid[0, 19] = 0  # the near row, right: free
    img = decode(wire.map_image(grid))
    assert img.shape == (10, 20)
    assert img[0, 0] == 0 and img[9, 19] == 255 and img[5, 5] == 127


def test_byte_budget_lets_images_wait_but_not_for_ever():
    bucket = TokenBucket(rate=1000.0, capacity=1000.0)
    bucket.spend(2500)
    assert bucket.level < 0 and not bucket.take(1)
    bucket._t -= 2.0  # two seconds later
    assert bucket.take(1)


def test_image_schedule_keeps_the_rate_at_most():
    from aroa_bt.app.console.server import _next_due

    due, sent, period, cycle = 0.0, 0, 1 / 6, 1 / 15
    for k in range(15 * 60):  # a minute of 15 Hz cycles, some of them late
        now = k * cycle + (0.05 if k % 7 == 0 else 0.0)
        if now >= due:
            due, sent = _next_due(due, period, now), sent + 1
    assert 5.5 * 60 <= sent <= 6 * 60 + 1
