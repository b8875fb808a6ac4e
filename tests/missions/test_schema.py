"""The mission schema: one place for every key, printed by `aroa mission schema`, shipped as a
JSON Schema file the same as the code's, and agreeing with the loader on real and bad missions."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from aroa_bt.app.mission import MISSION_KEYS, load_mission
from aroa_bt.app.mission_schema import schema, shipped
from aroa_bt.cli import main
from aroa_bt.core.errors import InputError
from aroa_bt.core.inputs import read_yaml
from aroa_bt.core.params import Params
from aroa_bt.core.waypoints import WAYPOINT_KEYS

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def errors(value, s: dict, at: str = "") -> list[str]:
    """What of ``value`` the schema ``s`` refuses: the JSON Schema keywords the mission schema uses."""
    out: list[str] = []
    if "oneOf" in s:
        ok = [not errors(value, sub, at) for sub in s["oneOf"]]
        if sum(ok) != 1:
            out.append(f"{at}: {sum(ok)} of oneOf")
    if "const" in s and value != s["const"]:
        out.append(f"{at}: not {s['const']!r}")
    if "enum" in s and value not in s["enum"]:
        out.append(f"{at}: not one of {s['enum']}")
    t = s.get("type")
    kinds = {"object": dict, "array": list, "string": str, "boolean": bool}
    if t == "number" or t == "integer":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or (
                t == "integer" and not isinstance(value, int)):
            return out + [f"{at}: not a {t}"]
        for k, bad in (("minimum", value < s.get("minimum", -math.inf)), ("maximum", value > s.get("maximum", math.inf)),
                       ("exclusiveMinimum", value <= s.get("exclusiveMinimum", -math.inf))):
            if bad:
                out.append(f"{at}: {k}")
    elif t in kinds:
        if not isinstance(value, kinds[t]):
            return out + [f"{at}: not a {t}"]
    if isinstance(value, str):
        if len(value) < s.get("minLength", 0) or ("pattern" in s and not re.search(s["pattern"], value)):
            out.append(f"{at}: string")
    if isinstance(value, list):
        if not s.get("minItems", 0) <= len(value) <= s.get("maxItems", math.inf):
            out.append(f"{at}: {len(value)} items")
        for i, v in enumerate(value):
            out += errors(v, s.get("items", {}), f"{at}[{i}]")
    if isinstance(value, dict):
        props = s.get("properties", {})
        out += [f"{at}.{k}: required" for k in s.get("required", ()) if k not in value]
        for k, v in value.items():
            if k in props:
                out += errors(v, props[k], f"{at}.{k}")
            elif s.get("additionalProperties") is False:
                out.append(f"{at}.{k}: unknown")
    return out


def test_the_shipped_file_is_the_schema_and_the_command_prints_it(capsys, tmp_path):
    assert shipped() == schema()
    assert main(["mission", "schema"]) == 0
    assert json.loads(capsys.readouterr().out) == schema()
    assert main(["mission", "schema", "--out", str(tmp_path / "s.json")]) == 0
    assert json.loads((tmp_path / "s.json").read_text()) == schema()


def test_the_schema_has_every_key_the_loader_reads():
    s = schema()
    assert set(s["properties"]) == set(MISSION_KEYS)
    waypoint = s["properties"]["waypoints"]["items"]["oneOf"][1]
    assert set(waypoint["properties"]) == set(WAYPOINT_KEYS)
    assert set(s["properties"]["params"]["properties"]) == {f.name for f in Params.schema()}
    # Every key says what it means.
    for name, p in s["properties"].items():
        assert p.get("description"), name


@pytest.mark.parametrize("path", sorted(MISSIONS.glob("*.yaml")), ids=lambda p: p.name)
def test_every_packaged_mission_is_valid_by_the_schema(path):
    assert errors(read_yaml(path, "mission"), schema()) == []


GOOD = """waypoints: [[0, 1], {x: 1, y: 1, heading: 90, wait: 2, action: snapshot, name: door}]
repeat: forever
home: {x: 0, y: 0, via: plan}
on_failure: home
zones:
  - {type: keepout, polygon: [[2, 2], [3, 2], [3, 3]]}
  - {type: slow, polygon: [[-1, 0.5], [1, 0.5], [1, 0.8], [-1, 0.8]], speed: 0.05}
params: {battery_low: 14.2, localisation: "off"}
"""


@pytest.mark.parametrize("change", [
    "", "repeat: 0\n", "repeat: often\n", "on_failure: land\n", "home: {via: fly}\n", "colour: red\n",
    "zones: [{type: nogo, polygon: [[0, 0], [1, 0], [1, 1]]}]\n",
    "zones: [{type: slow, polygon: [[0, 0], [1, 0], [1, 1]]}]\n",
    "zones: [{type: keepout, polygon: [[0, 0], [1, 0]]}]\n",
    "waypoints: [{x: 1, y: 1, wait: -1}]\n", "waypoints: [{x: 1, y: 1, heading: 270}]\n",
    "waypoints: [{x: 1}]\n", "waypoints: [[0, 1, 2]]\n",
    "params: {battery_low: 40}\n", "params: {batery_low: 14}\n",
])
def test_the_schema_and_the_loader_agree(missions, change):
    text = GOOD
    if change:
        key = change.split(":", 1)[0]
        text = "\n".join(line for line in GOOD.splitlines() if not line.startswith(key)
                         and not (key == "zones" and line.startswith("  -"))) + "\n" + change
    path = missions.write(text)
    by_schema = errors(read_yaml(path, "mission"), schema())
    try:
        load_mission(path)
        by_loader = None
    except InputError as e:
        by_loader = str(e)
    assert (by_schema == []) == (by_loader is None), (by_schema, by_loader)
    assert bool(change) == bool(by_schema), by_schema
