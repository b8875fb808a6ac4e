"""The YAML people write: keys given twice, YAML 1.2 numbers, errors that name the file and the line,
coordinates within the limit; the same with libyaml's parser and the pure-Python one."""

from __future__ import annotations


import pytest
import yaml

from aroa_bt.cli import main
from aroa_bt.core.errors import InputError
from aroa_bt.core.inputs import COORDINATE_LIMIT_M, Loader, PurePythonLoader, number, pair, parse_yaml
from aroa_bt.app.mission import load_mission
from aroa_bt.core.waypoints import read_waypoints_file

LOADERS = [pytest.param(PurePythonLoader, id="pure-python"),
           pytest.param(Loader, id="libyaml" if Loader is not PurePythonLoader else "libyaml-absent")]


def test_the_c_parser_is_used_where_pyyaml_has_it():
    if not getattr(yaml, "__with_libyaml__", False):
        pytest.skip("PyYAML built without libyaml here: the pure-Python parser is the only one")
    assert issubclass(Loader, yaml.CSafeLoader)


@pytest.mark.parametrize("loader", LOADERS)
@pytest.mark.parametrize("text, match", [
    ("tree: aroa\nwaypoints: [[0, 1]]\ntree: gauss\n",
     r"m.yaml: line 3, column 1: .*key 'tree' given twice in one mapping \(first on line 1\)"),
    ("waypoints: [[0, 1]]\nparams:\n  confirm_wait: 1\n  confirm_wait: 2\n",
     r"m.yaml: line 4, column 3: .*key 'confirm_wait' given twice"),
    ("start: {x: 0, x: 1}\n", r"m.yaml: line 1, column 15: .*key 'x' given twice"),
])
def test_a_key_given_twice_is_an_error_naming_the_key_and_the_line(tmp_path, loader, text, match):
    with pytest.raises(InputError, match=match):
        parse_yaml(text, tmp_path / "m.yaml", loader)


@pytest.mark.parametrize("loader", LOADERS)
def test_merge_keys_may_still_be_overridden(loader):
    data = parse_yaml("base: &b {x: 1, y: 2}\nstart: {<<: *b, x: 3}\n", "m.yaml", loader)
    assert data["start"] == {"x": 3, "y": 2}


@pytest.mark.parametrize("loader", LOADERS)
def test_yaml_1_2_floats_are_numbers(loader):
    data = parse_yaml("v: [2e0, 1e-3, 1e308, 1E+5, .5e1, -3e2, 1.5, 7, 0x10, 1_000, 2.5e-1, .inf, 12e, e5, 1e3x]",
                      "m.yaml", loader)
    assert data["v"][:11] == [2.0, 0.001, 1e308, 1e5, 5.0, -300.0, 1.5, 7, 16, 1000, 0.25]
    assert all(type(v) is float for v in data["v"][:6])
    assert data["v"][11] == float("inf")
    assert data["v"][12:] == ["12e", "e5", "1e3x"]


def test_exponent_numbers_reach_the_mission(tmp_path):
    (tmp_path / "m.yaml").write_text("waypoints: [[0, 2e0]]\nparams: {confirm_wait: 1e0}\n")
    m = load_mission(tmp_path / "m.yaml")
    assert m.waypoints[0].y == 2.0 and m.params.confirm_wait == 1.0


def test_yaml_errors_name_the_file_not_a_string(tmp_path, capsys):
    path = tmp_path / "m.yaml"
    path.write_text("tree: aroa\nwaypoints: [[0, 1]\n")
    assert main(["run", str(path), "--fast", "--view", "quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{path}: line 3, column 1: not valid YAML" in err
    assert "<unicode string>" not in err


def test_an_argument_error_does_not_start_with_input():
    e = InputError(None, "--depth", "expected a positive detection depth in m, got -1")
    assert str(e) == "--depth: expected a positive detection depth in m, got -1"
    assert str(InputError(None, None, "nothing given")) == "nothing given"


def test_the_coordinate_limit_is_shared():
    assert pair([COORDINATE_LIMIT_M, -COORDINATE_LIMIT_M], "f", "k", "m") == (1e4, -1e4)
    with pytest.raises(InputError, match=r"f: k: expected two numbers \[x, y\] within \+-10000 m, got \[1e\+308, 1\]"):
        pair([1e308, 1], "f", "k", "m")
    with pytest.raises(InputError, match=r"f: k: expected a number within \+-10000 m, got -20000.0"):
        number(-2e4, "f", "k", "m", limit=COORDINATE_LIMIT_M)
    assert number(57600, "f", "baud", "baud") == 57600  # no limit unless asked


def test_inline_waypoints_and_a_waypoints_file_obey_the_same_limit(tmp_path):
    inline = tmp_path / "inline.yaml"
    inline.write_text("waypoints: [[0, 1], [1e308, 1]]\n")
    with pytest.raises(InputError) as a:
        load_mission(inline)
    assert a.value.key == "waypoints[1]"
    (tmp_path / "route.txt").write_text("0 1\n1e308 1\n")
    with pytest.raises(InputError) as b:
        read_waypoints_file(tmp_path / "route.txt")
    assert b.value.key == "line 2"
    same = "expected two numbers [x, y] within +-10000 m, got [1e+308, 1"
    assert a.value.detail.startswith(same) and b.value.detail.startswith(same)
    assert main(["run", str(inline), "--fast", "--view", "quiet"]) == 2
