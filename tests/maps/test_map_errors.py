"""A map file that cannot be used is an InputError naming the file, the key and what was expected."""

from __future__ import annotations

import numpy as np
import pytest

from aroa_bt.core.errors import InputError
from aroa_bt.perception.map_file import read_map, write_pgm

GOOD = {"image": "m.pgm", "mode": "trinary", "resolution": "0.05", "origin": "[0.0, 0.0, 0.0]", "negate": "0",
        "occupied_thresh": "0.65", "free_thresh": "0.196"}


@pytest.fixture
def good(tmp_path):
    """A usable map (m.yaml, m.pgm); ``good(key=value)`` writes m.yaml with that key changed (None:
    left out) and returns its path."""
    write_pgm(tmp_path / "m.pgm", np.array([[0, 205, 254], [254, 254, 0]], np.uint8))

    def write(**keys) -> object:
        doc = {**GOOD, **keys}
        path = tmp_path / "m.yaml"
        path.write_text("".join(f"{k}: {v}\n" for k, v in doc.items() if v is not None))
        return path

    return write


def error(path) -> InputError:
    with pytest.raises(InputError) as e:
        read_map(path)
    return e.value


def test_the_good_map_reads(good):
    assert read_map(good()).occupancy.tolist() == [[0, 0, 100], [100, -1, 0]]


@pytest.mark.parametrize("key", ["image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"])
def test_a_missing_key(good, key):
    path = good(**{key: None})
    e = error(path)
    assert e.file == str(path) and e.key == key and "missing" in str(e)


@pytest.mark.parametrize("key, value, expected", [
    ("resolution", "0", "expected metres per pixel > 0, got 0"),
    ("resolution", "-0.05", "expected metres per pixel > 0, got -0.05"),
    ("resolution", "fine", "expected metres per pixel, got 'fine'"),
    ("resolution", ".nan", "expected metres per pixel, got nan"),
    ("occupied_thresh", "1.5", "expected a probability 0..1, got 1.5"),
    ("free_thresh", "-0.1", "expected a probability 0..1, got -0.1"),
    ("free_thresh", "0.7", "expected less than occupied_thresh (0.65), got 0.7"),
    ("occupied_thresh", "high", "expected a probability 0..1, got 'high'"),
    ("mode", "ternary", "expected one of trinary, scale, raw, got 'ternary'"),
    ("negate", "2", "expected 0 or 1, got 2"),
    ("origin", "[0.0, 0.0]", "expected [x, y, yaw]"),
    ("origin", "[0.0, .inf, 0.0]", "expected finite numbers [x, y, yaw], got [0.0, inf, 0.0]"),
    ("origin", "[0.0, x, 0.0]", "expected [x, y, yaw]"),
    ("origin", "[1.0, 2.0, 0.5]", "a map turned by a yaw is not supported: expected yaw 0, got 0.5"),
    ("image", "''", "expected the image's file name"),
    ("image", "gone.pgm", "the image"),
])
def test_a_bad_value(good, key, value, expected):
    path = good(**{key: value})
    e = error(path)
    assert e.file == str(path) and e.key == key, str(e)
    assert expected in e.detail, e.detail


def test_a_missing_image_names_it(good, tmp_path):
    e = error(good(image="gone.pgm"))
    assert e.key == "image" and str(tmp_path / "gone.pgm") in e.detail and "does not exist" in e.detail


def test_a_missing_map_file(tmp_path):
    e = error(tmp_path / "nothing.yaml")
    assert e.file == str(tmp_path / "nothing.yaml") and "not found" in e.detail


@pytest.mark.parametrize("text, expected", [
    ("image: [unclosed\n", "not valid YAML"),
    ("- just\n- a list\n", "expected a map_server map: a mapping"),
])
def test_not_a_map_yaml(tmp_path, text, expected):
    (tmp_path / "m.yaml").write_text(text)
    assert expected in str(error(tmp_path / "m.yaml"))


@pytest.mark.parametrize("content, expected", [
    (b"P5\n3 2\n255\n" + bytes(5), "truncated: the header's 3 x 2 pixels (maxval 255) need 6 bytes after it, "
                                   "the file has 5"),
    (b"P5\n3 2\n255\n" + bytes(7), "wrong size: the header's 3 x 2 pixels (maxval 255) need 6 bytes after it, "
                                   "the file has 7"),
    (b"P5\n3 2\n65535\n" + bytes(6), "truncated: the header's 3 x 2 pixels (maxval 65535) need 12 bytes"),
    (b"P5\n3", "truncated PGM header"),
    (b"P5\n3 two\n255\n" + bytes(6), "expected the PGM header's width, height and maxval as numbers"),
    (b"P5\n0 2\n255\n", "the image has no pixels (0 x 2)"),
    (b"P5\n3 2\n70000\n" + bytes(12), "expected a PGM maxval 1..65535, got 70000"),
    (b"P5\n3 2\n100\n" + bytes([0, 0, 0, 0, 0, 200]), "a pixel of 200 is above the header's maxval 100"),
    (b"this is not an image at all", "not an image OpenCV can read"),
    (b"", "not an image OpenCV can read"),
])
def test_a_bad_image_names_the_yaml_the_key_and_the_image(good, tmp_path, content, expected):
    (tmp_path / "m.pgm").write_bytes(content)
    path = good()
    e = error(path)
    assert e.file == str(path) and e.key == "image"
    assert str(tmp_path / "m.pgm") in e.detail and expected in e.detail, e.detail


def test_an_image_that_is_a_folder(good, tmp_path):
    (tmp_path / "d.pgm").mkdir()
    e = error(good(image="d.pgm"))
    assert e.key == "image" and "is a folder, expected an image file" in e.detail
